"""Issue 24: what identification can claim from its data. Rows that repeat one experiment (the
same pose under the same load, with fresh noise) do not make a fit exact over too few
experiments look determined; a parameter the least squares drives to the edge of its range is
reported there, not raised as a bad input; and a fit that would take long says so first."""

from __future__ import annotations

import io
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from test_identify import PRIOR, PUSHES, TRUTH, static_csv, static_rows, write_csv

import peginsert as pg
import peginsert.identify.fit as fit_module
from peginsert.identify import STATIC_COLUMNS, IdentifySettings, identify
from peginsert.identify.experiments import experiment_ids
from peginsert.progress import EvaluationMeter

EXAMPLES = Path(__file__).resolve().parents[1] / "examples" / "identify"


def _leaders(q: np.ndarray, load: np.ndarray | None, cfg: IdentifySettings, exact: np.ndarray | None) -> np.ndarray:
    """The slow reference: every row against every earlier experiment's first row, in order."""
    firsts: list[int] = []
    ids = np.empty(q.shape[0], dtype=np.int64)
    for i in range(q.shape[0]):
        for k, r in enumerate(firsts):
            same = bool(np.all(np.abs(q[i] - q[r]) <= cfg.repeat_pose_tolerance_rad))
            if exact is not None:
                same &= bool(exact[i] == exact[r])
            if load is not None:
                f = max(cfg.repeat_load_tolerance * math.hypot(load[r, 0], load[r, 1]), cfg.step_force_floor_n)
                t = max(cfg.repeat_load_tolerance * abs(load[r, 2]), cfg.step_torque_floor_nm)
                same &= math.hypot(*(load[i, :2] - load[r, :2])) <= f and abs(load[i, 2] - load[r, 2]) <= t
            if same:
                ids[i] = k
                break
        else:
            ids[i] = len(firsts)
            firsts.append(i)
    return ids


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(1, 60),
    pose_jitter=st.sampled_from([0.0, 3e-4, 2e-3]),
    load_jitter=st.sampled_from([0.0, 0.5, 3.0]),
    modal=st.booleans(),
)
def test_experiments_are_the_slow_references_leaders(
    seed: int, n: int, pose_jitter: float, load_jitter: float, modal: bool
) -> None:
    """Rows drawn about a few poses and loads, jittered across the tolerances: the k-d tree's
    grouping equals the row-by-row reference exactly (ids and their order of appearance)."""
    rng = np.random.default_rng(seed)
    cfg = IdentifySettings()
    centres_q = rng.uniform(-1.0, 1.0, (3, 3))
    centres_w = rng.normal(0.0, 40.0, (3, 3)) * np.array([1.0, 1.0, 0.05])
    pick = rng.integers(0, 3, n)
    q = centres_q[pick] + rng.uniform(-pose_jitter, pose_jitter, (n, 3))
    load = None if modal else centres_w[rng.integers(0, 3, n)] + rng.uniform(-load_jitter, load_jitter, (n, 3))
    exact = rng.integers(0, 3, n) if modal else None
    ids = experiment_ids(q, load, cfg, exact=exact)
    assert np.array_equal(ids, _leaders(q, load, cfg, exact))


def test_a_sweep_of_loads_in_small_steps_stays_many_experiments() -> None:
    """Loads 1 N apart, each within the 2 N floor of its neighbour: experiments form around each
    first row (a leader), not as one chain through the whole sweep."""
    q = np.tile([0.1, 1.2, 0.3], (40, 1))
    load = np.column_stack([np.arange(40.0), np.zeros(40), np.zeros(40)])
    ids = experiment_ids(q, load, IdentifySettings())
    assert ids.max() + 1 == 14  # 0-2, 3-5, ...: each within 2 N of its first row
    assert np.array_equal(ids, _leaders(q, load, IdentifySettings(), None))


def test_one_push_repeated_with_noise_is_exact_over_one_experiment_and_undetermined(tmp_path: Path) -> None:
    """Twenty readings of one push at one pose (fresh noise on each: not copies) used to be
    "determined" with standard errors near 1e-13 and Kp4 at 3 (against 271): three residuals of
    one experiment for three parameters are an exact fit, whatever the repeats' scatter."""
    rng = np.random.default_rng(3)
    q, w = np.radians([30.0, 60.0, 0.0]), np.array([50.0, 20.0, 1.0])
    d = TRUTH.compliance_hand(q) @ w
    noise = np.array([0.05, 0.05, 0.005])
    rows = [[*q, *(w + rng.normal(0, noise)), *(d * (1 + 1e-3 * rng.normal(size=3)))] for _ in range(20)]
    report = identify(PRIOR, static=write_csv(tmp_path / "one.csv", list(STATIC_COLUMNS), rows))
    assert report.duplicate_rows == {}  # no row is an exact copy
    assert report.distinct_experiments == {"static": (20, 1)}
    for label in ("Kp1", "Kp2", "Kp4"):
        p = report.parameter(label)
        assert p.status == "undetermined" and "exact over the distinct experiments" in p.reason
    assert any(line.startswith("  repeats       static: 20 rows are 1 distinct experiment") for line in report.lines())
    assert report.to_dict()["distinct_experiments"] == {"static": {"rows": 20, "distinct": 1}}


