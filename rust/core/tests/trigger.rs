//! The wrist sensor and the touch-triggered command in the closed loop: a slow guarded approach
//! onto the hole's flat top face (the peg far off the hole, so that its tip lands on the face).
//! The detection is at the first sample whose recorded force exceeds the threshold, the
//! reaction exactly `latency` later (with a controller cycle, at its first tick after that); the stop overshoots by no more than the guard speed times
//! the sample period plus the latency, plus the braking distance; a case's result does not
//! depend on the cases beside it.

mod common;

use std::collections::HashMap;

use common::adept;
use peginsert_core::sensor::cycle_phase;
use peginsert_core::{
    Command, ContactLaw, FieldValues, Finish, InsertionOutputs, InsertionSetup, Integrator,
    LaneEnd, Measure, N_COLUMNS, Profile, Reaction, Scara, TimeGrid, WristSensor,
    simulate_insertion_batch,
};

const DT: f64 = 1e-4;
const A: f64 = 10.0;
const Q0: [f64; 3] = [
    0.0,
    std::f64::consts::FRAC_PI_2,
    -std::f64::consts::FRAC_PI_2,
];
const LAW: ContactLaw = ContactLaw {
    stiffness: 1.0e7,
    damping: 1500.0,
    friction_velocity: 2e-3,
};

fn sensor(noise: f64) -> WristSensor {
    WristSensor {
        sample_period: 1e-3,
        noise_n: noise,
        threshold_n: 5.0,
        measure: Measure::Resultant,
        latency: 2e-3,
        signal_cycle: 0.0,
    }
}

/// A 20 mm peg 2 mm off a 20.05 mm hole (not captured: it lands on the top face), `dz` the
/// face's height above the command's zero.
fn row(dz: f64) -> [f64; N_COLUMNS] {
    let deg = std::f64::consts::PI / 180.0;
    [
        0.002,
        0.0,
        0.0,
        dz,
        0.02,
        0.001,
        45.0 * deg,
        0.02005,
        0.0,
        45.0 * deg,
        0.1,
        1.0,
        1.0,
        LAW.stiffness,
        LAW.damping,
    ]
}

/// The guard: from -0.3 mm at `v` (m/s) for 0.5 s.
fn guard(v: f64) -> Profile {
    Profile::try_new(
        "guard",
        vec![[0.0, -3e-4, v, 0.0]],
        vec![0.49, 0.495, 0.5, 0.6],
    )
    .unwrap()
}

/// The [`guard`]; on a touch, brake at `A` to rest, hold, and the finish goes nowhere deeper
/// (target 0).
fn command(v: f64) -> Command {
    let profile = guard(v);
    let stop = v / A;
    let crossing = Profile::try_new(
        "stop",
        vec![[0.0, 0.0, v, -A], [stop, 0.5 * v * stop, 0.0, 0.0]],
        vec![],
    )
    .unwrap();
    let reaction = Reaction {
        arm_from: 0.0,
        arm_until: 0.49,
        crossing,
        finish: Finish {
            start: 0.05,
            speed: 0.01,
            acceleration: A,
            target: -1.0,
        },
    };
    Command::triggered("c", profile, reaction, 2e-3).unwrap()
}

struct Run {
    ns: usize,
    force: Vec<f64>,
    depth: Vec<f64>,
    depth_cmd: Vec<f64>,
    detect: Vec<f64>,
    first_contact: Vec<f64>,
    peaks: Vec<f64>,
    status: Vec<u8>,
}

/// The batch's setup: the robot at `Q0`, the contact law [`LAW`], the fixed step.
fn setup<'a>(
    robot: &'a Scara,
    grid: TimeGrid,
    commands: &'a [Command],
    s: WristSensor,
    reacted_end: LaneEnd,
) -> InsertionSetup<'a> {
    InsertionSetup {
        robot,
        q0: Q0,
        friction_velocity: LAW.friction_velocity,
        sensor_height: 0.1,
        force_scale: 100.0,
        grid,
        commands,
        sensor: Some(s),
        abort: None,
        reacted_end,
        integrator: Integrator::Fixed,
    }
}

fn run(
    rows: &[[f64; N_COLUMNS]],
    ids: &[usize],
    keys: &[u64],
    commands: &[Command],
    s: WristSensor,
) -> Run {
    run_until(rows, ids, keys, commands, s, 0.2, LaneEnd::Grid)
}

