"""The verifying simulation (rust/core/src/contact.rs and insertion/ through
:func:`peginsert.insertion.simulate_insertion`): the quasi-static chamfer forces, no force without
contact, friction against the slip, the force across the chamfer-to-bore edge, batch against
single runs bit for bit (threads, order, SIMD instruction sets), and the statuses.

The exact, pose-level checks of the contact law live in Rust (``contact.rs`` unit tests and
``rust/core/tests/insertion.rs``); these run the closed loop."""

from __future__ import annotations

import math
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from peginsert import _core
from peginsert.contact import ContactModel
from peginsert.errors import ParameterError
from peginsert.geometry import (
    Hole,
    Misalignment,
    Peg,
    bore_entry,
    chamfer_depth,
    crossing_depth,
)
from peginsert.insertion import (
    PEAK_KINDS,
    SCENARIO_COLUMNS,
    InsertionBatch,
    simulate_insertion,
    simulate_insertion_batch,
)
from peginsert.profile import CommandProfile
from peginsert.robot import Scara
from peginsert.scenario import Scenario
from peginsert.status import Status

DEFAULT = Scenario.default()
PEG_CHAMFER = DEFAULT  # 1 mm x 45 deg chamfered peg, sharp hole
HOLE_CHAMFER = DEFAULT.replace(peg=Peg(0.020), hole=Hole(0.02005, 0.001, math.radians(30)))
BOTH_CHAMFERED = DEFAULT.replace(hole=Hole(0.02005, 0.0005, math.radians(45)))
PAIRS = {"peg_chamfer": PEG_CHAMFER, "hole_chamfer": HOLE_CHAMFER, "both_chamfered": BOTH_CHAMFERED}
#: Index of each scenario column.
COL = {name: i for i, name in enumerate(SCENARIO_COLUMNS)}
#: A misalignment along x only, beyond the 25 um clearance.
X_ONLY = Misalignment(-0.0003, 0.0, 0.0)


def guiding_angle(s: Scenario) -> float:
    return s.hole.chamfer_angle if s.hole.chamfered else s.peg.chamfer_angle


def stiff_shoulder(robot: Scara) -> Scara:
    """The robot with a 100x stiffer shoulder servo. At the default pose a lateral force on the
    tool then deflects it along x only (the shoulder carries the y compliance and the x-y
    coupling), so a misalignment along x touches one side of the hole only, with two corners."""
    kp = robot.to_dict()["servo_stiffness"]
    return robot.replace(servo_stiffness=(100 * kp[0], kp[1], kp[2]))


def slow_crossing(s: Scenario, speed: float, below: float = 0.001) -> CommandProfile:
    """From 0.2 mm above the top face at ``speed`` to ``below`` past the crossing depth."""
    return CommandProfile.cruise(-0.0002, crossing_depth(s.peg, s.hole) + below, speed, 2.0)


# -- the chamfer: quasi-static forces -------------------------------------------------------------


@pytest.mark.parametrize("pair", ["peg_chamfer", "hole_chamfer"])
@pytest.mark.parametrize("mu", [0.1, 0.3])
def test_sliding_on_the_chamfer_gives_the_quasi_static_force_ratio(pair: str, mu: float) -> None:
    """A long slow constant-speed run: while the peg slides down the chamfer, the contact force
    on it has lateral part N (sin a - mu cos a) and axial part N (cos a + mu sin a), so
    Fz / F_lateral = (cos a + mu sin a) / (sin a - mu cos a) throughout (docs/method.md, "Contact" and "Planning").

    The friction regularisation speed is set well below the slip speed so that Coulomb friction
    is fully developed (dt made fine enough for the stiffer friction)."""
    s = PAIRS[pair].replace(friction=mu)
    a = guiding_angle(s)
    expected = (math.cos(a) + mu * math.sin(a)) / (math.sin(a) - mu * math.cos(a))
    contact = ContactModel(friction_velocity=1e-4)
    run = simulate_insertion(
        stiff_shoulder(s.robot),
        s.q0,
        s.row(X_ONLY),
        slow_crossing(s, 0.002),
        contact,
        dt=2e-5,
        sample_every=5,
        force_scale=50.0,
    )
    assert run.ok
    f = run.force_hand
    lateral = np.hypot(f[:, 0], f[:, 1])
    z_touch = float(chamfer_depth(s.peg, s.hole, X_ONLY))
    z_cross = crossing_depth(s.peg, s.hole)
    on_chamfer = (run.depth > z_touch + 5e-5) & (run.depth < z_cross - 5e-5) & (lateral > 1.0)
    assert on_chamfer.sum() > 100, "the run must dwell on the chamfer"
    # One side touches: the force is in the x-z plane, pushing the peg back (+x) and up (+z).
    assert np.all(np.abs(f[on_chamfer, 1]) < 0.02 * lateral[on_chamfer])
    assert np.all(f[on_chamfer, 0] > 0) and np.all(f[on_chamfer, 2] > 0)
    ratio = f[on_chamfer, 2] / lateral[on_chamfer]
    np.testing.assert_allclose(ratio, expected, rtol=5e-3)
    # The sliding is sustained: the force grows as the arm is pushed aside.
    assert lateral[on_chamfer][-1] > 1.5 * lateral[on_chamfer][0]
    # In the bore the same arm force presses on the wall and friction is all the axial force.
    in_bore = (run.depth > z_cross + 2e-4) & (run.depth < z_cross + 8e-4) & (lateral > 1.0)
    assert in_bore.sum() > 20
    np.testing.assert_allclose(f[in_bore, 2] / lateral[in_bore], mu, rtol=5e-3)


