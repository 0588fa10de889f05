"""The controller's timing (docs/method.md, "The controller's timing"): the ``[controller]``
table; the V+ reaction at the first major-cycle tick after the signal, its phase drawn per case;
REACTI's stop and the crossing from rest, as the core runs it and as the V+ program writes it; the
real-time controller as before; and the guard speed's stop rule, impact included, as a bound on
a flat face. The exact tick and stop of a scripted guard are checked in Rust
(``rust/core/tests/trigger.rs``)."""

from __future__ import annotations

import multiprocessing
import pickle
from collections.abc import Callable
from importlib import resources

import numpy as np
import pytest

from peginsert._toml import tomllib
from peginsert.controller import VPLUS_SIGNAL_CYCLE, Controller, Timing, reaction_times
from peginsert.errors import ConfigError, ParameterError
from peginsert.export import chosen_of_plan, vplus_text
from peginsert.insertion import SCENARIO_COLUMNS, InsertionBatch, simulate_insertion_batch
from peginsert.planner import Plan, plan_insertion
from peginsert.planner.guard import guard_speed_limit, guard_stop, series_stiffness, stop_force
from peginsert.profile import CommandProfile
from peginsert.scenario import Scenario
from peginsert.sensor import WristSensor
from peginsert.study import PlanEvaluator
from peginsert.trigger import TouchTriggered
from peginsert.vplus import read_vplus

COL = {name: i for i, name in enumerate(SCENARIO_COLUMNS)}
SENSOR = WristSensor(noise_n=0.0)
VPLUS = Scenario.default().replace(sensor=SENSOR)
REALTIME = VPLUS.replace(controller=Controller("realtime"))


@pytest.fixture(scope="module")
def vplus_plan(planned: Callable[..., Plan]) -> Plan:
    return planned(VPLUS, baseline=False)


# -- the table -------------------------------------------------------------------------------


def test_the_controller_table_reads_writes_and_names_bad_values() -> None:
    assert Scenario.default().controller == Controller("vplus", VPLUS_SIGNAL_CYCLE)
    base = {
        "peg": {"width": 0.02, "chamfer_width": 0.001},
        "hole": {"width": 0.02005},
        "misalignment": {},
        "limits": {"force": 100.0},
    }
    # Absent: the library robot's controller (V+ for the Adept One and the Cobras).
    for robot in ("adept_one", "adept_cobra_s600"):
        assert Scenario.from_mapping(base | {"robot": robot}).controller.kind == "vplus"
    s = Scenario.from_mapping(base | {"controller": {"kind": "vplus", "signal_cycle": 0.008}})
    assert s.controller.signal_cycle == 0.008
    assert Scenario.from_mapping(base | {"controller": {"kind": "realtime"}}).controller.cycle == 0.0
    # Written and read back, the same controller.
    for c in (Controller("realtime"), Controller("vplus", 0.032)):
        text = VPLUS.replace(controller=c).to_toml()
        assert "[controller]" in text
        assert Scenario.from_mapping(tomllib.loads(text)).controller == c
    bad = [
        ({"kind": "vxworks"}, "controller.kind", "vplus, realtime"),
        ({"kind": "vplus", "signal_cycle": 0.0}, "controller.signal_cycle", "> 0 and <= 0.1"),
        ({"kind": "vplus", "signal_cycle": 0.5}, "controller.signal_cycle", "<= 0.1"),
        ({"kind": "realtime", "signal_cycle": 0.016}, "controller.signal_cycle", "realtime"),
        ({"kind": "vplus", "cycle": 0.016}, "controller.cycle", ""),
    ]
    for table, field, allowed in bad:
        with pytest.raises(ConfigError) as e:
            Scenario.from_mapping(base | {"controller": table}, source="cell.toml")
        assert e.value.field == field and allowed in str(e.value), str(e.value)
    with pytest.raises(ParameterError, match="controller"):
        Scenario.default().replace(controller="vplus")
    # A study's own [controller] table replaces its scenario's; the default study's is V+.
    from peginsert.study import StudyConfig

    assert StudyConfig.default().scenario.controller == Controller()
    default = resources.files("peginsert").joinpath("data/default_study.toml").read_text(encoding="utf-8")
    text = default.replace('kind = "vplus"\nsignal_cycle = 0.016', 'kind = "realtime"')
    assert StudyConfig.from_mapping(tomllib.loads(text)).scenario.controller == Controller("realtime")
    with pytest.raises(ConfigError) as e:
        StudyConfig.from_mapping(tomllib.loads(text.replace('kind = "realtime"', 'kind = "rt"')), source="s.toml")
    assert e.value.field == "controller.kind"


# -- when the reaction comes -------------------------------------------------------------------


