"""Error-controlled steps (``[simulation] integrator = "rk4-adaptive"``; docs/method.md,
"Error-controlled steps"): the table and its errors, what a study records, accuracy against a
fine fixed step and its convergence as the tolerances tighten, a case's independence of its
neighbours, threads, chunks and instruction sets, and an unmeetable tolerance as a status.

The accept/reject logic on a problem with a known solution (a damped oscillator whose spring
stiffens a hundredfold) is tested in Rust (``rust/core/tests/step_control.rs``)."""

from __future__ import annotations

from collections.abc import Callable
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import tomllib
from study_double import assert_tables_identical

from peginsert import _core
from peginsert.errors import ConfigError, ParameterError
from peginsert.insertion import SCENARIO_COLUMNS, InsertionBatch, simulate_insertion_batch
from peginsert.integrator import ErrorControl
from peginsert.planner import Plan, plan_insertion
from peginsert.planner.results import Motion
from peginsert.response import simulate_response_batch
from peginsert.scenario import Scenario
from peginsert.status import Status
from peginsert.study import PlanEvaluator, StudyConfig, Tolerance, ToleranceSpec, load_results, run_study
from peginsert.study.evaluator import STUDY_STATUSES
from peginsert.study.plan_evaluator import scenario_rows_of
from peginsert.study.sampling import sample_inputs

DEFAULT = Scenario.default()
ADAPTIVE = DEFAULT.replace(error_control=ErrorControl())
COL = {name: i for i, name in enumerate(SCENARIO_COLUMNS)}
CONFIG = StudyConfig.default()


@pytest.fixture(scope="module")
def nominal(planned: Callable[..., Plan]) -> Motion:
    m = planned(DEFAULT, baseline=False).varying
    assert m is not None
    return m


@pytest.fixture(scope="module")
def population() -> np.ndarray:
    """The default study's first 32 parts, at the assumed contact stiffness (a stiffer contact
    needs a finer fixed step than this module's comparisons use)."""
    inputs = sample_inputs(CONFIG.tolerances, sampler="sobol", seed=CONFIG.seed, n=CONFIG.n, start=0, stop=32)
    inputs.pop("contact_stiffness", None)
    return scenario_rows_of(DEFAULT, inputs)


def run(
    motion: Motion, rows: np.ndarray, *, dt: float = 1e-4, error_control: ErrorControl | None = None, **kw: Any
) -> InsertionBatch:
    return simulate_insertion_batch(
        DEFAULT.robot,
        DEFAULT.q0,
        rows,
        [motion.profile.window(motion.window_start)],
        DEFAULT.contact,
        duration=motion.cycle_time_s - motion.window_start + 0.01,
        dt=dt,
        tolerances=None if error_control is None else error_control.as_core(),
        force_scale=DEFAULT.force_limit,
        **kw,
    )


# -- the [simulation] table ---------------------------------------------------------------------


def test_the_integrator_round_trips_through_toml(tmp_path: Path) -> None:
    s = DEFAULT.replace(error_control=ErrorControl(rtol=2e-5, atol=3e-9, force_tol=0.25))
    path = tmp_path / "s.toml"
    s.to_toml(path)
    back = Scenario.from_toml(path)
    assert back.error_control == s.error_control and back.integrator == "rk4-adaptive"
    assert back.simulation_table() == {
        "dt": 1e-4,
        "integrator": "rk4-adaptive",
        "rtol": 2e-5,
        "atol": 3e-9,
        "force_tol": 0.25,
    }
    # The fixed step writes no tolerance, and an absent integrator is the fixed step.
    assert DEFAULT.simulation_table() == {"dt": 1e-4, "integrator": "rk4"}
    assert Scenario.from_toml(_scenario(tmp_path, "dt = 1e-4")).error_control is None
    # Tolerances not given take their defaults.
    assert Scenario.from_toml(_scenario(tmp_path, 'integrator = "rk4-adaptive"')).error_control == ErrorControl()


def _scenario(tmp_path: Path, simulation: str) -> Path:
    text = DEFAULT.to_toml()
    head, _, tail = text.partition("[simulation]")
    rest = tail.split("\n[", 1)
    path = tmp_path / "scenario.toml"
    path.write_text(
        head + "[simulation]\n" + simulation + "\n" + ("\n[" + rest[1] if len(rest) > 1 else ""), encoding="utf-8"
    )
    return path


