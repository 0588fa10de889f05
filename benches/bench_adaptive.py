"""Error-controlled steps (issue 12): accuracy and cost of ``integrator = "rk4-adaptive"``
against the fixed step. Run on demand, never in CI::

    python benches/bench_adaptive.py [--n 4096] [--repeat 3] [--threads 2] [--json out.json]

Two closed-loop workloads, each on the default study's first ``--n`` parts (its Sobol sample,
seed and sensor keys), judged by the study's own evaluator (``PlanEvaluator``) exactly as
``peginsert study`` judges them:

- **nominal**: the default study, the nominal varying-speed plan;
- **touch**: the robust touch-triggered varying plan's study (p = 0.99), with the wrist sensor.

Each is run with five integrators: a fixed step of 2.5e-5 s (the issue's reference), one of
6.25e-6 s (to show the reference's own error), today's fixed 1e-4 s, the error-controlled step
at its default tolerances and at tolerances ten times tighter. For each: peak-force error
against the reference (p50, p99, max, over the parts both ran), outcome statuses changed,
success fraction with its 95 % interval, steps per case (mean, p99), rejected steps, and cases
per second (best of ``--repeat``, the integrators alternating in each round so that they are
measured side by side; the two references run once), with the 1e6-case extrapolation, and the
p99 and max error against the finer reference too. Check next to the timing (``correct``):
every run's statuses and peaks are bit for bit the same in every round.

Then the open loop: ``simulate_response_batch`` on 256 random poses and wrenches (0.2 s,
every step sampled), fixed 1e-4 s against the error-controlled step, errors against a fixed
step of 1e-6 s.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from typing import Any

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import numpy as np  # noqa: E402
from bench_response import machine_info  # noqa: E402

INTEGRATORS = ("fixed 2.5e-5", "fixed 6.25e-6", "fixed 1e-4", "adaptive", "adaptive 10x tight")
REFERENCE = "fixed 2.5e-5"
FINE = "fixed 6.25e-6"
REFERENCES = (REFERENCE, FINE)


def scenario_for(base: Any, name: str) -> Any:
    from peginsert.integrator import ErrorControl

    d = ErrorControl()
    return {
        "fixed 2.5e-5": base.replace(dt=2.5e-5, error_control=None),
        "fixed 6.25e-6": base.replace(dt=6.25e-6, error_control=None),
        "fixed 1e-4": base.replace(dt=1e-4, error_control=None),
        "adaptive": base.replace(dt=1e-4, error_control=d),
        "adaptive 10x tight": base.replace(
            dt=1e-4, error_control=ErrorControl(d.rtol / 10, d.atol / 10, d.force_tol / 10)
        ),
    }[name]


class StepRecorder:
    """Wraps the verifier's simulation call to keep the batch's step counts (the evaluator
    returns outcomes only)."""

    def __init__(self) -> None:
        import peginsert.planner.verify as verify

        self.module = verify
        self.inner = verify.simulate_insertion_batch
        self.steps: np.ndarray | None = None
        self.rejected: np.ndarray | None = None

    def __enter__(self) -> StepRecorder:
        def wrapped(*args: Any, **kw: Any) -> Any:
            batch = self.inner(*args, **kw)
            self.steps, self.rejected = np.asarray(batch.steps), np.asarray(batch.rejected)
            return batch

        self.module.simulate_insertion_batch = wrapped  # type: ignore[assignment]
        return self

    def __exit__(self, *exc: object) -> None:
        self.module.simulate_insertion_batch = self.inner  # type: ignore[assignment]


def workloads(threads: int) -> dict[str, Any]:
    """The two evaluators' factories: integrator name -> PlanEvaluator."""
    from peginsert.planner import plan_insertion
    from peginsert.study import PlanEvaluator, StudyConfig, find_robust_plans

    config = StudyConfig.default()
    plan = plan_insertion(config.scenario, baseline=False)
    touch = find_robust_plans(config, forms=["touch_varying"]).forms["touch_varying"]
    assert touch.command is not None
    sensor = config.sensor if config.sensor is not None else config.scenario.sensor

    def nominal(name: str) -> Any:
        return PlanEvaluator.from_plan(plan, scenario=scenario_for(config.scenario, name), threads=threads)

    def touched(name: str) -> Any:
        s = scenario_for(config.scenario.replace(sensor=sensor), name)
        return PlanEvaluator.of_command(s, touch.command, touch.window_start, touch.cycle_time_s, threads=threads)

    return {"config": config, "nominal": nominal, "touch": touched, "touch_cycle_time_s": touch.cycle_time_s}


