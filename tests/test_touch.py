"""Touch-triggered insertion (docs/method.md, "Touch-triggered insertion"): the wrist sensor in
the closed loop, the touch-triggered command and its reaction, the property the trigger exists
for (the post-touch history does not depend on where contact happens), the nominal
touch-triggered plan with its report and exports, today's results without a sensor bit for bit,
and bad input. The exact detection, reaction and stop-bound checks run in Rust
(``rust/core/tests/trigger.rs``)."""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from cli_call import run_cli

from peginsert.controller import Controller
from peginsert.errors import ConfigError, ParameterError
from peginsert.export import chosen_of_plan, plan_to_dict, vplus_text, write_plan_csv
from peginsert.insertion import SCENARIO_COLUMNS, simulate_insertion, simulate_insertion_batch
from peginsert.planner import Motion, Plan, guard_speed_limit, plan_insertion, stop_force
from peginsert.planner.contact_depth import contact_depths
from peginsert.planner.guard import series_stiffness
from peginsert.planner.settings import SETTINGS
from peginsert.planner.touch import GuardWindow, crossing_moves
from peginsert.planner.verify import react_times
from peginsert.profile import CommandProfile
from peginsert.report import plan_report
from peginsert.scenario import Scenario
from peginsert.sensor import MIN_THRESHOLD_TO_NOISE, WristSensor
from peginsert.status import Status
from peginsert.study import PlanEvaluator, StudyConfig, Tolerance, ToleranceSpec, load_results, run_study
from peginsert.trigger import TouchTriggered

DEFAULT = Scenario.default()
COL = {name: i for i, name in enumerate(SCENARIO_COLUMNS)}


@pytest.fixture(scope="module")
def quiet() -> Scenario:
    """The default scenario with a noise-free wrist sensor."""
    return DEFAULT.replace(sensor=WristSensor(noise_n=0.0))


@pytest.fixture(scope="module")
def touch_plan(quiet: Scenario) -> Plan:
    return plan_insertion(quiet, baseline=False)


@pytest.fixture(scope="module")
def realtime_plan(quiet: Scenario) -> Plan:
    """The plan for a controller that reacts the latency after the detecting sample, always."""
    return plan_insertion(quiet.replace(controller=Controller("realtime")), baseline=False)


def run(
    s: Scenario, rows: np.ndarray, command: TouchTriggered | CommandProfile, start: float, end: float, **kw: object
):  # type: ignore[no-untyped-def]
    sensor = s.sensor if isinstance(command, TouchTriggered) else None
    return simulate_insertion_batch(
        s.robot,
        s.q0,
        rows,
        [command.window(start)],
        s.contact,
        sensor=sensor,
        controller=s.controller,
        duration=end - start + 0.01,
        dt=s.dt,
        **kw,  # type: ignore[arg-type]
    )


# -- the property the trigger exists for ---------------------------------------------------------


