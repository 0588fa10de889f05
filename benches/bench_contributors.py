"""Cost of the contributors table (issue 10) on a large study. Run on demand, never in CI::

    python benches/bench_contributors.py [--n 1e6] [--json out.json]

Builds a synthetic study of ``n`` rows (default 1e6) with the study's own writer
(:func:`peginsert.study.run_study`, Sobol' sampling, chunks of 65,536 rows): the default study's
ten varied quantities and tolerances, and a closed-form evaluator whose fake peak force depends
on four of them with known weights (no physics: the table's cost does not depend on what made
the rows). Then, in a fresh interpreter, times :func:`peginsert.study.contributors.contributors_of`
on the directory (it reads only the quantity, ``status``, ``captured`` and ``peak_force_n``
columns, chunk by chunk) and reports its wall time, its peak resident memory (``ru_maxrss``),
and a check next to the timing: the four quantities with weight are ranked first, in the order
of their weights, and a quantity without weight has a force share whose interval holds 0.
Targets: at most 10 s and 1 GiB for 1e6 rows.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from bench_response import machine_info  # noqa: E402

#: The synthetic force's weights (N per standard deviation of the quantity), largest first.
WEIGHTS = {"dz": 40.0, "peg_chamfer_width": 30.0, "dy": 20.0, "peg_chamfer_angle": 10.0}

BUILD = r"""
import json, sys, numpy as np
from peginsert.study import StudyConfig, run_study
from peginsert.study.evaluator import STUDY_STATUSES
n, out, weights = int(sys.argv[1]), sys.argv[2], json.loads(sys.argv[3])
spec = StudyConfig.default().tolerances
mid = {t.name: t.nominal for t in spec}
scale = {t.name: float(np.std(t.ppf((np.arange(4096) + 0.5) / 4096))) for t in spec}  # each one's sigma
class Synthetic:
    def config(self):
        return {"synthetic": weights}
    def evaluate(self, inputs, case_keys=None):
        m = len(next(iter(inputs.values())))
        force = np.full(m, 100.0)
        for k, w in weights.items():
            force += w * (inputs[k] - mid[k]) / scale[k]
        status = np.where(force > 120.0, STUDY_STATUSES.index("over_force_limit"), STUDY_STATUSES.index("inserted"))
        return {"status": status.astype(np.int8), "captured": np.ones(m, bool), "peak_force_n": force, "cycle_time_s": np.full(m, 0.3)}
r = run_study(spec, Synthetic(), n=n, seed=1, chunk_size=65536, out_dir=out, progress=False)
print(json.dumps({"success": r.success_probability}))
"""

TIME = r"""
import json, resource, sys, time
from peginsert.study.contributors import contributors_of
out, weights = sys.argv[1], json.loads(sys.argv[2])
base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
t = time.perf_counter()
r = contributors_of(out)
elapsed = time.perf_counter() - t
d = r.to_dict()
ranked = [q["name"] for q in d["quantities"]]
by_force = [q["name"] for q in sorted(d["quantities"], key=lambda q: -q["force_share"])]
none = next(q for q in d["quantities"] if q["name"] == "friction")
ok = by_force[:4] == list(weights) and set(ranked[:4]) == set(weights) and none["force_ci"][0] <= 0 <= none["force_ci"][1]
print(json.dumps({"elapsed_s": elapsed, "peak_rss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
                  "rss_before_mib": base, "rows": d["n"], "rows_analysed": d["rows_analysed"], "method": d["method"],
                  "correct": ok, "ranked": ranked, "force_share": {q["name"]: q["force_share"] for q in d["quantities"]}}))
"""


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", default="1e6")
    ap.add_argument("--json", metavar="FILE")
    args = ap.parse_args()
    n = int(float(args.n))
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "study")
        t = time.perf_counter()
        built = subprocess.run(
            [sys.executable, "-c", BUILD, str(n), out, json.dumps(WEIGHTS)], capture_output=True, text=True
        )
        if built.returncode != 0:
            print(built.stderr, file=sys.stderr)
            return 1
        build_s = time.perf_counter() - t
        size = sum(os.path.getsize(os.path.join(out, f)) for f in os.listdir(out))
        done = subprocess.run([sys.executable, "-c", TIME, out, json.dumps(WEIGHTS)], capture_output=True, text=True)
    if done.returncode != 0:
        print(done.stderr, file=sys.stderr)
        return 1
    r = json.loads(done.stdout.strip().splitlines()[-1])
    print(f"study of {n} rows built in {build_s:.1f} s ({size / 2**20:.0f} MiB of Parquet)")
    print("| rows | analysed by RBD-FAST | method | wall s | peak RSS MiB | correct |")
    print("|---|---|---|---|---|---|")
    print(
        f"| {r['rows']:.0e} | {r['rows_analysed']} | {r['method']} | {r['elapsed_s']:.2f} | {r['peak_rss_mib']:.0f} | "
        f"{'yes' if r['correct'] else 'NO'} |"
    )
    print("ranked: " + ", ".join(r["ranked"]))
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump(
                {"machine": machine_info(None), "n": n, "build_s": build_s, "parquet_bytes": size, **r}, f, indent=2
            )
    return 0 if r["correct"] and r["elapsed_s"] <= 10.0 and r["peak_rss_mib"] <= 1024 else 1


if __name__ == "__main__":
    sys.exit(main())
