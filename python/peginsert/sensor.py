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

__all__ = ["MEASURES", "MIN_THRESHOLD_TO_NOISE", "SENSOR_KINDS", "WristSensor"]

#: What a sensor can be: ``"none"`` (no sensor: unguarded plans only) or ``"wrist"``.
SENSOR_KINDS: tuple[str, ...] = ("none", "wrist")
#: What the threshold bounds: the resultant contact force or its axial component.
MEASURES: tuple[str, ...] = ("resultant", "axial")
#: The smallest ``threshold_n / noise_n`` accepted: below it the noise alone triggers (with
#: noise sigma on three components a sample exceeds 5 sigma with probability about 1.5e-5).
MIN_THRESHOLD_TO_NOISE: float = float(_core.MIN_THRESHOLD_TO_NOISE)
#: Longest sample period or latency accepted (s): a controller slower than this reacts after the
#: chamfer crossing is over.
_MAX_PERIOD = 0.1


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
        for name, lo_open, hi in (
            ("sample_period", True, _MAX_PERIOD),
            ("noise_n", False, math.inf),
            ("threshold_n", True, math.inf),
            ("latency", True, _MAX_PERIOD),
        ):
            v = getattr(self, name)
            bad = isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v)
            if not bad:
                bad = (v <= 0 if lo_open else v < 0) or v > hi
            if bad:
                rng = ("> 0" if lo_open else ">= 0") + (f" and <= {hi:g}" if math.isfinite(hi) else "")
                unit = "N" if name.endswith("_n") else "s"
                raise ParameterError(f"sensor.{name}", v, f"finite, {rng} ({unit})")
            object.__setattr__(self, name, float(v))
        if self.measure not in MEASURES:
            raise ParameterError("sensor.measure", self.measure, f"one of {', '.join(MEASURES)}")
        if not self.threshold_n > MIN_THRESHOLD_TO_NOISE * self.noise_n:
            raise ParameterError(
                "sensor.threshold_n",
                self.threshold_n,
                f"> {MIN_THRESHOLD_TO_NOISE:g} x noise_n = {MIN_THRESHOLD_TO_NOISE * self.noise_n:g} (N): "
                "a threshold this close to the noise triggers on noise alone",
            )

    def check_step(self, dt: float) -> None:
        """Refuse a sample period that is not a whole number of steps of ``dt`` (s), or a latency
        shorter than one step: :class:`~peginsert.ParameterError` naming the field."""
        ratio = self.sample_period / dt
        if round(ratio) < 1 or abs(ratio - round(ratio)) > 1e-6 * round(ratio):
            raise ParameterError(
                "sensor.sample_period", self.sample_period, f"a whole number of simulation steps (dt = {dt:g} s)"
            )
        if self.latency < dt * (1 - 1e-9):
            raise ParameterError("sensor.latency", self.latency, f">= the simulation step dt = {dt:g} (s)")

    def as_core(self, controller: Controller | None = None) -> tuple[float, float, float, str, float, float]:
        """The ``(sample_period, noise_n, threshold_n, measure, latency, signal_cycle)`` tuple the
        core takes, the cycle the ``controller``'s (None: a real-time controller, 0)."""
        cycle = 0.0 if controller is None else controller.cycle
        return (self.sample_period, self.noise_n, self.threshold_n, self.measure, self.latency, cycle)

    def to_dict(self) -> dict[str, Any]:
        """The fields by name, with ``kind = "wrist"`` first (the ``[sensor]`` table)."""
        return {"kind": "wrist", **asdict(self)}
