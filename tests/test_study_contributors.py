"""What to tighten: the contributors of a study against known shares (a test double with known
weights), their fallback without SALib, the failure regions, the re-weighted what-if and its
refusal, bad what-ifs, and the same table whatever the threads, chunks or resumption."""

from __future__ import annotations

import json
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from study_double import WEIGHTS, WeightedEvaluator, weighted_spec

from peginsert.errors import ConfigError, ParameterError
from peginsert.study import StudyDirectoryError, StudyWarning, Tolerance, ToleranceSpec, read_manifest, run_study
from peginsert.study import contributors as contributors_module
from peginsert.study.contributors import ContributorSettings, contributors_of, find_contributors
from peginsert.study.report import contributors_lines
from peginsert.study.what_if import apply_changes, parse_changes, reweighted_success, scaled_spread

N = 4096


@pytest.fixture(scope="module")
def weighted_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("weighted")
    run_study(weighted_spec(), WeightedEvaluator(), n=N, seed=7, chunk_size=1000, out_dir=out, progress=False)
    return out


def _quadrature_failure_shares(ev: WeightedEvaluator, points: int = 301) -> dict[str, float]:
    """First-order shares of failure of the weighted double by the midpoint rule on a grid of
    the three uniforms that matter (the fourth has weight 0)."""
    u = (np.arange(points) + 0.5) / points * 2.0 - 1.0
    w = [WEIGHTS[k][2] for k in ("dx", "dy", "friction")]
    g = np.meshgrid(u, u, u, indexing="ij")
    fail = (ev.base_n + w[0] * g[0] + w[1] * g[1] + w[2] * g[2]) > ev.limit_n
    p = fail.mean()
    out = {}
    for i, name in enumerate(("dx", "dy", "friction")):
        cond = fail.mean(axis=tuple(j for j in range(3) if j != i))
        out[name] = float(np.var(cond) / (p * (1 - p)))
    out["servo_damping_scale"] = 0.0
    return out


def test_shares_match_the_known_weights_within_their_intervals(weighted_dir: Path) -> None:
    r = contributors_of(weighted_dir)
    assert r.method == "rbd_fast" and "RBD-FAST" in r.note
    w2 = {k: v[2] ** 2 for k, v in WEIGHTS.items()}
    force_exact = {k: v / sum(w2.values()) for k, v in w2.items()}
    fail_exact = _quadrature_failure_shares(WeightedEvaluator())
    assert r.names == ("dx", "dy", "friction", "servo_damping_scale")  # ranked as the weights
    for i, name in enumerate(r.names):
        lo, hi = r.force_ci[i]
        assert lo <= force_exact[name] <= hi, (name, r.force_share[i], force_exact[name], (lo, hi))
        lo, hi = r.failure_ci[i]
        assert lo <= fail_exact[name] <= hi, (name, r.failure_share[i], fail_exact[name], (lo, hi))
        assert hi - lo < 0.1  # informative, not vacuous
    # The quantity without effect: an interval containing 0, no sign; the others raise the force.
    assert r.force_ci[3][0] <= 0.0 <= r.force_ci[3][1] and r.failure_ci[3][0] <= 0.0 <= r.failure_ci[3][1]
    assert r.force_sign == ("+", "+", "+", "~") and r.failure_sign[:2] == ("+", "+") and r.failure_sign[3] == "~"
    # The arrays are in rank order and the JSON form carries the same.
    d = r.to_dict()
    assert [q["name"] for q in d["quantities"]] == list(r.names)
    assert d["quantities"][0]["failure_share"] == pytest.approx(float(r.failure_share[0]))
    json.dumps(d, allow_nan=False)
    # What the table, the figure and --json show: shares and interval ends clipped at 0 (a share
    # of variance is not negative), each estimate kept, the noise below 0 stated.
    raw = np.concatenate([r.force_share, r.failure_share])
    assert d["share_noise"] == (float(-raw[raw < 0].min()) if (raw < 0).any() else 0.0)
    for i, q in enumerate(d["quantities"]):
        for key, share, ci in (("force", r.force_share, r.force_ci), ("failure", r.failure_share, r.failure_ci)):
            assert q[f"{key}_share_estimate"] == float(share[i])
            assert q[f"{key}_share"] == max(float(share[i]), 0.0)
            assert q[f"{key}_ci"] == [max(float(x), 0.0) for x in ci[i]]
    text = "\n".join(contributors_lines(d))
    assert "not what to tighten first" in text
    assert ("estimator's noise" in text) == (d["share_noise"] > 0)
    assert " -0." not in text.split("(a share ranks")[0]  # no negative share printed


