"""run_study and its storage: identical rows whatever the chunking or executor, directory
safety, detection and repair of corrupt, foreign and missing chunks, Ctrl-C."""

from __future__ import annotations

import hashlib
import json
import math
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from study_double import ClosedFormEvaluator, assert_tables_identical, example_spec

from peginsert import ConfigError, ParameterError, ShapeError
from peginsert.study import (
    SAMPLERS,
    STUDY_STATUSES,
    EvaluatorError,
    StudyDirectoryError,
    StudyWarning,
    ToleranceSpec,
    load_results,
    read_manifest,
    run_study,
    summarize,
)
from peginsert.study.storage import StudyStore, chunk_filename

HERE = Path(__file__).parent
N = 500


def _run(out: Path, **kw: Any) -> Any:
    args: dict[str, Any] = {"n": N, "sampler": "sobol", "seed": 3, "chunk_size": 64, "progress": False}
    args.update(kw)
    return run_study(example_spec(), ClosedFormEvaluator(), out_dir=out, **args)


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.fixture(scope="module")
def reference(tmp_path_factory: pytest.TempPathFactory) -> dict[str, pa.Table]:
    tables = {}
    for sampler in SAMPLERS:
        out = tmp_path_factory.mktemp(f"ref-{sampler}")
        _run(out, sampler=sampler, chunk_size=N)
        tables[sampler] = load_results(out)
    return tables