@pytest.mark.parametrize(
    ("simulation", "field", "allowed"),
    [
        ('integrator = "rk45"', "simulation.integrator", "one of rk4, rk4-adaptive"),
        ("integrator = 4", "simulation.integrator", "a string"),
        ("rtol = 1e-5", "simulation.rtol", 'no tolerance with integrator = "rk4"'),
        ('integrator = "rk4-adaptive"\nrtol = 0.0', "simulation.rtol", "in (0, 1)"),
        ('integrator = "rk4-adaptive"\nrtol = 1.5', "simulation.rtol", "in (0, 1)"),
        ('integrator = "rk4-adaptive"\natol = -1e-9', "simulation.atol", "finite and > 0 (m)"),
        ('integrator = "rk4-adaptive"\nforce_tol = "0.5"', "simulation.force_tol", "a number"),
        ('integrator = "rk4-adaptive"\nforce_tol = inf', "simulation.force_tol", "finite and > 0 (N)"),
        (
            'integrator = "rk4-adaptive"\nsafety = 0.9',
            "simulation.safety",
            "one of atol, dt, force_tol, integrator, rtol",
        ),
    ],
)
def test_a_bad_simulation_table_names_the_key(tmp_path: Path, simulation: str, field: str, allowed: str) -> None:
    path = _scenario(tmp_path, simulation)
    with pytest.raises(ConfigError) as e:
        Scenario.from_toml(path)
    assert e.value.field == field and allowed in str(e.value) and str(path) in str(e.value)


def test_error_control_refuses_bad_values_in_python() -> None:
    for kw, field in (
        ({"rtol": 0}, "simulation.rtol"),
        ({"atol": float("nan")}, "simulation.atol"),
        ({"force_tol": True}, "simulation.force_tol"),
    ):
        with pytest.raises(ParameterError) as e:
            ErrorControl(**kw)  # type: ignore[arg-type]
        assert e.value.field == field
    with pytest.raises(ParameterError) as e2:
        DEFAULT.replace(error_control=(1e-4, 1e-8, 0.5))  # type: ignore[arg-type]
    assert e2.value.field == "error_control"


def test_a_study_file_sets_the_integrator_and_its_summary_records_it(tmp_path: Path) -> None:
    data = tomllib.loads(resources.files("peginsert").joinpath("data/default_study.toml").read_text(encoding="utf-8"))
    data["simulation"] = {"integrator": "rk4-adaptive", "rtol": 1e-5}
    config = StudyConfig.from_mapping(data, source="study.toml")
    assert config.scenario.error_control == ErrorControl(rtol=1e-5)
    # The evaluator carries it into the configuration hash (a resumed study refuses another).
    evaluator = PlanEvaluator.from_plan(plan_insertion(config.scenario, baseline=False))
    assert evaluator.scenario.error_control == config.scenario.error_control
    assert evaluator.config()["scenario"]["simulation"]["integrator"] == "rk4-adaptive"
    # The study as peginsert study runs it: its summary records the table, and its rows are the
    # error-controlled evaluator's (not the fixed step's: the peaks differ).
    from peginsert.study.workflow import run

    report = run(config.replace(n=16, robust_probability=0.0), worst_case=False, progress=False, out_dir=tmp_path / "s")
    d = report.to_dict()
    assert d["simulation"] == {"dt": 1e-4, "integrator": "rk4-adaptive", "rtol": 1e-5, "atol": 1e-8, "force_tol": 0.5}
    assert "simulated with   rk4-adaptive: rtol 1e-05, atol 1e-08 m, force_tol 0.5 N" in report.summary()
    peaks = load_results(tmp_path / "s").column("peak_force_n").to_numpy()
    inputs = sample_inputs(config.tolerances, sampler=config.sampler, seed=config.seed, n=16, start=0, stop=16)
    assert np.array_equal(peaks, evaluator.evaluate(inputs)["peak_force_n"], equal_nan=True)
    fixed = PlanEvaluator.of_command(
        config.scenario.replace(error_control=None), evaluator.command, evaluator.window_start, evaluator.cycle_time_s
    )
    assert not np.array_equal(peaks, fixed.evaluate(inputs)["peak_force_n"], equal_nan=True)
    data["simulation"] = {"integrator": "rk4-adaptive", "dt": 1.0}
    with pytest.raises(ConfigError) as e:
        StudyConfig.from_mapping(data, source="study.toml")
    assert e.value.field == "simulation.dt" and "study.toml" in str(e.value)


