"""How the simulations step: classic RK4 at a fixed step (``integrator = "rk4"``, the default),
or RK4 with an embedded error estimate and every case its own step (``"rk4-adaptive"``, with
:class:`ErrorControl`). The ``[simulation]`` table of a scenario chooses; the kernels are the
Rust core's (``rust/core/src/integrator.rs``; docs/method.md, "Error-controlled steps")."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

from peginsert.errors import ParameterError

__all__ = ["INTEGRATORS", "ErrorControl"]

#: The integrators a ``[simulation]`` table may name.
INTEGRATORS: tuple[str, ...] = ("rk4", "rk4-adaptive")


@dataclass(frozen=True)
class ErrorControl:
    """Tolerances of the error-controlled step (``integrator = "rk4-adaptive"``).

    A step is accepted when its embedded error estimate is within ``atol + rtol |y|`` in every
    state variable and the resultant contact force at its middle lies within ``force_tol`` of
    the straight line between its ends (so that a peak between steps is missed by about that at
    most). Joint angles take ``atol`` over 0.5 m and the quill's depth ``atol``, without
    ``rtol`` (positions, whose origin is arbitrary); rates take the angles' over 1e-4 s, plus
    ``rtol``. The step never exceeds the case's stability bound and never passes an event (a
    jump of the command, the reaction, a phase end, a sensor sample, a closed-loop output
    sample; the open loop's samples come from the step's Hermite interpolant).

    Attributes
    ----------
    rtol : float, default 1e-4
        Relative tolerance, in (0, 1).
    atol : float, default 1e-8
        Absolute tolerance on positions (m), > 0.
    force_tol : float, default 0.5
        Tolerance on the force between steps (N), > 0.
    """

    rtol: float = 1e-4
    atol: float = 1e-8
    force_tol: float = 0.5

    def __post_init__(self) -> None:
        for name, hi, allowed in (
            ("rtol", 1.0, "in (0, 1)"),
            ("atol", math.inf, "finite and > 0 (m)"),
            ("force_tol", math.inf, "finite and > 0 (N)"),
        ):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and 0 < v < hi):
                raise ParameterError(f"simulation.{name}", v, allowed)
            object.__setattr__(self, name, float(v))

    def as_core(self) -> tuple[float, float, float]:
        """The ``(rtol, atol, force_tol)`` the core takes."""
        return (self.rtol, self.atol, self.force_tol)

    def to_dict(self) -> dict[str, Any]:
        """The fields by name."""
        return asdict(self)