@pytest.mark.parametrize("sampler", SAMPLERS)
@pytest.mark.parametrize(
    ("chunk_size", "executor", "workers"),
    [(7, "local", None), (128, "local", None), (33, "threads", 1), (50, "threads", 3)],
)
def test_rows_identical_whatever_chunking_and_executor(
    reference: dict[str, pa.Table], tmp_path: Path, sampler: str, chunk_size: int, executor: str, workers: int | None
) -> None:
    result = _run(tmp_path, sampler=sampler, chunk_size=chunk_size, executor=executor, workers=workers)
    table = load_results(tmp_path)
    assert_tables_identical(table, reference[sampler])
    assert result.n == N and result.chunk_size == chunk_size
    assert result.chunks_evaluated == -(-N // chunk_size)


def test_table_layout_and_summary(tmp_path: Path) -> None:
    result = _run(tmp_path)
    table = load_results(tmp_path)
    spec = example_spec()
    assert table.column_names == ["index", *spec.names, "status", "captured", "peak_force_n", "cycle_time_s"]
    assert table.column("index").to_pylist() == list(range(N))
    assert table.schema.field("status").type == pa.dictionary(pa.int8(), pa.string())
    assert set(table.column("status").to_pylist()) <= set(STUDY_STATUSES)
    codes = np.array([STUDY_STATUSES.index(s) for s in table.column("status").to_pylist()])
    expected = summarize(
        codes,
        table.column("captured").to_numpy(),
        table.column("peak_force_n").to_numpy(),
        table.column("cycle_time_s").to_numpy(),
    )
    for f in (
        "n",
        "counts",
        "capture_probability",
        "capture_ci",
        "success_probability",
        "success_ci",
        "peak_force_n",
        "cycle_time_s",
    ):
        assert getattr(result, f) == getattr(expected, f), f
    d = json.loads(result.to_json())
    assert d["config_hash"] == result.config_hash and d["n"] == N and d["out_dir"] == str(tmp_path)
    # The test double's statuses all occur in this study.
    assert result.counts["diverged"] > 0 and result.counts["inserted"] > 0
    # Only the requested columns, still sorted by index.
    part = load_results(tmp_path, columns=["peak_force_n"])
    assert part.column_names == ["index", "peak_force_n"]


def test_manifest(tmp_path: Path) -> None:
    result = _run(tmp_path)
    m = read_manifest(tmp_path)
    assert m["format"] == "peginsert.study/1" and m["complete"] is True
    assert m["config_hash"] == result.config_hash
    assert (m["seed"], m["sampler"], m["n"], m["chunk_size"], m["n_chunks"]) == (3, "sobol", N, 64, 8)
    assert m["statuses"] == list(STUDY_STATUSES)
    assert [c["name"] for c in m["columns"]][:2] == ["index", "dx"]
    import peginsert

    assert m["package_version"] == peginsert.__version__
    for c in m["chunks"]:
        path = tmp_path / c["file"]
        assert _sha(path) == c["sha256"] and c["rows"] == c["stop"] - c["start"]
        meta = pq.read_schema(path).metadata
        assert meta[b"peginsert.config_hash"] == result.config_hash.encode()
        assert meta[b"peginsert.chunk"] == str(c["chunk"]).encode()
    assert sorted(p.name for p in tmp_path.iterdir() if not p.name.startswith(".")) == sorted(
        ["manifest.json"] + [chunk_filename(i) for i in range(8)]
    )


def test_no_out_dir(tmp_path: Path) -> None:
    with_dir = _run(tmp_path)
    without = run_study(example_spec(), ClosedFormEvaluator(), n=N, seed=3, chunk_size=64, progress=False)
    assert without.out_dir is None
    assert without.counts == with_dir.counts and without.peak_force_n == with_dir.peak_force_n
    with pytest.raises(ParameterError) as info:
        run_study(example_spec(), ClosedFormEvaluator(), n=N, resume=True)
    assert info.value.field == "resume"


def test_spec_as_path_or_mapping(tmp_path: Path) -> None:
    path = tmp_path / "tol.toml"
    example_spec().to_toml(path)
    a = run_study(path, ClosedFormEvaluator(), n=50, progress=False)
    b = run_study({"tolerances": example_spec().to_mapping()}, ClosedFormEvaluator(), n=50, progress=False)
    assert a.config_hash == b.config_hash and a.counts == b.counts


def test_directory_refusals(tmp_path: Path) -> None:
    out = tmp_path / "study"
    first = _run(out)
    # This study again, without resume.
    with pytest.raises(StudyDirectoryError, match="resume=True") as info:
        _run(out)
    assert str(out) in str(info.value)
    # Another study (another seed), with or without resume.
    for resume in (False, True):
        with pytest.raises(StudyDirectoryError, match="different study") as info:
            _run(out, seed=4, resume=resume)
        assert str(out) in str(info.value) and info.value.field == "out_dir"
    # Another evaluator configuration is another study too.
    with pytest.raises(StudyDirectoryError, match="different study"):
        run_study(
            example_spec(),
            ClosedFormEvaluator(force_limit_n=61.0),
            n=N,
            seed=3,
            chunk_size=64,
            out_dir=out,
            resume=True,
            progress=False,
        )
    # But the evaluator's delay is not part of its configuration.
    again = run_study(
        example_spec(), ClosedFormEvaluator(delay_s=1e-6), n=N, seed=3, out_dir=out, resume=True, progress=False
    )
    assert again.config_hash == first.config_hash and again.chunks_evaluated == 0 and again.chunk_size == 64
    # Another chunk size on resume.
    with pytest.raises(StudyDirectoryError, match="chunk_size=64"):
        _run(out, chunk_size=65, resume=True)
    # A directory of unrelated files.
    other = tmp_path / "data"
    other.mkdir()
    (other / "notes.txt").write_text("mine")
    with pytest.raises(StudyDirectoryError, match="not empty"):
        _run(other)
    assert (other / "notes.txt").read_text() == "mine"
    # A directory another process (here: another open) is writing.
    store = StudyStore.open(
        tmp_path / "busy",
        config_hash="x" * 64,
        config={},
        seed=0,
        sampler="sobol",
        n=10,
        chunk_size=5,
        quantities=("dx",),
        statuses=STUDY_STATUSES,
        resume=False,
        default_chunk_size=5,
    )
    try:
        with pytest.raises(StudyDirectoryError, match="another process"):
            _run(tmp_path / "busy", resume=True)
    finally:
        store.close()
    # Nothing above changed the study.
    assert read_manifest(out)["config_hash"] == first.config_hash


def _flip(path: Path, offset: int) -> None:
    data = bytearray(path.read_bytes())
    data[offset] ^= 0xFF
    path.write_bytes(bytes(data))


def test_corrupt_foreign_and_missing_chunks_are_redone(tmp_path: Path) -> None:
    out, other = tmp_path / "a", tmp_path / "b"
    _run(out)
    _run(other, seed=99)
    original = load_results(out)
    shas = {i: _sha(out / chunk_filename(i)) for i in range(8)}
    _flip(out / chunk_filename(1), len((out / chunk_filename(1)).read_bytes()) // 2)  # bytes flipped
    data = (out / chunk_filename(2)).read_bytes()
    (out / chunk_filename(2)).write_bytes(data[: len(data) // 3])  # truncated
    (out / chunk_filename(3)).unlink()  # missing
    shutil.copy(other / chunk_filename(4), out / chunk_filename(4))  # foreign, checksum differs
    # Foreign with a forged manifest entry (its checksum matches): caught by the metadata.
    shutil.copy(other / chunk_filename(5), out / chunk_filename(5))
    manifest = json.loads((out / "manifest.json").read_text())
    for c in manifest["chunks"]:
        if c["chunk"] == 5:
            c["sha256"] = _sha(out / chunk_filename(5))
    (out / "manifest.json").write_text(json.dumps(manifest))
    # Reading the damaged directory refuses rather than returning wrong rows.
    with pytest.raises(StudyDirectoryError, match="corrupt"):
        load_results(out)
    with pytest.warns(StudyWarning) as record:
        result = _run(out, resume=True)
    messages = " ".join(str(w.message) for w in record)
    assert "chunk 5 is foreign" in messages and "chunk 3 is missing" in messages and "chunk 1 is corrupt" in messages
    assert result.chunks_redone == (1, 2, 3, 4, 5)
    assert result.chunks_evaluated == 5
    assert_tables_identical(load_results(out), original)
    assert {i: _sha(out / chunk_filename(i)) for i in range(8)} == shas


def test_wrong_schema_chunk_is_redone(tmp_path: Path) -> None:
    _run(tmp_path)
    path = tmp_path / chunk_filename(0)
    t = pq.read_table(path)
    pq.write_table(t.drop_columns(["friction"]).replace_schema_metadata(t.schema.metadata), path)
    manifest = json.loads((tmp_path / "manifest.json").read_text())
    manifest["chunks"][0]["sha256"] = _sha(path)
    (tmp_path / "manifest.json").write_text(json.dumps(manifest))
    with pytest.warns(StudyWarning, match="wrong schema"):
        result = _run(tmp_path, resume=True)
    assert result.chunks_redone == (0,)


def test_unlisted_and_temporary_files_are_replaced(tmp_path: Path) -> None:
    _run(tmp_path)
    reference = load_results(tmp_path)
    manifest = json.loads((tmp_path / "manifest.json").read_text())
    manifest["chunks"] = manifest["chunks"][:3]
    manifest["complete"] = False
    (tmp_path / "manifest.json").write_text(json.dumps(manifest))
    _flip(tmp_path / chunk_filename(6), 40)  # not listed: redone whatever it holds
    (tmp_path / ".chunk-000007.parquet.tmp-12345").write_bytes(b"partial")
    result = _run(tmp_path, resume=True)
    assert result.chunks_evaluated == 5 and result.chunks_redone == ()
    assert not any(".tmp-" in p.name for p in tmp_path.iterdir())
    assert_tables_identical(load_results(tmp_path), reference)


class _BadShape(ClosedFormEvaluator):
    def evaluate(self, inputs: Any, case_keys: Any = None) -> dict[str, Any]:
        out = super().evaluate(inputs, case_keys)
        out["peak_force_n"] = out["peak_force_n"][:-1]
        return out


class _BadCode(ClosedFormEvaluator):
    def evaluate(self, inputs: Any, case_keys: Any = None) -> dict[str, Any]:
        out = super().evaluate(inputs, case_keys)
        out["status"] = np.full_like(out["status"], len(STUDY_STATUSES))
        return out


def test_evaluator_errors_leave_a_consistent_directory(tmp_path: Path) -> None:
    with pytest.raises(ShapeError):
        run_study(example_spec(), _BadShape(), n=20, out_dir=tmp_path / "a", progress=False)
    with pytest.raises(EvaluatorError, match=f"status code {len(STUDY_STATUSES)}"):
        run_study(example_spec(), _BadCode(), n=20, out_dir=tmp_path / "b", progress=False)
    m = read_manifest(tmp_path / "b")
    assert m["chunks"] == [] and m["complete"] is False
    with pytest.raises(ParameterError) as info:
        run_study(example_spec(), object(), n=20)  # type: ignore[arg-type]
    assert info.value.field == "evaluator"
    with pytest.raises(ParameterError) as info:
        run_study(example_spec(), ClosedFormEvaluator(), n=0)
    assert info.value.field == "n"
    with pytest.raises(ParameterError) as info:
        run_study(example_spec(), ClosedFormEvaluator(), n=10, executor="processes")
    assert info.value.field == "executor"


def test_progress_bar_is_silent_without_a_terminal(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    run_study(example_spec(), ClosedFormEvaluator(), n=100, chunk_size=10, out_dir=tmp_path, progress=True)
    captured = capsys.readouterr()
    assert captured.err == "" and captured.out == ""


def _wait_for_chunks(out: Path, k: int, proc: subprocess.Popen[bytes], timeout: float = 30.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        assert proc.poll() is None, proc.communicate()
        try:
            if len(read_manifest(out)["chunks"]) >= k:
                return
        except StudyDirectoryError:
            pass
        time.sleep(0.02)
    raise AssertionError("the study did not progress")


def test_ctrl_c_stops_cleanly_and_says_how_to_resume(tmp_path: Path) -> None:
    out = tmp_path / "s"
    cmd = [sys.executable, str(HERE / "study_crash_script.py"), str(out), "1000", "50", "0.1"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=HERE)
    _wait_for_chunks(out, 2, proc)
    proc.send_signal(signal.SIGINT)
    _, stderr = proc.communicate(timeout=30)
    assert proc.returncode == 130, stderr.decode()
    message = stderr.decode()
    assert "resume=True" in message and str(out) in message
    m = read_manifest(out)
    assert 2 <= len(m["chunks"]) < 20 and m["complete"] is False
    for c in m["chunks"]:
        assert _sha(out / c["file"]) == c["sha256"]
    resumed = run_study(
        example_spec(), ClosedFormEvaluator(), n=1000, chunk_size=50, seed=7, out_dir=out, resume=True, progress=False
    )
    assert resumed.chunks_evaluated == 20 - len(m["chunks"])
    fresh = tmp_path / "fresh"
    run_study(example_spec(), ClosedFormEvaluator(), n=1000, chunk_size=50, seed=7, out_dir=fresh, progress=False)
    assert_tables_identical(load_results(out), load_results(fresh))


def test_empty_spec_and_bad_confidence_are_refused_before_the_run(tmp_path: Path) -> None:
    with pytest.raises(ConfigError) as info:
        run_study(ToleranceSpec(), ClosedFormEvaluator(), n=10, out_dir=tmp_path / "a")
    assert info.value.field == "tolerances"
    with pytest.raises(ParameterError) as info2:
        run_study(example_spec(), ClosedFormEvaluator(), n=10, out_dir=tmp_path / "b", confidence=1.5)
    assert info2.value.field == "confidence"
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()


def test_non_finite_evaluator_configuration_is_stored_and_resumable(tmp_path: Path) -> None:
    evaluator = ClosedFormEvaluator(force_limit_n=math.inf)
    first = run_study(example_spec(), evaluator, n=100, chunk_size=30, out_dir=tmp_path, progress=False)
    m = read_manifest(tmp_path)
    assert m["config"]["extra"]["evaluator"]["config"]["force_limit_n"] == "inf"
    assert first.counts["over_force_limit"] == 0
    again = run_study(example_spec(), evaluator, n=100, out_dir=tmp_path, resume=True, progress=False)
    assert again.config_hash == first.config_hash and again.chunks_evaluated == 0


class _StopAtFirstChunk(ClosedFormEvaluator):
    """Records the memory traced when the first chunk is evaluated, then stops the study."""

    def evaluate(self, inputs: Any, case_keys: Any = None) -> dict[str, Any]:
        import tracemalloc

        _StopAtFirstChunk.traced = tracemalloc.get_traced_memory()
        raise KeyboardInterrupt


@pytest.mark.parametrize(("sampler", "n", "chunk_size"), [("random", 2**27, 128), ("lhs", 2**40, 10_000)])
def test_study_set_up_memory_is_independent_of_n(tmp_path: Path, sampler: str, n: int, chunk_size: int) -> None:
    """The runner materialises nothing per chunk before the first chunk runs: 2**20 chunks (or
    1.1e8) of set-up take no more memory than a handful of rows (a list of the chunks alone
    would be 8 bytes a chunk, plus a dict of ranges about 100 bytes a chunk)."""
    import tracemalloc

    tracemalloc.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            run_study(
                example_spec(),
                _StopAtFirstChunk(),
                n=n,
                sampler=sampler,
                chunk_size=chunk_size,
                out_dir=tmp_path / "s",
                progress=False,
            )
    finally:
        tracemalloc.stop()
    current, peak = _StopAtFirstChunk.traced
    assert peak < 8 * 2**20, f"set-up traced a peak of {peak / 2**20:.1f} MiB for {n // chunk_size} chunks"
    manifest = read_manifest(tmp_path / "s")
    assert manifest["n_chunks"] == -(-n // chunk_size) and manifest["chunks"] == []


def test_study_refuses_n_past_the_sampler_bound() -> None:
    from peginsert.study.sampling import MAX_SAMPLES

    for sampler, bound in MAX_SAMPLES.items():
        with pytest.raises(ParameterError) as e:
            run_study(example_spec(), ClosedFormEvaluator(), n=bound + 1, sampler=sampler, progress=False)
        assert (
            e.value.field == "n" and str(bound) in e.value.allowed or f"2**{bound.bit_length() - 1}" in e.value.allowed
        )


def test_the_configuration_hash_does_not_depend_on_how_the_scenario_file_is_laid_out(planned: Any) -> None:
    import dataclasses

    import tomli_w

    from peginsert._toml import tomllib
    from peginsert.scenario import Scenario
    from peginsert.study import PlanEvaluator
    from peginsert.study._hashing import canonical_json

    evaluator = PlanEvaluator.from_plan(planned(Scenario.default(), baseline=False))
    # The same table written plainly (no comments, one number a line) hashes the same ...
    plain = dataclasses.replace(evaluator, scenario_toml=tomli_w.dumps(tomllib.loads(evaluator.scenario_toml)))
    assert plain.scenario_toml != evaluator.scenario_toml
    assert canonical_json(plain.config()) == canonical_json(evaluator.config())
    # ... and a changed value does not.
    table = tomllib.loads(evaluator.scenario_toml)
    table["contact"]["friction"] = 0.2
    changed = dataclasses.replace(evaluator, scenario_toml=tomli_w.dumps(table))
    assert canonical_json(changed.config()) != canonical_json(evaluator.config())
