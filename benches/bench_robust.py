"""Plans that hold on production parts (issue 9): the default study end to end, its robust
plans, and the wrist sensor's cost. Run on demand, never in CI::

    python benches/bench_robust.py [--repeat 3] [--json out.json]

1. **End to end**: ``peginsert study`` with no options, in a fresh interpreter each time, as a
   user runs it (wall time, best and median of ``--repeat``), and the time of each part (plan,
   study, worst case, each robust form) measured in-process. Check next to the timing: the
   printed summary's numbers equal the in-process ones.
2. **The robust plans** on the default study at p = 0.99: each form's cycle time, held-out
   success and its interval, peak force p99. Targets: the touch-triggered varying plan at most
   0.6 s with held-out success at least 99 %; the robust safe constant speed next to it.
3. **The sensor's cost**: the default study's population (8,192 parts) under the robust
   touch-triggered command with its sensor, against the same command's guard profile without a
   sensor (no reaction: the same number of steps), single-threaded, alternating, per
   case-step. Target: within 10 %. Check: with a sensor but a plain profile the outputs are
   bit for bit those without one.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import numpy as np  # noqa: E402
from bench_response import machine_info  # noqa: E402


def end_to_end(repeat: int) -> dict[str, object]:
    walls = []
    out = ""
    for _ in range(repeat):
        t = time.perf_counter()
        done = subprocess.run(
            [sys.executable, "-m", "peginsert.cli", "study", "--no-progress", "--json"], capture_output=True, text=True
        )
        walls.append(time.perf_counter() - t)
        if done.returncode != 0:
            raise SystemExit(done.stderr)
        out = done.stdout
    return {"wall_s": walls, "best_s": min(walls), "median_s": statistics.median(walls), "summary": json.loads(out)}


def parts() -> dict[str, object]:
    """Each part of ``peginsert study`` timed in this process."""
    from peginsert.planner import plan_insertion
    from peginsert.study import ROBUST_FORMS, PlanEvaluator, StudyConfig, find_robust_plans, find_worst_case, run_study

    config = StudyConfig.default()
    times: dict[str, float] = {}
    t = time.perf_counter()
    plan = plan_insertion(config.scenario, baseline=False)
    times["plan"] = time.perf_counter() - t
    evaluator = PlanEvaluator.from_plan(plan)
    t = time.perf_counter()
    study = run_study(
        config.tolerances, evaluator, n=config.n, sampler=config.sampler, seed=config.seed, progress=False
    )  # type: ignore[arg-type]
    times["study"] = time.perf_counter() - t
    t = time.perf_counter()
    find_worst_case(config.tolerances, evaluator, seed=config.seed)
    times["worst case"] = time.perf_counter() - t
    robust = {}
    for form in ROBUST_FORMS:
        t = time.perf_counter()
        r = find_robust_plans(config, forms=[form])
        times[f"robust {form}"] = time.perf_counter() - t
        f = r.forms[form]
        robust[form] = {
            "cycle_time_s": f.cycle_time_s,
            "success": f.heldout_success,
            "ci": f.heldout_ci,
            "peak_p99_n": f.peak_force_p99_n,
            "design_success": f.design_success,
        }
    return {"times_s": times, "success_probability": study.success_probability, "robust": robust}


def sensor_cost(repeat: int) -> dict[str, object]:
    from peginsert.insertion import simulate_insertion_batch
    from peginsert.planner import plan_insertion
    from peginsert.study import StudyConfig, find_robust_plans
    from peginsert.study.plan_evaluator import scenario_rows_of
    from peginsert.study.sampling import case_keys, sample_inputs

    config = StudyConfig.default()
    s = config.scenario.replace(sensor=config.sensor)
    f = find_robust_plans(config, forms=["touch_varying"]).forms["touch_varying"]
    assert f.command is not None
    n = 8192
    rows = scenario_rows_of(
        s, sample_inputs(config.tolerances, sampler="sobol", seed=config.seed, n=config.n, start=0, stop=n)
    )
    keys = case_keys(config.seed, 0, n)
    duration = f.cycle_time_s - f.window_start + 0.01
    touch = f.command.window(f.window_start)
    guard = touch.profile

    def one(command: object, sensor: object) -> float:
        t = time.perf_counter()
        simulate_insertion_batch(
            s.robot,
            s.q0,
            rows,
            [command],
            s.contact,
            sensor=sensor,
            case_keys=keys,  # type: ignore[list-item, arg-type]
            duration=duration,
            dt=s.dt,
            threads=1,
        )
        return time.perf_counter() - t

    with_sensor, without = [], []
    for _ in range(repeat):
        with_sensor.append(one(touch, s.sensor))
        without.append(one(guard, None))
    steps = n * duration / s.dt
    # Correctness: a sensor with nothing to react to changes no bit.
    plain = plan_insertion(config.scenario, baseline=False).varying
    assert plain is not None
    w = plain.profile.window(plain.window_start)
    kw = {"duration": plain.cycle_time_s - plain.window_start + 0.01, "dt": s.dt, "case_keys": keys[:512]}
    a = simulate_insertion_batch(s.robot, s.q0, rows[:512], [w], s.contact, **kw)  # type: ignore[arg-type]
    b = simulate_insertion_batch(s.robot, s.q0, rows[:512], [w], s.contact, sensor=s.sensor, **kw)  # type: ignore[arg-type]
    same = all(np.array_equal(getattr(a, k), getattr(b, k), equal_nan=True) for k in ("peaks", "final_depth", "status"))
    return {
        "with_sensor_ns_per_case_step": 1e9 * min(with_sensor) / steps,
        "without_ns_per_case_step": 1e9 * min(without) / steps,
        "ratio": min(with_sensor) / min(without),
        "correct": same,
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--json", metavar="FILE")
    args = ap.parse_args()
    e2e = end_to_end(args.repeat)
    print(f"peginsert study, end to end: best {e2e['best_s']:.1f} s, median {e2e['median_s']:.1f} s of {args.repeat}")
    p = parts()
    for name, t in p["times_s"].items():  # type: ignore[attr-defined]
        print(f"  {name:<24}{t:6.1f} s")
    summary = e2e["summary"]
    agree = summary["success_probability"] == p["success_probability"] and all(  # type: ignore[index]
        summary["robust"][k]["cycle_time_s"] == v["cycle_time_s"]
        for k, v in p["robust"].items()  # type: ignore[index, attr-defined]
    )
    print(f"  the printed summary agrees with the in-process parts: {agree}")
    print("| form | cycle (s) | held-out success (95 % CI) | peak p99 (N) |")
    print("|---|---|---|---|")
    for form, r in p["robust"].items():  # type: ignore[attr-defined]
        print(
            f"| {form} | {r['cycle_time_s']:.3f} | {100 * r['success']:.2f} % ({100 * r['ci'][0]:.2f} - {100 * r['ci'][1]:.2f}) | {r['peak_p99_n']:.1f} |"
        )
    c = sensor_cost(args.repeat)
    print(
        f"sensor on: {c['with_sensor_ns_per_case_step']:.0f} ns per case-step, off: {c['without_ns_per_case_step']:.0f} "
        f"(ratio {c['ratio']:.3f}); a sensor without a reaction changes no bit: {c['correct']}"
    )
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump(
                {
                    "machine": machine_info(None),
                    "end_to_end": {k: v for k, v in e2e.items() if k != "summary"},
                    "parts": p,
                    "sensor": c,
                    "summary_agrees": agree,
                },
                f,
                indent=2,
                default=float,
            )
    return 0 if agree and c["correct"] else 1


if __name__ == "__main__":
    sys.exit(main())