def closed_loop(name: str, factory: Any, config: Any, n: int, repeat: int) -> dict[str, Any]:
    from peginsert.study.evaluator import STUDY_STATUSES
    from peginsert.study.sampling import case_keys, sample_inputs
    from peginsert.study.statistics import clopper_pearson

    inputs = sample_inputs(config.tolerances, sampler="sobol", seed=config.seed, n=max(n, config.n), start=0, stop=n)
    keys = case_keys(config.seed, 0, n)
    evaluators = {i: factory(i) for i in INTEGRATORS}
    times: dict[str, list[float]] = {i: [] for i in INTEGRATORS}
    outs: dict[str, dict[str, np.ndarray]] = {}
    steps: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    correct = True
    for round_ in range(repeat):
        for i in INTEGRATORS:
            if round_ and i in REFERENCES:
                continue  # the references are not compared for speed: run once
            with StepRecorder() as rec:
                t = time.perf_counter()
                out = evaluators[i].evaluate(inputs, keys)
                times[i].append(time.perf_counter() - t)
            if i in outs:
                same = np.array_equal(out["status"], outs[i]["status"])
                same &= np.array_equal(out["peak_force_n"], outs[i]["peak_force_n"], equal_nan=True)
                correct &= bool(same)
            outs[i] = out
            assert rec.steps is not None and rec.rejected is not None
            steps[i] = (rec.steps, rec.rejected)
    inserted = STUDY_STATUSES.index("inserted")
    ref = outs[REFERENCE]
    rows = {}
    for i in INTEGRATORS:
        o = outs[i]
        both = np.isfinite(o["peak_force_n"]) & np.isfinite(ref["peak_force_n"])
        err = np.abs(o["peak_force_n"][both] - ref["peak_force_n"][both]) / ref["peak_force_n"][both]
        fine = outs[FINE]["peak_force_n"]
        both_fine = np.isfinite(o["peak_force_n"]) & np.isfinite(fine)
        err_fine = np.abs(o["peak_force_n"][both_fine] - fine[both_fine]) / fine[both_fine]
        k = int((o["status"] == inserted).sum())
        s, r = steps[i]
        best = min(times[i])
        rows[i] = {
            "peak_err_p50": float(np.median(err)),
            "peak_err_p99": float(np.percentile(err, 99)),
            "peak_err_max": float(err.max()),
            "peak_err_p99_vs_fine": float(np.percentile(err_fine, 99)),
            "peak_err_max_vs_fine": float(err_fine.max()),
            "status_changed": int((o["status"] != ref["status"]).sum()),
            "success": k / n,
            "success_ci": clopper_pearson(k, n),
            "steps_mean": float(s.mean()),
            "steps_p99": float(np.percentile(s, 99)),
            "rejected_mean": float(r.mean()),
            "best_s": best,
            "cases_per_s": n / best,
            "s_per_1e6": 1e6 * best / n,
        }
    fixed, adaptive = rows["fixed 1e-4"], rows["adaptive"]
    return {
        "workload": name,
        "n": n,
        "rows": rows,
        "speedup_adaptive_over_fixed": adaptive["cases_per_s"] / fixed["cases_per_s"],
        "checks": {
            "peak_err_p99_at_most_fixed": adaptive["peak_err_p99"] <= fixed["peak_err_p99"],
            "peak_err_max_at_most_fixed": adaptive["peak_err_max"] <= fixed["peak_err_max"],
            "status_changed_at_most_fixed": adaptive["status_changed"] <= fixed["status_changed"],
            "success_within_reference_ci": rows[REFERENCE]["success_ci"][0]
            <= adaptive["success"]
            <= rows[REFERENCE]["success_ci"][1],
            "peak_err_p99_vs_fine_at_most_fixed": adaptive["peak_err_p99_vs_fine"] <= fixed["peak_err_p99_vs_fine"],
            "tight_p99_below_default": rows["adaptive 10x tight"]["peak_err_p99"] < adaptive["peak_err_p99"],
            "target_2_5x": adaptive["cases_per_s"] / fixed["cases_per_s"] >= 2.5,
        },
        "correct": correct,
    }