fn run_until(
    rows: &[[f64; N_COLUMNS]],
    ids: &[usize],
    keys: &[u64],
    commands: &[Command],
    s: WristSensor,
    duration: f64,
    reacted_end: LaneEnd,
) -> Run {
    let robot = adept();
    let grid = TimeGrid::try_new(DT, duration, 1).unwrap();
    let (n, ns) = (rows.len(), grid.n_samples());
    let setup = setup(&robot, grid, commands, s, reacted_end);
    let mut out = InsertionOutputs::try_new(n, ns, commands[0].n_phases()).unwrap();
    simulate_insertion_batch(&setup, rows, ids, keys, out.buffers()).unwrap();
    let mut fields: HashMap<&str, FieldValues> =
        out.into_fields().map(|(f, _, v)| (f.name, v)).collect();
    let mut f64s = |name: &str| match fields.remove(name) {
        Some(FieldValues::F64(v)) => v,
        other => panic!("{name}: {other:?}"),
    };
    let (force, depth, depth_cmd) = (f64s("force_hand"), f64s("depth"), f64s("depth_cmd"));
    let (detect, first_contact, peaks) =
        (f64s("detect_time"), f64s("first_contact"), f64s("peaks"));
    let Some(FieldValues::U8(status)) = fields.remove("status") else {
        unreachable!("status is u8")
    };
    Run {
        ns,
        force,
        depth,
        depth_cmd,
        detect,
        first_contact,
        peaks,
        status,
    }
}

fn resultant(r: &Run, i: usize, s: usize) -> f64 {
    let b = (i * r.ns + s) * 3;
    (r.force[b].powi(2) + r.force[b + 1].powi(2) + r.force[b + 2].powi(2)).sqrt()
}

/// A case stopped `hold` after its crossing ends (where its finish starts, `Finish::start` after
/// the reaction) is the same case on a grid that ends at the first step at or after that: its
/// peaks, detection and every sample, NaN after; the cases of one batch each at their own end.
#[test]
fn a_case_that_reacted_stops_at_its_own_end_as_if_its_grid_ended_there() {
    let s = sensor(0.0);
    let c = command(0.005);
    let rows = [row(0.0), row(4e-5), row(-6e-5)];
    let hold = 0.01;
    let ended = run_until(
        &rows,
        &[0; 3],
        &[0; 3],
        std::slice::from_ref(&c),
        s,
        0.3,
        LaneEnd::AfterCrossing(hold),
    );
    let start = c.reaction().unwrap().finish.start;
    for i in 0..rows.len() {
        let end = s.reaction_time(ended.detect[i], 0) + start + hold;
        let k = (end / DT - 1e-9).ceil() as usize;
        let alone = run_until(
            &rows[i..=i],
            &[0],
            &[0],
            std::slice::from_ref(&c),
            s,
            k as f64 * DT,
            LaneEnd::Grid,
        );
        assert_eq!(alone.ns, k + 1);
        assert_eq!(ended.status[i], alone.status[0]);
        assert_eq!(ended.detect[i].to_bits(), alone.detect[0].to_bits());
        let p = alone.peaks.len();
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&ended.peaks[i * p..(i + 1) * p]), bits(&alone.peaks));
        let row = &ended.depth[i * ended.ns..(i + 1) * ended.ns];
        assert_eq!(bits(&row[..=k]), bits(&alone.depth));
        assert!(row[k + 1..].iter().all(|d| d.is_nan()), "case {i}");
    }
}

#[test]
fn a_negative_time_after_the_reaction_is_refused_naming_the_field() {
    let robot = adept();
    let c = command(0.005);
    let grid = TimeGrid::try_new(DT, 0.1, 1).unwrap();
    for (end, field) in [
        (LaneEnd::AfterFinish(-1e-3), "reacted_end.after_finish"),
        (
            LaneEnd::AfterCrossing(f64::NAN),
            "reacted_end.after_crossing",
        ),
    ] {
        let setup = setup(&robot, grid, std::slice::from_ref(&c), sensor(0.0), end);
        let mut out = InsertionOutputs::try_new(1, grid.n_samples(), c.n_phases()).unwrap();
        let err =
            simulate_insertion_batch(&setup, &[row(0.0)], &[0], &[0], out.buffers()).unwrap_err();
        assert!(err.to_string().contains(field), "{err}");
    }
}