def test_the_reaction_is_the_first_tick_after_the_signal_its_phase_drawn_per_case() -> None:
    vplus = Controller()
    rng = np.random.default_rng(7)
    keys = rng.integers(0, 2**63, 4000, dtype=np.uint64)
    t = rng.uniform(0.0, 0.5, 4000)
    react = reaction_times(SENSOR, vplus, t, keys, dt=1e-4)
    delay = react - (t + SENSOR.latency)
    assert np.all(delay >= 0) and np.all(delay < VPLUS_SIGNAL_CYCLE)
    # Uniform over the cycle across cases: each tenth of the cycle holds about a tenth.
    counts = np.histogram(delay / VPLUS_SIGNAL_CYCLE, bins=10, range=(0, 1))[0]
    assert np.all(np.abs(counts - 400) < 90), counts
    # Fixed for each case: the ticks of one key are one cycle apart, whatever the signal time.
    one = np.full(200, keys[0])
    ts = np.linspace(0.0, 0.3, 200)
    ticks = reaction_times(SENSOR, vplus, ts, one, dt=1e-4)
    steps = np.diff(np.unique(np.round(ticks / 1e-12) * 1e-12))
    np.testing.assert_allclose(steps, VPLUS_SIGNAL_CYCLE, rtol=0, atol=1e-12)
    # No touch, no reaction; a real-time controller reacts as the signal arrives, bit for bit.
    assert np.isnan(reaction_times(SENSOR, vplus, [np.nan], [1], dt=1e-4)[0])
    rt = reaction_times(SENSOR, Controller("realtime"), t, keys, dt=1e-4)
    assert np.array_equal(rt, t + SENSOR.latency)
    with pytest.raises(ParameterError, match="case_keys"):
        reaction_times(SENSOR, vplus, t, keys[:3], dt=1e-4)


def test_the_phase_is_the_cases_own_alone_in_a_block_a_thread_or_another_process(vplus_plan: Plan) -> None:
    m = vplus_plan.varying
    assert m is not None and m.command is not None
    ev = PlanEvaluator.from_plan(vplus_plan, form="varying")
    rng = np.random.default_rng(3)
    n = 12
    inputs = {"dz": rng.uniform(-1e-6, 1e-6, n), "friction": rng.uniform(0.095, 0.1, n)}
    keys = rng.integers(0, 2**63, n, dtype=np.uint64)
    whole = ev.evaluate(inputs, keys)
    one_thread = PlanEvaluator(**{**ev.__dict__, "threads": 1}).evaluate(inputs, keys)
    halves = [ev.evaluate({k: v[sl] for k, v in inputs.items()}, keys[sl]) for sl in (slice(0, 5), slice(5, n))]
    ctx = multiprocessing.get_context("spawn")
    with ctx.Pool(1) as pool:
        remote = pool.apply(_evaluate, (pickle.dumps(ev), inputs, keys))
    for name in ("status", "peak_force_n", "cycle_time_s"):
        a = whole[name]
        for other in (one_thread[name], np.concatenate([h[name] for h in halves]), remote[name]):
            assert np.array_equal(a, other, equal_nan=a.dtype.kind == "f"), name
    # The phase matters: nearly the same part, cycle times (their reaction times) spread over
    # much of the 16 ms cycle.
    done = whole["cycle_time_s"][np.isfinite(whole["cycle_time_s"])]
    assert done.size >= n // 2 and np.ptp(done) > 0.005, whole["cycle_time_s"]


def _evaluate(ev: bytes, inputs: dict[str, np.ndarray], keys: np.ndarray) -> dict[str, np.ndarray]:
    return pickle.loads(ev).evaluate(inputs, keys)  # type: ignore[no-any-return]


# -- what the robot does then -------------------------------------------------------------------


def test_under_vplus_the_robot_stops_then_crosses_from_rest_as_the_program_writes(vplus_plan: Plan) -> None:
    s = vplus_plan.scenario
    for form in ("varying", "segments"):
        m = getattr(vplus_plan, form)
        assert m is not None and m.command is not None and m.safe
        c, v = m.command, m.verification
        # The kernel followed the command Python derives for its reaction, to rounding.
        z_py, _ = c.reacted(m.react_time).sample(v.t + m.window_start)
        np.testing.assert_allclose(v.depth_cmd, z_py, atol=1e-12, rtol=0)
        # The reaction came at a tick of the case's cycle, 2 to 18 ms after the detecting sample.
        assert SENSOR.latency <= m.react_time - m.detect_time < SENSOR.latency + VPLUS_SIGNAL_CYCLE
        # REACTI: from the guard's speed to rest at the quill's deceleration, then from rest.
        a = s.robot.quill_acceleration
        first, second = c.crossing.knots[0], c.crossing.knots[1]
        assert first[2] == c.guard_speed and first[3] == -a
        assert second[0] == pytest.approx(c.guard_speed / a, rel=1e-12) and second[2] == 0.0
        assert second[1] == pytest.approx(c.guard_speed**2 / (2 * a), rel=1e-12)
        # The V+ program written and read back is the same command, bit for bit.
        chosen = chosen_of_plan(vplus_plan, form)
        program = read_vplus(vplus_text(chosen.plan_file), full_speed=s.robot.quill_full_speed, robot_acceleration=a)
        back = program.command(s.timing)
        assert isinstance(back, TouchTriggered)
        for x, y in ((back.profile, c.profile), (back.crossing, c.crossing)):
            assert np.array_equal(x.knots, y.knots) and x.phase_ends == y.phase_ends
        assert (back.arm_from, back.arm_until, back.target) == (c.arm_from, c.arm_until, c.target)