def test_repeats_of_enough_distinct_pushes_stay_determined(tmp_path: Path) -> None:
    """The test file's sixteen pushes (four poses, four loads) read three times each with fresh
    noise: about 16 distinct experiments of 48 rows; the fit stays determined, and the report says
    how many distinct experiments it had."""
    rng = np.random.default_rng(4)
    rows = static_rows(rng) + static_rows(rng) + static_rows(rng)
    report = identify(PRIOR, static=write_csv(tmp_path / "three.csv", list(STATIC_COLUMNS), rows))
    data = np.array(rows)
    expected = int(_leaders(data[:, :3], data[:, 3:6], IdentifySettings(), None).max()) + 1
    # The force gauge's 0.5 N noise splits a repeat off now and then (5 % of 50 N is 2.5 N).
    assert report.distinct_experiments == {"static": (48, expected)} and 16 <= expected <= 20
    assert all(report.parameter(k).status == "determined" for k in ("Kp1", "Kp2", "Kp4"))
    once = identify(PRIOR, static=static_csv(tmp_path))
    assert once.distinct_experiments == {"static": (len(PUSHES) * 4, len(PUSHES) * 4)}
    assert not any(line.startswith("  repeats") for line in once.lines())


def test_a_parameter_driven_to_its_bound_is_reported_not_raised() -> None:
    """The example step record fitted with the payload: the least squares drives m4 to the
    model's lower bound, 1e-3 kg. The standard errors' central differences used to step
    outside it and raise "masses[2] = 0.000999999 is out of range" for data that is fine."""
    report = identify(step=EXAMPLES / "step.csv", fit=["payload"])
    m4 = report.parameter("m4")
    assert m4.value == pytest.approx(1e-3, rel=1e-6)
    assert m4.status == "undetermined" and "at the model's lower bound 0.001 kg" in m4.reason
    assert math.isfinite(m4.standard_error)


def test_a_long_fit_says_how_long_before_it_runs(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """With progress, the first evaluation's time times the expected evaluations is said on
    stderr when over 20 s (made so here by expecting very many); without, nothing is said."""
    monkeypatch.setattr(fit_module, "EVALUATIONS_PER_PARAMETER", 10**7)
    identify(static=EXAMPLES / "push.csv", progress=True)
    err = capsys.readouterr().err
    assert "peginsert identify: one evaluation of the model over the data takes" in err
    assert "expect about" in err and "the model is evaluated at each of the 16 rows" in err
    identify(static=EXAMPLES / "push.csv")
    assert capsys.readouterr().err == ""


@pytest.mark.parametrize(("kind", "fit"), [("static", ()), ("step", ()), ("step", ("payload",))])
def test_the_evaluation_estimate_is_the_fits_count_to_within_a_factor_of_two(kind: str, fit: tuple[str, ...]) -> None:
    """The estimate's evaluation count (EVALUATIONS_PER_PARAMETER per fitted parameter) against
    the evaluations the fit of each example really makes, counted by the meter."""
    counted: list[EvaluationMeter] = []
    real_init = EvaluationMeter.__init__

    def keep(self: EvaluationMeter, *args: object, **kwargs: object) -> None:
        real_init(self, *args, **kwargs)  # type: ignore[arg-type]
        self.enabled = True
        self.stream = io.StringIO()
        counted.append(self)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(EvaluationMeter, "__init__", keep)
        identify(**{kind: EXAMPLES / ("push.csv" if kind == "static" else "step.csv")}, fit=fit)  # type: ignore[arg-type]
    (meter,) = counted
    assert 0.3 <= meter.evaluations / meter.expected_evaluations <= 2.0


def test_the_reader_reads_a_large_file_at_once_and_names_a_bad_cell_in_it(tmp_path: Path) -> None:
    """Whole columns are converted at once (a 300,000-row file took 8 s cell by cell); a bad
    cell anywhere still gets its row and column named, and padded cells and blank lines read
    as before."""
    from peginsert.identify import read_static_csv

    rows = static_rows(np.random.default_rng(5))
    text = ",".join(STATIC_COLUMNS) + "\n" + "\n".join(" , ".join(repr(float(v)) for v in r) + "\n" for r in rows)
    path = tmp_path / "padded.csv"
    path.write_text(text)
    data = read_static_csv(path)
    assert np.array_equal(data.q, np.array([r[:3] for r in rows]))
    assert np.array_equal(data.rows, 2 + 2 * np.arange(len(rows)))  # a blank line after each row
    bad = text.replace(repr(float(rows[7][4])), "1.0e", 1)
    path.write_text(bad)
    with pytest.raises(pg.ConfigError, match=r"row 16, column fy_n"):
        read_static_csv(path)
