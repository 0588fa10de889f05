"""The wrist force sensor a touch-triggered insertion reacts to, and the controller's reaction
time: the ``[sensor]`` table of a scenario (docs/method.md, "Touch-triggered insertion").

The sensor samples the contact force every ``sample_period`` seconds, adds noise of ``noise_n``
newtons rms to each force component (deterministic per case: derived from the case's key), and
reports a touch at the first sample whose measured force (``measure``: the resultant or the axial
component) exceeds ``threshold_n``; the signal reaches the controller ``latency`` seconds later,
and the controller (:mod:`peginsert.controller`) reacts then or at its next cycle. The
simulation itself is in the Rust core (``rust/core/src/sensor.rs``).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING, Any

from peginsert import _core
from peginsert.errors import ParameterError

if TYPE_CHECKING:
    from peginsert.controller import Controller

__all__ = ["MAX_PERIOD", "MEASURES", "MIN_THRESHOLD_TO_NOISE", "SENSOR_KINDS", "WristSensor"]

#: What a sensor can be: ``"none"`` (no sensor: unguarded plans only) or ``"wrist"``.
SENSOR_KINDS: tuple[str, ...] = ("none", "wrist")
#: What the threshold bounds: the resultant contact force or its axial component.
MEASURES: tuple[str, ...] = tuple(_core.SENSOR_MEASURES)
#: The smallest ``threshold_n / noise_n`` accepted: below it the noise alone triggers (with
#: noise sigma on three components a sample exceeds 5 sigma with probability about 1.5e-5).
MIN_THRESHOLD_TO_NOISE: float = float(_core.MIN_THRESHOLD_TO_NOISE)
#: Longest sample period or latency accepted (s): a controller slower than this reacts after the
#: chamfer crossing is over (the core's).
MAX_PERIOD: float = float(_core.MAX_SENSOR_PERIOD)


#: The sensor's numeric fields, in the core's order.
_NUMBERS = ("sample_period", "noise_n", "threshold_n", "latency")


def _number(v: Any) -> float:
    """``v`` as a float, NaN when it is not a number."""
    return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else math.nan


@dataclass(frozen=True)
class WristSensor:
    """A wrist force/torque sensor and the controller's reaction to it.

    Attributes
    ----------
    sample_period : float, default 1e-3
        Time between samples (s); a whole number of the simulation's steps, at most 0.1 s.
    noise_n : float, default 0.5
        Noise on each force component, rms (N), >= 0.
    threshold_n : float, default 5.0
        A touch is the first sample whose measured force exceeds this (N), more than
        :data:`MIN_THRESHOLD_TO_NOISE` times ``noise_n``.
    measure : {"resultant", "axial"}, default "resultant"
        Which force is compared with the threshold.
    latency : float, default 2e-3
        From the detecting sample until the signal reaches the controller (s): a real-time
        controller reacts then, a V+ one at its next major cycle; at least one simulation step,
        at most 0.1 s.
    """

    sample_period: float = 1e-3
    noise_n: float = 0.5
    threshold_n: float = 5.0
    measure: str = "resultant"
    latency: float = 2e-3

    def __post_init__(self) -> None:
        # The core checks every value, in its words; a value that is not a number goes to it
        # as a NaN (refused as one) and is named as given.
        given = {name: getattr(self, name) for name in _NUMBERS}
        period, noise, threshold, latency = (_number(given[n]) for n in _NUMBERS)
        spec = (period, noise, threshold, str(self.measure), latency, 0.0)
        try:
            _core.check_sensor(spec)
        except ParameterError as e:
            name = e.field.removeprefix("sensor.")
            value = given.get(name, self.measure if name == "measure" else e.value)
            raise ParameterError(e.field, value, e.allowed) from None
        for name in _NUMBERS:
            object.__setattr__(self, name, float(given[name]))

    def check_step(self, dt: float) -> None:
        """Refuse a sample period that is not a whole number of steps of ``dt`` (s), or a latency
        shorter than one step: :class:`~peginsert.ParameterError` naming the field, in the
        core's words (the core's check, as a simulation makes it)."""
        _core.check_sensor(self.as_core(), dt=float(dt))

    def as_core(self, controller: Controller | None = None) -> tuple[float, float, float, str, float, float]:
        """The ``(sample_period, noise_n, threshold_n, measure, latency, signal_cycle)`` tuple the
        core takes, the cycle the ``controller``'s (None: a real-time controller, 0)."""
        cycle = 0.0 if controller is None else controller.cycle
        return (self.sample_period, self.noise_n, self.threshold_n, self.measure, self.latency, cycle)

    def to_dict(self) -> dict[str, Any]:
        """The fields by name, with ``kind = "wrist"`` first (the ``[sensor]`` table)."""
        return {"kind": "wrist", **asdict(self)}
