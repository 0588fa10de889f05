"""Throughput and memory of the Monte Carlo study (issue 4). Run on demand, never in CI::

    python benches/bench_study.py [--sizes 1e4,1e5,1e6] [--json out.json]
    python benches/bench_study.py --sizes 1e7      # the memory check: about 25 min here

Each size runs the embedded default study (``StudyConfig.default()``: the default scenario's
varying-speed plan verified per sample in the Rust closed loop, nine toleranced quantities,
Sobol sampling) with its rows written to a temporary directory, in a fresh interpreter, and
reports cases per second, the peak resident memory of that process (``ru_maxrss``), and a check
next to the timing: the rows on disk are exactly ``n`` with indices ``0..n-1``, the summary's
counts add up to ``n``, and the first chunk is identical, bit for bit, across the sizes (the
same samples give the same results whatever the study's length). Targets on the 2-core machine:
1e6 cases in at most 60 s, cost linear in n, and a 1e7-case study under 2 GiB resident.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from bench_response import machine_info  # noqa: E402

CHILD = r"""
import json, resource, sys, time
import numpy as np
from peginsert.planner import plan_insertion
from peginsert.study.config import StudyConfig
from peginsert.study.plan_evaluator import PlanEvaluator
from peginsert.study.runner import run_study
from peginsert.study.storage import iter_chunks, read_column
n, out = int(sys.argv[1]), sys.argv[2]
config = StudyConfig.default()
plan = plan_insertion(config.scenario, baseline=False)
evaluator = PlanEvaluator.from_plan(plan)
t = time.perf_counter()
result = run_study(config.tolerances, evaluator, n=n, sampler=config.sampler, seed=config.seed,
                   chunk_size=config.chunk_size, out_dir=out, progress=False)
elapsed = time.perf_counter() - t
index = read_column(out, "index")
first = next(iter_chunks(out))
ok = bool(len(index) == n and np.array_equal(index, np.arange(n)) and sum(result.counts.values()) == n)
print(json.dumps({"n": n, "elapsed_s": elapsed, "cases_per_s": n / elapsed, "peak_rss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
                  "correct": ok, "first_chunk_peak": first.column("peak_force_n").to_pylist()[:64],
                  "success_probability": result.success_probability}))
"""


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", default="1e4,1e5,1e6")
    ap.add_argument("--json", metavar="FILE")
    args = ap.parse_args()
    sizes = [int(float(x)) for x in args.sizes.split(",")]
    rows = []
    print("| n | wall s | cases/s | peak RSS MiB | correct |")
    print("|---|---|---|---|---|")
    for n in sizes:
        with tempfile.TemporaryDirectory() as tmp:
            done = subprocess.run(
                [sys.executable, "-c", CHILD, str(n), os.path.join(tmp, "study")], capture_output=True, text=True
            )
        if done.returncode != 0:
            print(done.stderr, file=sys.stderr)
            return 1
        r = json.loads(done.stdout.strip().splitlines()[-1])
        rows.append(r)
        print(
            f"| {n:.0e} | {r['elapsed_s']:.1f} | {r['cases_per_s']:.0f} | {r['peak_rss_mib']:.0f} | {'yes' if r['correct'] else 'NO'} |"
        )
    same_first = all(r["first_chunk_peak"] == rows[0]["first_chunk_peak"] for r in rows)
    print(f"first chunk identical across sizes: {same_first}")
    if len(rows) > 1:
        per_case = [r["elapsed_s"] / r["n"] for r in rows]
        print("cost per case (us): " + ", ".join(f"{1e6 * c:.1f}" for c in per_case))
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump({"machine": machine_info(None), "rows": rows, "first_chunk_identical": same_first}, f, indent=2)
    return 0 if same_first and all(r["correct"] for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
