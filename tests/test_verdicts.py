"""The planner's verdicts are monotone and true (docs/method.md, "The step check"): a looser force
limit never makes the recommended plan slower or missing, a limit beyond anything the arm can
produce is a plan at full speed, and a simulation that did not run is never a force.

The step check that made a loose limit look unsafe is tested against the core's own check
(the closed form of :func:`resolved_force_scales` is its boundary), and the verifier's refined
steps against a fine fixed step and against the case run alone."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from peginsert.geometry import Hole
from peginsert.insertion import SCENARIO_COLUMNS, simulate_insertion_batch
from peginsert.planner import plan_insertion
from peginsert.planner.crossing import crossing_profile
from peginsert.planner.motions import baseline_profile
from peginsert.planner.resolved import resolved_force_scales, simulate_resolved
from peginsert.planner.settings import SETTINGS
from peginsert.response import simulate_response
from peginsert.scenario import Scenario
from peginsert.status import Status

DEFAULT = Scenario.default()
VARIANTS = {
    "default": DEFAULT,
    "chamfered_hole": DEFAULT.replace(hole=Hole(0.02005, 0.0005, math.radians(45))),
    "friction_0.2": DEFAULT.replace(friction=0.2),
}
DEFAULT_COLUMNS = {name: i for i, name in enumerate(SCENARIO_COLUMNS)}
LIMITS = (60.0, 300.0, 3000.0, 1e6)  # with 100 N, planned by most other tests
#: The variants' limits: their own, far above and beyond the arm (the default scenario takes
#: every one of LIMITS, 60 N below its floor included, whose creeping baseline is the costliest
#: plan of the suite; 3000 N was the regression, refused by the step check before).
VARIANT_LIMITS = (100.0, 3000.0, 1e6)


@pytest.mark.slow
@pytest.mark.parametrize("name", list(VARIANTS))
def test_a_looser_limit_never_makes_the_recommended_plan_slower_or_missing(name: str) -> None:
    """Before this, 1000 N gave NO SAFE PLAN (the step check refused every motion) and 1e6 N an
    error; the scenario's own 100 N answer is checked by the planner's tests."""
    s0 = VARIANTS[name]
    previous = math.inf
    for limit in LIMITS if name == "default" else VARIANT_LIMITS:
        plan = plan_insertion(s0.replace(force_limit=limit))
        best = plan.recommended
        if best is None:
            assert previous == math.inf, (name, limit, plan.verdict)  # once safe, always safe
            continue
        assert best.safe and best.peak_force_n <= limit
        assert best.cycle_time_s <= previous * (1 + 1e-9), (name, limit, best.cycle_time_s, previous)
        previous = best.cycle_time_s
    assert previous < math.inf


def test_a_limit_beyond_the_arm_is_a_plan_at_full_speed() -> None:
    s = DEFAULT.replace(force_limit=1e5)
    plan = plan_insertion(s)
    assert plan.ok and plan.recommended_form == "baseline", plan.verdict
    _, _, full_end = baseline_profile(s, s.robot.quill_full_speed)
    assert plan.recommended is not None and plan.recommended.cycle_time_s == pytest.approx(full_end)
    assert "SAFE on the nominal part: the constant-speed plan" in plan.verdict and "faster than" not in plan.verdict
    # Its peak is a force the arm really produces, verified at a step that resolves it.
    assert 1000.0 < plan.recommended.peak_force_n < 1e4


def test_the_resolved_force_is_the_boundary_of_the_cores_step_check() -> None:
    rows = np.tile(DEFAULT.row(), (3, 1))
    rows[1, DEFAULT_COLUMNS["friction"]] = 0.3
    rows[2, DEFAULT_COLUMNS["friction"]] = 0.0
    for dt in (1e-4, 5e-5):
        f = resolved_force_scales(DEFAULT, rows, dt)
        assert f[2] == math.inf and 0 < f[1] < f[0] < math.inf
        for i in (0, 1):
            for scale, expected in ((f[i] * (1 - 1e-9), Status.OK), (f[i] * (1 + 1e-6), Status.DT_TOO_COARSE)):
                b = _plain(rows[i : i + 1], dt, scale, duration=0.01)
                assert b.status[0] == expected, (dt, i, scale)
    # Half the step resolves more than twice the force (the bound is affine in it).
    f1, f2 = resolved_force_scales(DEFAULT, rows[:1], 1e-4)[0], resolved_force_scales(DEFAULT, rows[:1], 5e-5)[0]
    assert f2 > 2 * f1


def _plain(rows: np.ndarray, dt: float, scale: float, *, duration: float, command: object = None) -> object:
    profile, start, _ = baseline_profile(DEFAULT, 0.2 * DEFAULT.robot.quill_full_speed) if command is None else command  # type: ignore[misc]
    return simulate_insertion_batch(
        DEFAULT.robot,
        DEFAULT.q0,
        rows,
        [profile.window(start)],
        DEFAULT.contact,
        duration=duration,
        dt=dt,
        force_scale=scale,
    )


def test_a_case_the_step_does_not_resolve_runs_at_a_finer_step_and_matches_a_fine_reference() -> None:
    """At 1000 N the plain check refuses a fast constant speed; the verifier runs it at dt/2 and
    its peak agrees with a fixed step four times finer."""
    s = DEFAULT.replace(force_limit=1000.0)
    profile, start, end = baseline_profile(s, 0.2 * s.robot.quill_full_speed)
    window = profile.window(start)
    rows = s.row()[None, :]
    duration = end - start + 0.01
    plain = simulate_insertion_batch(
        s.robot, s.q0, rows, [window], s.contact, duration=duration, dt=s.dt, force_scale=1000.0
    )
    assert plain.status[0] == Status.DT_TOO_COARSE
    got = simulate_resolved(s, rows, [window], duration=duration)
    fine = simulate_insertion_batch(
        s.robot, s.q0, rows, [window], s.contact, duration=duration, dt=s.dt / 8, force_scale=1000.0
    )
    assert got.status[0] == Status.OK and fine.status[0] == Status.OK
    assert got.peak()[0] > resolved_force_scales(s, rows, s.dt)[0]  # it did need the finer step
    assert got.peak()[0] == pytest.approx(fine.peak()[0], rel=0.01)
    # It ran once, at dt/2: the plain run at half the step, bit for bit.
    half = simulate_insertion_batch(
        s.robot, s.q0, rows, [window], s.contact, duration=duration, dt=s.dt / 2, force_scale=1000.0
    )
    assert half.status[0] == Status.OK and got.steps[0] == half.steps[0] > 0
    assert np.array_equal(got.peaks, half.peaks, equal_nan=True) and got.final_depth[0] == half.final_depth[0]


def test_a_tip_at_its_command_short_of_a_lower_holes_bore_is_stalled_not_inserted() -> None:
    """The same command on the nominal part, on a hole so much lower (``dz``) that the command's
    final depth leaves the tip on the chamfer, and on one lower still, never touched: each tip
    reaches its command, but only the first is in its bore (before, all three were inserted)."""
    from peginsert.planner.contact_depth import contact_depths
    from peginsert.planner.verify import verify_rows

    s = DEFAULT.replace(force_limit=1e4)
    profile, start, end = baseline_profile(s, 0.05 * s.robot.quill_full_speed)
    bore = s.crossing_end
    rows = np.tile(s.row(), (3, 1))
    rows[1, DEFAULT_COLUMNS["dz"]] = -(s.insertion_depth - 0.9 * bore)  # it ends a tenth short of its bore
    rows[2, DEFAULT_COLUMNS["dz"]] = -(s.insertion_depth + 1e-3)  # its top face 1 mm below the end
    v = verify_rows(s, rows, np.zeros(3, dtype=np.uint64), profile, start, end)
    touch, entry = contact_depths(rows)
    assert entry[0] < s.insertion_depth < entry[1] < entry[2] and touch[1] < s.insertion_depth < touch[2]
    assert np.all(v.status == Status.OK) and not v.over_limit.any()
    assert v.inserted.tolist() == [True, False, False] and v.stalled.tolist() == [False, True, True]
    assert v.peak_force_n[1] > 0.0 and v.peak_force_n[2] == 0.0  # on its chamfer; never touched


def test_refined_cases_are_the_same_alone_and_in_a_batch_and_the_others_are_untouched() -> None:
    """Rows of two contacts under four speeds: the stiffer contact's rows, which the step
    resolves only below the limit, run at a finer step; the others are the plain run; every
    case is the same alone as in the batch."""
    s = DEFAULT.replace(force_limit=600.0)
    speeds = [0.02, 0.2, 0.05, 0.5]  # fractions of full speed
    built = [baseline_profile(s, f * s.robot.quill_full_speed) for f in speeds]
    windows = [p.window(t0) for p, t0, _ in built]
    duration = max(e - t0 for _, t0, e in built) + 0.01
    rows = np.tile(s.row(), (2 * len(windows), 1))
    rows[len(windows) :, DEFAULT_COLUMNS["contact_stiffness"]] *= 4.0
    ids = np.tile(np.arange(len(windows)), 2)
    together = simulate_resolved(s, rows, windows, command_ids=ids, duration=duration, sample_every=10)
    plain = simulate_insertion_batch(
        s.robot,
        s.q0,
        rows,
        windows,
        s.contact,
        command_ids=ids,
        duration=duration,
        dt=s.dt,
        sample_every=10,
        force_scale=s.force_limit,
    )
    refined = together.steps > plain.steps
    assert np.array_equal(refined, resolved_force_scales(s, rows, s.dt) < s.force_limit)
    assert refined.any() and not refined.all()
    for f in dataclasses.fields(together):
        if f.name in ("t", "phase_names"):
            continue
        a, b = np.asarray(getattr(together, f.name)), np.asarray(getattr(plain, f.name))
        assert np.array_equal(a[~refined], b[~refined], equal_nan=True), f.name  # unrefined: the plain run, bit for bit
    for i in range(len(rows)):
        alone = simulate_resolved(s, rows[i : i + 1], [windows[ids[i]]], duration=duration, sample_every=10)
        for name in ("peaks", "final_depth", "status", "steps", "depth", "force_hand"):
            assert np.array_equal(
                np.asarray(getattr(alone, name))[0], np.asarray(getattr(together, name))[i], equal_nan=True
            ), (i, name)


def test_a_stopped_case_is_the_same_alone_and_beside_cases_that_run_on() -> None:
    """A case stopped at the abort level keeps the peaks of the phases it reached; the phases it
    did not reach are NaN whether its block stops with it or runs on for the others (they were
    zeros when the others ran on: a case's result depended on its block)."""
    s = DEFAULT
    fast, t_fast, e_fast = baseline_profile(s, 0.5 * s.robot.quill_full_speed)
    slow, t_slow, _ = baseline_profile(s, 0.002 * s.robot.quill_full_speed)  # still on its way
    windows = [fast.window(t_fast), slow.window(t_slow)]
    duration = e_fast - t_fast
    abort = ("resultant", s.force_limit)

    def run(ids: list[int]) -> object:
        rows = np.tile(s.row(), (len(ids), 1))
        return simulate_insertion_batch(
            s.robot,
            s.q0,
            rows,
            windows,
            s.contact,
            command_ids=np.array(ids),
            duration=duration,
            dt=s.dt,
            force_scale=s.force_limit,
            abort_above=abort,
        )

    alone, mixed = run([0]), run([0] + [1] * 7)
    assert alone.status[0] == mixed.status[0] == Status.OVER_LIMIT and mixed.status[1] == Status.OK
    assert np.isnan(alone.peaks[0, -1]).all()  # the bore: not reached
    for name in ("peaks", "final_depth", "steps", "status", "first_contact"):
        assert np.array_equal(
            np.asarray(getattr(alone, name))[0], np.asarray(getattr(mixed, name))[0], equal_nan=True
        ), name


def test_each_case_runs_once_at_the_first_step_that_resolves_the_limit() -> None:
    """A row the scenario's step does not resolve starts at half the step: its result is the
    plain run at that step, and no case runs twice (each reports one run's steps); the rows the
    step resolves at the limit are the plain run at it, bit for bit."""
    s = DEFAULT.replace(force_limit=600.0)
    rows = np.tile(s.row(), (4, 1))
    rows[1::2, DEFAULT_COLUMNS["contact_stiffness"]] *= 4.0  # stiffer: dt resolves less than 1000 N
    f_dt = resolved_force_scales(s, rows, s.dt)
    coarse = f_dt >= s.force_limit
    assert coarse.any() and not coarse.all()
    profile, start, end = baseline_profile(s, 0.02 * s.robot.quill_full_speed)
    duration = end - start + 0.01
    got = simulate_resolved(s, rows, [profile.window(start)], duration=duration, sample_every=10)
    for dt, which in ((s.dt, coarse), (s.dt / 2, ~coarse)):
        every = 10 if dt == s.dt else 20
        plain = simulate_insertion_batch(
            s.robot,
            s.q0,
            rows[which],
            [profile.window(start)],
            s.contact,
            duration=duration,
            dt=dt,
            sample_every=every,
            force_scale=s.force_limit,
        )
        assert np.array_equal(got.peaks[which], plain.peaks, equal_nan=True)
        assert np.array_equal(got.steps[which], plain.steps) and np.array_equal(got.status[which], plain.status)
        width = min(got.depth.shape[1], plain.depth.shape[1])
        assert np.array_equal(got.depth[which][:, :width], plain.depth[:, :width], equal_nan=True)
    # One run each: a case at half the step took twice the steps, not three times.
    assert (got.steps[~coarse] == 2 * got.steps[coarse][0]).all()
    # The default row: between what dt and dt/2 resolve, the limit holds it back to dt/2; beyond
    # both (a loose limit), it runs at dt, its forces far below what dt resolves.
    one = rows[:1]
    f0, f1 = (resolved_force_scales(s, one, s.dt / 2**k)[0] for k in (0, 1))
    for limit, factor in ((0.5 * (f0 + f1), 2), (1.5 * f1, 1)):
        alone = simulate_resolved(s.replace(force_limit=limit), one, [profile.window(start)], duration=duration)
        assert alone.steps[0] == factor * got.steps[0] and alone.peak()[0] < f0, limit


def test_a_case_no_step_resolves_is_dt_too_coarse_never_a_force() -> None:
    s = DEFAULT.replace(contact=dataclasses.replace(DEFAULT.contact, stiffness=1e13))
    profile, start, end = baseline_profile(s, 0.2 * s.robot.quill_full_speed)
    rows = s.row()[None, :]
    assert resolved_force_scales(s, rows, s.dt / 2**SETTINGS.step_halvings)[0] == -math.inf
    got = simulate_resolved(s, rows, [profile.window(start)], duration=end - start + 0.01)
    assert got.status[0] == Status.DT_TOO_COARSE and np.isnan(got.peaks).all()
    plan = plan_insertion(s, baseline=True)
    assert not plan.ok
    assert "did not run" in plan.verdict and "dt" in plan.verdict and "inf" not in plan.verdict, plan.verdict


def test_a_response_that_did_not_run_crosses_nothing() -> None:
    """A step wrench so large that the arm's response diverges: the crossing profile says it
    never enters the bore (before, a NaN deflection surfaced as the user's ``mis.dx``)."""
    r = simulate_response(DEFAULT.robot, DEFAULT.q0, [1e9, 0.0, 0.0], duration=0.05)
    assert not r.ok
    t, z, t_cross = crossing_profile(DEFAULT, r)
    assert t_cross == math.inf and t.shape == z.shape


# -- converged verdicts (issue 24) ---------------------------------------------------------------


@pytest.mark.parametrize("cell", ["no sensor", "sensor"])
def test_the_default_plans_verdicts_hold_at_a_tenth_of_the_step(cell: str) -> None:
    """Every form of the default plan, with and without the README's sensor, re-verified at
    dt/10 gets the same verdict; a motion whose peak came within the converge band of the limit
    was verified at a finer step than the scenario's, and the report says so."""
    from peginsert.planner.verify import verify_motion
    from peginsert.report import plan_report
    from peginsert.sensor import WristSensor

    s = DEFAULT if cell == "no sensor" else DEFAULT.replace(sensor=WristSensor())
    plan = plan_insertion(s)
    fine = s.replace(dt=s.dt / 10)
    near = []
    for form in ("varying", "segments", "baseline"):
        m = getattr(plan, form)
        if m is None:
            continue
        again = verify_motion(fine, m.commanded, m.window_start, m.cycle_time_s, m.program)
        assert again.safe == m.safe, (form, m.peak_force_n, again.peak_force_n)
        close = abs(m.peak_force_n - s.force_limit) <= SETTINGS.converge_band * s.force_limit
        assert (m.verified_dt < s.dt) == close and m.verified_dt >= s.dt / 2**SETTINGS.converge_halvings
        if m.verified_dt < s.dt:
            near.append(m)
    if cell == "no sensor":
        # The default segments plan peaks within 2 % of the limit: verified finer, and said so.
        assert plan.segments is not None and plan.segments in near
        assert f"verified at dt = {plan.segments.verified_dt:g} s" in plan_report(plan)


def test_one_rule_decides_every_verdict_and_its_edges() -> None:
    """The plan's verdict (``judge``), a study's rows (``verify_rows``) and the crossing's
    (``row_verdicts`` over phases) read one rule: against a direct reading of the batch, at
    limits and target depths placed on either side of each case's own peak and final depth
    (a tip deeper than its target is inserted everywhere; before, ``judge`` alone refused it)."""
    from peginsert.planner.verify import judge, row_verdicts, verify_batch, verify_rows

    speeds = [0.02, 0.1, 0.3]
    built = [baseline_profile(DEFAULT, f * DEFAULT.robot.quill_full_speed) for f in speeds]
    batch = verify_batch(DEFAULT, [b[0] for b in built], [b[1] for b in built], [b[2] for b in built], samples=False)
    n = len(built)
    peak = batch.peak(DEFAULT.force_limit_kind)
    moment = batch.peak("sensor_moment")
    final = batch.final_depth
    tol = SETTINGS.depth_tolerance
    assert np.all(batch.status == Status.OK) and np.all(np.isfinite(peak))
    for limit_at in (-1e-9, 1e-9):  # the limit just under and just over each peak
        for depth_at in (-2 * tol, -0.5 * tol, 0.5 * tol, 2 * tol):  # target above / below the tip
            for i in range(n):
                s = DEFAULT.replace(force_limit=float(peak[i]) * (1 + limit_at), moment_limit=float(moment[i]) * 2)
                target = float(final[i]) - depth_at
                expected = peak[i] <= s.force_limit and not final[i] < target - tol
                safe, p, m = judge(s, batch, i, depth=target)
                v = row_verdicts(s, batch, np.full(n, target))
                assert safe == bool(v.inserted[i]) == expected, (limit_at, depth_at, i)
                assert p == peak[i] and m == moment[i]
    # verify_rows on the same parts gives row_verdicts of its own run, field by field, under a
    # limit between the two parts' peaks (one inserted, one over it).
    profile, t0, t1 = built[1]
    rows = np.tile(DEFAULT.row(), (2, 1))
    rows[1, SCENARIO_COLUMNS.index("dy")] = 4e-4
    peaks = verify_rows(DEFAULT, rows, np.zeros(2, dtype=np.uint64), profile, t0, t1).peak_force_n
    s = DEFAULT.replace(force_limit=float(np.sqrt(peaks[0] * peaks[1])))
    got = verify_rows(s, rows, np.zeros(2, dtype=np.uint64), profile, t0, t1)
    own = row_verdicts(
        s,
        simulate_resolved(s, rows, [profile.window(t0)], case_keys=np.zeros(2, np.uint64), duration=t1 - t0 + 0.01),
        np.full(2, s.insertion_depth),
    )
    for name in ("status", "peak_force_n", "peak_moment_nm", "over_limit", "stalled", "inserted"):
        assert np.array_equal(getattr(got, name), getattr(own, name), equal_nan=True), name
    assert got.inserted.tolist() == [True, False] or got.inserted.tolist() == [False, True], peaks
    assert got.inserted[int(np.argmin(peaks))]
    for i in range(2):
        alone = verify_rows(s, rows[i : i + 1], np.zeros(1, dtype=np.uint64), profile, t0, t1)
        assert bool(alone.inserted[0]) == bool(got.inserted[i]) and alone.peak_force_n[0] == got.peak_force_n[i]
