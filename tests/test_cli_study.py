"""``peginsert study`` end to end with the real evaluator: the JSON summary and its worst case,
resumption after ``kill -9`` and Ctrl-C, a Dask scheduler, the plot, and the refusals of bad
configurations (exit code 2 naming the key, the file or the directory)."""

from __future__ import annotations

import hashlib
import json
import pickle
import re
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from cli_call import run_cli as _main
from scipy import stats
from study_double import assert_tables_identical

from peginsert.errors import ParameterError
from peginsert.planner import Plan, plan_insertion
from peginsert.study import StudyDirectoryError, ToleranceSpec, load_results, read_manifest, replay, run, study_config
from peginsert.study.config import StudyConfig
from peginsert.study.plan_evaluator import PlanEvaluator

HERE = Path(__file__).parent
# The in-process studies plan their nominal scenario once (the subprocess ones plan their own).
pytestmark = pytest.mark.usefixtures("plan_once")

#: The crash and Ctrl-C runs: the default study, 50 chunks of 40 rows (about 100 ms each).
N_RESUME, CHUNK_RESUME = 2000, 40
N_CHUNKS = N_RESUME // CHUNK_RESUME
#: Differs between runs of the same study.
RUN_FIELDS = ("elapsed_s", "study_elapsed_s", "timings_s", "out_dir", "chunks_evaluated", "chunks_redone", "figures")


@pytest.fixture(scope="module")
def default_plan(planned: Callable[..., Plan]) -> Plan:
    """The default study's nominal plan (no baseline), made once for the library calls."""
    return planned(StudyConfig.default().scenario, baseline=False)


@pytest.fixture(scope="module")
def full_plan(planned: Callable[..., Plan]) -> Plan:
    """The default study's nominal plan with its baseline, made once for the tests of what a
    study reports about the form it studies (not of planning)."""
    return planned(StudyConfig.default().scenario)


def _study_args(out: Path, *extra: str) -> list[str]:
    return [
        "study",
        "--n",
        str(N_RESUME),
        "--chunk-size",
        str(CHUNK_RESUME),
        "--out",
        str(out),
        "--no-worst-case",
        "--robust",
        "0",
        "--no-progress",
        *extra,
    ]


def _same_study(a: dict[str, Any], b: dict[str, Any]) -> None:
    assert {k: v for k, v in a.items() if k not in RUN_FIELDS} == {k: v for k, v in b.items() if k not in RUN_FIELDS}


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _listed(out: Path) -> int:
    try:
        return len(read_manifest(out)["chunks"])
    except StudyDirectoryError:
        return 0


def _wait_for_chunks(out: Path, k: int, proc: subprocess.Popen[bytes]) -> None:
    deadline = time.monotonic() + 60
    while _listed(out) < k:
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, "the study did not progress"
        time.sleep(0.005)


def _assert_resumable(out: Path) -> dict[str, Any]:
    m = read_manifest(out)
    assert m["complete"] is False and 0 < len(m["chunks"]) < N_CHUNKS, len(m["chunks"])
    for c in m["chunks"]:
        assert _sha(out / c["file"]) == c["sha256"], c
    return m


def _write_config(path: Path, **changes: str) -> Path:
    """The default study written by ``--write-config``, with lines replaced (key -> new line)."""
    rc, out, _ = _main("study", "--write-config", path)
    assert rc == 0 and str(path) in out
    text = path.read_text()
    for key, line in changes.items():
        text, k = re.subn(rf"^{key} = .*$", line, text, count=1, flags=re.M)
        assert k == 1, key
    path.write_text(text)
    return path


def test_the_written_config_documents_every_quantity_and_form(tmp_path: Path) -> None:
    from peginsert.study.quantities import QUANTITIES
    from peginsert.study.tolerances import DISTRIBUTIONS

    text = _write_config(tmp_path / "study.toml").read_text()
    comments = "\n".join(line for line in text.splitlines() if line.startswith("#"))
    for name in QUANTITIES:
        assert re.search(rf"\b{name}\b", comments), name
    for form in DISTRIBUTIONS:
        assert f'distribution = "{form}"' in comments, form
    # Each documented form parses as written.
    forms = [
        '{ distribution = "normal", mean = 0.1, sigma = 0.01 }',
        '{ distribution = "uniform", bounds = [0.08, 0.15] }',
        '{ distribution = "fixed", value = 0.3 }',
        "0.3",
    ]
    line = 'friction = { distribution = "uniform", bounds = [0.08, 0.15] }'
    assert line in text
    for form, kind in zip(forms, ["normal", "uniform", "fixed", "fixed"]):
        path = tmp_path / "f.toml"
        path.write_text(text.replace(line, f"friction = {form}"))
        assert StudyConfig.from_toml(path).tolerances["friction"].distribution == kind


