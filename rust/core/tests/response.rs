//! The batched step-wrench response (eqs 8-10, RK4): energy conservation, fourth-order
//! convergence, batch independence, statuses, sampling and argument checks.

mod common;

use common::{POSE, Rng, WRENCH, adept, adept_params, dot, grid, mat_vec, simulate};
use peginsert_core::modes::{ExtraImpedance, MAX_RATE_DT};
use peginsert_core::{
    Error, ResponseBuffers, Scara, Status, WrenchFrame, batch, simulate_response_batch,
};

fn undamped() -> Scara {
    let mut p = adept_params();
    p.servo_damping = [0.0; 3];
    Scara::try_new(p).unwrap()
}

/// Energy of the undamped arm under a constant base-frame wrench (potential `-F . p`), and the
/// range of the servo's potential energy over the run.
fn energy_drift(robot: &Scara, q0: [f64; 3], wrench: [f64; 3], dt: f64) -> f64 {
    let g = grid(dt, 0.5, 1);
    let run = simulate(robot, &[q0], &[wrench], WrenchFrame::Base, &g);
    assert_eq!(run.status[0], Status::Ok as u8);
    let kp = robot.params().servo_stiffness;
    let p0 = robot.tool_pose_base(q0);
    let (mut e0, mut drift, mut v_min, mut v_max) = (0.0, 0.0f64, f64::INFINITY, f64::NEG_INFINITY);
    for s in 0..run.samples {
        let (q, w) = (run.at(&run.q, 0, s), run.at(&run.qd, 0, s));
        let p = robot.tool_pose_base(q);
        let servo: f64 = (0..3).map(|j| 0.5 * kp[j] * (q[j] - q0[j]).powi(2)).sum();
        let work = dot(wrench, [p[0] - p0[0], p[1] - p0[1], p[2] - p0[2]]);
        let e = 0.5 * dot(w, mat_vec(&robot.mass_matrix(q), w)) + servo - work;
        if s == 0 {
            e0 = e;
        }
        drift = drift.max((e - e0).abs());
        v_min = v_min.min(servo);
        v_max = v_max.max(servo);
    }
    assert!(v_max - v_min > 0.0);
    drift / (v_max - v_min)
}

#[test]
fn energy_is_conserved_to_rk4_accuracy() {
    let robot = undamped();
    for (q0, wrench) in [(POSE, WRENCH), ([-1.0, -2.0, 2.5], [-60.0, 10.0, -4.0])] {
        let rate = robot.fastest_rate(q0, &ExtraImpedance::default());
        let coarse = energy_drift(&robot, q0, wrench, 0.15 / rate);
        let fine = energy_drift(&robot, q0, wrench, 0.075 / rate);
        assert!(coarse < 1e-4, "{coarse}");
        let order = (coarse / fine).log2();
        assert!(
            (3.5..5.5).contains(&order),
            "drift {coarse} -> {fine}: order {order}"
        );
    }
}

fn max_rel_error(a: &[f64], b: &[f64]) -> f64 {
    let scale = b.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    a.iter()
        .zip(b)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()))
        / scale
}

#[test]
fn rk4_converges_with_order_four() {
    let robot = adept();
    for frame in [WrenchFrame::Hand, WrenchFrame::Base] {
        let dt = 2e-3;
        let reference = simulate(&robot, &[POSE], &[WRENCH], frame, &grid(dt / 16.0, 0.2, 16));
        let errors: Vec<f64> = [1usize, 2]
            .iter()
            .map(|&k| {
                let run = simulate(
                    &robot,
                    &[POSE],
                    &[WRENCH],
                    frame,
                    &grid(dt / k as f64, 0.2, k),
                );
                assert_eq!(run.samples, reference.samples);
                max_rel_error(&run.q, &reference.q).max(max_rel_error(&run.qd, &reference.qd))
            })
            .collect();
        let order = (errors[0] / errors[1]).log2();
        assert!(
            (3.5..4.5).contains(&order),
            "{frame:?}: {errors:?}, order {order}"
        );
    }
}

#[test]
fn zero_wrench_stays_exactly_at_rest() {
    let robot = adept();
    let run = simulate(
        &robot,
        &[POSE],
        &[[0.0; 3]],
        WrenchFrame::Hand,
        &grid(1e-4, 0.02, 1),
    );
    for s in 0..run.samples {
        assert_eq!(run.at(&run.q, 0, s), POSE);
        assert_eq!(run.at(&run.qd, 0, s), [0.0; 3]);
        assert_eq!(run.at(&run.deflection, 0, s), [0.0; 3]);
    }
}