@pytest.mark.parametrize("quantity", ["dz", "peg_chamfer_width"])
def test_the_post_touch_history_does_not_depend_on_where_contact_happens(
    realtime_plan: Plan, quantity: str, planned: Callable[..., Plan]
) -> None:
    """Shift the contact depth, by the hole's height or by the peg's chamfer width. Under the
    touch-triggered plan of a real-time controller (under V+ the delay to the reaction depends
    on where in its cycle the detection falls: the same part reacts up to 16 ms later or sooner,
    which ``tests/test_controller.py`` covers) the detection moves by the shift over the guard speed (within one
    sample period); for shifts of whole samples of the guard its force history from the
    detection to the end of the crossing is the same to 1e-6 N (after it, the move to the
    absolute final depth is shorter or longer by the shift), and for any shift the peak stays
    within 3 N. Under the unguarded plan the peak changes by at least a quarter of the series
    stiffness times the shift (29 N for 60 um; measured: 34 N and 224 N for the two signs), ten
    times the touch-triggered plan's spread."""
    s = realtime_plan.scenario
    m = realtime_plan.varying
    assert m is not None and m.command is not None
    c = m.command
    tan = math.tan(s.peg.chamfer_angle)

    # The command's contact depth moves by -dz, or by the chamfer width change times tan(angle).
    def rows_for(depth_shifts: np.ndarray) -> np.ndarray:
        rows = np.tile(s.row(), (len(depth_shifts), 1))
        rows[:, COL[quantity]] += depth_shifts * (-1.0 if quantity == "dz" else 1.0 / tan)
        return rows

    # Deeper by at most the margin the armed window leaves below the nominal part's touch.
    whole = np.array([-8, -3, 0, 2, 5]) * c.guard_speed * s.sensor.sample_period  # type: ignore[union-attr]
    b = run(s, rows_for(whole), c, m.window_start, m.cycle_time_s + 0.02, sample_every=1)
    assert np.all(b.status == Status.OK)
    np.testing.assert_allclose(np.diff(b.detect_time), np.diff(whole) / c.guard_speed, atol=1e-9)
    t = np.arange(-0.005, s.sensor.latency + c.crossing.end_time, s.dt)  # type: ignore[union-attr]
    force = np.linalg.norm(b.force_hand, axis=2)
    hist = np.array([np.interp(b.detect_time[i] + t, b.t, force[i]) for i in range(len(whole))])
    assert np.max(np.abs(hist - hist[2])) < 1e-6
    # Any shift across the population's range (60 um earlier to 40 um later).
    shifts = np.linspace(-6e-5, 4e-5, 6)
    b = run(s, rows_for(shifts), c, m.window_start, m.cycle_time_s + 0.03)
    assert np.all(b.status == Status.OK)
    expected = shifts / c.guard_speed
    assert np.all(np.abs((b.detect_time - b.detect_time[3]) - expected) <= s.sensor.sample_period + 1e-12)  # type: ignore[union-attr]
    peaks = b.peak()
    assert np.max(np.abs(peaks - peaks[3])) < 3.0, peaks
    # The unguarded plan, shaped for the nominal contact depth, is pressed by the shift.
    u = planned(DEFAULT, baseline=False).varying
    assert u is not None
    pu = run(DEFAULT, rows_for(np.array([-6e-5, 0.0, 6e-5])), u.profile, u.window_start, u.cycle_time_s).peak()
    assert np.all(np.abs(pu[[0, 2]] - pu[1]) >= 0.25 * series_stiffness(s) * 6e-5), pu


# -- the command ---------------------------------------------------------------------------------


def test_the_python_command_is_the_one_the_core_follows(touch_plan: Plan) -> None:
    """``TouchTriggered.reacted`` (and the vectorised ``depth_at`` and ``finish_ends``) give the
    command the Rust kernel follows after the reaction it finds, to rounding."""
    m = touch_plan.varying
    assert m is not None and m.command is not None
    c = m.command
    s = touch_plan.scenario
    v = m.verification
    t = v.t + m.window_start
    react = m.react_time
    assert s.sensor.latency <= react - m.detect_time < s.timing.max_delay  # type: ignore[union-attr]
    z_py, _ = c.reacted(react).sample(t)
    np.testing.assert_allclose(v.depth_cmd, z_py, atol=1e-12, rtol=0)
    np.testing.assert_allclose(c.depth_at(float(t[-1]), np.array([react])), [z_py[-1]], atol=1e-15)
    assert c.finish_ends(np.array([react]))[0] == pytest.approx(c.reacted(react).end_time, abs=1e-12)
    # Without a reaction, the profile itself (the no-touch branch).
    assert c.reacted(math.nan) is c.profile


