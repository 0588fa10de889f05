"""Cost of the closed-loop verifier against the open-loop response, and the wall time of
``peginsert plan`` (issue 3). Run on demand, never in CI::

    python benches/bench_insertion.py [--quick] [--json out.json]

1. **Per-step cost.** The same number of cases and RK4 steps through
   ``peginsert.simulate_response_batch`` (open loop: the arm under a step wrench) and through
   ``peginsert.simulate_insertion_batch`` (closed loop: arm, quill and penalty contact), reported
   as nanoseconds per trajectory-step per core and their ratio (target: within 3x). The closed
   loop is measured on two workloads of the default scenario: the nominal varying-speed plan's
   verification window (approach stop, touch, chamfer crossing, bore: what a study runs per
   case), with the misalignment of each case drawn around the nominal; and a constant-speed
   descent that keeps the peg in contact for the whole run (the worst case for the kernel).
   Correctness next to the timing: the batch equals a loop of single runs bit for bit on a
   subset, every case ends with status OK, and the nominal case's peak equals the plan's.
2. **Plan wall time.** ``plan_insertion(Scenario.default())`` in this process and the
   ``peginsert plan`` command in a fresh interpreter (target: under 2 s), checked to give a safe
   plan whose verified peak is under the limit.
"""

from __future__ import annotations

import argparse
import functools
import json
import os
import statistics
import subprocess
import sys
import time
from typing import Any

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from bench_response import machine_info  # noqa: E402

import peginsert  # noqa: E402
from peginsert.insertion import simulate_insertion, simulate_insertion_batch  # noqa: E402
from peginsert.planner import baseline_profile, plan_insertion  # noqa: E402
from peginsert.scenario import Scenario  # noqa: E402

TARGET_RATIO = 3.0
TARGET_PLAN_S = 2.0


def best_of(fn: Any, repeats: int) -> tuple[float, float, Any]:
    """(best, median) wall time of ``fn()`` over ``repeats`` runs after a warm-up, and its result."""
    out = fn()
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return min(times), statistics.median(times), out


