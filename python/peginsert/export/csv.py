"""The time-stamped plan (``--csv``): the command and its verification, one row per sample."""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from os import PathLike

import numpy as np
from numpy.typing import NDArray

from peginsert.errors import ParameterError
from peginsert.export.summary import trigger_dict
from peginsert.files import atomic_output
from peginsert.planner import Motion, Plan
from peginsert.scenario import Scenario

__all__ = ["CSV_COLUMNS", "MOTIONS", "write_motion_csv", "write_plan_csv"]

#: Columns of :func:`write_plan_csv`, in order.
CSV_COLUMNS: tuple[str, ...] = (
    "t_s",
    "phase",
    "depth_cmd_m",
    "speed_cmd_mps",
    "speed_percent",
    "depth_m",
    "force_x_n",
    "force_y_n",
    "force_z_n",
    "force_resultant_n",
    "moment_z_nm",
    "event",
)
#: Motions of a plan that the CSV can export, by their :class:`~peginsert.planner.Plan` field.
MOTIONS: tuple[str, ...] = ("varying", "segments", "baseline")


def write_plan_csv(plan: Plan, path: str | PathLike[str], *, motion: str = "varying", step: float = 1e-3) -> None:
    """:func:`write_motion_csv` of one of a plan's motions (``"varying"``, ``"segments"`` or
    ``"baseline"``; ``ParameterError`` on ``"motion"`` when the plan has no such motion)."""
    write_motion_csv(plan.scenario, _pick_motion(plan, motion), path, step=step)


def write_motion_csv(
    scenario: Scenario,
    m: Motion,
    path: str | PathLike[str],
    *,
    header: Sequence[str] = (),
    step: float = 1e-3,
) -> None:
    """Write the time-stamped plan: one row per command sample, from the start of the motion
    (t = 0, at rest at the start height) to its end (the cycle time).

    Parameters
    ----------
    scenario : Scenario
        The cell the motion was verified in.
    m : Motion
        The verified motion.
    path : str or path-like
        The CSV file to write (UTF-8: the ``header`` lines, each starting ``#``; a header row;
        then the samples). Read it with ``pandas.read_csv(path, comment="#")``.
    header : sequence of str
        What the file holds (the form, its verdicts, where it came from), as ``#`` lines.
    step : float, default 1e-3
        Sample spacing (s); every knot of the command (where its speed or acceleration changes)
        and every phase boundary is added, and the last row is at the cycle time.

    Notes
    -----
    Columns :data:`CSV_COLUMNS`: ``t_s`` profile time (s, written exactly: at a knot the
    command's speed may jump, and the row gives the speed from the knot on); ``phase``, the
    phase running at that time (from a phase boundary on, the next phase); ``depth_cmd_m``,
    ``speed_cmd_mps``, ``speed_percent`` the command (m, m/s, % of full speed); then, inside the
    verification window (empty outside it, and where the verifying run failed), interpolated
    from the verification's samples: the tip's ``depth_m``, the contact force on the peg in the
    hand frame ``force_x_n``, ``force_y_n``, ``force_z_n`` (``Fz > 0`` pushes the peg back out),
    its magnitude ``force_resultant_n``, and the yaw moment about the tip centre
    ``moment_z_nm``. The samples are 1 ms apart; peaks between them can exceed the interpolated
    values (the verified peaks are in the plan's JSON). ``event`` marks, on rows of their own,
    what a touch-triggered plan's controller does: where the guard starts (its speed, the
    threshold), the verified first contact, the detecting sample and the reaction (what follows
    it); empty elsewhere.

    Raises
    ------
    ParameterError
        On ``"step"`` when it is not finite and > 0.
    """
    if not (isinstance(step, (int, float)) and math.isfinite(step) and step > 0):
        raise ParameterError("step", step, "finite and > 0 (s)")
    end = m.cycle_time_s
    grid = np.arange(0.0, end, float(step))
    knots = m.profile.knots[:, 0]
    marks = np.asarray([e for e in m.profile.phase_ends if e <= end], dtype=np.float64)
    events = _events(scenario, m)
    t = np.unique(np.concatenate([grid, knots[knots <= end], marks, list(events), [end]]))
    z_cmd, v_cmd = m.profile.sample(t)
    full = scenario.robot.quill_full_speed
    ver = m.verification
    t_ver = ver.t + m.window_start
    inside = (t >= t_ver[0]) & (t <= t_ver[-1]) if t_ver.size else np.zeros(t.shape, dtype=bool)
    f = ver.force_hand
    measured = {
        "depth_m": ver.depth,
        "force_x_n": f[:, 0] if f.size else f,
        "force_y_n": f[:, 1] if f.size else f,
        "force_z_n": f[:, 2] if f.size else f,
        "force_resultant_n": np.linalg.norm(f, axis=1) if f.size else np.zeros(0),
        "moment_z_nm": ver.moment_hand[:, 2] if ver.moment_hand.size else np.zeros(0),
    }
    series = {k: _interp(t, t_ver, v) for k, v in measured.items()}
    with atomic_output(path, newline="") as fh:
        for line in header:
            fh.write(f"# {line}\n")
        w = csv.writer(fh)
        w.writerow(CSV_COLUMNS)
        for i in range(t.size):
            row = [
                repr(float(t[i])),
                m.profile.phase_at(float(t[i])),
                _fmt(z_cmd[i]),
                _fmt(v_cmd[i]),
                _fmt(100 * v_cmd[i] / full),
            ]
            row += [_fmt(series[k][i]) if inside[i] else "" for k in CSV_COLUMNS[5:-1]]
            row.append(events.get(float(t[i]), ""))
            w.writerow(row)