@pytest.mark.parametrize(("n", "d", "binary"), [(4000, 4, False), (4000, 4, True), (777, 3, False), (201, 2, True)])
def test_the_batched_rbd_fast_is_salibs_to_the_bit(n: int, d: int, binary: bool) -> None:
    """``first_order_indices`` batches the bootstrap's periodograms; its indices and half-widths
    equal SALib's own ``rbd_fast.analyze`` bit for bit, for a smooth output and a failure
    indicator (ties in every resample), an even and an odd number of rows, and the same
    generator given to both."""
    rbd_fast = pytest.importorskip("SALib.analyze.rbd_fast")
    from peginsert.study.rbd_fast import first_order_indices

    rng = np.random.default_rng(n + d)
    x = rng.random((n, d))
    y = np.sin(6.0 * x[:, 0]) + x[:, 1] ** 2 + 0.3 * rng.standard_normal(n)
    if binary:
        y = (y > 1.0).astype(np.float64)
    problem = {"num_vars": d, "names": [f"x{i}" for i in range(d)], "bounds": [[0.0, 1.0]] * d}
    ref = rbd_fast.analyze(problem, x, y, M=10, num_resamples=50, conf_level=0.9, seed=np.random.default_rng(5))
    s1, conf = first_order_indices(x, y, harmonics=10, resamples=50, confidence=0.9, seed=np.random.default_rng(5))
    assert np.array_equal(s1, np.asarray(ref["S1"], dtype=np.float64))
    assert np.array_equal(conf, np.asarray(ref["S1_conf"], dtype=np.float64))
    # Another generator gives other intervals: the draws are the bootstrap's.
    _, other = first_order_indices(x, y, harmonics=10, resamples=50, confidence=0.9, seed=np.random.default_rng(6))
    assert not np.array_equal(conf, other)