#[test]
fn detection_is_the_first_sample_over_the_threshold_and_the_reaction_comes_latency_later() {
    for (v, dz) in [(0.002, 0.0), (0.005, 4e-5), (0.01, -6e-5)] {
        let r = run(&[row(dz)], &[0], &[0], &[command(v)], sensor(0.0));
        assert_eq!(r.status[0], 0);
        // Every step is sampled: the sensor samples are every 10th, at 1 ms multiples.
        let first_over = (0..r.ns)
            .step_by(10)
            .find(|&s| resultant(&r, 0, s) > 5.0)
            .expect("the force crosses the threshold");
        let t_detect = first_over as f64 * DT;
        assert_eq!(r.detect[0], t_detect, "v = {v}");
        // The touch: the face at -dz is reached at (-dz + 0.3 mm) / v; the detection follows it
        // within one sample period.
        let t_face = (3e-4 - dz) / v;
        assert!(
            r.first_contact[0] >= t_face - DT && r.detect[0] - r.first_contact[0] <= 1e-3 + 1e-12
        );
        // The command follows the guard until the reaction, and brakes from it on.
        let react = first_over + 20; // latency 2 ms = 20 steps
        for s in 0..=react {
            let guard = -3e-4 + v * s as f64 * DT;
            assert!((r.depth_cmd[s] - guard).abs() < 1e-15, "step {s}");
        }
        let z_r = -3e-4 + v * react as f64 * DT;
        let after = react + 1; // braking lasts v / A >= 2 steps
        let tau = DT;
        let braking = z_r + v * tau - 0.5 * A * tau * tau;
        assert!(
            (r.depth_cmd[after] - braking).abs() < 1e-15,
            "v = {v}: {} against {braking}",
            r.depth_cmd[after]
        );
    }
}

#[test]
fn the_stop_overshoots_by_at_most_speed_times_sample_period_plus_latency_plus_braking() {
    let s = sensor(0.0);
    for v in [0.002, 0.005, 0.01, 0.02] {
        let r = run(&[row(0.0)], &[0], &[0], &[command(v)], s);
        // The contact starts where the tip first reaches the face (depth 0 for dz = 0).
        let deepest_cmd = r
            .depth_cmd
            .iter()
            .copied()
            .fold(f64::NEG_INFINITY, f64::max);
        let deepest_tip = r.depth.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let bound = v * (s.sample_period + s.latency) + v * v / (2.0 * A);
        assert!(
            deepest_cmd <= bound + 1e-12,
            "v = {v}: command {deepest_cmd} > {bound}"
        );
        assert!(deepest_tip <= deepest_cmd && deepest_tip > 0.0);
        // And the force it takes stays under the series-stiffness bound plus the threshold.
        let k_s = 1.0 / (1.0 / 2.0e6 + 1.0 / (4.0 * LAW.stiffness));
        let peak = r.peaks.iter().copied().fold(0.0, f64::max);
        assert!(peak <= k_s * bound + 5.0 + 1e-9, "v = {v}: {peak} N");
    }
}

#[test]
fn noise_comes_from_the_case_key_alone() {
    let noisy = sensor(0.9);
    let commands = [command(0.005), command(0.01)];
    let rows: Vec<[f64; N_COLUMNS]> = (0..11).map(|i| row(1e-5 * i as f64)).collect();
    let ids: Vec<usize> = (0..11).map(|i| i % 2).collect();
    let keys: Vec<u64> = (0..11).map(|i| 1000 + i as u64).collect();
    let batch = run(&rows, &ids, &keys, &commands, noisy);
    for i in [0, 3, 7, 10] {
        let alone = run(&rows[i..=i], &ids[i..=i], &keys[i..=i], &commands, noisy);
        assert_eq!(alone.detect[0].to_bits(), batch.detect[i].to_bits());
        let per = batch.ns;
        for s in 0..per {
            assert_eq!(alone.depth[s].to_bits(), batch.depth[i * per + s].to_bits());
        }
    }
    // Other keys, other noise: some detection moves (noise near the threshold can cross it a
    // sample earlier or later), while the same key repeats it exactly.
    let other: Vec<u64> = keys.iter().map(|k| k + 77).collect();
    let shifted = run(&rows, &ids, &other, &commands, noisy);
    assert_eq!(
        run(&rows, &ids, &keys, &commands, noisy).detect,
        batch.detect
    );
    assert!(
        shifted
            .detect
            .iter()
            .zip(&batch.detect)
            .all(|(a, b)| (a - b).abs() <= 1e-3 + 1e-12)
    );
    // ... and the key is what decides it: on slow guards (a force rising about 2 N a sample,
    // against 0.9 N of noise) some detection moves with the keys, and moves from the noiseless
    // one; without noise none depends on them.
    let moved = |a: &[f64], b: &[f64]| {
        a.iter()
            .zip(b)
            .filter(|(x, y)| x.to_bits() != y.to_bits())
            .count()
    };
    let slow = [command(0.001), command(0.002)];
    let at =
        |keys: &[u64], s: WristSensor| run_until(&rows, &ids, keys, &slow, s, 0.45, LaneEnd::Grid);
    let (l1, l2) = (at(&keys, noisy), at(&other, noisy));
    assert!(l1.detect.iter().all(|d| d.is_finite()));
    assert!(moved(&l1.detect, &l2.detect) > 0);
    let (q1, q2) = (at(&keys, sensor(0.0)), at(&other, sensor(0.0)));
    assert_eq!(moved(&q1.detect, &q2.detect), 0);
    assert!(moved(&q1.detect, &l1.detect) > 0);
}

