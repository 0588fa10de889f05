"""The study end to end with the REAL evaluator (issue 4): the nominal plan's command profile
verified per sampled scenario in the Rust closed-loop contact simulation.

The infrastructure (sampling, storage, resumption, summaries, worst-case search) is tested
with the closed-form double in ``test_study_*.py``; here the evaluator is
:class:`~peginsert.study.plan_evaluator.PlanEvaluator` on the default study's plan, and the
properties are those the physics evaluator itself must have: determinism whatever the
chunking, threads or executor (Dask worker processes rebuild its Rust objects), replay of the
nominal plan's verification, the geometric capture decision, and the robust plan's search.
"""

from __future__ import annotations

import dataclasses
import math
import pickle
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pytest
from numpy.typing import NDArray
from study_double import assert_tables_identical

from peginsert.geometry import Misalignment, capture
from peginsert.insertion import SCENARIO_COLUMNS, simulate_insertion_batch
from peginsert.planner import Plan, check_feasibility
from peginsert.planner.verify import judge, verify_batch
from peginsert.status import Status
from peginsert.study import (
    STUDY_STATUSES,
    ToleranceSpec,
    find_worst_case,
    load_results,
    replay,
    run_study,
)
from peginsert.study.config import StudyConfig
from peginsert.study.plan_evaluator import PlanEvaluator
from peginsert.study.sampling import sample_inputs

N = 1500
SEED = 11

#: A population wide enough to produce every outcome the default plan can meet: offsets past
#: the capture limit (|dx| > ~1.01 mm: not captured), friction up to where the default step no
#: longer resolves the friction regularisation (the verifier runs those cases at a finer step:
#: docs/method.md, "The step check"), servo gains off by up to 50 %.
WIDE = ToleranceSpec.from_mapping(
    {
        "dx": {"distribution": "uniform", "bounds": [-1.3e-3, 1.3e-3]},
        "dy": {"distribution": "normal", "mean": -1e-4, "sigma": 3e-5, "bounds": [-1.9e-4, -1e-5]},
        "dyaw": {"distribution": "uniform", "bounds": [-0.01, 0.01]},
        "peg_width": {"distribution": "uniform", "bounds": [0.01999, 0.02]},
        "friction": {"distribution": "uniform", "bounds": [0.02, 0.95]},
        "servo_stiffness_scale": {"distribution": "uniform", "bounds": [0.5, 1.5]},
        "servo_damping_scale": {"distribution": "uniform", "bounds": [0.5, 1.5]},
    }
)


def _code(status: str) -> int:
    return STUDY_STATUSES.index(status)


def _assert_outputs_identical(a: Mapping[str, NDArray[Any]], b: Mapping[str, NDArray[Any]]) -> None:
    assert a.keys() == b.keys()
    for k in a:
        x, y = np.asarray(a[k]), np.asarray(b[k])
        assert x.dtype == y.dtype and x.shape == y.shape, k
        if x.dtype == np.float64:
            assert np.array_equal(x.view(np.uint64), y.view(np.uint64)), k
        else:
            assert np.array_equal(x, y), k


@pytest.fixture(scope="module")
def config() -> StudyConfig:
    return StudyConfig.default()


@pytest.fixture(scope="module")
def plan(config: StudyConfig, planned: Callable[..., Plan]) -> Plan:
    p = planned(config.scenario, baseline=True)
    assert p.ok and p.segments is not None and p.baseline is not None, p.verdict
    return p


@pytest.fixture(scope="module")
def evaluator(plan: Plan) -> PlanEvaluator:
    return PlanEvaluator.from_plan(plan)


@pytest.fixture(scope="module")
def reference(evaluator: PlanEvaluator, tmp_path_factory: pytest.TempPathFactory) -> tuple[pa.Table, str]:
    """The wide study in one chunk, every core, in this process."""
    out = tmp_path_factory.mktemp("reference")
    result = run_study(WIDE, evaluator, n=N, seed=SEED, chunk_size=N, out_dir=out, progress=False)
    table = load_results(out)
    # The premise of the comparisons: they cover every branch of the evaluator's outcome.
    for status in ("inserted", "not_captured", "over_force_limit"):
        assert result.counts[status] > 0, result.counts
    return table, result.config_hash