def test_a_case_with_noise_is_the_same_whatever_runs_beside_it(quiet: Scenario) -> None:
    # A threshold near the noise, so that the noise decides at which sample the force is seen
    # over it; the holes no lower than the armed window reaches, so that every part reacts.
    s = quiet.replace(sensor=WristSensor(noise_n=1.0, threshold_n=5.5))
    plan = plan_insertion(quiet, baseline=False)
    m = plan.varying
    assert m is not None and m.command is not None
    rng = np.random.default_rng(4)
    rows = np.tile(s.row(), (19, 1))
    rows[:, COL["dz"]] = rng.uniform(-2e-5, 8e-5, 19)
    rows[:, COL["friction"]] = rng.uniform(0.08, 0.15, 19)
    keys = rng.integers(0, 2**63, 19, dtype=np.uint64)
    kw = {"sample_every": 7, "case_keys": keys}
    both = [run(s, rows, m.command, m.window_start, m.cycle_time_s, threads=th, **kw) for th in (1, 2)]
    for i in (0, 8, 18):
        alone = run(
            s, rows[i : i + 1], m.command, m.window_start, m.cycle_time_s, sample_every=7, case_keys=keys[i : i + 1]
        )
        for name in ("depth", "force_hand", "peaks", "detect_time", "final_depth", "status"):
            for b in both:
                a, x = np.asarray(getattr(alone, name))[0], np.asarray(getattr(b, name))[i]
                assert np.array_equal(a, x, equal_nan=a.dtype.kind == "f"), name
    # The noise matters: the same rows with other keys detect at some other sample.
    other = run(s, rows, m.command, m.window_start, m.cycle_time_s, case_keys=keys + np.uint64(1))
    assert np.all(np.isfinite(both[0].detect_time)) and np.all(np.isfinite(other.detect_time))
    assert not np.array_equal(other.detect_time, both[0].detect_time)


def _reacting_parts(
    touch_plan: Plan, quiet: Scenario, n: int, seed: int
) -> tuple[Scenario, Motion, np.ndarray, np.ndarray]:
    """The touch plan's scenario with a noisy sensor and ``n`` parts that each react at their own
    time: their hole heights (no lower than the plan's armed window reaches: a part it misses
    does not react), friction and noise keys drawn from ``seed``."""
    s = quiet.replace(sensor=WristSensor(noise_n=1.0, threshold_n=5.5))
    m = touch_plan.varying
    assert m is not None and m.command is not None
    rng = np.random.default_rng(seed)
    rows = np.tile(s.row(), (n, 1))
    rows[:, COL["dz"]] = rng.uniform(-2e-5, 8e-5, n)
    rows[:, COL["friction"]] = rng.uniform(0.08, 0.15, n)
    return s, m, rows, rng.integers(0, 2**63, n, dtype=np.uint64)


@pytest.mark.parametrize("end", ["finish", "crossing"])
def test_a_case_stopped_at_its_own_end_is_the_case_run_until_then(touch_plan: Plan, quiet: Scenario, end: str) -> None:
    """``reacted_end`` stops each case that reacted at its own end: ``settle`` after its finish
    comes to rest, or after its crossing ends. Each case of the batch (its hole height, friction
    and sensor noise its own, so that the cases react at different times) is then, bit for bit,
    the same case run alone on a grid that ends at the first step at or after that end (the
    peaks, the final depth, the detection, the steps, and every sample up to the end; NaN
    after). On two threads the same, and the batch takes fewer steps than one run to the latest
    end."""
    s, m, rows, keys = _reacting_parts(touch_plan, quiet, 12, 11)
    c = m.command
    assert c is not None and s.timing is not None
    n = len(rows)
    settle = 0.01
    kw = {"sample_every": 1, "case_keys": keys, "reacted_end": (end, settle)}
    latest = c.latest_end(s.timing.max_delay)
    batches = [run(s, rows, c, m.window_start, latest, threads=th, **kw) for th in (1, 2)]
    full = run(s, rows, c, m.window_start, latest, sample_every=1, case_keys=keys)
    react = react_times(s, batches[0].detect_time, keys) + m.window_start
    assert np.all(np.isfinite(react)) and np.ptp(react) > 10 * s.dt
    own = (c.finish_ends(react) if end == "finish" else react + c.crossing.end_time) + settle - m.window_start
    steps = np.ceil(own / s.dt - 1e-9).astype(int)
    assert np.all(steps < full.steps)
    for i in range(n):
        alone = simulate_insertion_batch(
            s.robot,
            s.q0,
            rows[i : i + 1],
            [c.window(m.window_start)],
            s.contact,
            sensor=s.sensor,
            controller=s.controller,
            case_keys=keys[i : i + 1],
            duration=steps[i] * s.dt,
            dt=s.dt,
            sample_every=1,
        )
        assert alone.steps[0] == steps[i]
        for b in batches:
            for name in ("peaks", "final_depth", "detect_time", "first_contact", "steps", "status"):
                a, x = np.asarray(getattr(alone, name))[0], np.asarray(getattr(b, name))[i]
                assert np.array_equal(a, x, equal_nan=a.dtype.kind == "f"), (name, i)
            k = steps[i] + 1
            assert np.array_equal(b.force_hand[i, :k], alone.force_hand[0])
            assert np.array_equal(b.depth[i, :k], alone.depth[0])
            assert np.all(np.isnan(b.depth[i, k:]))
    assert int(batches[0].steps.sum()) < int(full.steps.sum())