def open_loop(repeat: int, threads: int) -> dict[str, Any]:
    from peginsert.integrator import ErrorControl
    from peginsert.response import simulate_response_batch
    from peginsert.scenario import Scenario

    s = Scenario.default()
    rng = np.random.default_rng(20240602)
    n = 256
    q0s = np.tile(s.q0, (n, 1)) + rng.uniform(-0.3, 0.3, (n, 3))
    wrenches = rng.uniform(-20.0, 20.0, (n, 3)) * np.array([1.0, 1.0, 0.05])
    kw: dict[str, Any] = {"duration": 0.2, "threads": threads}
    ref = simulate_response_batch(s.robot, q0s, wrenches, dt=1e-6, sample_every=100, **kw)
    scale = float(np.abs(ref.deflection[:, :, :2]).max())
    d = ErrorControl()
    runs = {
        "fixed 1e-4": None,
        "adaptive": d,
        "adaptive 10x tight": ErrorControl(d.rtol / 10, d.atol / 10, d.force_tol),
    }
    rows = {}
    for name, ec in runs.items():
        best = np.inf
        for _ in range(repeat):
            t = time.perf_counter()
            r = simulate_response_batch(s.robot, q0s, wrenches, dt=1e-4, sample_every=1, error_control=ec, **kw)
            best = min(best, time.perf_counter() - t)
        err = np.abs(r.deflection[:, :, :2] - ref.deflection[:, :, :2]).max() / scale
        rows[name] = {
            "max_rel_err": float(err),
            "steps_mean": float(r.steps.mean()),
            "steps_p99": float(np.percentile(r.steps, 99)),
            "rejected_mean": float(r.rejected.mean()),
            "best_s": best,
            "trajectories_per_s": n / best,
        }
    return {"n": n, "rows": rows, "speedup": rows["fixed 1e-4"]["best_s"] / rows["adaptive"]["best_s"]}


def _print_closed(r: dict[str, Any]) -> None:
    print(f"\n{r['workload']} ({r['n']} parts; errors against {REFERENCE})")
    print(
        f"  {'integrator':20} {'p50 %':>7} {'p99 %':>7} {'max %':>7} {'changed':>7} {'success (95 % CI)':>22} "
        f"{'steps':>6} {'p99':>6} {'rej':>5} {'cases/s':>8} {'1e6 s':>7} {'p99/fine':>8} {'max/fine':>8}"
    )
    for i, x in r["rows"].items():
        lo, hi = x["success_ci"]
        print(
            f"  {i:20} {100 * x['peak_err_p50']:7.3f} {100 * x['peak_err_p99']:7.3f} {100 * x['peak_err_max']:7.3f} "
            f"{x['status_changed']:7d} {100 * x['success']:7.2f} ({100 * lo:5.2f}-{100 * hi:5.2f}) "
            f"{x['steps_mean']:6.0f} {x['steps_p99']:6.0f} {x['rejected_mean']:5.0f} {x['cases_per_s']:8.0f} {x['s_per_1e6']:7.0f} "
            f"{100 * x['peak_err_p99_vs_fine']:8.3f} {100 * x['peak_err_max_vs_fine']:8.3f}"
        )
    print(f"  speed-up adaptive / fixed 1e-4: {r['speedup_adaptive_over_fixed']:.2f}x")
    for k, v in r["checks"].items():
        print(f"  check {k:32} {'yes' if v else 'NO'}")
    print(f"  correct (the same bits every round): {r['correct']}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=4096)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    machine = machine_info(None)
    print("peginsert error-controlled step benchmark")
    for k, v in machine.items():
        print(f"  {k:15} {v}")
    w = workloads(args.threads)
    results: dict[str, Any] = {"machine": machine, "threads": args.threads}
    for name in ("nominal", "touch"):
        r = closed_loop(name, w[name], w["config"], args.n, args.repeat)
        _print_closed(r)
        results[name] = r
    ol = open_loop(args.repeat, args.threads)
    print(f"\nopen loop ({ol['n']} step responses, 0.2 s, every step sampled; error against fixed 1e-6 s)")
    for name, x in ol["rows"].items():
        print(
            f"  {name:20} max rel err {x['max_rel_err']:.1e}  steps {x['steps_mean']:6.0f} (p99 {x['steps_p99']:.0f}, "
            f"rejected {x['rejected_mean']:.1f})  {x['trajectories_per_s']:8.0f} traj/s"
        )
    print(f"  speed-up adaptive / fixed: {ol['speedup']:.2f}x")
    results["open_loop"] = ol
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump(results, f, indent=1, default=float)
    ok = all(results[k]["correct"] for k in ("nominal", "touch"))
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