@pytest.fixture(scope="module")
def plan_pickle(default_plan: Plan, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The default plan for the process tests (``study_cli_script.py --plan``): planned once here,
    not again in each process."""
    path = tmp_path_factory.mktemp("plan") / "default.pickle"
    path.write_bytes(pickle.dumps((StudyConfig.default().scenario.to_toml(), False, default_plan)))
    return path


@pytest.fixture(scope="module")
def reference(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, Any]]:
    """The crash tests' study, uninterrupted."""
    out = tmp_path_factory.mktemp("cli") / "reference"
    rc, stdout, stderr = _main(*_study_args(out, "--json"))
    assert rc == 0, stderr
    return out, json.loads(stdout)


# -- the summary -------------------------------------------------------------------------------


def _assert_exact_intervals(d: dict[str, Any]) -> None:
    n, counts = d["n"], d["counts"]
    assert sum(counts.values()) == n
    # not_captured is exactly the geometric decision, so the two counts agree.
    assert d["n_captured"] == n - counts["not_captured"]
    assert d["n_success"] == counts["inserted"]
    assert d["capture_probability"] == d["n_captured"] / n
    assert d["success_probability"] == counts["inserted"] / n
    for k, ci in ((d["n_captured"], d["capture_ci"]), (counts["inserted"], d["success_ci"])):
        ref = stats.binomtest(k, n).proportion_ci(confidence_level=d["confidence"], method="exact")
        assert ci == pytest.approx([ref.low, ref.high], rel=1e-9, abs=1e-12)


def test_the_command_prints_the_library_call(tmp_path: Path) -> None:
    """``peginsert study --json`` is ``peginsert.study.run(config).to_dict()`` (but for the run's
    timings), and its text summary is the report's."""
    cfg = _write_config(tmp_path / "study.toml", n="n = 256", robust_probability="robust_probability = 0.0")
    rc, stdout, stderr = _main("study", "--config", cfg, "--json", "--no-progress", "--no-worst-case")
    assert rc == 0, stderr
    report = run(StudyConfig.from_toml(cfg), worst_case=False, progress=False)
    _same_study(json.loads(stdout), report.to_dict())
    assert set(json.loads(stdout)["timings_s"]) == {"plan", "study", "contributors", "total"}
    rc, text, _ = _main("study", "--config", cfg, "--no-progress", "--no-worst-case")
    assert rc == 0
    # The first line's time is the whole run's; the rest is the report's own text.
    assert text.splitlines()[1:] == report.summary().splitlines()[1:]


@pytest.mark.slow
def test_json_summary_and_the_worst_case_replays(tmp_path: Path, default_plan: Plan) -> None:
    config = StudyConfig.default().replace(n=512, robust_probability=0.0)
    report = run(config, out_dir=tmp_path / "rows", progress=False, plan=default_plan)
    d = json.loads(json.dumps(report.to_dict()))  # plain JSON data
    assert d["n"] == 512 and d["robust_plan"] is None
    assert len(d["capture_ci"]) == 2 and d["capture_ci"][0] <= d["capture_probability"] <= d["capture_ci"][1]
    assert len(d["success_ci"]) == 2 and d["success_ci"][0] <= d["success_probability"] <= d["success_ci"][1]
    pk = d["peak_force_n"]
    assert pk["p50"] <= pk["p99"] <= pk["max"]
    _assert_exact_intervals(d)

    evaluator = PlanEvaluator.from_plan(plan_insertion(config.scenario, baseline=False))
    # This is the evaluator of a plan made afresh: the study's configuration hash says so.
    _, config_hash = study_config(config.tolerances, evaluator, sampler=config.sampler, seed=config.seed, n=512)
    assert d["config_hash"] == config_hash

    w = d["worst_case"]
    assert set(w["inputs"]) == set(config.tolerances.names)
    limits = config.tolerances.limits()
    assert all(limits[q][0] <= v <= limits[q][1] for q, v in w["inputs"].items())
    # Replayed alone, the worst case's inputs give the printed outcome, bit for bit (JSON floats
    # round-trip exactly).
    assert replay(evaluator, w["inputs"]).to_dict() == w["outcome"]
    # The search's worst is at least as bad as every sample of the Monte Carlo run over the box.
    force = load_results(tmp_path / "rows").column("peak_force_n").to_numpy()
    assert w["outcome"]["peak_force_n"] >= np.max(force[np.isfinite(force)]) == pk["max"]


def test_a_plan_of_another_scenario_is_refused(default_plan: Plan) -> None:
    config = StudyConfig.default().replace(n=64)
    other = config.replace(scenario=config.scenario.replace(force_limit=90.0))
    with pytest.raises(ParameterError, match="plan"):
        run(other, plan=default_plan, progress=False)


def test_partial_capture_and_an_impossible_robust_request(tmp_path: Path, default_plan: Plan) -> None:
    wide = {
        **StudyConfig.default().tolerances.to_mapping(),
        "dx": {"distribution": "uniform", "bounds": [-0.0013, 0.0013]},
    }
    config = StudyConfig.default().replace(
        n=512, robust_samples=256, robust_probability=0.9, tolerances=ToleranceSpec.from_mapping(wide)
    )
    report = run(config, worst_case=False, progress=False, plan=default_plan)
    d = report.to_dict()
    assert 0 < d["n_captured"] < d["n"]
    _assert_exact_intervals(d)
    r = d["robust_plan"]
    assert r["probability"] == 0.9 and r["capture_probability"] < 0.9 and r["recommended"] is None
    # No form can beat capture: none is searched, each says why.
    for form in d["robust"].values():
        assert form["achieved"] is False and form["cycle_time_s"] is None and form["candidates"] == []
        assert form["reason"] == f"capture alone allows {100 * r['capture_probability']:.2f} % of the design sample"
    line = next(x for x in report.summary().splitlines() if x.strip().startswith("robust plan "))
    assert (
        f"none inserts 90 % of the held-out parts (capture alone allows {100 * r['capture_probability']:.2f} %)" in line
    )


def test_a_robust_request_no_form_meets_exits_1_saying_so(tmp_path: Path) -> None:
    """The exit codes' 1, "a plan short of its study's request": a study whose robust request no
    form is certified at (capture alone falls short) prints its summary and exits 1 (before, 0)."""
    from importlib import resources

    text = resources.files("peginsert").joinpath("data/default_study.toml").read_text(encoding="utf-8")
    line = next(x for x in text.splitlines() if x.startswith("dx = "))
    path = tmp_path / "wide.toml"
    path.write_text(text.replace(line, 'dx = { distribution = "uniform", bounds = [-0.0013, 0.0013] }'))
    rc, out, err = _main("study", "--config", path, "--n", "256", "--robust", "0.9", "--no-worst-case", "--no-progress")
    assert rc == 1 and "robust plan      none inserts 90 %" in out, err
    assert "no robust plan is certified to insert 90 %" in err


# -- crashes -----------------------------------------------------------------------------------


@pytest.mark.slow
def test_kill_9_then_resume_equals_uninterrupted(
    reference: tuple[Path, dict[str, Any]], plan_pickle: Path, tmp_path: Path
) -> None:
    ref_dir, ref = reference
    out = tmp_path / "killed"
    cmd = [sys.executable, str(HERE / "study_cli_script.py"), "--plan", str(plan_pickle), *_study_args(out)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    _wait_for_chunks(out, 3, proc)
    proc.send_signal(signal.SIGKILL)
    proc.communicate()
    assert proc.returncode == -signal.SIGKILL
    listed = len(_assert_resumable(out)["chunks"])

    rc, stdout, stderr = _main(*_study_args(out, "--json", "--resume"))
    assert rc == 0, stderr
    d = json.loads(stdout)
    assert d["chunks_evaluated"] == N_CHUNKS - listed and d["chunks_redone"] == []
    _same_study(d, ref)
    assert read_manifest(out)["complete"] is True
    assert_tables_identical(load_results(out), load_results(ref_dir))
    ref_chunks = {c["file"]: c["sha256"] for c in read_manifest(ref_dir)["chunks"]}
    assert {c["file"]: c["sha256"] for c in read_manifest(out)["chunks"]} == ref_chunks


@pytest.mark.slow
def test_ctrl_c_leaves_a_resumable_directory_and_says_how(
    reference: tuple[Path, dict[str, Any]], plan_pickle: Path, tmp_path: Path
) -> None:
    ref_dir, ref = reference
    out = tmp_path / "interrupted"
    cmd = [sys.executable, str(HERE / "study_cli_script.py"), "--plan", str(plan_pickle), *_study_args(out)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    _wait_for_chunks(out, 2, proc)
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=60)
    message = stderr.decode()
    assert proc.returncode == 130, message
    assert "Traceback" not in message and stdout == b""
    listed = len(_assert_resumable(out)["chunks"])
    assert f"{listed} of {N_CHUNKS} chunks done" in message
    assert str(out) in message and "--resume" in message
    # Resumed as the message says; --chunk-size left out, the directory's is used.
    args = _study_args(out, "--json", "--resume")
    i = args.index("--chunk-size")
    del args[i : i + 2]
    rc, stdout2, stderr2 = _main(*args)
    assert rc == 0, stderr2
    d = json.loads(stdout2)
    assert d["chunks_evaluated"] == N_CHUNKS - listed
    _same_study(d, ref)
    assert_tables_identical(load_results(out), load_results(ref_dir))


# -- Dask and the plot -------------------------------------------------------------------------


@pytest.fixture(scope="module")
def cluster() -> Iterator[Any]:
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None, silence_logs=40
    ) as c:
        yield c


@pytest.mark.slow
def test_scheduler_gives_the_local_summary_and_rows(cluster: Any, tmp_path: Path) -> None:
    common = [
        "study",
        "--n",
        "256",
        "--chunk-size",
        "64",
        "--no-worst-case",
        "--robust",
        "0",
        "--json",
        "--no-progress",
    ]
    png = tmp_path / "study.png"
    rc, local, stderr = _main(*common, "--out", tmp_path / "local", "--plot", png)
    assert rc == 0, stderr
    rc, dask, stderr = _main(*common, "--out", tmp_path / "dask", "--scheduler", cluster.scheduler_address)
    assert rc == 0, stderr
    _same_study(json.loads(dask), json.loads(local))
    assert_tables_identical(load_results(tmp_path / "dask"), load_results(tmp_path / "local"))
    data = png.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and data[12:16] == b"IHDR"
    width, height = int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")
    assert width > 100 and height > 100


# -- refusals ----------------------------------------------------------------------------------

_BAD = {
    "unknown study key": ("[study]\n", "[study]\nbogus = 1\n", "study.bogus"),
    "unknown quantity": ("[tolerances]\n", "[tolerances]\ndzz = 1e-4\n", "tolerances.dzz"),
    "bad tolerance field": (
        "sigma = 3e-5, bounds = [-0.00039",
        "sigma = -3e-5, bounds = [-0.00039",
        "tolerances.dx.sigma",
    ),
    "unknown distribution": (
        'dx = { distribution = "normal"',
        'dx = { distribution = "gauss"',
        "tolerances.dx.distribution",
    ),
    "out of range": ("n = 10000", "n = 0", "study.n"),
    "unknown sampler": ('sampler = "sobol"', 'sampler = "halton"', "study.sampler"),
    "wrong type": ("n = 10000", 'n = "many"', "study.n"),
}


@pytest.mark.parametrize("case", [*_BAD, "missing tolerances"])
def test_bad_study_config_exits_2_naming_the_key_and_the_file(tmp_path: Path, case: str) -> None:
    path = _write_config(tmp_path / "study.toml")
    text = path.read_text()
    if case == "missing tolerances":
        text, key = text.split("[tolerances]")[0], "tolerances"
    else:
        old, new, key = _BAD[case]
        assert old in text
        text = text.replace(old, new, 1)
    path.write_text(text)
    rc, stdout, stderr = _main("study", "--config", path, "--no-progress")
    assert rc == 2 and stdout == ""
    assert f"{path}: {key} = " in stderr, stderr


def test_resume_without_out_exits_2() -> None:
    rc, stdout, stderr = _main("study", "--resume", "--n", "16")
    assert rc == 2 and stdout == "" and "--resume needs --out" in stderr


def test_resuming_another_study_is_refused_naming_the_directory(tmp_path: Path, default_plan: Plan) -> None:
    out = tmp_path / "s"
    config = StudyConfig.default().replace(n=64, chunk_size=32, robust_probability=0.0)
    run(config, worst_case=False, out_dir=out, progress=False, plan=default_plan)
    before = {p.name: _sha(p) for p in out.iterdir() if p.is_file()}
    for changed, resume, chunk_size, why in (
        (config.replace(seed=1), True, None, "holds a different study"),
        (config.replace(n=65), True, None, "holds a different study"),
        (config, True, 16, "chunk_size=32"),
        (config, False, None, "holds this study already"),
    ):
        with pytest.raises(StudyDirectoryError, match=why) as refused:
            run(
                changed,
                worst_case=False,
                out_dir=out,
                resume=resume,
                chunk_size=chunk_size,
                progress=False,
                plan=default_plan,
            )
        assert f"study directory {out}: " in str(refused.value)
    # Refused without touching the study.
    assert {p.name: _sha(p) for p in out.iterdir() if p.is_file()} == before
    run(config, worst_case=False, out_dir=out, resume=True, progress=False, plan=default_plan)
    # The command exits 2 with the same words.
    rc, stdout, stderr = _main(
        "study", "--n", "64", "--chunk-size", "32", "--out", out, "--no-worst-case", "--robust", "0", "--no-progress"
    )
    assert rc == 2 and stdout == "" and f"study directory {out}: " in stderr and "holds this study already" in stderr


@pytest.mark.parametrize("command", ["study", "plan", "response"])
def test_a_plot_that_cannot_be_written_is_refused_before_the_work(
    command: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    pytest.importorskip("matplotlib")
    out = tmp_path / "s"
    extra = ["--n", "64", "--out", str(out), "--no-progress"] if command == "study" else []
    rc, stdout, stderr = _main(command, *extra, "--plot", tmp_path / "figure.xyz")
    assert rc == 2 and stdout == "", stderr
    assert f"--plot = {str(tmp_path / 'figure.xyz')!r}" in stderr and ".png" in stderr, stderr
    # Without matplotlib: the same refusal, saying how to install it.
    monkeypatch.setitem(sys.modules, "matplotlib.backends.backend_agg", None)
    rc, stdout, stderr = _main(command, *extra, "--plot", tmp_path / "figure.png")
    assert rc == 2 and stdout == "" and "pip install 'peginsert[plot]'" in stderr, stderr
    assert not out.exists() and not (tmp_path / "figure.png").exists()


def _drawn_figure(monkeypatch: pytest.MonkeyPatch) -> list[Any]:
    """The figures plot_study draws, captured instead of written."""
    import peginsert.study.plots as study_plots

    drawn: list[Any] = []
    monkeypatch.setattr(study_plots, "_save", lambda fig, path: drawn.append(fig))
    return drawn


@pytest.mark.parametrize("keep", [True, False])
def test_the_plot_draws_every_row_with_or_without_out(
    keep: bool, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    pytest.importorskip("matplotlib")
    drawn = _drawn_figure(monkeypatch)
    out = tmp_path / "s"
    common = [
        "study",
        "--n",
        "300",
        "--chunk-size",
        "64",
        "--no-worst-case",
        "--robust",
        "0",
        "--json",
        "--no-progress",
    ]
    rc, stdout, stderr = _main(*common, *(["--out", out] if keep else []), "--plot", tmp_path / "study.png")
    assert rc == 0, stderr
    summary = json.loads(stdout)
    assert summary["out_dir"] == (str(out) if keep else None)
    if not keep:  # a reference study to compare the drawn data with
        assert _main(*common, "--out", out)[0] == 0
    rows = load_results(out).to_pydict()
    # One question a figure: the distributions at --plot, what to tighten beside it (no robust
    # plans here, so no third); the summary names both.
    fig, tightening = drawn
    png = tmp_path / "study.png"
    assert summary["figures"] == [str(png), str(tmp_path / "study-contributors.png")]
    titles = ("outcomes",)
    hist, *scatters = [a for a in fig.axes if not a.get_title().startswith(titles)]
    peaks = np.asarray(rows["peak_force_n"])
    # The tornado chart lists the contributors in the summary's order; a success panel per leading one.
    (tornado,) = [a for a in tightening.axes if a.get_title().startswith("what to tighten")]
    ranked = [q["name"] for q in summary["contributors"]["quantities"]]
    labels = sorted(zip(tornado.get_yticks(), (t.get_text() for t in tornado.get_yticklabels())), reverse=True)
    assert [text.split(" (")[0] for _, text in labels] == ranked  # the first ranked at the top
    panels = [a.get_title() for a in tightening.axes if a.get_title().startswith("success by decile")]
    assert (
        panels == [f"success by decile: {r['name']}" for r in summary["contributors"]["regions"]] and len(panels) == 3
    )
    assert sum(p.get_height() for p in hist.patches) == np.isfinite(peaks).sum() > 0
    # One scatter per varied quantity, every row, against its peak force.
    assert len(scatters) == len(StudyConfig.default().tolerances.varied) == 11
    for ax in scatters:
        name = ax.get_xlabel().split(" (")[0]
        (points,) = ax.collections
        xy = np.asarray(points.get_offsets())
        scale = xy[0, 0] / rows[name][0]
        np.testing.assert_allclose(xy[:, 0], np.asarray(rows[name]) * scale, rtol=1e-12)
        np.testing.assert_array_equal(xy[:, 1], peaks)


def test_the_plot_scatters_at_most_max_points_spread_over_the_rows(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, default_plan: Plan
) -> None:
    pytest.importorskip("matplotlib")
    from peginsert.study import run_study
    from peginsert.study.plots import plot_study
    from peginsert.study.report import study_dict

    drawn = _drawn_figure(monkeypatch)
    config = StudyConfig.default()
    evaluator = PlanEvaluator.from_plan(default_plan)
    result = run_study(
        config.tolerances, evaluator, n=500, seed=3, chunk_size=128, out_dir=tmp_path / "s", progress=False
    )
    summary = study_dict(result, plan_cycle_time_s=evaluator.cycle_time_s, force_limit_n=100.0, worst=None, robust=None)
    plot_study(result, summary, tmp_path / "x.png", max_points=50)
    rows = load_results(tmp_path / "s").to_pydict()
    pick = np.unique(np.linspace(0, 499, 50).astype(int))
    (fig,) = drawn
    dx = next(a for a in fig.axes if a.get_xlabel().startswith("dx "))
    xy = np.asarray(dx.collections[0].get_offsets())
    assert len(xy) == len(pick) == 50
    np.testing.assert_array_equal(xy[:, 1], np.asarray(rows["peak_force_n"])[pick])
    np.testing.assert_allclose(xy[:, 0], np.asarray(rows["dx"])[pick] * (xy[0, 0] / rows["dx"][pick[0]]), rtol=1e-12)


def test_a_redone_chunk_is_reported_as_one_line_naming_the_command(tmp_path: Path) -> None:
    out = tmp_path / "s"
    small = [
        "study",
        "--n",
        "96",
        "--chunk-size",
        "32",
        "--out",
        str(out),
        "--no-worst-case",
        "--robust",
        "0",
        "--no-progress",
    ]
    assert _main(*small)[0] == 0
    (out / "chunk-000001.parquet").write_bytes(b"garbage")
    rc, _, stderr = _main(*small, "--resume")
    assert rc == 0, stderr
    assert (
        stderr
        == f"peginsert study: warning: {out}: chunk 1 is corrupt (its sha256 does not match the manifest); redoing it\n"
    )


@pytest.mark.parametrize("form", ["varying", "segments", "baseline"])
def test_the_summary_names_the_form_of_the_plan_studied(form: str, full_plan: Plan) -> None:
    config = StudyConfig.default().replace(n=64, plan=form, robust_probability=0.0)
    report = run(config, worst_case=False, progress=False, plan=full_plan)
    d = report.to_dict()
    motion = getattr(full_plan, form)
    assert d["plan_form"] == form and d["plan_cycle_time_s"] == motion.cycle_time_s
    named = {"varying": "varying speed", "segments": "constant-speed segments", "baseline": "safe constant speed"}[form]
    assert f"plan studied     the nominal plan, {named}: cycle {motion.cycle_time_s:.3f} s" in report.summary()


def test_every_figure_file_is_checked_before_the_work(tmp_path: Path) -> None:
    """--plot FILE writes FILE-contributors and FILE-robust beside FILE: one that cannot be
    written is refused (exit 2, naming it) before anything is simulated or written."""
    (tmp_path / "study-robust.png").mkdir()
    rc, stdout, stderr = _main("study", "--n", "16", "--robust", "0", "--no-worst-case", "--no-progress",
                               "--plot", tmp_path / "study.png")  # fmt: skip
    assert rc == 2 and stdout == "", stderr
    assert f"plot = '{tmp_path / 'study-robust.png'}'" in stderr and "not a directory" in stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["study-robust.png"]