# -- no force without contact ----------------------------------------------------------------------


def assert_no_contact(run: object) -> None:
    for name in ("force_hand", "moment_hand", "sensor_moment", "penetration"):
        values = getattr(run, name)
        assert values.size > 0 and np.all(values == 0.0), name
    assert np.all(run.peaks == 0.0)  # type: ignore[attr-defined]
    assert math.isnan(run.first_contact)  # type: ignore[attr-defined]


def test_no_force_while_the_peg_stays_above_the_hole() -> None:
    """Full speed down to the stand-off, 0.5 mm above the top face, and stop there."""
    s = DEFAULT
    profile = CommandProfile.move(-s.start_height, -s.standoff, s.robot.quill_full_speed, s.robot.quill_acceleration)
    run = simulate_insertion(
        s.robot, s.q0, s.row(), profile, s.contact, duration=profile.end_time + 0.1, sample_every=1
    )
    assert run.ok
    assert_no_contact(run)
    assert run.final_depth == pytest.approx(-s.standoff, abs=1e-7)
    # Untouched, the arm holds its pose: the peg stays at its misalignment.
    mis = s.misalignment
    np.testing.assert_allclose(
        run.pose_hole, np.broadcast_to([mis.dx, mis.dy, mis.dyaw], run.pose_hole.shape), atol=1e-12
    )


@pytest.mark.parametrize("pair", sorted(PAIRS))
def test_no_force_when_centred_in_the_bore_within_the_clearance(pair: str) -> None:
    """A peg that fits the bore where it is (offset and yaw inside the clearance) goes 10 mm
    deep without touching anything: zero force and penetration at every step."""
    s = PAIRS[pair]
    mis = Misalignment(1.2e-5, -0.8e-5, 5e-4)
    assert bore_entry(s.peg, s.hole, mis)
    profile = CommandProfile.move(-0.002, 0.010, 0.05, 2.0)
    run = simulate_insertion(s.robot, s.q0, s.row(mis), profile, s.contact, sample_every=1)
    assert run.ok
    assert run.depth.max() > 0.0099
    assert_no_contact(run)


# -- friction opposes sliding ----------------------------------------------------------------------


