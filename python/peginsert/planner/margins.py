"""How far a plan's assumptions may be off: its margins on the contact stiffness, the friction
and the contact damping (docs/method.md, "Margins on the assumptions").

The verdict rests on the contact's stiffness and damping, assumptions nobody has measured in
most cells, and on the friction coefficient. For each, the recommended motion is verified in
the closed loop on the nominal part with the quantity scaled by factors ``2**(k/4)`` from
``1 / margin_max_factor`` to :data:`~peginsert.planner.settings.PlannerSettings.margin_max_factor`,
in one batch; then, both ways from the assumed value, every eighth of a step out to the first
unsafe factor, in another. The margin is the interval of values around the
assumption over which the same motion stays safe: a plan can be fragile to a softer contact or
less friction as well as to a stiffer or rougher one. Each case runs at a step that resolves it
(:func:`~peginsert.planner.resolved.simulate_resolved`), so a stiffer contact is never refused as
a margin. A case that does not run is reported as such, not as a force.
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
from peginsert.planner.verify import RowVerdicts, verify_rows
from peginsert.scenario import Scenario
from peginsert.status import Status

__all__ = ["MARGIN_QUANTITIES", "Margin", "plan_margins"]

#: The assumptions whose margins a plan reports: the scenario column each scales, its unit and
#: how reports name it.
MARGIN_QUANTITIES: dict[str, tuple[str, str]] = {
    "contact_stiffness": ("N/m", "contact stiffness"),
    "friction": ("1", "friction"),
    "contact_damping": ("N s/m", "contact damping"),
}

#: Grid of the first pass: factors 2**(k/4); the second pass divides one step in eight.
_STEPS_PER_OCTAVE = 4
_REFINE = 8
#: What an end of the interval says when no unsafe value was found beyond it.
NONE_FOUND = "safe"


@dataclass(frozen=True)
class Margin:
    """The margin of a plan on one assumption: the interval around the assumed value over which
    the recommended motion stays safe.

    Attributes
    ----------
    quantity : str
        A key of :data:`MARGIN_QUANTITIES`.
    assumed : float
        The scenario's value.
    lower, upper : float
        The smallest and the largest value, scanned down and up from the assumed one, at which
        the motion still verified safe: ``lower`` is ``verified_from`` and ``upper`` is ``inf``
        where no unsafe value was found that way; both NaN when it was not safe at the assumed
        value itself.
    resolution : float
        Relative resolution of each end: the true boundaries lie within ``lower / (1 +
        resolution)`` and ``upper * (1 + resolution)``.
    verified_from, verified_up_to : float
        The smallest and the largest value tried.
    status_below, status_above : str
        How the first unsafe run beyond each end failed (``"over_force_limit"``, ``"stalled"``
        or a :class:`~peginsert.Status` name), ``"safe"`` where none was found.
    peak_at_half_n, peak_at_double_n : float
        Verified peak force (the limit's kind, N) at half and twice the assumed value; NaN where
        that run did not finish (``status_at_half`` and ``status_at_double`` say why).
    status_at_half, status_at_double : str
        The run's :class:`~peginsert.Status` name there.
    """

    quantity: str
    assumed: float
    lower: float
    upper: float
    resolution: float
    verified_from: float
    verified_up_to: float
    status_below: str
    status_above: str
    peak_at_half_n: float
    peak_at_double_n: float
    status_at_half: str
    status_at_double: str

    @property
    def unit(self) -> str:
        """The quantity's unit."""
        return MARGIN_QUANTITIES[self.quantity][0]

    @property
    def name(self) -> str:
        """How reports name the quantity."""
        return MARGIN_QUANTITIES[self.quantity][1]

    @property
    def lower_factor(self) -> float:
        """How many times smaller than assumed the quantity may be: ``assumed / lower`` (inf
        where safe down to 0, or where no unsafe value was found below; NaN: not safe)."""
        if math.isnan(self.lower):
            return math.nan
        if self.status_below == NONE_FOUND or self.lower == 0:
            return math.inf
        return self.assumed / self.lower

    @property
    def upper_factor(self) -> float:
        """How many times larger than assumed it may be: ``upper / assumed`` (inf where no
        unsafe value was found above; NaN: not safe)."""
        if math.isnan(self.upper):
            return math.nan
        if math.isinf(self.upper):
            return math.inf
        return self.upper / self.assumed if self.assumed > 0 else math.inf

    @property
    def factor(self) -> float:
        """The margin: the smaller of both ends' factors (NaN: not safe at the assumed value)."""
        return min(self.lower_factor, self.upper_factor)

    def factors_text(self) -> str:
        """Both ends as multiples of the assumed value, ``"0.79x to 1.27x"``: where no unsafe
        value was found beyond an end, the furthest value tried ("-" for an assumed 0 or a plan
        not safe at the assumed value)."""
        if self.assumed <= 0 or math.isnan(self.factor):
            return "-"
        hi = self.verified_up_to if math.isinf(self.upper) else self.upper
        return f"{self.lower / self.assumed:.3g}x to {hi / self.assumed:.3g}x"

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready fields: ``lower`` and ``upper``, each with its ``value``, ``factor`` and
        the ``status`` beyond it; the upper end also under a key with its unit
        (``contact_stiffness_n_per_m``, ``friction``, ``contact_damping_n_s_per_m``)."""
        return {
            _unit_key(self.quantity): _json(self.upper),
            "assumed": self.assumed,
            "factor": _json(self.factor),
            "lower": {"value": _json(self.lower), "factor": _json(self.lower_factor), "status": self.status_below},
            "upper": {"value": _json(self.upper), "factor": _json(self.upper_factor), "status": self.status_above},
            "resolution": self.resolution,
            "verified_from": self.verified_from,
            "verified_up_to": self.verified_up_to,
            "peak_at_half_n": _json(self.peak_at_half_n),
            "peak_at_double_n": _json(self.peak_at_double_n),
            "status_at_half": self.status_at_half,
            "status_at_double": self.status_at_double,
        }


def _unit_key(quantity: str) -> str:
    return {"contact_stiffness": "contact_stiffness_n_per_m", "contact_damping": "contact_damping_n_s_per_m"}.get(
        quantity, quantity
    )


def _json(x: float) -> float | str | None:
    if math.isnan(x):
        return None
    return "inf" if math.isinf(x) else x


def _assumed(s: Scenario, quantity: str) -> float:
    return float(s.row()[SCENARIO_COLUMNS.index(quantity)])


def _verdicts(
    s: Scenario, motion: Motion, quantity: str, values: NDArray[np.float64]
) -> tuple[RowVerdicts, NDArray[np.bool_]]:
    command = motion.commanded
    latest = latest_end(command, 0.0 if s.timing is None else s.timing.max_delay)
    rows = np.tile(s.row(), (values.size, 1))
    rows[:, SCENARIO_COLUMNS.index(quantity)] = values
    v = verify_rows(s, rows, np.zeros(values.size, dtype=np.uint64), command, motion.window_start, latest)
    return v, v.inserted


def _outcome(v: RowVerdicts, i: int) -> str:
    """How run ``i`` fared, in words: ``"safe"``, ``"over_force_limit"``, ``"stalled"`` or the
    name of the status that ended it."""
    status = int(v.status[i])
    if status == Status.OVER_LIMIT or (status == Status.OK and bool(v.over_limit[i])):
        return "over_force_limit"
    if status != Status.OK:
        return Status(status).name.lower()
    return "stalled" if bool(v.stalled[i]) else NONE_FOUND


def margin_of(s: Scenario, motion: Motion, quantity: str) -> Margin:
    """The margin of ``motion`` (verified on ``s``) on ``quantity``, a key of
    :data:`MARGIN_QUANTITIES` (see the module docstring)."""
    assumed = _assumed(s, quantity)
    base = assumed if assumed > 0 else SETTINGS.margin_friction_floor
    top = int(round(_STEPS_PER_OCTAVE * math.log2(SETTINGS.margin_max_factor)))
    factors = 2.0 ** (np.arange(-top, top + 1) / _STEPS_PER_OCTAVE)
    values = base * factors
    if assumed == 0:
        values, factors = np.concatenate([[0.0], values]), np.concatenate([[0.0], factors])
    v, safe = _verdicts(s, motion, quantity, values)
    name = {int(c): Status(int(c)).name.lower() for c in np.unique(v.status)}
    half, double = int(np.argmin(np.abs(factors - 0.5))), int(np.argmin(np.abs(factors - 2.0)))
    at = int(np.argmin(np.abs(factors - 1.0))) if assumed > 0 else 0
    step = 2.0 ** (1.0 / _STEPS_PER_OCTAVE) - 1.0
    failed = _outcome(v, at)
    ends = {"lower": (math.nan, failed), "upper": (math.nan, failed)}
    if safe[at]:
        # Each way from the assumed value, the coarse grid's first unsafe value; then every
        # value from the assumed one out to it at eighths of a step, in one batch: the end is the
        # last safe value before the first unsafe one (a pocket of unsafe values between two
        # safe grid points is found down to the fine step, not only at the interval's edge).
        above = np.flatnonzero(~safe[at:])
        below = np.flatnonzero(~safe[: at + 1][::-1])
        reach = {"upper": int(above[0]) if above.size else 0, "lower": int(below[0]) if below.size else 0}
        sign = {"upper": 1.0, "lower": -1.0}
        fine = {
            end: values[at] * 2.0 ** (sign[end] * np.arange(1, _REFINE * k + 1) / (_REFINE * _STEPS_PER_OCTAVE))
            for end, k in reach.items()
            if k > 0
        }
        if fine:
            fv, fine_safe = _verdicts(s, motion, quantity, np.concatenate(list(fine.values())))
            offset = 0
            for end, f in fine.items():
                k = int(np.flatnonzero(~fine_safe[offset : offset + f.size])[0])
                ends[end] = (float(values[at] if k == 0 else f[k - 1]), _outcome(fv, offset + k))
                offset += f.size
            step = 2.0 ** (1.0 / (_REFINE * _STEPS_PER_OCTAVE)) - 1.0
        if reach["upper"] == 0:
            ends["upper"] = (math.inf, NONE_FOUND)
        if reach["lower"] == 0:
            ends["lower"] = (float(values[0]), NONE_FOUND)
    return Margin(
        quantity=quantity,
        assumed=assumed,
        lower=ends["lower"][0],
        upper=ends["upper"][0],
        resolution=float(step),
        verified_from=float(values[0]),
        verified_up_to=float(values[-1]),
        status_below=ends["lower"][1],
        status_above=ends["upper"][1],
        peak_at_half_n=float(v.peak_force_n[half]),
        peak_at_double_n=float(v.peak_force_n[double]),
        status_at_half=name[int(v.status[half])],
        status_at_double=name[int(v.status[double])],
    )


def plan_margins(s: Scenario, motion: Motion) -> dict[str, Margin]:
    """The margins of ``motion``, verified on ``s``, on every quantity of :data:`MARGIN_QUANTITIES`."""
    return {q: margin_of(s, motion, q) for q in MARGIN_QUANTITIES}