# -- determinism -------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("chunk_size", "executor", "threads", "workers"),
    [(97, "local", None, None), (256, "local", 1, None), (61, "threads", None, 2), (128, "threads", 1, 2)],
)
def test_rows_identical_whatever_chunking_threads_and_executor(
    evaluator: PlanEvaluator,
    reference: tuple[pa.Table, str],
    tmp_path: Path,
    chunk_size: int,
    executor: str,
    threads: int | None,
    workers: int | None,
) -> None:
    ev = dataclasses.replace(evaluator, threads=threads)
    result = run_study(
        WIDE,
        ev,
        n=N,
        seed=SEED,
        chunk_size=chunk_size,
        out_dir=tmp_path,
        executor=executor,
        workers=workers,
        progress=False,
    )
    table, config_hash = reference
    assert_tables_identical(load_results(tmp_path), table)
    # The thread count is not part of the study: a run may be resumed with another one.
    assert result.config_hash == config_hash
    assert result.chunks_evaluated == -(-N // chunk_size)


def test_evaluator_pickles_as_plain_configuration(evaluator: PlanEvaluator) -> None:
    data = pickle.dumps(evaluator)
    back = pickle.loads(data)
    assert back == evaluator and back.config() == evaluator.config()
    # No Rust object inside: only text and numbers, rebuilt (and cached) where it is unpickled.
    for f in dataclasses.fields(evaluator):
        value = getattr(evaluator, f.name)
        assert isinstance(value, (str, tuple, float, int, type(None))), f.name
    inputs = sample_inputs(WIDE, sampler="random", seed=1, n=64, start=0, stop=64)
    _assert_outputs_identical(back.evaluate(inputs), evaluator.evaluate(inputs))


@pytest.fixture(scope="module")
def cluster() -> Iterator[Any]:
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None, silence_logs=40
    ) as c:
        yield c


def test_dask_worker_processes_give_the_local_rows(
    evaluator: PlanEvaluator, reference: tuple[pa.Table, str], cluster: Any, tmp_path: Path
) -> None:
    import distributed

    with distributed.Client(cluster) as client:
        result = run_study(
            WIDE, evaluator, n=N, seed=SEED, chunk_size=200, out_dir=tmp_path, executor=client, progress=False
        )

        def built() -> int:
            from peginsert.study import plan_evaluator

            return int(plan_evaluator._scenario.cache_info().currsize)

        # The workers are other processes, and they built the scenario (its Rust robot) themselves.
        per_worker = client.run(built)
    assert len(per_worker) == 2 and sum(per_worker.values()) >= 1, per_worker
    table, config_hash = reference
    assert result.config_hash == config_hash
    assert_tables_identical(load_results(tmp_path), table)


def test_a_chunk_is_the_concatenation_of_its_parts(evaluator: PlanEvaluator) -> None:
    m = 777
    inputs = sample_inputs(WIDE, sampler="random", seed=3, n=m, start=0, stop=m)
    whole = evaluator.evaluate(inputs)
    assert {int(c) for c in whole["status"]} >= {_code("inserted"), _code("not_captured"), _code("over_force_limit")}
    for split in (1, 389, 776):
        a = evaluator.evaluate({k: v[:split] for k, v in inputs.items()})
        b = evaluator.evaluate({k: v[split:] for k, v in inputs.items()})
        _assert_outputs_identical(whole, {k: np.concatenate([a[k], b[k]]) for k in whole})
    # And a row alone (replay) is its row of the chunk: the first row of every status, and a few.
    rows = {int(np.flatnonzero(whole["status"] == c)[0]) for c in set(whole["status"].tolist())} | {0, 100, 776}
    for i in sorted(rows):
        out = replay(evaluator, {k: float(v[i]) for k, v in inputs.items()})
        assert out.status == STUDY_STATUSES[int(whole["status"][i])]
        assert out.captured == bool(whole["captured"][i])
        assert np.float64(out.peak_force_n).view(np.uint64) == whole["peak_force_n"][i].view(np.uint64)
        assert np.float64(out.cycle_time_s).view(np.uint64) == whole["cycle_time_s"][i].view(np.uint64)


