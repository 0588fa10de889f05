"""kill -9 at arbitrary instants, then resume: the result equals the uninterrupted run, bit for bit."""

from __future__ import annotations

import hashlib
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from study_double import ClosedFormEvaluator, assert_tables_identical, example_spec

from peginsert.study import StudyDirectoryError, load_results, read_manifest, run_study

HERE = Path(__file__).parent
# 30 chunks of ~100 ms each: long enough that the first run is still going when this process,
# starved of CPU on a loaded 2-core machine (pytest -n auto), next reads the manifest.
N, CHUNK, DELAY = 1200, 40, 0.1


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _start(out: Path, sampler: str, resume: bool) -> subprocess.Popen[bytes]:
    cmd = [
        sys.executable,
        str(HERE / "study_crash_script.py"),
        str(out),
        str(N),
        str(CHUNK),
        str(DELAY),
        "--sampler",
        sampler,
    ]
    if resume:
        cmd.append("--resume")
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=HERE)


def _chunks_listed(out: Path) -> int:
    try:
        return len(read_manifest(out)["chunks"])
    except StudyDirectoryError:
        return 0


def _assert_consistent(out: Path) -> None:
    """Whatever instant the kill hit: a readable manifest whose every chunk checks out."""
    m = read_manifest(out)
    for c in m["chunks"]:
        assert _sha(out / c["file"]) == c["sha256"], c
    load_results(out)


@pytest.mark.slow
@pytest.mark.parametrize("sampler", ["sobol", "lhs"])
def test_kill_9_then_resume_equals_uninterrupted(tmp_path: Path, sampler: str) -> None:
    ref = tmp_path / "ref"
    run_study(
        example_spec(),
        ClosedFormEvaluator(),
        n=N,
        chunk_size=CHUNK,
        sampler=sampler,
        seed=7,
        out_dir=ref,
        progress=False,
    )
    out = tmp_path / "killed"
    rng = random.Random(sampler)
    # First kill once a few chunks are listed; then kills at random instants of later runs.
    proc = _start(out, sampler, resume=False)
    deadline = time.monotonic() + 60
    while _chunks_listed(out) < 4:
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline
        time.sleep(0.01)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    _assert_consistent(out)
    before = _chunks_listed(out)
    assert 4 <= before < N // CHUNK
    for _ in range(2):
        listed = _chunks_listed(out)
        proc = _start(out, sampler, resume=True)
        # Wait for progress past what was there, then kill after a random extra delay.
        deadline = time.monotonic() + 60
        while _chunks_listed(out) <= listed and proc.poll() is None:
            assert time.monotonic() < deadline
            time.sleep(0.005)
        time.sleep(rng.uniform(0.0, 0.1))
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        _assert_consistent(out)
    assert _chunks_listed(out) < N // CHUNK, "the runs finished before they could be killed"
    result = run_study(
        example_spec(),
        ClosedFormEvaluator(),
        n=N,
        chunk_size=CHUNK,
        sampler=sampler,
        seed=7,
        out_dir=out,
        resume=True,
        progress=False,
    )
    assert result.chunks_evaluated < N // CHUNK
    assert read_manifest(out)["complete"] is True
    assert_tables_identical(load_results(out), load_results(ref))
    ref_chunks = {c["file"]: c["sha256"] for c in read_manifest(ref)["chunks"]}
    out_chunks = {c["file"]: c["sha256"] for c in read_manifest(out)["chunks"]}
    assert out_chunks == ref_chunks
    assert all(_sha(out / f) == s for f, s in ref_chunks.items())
