"""Throughput of ``peginsert.simulate_response_batch`` against a numpy RK4 and MuJoCo (issue 2).

Run on demand, never in CI::

    python benches/bench_response.py              # full run, about 2 minutes
    python benches/bench_response.py --quick      # MuJoCo on 64 trajectories, about 10 s
    python benches/bench_response.py --json out.json

The workload: 10,000 step-wrench responses of the default robot (``Scara.adept_one()``), each
2,000 RK4 steps of dt = 1e-4 s (0.2 s), poses and wrenches drawn from a seeded numpy Generator,
``wrench_frame="hand"``, sampled every 100 steps (21 samples per trajectory). The figure of merit
is trajectory-steps per second per core: ``n_trajectories * n_steps / wall_time / threads``.

Comparators (each run on the first ``K`` trajectories of the same batch, and checked against
peginsert's result for those trajectories before its timing is reported):

* ``numpy``: a batched classic RK4 of the same ODE written below, vectorised over trajectories,
  with the closed-form mass-matrix solve (``--numpy-solve linalg`` uses ``np.linalg.solve`` on
  (N, 3, 3) stacks instead). One thread (numpy's elementwise kernels are single-threaded).
* ``mujoco``: ``mujoco.rollout`` (MuJoCo >= 3.3, with its ``Rollout`` thread pool) of the same
  arm as MJCF: three hinges about z in a chain, body inertias chosen so that MuJoCo's mass
  matrix equals peginsert's M (checked), the servo as joint ``stiffness`` (Kp) with
  ``springref`` = q0 (one MjModel copy per trajectory) and ``damping`` (Kd), armature 0,
  integrator RK4, timestep dt, no contacts, no gravity. The hand-frame step wrench is three ``general`` actuators with *site*
  transmission on a site at the tool point whose frame is the hand frame H: MuJoCo applies a
  site actuator's gear as a wrench in the site's own frame, so ``tau = J_H(q)^T F_H`` with
  ``J_H`` re-evaluated at every RK4 stage -- the same model as peginsert's ``"hand"``. A second
  MuJoCo run checks the ``"base"`` frame with ``xfrc_applied`` (a world-frame force at the
  wrist body's COM, which is the tool point, plus the torque tau_z) against peginsert's
  ``wrench_frame="base"``.

The correctness check: ``rel_err = max |q_cmp - q_peginsert| / max |q_peginsert - q0|`` over
every compared trajectory, sample and joint (the joint deflection is what the simulation
computes; q0 itself is of order 1 rad). Both comparators integrate the same ODE with classic
RK4 at the same dt, so they may differ from peginsert only by rounding, which the damped arm
does not amplify. The numpy RK4 uses the same formulas (peginsert differs only in fusing
multiply-adds and in its own sin/cos): observed ~7e-14, tolerance 1e-12. MuJoCo computes the same quantities another
way (composite-rigid-body M and its LDL factorisation, recursive Newton-Euler bias forces, the
site Jacobian from cross products, per-stage kinematics): observed ~1e-13, tolerance 1e-11.
For scale the script also reports how far peginsert itself moves when dt is halved (~4e-10,
RK4's own error); another step (2 dt: ~6e-9), another integrator, or another model (the hand
wrench replaced by constant joint torques J_H(q0)^T F: ~2e-3) fails by orders of magnitude.

Timings: each configuration is run ``--repeats`` times (default 3) after a warm-up; the best is
reported, with the median and the spread ``max/min - 1``. Keep the machine otherwise quiet; the
load average at start and end is recorded.
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import sys
import time
from typing import Any

import numpy as np
from response_bench.harness import QUIET_CORES, Row, compare, other_load_now, timed
from response_bench.machine import machine_info
from response_bench.mujoco_model import MujocoRunner, mujoco_mass_matrix_error
from response_bench.reference import numpy_rk4
from response_bench.report import Findings, figures, print_summary
from response_bench.subject import as_trajectories, core, pi, run_peginsert
from response_bench.workload import (
    DT,
    DURATION,
    N_STEPS,
    N_TRAJ,
    SAMPLE_EVERY,
    SEED,
    TOL_MUJOCO,
    TOL_NUMPY,
    make_workload,
)

__all__ = ["machine_info", "main"]  # the other benches take machine_info from here


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="MuJoCo on 64 trajectories (about 10 s in all)")
    ap.add_argument("--json", metavar="FILE", help="write the figures as JSON")
    ap.add_argument("--repeats", type=int, default=3, help="timed runs per configuration (best reported)")
    ap.add_argument("--numpy-traj", type=int, help="trajectories for the numpy RK4 (default 1000)")
    ap.add_argument("--mujoco-traj", type=int, help="trajectories for MuJoCo (default 500, quick 64)")
    ap.add_argument("--numpy-solve", choices=["closed", "linalg"], default="closed")
    ap.add_argument("--no-mujoco", action="store_true", help="skip MuJoCo")
    ap.add_argument(
        "--wait-quiet",
        type=float,
        default=0.0,
        metavar="S",
        help=f"before each timed run, wait up to S s for other processes to use < {QUIET_CORES} core",
    )
    ap.add_argument(
        "--isa", choices=["auto", "avx512", "avx2", "portable"], default="auto", help="peginsert's SIMD kernels"
    )
    args = ap.parse_args(argv)
    k_np = args.numpy_traj or 1_000
    k_mj = args.mujoco_traj or (64 if args.quick else 500)
    reps = args.repeats

    mujoco: Any = None
    mujoco_status = "skipped (--no-mujoco)"
    if not args.no_mujoco:
        try:
            mujoco = importlib.import_module("mujoco")
            if not hasattr(importlib.import_module("mujoco.rollout"), "Rollout"):
                raise ImportError(f"mujoco {mujoco.__version__} has no rollout.Rollout (MuJoCo >= 3.3)")
            mujoco_status = "available"
        except ImportError as e:
            mujoco = None
            mujoco_status = f"unavailable ({e}); pip install 'mujoco>=3.3' or the [bench] extra"

    core.select_simd_isa(args.isa)
    t_start = time.perf_counter()
    load_start = os.getloadavg()
    machine = machine_info(mujoco)
    robot = pi.Scara.adept_one()
    work = make_workload(N_TRAJ, SEED)
    assert round(DURATION / DT) == N_STEPS
    print(f"peginsert response-batch benchmark{' (quick)' if args.quick else ''}")
    for key, value in machine.items():
        print(f"  {key:15} {value}")
    other_start = other_load_now(1.0)
    print(f"  load average    {load_start[0]:.2f} {load_start[1]:.2f} {load_start[2]:.2f} (start)")
    if other_start is not None:
        print(f"  other processes {other_start:.2f} cores (over 1 s at start)")
        if other_start > QUIET_CORES:
            print("  WARNING: the machine is not quiet; figures may be low or noisy (see --wait-quiet)")
    print(
        f"workload: {N_TRAJ} trajectories x {N_STEPS} RK4 steps, dt = {DT:g} s ({DURATION:g} s), "
        f"default robot, wrench_frame='hand', sample_every = {SAMPLE_EVERY}, seed {SEED}; "
        f"best of {reps}"
    )
    rows: list[Row] = []

    # (a) peginsert, 1 and 2 threads, on the full batch.
    ref: dict[int, Any] = {}
    for threads in (1, 2):
        row = Row(f"peginsert threads={threads}", "peginsert", "hand", threads, N_TRAJ, N_STEPS)

        def run(t: int = threads) -> Any:
            return run_peginsert(robot, work, t)

        row.seconds, ref[threads], row.other_load = timed(run, reps, wait_quiet=args.wait_quiet)
        rows.append(row)
    ok = bool(np.all(ref[1].ok))
    fields = ("q", "qd", "deflection", "deflection_rate", "status")
    same = all(np.asarray(getattr(ref[1], f)).tobytes() == np.asarray(getattr(ref[2], f)).tobytes() for f in fields)
    for row in rows:
        row.correct = ok and same
        row.check = f"all {N_TRAJ} status OK: {ok}; threads=2 bit-identical to threads=1: {same}"
    ref_hand = as_trajectories(ref[1])
    speedup = rows[0].best / rows[1].best

    # The fixed cost of a call (input checks, the per-case dt check, output arrays): one step.
    fixed: dict[int, float] = {}
    for threads in (1, 2):

        def one_step(t: int = threads) -> Any:
            return run_peginsert(robot, work, t, duration=DT)

        fixed[threads] = min(timed(one_step, reps)[0])

    # Tolerance scale: how much peginsert itself moves when dt is halved.
    sub = work.head(max(k_np, k_mj))
    half = as_trajectories(run_peginsert(robot, sub, 2, dt=DT / 2))
    dt_sensitivity = float(
        np.max(np.abs(half.q - ref_hand.q[: sub.n])) / np.max(np.abs(ref_hand.q[: sub.n] - sub.q0[:, None, :]))
    )

    # (b) numpy RK4 on a subset.
    w_np = work.head(k_np)
    row = Row(f"numpy RK4 ({args.numpy_solve} solve)", "numpy", "hand", 1, k_np, N_STEPS)
    row.seconds, got, row.other_load = timed(
        lambda: numpy_rk4(robot, w_np, hand=True, solve=args.numpy_solve), reps, wait_quiet=args.wait_quiet
    )
    compare(row, ref_hand.head(k_np), got, w_np.q0, TOL_NUMPY)
    rows.append(row)

    # (c) MuJoCo rollout on a subset: hand frame on 1 and 2 threads, base frame on 2.
    m_err = None
    if mujoco is not None:
        w_mj = work.head(k_mj)
        m_err = mujoco_mass_matrix_error(mujoco, robot)
        ref_base = as_trajectories(run_peginsert(robot, w_mj, 2, frame="base"))
        refs = {"hand": ref_hand.head(k_mj), "base": ref_base}
        for frame, threads in (("hand", 1), ("hand", 2), ("base", 2)):
            how = "site actuators" if frame == "hand" else "xfrc_applied"
            row = Row(f"mujoco rollout {frame} ({how})", "mujoco", frame, threads, k_mj, N_STEPS)
            runner = MujocoRunner(mujoco, robot, w_mj, frame, threads)
            try:
                row.seconds, _, row.other_load = timed(runner, reps, warmup=runner.warmup, wait_quiet=args.wait_quiet)
                compare(row, refs[frame], runner.trajectories(robot, w_mj.q0), w_mj.q0, TOL_MUJOCO)
            finally:
                runner.close()
            if frame == "base":
                row.note = "checked against peginsert wrench_frame='base'"
            rows.append(row)

    load_end = os.getloadavg()
    found = Findings(speedup, fixed, dt_sensitivity, m_err, mujoco_status)
    print_summary(
        rows,
        found,
        load_end=load_end,
        wall=lambda: time.perf_counter() - t_start,
    )

    if args.json:
        workload = {
            "n_traj": N_TRAJ,
            "n_steps": N_STEPS,
            "dt": DT,
            "duration": DURATION,
            "sample_every": SAMPLE_EVERY,
            "wrench_frame": "hand",
            "seed": SEED,
            "robot": robot.name,
            "repeats": reps,
            "quick": args.quick,
            "wait_quiet_s": args.wait_quiet,
            "numpy_solve": args.numpy_solve,
            "isa_requested": args.isa,
        }
        out = figures(
            rows,
            found,
            machine=machine,
            load_start=load_start,
            load_end=load_end,
            other_start=other_start,
            workload=workload,
        )
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump(out, f, indent=2)
            f.write("\n")
        print(f"wrote {args.json}")
    return 0 if all(r.correct is not False for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
