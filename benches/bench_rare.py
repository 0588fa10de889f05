"""Rare failure rates (issue 28): the importance-sampling estimate of a robust form's failure
rate on the default study against plain Monte Carlo on many more parts. Run on demand, never in
CI::

    python benches/bench_rare.py [--form varying] [--probability 0.99] [--n 200000] [--seeds 3] [--json out.json]

The form is designed as ``peginsert study --robust P`` designs it (the default study at
``--probability``, default 0.99; the segments form is designed before the varying one, whose
floor it sets); its failure rate is then estimated (a) by the study itself where the request
needs a rare-event estimate (0.999 and beyond), (b) by
:func:`peginsert.study.rare.estimate_failure` with the default settings, for ``--seeds`` seeds,
and (c) by plain Monte Carlo on ``--n`` parts drawn from the same population (Clopper-Pearson
interval). Check next to the timing: the two
intervals overlap (``extra_info["correct"]``). The figures, with the machine, go to
``benches/README.md``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import numpy as np  # noqa: E402
from bench_response import machine_info  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--form", default="varying")
    ap.add_argument("--probability", type=float, default=0.99)
    ap.add_argument("--n", type=int, default=200_000)
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--json")
    args = ap.parse_args()

    from peginsert.study import StudyConfig, find_robust_plans
    from peginsert.study.evaluator import STUDY_STATUSES
    from peginsert.study.rare import estimate_failure, plan_severity
    from peginsert.study.robust import form_evaluator
    from peginsert.study.sampling import case_keys, sample_inputs
    from peginsert.study.statistics import clopper_pearson

    config = StudyConfig.default()
    t = time.perf_counter()
    forms = ["segments", args.form] if args.form == "varying" else [args.form]
    plan = find_robust_plans(config, probability=args.probability, forms=forms).forms[args.form]
    design_s = time.perf_counter() - t
    print(f"{args.form} designed at p = {args.probability}: {plan.cycle_time_s:.3f} s in {design_s:.1f} s", flush=True)
    rare = []
    if plan.rare is not None:
        rare.append({"seconds": math.nan, "source": "the study's own estimate", **plan.rare.to_dict()})
        print(f"the study's estimate: {plan.rare.summary()}", flush=True)
    evaluator = form_evaluator(plan, config)
    severity = plan_severity(evaluator, config.scenario.force_limit)
    for seed in range(args.seeds):
        t = time.perf_counter()
        e = estimate_failure(severity, config.tolerances, rng=seed)
        rare.append({"seconds": time.perf_counter() - t, "source": f"seed {seed}", **e.to_dict()})
        print(f"seed {seed}: {e.summary()} in {rare[-1]['seconds']:.1f} s", flush=True)

    # Plain Monte Carlo on parts after the study's own (random sampler: any n).
    t = time.perf_counter()
    failed = 0
    chunk = 20_000
    for start in range(0, args.n, chunk):
        stop = min(args.n, start + chunk)
        inputs = sample_inputs(
            config.tolerances, sampler="random", seed=config.seed + 1, n=args.n, start=start, stop=stop
        )
        out = evaluator.evaluate(inputs, case_keys(config.seed + 1, start, stop))
        failed += int(np.sum(out["status"] != STUDY_STATUSES.index("inserted")))
    mc_s = time.perf_counter() - t
    lo, hi = clopper_pearson(failed, args.n, 0.95)
    plain = {"n": args.n, "failures": failed, "failure_probability": failed / args.n, "ci": [lo, hi], "seconds": mc_s}
    print(
        f"plain Monte Carlo: {failed} of {args.n} failed, {1e6 * failed / args.n:.1f} ppm ({1e6 * lo:.1f} - {1e6 * hi:.1f}) in {mc_s:.1f} s"
    )
    correct = all(r["failure_ci"][0] <= hi and lo <= r["failure_ci"][1] for r in rare)
    result = {
        "machine": machine_info(None),
        "form": args.form,
        "probability": args.probability,
        "cycle_time_s": plan.cycle_time_s,
        "design_s": design_s,
        "rare_event": rare,
        "plain_monte_carlo": plain,
        "extra_info": {"correct": correct},
    }
    print(json.dumps({"correct": correct, "machine": result["machine"]}))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(result, f, indent=2)


if __name__ == "__main__":
    main()
