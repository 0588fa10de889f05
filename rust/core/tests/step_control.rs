//! The step-size controller (`LaneSteps` with the embedded RK4 step `Rk4Fsal`) on a problem with a
//! known solution: a damped oscillator whose spring stiffens a hundredfold at a known instant,
//! `x'' + 2 zeta w(t) x' + w(t)^2 x = 0` with `w = w1` before `t_s` and `w2 = 10 w1` after it
//! (damping ratio `zeta` kept). Each piece is a damped sinusoid, the second started from the first's
//! state at `t_s`, so the error of every accepted step can be measured exactly.
//!
//! The properties: the steps end exactly on the stiffening instant (an event is never stepped
//! over); the first step after it is rejected (the controller's step was set for the soft
//! spring); the steps after it are shorter in proportion to the frequency; the global error stays
//! within a small multiple of the tolerance and falls as the tolerance tightens (the controller
//! controls the error); and every lane, each with its own frequency, gives the same bits alone
//! as beside the others.

use peginsert_core::integrator::{LaneSteps, Verdict};
use peginsert_core::lanes::{LANES, Lanes};
use peginsert_core::rk4::{LaneRhs, Rk4Fsal};

const ZETA: f64 = 0.05;
const STIFFEN: f64 = 10.0;
const T_S: f64 = 0.3;
const T_END: f64 = 0.5;
const DT: f64 = 1e-3;

/// Lane `l`'s soft frequency (rad/s).
fn w1(l: usize) -> f64 {
    20.0 + 5.0 * l as f64
}

fn w_at(l: usize, t: f64) -> f64 {
    if t < T_S { w1(l) } else { STIFFEN * w1(l) }
}

struct Oscillator {
    /// The spring of each lane's current step: soft or stiff, decided by where the step starts
    /// (a step never crosses `T_S`, so its stages share one spring).
    w: Lanes,
}

impl LaneRhs<2> for Oscillator {
    fn active(&self) -> usize {
        2
    }
    fn eval_at(&mut self, _: usize, _: &Lanes, y: &[Lanes; 2], dy: &mut [Lanes; 2]) {
        for l in 0..LANES {
            let w = self.w[l];
            dy[0][l] = y[1][l];
            dy[1][l] = -2.0 * ZETA * w * y[1][l] - w * w * y[0][l];
        }
    }
}

/// The damped sinusoid from `(x0, v0)` after a time `s` at frequency `w`.
fn free(w: f64, x0: f64, v0: f64, s: f64) -> (f64, f64) {
    let wd = w * (1.0 - ZETA * ZETA).sqrt();
    let (a, b) = (x0, (v0 + ZETA * w * x0) / wd);
    let e = (-ZETA * w * s).exp();
    let (sn, cs) = (wd * s).sin_cos();
    let x = e * (a * cs + b * sn);
    let v = e * ((b * wd - ZETA * w * a) * cs - (a * wd + ZETA * w * b) * sn);
    (x, v)
}

/// The exact state at `t` from `x(0) = 1, v(0) = 0`.
fn exact(l: usize, t: f64) -> (f64, f64) {
    if t <= T_S {
        return free(w1(l), 1.0, 0.0, t);
    }
    let (x, v) = free(w1(l), 1.0, 0.0, T_S);
    free(STIFFEN * w1(l), x, v, t - T_S)
}

#[derive(Debug, Default, Clone)]
struct Log {
    landed_on_event: bool,
    rejected_after_event: bool,
    steps_before: usize,
    steps_after: usize,
    rejected: usize,
    max_error: f64,
    final_state: [f64; 2],
}