@pytest.mark.parametrize("one_side", [True, False], ids=["one_side", "default_arm"])
def test_bore_friction_opposes_the_motion_in_and_out(one_side: bool) -> None:
    """Pressed against the bore wall by the deflected arm, the peg is pushed 6 mm in and pulled
    back to 3 mm: the axial friction force resists both ways (up while going in, down while
    coming out) and its power is never positive. With one side touching (x misalignment, stiff
    shoulder) the drag is about mu times the lateral force, and never more; with the default
    arm two sides touch and the drag is up to mu times the *sum* of the normal forces."""
    mu = 0.3
    s = DEFAULT.replace(friction=mu)
    robot, row = (stiff_shoulder(s.robot), s.row(X_ONLY)) if one_side else (s.robot, s.row())
    v = 0.005
    t1 = (0.006 + 0.0005) / v
    profile = CommandProfile.from_samples([0.0, t1, t1 + 0.1, t1 + 0.1 + 0.003 / v], [-0.0005, 0.006, 0.006, 0.003])
    run = simulate_insertion(robot, s.q0, row, profile, s.contact, duration=profile.end_time + 0.1, sample_every=1)
    assert run.ok
    fz = run.force_hand[:, 2]
    lateral = np.hypot(run.force_hand[:, 0], run.force_hand[:, 1])
    rate = np.gradient(run.depth, run.t)
    deep = run.depth > crossing_depth(s.peg, s.hole) + 5e-4
    going_in = deep & (rate > 0.8 * v)
    coming_out = deep & (rate < -0.8 * v)
    assert going_in.sum() > 200 and coming_out.sum() > 200
    assert np.all(lateral[going_in | coming_out] > 5.0), "the arm keeps the peg pressed on the wall"
    assert np.all(fz[going_in] > 0), "friction pushes back out while the peg goes in"
    assert np.all(fz[coming_out] < 0), "friction pulls back in while the peg comes out"
    if one_side:
        # Coulomb: the drag is at most mu N and, sliding at 2.5 regularisation speeds, close to it.
        for sel in (going_in, coming_out):
            drag = np.abs(fz[sel]) / lateral[sel]
            assert np.all(drag <= mu * (1 + 1e-9))
            assert np.all(drag > 0.85 * mu)
    # Force on the peg along the depth axis is -Fz; its power against the depth rate.
    moving = deep & (np.abs(rate) > 0.5 * v)
    assert np.all(-fz[moving] * rate[moving] < 0)


# -- the chamfer-to-bore edge ----------------------------------------------------------------------


@pytest.mark.parametrize("pair", sorted(PAIRS))
def test_crossing_the_edge_gives_no_force_spike(pair: str) -> None:
    """A slow crossing, every step recorded: the penetration changes smoothly through the edge
    (no face switched by depth), the force after the edge does not exceed the force on the
    chamfer by more than the wall rattle, and no step of |F| is a large part of the force scale.
    (The edges are fillets of ``EDGE_BLEND``, so the direction turns continuously too; the Rust
    tests sweep poses through the edge and check that the force's steps shrink with the sweep's.)"""
    s = PAIRS[pair]
    run = simulate_insertion(s.robot, s.q0, s.row(), slow_crossing(s, 0.001, below=0.0005), s.contact, sample_every=1)
    assert run.ok
    z_cross = crossing_depth(s.peg, s.hole)
    force = np.linalg.norm(run.force_hand, axis=1)
    pen = run.penetration
    assert run.depth.max() > z_cross + 3e-4
    before = run.depth < z_cross
    after = run.depth > z_cross + 5e-6
    scale = force[before].max()
    assert scale > 30.0
    # In the bore the peg rattles between the walls as the arm's stored deflection throws it
    # across the clearance: that may exceed the chamfer force a little, never by a spike.
    assert force[after].max() <= 1.25 * scale
    # At the edge the penetration (micrometres) changes by a small fraction of itself per
    # 0.1 ms step, and |F| by a fraction of the force scale.
    edge = np.abs(run.depth[1:] - z_cross) < 2e-5
    assert edge.sum() > 5
    assert np.abs(np.diff(pen))[edge].max() < 0.1 * pen.max()
    assert np.abs(np.diff(force))[edge].max() < 0.3 * scale


# -- batch against single runs ---------------------------------------------------------------------


def batch_inputs() -> tuple[np.ndarray, list[CommandProfile], np.ndarray]:
    """11 cases (not a multiple of the 8 SIMD lanes): misalignments (one not captured), part
    pairs, frictions, servo-gain scales (one too stiff for dt: DT_TOO_COARSE, NaN), and three
    profiles with the same phases."""
    rng = np.random.default_rng(7)
    rows = []
    for i in range(11):
        s = list(PAIRS.values())[i % 3]
        mis = Misalignment(rng.uniform(-4e-4, 4e-4), rng.uniform(-4e-4, 4e-4), rng.uniform(-3e-3, 3e-3))
        row = s.row(mis).copy()
        row[COL["friction"]] = rng.uniform(0.05, 0.3)
        row[COL["servo_stiffness_scale"]] = rng.uniform(0.7, 1.3)
        row[COL["servo_damping_scale"]] = rng.uniform(0.7, 1.3)
        rows.append(row)
    rows[4][0] = -0.0015  # not captured: the tip lands on the top face
    rows[6][COL["servo_stiffness_scale"]] = 1e4  # a servo far too stiff for dt
    profiles = []
    for v in (0.01, 0.03, 0.08):
        move = CommandProfile.cruise(-0.001, 0.004, v, 10.0)
        ends = (move.time_to_reach(0.0), move.time_to_reach(0.001))
        profiles.append(CommandProfile(move.knots, ("above", "chamfer", "bore"), ends))
    ids = np.array([i % 3 for i in range(11)])
    ids[2] = 0
    return np.array(rows), profiles, ids