def _events(scenario: Scenario, m: Motion) -> dict[float, str]:
    """Profile time -> what a touch-triggered motion's controller does then (empty for an
    unguarded one)."""
    trig = trigger_dict(scenario, m)
    if trig is None:
        return {}
    c = m.command
    assert c is not None
    out = {
        float(c.arm_from): (
            f"guard: {1e3 * trig['guard_speed_mps']:.4g} mm/s, stop on {trig['measure']} force > {trig['threshold_n']:g} N "
            f"(armed until {c.arm_until:.4f} s)"
        )
    }
    if trig["first_contact_s"] is not None:
        out[float(trig["first_contact_s"])] = "touch: first contact"
    if trig["detect_s"] is not None:
        out[float(trig["detect_s"])] = f"detect: the sample over {trig['threshold_n']:g} N"
        out[float(trig["react_s"])] = (
            f"react: crossing {1e3 * trig['crossing']['descent_m']:.4g} mm in {1e3 * trig['crossing']['duration_s']:.4g} ms, "
            f"then {1e3 * trig['finish_speed_mps']:.4g} mm/s to {1e3 * trig['final_depth_m']:.4g} mm"
        )
    return {t: e for t, e in out.items() if 0.0 <= t <= m.cycle_time_s}


def _pick_motion(plan: Plan, motion: str) -> Motion:
    if motion not in MOTIONS:
        raise ParameterError("motion", motion, f"one of {', '.join(MOTIONS)}")
    m: Motion | None = getattr(plan, motion)
    if m is None:
        raise ParameterError("motion", motion, f"a motion the plan has (plan.{motion} is None: {plan.verdict})")
    return m


def _interp(t: NDArray[np.float64], t_s: NDArray[np.float64], v: NDArray[np.float64]) -> NDArray[np.float64]:
    if t_s.size == 0 or v.size == 0:
        return np.full(t.shape, np.nan)
    return np.asarray(np.interp(t, t_s, v), dtype=np.float64)


def _fmt(x: float) -> str:
    """A CSV value: 10 significant digits; empty for NaN."""
    v = float(x)
    return f"{v:.10g}" if math.isfinite(v) else ""