# -- accuracy -------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def fine(nominal: Motion, population: np.ndarray) -> InsertionBatch:
    """A fixed step 32 times finer than the grid's, the reference of the peaks."""
    return run(nominal, population, dt=1e-4 / 32)


def _peak_errors(b: InsertionBatch, ref: InsertionBatch) -> np.ndarray:
    assert (b.status == Status.OK).all() and (ref.status == Status.OK).all()
    return np.asarray(np.abs(b.peak() - ref.peak()) / ref.peak())


def test_the_error_controlled_peaks_are_as_accurate_as_the_fixed_step_in_fewer_steps(
    nominal: Motion, population: np.ndarray, fine: InsertionBatch
) -> None:
    fixed = run(nominal, population)
    adaptive = run(nominal, population, error_control=ErrorControl())
    e_fixed, e_adaptive = _peak_errors(fixed, fine), _peak_errors(adaptive, fine)
    # Measured (32 parts): fixed p90 0.72 %, max 0.97 %; adaptive p90 0.50 %, max 0.66 %.
    assert np.percentile(e_adaptive, 90) <= np.percentile(e_fixed, 90)
    assert e_adaptive.max() <= e_fixed.max()
    assert e_adaptive.max() < 0.012
    # The same verdicts, the same final depths to well inside the bore's tolerance.
    np.testing.assert_allclose(adaptive.final_depth, fine.final_depth, atol=1e-7, rtol=0)
    assert (fixed.steps == fixed.steps[0]).all() and fixed.rejected.sum() == 0
    assert adaptive.steps.max() < 0.6 * fixed.steps[0]  # measured: 814 of 1,949 on average


def test_tolerances_ten_times_tighter_make_the_error_fall(
    nominal: Motion, population: np.ndarray, fine: InsertionBatch
) -> None:
    """The controller controls the error: measured (32 parts, against dt = 1e-4 / 32), p90
    0.38 % -> 0.09 %, median 0.065 % -> 0.030 %, for 2.3 times the steps. The median falls less
    than tenfold: the contact's onsets make the right-hand side non-smooth within a step, where
    the embedded estimate under-reads the error (docs/method.md, "Error-controlled steps")."""
    default = ErrorControl()
    tight = ErrorControl(rtol=default.rtol / 10, atol=default.atol / 10, force_tol=default.force_tol / 10)
    loose_run, tight_run = (
        run(nominal, population, error_control=default),
        run(nominal, population, error_control=tight),
    )
    loose, tight_e = _peak_errors(loose_run, fine), _peak_errors(tight_run, fine)
    assert np.percentile(tight_e, 90) < np.percentile(loose, 90) / 3
    assert np.median(tight_e) < np.median(loose) / 2
    assert tight_run.steps.mean() > loose_run.steps.mean()


def test_the_open_loop_follows_a_fine_fixed_step_in_fewer_steps() -> None:
    rng = np.random.default_rng(7)
    n = 9
    q0s = np.tile(DEFAULT.q0, (n, 1)) + rng.uniform(-0.3, 0.3, (n, 3))
    wrenches = rng.uniform(-20, 20, (n, 3)) * np.array([1, 1, 0.05])
    kw: dict[str, Any] = {"duration": 0.2, "sample_every": 10}
    ref = simulate_response_batch(DEFAULT.robot, q0s, wrenches, dt=1e-5, **kw)
    fixed = simulate_response_batch(DEFAULT.robot, q0s, wrenches, dt=1e-4, **kw)
    runs = {
        tol: simulate_response_batch(
            DEFAULT.robot, q0s, wrenches, dt=1e-4, error_control=ErrorControl(rtol=tol, atol=tol * 1e-4), **kw
        )
        for tol in (1e-4, 1e-5)
    }
    # The error-controlled run samples on the fixed step's grid: the same times.
    ref_t = np.asarray(ref.t)
    for r in (fixed, *runs.values()):
        np.testing.assert_array_equal(r.t, fixed.t)
    at = np.searchsorted(ref_t, fixed.t - 1e-12)
    scale = np.abs(ref.deflection[:, at, :2]).max()
    err = {tol: np.abs(r.deflection[:, :, :2] - ref.deflection[:, at, :2]).max() / scale for tol, r in runs.items()}
    assert err[1e-4] < 1e-3 and err[1e-5] < err[1e-4] / 3
    assert (fixed.steps == 2000).all() and (fixed.rejected == 0).all()
    assert runs[1e-4].steps.max() < 2000 / 3