FIELDS = (
    "t",
    "force_hand",
    "moment_hand",
    "sensor_moment",
    "pose_hole",
    "depth",
    "depth_cmd",
    "penetration",
    "peaks",
    "final_depth",
    "first_contact",
    "detect_time",
    "status",
)
RUN: dict[str, float] = {"duration": 0.25, "dt": 1e-4, "force_scale": 100.0}


def same(a: object, b: object) -> bool:
    a_, b_ = np.asarray(a), np.asarray(b)
    return (
        a_.shape == b_.shape and a_.dtype == b_.dtype and bool(np.array_equal(a_, b_, equal_nan=a_.dtype.kind == "f"))
    )


@pytest.fixture(scope="module")
def singles() -> list[object]:
    rows, profiles, ids = batch_inputs()
    s = DEFAULT
    return [
        simulate_insertion(s.robot, s.q0, rows[i], profiles[ids[i]], s.contact, sample_every=5, **RUN)
        for i in range(len(rows))
    ]


def test_the_batch_inputs_cover_contact_nan_and_every_status_path(singles: list[object]) -> None:
    status = [r.status for r in singles]  # type: ignore[attr-defined]
    assert status.count(Status.DT_TOO_COARSE) == 1 and status.count(Status.OK) == 10
    touched = [np.isfinite(r.first_contact) for r in singles]  # type: ignore[attr-defined]
    assert sum(touched) >= 8
    assert any(np.isnan(r.peaks).any() for r in singles)  # type: ignore[attr-defined]


@pytest.mark.parametrize("threads", [1, 2])
@pytest.mark.parametrize("order", ["given", "permuted"])
def test_batch_equals_single_runs_bit_for_bit(singles: list[object], threads: int, order: str) -> None:
    rows, profiles, ids = batch_inputs()
    perm = np.arange(len(rows)) if order == "given" else np.random.default_rng(3).permutation(len(rows))
    s = DEFAULT
    batch = simulate_insertion_batch(
        s.robot, s.q0, rows[perm], profiles, s.contact, command_ids=ids[perm], sample_every=5, threads=threads, **RUN
    )
    assert len(batch) == len(rows)
    for j, i in enumerate(perm):
        one, alone = batch[j], singles[i]
        for name in FIELDS:
            assert same(getattr(one, name), getattr(alone, name)), (name, i)


def test_batch_without_samples_has_the_same_summaries(singles: list[object]) -> None:
    rows, profiles, ids = batch_inputs()
    s = DEFAULT
    batch = simulate_insertion_batch(
        s.robot, s.q0, rows, profiles, s.contact, command_ids=ids, sample_every=None, threads=2, **RUN
    )
    assert batch.t.size == 0 and batch.force_hand.shape[1] == 0
    for i, alone in enumerate(singles):
        for name in ("peaks", "final_depth", "first_contact", "status"):
            assert same(getattr(batch[i], name), getattr(alone, name)), (name, i)


SIMD_SCRIPT = textwrap.dedent(
    """
    import sys
    import numpy as np
    sys.path.insert(0, sys.argv[1])
    from peginsert import _core
    from peginsert.scenario import Scenario
    from peginsert.insertion import simulate_insertion_batch
    from test_contact import batch_inputs, RUN
    rows, profiles, ids = batch_inputs()
    s = Scenario.default()
    b = simulate_insertion_batch(s.robot, s.q0, rows, profiles, s.contact, command_ids=ids, sample_every=3, threads=1, **RUN)
    out = {name: getattr(b, name) for name in b.__dataclass_fields__ if name != "phase_names"}
    np.savez(sys.argv[2], isa=np.array(_core.simd_isa()), **out)
    """
)


def run_with_simd(tmp_path: Path, isa: str | None) -> dict[str, np.ndarray]:
    script = tmp_path / "simd_insertion.py"
    script.write_text(SIMD_SCRIPT)
    output = tmp_path / f"insertion-{isa}.npz"
    env = {k: v for k, v in os.environ.items() if k != "PEGINSERT_SIMD"}
    if isa is not None:
        env["PEGINSERT_SIMD"] = isa
    here = str(Path(__file__).parent)
    subprocess.run([sys.executable, str(script), here, str(output)], env=env, check=True, timeout=300)
    with np.load(output) as data:
        return {k: data[k] for k in data.files}


