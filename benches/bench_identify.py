"""``peginsert identify`` on a step response (issue 11): 2,000 samples at each of three poses,
in at most 5 s. Run on demand, never in CI::

    python benches/bench_identify.py [--samples 2000] [--rate 2000] [--repeat 3] [--wait-quiet S] [--json out.json]

The data: the Adept One with its servo gains perturbed (Kp x 0.7, 1.3, 0.9; Kd x 1.2, 0.8, 1.1)
holds three poses and takes a step of wrench at each (the response model's own step response,
computed at dt = 2.5e-5 s, four times finer than the fit's model), sampled ``--samples`` times
at ``--rate`` Hz per pose; the deflection read with 1 um (10 urad) noise and the wrench with
0.5 N (0.02 N m) noise, written as one step CSV. The fit starts from the unperturbed Adept One.

Timed, each ``--repeat`` times (best and worst):

- **cli**: ``peginsert identify --step FILE --json`` in a fresh interpreter (wall time from start
  to exit: imports, reading and checking the CSV, the fit, the report);
- **cli + payload + plot**: the same with ``--fit payload --plot FILE.png``;
- **fit**: ``identify(robot, step=data)`` in process on the data already read (the least
  squares alone), with the number of response-model calls.

Each row also gives ``other``: the cores' worth of CPU other processes used during its runs
(from ``/proc/stat``; the machine is shared), the worst of the runs; ``--wait-quiet S`` waits up
to S seconds for a quiet machine before each run.

The check beside the timing (``correct``): every gain is recovered within three reported
standard errors of the truth, and reported determined (with the payload fitted, the wrench
readings' noise correlates Kp1 with m4 above 0.95, and the report says so: there the check is
the three standard errors alone, the undetermined column shows the rest).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from typing import Any

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import numpy as np  # noqa: E402
from bench_response import machine_info  # noqa: E402
from response_bench.harness import _busy_cpu_seconds, wait_until_quiet  # noqa: E402

KP_FACTORS = (0.7, 1.3, 0.9)
KD_FACTORS = (1.2, 0.8, 1.1)
POSES_DEG = ((0.0, 90.0, -90.0), (30.0, 60.0, 0.0), (-20.0, 120.0, 45.0))
STEPS = ((40.0, 20.0, 1.0), (-20.0, 40.0, -1.5), (30.0, -30.0, 2.0))
DEFLECTION_NOISE = (1e-6, 1e-6, 1e-5)
FORCE_NOISE = (0.5, 0.5, 0.02)
TRUTH_DT = 2.5e-5
TARGET_S = 5.0
LABELS = {
    "Kp1": ("servo_stiffness", 0),
    "Kp2": ("servo_stiffness", 1),
    "Kp4": ("servo_stiffness", 2),
    "Kd1": ("servo_damping", 0),
    "Kd2": ("servo_damping", 1),
    "Kd4": ("servo_damping", 2),
}


def truth() -> Any:
    import peginsert as pg

    prior = pg.Scara.adept_one()
    return prior.replace(
        servo_stiffness=tuple(np.array(prior.servo_stiffness) * KP_FACTORS),
        servo_damping=tuple(np.array(prior.servo_damping) * KD_FACTORS),
    )


def write_step_csv(path: str, samples: int, rate_hz: float, seed: int = 0) -> None:
    import peginsert as pg
    from peginsert.identify import STEP_COLUMNS

    rng = np.random.default_rng(seed)
    t = np.arange(samples) / rate_hz
    every = rate_hz * TRUTH_DT
    if abs(1.0 / every - round(1.0 / every)) > 1e-9:
        raise SystemExit(f"--rate must divide 1 / {TRUTH_DT} s")
    poses = np.radians(POSES_DEG)
    b = pg.simulate_response_batch(truth(), poses, np.array(STEPS), duration=float(t[-1]), dt=TRUTH_DT)
    d = b.deflection[:, np.round(t / TRUTH_DT).astype(int)]
    with open(path, "w", encoding="utf-8") as f:
        f.write(",".join(STEP_COLUMNS) + "\n")
        for k, (q, w) in enumerate(zip(poses, STEPS)):
            wn = np.array(w) + rng.normal(0.0, FORCE_NOISE, (samples, 3))
            dn = d[k] + rng.normal(0.0, DEFLECTION_NOISE, (samples, 3))
            for i in range(samples):
                f.write(
                    ",".join(
                        [
                            f"pose{k + 1}",
                            repr(float(t[i])),
                            *map(repr, map(float, q)),
                            *map(repr, map(float, wn[i])),
                            *map(repr, map(float, dn[i])),
                        ]
                    )
                    + "\n"
                )


def check(parameters: list[dict[str, Any]], determined: bool = True) -> tuple[bool, float]:
    """Every gain within 3 standard errors of the truth (and, with ``determined``, reported
    determined); the largest |z|."""
    tr = truth()
    ok, worst = True, 0.0
    for p in parameters:
        if p["label"] not in LABELS:
            continue
        field, j = LABELS[p["label"]]
        z = abs(p["value"] - getattr(tr, field)[j]) / p["standard_error"]
        worst = max(worst, z)
        ok = ok and z < 3.0 and (p["status"] == "determined" or not determined)
    return ok, worst


class Other:
    """Cores' worth of CPU other processes use between ``start()`` and ``stop()``."""

    def start(self) -> None:
        self.busy, self.own, self.t = _busy_cpu_seconds(), _cpu_self_and_children(), time.perf_counter()

    def stop(self) -> float:
        busy, own, t = _busy_cpu_seconds(), _cpu_self_and_children(), time.perf_counter()
        if busy is None or self.busy is None:
            return float("nan")
        return max(0.0, (busy - self.busy) - (own - self.own)) / (t - self.t)