def test_the_realtime_controller_reacts_without_stopping_as_before(vplus_plan: Plan) -> None:
    """Under ``realtime`` the command is the one built without a stop (the crossing starts at
    the guard's speed and only changes speed at the quill's acceleration), the core reacts the
    latency after the detecting sample, and no controller given is the same, bit for bit."""
    m = vplus_plan.varying
    assert m is not None and m.program is not None
    program = m.program
    c = program.command(REALTIME.timing)
    assert isinstance(c, TouchTriggered)
    r = program.reaction
    assert r is not None
    k = len(program.moves) - 1
    expected = CommandProfile.moves(
        0.0,
        program.moves[k].speed,
        [mv.to for mv in r.crossing],
        [mv.speed for mv in r.crossing],
        [mv.stop for mv in r.crossing],
        program.acceleration,
        v_after=r.finish.speed,
        names=("chamfer",) * len(r.crossing),
    )
    assert np.array_equal(c.crossing.knots, expected.knots)
    assert not np.any(c.crossing.knots[:, 2] == 0.0)
    rows = np.tile(REALTIME.row(), (3, 1))
    rows[:, COL["dz"]] = [-4e-5, 0.0, 4e-5]
    assert REALTIME.timing is not None
    duration = c.latest_end(REALTIME.timing.max_delay) - m.window_start + 0.01  # past every touch

    def batch(controller: Controller | None, sample_every: int | None = None) -> InsertionBatch:
        return simulate_insertion_batch(
            REALTIME.robot,
            REALTIME.q0,
            rows,
            [c.window(m.window_start)],
            REALTIME.contact,
            sensor=SENSOR,
            controller=controller,
            duration=duration,
            dt=REALTIME.dt,
            sample_every=sample_every,
        )

    runs = [batch(None), batch(Controller("realtime"))]
    assert np.all(np.isfinite(runs[1].detect_time)) and np.all(runs[1].status == 0)
    for name in ("peaks", "detect_time", "final_depth", "status"):
        assert np.array_equal(getattr(runs[0], name), getattr(runs[1], name), equal_nan=True), name
    # The core's command after each part's touch is the one Python derives for a reaction the
    # latency after the detecting sample (three hole heights, three touch times).
    sampled = batch(Controller("realtime"), sample_every=10)
    assert np.all(np.isfinite(sampled.detect_time)) and np.unique(sampled.detect_time).size == 3
    for i in range(3):
        react = m.window_start + sampled.detect_time[i] + SENSOR.latency
        z_py, _ = c.reacted(react).sample(sampled.t + m.window_start)
        np.testing.assert_allclose(sampled.depth_cmd[i], z_py, atol=1e-12, rtol=0)
    # A V+ program of a plan verified for the real-time controller would run otherwise: refused.
    plan = plan_insertion(REALTIME, baseline=False)
    with pytest.raises(ParameterError, match="vplus"):
        vplus_text(chosen_of_plan(plan, "segments").plan_file)


# -- the guard speed ---------------------------------------------------------------------------


def _flat_face_peaks(s: Scenario, speeds: list[float], stiffness: list[float]) -> np.ndarray:
    """Peak contact force (N) of guarded stops on the hole's flat top face (the peg 2 mm off
    the hole, not captured), at each speed and contact stiffness, shape (speeds, stiffness):
    the guard from 0.3 mm above the face; on a touch the command brakes to rest at the quill's
    deceleration (after the controller's delay) and holds. dt = 25 us resolves every contact."""
    a = s.robot.quill_acceleration
    commands = []
    for v in speeds:
        profile = CommandProfile(
            np.array([[0.0, -3e-4, v, 0.0]]), ("guard", "chamfer", "bore", "settle"), (0.6, 0.61, 0.62)
        )
        crossing = CommandProfile(np.array([[0.0, 0.0, v, -a], [v / a, v * v / (2 * a), 0.0, 0.0]]), ("chamfer",))
        commands.append(TouchTriggered(profile, crossing, 0.0, 0.5, 0.01, a, -1.0))
    row = s.row()
    row[COL["dx"]] = 2e-3
    rows = np.tile(row, (len(speeds) * len(stiffness), 1))
    rows[:, COL["contact_stiffness"]] = np.tile(stiffness, len(speeds))
    ids = np.repeat(np.arange(len(speeds)), len(stiffness))
    b = simulate_insertion_batch(
        s.robot,
        s.q0,
        rows,
        commands,
        s.contact,
        command_ids=ids,
        sensor=s.sensor,
        controller=s.controller,
        case_keys=np.arange(len(rows), dtype=np.uint64),
        duration=3e-4 / min(speeds) + 0.06,
        dt=2.5e-5,
        force_scale=300.0,
    )
    assert np.all(b.status == 0) and np.all(np.isfinite(b.detect_time))
    return np.asarray(b.peak("resultant")).reshape(len(speeds), len(stiffness))