/// A V+ cell: the guard of [`command`], armed for the longest delay `latency + cycle`; on a touch
/// the robot brakes to rest at `A` (`REACTI`), holds `HOLD` seconds, then restarts from rest at `A`.
const CYCLE: f64 = 0.016;
const HOLD: f64 = 0.005;

fn vplus_command(v: f64) -> Command {
    let profile = guard(v);
    let stop = v / A;
    let rest = 0.5 * v * stop;
    let crossing = Profile::try_new(
        "stop, then from rest",
        vec![
            [0.0, 0.0, v, -A],
            [stop, rest, 0.0, 0.0],
            [stop + HOLD, rest, 0.0, A],
        ],
        vec![],
    )
    .unwrap();
    let reaction = Reaction {
        arm_from: 0.0,
        arm_until: 0.45,
        crossing,
        finish: Finish {
            start: stop + HOLD + 0.01,
            speed: 0.01,
            acceleration: A,
            target: -1.0,
        },
    };
    Command::triggered("c", profile, reaction, 2e-3 + CYCLE).unwrap()
}

#[test]
fn under_a_signal_cycle_the_reaction_is_the_first_tick_after_the_signal_and_the_robot_stops() {
    let s = WristSensor {
        signal_cycle: CYCLE,
        ..sensor(0.0)
    };
    let v = 0.005;
    let keys: Vec<u64> = (0..12).map(|k| 31 * k + 7).collect();
    let rows = vec![row(0.0); keys.len()];
    let ids = vec![0; keys.len()];
    let r = run(&rows, &ids, &keys, &[vplus_command(v)], s);
    let mut delays = Vec::new();
    for (i, &key) in keys.iter().enumerate() {
        assert_eq!(r.status[i], 0);
        let t_detect = r.detect[i];
        // The ticks of this case's controller: phase + k CYCLE, the phase its key's.
        let phase = CYCLE * cycle_phase(key);
        let t_signal = t_detect + s.latency;
        let k = ((t_signal - phase) / CYCLE).ceil();
        let mut t_r = phase + k * CYCLE;
        if t_r < t_signal {
            t_r += CYCLE;
        }
        assert!(t_r >= t_signal && t_r < t_signal + CYCLE);
        delays.push(t_r - t_detect);
        let z_r = -3e-4 + v * t_r;
        let stop = v / A;
        let rest = z_r + 0.5 * v * stop;
        let per = r.ns;
        for step in 0..per {
            let t = step as f64 * DT;
            let cmd = r.depth_cmd[i * per + step];
            let tau = t - t_r;
            let expected = if tau <= 0.0 {
                -3e-4 + v * t // the guard, until the tick
            } else if tau <= stop {
                z_r + v * tau - 0.5 * A * tau * tau // REACTI: braking to rest
            } else if tau <= stop + HOLD {
                rest // at rest
            } else if tau <= stop + HOLD + 0.01 {
                let u = tau - stop - HOLD;
                rest + 0.5 * A * u * u // the next move, from rest
            } else {
                continue;
            };
            assert!(
                (cmd - expected).abs() < 1e-12,
                "key {key}, t = {t}: {cmd} against {expected}"
            );
        }
    }
    // Several phases: the delays after the detecting sample spread over the cycle.
    let (lo, hi) = delays
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(a, b), &d| (a.min(d), b.max(d)));
    assert!(
        lo >= s.latency && hi < s.latency + CYCLE && hi - lo > 0.5 * CYCLE,
        "{delays:?}"
    );
}