# -- the nominal plan --------------------------------------------------------------------------


def _scenario_values(config: StudyConfig, names: tuple[str, ...]) -> dict[str, float]:
    """The nominal scenario's own values of the sampled quantities. Not ``spec.nominal()``: that
    is the centre of each tolerance (for the default study the peg width's 19.995 mm and the
    friction's 0.115), not the scenario the plan was verified on."""
    row = config.scenario.row()
    return {q: float(row[SCENARIO_COLUMNS.index(q)]) for q in names}


@pytest.mark.parametrize("form", ["varying", "segments", "baseline"])
def test_nominal_inputs_replay_the_plans_verification(config: StudyConfig, plan: Plan, form: str) -> None:
    motion = getattr(plan, form)
    # A motion whose peak came near the limit was verified at a finer step (verify_motion's
    # convergence): a study at the scenario's own step judges its nominal part the same.
    assert (
        replay(PlanEvaluator.from_plan(plan, form=form), _scenario_values(config, config.tolerances.names)).status
        == "inserted"
    ) == motion.safe
    s = config.scenario.replace(dt=motion.verified_dt)
    nominal = _scenario_values(config, config.tolerances.names)
    # At the motion's step and with the scenario's settle time the evaluator runs the very
    # simulation that verified the motion: the same window start (the motion's), step and
    # duration; a case does not depend on its batch or on whether samples are recorded. The peak
    # is then the verified one bit for bit.
    full = replay(PlanEvaluator.from_plan(plan, form=form, scenario=s, settle_time=s.settle_time), nominal)
    assert full.captured
    assert (full.status == "inserted") == motion.safe
    assert full.peak_force_n == motion.peak_force_n
    # With the evaluator's default, shorter settle (0.01 s instead of the scenario's 0.05 s) the
    # run is a prefix of that one: its peak is at most the verified peak, and equal to it when the
    # verified peak does not come in the part of the settle phase it leaves out.
    short = replay(PlanEvaluator.from_plan(plan, form=form, scenario=s), nominal)
    assert (short.status == "inserted") == motion.safe
    assert short.peak_force_n <= motion.peak_force_n
    before_settle = max(v for k, v in motion.peak_by_phase_n.items() if k != "settle" and math.isfinite(v))
    if before_settle == motion.peak_force_n:
        assert short.peak_force_n == motion.peak_force_n
    if motion.safe:
        assert short.cycle_time_s == full.cycle_time_s == motion.cycle_time_s

    # The other direction of "inserted iff safe": judged against a limit just under the verified
    # peak, the same motion is not safe and the same simulation is over the limit.
    # (At that one step: verify_motion itself would go on to finer steps, the peak so close to the
    # limit.)
    strict = s.replace(force_limit=motion.peak_force_n * (1 - 1e-9))
    batch = verify_batch(strict, [motion.profile], [motion.window_start], [motion.cycle_time_s], samples=False)
    assert not judge(strict, batch, 0)[0]
    over = replay(PlanEvaluator.from_plan(plan, form=form, scenario=strict, settle_time=s.settle_time), nominal)
    assert over.status == "over_force_limit" and over.peak_force_n == motion.peak_force_n
    assert math.isnan(over.cycle_time_s)