def test_under_error_control_a_case_stops_at_its_own_end_whatever_runs_beside_it(
    touch_plan: Plan, quiet: Scenario
) -> None:
    """With error-controlled steps, ``reacted_end`` stops each case that reacted at its finish's
    rest plus the settle: the same bits alone and in the batch, fewer steps than the run to the
    latest end, its samples NaN from the first after its end, and its final depth the fixed
    step's to 1 um."""
    s, m, rows, keys = _reacting_parts(touch_plan, quiet, 10, 5)
    c = m.command
    assert c is not None and s.timing is not None
    latest = c.latest_end(s.timing.max_delay)
    kw = {"sample_every": 10, "case_keys": keys, "tolerances": (1e-4, 1e-8, 0.5)}
    ended = run(s, rows, c, m.window_start, latest, reacted_end=("finish", 0.01), **kw)
    full = run(s, rows, c, m.window_start, latest, **kw)
    fixed = run(s, rows, c, m.window_start, latest, case_keys=keys, reacted_end=("finish", 0.01))
    assert np.all(ended.status == Status.OK) and np.all(ended.steps < full.steps)
    react = react_times(s, ended.detect_time, keys) + m.window_start
    own = c.finish_ends(react) + 0.01 - m.window_start
    for i in (0, 4, 9):
        alone = run(
            s,
            rows[i : i + 1],
            c,
            m.window_start,
            latest,
            reacted_end=("finish", 0.01),
            **(kw | {"case_keys": keys[i : i + 1]}),
        )
        for name in ("peaks", "final_depth", "detect_time", "steps", "depth"):
            a, x = np.asarray(getattr(alone, name))[0], np.asarray(getattr(ended, name))[i]
            assert np.array_equal(a, x, equal_nan=True), (name, i)
        after = ended.t > own[i] + 1e-9
        assert after.any() and np.all(np.isnan(ended.depth[i, after]))
        assert np.all(np.isfinite(ended.depth[i, ~after]))
    np.testing.assert_allclose(ended.final_depth, fixed.final_depth, atol=1e-6, rtol=0)


def test_reacted_end_must_name_its_end_and_a_time(touch_plan: Plan, quiet: Scenario) -> None:
    m = touch_plan.varying
    assert m is not None and m.command is not None
    rows = quiet.row()[None, :]
    for bad, field in [(("bore", 0.01), "reacted_end"), (("finish", -1.0), "reacted_end[1]"), ((0.01,), "reacted_end")]:
        with pytest.raises(ParameterError) as e:
            run(quiet, rows, m.command, m.window_start, m.cycle_time_s, reacted_end=bad)
        assert e.value.field == field


def test_the_guard_speed_bound_is_the_stop_force(quiet: Scenario) -> None:
    sensor = quiet.sensor
    assert sensor is not None
    for force in (30.0, 100.0, 400.0):
        v = guard_speed_limit(quiet, force)
        assert stop_force(quiet, v) == pytest.approx(force, rel=1e-9)
        assert stop_force(quiet, 1.01 * v) > force
    assert guard_speed_limit(quiet, sensor.threshold_n) == 0.0