def test_portable_and_default_simd_give_identical_bytes(tmp_path: Path) -> None:
    default = run_with_simd(tmp_path, None)
    portable = run_with_simd(tmp_path, "portable")
    assert str(portable["isa"]) == "portable"
    assert str(default["isa"]) in ("portable", "avx2", "avx512")
    assert set(default) == set(portable)
    assert (default["status"] == Status.DT_TOO_COARSE).sum() == 1
    for key in sorted(set(default) - {"isa"}):
        assert default[key].dtype == portable[key].dtype, key
        assert default[key].tobytes() == portable[key].tobytes(), key


def test_every_simd_instruction_set_in_process_gives_the_same_bits() -> None:
    rows, profiles, ids = batch_inputs()
    s = DEFAULT
    before = _core.simd_isa()
    runs: dict[str, InsertionBatch] = {}
    try:
        for isa in ("portable", "avx2", "avx512"):
            chosen = _core.select_simd_isa(isa)
            runs[chosen] = simulate_insertion_batch(
                s.robot, s.q0, rows, profiles, s.contact, command_ids=ids, sample_every=7, threads=1, **RUN
            )
    finally:
        _core.select_simd_isa(before)
    assert "portable" in runs
    first = runs["portable"]
    for isa, b in runs.items():
        for name in FIELDS:
            assert getattr(first, name).tobytes() == getattr(b, name).tobytes(), (isa, name)


# -- statuses --------------------------------------------------------------------------------------


def test_a_step_too_coarse_for_the_contact_stiffness_is_reported_not_run() -> None:
    """At dt = 2e-4 s the quill on four 1e7 N/m contacts is not resolved (|lambda| dt > 0.5): the
    case is not run, every sample and summary is NaN. Four times softer contacts, or half the
    step, and it runs."""
    s = DEFAULT
    profile = slow_crossing(s, 0.02)
    coarse = simulate_insertion(s.robot, s.q0, s.row(), profile, s.contact, dt=2e-4, sample_every=5)
    assert coarse.status is Status.DT_TOO_COARSE and not coarse.ok
    for name in (
        "force_hand",
        "moment_hand",
        "sensor_moment",
        "pose_hole",
        "depth",
        "depth_cmd",
        "penetration",
        "peaks",
    ):
        values = getattr(coarse, name)
        assert values.size > 0 and np.all(np.isnan(values)), name
    assert math.isnan(coarse.final_depth) and math.isnan(coarse.first_contact)
    assert math.isnan(coarse.peak())
    soft = s.replace(contact=ContactModel(stiffness=s.contact.stiffness / 4))
    assert soft.row()[SCENARIO_COLUMNS.index("contact_stiffness")] == s.contact.stiffness / 4
    assert (
        simulate_insertion(s.robot, s.q0, soft.row(), profile, soft.contact, dt=2e-4, sample_every=5).status
        is Status.OK
    )
    assert simulate_insertion(s.robot, s.q0, s.row(), profile, s.contact, dt=1e-4, sample_every=5).status is Status.OK


def test_peaks_are_nan_for_phases_never_reached() -> None:
    s = DEFAULT
    move = slow_crossing(s, 0.02)
    t_touch = move.time_to_reach(0.0)
    profile = CommandProfile(move.knots, ("above", "chamfer", "later", "never"), (t_touch, 10.0, 20.0))
    run = simulate_insertion(s.robot, s.q0, s.row(), profile, s.contact, sample_every=None)
    assert run.ok and run.t.size == 0
    assert run.peaks.shape == (4, len(PEAK_KINDS))
    assert np.all(run.peaks[0] == 0.0), "no contact above the hole"
    assert np.all(np.isfinite(run.peaks[1])) and run.peak("resultant", "chamfer") > 10.0
    assert np.all(np.isnan(run.peaks[2:]))
    by_phase = run.peaks_by_phase("axial")
    assert math.isnan(by_phase["later"]) and math.isnan(by_phase["never"])
    assert run.peak("resultant") == run.peak("resultant", "chamfer")
    with pytest.raises(ParameterError, match="kind"):
        run.peak("torque")