def _cpu_self_and_children() -> float:
    r, c = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime + c.ru_utime + c.ru_stime


def run_cli(args: list[str]) -> tuple[float, dict[str, Any]]:
    t = time.perf_counter()
    script = os.path.join(os.path.dirname(sys.executable), "peginsert")
    command = (
        [script]
        if os.path.exists(script)
        else [sys.executable, "-c", "import sys; from peginsert.cli import main; sys.exit(main())"]
    )
    done = subprocess.run([*command, "identify", *args, "--json"], capture_output=True, text=True)
    elapsed = time.perf_counter() - t
    if done.returncode != 0:
        raise SystemExit(f"peginsert identify failed ({done.returncode}): {done.stderr}")
    return elapsed, json.loads(done.stdout)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--samples", type=int, default=2000, help="samples per pose (default 2000)")
    ap.add_argument("--rate", type=float, default=2000.0, help="sample rate (Hz, default 2000)")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument(
        "--wait-quiet", type=float, default=0.0, metavar="S", help="wait up to S s for a quiet machine before each run"
    )
    ap.add_argument("--json", metavar="FILE")
    args = ap.parse_args()

    import peginsert as pg
    import peginsert.identify.fit as fit_module
    from peginsert.identify import identify, read_step_csv

    machine = machine_info(None)
    print(
        f"machine: {machine['cpu']}, {machine['logical_cpus']} logical CPUs, simd_isa() = {machine['simd_isa']}, "
        f"Python {machine['python']}, numpy {machine['numpy']}, load average {os.getloadavg()[0]:.1f}"
    )
    results: dict[str, Any] = {"machine": machine, "samples_per_pose": args.samples, "rate_hz": args.rate, "runs": {}}
    meter = Other()
    with tempfile.TemporaryDirectory() as tmp:
        csv_path = os.path.join(tmp, "step.csv")
        write_step_csv(csv_path, args.samples, args.rate)
        rows = 3 * args.samples
        variants = {
            "cli": ["--step", csv_path],
            "cli + payload + plot": ["--step", csv_path, "--fit", "payload", "--plot", os.path.join(tmp, "fit.png")],
        }
        for name, cli_args in variants.items():
            times, others, correct, worst = [], [], True, 0.0
            for _ in range(args.repeat):
                wait_until_quiet(args.wait_quiet)
                meter.start()
                elapsed, doc = run_cli(cli_args)
                others.append(meter.stop())
                ok, z = check(doc["parameters"], determined="payload" not in name)
                times.append(elapsed)
                correct, worst = correct and ok, max(worst, z)
            results["runs"][name] = {
                "wall_s": times,
                "other_cores": others,
                "correct": correct,
                "max_abs_z": worst,
                "undetermined": doc["undetermined"],
            }
        data = read_step_csv(csv_path, pg.Scara.adept_one())
        calls = [0]
        original = fit_module.predict_step

        def counted(*a: Any, **k: Any) -> Any:
            calls[0] += 1
            return original(*a, **k)

        fit_module.predict_step = counted  # type: ignore[assignment]
        times, others, correct, worst = [], [], True, 0.0
        for _ in range(args.repeat):
            wait_until_quiet(args.wait_quiet)
            calls[0] = 0
            meter.start()
            t = time.perf_counter()
            report = identify(pg.Scara.adept_one(), step=data)
            times.append(time.perf_counter() - t)
            others.append(meter.stop())
            ok, z = check([p.to_dict() for p in report.parameters])
            correct, worst = correct and ok, max(worst, z)
        fit_module.predict_step = original  # type: ignore[assignment]
        results["runs"]["fit"] = {
            "wall_s": times,
            "other_cores": others,
            "correct": correct,
            "max_abs_z": worst,
            "model_calls": calls[0],
            "undetermined": list(report.undetermined),
        }

    print(f"step response: {args.samples} samples at {args.rate:g} Hz at each of 3 poses ({rows} rows)")
    print(
        f"| run | wall s, best - worst of {args.repeat} (target {TARGET_S:g}) | other | correct (max abs z) | undetermined |"
    )
    print("|---|---|---|---|---|")
    for name, r in results["runs"].items():
        extra = f", {r['model_calls']} response-model calls" if "model_calls" in r else ""
        print(
            f"| {name} | {min(r['wall_s']):.2f} - {max(r['wall_s']):.2f}{extra} | {max(r['other_cores']):.2f} | "
            f"{'yes' if r['correct'] else 'NO'} ({r['max_abs_z']:.2f}) | {', '.join(r['undetermined']) or 'none'} |"
        )
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump(results, f, indent=2)
    cli = results["runs"]["cli"]
    return 0 if cli["correct"] and min(cli["wall_s"]) <= TARGET_S else 1


if __name__ == "__main__":
    sys.exit(main())