def test_the_crossing_moves_are_never_faster_than_the_speeds_asked_for(quiet: Scenario) -> None:
    """A margin-shaped speed ``v(r)`` as the controller's moves: pieces of equal descent, each at
    the slowest speed asked for over it (rounded down as written), whose command keeps the
    quill's acceleration and covers the whole descent."""
    a = quiet.robot.quill_acceleration
    r = np.linspace(0.0, 4e-4, 50)
    v = 0.002 + 0.01 * np.abs(np.sin(40 * r / 4e-4))
    moves = crossing_moves(quiet, r, v)
    assert len(moves) == SETTINGS.crossing_pieces
    ends = np.array([m.to for m in moves])
    np.testing.assert_allclose(ends, np.linspace(0, 4e-4, SETTINGS.crossing_pieces + 1)[1:], atol=1e-9)
    starts = np.concatenate([[0.0], ends[:-1]])
    for m, lo in zip(moves, starts, strict=True):
        inside = (r >= lo) & (r <= m.to)
        assert m.speed <= min(v[inside].min(), np.interp(lo, r, v), np.interp(m.to, r, v))
    p = CommandProfile.moves(0.0, 0.007, ends, [m.speed for m in moves], [m.stop for m in moves], a)
    k = p.knots
    assert k[0, 2] == 0.007 and k[0, 1] == 0.0
    assert np.all(np.abs(k[:, 3]) <= a * (1 + 1e-9)) and np.all(k[:-1, 2] > 0)
    assert p.knots[-1, 1] == ends[-1]
    # A constant speed is one move.
    assert len(crossing_moves(quiet, r, np.full(r.shape, 0.004))) == 1


def test_the_guard_window_of_parts_is_above_every_contact_and_below_every_crossing_end(quiet: Scenario) -> None:
    config = StudyConfig.default()
    from peginsert.study.plan_evaluator import scenario_rows_of
    from peginsert.study.sampling import sample_inputs

    rows = scenario_rows_of(quiet, sample_inputs(config.tolerances, sampler="sobol", seed=3, n=500, start=0, stop=500))
    contact, end = contact_depths(rows)
    w = GuardWindow.of_rows(quiet, rows)
    assert w.standoff_depth < contact.min() and w.no_touch_depth > contact.max()
    assert w.crossing_end_depth > end.max() > w.no_touch_depth
    assert w.descent > (end - contact).max()
    # Each part's contact depth, against the scalar geometry.
    for i in (0, 17, 499):
        s = quiet.replace(
            misalignment=type(quiet.misalignment)(*(rows[i, COL[q]] for q in ("dx", "dy", "dyaw", "dz"))),
            peg=type(quiet.peg)(
                rows[i, COL["peg_width"]], rows[i, COL["peg_chamfer_width"]], rows[i, COL["peg_chamfer_angle"]]
            ),
            hole=type(quiet.hole)(rows[i, COL["hole_width"]]),
        )
        assert contact[i] == pytest.approx(s.contact_depth, abs=1e-15)
        assert end[i] == pytest.approx(s.crossing_end, abs=1e-15)


# -- the nominal touch-triggered plan ----------------------------------------------------------


def test_the_touch_triggered_plan_is_safe_and_says_so(touch_plan: Plan) -> None:
    for m in (touch_plan.varying, touch_plan.segments):
        assert m is not None and m.safe and m.touch_triggered
        assert [g.phase for g in m.segments] == ["approach", "guard", "chamfer", "bore", "settle"]
        # Detected after the first contact, within one sample period; the reaction a latency later.
        touch = m.window_start + m.verification.first_contact
        assert touch <= m.detect_time <= touch + 1e-3 + 1e-12
    assert "touch-triggered" in touch_plan.verdict and touch_plan.recommended is not None
    text = plan_report(touch_plan)
    for needle in (
        "sensor        wrist: resultant force > 5 N",
        "touch     guard",
        "detected  at",
        "reaction  at",
        "touch-triggered varying-speed plan (verified)",
    ):
        assert needle in text, needle


