"""The verifying simulation: a closed-loop insertion with contact, in the Rust core.

The arm's servo holds the insertion pose ``q0`` (where the controller believes the tool is
centred over the hole); the quill follows a :class:`~peginsert.profile.CommandProfile`; the hole
actually sits off by the case's misalignment. Penalty contact between the peg's corners and the
hole's faces pushes the compliant arm aside and the quill back (docs/method.md, "Contact"). A
:class:`~peginsert.trigger.TouchTriggered` command reacts to the wrist sensor
(:class:`~peginsert.sensor.WristSensor`).

Frames: the hole frame has x and y along the hole's sides and z up; depth is measured down from
where the robot believes the hole's top face is (the real face is the case's ``dz`` above it).
Forces are those the hole exerts *on the peg*; ``Fz > 0`` pushes it back out. The hand frame H
turns with the tool.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from peginsert import _core
from peginsert._arrays import as_rows, as_vector
from peginsert.contact import ContactModel
from peginsert.controller import Controller
from peginsert.errors import ParameterError
from peginsert.geometry import Hole, Misalignment, Peg
from peginsert.profile import CommandProfile
from peginsert.progress import record
from peginsert.sensor import WristSensor
from peginsert.status import Status
from peginsert.trigger import Command, TouchTriggered

__all__ = [
    "OUTPUT_FIELDS",
    "PEAK_KINDS",
    "SCENARIO_COLUMNS",
    "Insertion",
    "InsertionBatch",
    "latest_end",
    "scenario_rows",
    "simulate_insertion",
    "simulate_insertion_batch",
]

#: Columns of a scenario row (what a Monte Carlo study samples per case), in order.
SCENARIO_COLUMNS: tuple[str, ...] = tuple(_core.SCENARIO_COLUMNS)
#: Force measures whose peaks the verifier records per phase: ``resultant`` ``|F|`` (N),
#: ``axial`` ``|Fz|`` (N), ``lateral`` ``|(Fx, Fy)|`` (N), ``normal`` the largest normal force of
#: one contact (N), ``yaw_torque`` ``|tau_z|`` (N m), ``sensor_moment`` ``|M|`` at the wrist
#: sensor (N m).
PEAK_KINDS: tuple[str, ...] = tuple(_core.PEAK_KINDS)
#: The verifier's per-case outputs, in order, as the core's table gives them: ``(name, per-case
#: shape, dtype)``, the shape one of ``"sample_vector"`` (S, 3), ``"sample"`` (S,),
#: ``"phase_kinds"`` (P, len(PEAK_KINDS)) and ``"scalar"`` (); the fields of
#: :class:`InsertionBatch` (with a case axis first) and :class:`Insertion` (without), after ``t``.
OUTPUT_FIELDS: tuple[tuple[str, str, str], ...] = tuple(_core.OUTPUT_FIELDS)


def scenario_rows(
    peg: Peg,
    hole: Hole,
    mis: Misalignment,
    *,
    friction: ArrayLike = 0.1,
    servo_stiffness_scale: ArrayLike = 1.0,
    servo_damping_scale: ArrayLike = 1.0,
    contact_stiffness: ArrayLike = ContactModel.stiffness,
    contact_damping: ArrayLike = ContactModel.damping,
) -> NDArray[np.float64]:
    """Scenario rows, shape ``mis.shape + (15,)`` (``(15,)`` for a scalar misalignment), for the
    parts, the misalignment(s) (with the hole's height error ``mis.dz``) and the per-case
    friction coefficient, servo-gain scales and contact stiffness (N/m) and damping (N s/m)
    (broadcast against the misalignment; the contact's default those of :class:`ContactModel`)."""
    shape = mis.shape
    columns = {
        "dx": mis.dx,
        "dy": mis.dy,
        "dyaw": mis.dyaw,
        "dz": mis.dz,
        "peg_width": peg.width,
        "peg_chamfer_width": peg.chamfer_width,
        "peg_chamfer_angle": peg.chamfer_angle,
        "hole_width": hole.width,
        "hole_chamfer_width": hole.chamfer_width,
        "hole_chamfer_angle": hole.chamfer_angle,
        "friction": friction,
        "servo_stiffness_scale": servo_stiffness_scale,
        "servo_damping_scale": servo_damping_scale,
        "contact_stiffness": contact_stiffness,
        "contact_damping": contact_damping,
    }
    return np.stack(
        [np.broadcast_to(np.asarray(columns[c], dtype=np.float64), shape) for c in SCENARIO_COLUMNS], axis=-1
    )


@dataclass(frozen=True)
class InsertionBatch:
    """``N`` verified insertions.

    Per sample (``S`` samples, none when run without ``sample_every``): ``t`` (S,) (s);
    ``force_hand``, ``moment_hand`` (moments about the tip centre), ``sensor_moment`` (at the
    wrist sensor) in the hand frame, and ``pose_hole`` ``(x, y, psi)`` in the hole frame, each
    (N, S, 3); ``depth``, ``depth_cmd``, ``penetration`` (N, S) (m).
    Per case: ``peaks`` (N, P, 6), the peak of each :data:`PEAK_KINDS` measure in each of the
    ``P`` phases ``phase_names`` (NaN for a phase not reached or a case not ok);
    ``final_depth`` (N,) (m); ``first_contact`` (N,) (s, NaN if none); ``detect_time`` (N,)
    (s), the sensor sample that detected the touch a touch-triggered command reacted to (NaN if
    none; the reaction follows as the controller times it,
    :func:`peginsert.controller.reaction_times`); ``steps`` and ``rejected`` (N,), the
    integration steps each case took and (error-controlled) rejected; ``status`` (N,) codes.
    Times are from the start of the simulation.
    """

    t: NDArray[np.float64]
    force_hand: NDArray[np.float64]
    moment_hand: NDArray[np.float64]
    sensor_moment: NDArray[np.float64]
    pose_hole: NDArray[np.float64]
    depth: NDArray[np.float64]
    depth_cmd: NDArray[np.float64]
    penetration: NDArray[np.float64]
    peaks: NDArray[np.float64]
    final_depth: NDArray[np.float64]
    first_contact: NDArray[np.float64]
    detect_time: NDArray[np.float64]
    steps: NDArray[np.uint32]
    rejected: NDArray[np.uint32]
    status: NDArray[np.uint8]
    phase_names: tuple[str, ...]

    def __len__(self) -> int:
        return int(self.status.shape[0])

    def __getitem__(self, i: int) -> Insertion:
        case: dict[str, Any] = {}
        for name, per_case, dtype in OUTPUT_FIELDS:  # the shapes by the core's table
            a = getattr(self, name)[i]
            if per_case == "scalar":
                case[name] = float(a) if dtype == "float64" else int(a)
            else:
                case[name] = np.asarray(a)
        case["status"] = Status(case["status"])
        return Insertion(self.t, **case, phase_names=self.phase_names)

    def take(self, index: ArrayLike) -> InsertionBatch:
        """The cases ``index`` (integers, shape (M,)), in that order, as a batch."""
        i = np.asarray(index, dtype=np.intp)
        rows = {name: np.asarray(getattr(self, name))[i] for name, _, _ in OUTPUT_FIELDS}
        return InsertionBatch(t=self.t, phase_names=self.phase_names, **rows)

    def peak(self, kind: str = "resultant", phase: str | None = None) -> NDArray[np.float64]:
        """Per case, the peak of measure ``kind`` over all phases or in one, shape (N,)."""
        k = _kind_index(kind)
        if phase is None:
            with np.errstate(invalid="ignore"):
                return np.asarray(np.nanmax(self.peaks[:, :, k], axis=1, initial=-np.inf))
        return np.asarray(self.peaks[:, self.phase_names.index(phase), k])


@dataclass(frozen=True)
class Insertion:
    """One verified insertion: the fields of :class:`InsertionBatch` without the case axis."""

    t: NDArray[np.float64]
    force_hand: NDArray[np.float64]
    moment_hand: NDArray[np.float64]
    sensor_moment: NDArray[np.float64]
    pose_hole: NDArray[np.float64]
    depth: NDArray[np.float64]
    depth_cmd: NDArray[np.float64]
    penetration: NDArray[np.float64]
    peaks: NDArray[np.float64]
    final_depth: float
    first_contact: float
    detect_time: float
    steps: int
    rejected: int
    status: Status
    phase_names: tuple[str, ...]

    @property
    def ok(self) -> bool:
        """True when the run reached the end."""
        return self.status is Status.OK

    def peak(self, kind: str = "resultant", phase: str | None = None) -> float:
        """Peak of measure ``kind`` (see :data:`PEAK_KINDS`) over the run or in one phase."""
        k = _kind_index(kind)
        if phase is None:
            values = self.peaks[:, k]
            return float(np.nanmax(values)) if np.isfinite(values).any() else float("nan")
        return float(self.peaks[self.phase_names.index(phase), k])

    def peaks_by_phase(self, kind: str = "resultant") -> dict[str, float]:
        """``{phase: peak}`` of measure ``kind``."""
        k = _kind_index(kind)
        return {name: float(self.peaks[i, k]) for i, name in enumerate(self.phase_names)}


def simulate_insertion(
    robot: _core.Scara,
    q0: ArrayLike,
    scenario: ArrayLike,
    command: Command,
    contact: ContactModel = ContactModel(),
    *,
    sensor: WristSensor | None = None,
    controller: Controller | None = None,
    case_key: int = 0,
    duration: float | None = None,
    dt: float = 1e-4,
    sample_every: int | None = 10,
    force_scale: float = 100.0,
) -> Insertion:
    """Verify one insertion: ``robot`` holding ``q0`` (rad), the scenario row ``scenario``
    (shape (15,), see :func:`scenario_rows`), the quill following ``command``; ``contact``
    gives the friction regularisation and the sensor height (the row, the contact stiffness
    and damping).

    Parameters
    ----------
    command : CommandProfile or TouchTriggered
        The quill's command; a touch-triggered one needs ``sensor``.
    sensor : WristSensor, optional
        The wrist sensor touch-triggered commands react to.
    controller : Controller, optional
        When the robot reacts to the sensor's signal (its cycle; the stop is in the command):
        default, as the signal arrives (``Controller("realtime")``).
    case_key : int, default 0
        Key of the case's sensor noise (an unsigned 64-bit integer): the noise of every sample
        derives from it and the sample's index alone.
    duration : float, optional
        Simulated time (s); default: the command's latest end plus 0.05 s.
    dt : float, default 1e-4
        RK4 step (s); a step that does not resolve the contact and servo modes gives
        ``Status.DT_TOO_COARSE``.
    sample_every : int or None, default 10
        Steps between recorded samples; ``None`` records only the per-case summaries.
    force_scale : float, default 100
        A force level (N) for the step-size check of the friction regularisation (use the force
        limit).

    Returns
    -------
    Insertion
        Identical, bit for bit, to the same case inside :func:`simulate_insertion_batch`.
    """
    rows = as_vector(scenario, "scenario", len(SCENARIO_COLUMNS))[None, :]
    return simulate_insertion_batch(
        robot,
        q0,
        rows,
        [command],
        contact,
        sensor=sensor,
        controller=controller,
        case_keys=np.array([case_key], dtype=np.uint64),
        duration=duration,
        dt=dt,
        sample_every=sample_every,
        force_scale=force_scale,
    )[0]


def simulate_insertion_batch(
    robot: _core.Scara,
    q0: ArrayLike,
    scenarios: ArrayLike,
    commands: list[Command],
    contact: ContactModel = ContactModel(),
    *,
    command_ids: ArrayLike | None = None,
    sensor: WristSensor | None = None,
    controller: Controller | None = None,
    case_keys: ArrayLike | None = None,
    duration: float | None = None,
    dt: float = 1e-4,
    sample_every: int | None = None,
    force_scale: float = 100.0,
    abort_above: tuple[str, float] | None = None,
    tolerances: tuple[float, float, float] | None = None,
    threads: int | None = None,
    reacted_end: tuple[str, float] | None = None,
) -> InsertionBatch:
    """Verify ``N`` insertions in one Rust call, GIL released: case ``i`` is scenario row
    ``scenarios[i]`` following ``commands[command_ids[i]]`` (default: all the first), its sensor
    noise keyed by ``case_keys[i]`` (uint64, shape (N,); default: all 0).

    ``scenarios`` has shape (N, 15) (see :data:`SCENARIO_COLUMNS`); the commands
    (:class:`~peginsert.profile.CommandProfile` or
    :class:`~peginsert.trigger.TouchTriggered`) must share their phase names. Other
    parameters as :func:`simulate_insertion`; ``threads=None`` uses every core. Each case is
    identical, bit for bit, to the case run alone. ``abort_above = (kind, level)`` stops a case as
    soon as its peak of that :data:`PEAK_KINDS` measure passes ``level`` (status
    ``Status.OVER_LIMIT``, its peaks so far kept): for searches that need only the verdict.
    ``tolerances = (rtol, atol, force_tol)`` takes error-controlled steps
    (:class:`~peginsert.integrator.ErrorControl`; ``dt`` is then the first step and the base of
    the samples); None: the fixed step ``dt``. ``reacted_end = ("finish", s)`` stops a case that
    reacted to a touch ``s`` seconds after its finish move comes to rest, ``("crossing", s)``
    ``s`` seconds after its crossing ends (its outputs are those of the case run until then, its
    samples after it NaN); None (default): every case runs for ``duration``.
    """
    if not isinstance(robot, _core.Scara):
        raise ParameterError("robot", type(robot).__name__, "a peginsert.Scara")
    if not commands or not all(isinstance(p, (CommandProfile, TouchTriggered)) for p in commands):
        raise ParameterError("commands", commands, "a non-empty list of CommandProfile or TouchTriggered")
    if sensor is not None and not isinstance(sensor, WristSensor):
        raise ParameterError("sensor", type(sensor).__name__, "a peginsert.sensor.WristSensor or None")
    if controller is not None and not isinstance(controller, Controller):
        raise ParameterError("controller", type(controller).__name__, "a peginsert.controller.Controller or None")
    names = commands[0].phase_names
    for i, p in enumerate(commands):
        if p.phase_names != names:
            raise ParameterError(f"commands[{i}].phase_names", p.phase_names, f"{names}, like commands[0]")
    if sensor is not None:
        sensor.check_step(dt)
    rows = as_rows(scenarios, "scenarios", len(SCENARIO_COLUMNS))
    n = rows.shape[0]
    ids = np.zeros(n, dtype=np.int64) if command_ids is None else np.ascontiguousarray(command_ids, dtype=np.int64)
    if ids.shape != (n,):
        raise ParameterError("command_ids", ids.shape, f"({n},), one per scenario")
    keys = np.zeros(n, dtype=np.uint64) if case_keys is None else _unsigned_keys(case_keys)
    if keys.shape != (n,):
        raise ParameterError("case_keys", keys.shape, f"({n},), one per scenario")
    for field, count in (("sample_every", sample_every), ("threads", threads)):
        if count is not None and (isinstance(count, bool) or not isinstance(count, (int, np.integer)) or count < 1):
            raise ParameterError(field, count, "an integer >= 1 or None")
    abort = None
    if abort_above is not None:
        if not (isinstance(abort_above, tuple) and len(abort_above) == 2):
            raise ParameterError(
                "abort_above", abort_above, f"a pair (kind, level N), kind one of {', '.join(PEAK_KINDS)}"
            )
        if abort_above[0] not in PEAK_KINDS:
            raise ParameterError("abort_above[0]", abort_above[0], f"one of {', '.join(PEAK_KINDS)}")
        abort = (_kind_index(abort_above[0]), float(abort_above[1]))
    if reacted_end is not None:
        ok = isinstance(reacted_end, tuple) and len(reacted_end) == 2 and reacted_end[0] in ("finish", "crossing")
        if not ok:
            raise ParameterError("reacted_end", reacted_end, "('finish' or 'crossing', seconds >= 0) or None")
        after = float(reacted_end[1])
        if not (math.isfinite(after) and after >= 0.0):
            raise ParameterError("reacted_end[1]", reacted_end[1], "finite and >= 0 (s)")
        reacted_end = (str(reacted_end[0]), after)
    if duration is None:
        delay = 0.0 if sensor is None else sensor.latency + (0.0 if controller is None else controller.cycle)
        duration = max(latest_end(p, delay) for p in commands) + 0.05
    out: dict[str, Any] = _core.simulate_insertion(
        robot,
        as_vector(q0, "q0", 3),
        rows,
        [(p.as_core(), None) if isinstance(p, CommandProfile) else p.as_core() for p in commands],
        ids,
        keys,
        friction_velocity=contact.friction_velocity,
        sensor_height=contact.sensor_height,
        force_scale=float(force_scale),
        duration=float(duration),
        dt=float(dt),
        sensor_=None if sensor is None else sensor.as_core(controller),
        abort=abort,
        tolerances=tolerances,
        sample_every=sample_every,
        threads=threads,
        reacted_end=reacted_end,
    )
    record(n, float(duration), float(dt))
    return InsertionBatch(phase_names=names, **out)


def latest_end(command: Command, max_delay: float) -> float:
    """The latest profile time (s) at which ``command`` can still be moving: a profile's end, or
    a touch-triggered command's latest end with the longest delay ``max_delay`` (s) from the
    detecting sample to the reaction."""
    return command.end_time if isinstance(command, CommandProfile) else command.latest_end(max_delay)


def _unsigned_keys(case_keys: ArrayLike) -> NDArray[np.uint64]:
    """``case_keys`` as unsigned 64-bit integers; a negative, fractional or non-numeric key is
    a named error rather than numpy's overflow."""
    a = np.asarray(case_keys)
    if a.dtype == np.uint64:
        return np.ascontiguousarray(a)
    if a.dtype.kind not in "iu" or (a.size and int(a.min()) < 0):
        raise ParameterError(
            "case_keys", case_keys if a.size <= 4 else f"array of {a.dtype}", "unsigned 64-bit integers"
        )
    return np.ascontiguousarray(a, dtype=np.uint64)


def _kind_index(kind: str) -> int:
    try:
        return PEAK_KINDS.index(kind)
    except ValueError:
        raise ParameterError("kind", kind, f"one of {', '.join(PEAK_KINDS)}") from None