def test_without_salib_the_table_is_rank_correlations_and_says_so(
    weighted_dir: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(contributors_module, "salib_available", lambda: False)
    r = contributors_of(weighted_dir)
    assert r.method == "spearman" and "SALib is not installed" in r.note
    assert r.names[:3] == ("dx", "dy", "friction")
    assert np.allclose(r.force_share, r.force_rho**2)
    assert r.force_ci[3][0] == 0.0  # no effect: the interval of rho^2 starts at 0
    with pytest.raises(ImportError, match=r"peginsert\[analysis\]"):
        contributors_of(weighted_dir, settings=ContributorSettings(method="rbd_fast"))


def test_failure_regions_bin_every_row_and_find_the_range_meeting_the_request(weighted_dir: Path) -> None:
    r = contributors_of(weighted_dir, probability=0.9)
    dx = r.regions[0]
    assert dx.name == "dx" and dx.n.sum() == N and len(dx.n) == 10
    assert np.all(np.diff(dx.success) <= 0.02)  # more dx, more force: success falls bin by bin
    for i in range(10):
        assert dx.ci[i, 0] <= dx.success[i] <= dx.ci[i, 1]
    # Below dx = 0 the force stays under 50 + 15 + 5 = 70 N: every part inserts.
    assert dx.success_range is not None and dx.success_range[0] == pytest.approx(WEIGHTS["dx"][0], abs=1e-6)
    assert dx.success_range[1] >= 0.0 and dx.range_ci is not None and dx.range_ci[0] >= 0.9
    # Nothing meets a request above every bin's success.
    assert contributors_of(weighted_dir, probability=0.9999).regions[1].success_range is None


def test_reweighted_halving_counts_the_rows_inside_and_is_refused_below_the_ess(weighted_dir: Path) -> None:
    r = contributors_of(weighted_dir)
    first = r.what_if[0]
    x = np.array([float(v) for v in _column(weighted_dir, "dx")])
    inside = np.abs(x) <= 0.5e-4
    assert first.change == "dx.sigma*=0.5" and first.refused is None
    assert first.ess == pytest.approx(inside.sum(), rel=1e-12)  # weights 2 inside the halved range, 0 outside
    assert first.ci is not None and first.ci[0] <= first.success <= first.ci[1]
    refused = contributors_of(weighted_dir, settings=ContributorSettings(min_ess=N * 0.6)).what_if[0]
    assert refused.success is None and refused.refused is not None and "effective sample size" in refused.refused
    # A normal shrunk twenty-fold keeps about N / 14 effective rows of N.
    old = ToleranceSpec((Tolerance.normal("dx", 0.0, 1e-4),))
    new = ToleranceSpec((scaled_spread(old["dx"], 0.05),))
    xs = np.random.default_rng(0).normal(0.0, 1e-4, 1400)
    est = reweighted_success(old, new, {"dx": xs}, np.ones(1400, dtype=bool), change="dx.sigma*=0.05")
    assert est.refused is not None and est.ess < 100
    wider = ToleranceSpec((Tolerance.uniform("dx", -2e-4, 2e-4),))
    out = reweighted_success(
        ToleranceSpec((Tolerance.uniform("dx", -1e-4, 1e-4),)),
        wider,
        {"dx": xs[:10]},
        np.ones(10, dtype=bool),
        change="dx.bounds",
    )
    assert out.refused is not None and "outside the studied range" in out.refused


def _column(out: Path, name: str) -> list[float]:
    from peginsert.study import read_column

    return list(read_column(out, name))


def _table(out: Path) -> dict[str, Any]:
    return contributors_of(out).to_dict()


def test_the_table_is_the_same_whatever_threads_chunks_and_resumption(weighted_dir: Path, tmp_path: Path) -> None:
    reference = _table(weighted_dir)
    threaded = tmp_path / "threads"
    run_study(
        weighted_spec(),
        WeightedEvaluator(),
        n=N,
        seed=7,
        chunk_size=333,
        out_dir=threaded,
        executor="threads",
        workers=3,
        progress=False,
    )
    assert _table(threaded) == reference
    resumed = tmp_path / "resumed"
    run_study(weighted_spec(), WeightedEvaluator(), n=N, seed=7, chunk_size=512, out_dir=resumed, progress=False)
    (resumed / read_manifest(resumed)["chunks"][3]["file"]).unlink()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", StudyWarning)
        run_study(
            weighted_spec(),
            WeightedEvaluator(),
            n=N,
            seed=7,
            chunk_size=512,
            out_dir=resumed,
            resume=True,
            progress=False,
        )
    assert _table(resumed) == reference
    other_seed = tmp_path / "seed"
    run_study(weighted_spec(), WeightedEvaluator(), n=N, seed=8, chunk_size=1000, out_dir=other_seed, progress=False)
    assert _table(other_seed) != reference  # the table does depend on the rows


def test_a_directory_without_rows_is_a_named_error(tmp_path: Path) -> None:
    with pytest.raises(StudyDirectoryError) as info:
        contributors_of(tmp_path)
    assert info.value.field == "out_dir" and info.value.value == str(tmp_path)


def test_bad_what_ifs_name_the_field_the_value_and_what_is_allowed() -> None:
    spec = weighted_spec()
    new, names = apply_changes(spec, "dx.sigma*=0.5, friction.mean+=0.01")
    assert names == ("dx", "friction") and new["dx"].bounds == pytest.approx((-0.5e-4, 0.5e-4))
    assert new["friction"].bounds == pytest.approx((0.11, 0.31))
    assert parse_changes("dx.bounds=[-1e-5, 2e-5]")[0].value == (-1e-5, 2e-5)
    with pytest.raises(ConfigError) as info:
        apply_changes(spec, "dz.sigma*=0.5")  # not varied by this study
    assert info.value.field == "what_if" and info.value.value == "dz" and "dx, dy, friction" in info.value.allowed
    with pytest.raises(ParameterError) as p:
        apply_changes(spec, "dx.sigma*=-1")
    assert p.value.field == "what_if.dx.sigma" and p.value.value < 0 and "> 0" in p.value.allowed
    with pytest.raises(ParameterError) as p:
        apply_changes(spec, "dx.bounds=[1e-4, -1e-4]")
    assert p.value.field == "what_if.dx.bounds" and "lower < upper" in p.value.allowed
    normal = ToleranceSpec((Tolerance.normal("dx", 0.0, 1e-4, bounds=(-3e-4, 3e-4)),))
    with pytest.raises(ParameterError) as p:
        apply_changes(normal, "dx.mean=5e-4")
    assert p.value.field == "what_if.dx.mean" and "inside bounds" in p.value.allowed
    for text in ("dx.sigma", "dx.width*=2", "dx.bounds*=2", "dx.sigma*=abc", ""):
        with pytest.raises(ConfigError) as info:
            apply_changes(spec, text)
        assert info.value.field.startswith("what_if")


def test_settings_refuse_values_out_of_range() -> None:
    for kwargs, name in (
        ({"resamples": 1}, "resamples"),
        ({"bins": 1}, "bins"),
        ({"probability": 1.0}, "probability"),
        ({"method": "sobol"}, "method"),
        ({"min_ess": 0.0}, "min_ess"),
        ({"spread_scale": -1.0}, "spread_scale"),
    ):
        with pytest.raises(ParameterError) as info:
            ContributorSettings(**kwargs)  # type: ignore[arg-type]
        assert info.value.field == name
    with pytest.raises(ParameterError) as info:
        find_contributors(weighted_spec(), {"dx": [0.0]}, [True], [1.0])
    assert info.value.field == "columns"


def test_nothing_fails_gives_no_failure_shares_but_force_shares() -> None:
    spec = ToleranceSpec((Tolerance.uniform("dx", -0.05, 0.05), Tolerance.uniform("dy", -0.05, 0.05)))
    rng = np.random.default_rng(1)
    x, y = rng.uniform(-0.05, 0.05, 2000), rng.uniform(-0.05, 0.05, 2000)
    r = find_contributors(spec, {"dx": x, "dy": y}, np.ones(2000, dtype=bool), 3 * x + y)
    assert r.names == ("dx", "dy") and np.all(np.isnan(r.failure_share)) and r.failure_sign == ("", "")
    # First-order shares of 3x + y, x and y iid: 9 / 10 and 1 / 10, each within its interval.
    assert r.force_share == pytest.approx([0.9, 0.1], abs=0.05)
    for i, share in enumerate((0.9, 0.1)):
        assert r.force_ci[i][0] <= share <= r.force_ci[i][1], (i, r.force_ci[i])
