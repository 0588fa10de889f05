"""Runs a study of the test double in its own process, for the crash and Ctrl-C tests.

    python tests/study_crash_script.py OUT_DIR N CHUNK_SIZE DELAY_S [--resume] [--sampler S]

Prints the result's JSON on success; on Ctrl-C prints the interruption message to stderr and
exits with status 130. SIGINT raises KeyboardInterrupt even when the parent runs with SIGINT
ignored (a background shell job, as a CI script may be): Python would otherwise inherit the
ignored disposition and the Ctrl-C test's signal would do nothing.
"""

from __future__ import annotations

import argparse
import signal
import sys

from study_double import ClosedFormEvaluator, example_spec

from peginsert.study import StudyInterrupted, run_study


def main() -> int:
    signal.signal(signal.SIGINT, signal.default_int_handler)
    p = argparse.ArgumentParser()
    p.add_argument("out_dir")
    p.add_argument("n", type=int)
    p.add_argument("chunk_size", type=int)
    p.add_argument("delay_s", type=float)
    p.add_argument("--resume", action="store_true")
    p.add_argument("--sampler", default="sobol")
    p.add_argument("--seed", type=int, default=7)
    a = p.parse_args()
    try:
        result = run_study(
            example_spec(),
            ClosedFormEvaluator(delay_s=a.delay_s),
            n=a.n,
            chunk_size=a.chunk_size,
            sampler=a.sampler,
            seed=a.seed,
            out_dir=a.out_dir,
            resume=a.resume,
            progress=False,
        )
    except StudyInterrupted as e:
        print(f"interrupted: {e}", file=sys.stderr, flush=True)
        return 130
    print(result.to_json())
    return 0


if __name__ == "__main__":
    sys.exit(main())
