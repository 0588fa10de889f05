"""A check shared by the robust-form tests: a command profile within the quill's limits."""

from __future__ import annotations

import numpy as np
import pytest

from peginsert.profile import CommandProfile


def assert_within_quill_limits(command: object, full_speed: float, acceleration: float, final_depth: float) -> None:
    """``command`` (a :class:`CommandProfile`) never exceeds ``full_speed`` (m/s) or
    ``acceleration`` (m/s^2), is continuous in depth and speed, descends, and ends at rest at
    ``final_depth`` (m)."""
    assert isinstance(command, CommandProfile)
    t, z, v, a = command.knots.T
    dt = np.diff(t)
    v_end = v[:-1] + a[:-1] * dt
    assert np.all(np.abs(v) <= full_speed * (1 + 1e-9))
    assert np.all(np.abs(v_end) <= full_speed * (1 + 1e-9))
    assert np.all(np.abs(a) <= acceleration * (1 + 1e-9))
    # Continuous: each segment ends where, and as fast as, the next begins.
    np.testing.assert_allclose(z[:-1] + v[:-1] * dt + 0.5 * a[:-1] * dt**2, z[1:], rtol=0, atol=1e-9)
    np.testing.assert_allclose(v_end, v[1:], rtol=0, atol=1e-9)
    assert np.all(v >= -1e-12)
    assert command.at(command.end_time) == pytest.approx((final_depth, 0.0), abs=1e-9)
