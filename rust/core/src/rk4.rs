//! Classic RK4 on a block of lanes: every lane at one step ([`Rk4`]), or each lane at its own
//! step with an embedded error estimate ([`Rk4Fsal`], for [`crate::integrator`]).
//!
//! `y_{n+1} = y_n + dt/6 (k1 + 2 k2 + 2 k3 + k4)` with the stages at `t`, `t + dt/2` (twice) and
//! `t + dt`. Each kernel supplies its right-hand side through [`BlockRhs`]; everything here is
//! `#[inline(always)]` so that it compiles into the kernel's SIMD versions, and the order of the
//! floating-point operations is fixed, which keeps results identical across instruction sets.

use crate::lanes::{LANES, Lanes};

/// The stage of an RK4 step a right-hand side is evaluated for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    /// `k1`, at the start of the step (`t`).
    First,
    /// `k2` and `k3`, at the middle (`t + dt/2`).
    Middle,
    /// `k4`, at the end (`t + dt`).
    Last,
}

/// A right-hand side `dy = f(t, y)` over a block: `N` state variables of [`LANES`] each, of which
/// the first [`active`](BlockRhs::active) are integrated (the rest stay as they are).
pub trait BlockRhs<const N: usize> {
    /// Number of state variables integrated.
    fn active(&self) -> usize;
    /// Writes the derivative of the first `active()` variables at `y` into `dy`.
    fn eval(&mut self, stage: Stage, y: &[Lanes; N], dy: &mut [Lanes; N]);
}

/// Scratch memory of one RK4 stepper (owned by the thread running the block).
pub struct Rk4<const N: usize> {
    k: [Lanes; N],
    acc: [Lanes; N],
    tmp: [Lanes; N],
}

impl<const N: usize> Default for Rk4<N> {
    fn default() -> Self {
        Self {
            k: [[0.0; LANES]; N],
            acc: [[0.0; LANES]; N],
            tmp: [[0.0; LANES]; N],
        }
    }
}

impl<const N: usize> Rk4<N> {
    /// Advances `y` by one step of `dt`.
    #[inline(always)]
    pub fn step<R: BlockRhs<N>>(&mut self, rhs: &mut R, y: &mut [Lanes; N], dt: f64) {
        let nv = rhs.active();
        let h2 = 0.5 * dt;
        let h6 = dt / 6.0;
        let Self { k, acc, tmp } = self;
        *tmp = *y;
        rhs.eval(Stage::First, y, k);
        for v in 0..nv {
            for l in 0..LANES {
                acc[v][l] = k[v][l];
                tmp[v][l] = k[v][l].mul_add(h2, y[v][l]);
            }
        }
        rhs.eval(Stage::Middle, tmp, k);
        for v in 0..nv {
            for l in 0..LANES {
                acc[v][l] = k[v][l].mul_add(2.0, acc[v][l]);
                tmp[v][l] = k[v][l].mul_add(h2, y[v][l]);
            }
        }
        rhs.eval(Stage::Middle, tmp, k);
        for v in 0..nv {
            for l in 0..LANES {
                acc[v][l] = k[v][l].mul_add(2.0, acc[v][l]);
                tmp[v][l] = k[v][l].mul_add(dt, y[v][l]);
            }
        }
        rhs.eval(Stage::Last, tmp, k);
        for v in 0..nv {
            for l in 0..LANES {
                acc[v][l] += k[v][l];
                y[v][l] = acc[v][l].mul_add(h6, y[v][l]);
            }
        }
    }
}

/// A right-hand side whose lanes each have their own time (the error-controlled step).
pub trait LaneRhs<const N: usize> {
    /// Number of state variables integrated.
    fn active(&self) -> usize;
    /// Writes the derivative at `y`, lane `l` at time `t[l]`. `stage` numbers the evaluations
    /// of a step after its first: 2 and 3 at the middle, 4 at the end, 5 at the new state.
    fn eval_at(&mut self, stage: usize, t: &Lanes, y: &[Lanes; N], dy: &mut [Lanes; N]);
}

/// Scratch memory of the error-controlled RK4 step (owned by the thread running the block).
pub struct Rk4Fsal<const N: usize> {
    k2: [Lanes; N],
    k3: [Lanes; N],
    k4: [Lanes; N],
    tmp: [Lanes; N],
}

