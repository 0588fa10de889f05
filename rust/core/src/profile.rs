//! Commanded quill motion: a piecewise-quadratic depth profile, and its phases.
//!
//! Segment `k` starts at time `t_k` with depth `z_k`, speed `v_k` and constant acceleration
//! `a_k`: `z(t) = z_k + v_k (t - t_k) + a_k (t - t_k)^2 / 2` until `t_{k+1}`; the last segment
//! runs on. Trapezoidal moves are exact; a sampled plan is a chain of short linear segments.
//! Depth is positive into the hole (m).

use crate::error::{Error, Result, check};

/// One segment start: `(t, z, v, a)` in s, m, m/s, m/s^2.
pub type Knot = [f64; 4];

/// A validated command profile with its phase boundaries.
#[derive(Debug, Clone, PartialEq)]
pub struct Profile {
    knots: Vec<Knot>,
    phase_ends: Vec<f64>,
}

impl Profile {
    /// Validates: at least one knot, the first at t = 0, times strictly increasing, finite
    /// values, and position continuous at every knot (within 1 nm). `phase_ends` are increasing
    /// times that split the run into `phase_ends.len() + 1` phases for per-phase peak forces.
    /// `field` names the profile in errors (e.g. `profiles[2]`).
    pub fn try_new(field: &str, knots: Vec<Knot>, phase_ends: Vec<f64>) -> Result<Self> {
        let Some(first) = knots.first() else {
            return Err(Error::shape(
                format!("{field}.knots"),
                "(0, 4)",
                "(K, 4) with K >= 1",
            ));
        };
        if first[0] != 0.0 {
            return Err(Error::parameter(
                format!("{field}.knots[0][0] (t)"),
                first[0],
                "0 (s): profiles start at t = 0",
            ));
        }
        for (k, knot) in knots.iter().enumerate() {
            for (j, name) in ["t", "z", "v", "a"].iter().enumerate() {
                check::finite(
                    || format!("{field}.knots[{k}][{j}] ({name})"),
                    knot[j],
                    "SI",
                )?;
            }
            if k > 0 {
                let prev = knots[k - 1];
                if !(knot[0] > prev[0]) {
                    return Err(Error::parameter(
                        format!("{field}.knots[{k}][0] (t)"),
                        knot[0],
                        format!("> the previous knot's t = {} (s)", prev[0]),
                    ));
                }
                let reached = eval_segment(&prev, knot[0]).0;
                if (reached - knot[1]).abs() > 1e-9 {
                    return Err(Error::parameter(
                        format!("{field}.knots[{k}][1] (z)"),
                        knot[1],
                        format!(
                            "{reached} (m): the depth the previous segment reaches (positions must be continuous)"
                        ),
                    ));
                }
            }
        }
        for (i, &e) in phase_ends.iter().enumerate() {
            let lo = if i == 0 { 0.0 } else { phase_ends[i - 1] };
            if !(e.is_finite() && e > lo) {
                return Err(Error::parameter(
                    format!("{field}.phase_ends[{i}]"),
                    e,
                    format!("finite and > {lo} (s)"),
                ));
            }
        }
        Ok(Self { knots, phase_ends })
    }

    /// The segment starts.
    #[must_use]
    pub fn knots(&self) -> &[Knot] {
        &self.knots
    }

    /// The phase boundaries (s).
    #[must_use]
    pub fn phase_ends(&self) -> &[f64] {
        &self.phase_ends
    }

    /// Number of phases.
    #[must_use]
    pub fn n_phases(&self) -> usize {
        self.phase_ends.len() + 1
    }

    /// `(z, v)` at time `t`, searching from segment `*seg` onwards (times must not decrease
    /// between calls that share `seg`).
    #[inline]
    #[must_use]
    pub fn eval_from(&self, seg: &mut usize, t: f64) -> (f64, f64) {
        while *seg + 1 < self.knots.len() && t >= self.knots[*seg + 1][0] {
            *seg += 1;
        }
        eval_segment(&self.knots[*seg], t)
    }

    /// `(z, v)` at time `t`.
    #[must_use]
    pub fn eval(&self, t: f64) -> (f64, f64) {
        self.eval_from(&mut 0, t)
    }

    /// The times of the knots at which the commanded speed jumps by more than `v_jump` (m/s),
    /// increasing: the discontinuities an error-controlled step must not pass (a sampled
    /// profile's small changes of slope from piece to piece are not among them).
    #[must_use]
    pub fn jump_times(&self, v_jump: f64) -> Vec<f64> {
        self.knots
            .windows(2)
            .filter(|w| {
                let (_, v_before) = eval_segment(&w[0], w[1][0]);
                (w[1][2] - v_before).abs() > v_jump
            })
            .map(|w| w[1][0])
            .collect()
    }
}

/// The first of increasing `times` after `t` (infinite if none).
#[inline]
#[must_use]
pub fn next_after(times: &[f64], t: f64) -> f64 {
    let i = times.partition_point(|&x| x <= t);
    times.get(i).copied().unwrap_or(f64::INFINITY)
}