# -- independence ---------------------------------------------------------------------------------


def test_a_lane_that_needs_tiny_steps_leaves_its_neighbours_alone(nominal: Motion, population: np.ndarray) -> None:
    """A servo 1e5 times stiffer forces one case's steps down to its stability bound (3,812
    steps against at most 1,127 for the others); the cases beside it in its block (8 lanes) are
    bit for bit what they are alone."""
    rows = population[:9].copy()
    rows[4, COL["servo_stiffness_scale"]] *= 1e5
    ec = ErrorControl()
    together = run(nominal, rows, error_control=ec, sample_every=50)
    assert together.status[4] == Status.OK
    assert together.steps[4] > 3 * np.delete(together.steps, 4).max()
    for i in (0, 3, 5, 8):
        alone = run(nominal, rows[i : i + 1], error_control=ec, sample_every=50)
        for name in ("depth", "force_hand", "peaks", "final_depth", "steps", "rejected", "status"):
            a, b = np.asarray(getattr(alone, name))[0], np.asarray(getattr(together, name))[i]
            assert np.array_equal(a, b, equal_nan=a.dtype.kind == "f"), (i, name)


def test_every_instruction_set_and_thread_count_gives_the_same_bits(nominal: Motion, population: np.ndarray) -> None:
    before = _core.simd_isa()
    runs: dict[str, InsertionBatch] = {}
    try:
        for isa in ("portable", "avx2", "avx512"):
            chosen = _core.select_simd_isa(isa)
            runs[f"{chosen}/1"] = run(nominal, population, error_control=ErrorControl(), sample_every=7, threads=1)
        runs["default/2"] = run(nominal, population, error_control=ErrorControl(), sample_every=7, threads=2)
    finally:
        _core.select_simd_isa(before)
    first = runs["portable/1"]
    for key, b in runs.items():
        for name in ("depth", "force_hand", "peaks", "final_depth", "first_contact", "steps", "rejected", "status"):
            assert getattr(first, name).tobytes() == getattr(b, name).tobytes(), (key, name)


def test_a_study_with_error_control_is_the_same_whatever_the_chunks_and_executor(
    nominal: Motion, tmp_path: Path
) -> None:
    evaluator = PlanEvaluator.of_command(ADAPTIVE, nominal.commanded, nominal.window_start, nominal.cycle_time_s)
    spec = ToleranceSpec(
        [
            Tolerance.normal("dx", -3e-4, 3e-5),
            Tolerance.uniform("friction", 0.08, 0.15),
            Tolerance.normal("servo_stiffness_scale", 1.0, 0.05),
        ]
    )
    kw: dict[str, Any] = {"n": 40, "seed": 5, "progress": False}
    run_study(spec, evaluator, out_dir=tmp_path / "a", chunk_size=40, **kw)
    run_study(spec, evaluator, out_dir=tmp_path / "b", chunk_size=7, executor="threads", workers=2, **kw)
    a = load_results(tmp_path / "a")
    assert_tables_identical(load_results(tmp_path / "b"), a)
    assert set(a.column("status").to_pylist()) <= {"inserted", "over_force_limit"}


# -- a tolerance that cannot be met -----------------------------------------------------------------


def test_a_tolerance_that_cannot_be_met_is_a_status_and_the_study_counts_it(
    nominal: Motion, population: np.ndarray
) -> None:
    impossible = ErrorControl(rtol=1e-15, atol=1e-18, force_tol=1e-9)
    b = run(nominal, population[:3], error_control=impossible)
    assert (b.status == Status.TOLERANCE_UNMET).all()
    assert np.isnan(b.final_depth).all()  # a run that did not finish has no final depth
    evaluator = PlanEvaluator.of_command(
        DEFAULT.replace(error_control=impossible), nominal.commanded, nominal.window_start, nominal.cycle_time_s
    )
    out = evaluator.evaluate({"dx": np.array([-3e-4, -3.1e-4])})
    assert (out["status"] == STUDY_STATUSES.index("dt_too_coarse")).all()
    assert np.isnan(out["cycle_time_s"]).all()