def test_capture_is_the_exact_geometric_test(config: StudyConfig, evaluator: PlanEvaluator) -> None:
    s = config.scenario
    # A huge offset: the leading face misses the entry opening.
    out = replay(evaluator, {"dx": 5e-3})
    assert out.status == "not_captured" and not out.captured and math.isnan(out.cycle_time_s)
    # Around the capture limit (|dx| about 1.009 mm at the nominal yaw), on both sides, the
    # evaluator's decision is the geometry's exact test, and not_captured is exactly ~captured.
    # A sampled hole chamfer widens the entry opening by twice its width.
    for chamfer in (0.0, 2e-4):
        limit = 1.009e-3 + chamfer
        dx = np.concatenate(
            [np.linspace(-limit - 5e-5, -limit + 5e-5, 21), np.linspace(limit - 5e-5, limit + 5e-5, 21)]
        )
        dyaw = np.full_like(dx, float(s.misalignment.dyaw))
        dy = np.full_like(dx, float(s.misalignment.dy))
        inputs = {"dx": dx, "dy": dy, "dyaw": dyaw, "hole_chamfer_width": np.full_like(dx, chamfer)}
        out2 = evaluator.evaluate(inputs)
        hole = dataclasses.replace(s.hole, chamfer_width=chamfer)
        expected = np.asarray(capture(s.peg, hole, Misalignment(dx, dy, dyaw)).captured)
        assert np.array_equal(out2["captured"], expected), chamfer
        assert 0 < expected.sum() < expected.size
        assert np.array_equal(out2["status"] == _code("not_captured"), ~expected)


def test_friction_the_chamfer_cannot_overcome_never_inserts(config: StudyConfig, evaluator: PlanEvaluator) -> None:
    s = config.scenario
    alpha = s.peg.chamfer_angle  # the hole is sharp-edged: the peg's chamfer guides
    assert math.tan(alpha) == pytest.approx(1.0)
    mu = np.array([1.0, 1.2, 2.0, 3.0])
    feas = check_feasibility(s.replace(friction=1.2))
    assert not feas.feasible and "cannot centre" in (feas.reason or "")
    out = evaluator.evaluate({"friction": mu})
    # The friction regularisation at the limit's force is too stiff for the default step, so the
    # verifier runs these cases at a finer one (docs/method.md, "The step check"): captured,
    # never inserted, no cycle time.
    failures = [_code("over_force_limit"), _code("stalled"), _code("diverged"), _code("dt_too_coarse")]
    assert np.all(np.isin(out["status"], failures)), out["status"]
    assert np.all(out["captured"]) and np.all(np.isnan(out["cycle_time_s"]))
    # The plain kernel at the default step refuses them.
    batch = simulate_insertion_batch(
        s.robot,
        s.q0,
        evaluator.rows({"friction": mu}),
        [_window(evaluator)],
        s.contact,
        duration=0.01,
        dt=s.dt,
        force_scale=s.force_limit,
    )
    assert all(Status(int(c)) is Status.DT_TOO_COARSE for c in batch.status)
    # Where the step does resolve it (a flatter chamfer, tan(alpha) <= mu < 0.75), the peg jams
    # and the outcome is a failure, never "inserted".
    a = np.array([0.2, 0.3, 0.5, 0.6, 0.6])
    m = np.array([0.25, 0.4, 0.6, 0.7, 0.69])
    assert np.all(np.tan(a) <= m)
    out3 = evaluator.evaluate({"peg_chamfer_angle": a, "friction": m})
    assert np.all(np.isin(out3["status"], failures))
    assert np.all(out3["captured"])


def _window(ev: PlanEvaluator) -> Any:
    return ev.command.window(ev.window_start)


def test_worst_case_over_a_box_past_the_capture_limit_is_a_captured_case(
    config: StudyConfig, evaluator: PlanEvaluator
) -> None:
    spec = ToleranceSpec.from_mapping(
        {**config.tolerances.to_mapping(), "dx": {"distribution": "uniform", "bounds": [-1.3e-3, 1.3e-3]}}
    )
    w = find_worst_case(spec, evaluator, seed=0, maxiter=3)
    assert w.worst.outcome.captured, w.worst