fn random_cases(n: usize, seed: u64) -> (Vec<[f64; 3]>, Vec<[f64; 3]>) {
    let mut rng = Rng::new(seed);
    let mut q0s: Vec<[f64; 3]> = (0..n)
        .map(|_| rng.vec3([-2.0, -2.4, -4.0], [2.0, 2.4, 4.0]))
        .collect();
    let mut wrenches: Vec<[f64; 3]> = (0..n)
        .map(|_| rng.vec3([-60.0, -60.0, -6.0], [60.0, 60.0, 6.0]))
        .collect();
    if n > 3 {
        // A case that meets the wrist's +277 deg limit part-way.
        q0s[2] = [0.0, 1.5, 4.5];
        wrenches[2] = [0.0, 0.0, 200.0];
    }
    (q0s, wrenches)
}

#[test]
fn batch_of_n_equals_n_batches_of_one_bit_for_bit() {
    let robot = adept();
    let g = grid(1e-4, 0.03, 3);
    for n in [1usize, 7, 8, 9, 13, 17] {
        let (q0s, wrenches) = random_cases(n, n as u64);
        for frame in [WrenchFrame::Hand, WrenchFrame::Base] {
            for threads in [Some(1), Some(2), None] {
                let all = batch::install(threads, || simulate(&robot, &q0s, &wrenches, frame, &g))
                    .unwrap();
                if n > 3 {
                    assert_eq!(all.status[2], Status::JointLimit as u8);
                }
                for i in 0..n {
                    let one = simulate(&robot, &q0s[i..=i], &wrenches[i..=i], frame, &g);
                    assert_eq!(one.status[0], all.status[i], "n = {n}, case {i}");
                    assert_eq!(
                        one.case_bits(0),
                        all.case_bits(i),
                        "n = {n}, case {i}, {frame:?}, {threads:?}"
                    );
                }
            }
        }
    }
}

#[test]
fn dt_too_coarse_runs_nothing() {
    let robot = adept();
    let dt = 0.01;
    assert!(robot.fastest_rate(POSE, &ExtraImpedance::default()) * dt > MAX_RATE_DT);
    let run = simulate(
        &robot,
        &[POSE],
        &[WRENCH],
        WrenchFrame::Hand,
        &grid(dt, 0.2, 1),
    );
    assert_eq!(run.status[0], Status::DtTooCoarse as u8);
    for a in [&run.q, &run.qd, &run.deflection, &run.rate] {
        assert!(a.iter().all(|x| x.is_nan()));
    }
}

/// Runs one case to a failure part-way; checks the samples are finite up to some k and NaN
/// from it on, and that the valid part equals a run stopped just before. Returns (status, k).
fn failure_part_way(robot: &Scara, q0: [f64; 3], wrench: [f64; 3]) -> (u8, usize) {
    let dt = 1e-4;
    let run = simulate(
        robot,
        &[q0],
        &[wrench],
        WrenchFrame::Hand,
        &grid(dt, 0.3, 1),
    );
    let k = (0..run.samples)
        .find(|&s| run.at(&run.q, 0, s)[0].is_nan())
        .expect("a failure");
    assert!(k > 1);
    for a in [&run.q, &run.qd, &run.deflection, &run.rate] {
        assert!(a[..3 * k].iter().all(|x| x.is_finite()));
        assert!(a[3 * k..].iter().all(|x| x.is_nan()));
    }
    let before = simulate(
        robot,
        &[q0],
        &[wrench],
        WrenchFrame::Hand,
        &grid(dt, (k - 1) as f64 * dt, 1),
    );
    assert_eq!(before.status[0], Status::Ok as u8);
    assert_eq!(before.samples, k);
    for (a, b) in [
        (&run.q, &before.q),
        (&run.qd, &before.qd),
        (&run.deflection, &before.deflection),
    ] {
        assert!(
            a[..3 * k]
                .iter()
                .zip(b.iter())
                .all(|(x, y)| x.to_bits() == y.to_bits())
        );
    }
    (run.status[0], k)
}

#[test]
fn joint_limit_and_divergence() {
    let robot = adept();
    let (status, k) = failure_part_way(&robot, [0.0, 1.5, 4.5], [0.0, 0.0, 200.0]);
    assert_eq!(status, Status::JointLimit as u8);
    assert!(k < 200, "{k}");
    let (status, _) = failure_part_way(&robot, [0.0, 2.4, 0.0], [0.0, 3000.0, 0.0]);
    assert_eq!(status, Status::JointLimit as u8);
    // With ranges wide enough, a 2000 N m yaw torque swings the wrist more than pi away.
    let mut p = adept_params();
    p.joint_limits = [[-10.0, 10.0]; 3];
    let wide = Scara::try_new(p).unwrap();
    let (status, _) = failure_part_way(&wide, [0.0, 1.5, 0.0], [0.0, 0.0, 2000.0]);
    assert_eq!(status, Status::Diverged as u8);
}