/// Integrates the lanes in `run` (the others idle) with relative and absolute tolerance `tol`.
fn integrate(tol: f64, run: &[usize]) -> Vec<Log> {
    let atol = [tol, tol * w1(LANES)];
    let mut control = LaneSteps::new(DT, (T_END / DT) as usize);
    let mut stepper = Rk4Fsal::<2>::default();
    let mut rhs = Oscillator { w: [0.0; LANES] };
    let mut t = [0.0; LANES];
    let mut y = [[1.0; LANES], [0.0; LANES]];
    let mut k1 = [[0.0; LANES]; 2];
    let (mut y_new, mut k5) = ([[0.0; LANES]; 2], [[0.0; LANES]; 2]);
    let mut log = vec![Log::default(); LANES];
    let mut first_after = [true; LANES];
    let mut fresh = [true; LANES];
    loop {
        let mut hs = [0.0; LANES];
        let mut target = [0.0; LANES];
        let mut any = false;
        for &l in run {
            if t[l] >= T_END {
                continue;
            }
            any = true;
            let event = if t[l] < T_S { T_S } else { T_END };
            (hs[l], target[l]) = control.propose(l, t[l], f64::INFINITY, event);
            rhs.w[l] = w_at(l, t[l]);
        }
        if !any {
            break;
        }
        // The first stage at the step's start, with its spring (it changes at T_S, so the
        // first-same-as-last stage is recomputed there, as the drivers do at an event).
        for &l in run {
            if fresh[l] {
                let mut one = [[0.0; LANES]; 2];
                rhs.eval_at(1, &t, &y, &mut one);
                k1[0][l] = one[0][l];
                k1[1][l] = one[1][l];
                fresh[l] = false;
            }
        }
        let error = stepper.attempt(
            &mut rhs, &t, &hs, &y, &k1, &atol, &[tol; 2], &mut y_new, &mut k5,
        );
        for &l in run {
            if t[l] >= T_END {
                continue;
            }
            match control.conclude(l, hs[l], error[l]) {
                Verdict::Accepted => {
                    let before = t[l] < T_S;
                    t[l] = target[l];
                    for v in 0..2 {
                        y[v][l] = y_new[v][l];
                        k1[v][l] = k5[v][l];
                    }
                    let lg = &mut log[l];
                    if before {
                        lg.steps_before += 1;
                    } else {
                        lg.steps_after += 1;
                        first_after[l] = false;
                    }
                    if t[l] == T_S {
                        lg.landed_on_event = true;
                        fresh[l] = true;
                    }
                    let (x, _) = exact(l, t[l]);
                    lg.max_error = lg.max_error.max((y[0][l] - x).abs());
                }
                Verdict::Rejected => {
                    log[l].rejected += 1;
                    if t[l] >= T_S && first_after[l] {
                        log[l].rejected_after_event = true;
                    }
                }
                Verdict::Unmet => panic!("lane {l}: a tolerance of {tol} unmet"),
            }
        }
    }
    for &l in run {
        log[l].final_state = [y[0][l], y[1][l]];
    }
    log
}

#[test]
fn the_steps_land_on_the_stiffening_and_shrink_after_it() {
    let all: Vec<usize> = (0..LANES).collect();
    let log = integrate(1e-6, &all);
    for (l, lg) in log.iter().enumerate() {
        assert!(lg.landed_on_event, "lane {l} stepped over t_s");
        assert!(
            lg.rejected_after_event,
            "lane {l}: the soft spring's step was accepted on the stiff one"
        );
        // Mean steps before and after, against the frequency ratio: the local error goes as
        // (w h)^5, so the step scales as 1/w (measured: 7.3 to 9.6 for 10).
        let h_before = T_S / lg.steps_before as f64;
        let h_after = (T_END - T_S) / lg.steps_after as f64;
        let ratio = h_before / h_after;
        assert!(
            ratio > 0.5 * STIFFEN && ratio < 1.5 * STIFFEN,
            "lane {l}: step ratio {ratio}"
        );
    }
}

#[test]
fn the_error_stays_near_the_tolerance_and_falls_as_it_tightens() {
    let all: Vec<usize> = (0..LANES).collect();
    let loose = integrate(1e-5, &all);
    let tight = integrate(1e-6, &all);
    for l in 0..LANES {
        // A global error of a few tolerances (measured: 3.5 to 5 of them, over some twenty
        // cycles after the stiffening)...
        assert!(
            loose[l].max_error < 20.0 * 1e-5,
            "lane {l}: {}",
            loose[l].max_error
        );
        assert!(
            tight[l].max_error < 20.0 * 1e-6,
            "lane {l}: {}",
            tight[l].max_error
        );
        // ... that falls with the tolerance (measured: 9.3 to 9.9 times for ten).
        let gain = loose[l].max_error / tight[l].max_error;
        assert!(gain > 5.0, "lane {l}: the error fell only {gain}x");
        assert!(tight[l].steps_after > loose[l].steps_after);
    }
}

#[test]
fn a_lane_gives_the_same_bits_alone_as_beside_the_others() {
    let all: Vec<usize> = (0..LANES).collect();
    let together = integrate(1e-6, &all);
    for l in 0..LANES {
        let alone = integrate(1e-6, &[l]);
        assert_eq!(
            alone[l].final_state.map(f64::to_bits),
            together[l].final_state.map(f64::to_bits),
            "lane {l}"
        );
        assert_eq!(alone[l].steps_after, together[l].steps_after);
        assert_eq!(alone[l].rejected, together[l].rejected);
    }
}