def test_the_exports_carry_the_trigger(touch_plan: Plan, tmp_path: Path) -> None:
    d = plan_to_dict(touch_plan)
    trig = d["plan"]["trigger"]
    s = touch_plan.scenario
    assert d["plan"]["touch_triggered"] is True and d["scenario"]["sensor"]["kind"] == "wrist"
    assert trig["threshold_n"] == 5.0 and trig["measure"] == "resultant" and trig["latency_s"] == s.sensor.latency  # type: ignore[union-attr]
    # The reaction at the controller's tick: the signal's arrival, rounded up to the V+ cycle.
    lo, hi = trig["reaction_delay_s"]
    assert lo == s.sensor.latency and hi == lo + s.controller.cycle  # type: ignore[union-attr]
    assert lo <= trig["react_s"] - trig["detect_s"] < hi
    # The final depth as the program writes it (a distance below the start, to 1 nm).
    assert trig["final_depth_m"] == pytest.approx(s.insertion_depth, abs=1e-9) and trig["guard_speed_mps"] > 0
    json.dumps(d, allow_nan=False)
    path = tmp_path / "plan.csv"
    write_plan_csv(touch_plan, path, motion="segments")
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    events = [(float(r["t_s"]), r["event"]) for r in rows if r["event"]]
    kinds = [e.split(":")[0] for _, e in events]
    assert kinds == ["guard", "touch", "detect", "react"]
    times = dict(zip(kinds, (t for t, _ in events)))
    seg = plan_to_dict(touch_plan)["segments_plan"]["trigger"]
    assert times["detect"] == seg["detect_s"] and times["react"] == seg["react_s"]
    program = vplus_text(chosen_of_plan(touch_plan, "segments").plan_file)
    for needle in (
        "REACTI 1001, touched",
        "IGNORE 1001",
        ".PROGRAM touched()",
        "MMPS",
        "SET touch.loc = HERE",
        "controller Adept V+: a signal is seen at the next 16 ms major cycle",
        "RETURN",
        "SIGNAL 1001: the wrist force sensor's threshold output",
    ):
        assert needle in program, needle
    # The varying form's crossing is its moves as verified, one continuous path after the touch.
    varying = vplus_text(chosen_of_plan(touch_plan, "varying").plan_file)
    crossing = [ln for ln in varying.splitlines() if "MOVES SHIFT(touch.loc" in ln]
    assert touch_plan.varying is not None and touch_plan.varying.program is not None
    assert touch_plan.varying.program.reaction is not None
    assert len(crossing) == len(touch_plan.varying.program.reaction.crossing) > 1
    assert "MEAN SPEED" not in varying and "NOT verified" not in varying


def test_plan_with_a_sensor_from_the_command_line(tmp_path: Path) -> None:
    path = tmp_path / "s.toml"
    DEFAULT.replace(sensor=WristSensor()).to_toml(path)
    text = path.read_text()
    assert '[sensor]\nkind = "wrist"' in text
    assert Scenario.from_toml(path).sensor == WristSensor()
    rc, out, err = run_cli("plan", "--config", path, "--no-baseline", "--json")
    assert rc == 0, err
    d = json.loads(out)
    assert d["plan"]["touch_triggered"] and d["plan"]["trigger"]["detect_s"] is not None


# -- bad input ----------------------------------------------------------------------------------


def _scenario_with(tmp_path: Path, sensor: str, motion: str = "") -> Path:
    path = tmp_path / "bad.toml"
    text = DEFAULT.to_toml()
    if motion:
        text = text.replace("[motion]\n", f"[motion]\n{motion}\n")
    path.write_text(text + "\n[sensor]\n" + sensor)
    return path