def per_step(seconds: float, n: int, steps: int, threads: int) -> float:
    """Nanoseconds per trajectory-step per core."""
    return 1e9 * seconds * threads / (n * steps)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="fewer cases and repeats")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--json", metavar="FILE")
    args = ap.parse_args()
    n = 1024 if args.quick else 8192
    repeats = 1 if args.quick else args.repeats
    s = Scenario.default()
    robot, q0 = s.robot, s.q0
    rng = np.random.default_rng(20261214)
    plan = plan_insertion(s, baseline=False)
    assert plan.ok and plan.varying is not None
    m = plan.varying
    window = m.profile.window(m.window_start)
    duration = m.cycle_time_s - m.window_start + 0.01
    rows = np.tile(s.row(), (n, 1))
    rows[:, 0] += rng.normal(0.0, 3e-5, n)
    rows[:, 1] += rng.normal(0.0, 3e-5, n)
    rows[0] = s.row()
    steps = int(round(duration / s.dt))
    results: dict[str, Any] = {"machine": machine_info(None), "n_cases": n, "steps": steps, "rows": []}
    print(
        f"peginsert {peginsert.__version__}, SIMD {results['machine']['simd_isa']}, {n} cases x {steps} steps at dt {s.dt}"
    )
    print("| run | threads | best s | median s | ns per case-step per core | correct |")
    print("|---|---|---|---|---|---|")

    def report(name: str, threads: int, best: float, median: float, steps_: int, correct: bool) -> float:
        ns = per_step(best, n, steps_, threads)
        results["rows"].append(
            {
                "name": name,
                "threads": threads,
                "best_s": best,
                "median_s": median,
                "ns_per_step": ns,
                "correct": correct,
            }
        )
        print(f"| {name} | {threads} | {best:.3f} | {median:.3f} | {ns:.1f} | {'yes' if correct else 'NO'} |")
        return ns

    ns: dict[str, float] = {}
    for threads in (1, 2):
        wrench = np.tile(plan.step_wrench, (n, 1))
        b, md, resp = best_of(
            functools.partial(
                peginsert.simulate_response_batch,
                robot,
                np.tile(q0, (n, 1)),
                wrench,
                duration=duration,
                dt=s.dt,
                sample_every=100,
                threads=threads,
            ),
            repeats,
        )
        single = peginsert.simulate_response(robot, q0, plan.step_wrench, duration=duration, dt=s.dt, sample_every=100)
        ok = bool(np.all(resp.status == 0) and np.array_equal(resp.deflection[0], single.deflection))
        ns[f"open{threads}"] = report("open loop: step response", threads, b, md, steps, ok)

        b, md, ins = best_of(
            functools.partial(
                simulate_insertion_batch,
                robot,
                q0,
                rows,
                [window],
                s.contact,
                duration=duration,
                dt=s.dt,
                force_scale=s.force_limit,
                threads=threads,
            ),
            repeats,
        )
        one = simulate_insertion(
            robot,
            q0,
            rows[3],
            window,
            s.contact,
            duration=duration,
            dt=s.dt,
            sample_every=None,
            force_scale=s.force_limit,
        )
        nominal_peak = float(ins.peak(s.force_limit_kind)[0])
        ok = bool(
            np.all(ins.status == 0)
            and np.array_equal(ins.peaks[3], one.peaks, equal_nan=True)
            and abs(nominal_peak - m.peak_force_n) <= 1e-6 * m.peak_force_n
        )
        ns[f"plan{threads}"] = report("closed loop: the plan's window (study workload)", threads, b, md, steps, ok)

        v = 0.01 * robot.quill_full_speed
        profile, start, end = baseline_profile(s, v)
        from peginsert.geometry import chamfer_depth

        t_contact = profile.time_to_reach(float(chamfer_depth(s.peg, s.hole, s.misalignment)) - 2e-5)
        steady = profile.window(t_contact)
        b, md, ins2 = best_of(
            functools.partial(
                simulate_insertion_batch,
                robot,
                q0,
                rows,
                [steady],
                s.contact,
                duration=duration,
                dt=s.dt,
                force_scale=s.force_limit,
                threads=threads,
            ),
            repeats,
        )
        contact_all_along = bool(np.all(ins2.status == 0) and np.nanmax(ins2.first_contact) < 0.05)
        ns[f"contact{threads}"] = report("closed loop: in contact throughout", threads, b, md, steps, contact_all_along)

    ratio_plan = ns["plan1"] / ns["open1"]
    ratio_contact = ns["contact1"] / ns["open1"]
    print(
        f"\nclosed/open cost per step (1 thread): plan window {ratio_plan:.2f}x, in contact throughout {ratio_contact:.2f}x (target <= {TARGET_RATIO}x)"
    )
    results["ratio_plan_window"] = ratio_plan
    results["ratio_in_contact"] = ratio_contact

    b, md, p = best_of(lambda: plan_insertion(Scenario.default()), repeats)
    safe = bool(p.ok and p.varying is not None and p.varying.peak_force_n <= s.force_limit)
    print(
        f"plan_insertion(Scenario.default()): best {b:.3f} s, median {md:.3f} s, safe plan: {safe} (target < {TARGET_PLAN_S} s)"
    )
    cli = []
    for _ in range(repeats):
        t = time.perf_counter()
        done = subprocess.run([sys.executable, "-m", "peginsert.cli", "plan", "--json"], capture_output=True, text=True)
        cli.append(time.perf_counter() - t)
    cli_ok = done.returncode == 0 and json.loads(done.stdout)["plan"]["peak_force_n"] <= s.force_limit
    print(
        f"`peginsert plan` in a fresh interpreter: best {min(cli):.3f} s, median {statistics.median(cli):.3f} s, exit {done.returncode}, safe: {cli_ok}"
    )
    results["plan_s"] = {
        "in_process_best": b,
        "in_process_median": md,
        "cli_best": min(cli),
        "cli_median": statistics.median(cli),
        "correct": safe and cli_ok,
    }
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump(results, f, indent=2)
    return 0 if all(r["correct"] for r in results["rows"]) and safe and cli_ok else 1


if __name__ == "__main__":
    sys.exit(main())
