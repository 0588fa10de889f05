"""How far a plan's assumptions may be off: its margins on the contact stiffness and friction
(docs/method.md, "Margins on the assumptions").

The verdict rests on the contact stiffness, an assumption nobody has measured in most cells, and
on the friction coefficient. For each, the recommended motion is verified in the closed loop on
the nominal part with the quantity scaled by factors ``2**(k/4)`` from 1/2 to
:data:`~peginsert.planner.settings.PlannerSettings.margin_max_factor`, in one batch; then between
the last safe and the first unsafe factor at eighths of that step, in another. Each case runs at a
step that resolves it (:func:`~peginsert.planner.resolved.simulate_resolved`), so a stiffer
contact is never refused as a margin. A case that still does not run is reported as such, not as
a force.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from peginsert.insertion import SCENARIO_COLUMNS, latest_end
from peginsert.planner.results import Motion
from peginsert.planner.settings import SETTINGS
from peginsert.planner.verify import verify_rows
from peginsert.scenario import Scenario
from peginsert.status import Status

__all__ = ["MARGIN_QUANTITIES", "Margin", "plan_margins"]

#: The assumptions whose margins a plan reports: quantity, unit, the scenario value it scales.
MARGIN_QUANTITIES: dict[str, str] = {"contact_stiffness": "N/m", "friction": "1"}

#: Grid of the first pass: factors 2**(k/4); the second pass divides one step in eight.
_STEPS_PER_OCTAVE = 4
_REFINE = 8


@dataclass(frozen=True)
class Margin:
    """The margin of a plan on one assumption.

    Attributes
    ----------
    quantity : str
        ``"contact_stiffness"`` (N/m) or ``"friction"`` (dimensionless).
    assumed : float
        The scenario's value.
    safe_up_to : float
        The largest value (scanned up from the assumed one) at which the recommended motion still
        verified safe; ``inf`` when it was safe up to ``verified_up_to``; NaN when it was not
        safe at the assumed value itself.
    factor : float
        ``safe_up_to / assumed``.
    resolution : float
        Relative resolution of ``safe_up_to``: the true boundary lies below
        ``safe_up_to * (1 + resolution)``.
    verified_up_to : float
        The largest value tried.
    peak_at_half_n, peak_at_double_n : float
        Verified peak force (the limit's kind, N) at half and twice the assumed value; NaN where
        that run did not finish (``status_at_half`` and ``status_at_double`` say why).
    status_at_half, status_at_double : str
        The run's :class:`~peginsert.Status` name there.
    """

    quantity: str
    assumed: float
    safe_up_to: float
    factor: float
    resolution: float
    verified_up_to: float
    peak_at_half_n: float
    peak_at_double_n: float
    status_at_half: str
    status_at_double: str

    @property
    def unit(self) -> str:
        """The quantity's unit."""
        return MARGIN_QUANTITIES[self.quantity]

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready fields; the safe limit also under a key with its unit
        (``contact_stiffness_n_per_m``, ``friction``)."""
        key = "contact_stiffness_n_per_m" if self.quantity == "contact_stiffness" else self.quantity
        return {
            key: _json(self.safe_up_to),
            "assumed": self.assumed,
            "factor": _json(self.factor),
            "resolution": self.resolution,
            "verified_up_to": self.verified_up_to,
            "peak_at_half_n": _json(self.peak_at_half_n),
            "peak_at_double_n": _json(self.peak_at_double_n),
            "status_at_half": self.status_at_half,
            "status_at_double": self.status_at_double,
        }

    @classmethod
    def from_dict(cls, quantity: str, d: dict[str, Any]) -> Margin:
        """The margin :meth:`to_dict` wrote for ``quantity``."""
        key = "contact_stiffness_n_per_m" if quantity == "contact_stiffness" else quantity
        return cls(
            quantity,
            float(d["assumed"]),
            _unjson(d[key]),
            _unjson(d["factor"]),
            float(d["resolution"]),
            float(d["verified_up_to"]),
            _unjson(d["peak_at_half_n"]),
            _unjson(d["peak_at_double_n"]),
            str(d["status_at_half"]),
            str(d["status_at_double"]),
        )


def _unjson(x: float | str | None) -> float:
    return math.nan if x is None else math.inf if x == "inf" else float(x)


def _json(x: float) -> float | str | None:
    if math.isnan(x):
        return None
    return "inf" if math.isinf(x) else x


def _assumed(s: Scenario, quantity: str) -> float:
    return s.contact.stiffness if quantity == "contact_stiffness" else s.friction


def _verdicts(s: Scenario, motion: Motion, quantity: str, values: NDArray[np.float64]) -> tuple[Any, NDArray[np.bool_]]:
    command = motion.commanded
    latest = latest_end(command, 0.0 if s.timing is None else s.timing.max_delay)
    rows = np.tile(s.row(), (values.size, 1))
    rows[:, SCENARIO_COLUMNS.index(quantity)] = values
    v = verify_rows(s, rows, np.zeros(values.size, dtype=np.uint64), command, motion.window_start, latest)
    return v, v.inserted


def margin_of(s: Scenario, motion: Motion, quantity: str) -> Margin:
    """The margin of ``motion`` (verified on ``s``) on ``quantity``, a key of
    :data:`MARGIN_QUANTITIES` (see the module docstring)."""
    assumed = _assumed(s, quantity)
    base = assumed if assumed > 0 else SETTINGS.margin_friction_floor
    top = int(round(_STEPS_PER_OCTAVE * math.log2(SETTINGS.margin_max_factor)))
    exponents = np.arange(-_STEPS_PER_OCTAVE, top + 1)
    factors = 2.0 ** (exponents / _STEPS_PER_OCTAVE)
    values = base * factors
    if assumed == 0:
        values = np.concatenate([[0.0], values])
        factors = np.concatenate([[0.0], factors])
    v, safe = _verdicts(s, motion, quantity, values)
    name = {int(c): Status(int(c)).name.lower() for c in np.unique(v.status)}
    half, double = int(np.argmin(np.abs(factors - 0.5))), int(np.argmin(np.abs(factors - 2.0)))
    at = int(np.argmin(np.abs(factors - 1.0))) if assumed > 0 else 0
    step = 2.0 ** (1.0 / _STEPS_PER_OCTAVE) - 1.0
    if not safe[at]:
        safe_up_to = math.nan
    else:
        unsafe = np.flatnonzero(~safe[at:])
        if unsafe.size == 0:
            safe_up_to = math.inf
        else:
            last, first = at + int(unsafe[0]) - 1, at + int(unsafe[0])
            fine = values[last] * (values[first] / values[last]) ** (np.arange(1, _REFINE) / _REFINE)
            _, fine_safe = _verdicts(s, motion, quantity, fine)
            bad = np.flatnonzero(~fine_safe)
            k = int(bad[0]) if bad.size else _REFINE - 1
            safe_up_to = float(values[last] if k == 0 else fine[k - 1])
            step = (values[first] / values[last]) ** (1.0 / _REFINE) - 1.0
    factor = safe_up_to / assumed if assumed > 0 else (math.inf if safe_up_to > 0 else math.nan)  # NaN stays NaN
    return Margin(
        quantity=quantity,
        assumed=assumed,
        safe_up_to=safe_up_to,
        factor=factor,
        resolution=float(step),
        verified_up_to=float(values[-1]),
        peak_at_half_n=float(v.peak_force_n[half]),
        peak_at_double_n=float(v.peak_force_n[double]),
        status_at_half=name[int(v.status[half])],
        status_at_double=name[int(v.status[double])],
    )


def plan_margins(s: Scenario, motion: Motion) -> dict[str, Margin]:
    """The margins of ``motion``, verified on ``s``, on every quantity of :data:`MARGIN_QUANTITIES`."""
    return {q: margin_of(s, motion, q) for q in MARGIN_QUANTITIES}