@pytest.mark.parametrize(
    ("sensor", "field"),
    [
        ('kind = "wrist"\nthreshold_n = 2.5\n', "sensor.threshold_n"),
        ('kind = "wrist"\nnoise_n = 2.0\n', "sensor.threshold_n"),
        ('kind = "wrist"\nsample_period = 0.0\n', "sensor.sample_period"),
        ('kind = "wrist"\nsample_period = -0.001\n', "sensor.sample_period"),
        ('kind = "wrist"\nsample_period = 0.00015\n', "sensor.sample_period"),
        ('kind = "wrist"\nsample_period = 0.5\n', "sensor.sample_period"),
        ('kind = "wrist"\nlatency = 0.0\n', "sensor.latency"),
        ('kind = "wrist"\nlatency = -0.002\n', "sensor.latency"),
        ('kind = "wrist"\nlatency = 0.00005\n', "sensor.latency"),
        ('kind = "wrist"\nmeasure = "torque"\n', "sensor.measure"),
        ('kind = "laser"\n', "sensor.kind"),
        ('kind = "none"\nthreshold_n = 5.0\n', "sensor.threshold_n"),
        ('kind = "wrist"\ngain = 1.0\n', "sensor.gain"),
        ('kind = "wrist"\nthreshold_n = "5"\n', "sensor.threshold_n"),
    ],
)
def test_a_bad_sensor_is_a_config_error_naming_the_key(tmp_path: Path, sensor: str, field: str) -> None:
    path = _scenario_with(tmp_path, sensor)
    with pytest.raises(ConfigError) as err:
        Scenario.from_toml(path)
    assert err.value.field == field and err.value.source == str(path)
    rc, out, err = run_cli("plan", "--config", path)
    assert rc == 2 and out == "" and field in err and "Traceback" not in err


def test_the_threshold_must_clear_the_noise() -> None:
    assert MIN_THRESHOLD_TO_NOISE == 5.0
    WristSensor(noise_n=0.5, threshold_n=2.51)
    with pytest.raises(ParameterError, match="triggers on noise"):
        WristSensor(noise_n=0.5, threshold_n=2.5)


def test_a_latency_longer_than_the_crossing_is_refused(quiet: Scenario) -> None:
    # A limit so loose that the guard may run fast: its crossing then takes less than the latency.
    loose = quiet.replace(force_limit=3000.0, sensor=WristSensor(latency=0.05))
    with pytest.raises(ConfigError) as err:
        plan_insertion(loose, baseline=False)
    assert err.value.field == "sensor.latency" and "cross the chamfer" in err.value.allowed


def test_a_guard_speed_whose_stop_exceeds_the_limit_is_infeasible_with_the_largest_that_fits(
    quiet: Scenario, tmp_path: Path
) -> None:
    fits = guard_speed_limit(quiet, quiet.force_limit)
    plan = plan_insertion(quiet.replace(guard_speed=1.5 * fits), baseline=False)
    assert not plan.feasibility.feasible and plan.varying is None
    assert f"the largest guard speed that fits is {1e3 * fits:.3g} mm/s" in plan.verdict
    assert plan_insertion(quiet.replace(guard_speed=0.9 * fits), baseline=False).feasibility.feasible
    # A threshold at or above the limit: no touch can be detected in time.
    high = quiet.replace(force_limit=4.0)
    assert "not under the force limit" in (plan_insertion(high, baseline=False).feasibility.reason or "")
    path = _scenario_with(tmp_path, 'kind = "wrist"\n', motion=f"guard_speed = {1.5 * fits}")
    rc, out, _ = run_cli("plan", "--config", path)
    assert rc == 1 and "largest guard speed that fits" in out
    with pytest.raises(ParameterError) as e:
        quiet.replace(guard_speed=2.0)
    assert e.value.field == "guard_speed"


# -- studies with the sensor on ------------------------------------------------------------------


