"""The robot's controller: when it reacts to the wrist sensor's touch signal and how it moves
then, the ``[controller]`` table of a scenario (docs/method.md, "The controller's timing").

Two kinds:

- ``"vplus"`` (Adept V+, the library robots' controller): a digital input is seen at the
  controller's next major cycle, ``signal_cycle`` seconds apart (16 ms); the ticks' phase against
  the motion differs from part to part, so it is drawn per case from the case's key, uniform over
  the cycle, like the sensor's noise (the Rust core's ``WristSensor::reaction_time``).
  ``REACTI`` stops the robot at the quill's deceleration, and the reaction's moves start from
  rest where it stopped.
- ``"realtime"``: a controller with a streaming interface (an external control loop at 1 kHz or
  faster) that reacts as the signal arrives, the sensor's ``latency`` after the detecting sample,
  and changes speed without stopping.

What the model leaves out: V+'s trajectory generator (each move is a trapezoid at the program's
speed and the quill's acceleration, and moves blend as continuous path); jitter of the sensor's
output within a cycle; the servo's own delay, which the robot's dynamics already hold.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from peginsert import _core
from peginsert.errors import ParameterError
from peginsert.sensor import WristSensor

__all__ = ["CONTROLLER_KINDS", "VPLUS_SIGNAL_CYCLE", "Controller", "Timing", "reaction_times"]

#: What a controller can be: Adept V+ (a major cycle, a stop on the signal) or a real-time one.
CONTROLLER_KINDS: tuple[str, ...] = ("vplus", "realtime")
#: The V+ major cycle (s): V+ Language User's Guide, "the system checks for signals at each major
#: cycle" (16 ms).
VPLUS_SIGNAL_CYCLE: float = 0.016
#: Longest signal cycle accepted (s): a slower controller reacts after the chamfer crossing.
_MAX_CYCLE = 0.1


@dataclass(frozen=True)
class Controller:
    """The robot controller's reaction to the touch signal.

    Attributes
    ----------
    kind : {"vplus", "realtime"}, default "vplus"
        ``vplus``: the signal is seen at the next major cycle and the robot stops before the
        reaction's moves; ``realtime``: the reaction comes as the signal arrives, without a stop.
    signal_cycle : float, default 0.016 for vplus, 0 for realtime
        The time between the controller's checks of a digital input (s): ``vplus`` only, > 0 and
        at most 0.1 s.
    """

    kind: str = "vplus"
    signal_cycle: float | None = None

    def __post_init__(self) -> None:
        if self.kind not in CONTROLLER_KINDS:
            raise ParameterError("controller.kind", self.kind, f"one of {', '.join(CONTROLLER_KINDS)}")
        v = self.signal_cycle
        if self.kind == "realtime":
            if v not in (None, 0, 0.0):
                raise ParameterError("controller.signal_cycle", v, 'absent with kind = "realtime" (it has no cycle)')
            object.__setattr__(self, "signal_cycle", 0.0)
            return
        if v is None:
            v = VPLUS_SIGNAL_CYCLE
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or not 0 < v <= _MAX_CYCLE:
            raise ParameterError("controller.signal_cycle", v, f"finite, > 0 and <= {_MAX_CYCLE:g} (s)")
        object.__setattr__(self, "signal_cycle", float(v))

    @property
    def cycle(self) -> float:
        """The signal cycle (s): 0 for a real-time controller."""
        return float(self.signal_cycle or 0.0)

    @property
    def stops(self) -> bool:
        """Whether the robot stops on the signal before the reaction's moves (V+'s ``REACTI``)."""
        return self.kind == "vplus"

    def timing(self, sensor: WristSensor) -> Timing:
        """The reaction's timing with ``sensor``."""
        return Timing(sensor.latency, sensor.latency + self.cycle, self.stops)

    def to_dict(self) -> dict[str, Any]:
        """The fields by name (the ``[controller]`` table)."""
        return {"kind": self.kind} | ({"signal_cycle": self.cycle} if self.kind == "vplus" else {})

    def describe(self, sensor: WristSensor | None = None) -> str:
        """One line for reports: the kind, its cycle and, with a sensor, the reaction delay range."""
        if self.kind == "vplus":
            text = f"Adept V+: a signal is seen at the next {1e3 * self.cycle:g} ms major cycle, REACTI stops the robot"
        else:
            text = "real-time: reacts as the signal arrives, without stopping"
        if sensor is not None:
            t = self.timing(sensor)
            text += (
                f"; reaction {1e3 * t.min_delay:g}-{1e3 * t.max_delay:g} ms after the detecting sample"
                if t.max_delay > t.min_delay
                else f"; reaction {1e3 * t.min_delay:g} ms after the detecting sample"
            )
        return text


@dataclass(frozen=True)
class Timing:
    """When a touch-triggered command reacts and how: derived from the sensor and the controller.

    Attributes
    ----------
    min_delay, max_delay : float
        The shortest and longest time from the detecting sample to the reaction (s).
    stops : bool
        The robot brakes to rest at the quill's deceleration before the reaction's moves.
    """

    min_delay: float
    max_delay: float
    stops: bool


def reaction_times(
    sensor: WristSensor, controller: Controller, detect_time: ArrayLike, case_keys: ArrayLike, *, dt: float
) -> NDArray[np.float64]:
    """When the controller reacts to touches detected at ``detect_time`` (s, shape (N,), each
    case's simulated clock; NaN: no touch, giving NaN) in the cases keyed ``case_keys`` (uint64,
    shape (N,)): the times the Rust core schedules the reactions at, bit for bit."""
    t = np.ascontiguousarray(detect_time, dtype=np.float64).ravel()
    keys = np.ascontiguousarray(case_keys, dtype=np.uint64).ravel()
    if keys.shape != t.shape:
        raise ParameterError("case_keys", keys.shape, f"{t.shape}, one per detect_time")
    return np.asarray(_core.reaction_times(sensor.as_core(controller), t, keys, dt=float(dt)), dtype=np.float64)