impl<const N: usize> Default for Rk4Fsal<N> {
    fn default() -> Self {
        let z = [[0.0; LANES]; N];
        Self {
            k2: z,
            k3: z,
            k4: z,
            tmp: z,
        }
    }
}

impl<const N: usize> Rk4Fsal<N> {
    /// One attempted step of classic RK4 with every lane's own step `h` from `(t, y)`, its first
    /// stage `k1` given: writes the new state `y_new` and the derivative there `k5` (the next
    /// step's first stage), and returns each lane's error norm, the largest over the variables
    /// of `|h (k4 - k5)/6| / (atol[v] + rtol[v] max(|y|, |y_new|))` (the difference from the
    /// third-order solution `y + h (k1/6 + k2/3 + k3/3 + k5/6)`; 1 is at the tolerance).
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub fn attempt<R: LaneRhs<N>>(
        &mut self,
        rhs: &mut R,
        t: &Lanes,
        h: &Lanes,
        y: &[Lanes; N],
        k1: &[Lanes; N],
        atol: &[f64; N],
        rtol: &[f64; N],
        y_new: &mut [Lanes; N],
        k5: &mut [Lanes; N],
    ) -> Lanes {
        let nv = rhs.active();
        let Self { k2, k3, k4, tmp } = self;
        let mut mid = [0.0; LANES];
        let mut end = [0.0; LANES];
        for l in 0..LANES {
            mid[l] = 0.5f64.mul_add(h[l], t[l]);
            end[l] = t[l] + h[l];
        }
        *tmp = *y;
        for v in 0..nv {
            for l in 0..LANES {
                tmp[v][l] = k1[v][l].mul_add(0.5 * h[l], y[v][l]);
            }
        }
        rhs.eval_at(2, &mid, tmp, k2);
        for v in 0..nv {
            for l in 0..LANES {
                tmp[v][l] = k2[v][l].mul_add(0.5 * h[l], y[v][l]);
            }
        }
        rhs.eval_at(3, &mid, tmp, k3);
        for v in 0..nv {
            for l in 0..LANES {
                tmp[v][l] = k3[v][l].mul_add(h[l], y[v][l]);
            }
        }
        rhs.eval_at(4, &end, tmp, k4);
        *y_new = *y;
        for v in 0..nv {
            for l in 0..LANES {
                let sum = k2[v][l].mul_add(2.0, k1[v][l]) + k3[v][l].mul_add(2.0, k4[v][l]);
                y_new[v][l] = sum.mul_add(h[l] / 6.0, y[v][l]);
            }
        }
        rhs.eval_at(5, &end, y_new, k5);
        let mut error = [0.0; LANES];
        for v in 0..nv {
            for l in 0..LANES {
                let scale = rtol[v].mul_add(y[v][l].abs().max(y_new[v][l].abs()), atol[v]);
                let e = (h[l] / 6.0 * (k4[v][l] - k5[v][l])).abs() / scale;
                error[l] = crate::trig::max(error[l], e);
            }
        }
        error
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// y' = lambda y, lane l with its own lambda.
    struct Linear([f64; LANES]);
    impl BlockRhs<1> for Linear {
        fn active(&self) -> usize {
            1
        }
        fn eval(&mut self, _: Stage, y: &[Lanes; 1], dy: &mut [Lanes; 1]) {
            for l in 0..LANES {
                dy[0][l] = self.0[l] * y[0][l];
            }
        }
    }

    #[test]
    fn one_step_is_the_fourth_order_taylor_polynomial() {
        let lambdas = [-3.0, -1.0, -0.5, 0.0, 0.25, 1.0, 2.0, 4.0];
        let dt = 0.1;
        let mut y = [[1.0; LANES]];
        Rk4::default().step(&mut Linear(lambdas), &mut y, dt);
        for l in 0..LANES {
            let z = lambdas[l] * dt;
            let want = 1.0 + z + z * z / 2.0 + z * z * z / 6.0 + z * z * z * z / 24.0;
            assert!(
                (y[0][l] - want).abs() < 1e-15,
                "lane {l}: {} vs {want}",
                y[0][l]
            );
        }
    }
}
