"""The report: the results table, the summary against the targets, and the JSON figures."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from response_bench.harness import QUIET_CORES, Row
from response_bench.workload import N_STEPS, N_TRAJ, TARGET_PER_CORE, TARGET_SPEEDUP, TOL_MUJOCO, TOL_NUMPY


def fmt_row(r: Row) -> str:
    flag = {True: "yes", False: "NO", None: "-"}[r.correct]
    err = f"{r.rel_err:.1e}" if r.rel_err is not None else "-"
    other = f"{r.other_load:.2f}" if r.other_load is not None else "-"
    return (
        f"| {r.name:<37} | {r.threads:>3} | {r.n_traj:>6} | {r.best:8.3f} | {100 * r.spread:5.1f}% "
        f"| {r.steps_per_s:12.3e} | {r.per_core:9.3e} | {flag:<3} | {err:>7} | {other:>5} |"
    )


@dataclass(frozen=True)
class Findings:
    """The figures beside the rows: the 2-thread speed-up, the fixed cost of a call (s, by
    thread count), peginsert's own relative change when dt is halved, MuJoCo's mass-matrix
    relative error (None without MuJoCo) and whether MuJoCo ran."""

    speedup: float
    fixed: dict[int, float]
    dt_sensitivity: float
    m_err: float | None
    mujoco_status: str


HEADER = (
    "| run                                   | thr |   traj | best (s) | spread "
    "| traj-steps/s |  per core | ok  | rel err | other |\n"
    "|---------------------------------------|-----|--------|----------|--------"
    "|--------------|-----------|-----|---------|-------|"
)


def print_summary(
    rows: list[Row],
    found: Findings,
    *,
    load_end: tuple[float, float, float],
    wall: Callable[[], float],
) -> None:
    """Prints the table, the targets, the comparisons, the fixed cost, the checks and the
    warnings; ``wall()`` gives the run's wall time so far (s), read last."""
    print()
    print(HEADER)
    for r in rows:
        print(fmt_row(r))
    print()
    per_core = rows[0].per_core
    print(
        f"peginsert per core (1 thread): {per_core:.3e} traj-steps/s "
        f"(target >= {TARGET_PER_CORE:.0e}: {'met' if per_core >= TARGET_PER_CORE else 'NOT MET'})"
    )
    print(
        f"peginsert 2-thread speed-up:   {found.speedup:.2f}x "
        f"(target >= {TARGET_SPEEDUP}: {'met' if found.speedup >= TARGET_SPEEDUP else 'NOT MET'})"
    )
    for r in rows[2:]:
        print(f"peginsert (1 thread) vs {r.name} ({r.threads} thr): {per_core / r.per_core:8.1f}x per core")
    for threads, row in zip((1, 2), rows[:2]):
        kernel = N_TRAJ * (N_STEPS - 1) / (row.best - found.fixed[threads]) / threads
        print(
            f"peginsert fixed cost of a {N_TRAJ}-case call (1 step), threads={threads}: {1e3 * found.fixed[threads]:.1f} ms "
            f"= {100 * found.fixed[threads] / row.best:.0f}% of the run; the other steps: {kernel:.3e} per core"
        )
    print(
        f"tolerances: numpy {TOL_NUMPY:.0e}, MuJoCo {TOL_MUJOCO:.0e}; "
        f"peginsert's own change when dt is halved: {found.dt_sensitivity:.1e}"
    )
    if found.m_err is not None:
        print(f"MuJoCo mass matrix vs peginsert M: max rel diff {found.m_err:.1e}")
    print(f"mujoco: {found.mujoco_status}")
    for r in rows:
        print(f"  {r.name}: {r.check}{'; ' + r.note if r.note else ''}")
    noisy = [r for r in rows if r.other_load is not None and r.other_load > QUIET_CORES]
    for r in noisy:
        print(
            f"WARNING: other processes used {r.other_load:.2f} cores during '{r.name}' ({r.threads} thr): "
            "its timing is unreliable; re-run on a quiet machine or with --wait-quiet 60"
        )
    print(f"load average {load_end[0]:.2f} {load_end[1]:.2f} {load_end[2]:.2f} (end); wall {wall():.1f} s")


def figures(
    rows: list[Row],
    found: Findings,
    *,
    machine: dict[str, Any],
    load_start: tuple[float, float, float],
    load_end: tuple[float, float, float],
    other_start: float | None,
    workload: dict[str, Any],
) -> dict[str, Any]:
    """The figures as the JSON document ``--json`` writes; ``workload`` describes the run."""
    per_core = rows[0].per_core
    return {
        "machine": machine,
        "load_average": {"start": load_start, "end": load_end},
        "other_processes_cores_at_start": other_start,
        "workload": workload,
        "results": [r.as_dict() for r in rows],
        "targets": {
            "per_core": {"target": TARGET_PER_CORE, "value": per_core, "met": per_core >= TARGET_PER_CORE},
            "speedup_2_threads": {
                "target": TARGET_SPEEDUP,
                "value": found.speedup,
                "met": found.speedup >= TARGET_SPEEDUP,
            },
        },
        "peginsert_fixed_cost_s": {str(t): v for t, v in found.fixed.items()},
        "tolerance_rel": {"numpy": TOL_NUMPY, "mujoco": TOL_MUJOCO},
        "dt_half_sensitivity_rel": found.dt_sensitivity,
        "mujoco": found.mujoco_status,
        "mujoco_mass_matrix_rel_err": found.m_err,
    }