/// The knots of a move that starts at time `t0`, depth `z0` and speed `v0` (m/s, >= 0), reaches
/// speed `v` (at least `v0`) at acceleration `a`, cruises, and brakes at `a` to rest at depth
/// `z1`; triangular when the distance is too short to reach `v`. Returns the knots and their
/// count (at most 4; the last is the rest at `z1`). When even braking from `v0` at once needs
/// more room than `z1 - z0` (or `z1 <= z0`), it brakes harder, `v0^2 / 2 (z1 - z0)`, or holds,
/// so that the command never passes `z1`. The same move as `CommandProfile.cruise`.
#[must_use]
pub fn trapezoid(t0: f64, z0: f64, v0: f64, v: f64, a: f64, z1: f64) -> ([Knot; 4], usize) {
    let mut k = [[0.0; 4]; 4];
    let d = z1 - z0;
    let v = v.max(v0);
    if !(d > 0.0) {
        k[0] = [t0, z0, 0.0, 0.0];
        return (k, 1);
    }
    if v0 * v0 >= 2.0 * a * d {
        let brake = v0 * v0 / (2.0 * d);
        k[0] = [t0, z0, v0, -brake];
        k[1] = [t0 + v0 / brake, z1, 0.0, 0.0];
        return (k, 2);
    }
    let (mut peak, mut d_acc, mut d_dec) = (v, (v * v - v0 * v0) / (2.0 * a), v * v / (2.0 * a));
    if d_acc + d_dec > d {
        peak = (a * d + 0.5 * v0 * v0).sqrt().max(v0);
        d_acc = (peak * peak - v0 * v0) / (2.0 * a);
        d_dec = peak * peak / (2.0 * a);
    }
    let t_acc = (peak - v0) / a;
    let t_cruise = ((d - d_acc - d_dec) / peak).max(0.0);
    let mut n = 0;
    if t_acc > 0.0 {
        k[n] = [t0, z0, v0, a];
        n += 1;
    }
    if t_cruise > 0.0 {
        k[n] = [t0 + t_acc, z0 + d_acc, peak, 0.0];
        n += 1;
    }
    k[n] = [t0 + t_acc + t_cruise, z1 - d_dec, peak, -a];
    k[n + 1] = [t0 + t_acc + t_cruise + peak / a, z1, 0.0, 0.0];
    (k, n + 2)
}

/// `(z, v)` at `t` of the segment starting at knot `k`.
#[inline]
#[must_use]
pub fn eval_segment(k: &Knot, t: f64) -> (f64, f64) {
    let tau = t - k[0];
    (
        (0.5 * k[3] * tau).mul_add(tau, k[2].mul_add(tau, k[1])),
        k[3].mul_add(tau, k[2]),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trapezoid_is_exact_and_continuous() {
        // Accelerate at 2 m/s^2 for 0.1 s, cruise at 0.2 m/s for 0.2 s, brake for 0.1 s.
        let p = Profile::try_new(
            "p",
            vec![
                [0.0, -0.05, 0.0, 2.0],
                [0.1, -0.04, 0.2, 0.0],
                [0.3, 0.0, 0.2, -2.0],
                [0.4, 0.01, 0.0, 0.0],
            ],
            vec![0.3],
        )
        .unwrap();
        assert_eq!(p.eval(0.05), (-0.05 + 0.0025, 0.1));
        let (z, v) = p.eval(0.5);
        assert!((z - 0.01).abs() < 1e-15 && v == 0.0);
        let mut seg = 0;
        let mut last = f64::NEG_INFINITY;
        for i in 0..=500 {
            let (z, _) = p.eval_from(&mut seg, i as f64 * 1e-3);
            assert!(z >= last - 1e-15);
            last = z;
        }
    }

    #[test]
    fn trapezoid_is_continuous_and_ends_at_rest_on_the_target() {
        for (z0, v0, v, z1) in [
            (0.0, 0.0, 0.2, 0.01),
            (0.001, 0.01, 0.3, 0.01),
            (0.0, 0.05, 0.05, 1e-4),
            (0.0, 0.1, 0.2, 1e-4),
            (0.0, 0.0, 0.5, 0.0),
        ] {
            let (k, n) = trapezoid(0.5, z0, v0, v, 10.0, z1);
            let last = k[n - 1];
            assert_eq!((last[2], last[3]), (0.0, 0.0));
            assert!((last[1] - z1.max(z0)).abs() < 1e-12, "{last:?}");
            assert_eq!(k[0][0], 0.5);
            for j in 1..n {
                let (z, vv) = eval_segment(&k[j - 1], k[j][0]);
                assert!((z - k[j][1]).abs() < 1e-12 && (vv - k[j][2]).abs() < 1e-9);
                assert!(k[j][0] > k[j - 1][0]);
            }
            // Never past the target, never faster than asked.
            for i in 0..=1000 {
                let t = 0.5 + i as f64 * 1e-3;
                let j = (0..n).rev().find(|&j| k[j][0] <= t).unwrap();
                let (z, vv) = eval_segment(&k[j], t.min(if j + 1 < n { k[j + 1][0] } else { t }));
                assert!(z <= z1.max(z0) + 1e-12 && vv <= v.max(v0) + 1e-12);
            }
        }
    }

    #[test]
    fn rejects_jumps_and_disorder() {
        assert!(Profile::try_new("p", vec![], vec![]).is_err());
        assert!(Profile::try_new("p", vec![[0.1, 0.0, 0.0, 0.0]], vec![]).is_err());
        let jump = Profile::try_new(
            "p",
            vec![[0.0, 0.0, 1.0, 0.0], [0.1, 0.5, 0.0, 0.0]],
            vec![],
        );
        assert!(
            matches!(jump, Err(Error::Parameter { ref field, .. }) if field == "p.knots[1][1] (z)")
        );
        let back = Profile::try_new(
            "p",
            vec![[0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0]],
            vec![],
        );
        assert!(back.is_err());
        assert!(Profile::try_new("p", vec![[0.0, 0.0, 0.0, 0.0]], vec![0.2, 0.1]).is_err());
    }
}
