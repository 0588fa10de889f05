//! The error-controlled step (`Integrator::Adaptive`) on the open loop, a damped oscillator (the
//! arm's servo under a step wrench), against a fixed step ten times finer; its convergence as the
//! tolerance tightens; a lane that needs tiny steps leaving its neighbours' bits alone; and a
//! tolerance that cannot be met ending as a status, not a hang.

mod common;

use common::{POSE, WRENCH, adept, adept_params, grid, simulate, simulate_with};
use peginsert_core::{Integrator, Scara, Status, Tolerances, WrenchFrame};

fn tol(scale: f64) -> Integrator {
    Integrator::Adaptive(Tolerances {
        rtol: 1e-4 * scale,
        atol: 1e-8 * scale,
        force_tol: 0.5,
    })
}

/// The largest deflection difference (m) over every sample of case 0.
fn max_diff(a: &common::Run, b: &common::Run) -> f64 {
    (0..a.samples)
        .map(|s| {
            let (x, y) = (a.at(&a.deflection, 0, s), b.at(&b.deflection, 0, s));
            (0..2).map(|j| (x[j] - y[j]).abs()).fold(0.0, f64::max)
        })
        .fold(0.0, f64::max)
}

#[test]
fn the_error_controlled_step_follows_a_fine_fixed_step_and_converges() {
    let robot = adept();
    let g = grid(1e-4, 0.3, 20);
    let fine = simulate(
        &robot,
        &[POSE],
        &[WRENCH],
        WrenchFrame::Hand,
        &grid(1e-5, 0.3, 200),
    );
    let mut last = f64::INFINITY;
    for scale in [100.0, 10.0, 1.0, 0.1] {
        let run = simulate_with(
            &robot,
            &[POSE],
            &[WRENCH],
            WrenchFrame::Hand,
            &g,
            tol(scale),
        );
        assert_eq!(run.status[0], Status::Ok as u8);
        let err = max_diff(&run, &fine);
        // Within a few times its position tolerance; a tighter tolerance, a smaller error.
        assert!(err <= 20.0 * 1e-8 * scale + 1e-10, "scale {scale}: {err}");
        assert!(err < last, "scale {scale}: {err} >= {last}");
        last = err;
    }
}

#[test]
fn a_lane_that_needs_tiny_steps_leaves_its_neighbours_alone() {
    // A servo a thousand times stiffer: its stability bound forces tiny steps.
    let mut p = adept_params();
    p.servo_stiffness = [2.0e7, 8.0e6, 3.0e5];
    let stiff = Scara::try_new(p).unwrap();
    let robot = adept();
    let g = grid(1e-4, 0.05, 5);
    let q0s = [POSE, [0.2, 1.0, -0.5], [-0.4, 1.9, 0.3]];
    let wrenches = [WRENCH, [10.0, 5.0, 0.5], [-20.0, 15.0, -1.0]];
    let batch = simulate_with(&robot, &q0s, &wrenches, WrenchFrame::Hand, &g, tol(1.0));
    for i in 0..3 {
        let alone = simulate_with(
            &robot,
            &q0s[i..=i],
            &wrenches[i..=i],
            WrenchFrame::Hand,
            &g,
            tol(1.0),
        );
        assert_eq!(alone.case_bits(0), batch.case_bits(i), "case {i}");
    }
    // The stiff robot runs (its steps within its stability bound) where a fixed step of the
    // grid's refuses it, and agrees with a fixed step that resolves it.
    let coarse = grid(2e-3, 0.05, 1);
    let run = simulate_with(
        &stiff,
        &q0s,
        &wrenches,
        WrenchFrame::Hand,
        &coarse,
        tol(1.0),
    );
    assert!(run.status.iter().all(|&s| s == Status::Ok as u8));
    let fixed = simulate(&stiff, &q0s, &wrenches, WrenchFrame::Hand, &coarse);
    assert!(fixed.status.iter().all(|&s| s == Status::DtTooCoarse as u8));
    let fine = simulate(
        &stiff,
        &q0s,
        &wrenches,
        WrenchFrame::Hand,
        &grid(1e-6, 0.05, 2000),
    );
    assert!(max_diff(&run, &fine) < 1e-7);
}

#[test]
fn a_tolerance_that_cannot_be_met_is_a_status_not_a_hang() {
    let robot = adept();
    let g = grid(1e-4, 0.3, 10);
    let impossible = Integrator::Adaptive(Tolerances {
        rtol: 1e-17,
        atol: 1e-25,
        force_tol: 0.5,
    });
    let t = std::time::Instant::now();
    let run = simulate_with(
        &robot,
        &[POSE, POSE],
        &[WRENCH, WRENCH],
        WrenchFrame::Hand,
        &g,
        impossible,
    );
    assert!(
        run.status
            .iter()
            .all(|&s| s == Status::ToleranceUnmet as u8)
    );
    assert!(t.elapsed().as_secs() < 30);
    // Its samples after the stop are NaN, its first is the start.
    assert!(run.at(&run.q, 0, 0).iter().all(|v| v.is_finite()));
    assert!(
        run.at(&run.q, 0, run.samples - 1)
            .iter()
            .all(|v| v.is_nan())
    );
}
