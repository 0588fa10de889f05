"""No panic and no hang is reachable from Python: every robot parameter at extreme finite values
is either refused with a named error or simulated, and nothing raises pyo3's
``PanicException`` (docs/method.md, "The arm": the parameters' physical ranges); a thread count
beyond a multiple of the cores is refused at once."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from peginsert.errors import PeginsertError
from peginsert.insertion import simulate_insertion_batch
from peginsert.planner.motions import baseline_profile
from peginsert.response import simulate_response
from peginsert.scenario import Scenario

DEFAULT = Scenario.default()
EXTREMES = (1e308, 1e200, 1e12, 1e-12, 1e-200, 1e-300, 5e-324, 0.0, -1e-300, -1e308)
SCALARS = (
    "friction_velocity",
    "quill_mass",
    "quill_stiffness",
    "quill_damping",
    "quill_full_speed",
    "quill_acceleration",
)
ARRAYS = (
    "link_lengths",
    "masses",
    "com_distances",
    "inertias",
    "servo_stiffness",
    "servo_damping",
    "servo_integral",
    "coulomb_friction",
    "viscous_friction",
)


def _params() -> dict[str, Any]:
    return {name: getattr(DEFAULT.robot, name) for name in (*ARRAYS, *SCALARS)}


def _variants() -> list[tuple[str, float]]:
    return [(f"{name}[0]" if name in ARRAYS else name, v) for name in (*ARRAYS, *SCALARS) for v in EXTREMES]


def _exercise(robot: Any) -> None:
    q0 = DEFAULT.q0
    robot.natural_modes(q0)
    simulate_response(robot, q0, [5.0, 0.0, 0.0], duration=2e-3)
    profile, start, _ = baseline_profile(DEFAULT, 0.01)
    simulate_insertion_batch(
        robot, q0, DEFAULT.row()[None, :], [profile.window(start)], DEFAULT.contact, duration=2e-3, dt=1e-4
    )


@pytest.mark.parametrize(("field", "value"), _variants())
def test_an_extreme_robot_parameter_is_an_error_or_a_result_never_a_panic(field: str, value: float) -> None:
    params = _params()
    name = field.split("[")[0]
    if name in ARRAYS:
        arr = list(params[name])
        arr[0] = value
        params[name] = arr
    else:
        params[name] = value
    try:
        robot = DEFAULT.robot.replace(**params)
    except PeginsertError as e:
        assert e.field == field, (field, str(e))  # type: ignore[attr-defined]
        return
    except BaseException as e:  # noqa: BLE001
        pytest.fail(f"{field} = {value}: {type(e).__name__}: {e}")
    try:
        _exercise(robot)
    except PeginsertError:
        pass
    except BaseException as e:  # noqa: BLE001
        pytest.fail(f"{field} = {value}: {type(e).__name__}: {e}")


def test_the_bounds_refuse_the_values_that_used_to_panic() -> None:
    """Masses and inertias near the ends of f64 panicked in the modal code; they are refused,
    and so is each parameter just outside its documented range, while its ends are accepted."""
    for name, lo, hi in (
        ("masses", 1e-3, 1e4),
        ("inertias", 1e-6, 1e4),
        ("link_lengths", 1e-3, 10.0),
        ("servo_stiffness", 1e-3, 1e9),
    ):
        for v, ok in (
            (lo, True),
            (hi, True),
            (lo * (1 - 1e-9), False),
            (hi * (1 + 1e-9), False),
            (1e308, False),
            (1e-300, False),
        ):
            params = _params()
            arr = list(params[name])
            arr[1] = v
            params[name] = arr
            if ok:
                robot = DEFAULT.robot.replace(**params)
                f, z = robot.natural_modes(DEFAULT.q0)
                assert np.all(np.isfinite(f)) or not math.isfinite(v)
            else:
                with pytest.raises(PeginsertError) as e:
                    DEFAULT.robot.replace(**params)
                assert e.value.field == f"{name}[1]" and "allowed in [" in str(e.value)  # type: ignore[attr-defined]


@pytest.mark.parametrize("threads", [100_000, 2**40])
def test_a_thread_count_beyond_four_per_core_is_refused_at_once(threads: int) -> None:
    """``threads=100000`` used to hang, starting threads; now a named error."""
    from peginsert.errors import ParameterError
    from peginsert.response import simulate_response_batch

    with pytest.raises(ParameterError) as e:
        simulate_response_batch(DEFAULT.robot, DEFAULT.q0[None, :], np.zeros((1, 3)), duration=1e-3, threads=threads)
    assert e.value.field == "threads" and "4 x the" in str(e.value) and "cores" in str(e.value)
    most = int(str(e.value).split("[1, ")[1].split("]")[0])
    assert most >= 4 and most % 4 == 0
    b = simulate_response_batch(DEFAULT.robot, DEFAULT.q0[None, :], np.zeros((1, 3)), duration=1e-3, threads=most)
    assert b.ok.all()