@pytest.mark.slow
def test_a_study_with_the_sensor_is_the_same_across_threads_chunks_and_executors(tmp_path: Path) -> None:
    s = DEFAULT.replace(sensor=WristSensor(noise_n=7.9, threshold_n=40.0))
    plan = plan_insertion(s, baseline=False)
    spec = ToleranceSpec(
        [
            Tolerance.normal("dz", 0.0, 3e-5),
            Tolerance.uniform("friction", 0.08, 0.15),
            Tolerance.normal("dx", -3e-4, 3e-5),
        ]
    )
    runs = []
    for i, (threads, chunk, executor) in enumerate([(1, 40, "local"), (2, 64, "threads"), (None, 100, "local")]):
        ev = PlanEvaluator.from_plan(plan, threads=threads)
        run_study(
            spec, ev, n=200, seed=9, chunk_size=chunk, executor=executor, out_dir=tmp_path / str(i), progress=False
        )
        runs.append(load_results(tmp_path / str(i)))
    for r in runs[1:]:
        for name in runs[0].column_names:
            a, b = runs[0].column(name).to_numpy(), r.column(name).to_numpy()
            assert np.array_equal(a, b, equal_nan=a.dtype.kind == "f"), name
    # The rows' keys matter: the same inputs with other keys differ somewhere (noise).
    ev = PlanEvaluator.from_plan(plan)
    from peginsert.study.sampling import case_keys, sample_inputs

    inputs = sample_inputs(spec, sampler="sobol", seed=9, n=200, start=0, stop=200)
    mine = ev.evaluate(inputs, case_keys(9, 0, 200))
    assert np.array_equal(mine["peak_force_n"], runs[0].column("peak_force_n").to_numpy(), equal_nan=True)
    other = ev.evaluate(inputs, case_keys(10, 0, 200))
    assert not np.array_equal(other["peak_force_n"], mine["peak_force_n"], equal_nan=True)


def test_simulate_insertion_refuses_a_reaction_without_a_sensor(touch_plan: Plan) -> None:
    m = touch_plan.varying
    assert m is not None and m.command is not None
    with pytest.raises(ParameterError) as err:
        simulate_insertion(DEFAULT.robot, DEFAULT.q0, DEFAULT.row(), m.command.window(m.window_start), DEFAULT.contact)
    assert err.value.field == "commands[0].reaction"


def test_the_figure_of_a_touch_triggered_plan_marks_the_threshold_the_detection_and_the_reaction(
    touch_plan: Plan, tmp_path: Path
) -> None:
    """Before, the figure could not show when the sensor fired: no threshold, no marks, and
    titles that did not say the plan was touch-triggered."""
    pytest.importorskip("matplotlib")
    from peginsert.plots import plot_plan

    fig = plot_plan(touch_plan, tmp_path / "touch.png")
    s = touch_plan.scenario
    assert s.sensor is not None
    assert "touch-triggered varying-speed plan" in fig._suptitle.get_text()
    forces = [a for a in fig.axes if a.get_ylabel() == "contact force (N)"]
    motions = [touch_plan.varying, touch_plan.segments]
    assert len(forces) == len(motions)
    for ax, m in zip(forces, motions, strict=True):
        assert m is not None and m.command is not None
        assert ax.get_title().startswith("touch-triggered ")
        lines = {ln.get_label(): ln for ln in ax.get_lines()}
        threshold = lines[f"sensor threshold {s.sensor.threshold_n:g} N ({s.sensor.measure})"]
        assert set(threshold.get_ydata()) == {s.sensor.threshold_n}
        contact = m.window_start + m.verification.first_contact
        for when, what in ((m.detect_time, "detected"), (m.react_time, "reaction")):
            assert math.isfinite(when)
            (mark,) = [ln for label, ln in lines.items() if label.startswith(f"{what} ")]
            assert mark.get_xdata()[0] == pytest.approx(when - contact, abs=1e-12)
            assert label_ms(mark.get_label()) == pytest.approx(1e3 * (when - contact), abs=0.05)
        # The detection comes after the first contact and before the reaction; the panel starts
        # shortly before the contact, not at the guard's start.
        assert 0.0 <= m.detect_time - contact < m.react_time - contact
        assert ax.get_xlim()[0] >= -0.05 - 1e-12


def label_ms(label: str) -> float:
    """The milliseconds in a mark's legend label ("detected 0.9 ms after contact")."""
    return float(label.split()[1])