@pytest.mark.parametrize("s", [REALTIME, VPLUS], ids=["realtime", "vplus"])
def test_the_guard_rule_bounds_the_stop_on_a_flat_face(s: Scenario) -> None:
    """Over 2-20 mm/s and the contact stiffness of the default study's range (and beyond), the
    simulated stop never exceeds :func:`stop_force`; the rule without the impact term (today's
    before it) does, at the stiff end."""
    speeds = [0.002, 0.005, 0.01, 0.02]
    stiffness = [1.0e7, 1.75e7, 2.5e7, 4.0e7]
    peaks = _flat_face_peaks(s, speeds, stiffness)
    timing = s.timing
    assert timing is not None
    bound = np.array([[stop_force(s, v, k) for k in stiffness] for v in speeds])
    assert np.all(peaks <= bound), (peaks, bound)
    without_impact = np.array(
        [
            [
                series_stiffness(s, k)
                * (v * (SENSOR.sample_period + timing.max_delay) + v * v / (2 * s.robot.quill_acceleration))
                + SENSOR.threshold_n
                for k in stiffness
            ]
            for v in speeds
        ]
    )
    # Under the real-time controller the impact is most of the stop; under V+ the push of 18 ms
    # of run-on is, and the impact has died away by then.
    assert np.any(peaks > without_impact) == (s.controller.kind == "realtime")
    # The guard speed the planner takes is the rule's, and the rule holds at it.
    v = guard_speed_limit(s, 70.0, 2.5e7)
    assert stop_force(s, v, 2.5e7) == pytest.approx(70.0, rel=1e-9) and stop_force(s, 1.01 * v, 2.5e7) > 70.0
    assert guard_speed_limit(s, SENSOR.threshold_n) == 0.0
    stop = guard_stop(s, v, 2.5e7)
    assert 0 < stop.impact < stop.force and stop.reach > v * timing.max_delay


def test_the_controller_shows_in_the_report_and_json(vplus_plan: Plan) -> None:
    from peginsert.export import plan_to_dict
    from peginsert.report import plan_report

    text = plan_report(vplus_plan)
    assert "controller    Adept V+: a signal is seen at the next 16 ms major cycle" in text
    assert "reaction 2-18 ms after the detecting sample" in text
    assert "impact" in text and "at detection" in text
    d = plan_to_dict(vplus_plan)
    assert d["controller"] == {
        "kind": "vplus",
        "signal_cycle": VPLUS_SIGNAL_CYCLE,
        "reaction_delay_s": [SENSOR.latency, SENSOR.latency + VPLUS_SIGNAL_CYCLE],
    }
    trig = d["varying_plan"]["trigger"]
    assert trig["force_at_detection_n"] < trig["stop_bound_n"] <= 0.7 * 100.0 + 1e-9
    assert 0 < trig["impact_n"] < trig["stop_bound_n"]
    assert trig["controller"] == {"kind": "vplus", "signal_cycle": VPLUS_SIGNAL_CYCLE}
    assert trig["reaction_delay_s"] == [SENSOR.latency, SENSOR.latency + VPLUS_SIGNAL_CYCLE]
    assert Timing(0.002, 0.002 + VPLUS_SIGNAL_CYCLE, True) == VPLUS.timing
    # The study's report says which controller its touch-triggered forms were designed for.
    from peginsert.study import StudyConfig, run

    config = StudyConfig.default().replace(n=64, robust_probability=0.0)
    report = run(config, worst_case=False, progress=False)
    d = report.to_dict()
    assert (
        d["controller"]
        == d["cell"]["controller"]
        == {
            "kind": "vplus",
            "signal_cycle": VPLUS_SIGNAL_CYCLE,
            "reaction_delay_s": [SENSOR.latency, SENSOR.latency + VPLUS_SIGNAL_CYCLE],
        }
    )
    text = report.summary()
    assert "  controller       Adept V+" in text and "  sensor           wrist" in text