#[test]
fn sampling_picks_steps_of_the_full_run() {
    let robot = adept();
    let full = simulate(
        &robot,
        &[POSE],
        &[WRENCH],
        WrenchFrame::Hand,
        &grid(1e-4, 0.05, 1),
    );
    assert_eq!(full.samples, 501);
    for k in [2usize, 3, 7, 50, 499, 500, 10_000] {
        let g = grid(1e-4, 0.05, k);
        let mut steps: Vec<usize> = (0..=500).step_by(k).collect();
        if 500 % k != 0 {
            steps.push(500);
        }
        assert_eq!(g.sample_steps(), steps);
        assert_eq!(
            g.sample_times(),
            steps.iter().map(|&s| s as f64 * 1e-4).collect::<Vec<_>>()
        );
        let run = simulate(&robot, &[POSE], &[WRENCH], WrenchFrame::Hand, &g);
        assert_eq!(run.samples, steps.len());
        for (i, &s) in steps.iter().enumerate() {
            for (a, b) in [
                (&run.q, &full.q),
                (&run.qd, &full.qd),
                (&run.deflection, &full.deflection),
                (&run.rate, &full.rate),
            ] {
                assert_eq!(
                    run.at(a, 0, i).map(f64::to_bits),
                    full.at(b, 0, s).map(f64::to_bits),
                    "k = {k}, step {s}"
                );
            }
        }
    }
}

#[test]
fn bad_arguments_name_the_field() {
    let robot = adept();
    let g = grid(1e-4, 0.01, 1);
    let n = g.n_samples() * 3;
    let call = |q0s: &[[f64; 3]], wrenches: &[[f64; 3]], len: usize| {
        let (mut q, mut qd, mut d, mut r) = (
            vec![0.0; len],
            vec![0.0; len],
            vec![0.0; len],
            vec![0.0; len],
        );
        let mut status = vec![0u8; q0s.len()];
        let (mut steps, mut rejected) = (vec![0u32; q0s.len()], vec![0u32; q0s.len()]);
        simulate_response_batch(
            &robot,
            q0s,
            wrenches,
            WrenchFrame::Hand,
            &g,
            peginsert_core::Integrator::Fixed,
            ResponseBuffers {
                q: &mut q,
                qd: &mut qd,
                deflection: &mut d,
                deflection_rate: &mut r,
                status: &mut status,
                steps: &mut steps,
                rejected: &mut rejected,
            },
        )
    };
    match call(&[POSE, POSE], &[WRENCH], 2 * n) {
        Err(Error::Shape { field, .. }) => assert_eq!(field, "wrenches"),
        other => panic!("{other:?}"),
    }
    match call(&[POSE, [0.0, 3.0, 0.0]], &[WRENCH, WRENCH], 2 * n) {
        Err(Error::Parameter { field, value, .. }) => {
            assert_eq!((field.as_str(), value), ("q0s[1][1] (theta2)", 3.0))
        }
        other => panic!("{other:?}"),
    }
    match call(&[POSE, POSE], &[WRENCH, [0.0, 0.0, f64::INFINITY]], 2 * n) {
        Err(Error::Parameter { field, allowed, .. }) => assert_eq!(
            (field.as_str(), allowed.as_str()),
            ("wrenches[1][2]", "finite (N m)")
        ),
        other => panic!("{other:?}"),
    }
    match call(&[POSE, POSE], &[WRENCH, WRENCH], 2 * n - 3) {
        Err(Error::Shape { field, .. }) => assert_eq!(field, "q"),
        other => panic!("{other:?}"),
    }
    assert!(call(&[], &[], 0).is_ok());
    assert!(matches!(
        batch::install(Some(0), || ()),
        Err(Error::Parameter { .. })
    ));
}

#[test]
fn static_deflection_is_compliance_times_wrench_to_first_order() {
    let robot = adept();
    let c = robot.compliance_hand(POSE);
    let mut rel = Vec::new();
    for scale in [1.0, 0.1] {
        let f = WRENCH.map(|x| x * scale);
        let run = simulate(
            &robot,
            &[POSE],
            &[f],
            WrenchFrame::Hand,
            &grid(2e-4, 2.0, 100),
        );
        let last = run.at(&run.deflection, 0, run.samples - 1);
        let want = mat_vec(&c, f);
        let err = (0..3)
            .map(|j| (last[j] - want[j]).powi(2))
            .sum::<f64>()
            .sqrt();
        rel.push(err / dot(want, want).sqrt());
    }
    assert!(rel[0] < 1e-2, "{rel:?}");
    assert!((7.0..13.0).contains(&(rel[0] / rel[1])), "{rel:?}");
}
