//! Linearised dynamics about a held pose: natural frequencies, modal damping, and the check
//! that an RK4 step resolves the fastest mode.

use nalgebra::{DMatrix, Matrix3, SymmetricEigen};

use crate::kinematics::Mat3;
use crate::model::Scara;

/// A step `dt` resolves an oscillatory mode (eigenvalue `lambda` of the linearised state matrix
/// with an imaginary part) when `|lambda| dt <= MAX_RATE_DT`: at least `2 pi / 0.5 ~ 12.6` steps
/// per period.
pub const MAX_RATE_DT: f64 = 0.5;

/// A step resolves a non-oscillatory (real, decaying) mode when `|lambda| dt <= MAX_DECAY_DT`,
/// safely inside RK4's stability limit of 2.785 on the negative real axis.
pub const MAX_DECAY_DT: f64 = 2.0;

/// Joint-space stiffness and damping added to the servo's in a linearisation (for example the
/// contact stiffness seen through the Jacobian), both symmetric positive semi-definite.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ExtraImpedance {
    /// Added stiffness (N m/rad).
    pub stiffness: Mat3,
    /// Added damping (N m s/rad).
    pub damping: Mat3,
}

impl Scara {
    /// Undamped natural frequencies (Hz, ascending) of the arm holding pose `q` under its servo
    /// stiffness: the square roots of the eigenvalues of `M(q)^-1 Kp`, over 2 pi.
    #[must_use]
    pub fn natural_frequencies(&self, q: [f64; 3]) -> [f64; 3] {
        self.natural_modes(q).0
    }

    /// `(frequencies_hz, damping_ratios)` of the three modes at pose `q`: undamped frequencies
    /// as in [`natural_frequencies`](Self::natural_frequencies), and the modal damping ratios
    /// `phi^T D phi / (2 omega)` of the mass-normalised mode shapes, with D the servo damping
    /// plus viscous friction.
    #[must_use]
    pub fn natural_modes(&self, q: [f64; 3]) -> ([f64; 3], [f64; 3]) {
        let c = self.consts();
        let m = Matrix3::from_fn(|r, s| self.mass_matrix(q)[r][s]);
        // Positive definite by construction, and well conditioned within the parameters'
        // bounds (`model::PARAMETER_BOUNDS`); should rounding still defeat the factor, the
        // modes are NaN, never a panic.
        let Some(l_inv) = m.cholesky().and_then(|chol| chol.l().try_inverse()) else {
            return ([f64::NAN; 3], [f64::NAN; 3]);
        };
        let kp = Matrix3::from_diagonal(&c.kp.into());
        let d = Matrix3::from_diagonal(
            &[c.kd[0] + c.fv[0], c.kd[1] + c.fv[1], c.kd[2] + c.fv[2]].into(),
        );
        let s = l_inv * kp * l_inv.transpose();
        let eig = SymmetricEigen::new((s + s.transpose()) * 0.5);
        let mut order = [0usize, 1, 2];
        order.sort_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]));
        let mut freq = [0.0; 3];
        let mut zeta = [0.0; 3];
        for (k, &i) in order.iter().enumerate() {
            let omega = eig.eigenvalues[i].max(0.0).sqrt();
            // Mass-normalised mode shape: phi = L^-T v.
            let phi = l_inv.transpose() * eig.eigenvectors.column(i);
            freq[k] = omega / (2.0 * std::f64::consts::PI);
            zeta[k] = (phi.transpose() * d * phi)[(0, 0)] / (2.0 * omega);
        }
        (freq, zeta)
    }

    /// The largest `|lambda|` (rad/s) over the eigenvalues of the state matrix linearised about
    /// rest at pose `q`: servo stiffness, damping and integral action, viscous friction, the
    /// slope `f_c / friction_velocity` of the regularised Coulomb friction, and `extra`.
    #[must_use]
    pub fn fastest_rate(&self, q: [f64; 3], extra: &ExtraImpedance) -> f64 {
        self.eigenvalues(q, extra)
            .iter()
            .map(|&(re, im)| re.hypot(im))
            .fold(0.0, f64::max)
    }

    /// True when `dt` resolves every mode at pose `q`: `|lambda| dt <=` [`MAX_RATE_DT`] for the
    /// oscillatory ones and `<=` [`MAX_DECAY_DT`] for the real ones.
    #[must_use]
    pub fn resolves(&self, q: [f64; 3], dt: f64, extra: &ExtraImpedance) -> bool {
        if self.surely_resolves(q, dt, extra) {
            return true;
        }
        self.eigenvalues(q, extra).iter().all(|&(re, im)| {
            let rate = re.hypot(im);
            let oscillatory = im.abs() > 1e-9 * rate;
            rate * dt
                <= if oscillatory {
                    MAX_RATE_DT
                } else {
                    MAX_DECAY_DT
                }
        })
    }

    /// A cheap sufficient condition for [`resolves`](Self::resolves), without integral action or
    /// extra impedance: for the damped system every `|lambda| <= max(rho(M^-1 D),
    /// sqrt(rho(M^-1 K)))`, and with K and D diagonal and positive semi-definite the spectral
    /// radius is at most the trace, `sum_j k_j (M^-1)_jj`. If that bound meets the oscillatory
    /// limit, every mode is resolved.
    fn surely_resolves(&self, q: [f64; 3], dt: f64, extra: &ExtraImpedance) -> bool {
        let c = self.consts();
        if self.has_integral() || *extra != ExtraImpedance::default() {
            return false;
        }
        let (_, c2) = crate::trig::sincos(q[1]);
        let mut trace_k = 0.0;
        let mut trace_d = 0.0;
        for j in 0..3 {
            let mut e = [0.0; 3];
            e[j] = 1.0;
            let m_inv_jj = crate::dynamics::solve_mass(c, c2, e)[j];
            trace_k += c.kp[j] * m_inv_jj;
            trace_d += (c.kd[j] + c.fv[j] + c.fc[j] / c.eps) * m_inv_jj;
        }
        trace_d.max(trace_k.sqrt()) * dt <= MAX_RATE_DT
    }

    /// Eigenvalues `(re, im)` of the state matrix linearised about rest at `q` (see
    /// [`fastest_rate`](Self::fastest_rate)).
    #[must_use]
    pub fn eigenvalues(&self, q: [f64; 3], extra: &ExtraImpedance) -> Vec<(f64, f64)> {
        let c = self.consts();
        let integral = self.has_integral();
        let n = if integral { 9 } else { 6 };
        let m = Matrix3::from_fn(|r, s| self.mass_matrix(q)[r][s]);
        let Some(m_inv) = m.try_inverse() else {
            return vec![(f64::NAN, f64::NAN); n];
        };
        let k = Matrix3::from_fn(|r, s| extra.stiffness[r][s] + if r == s { c.kp[r] } else { 0.0 });
        let d = Matrix3::from_fn(|r, s| {
            extra.damping[r][s]
                + if r == s {
                    c.kd[r] + c.fv[r] + c.fc[r] / c.eps
                } else {
                    0.0
                }
        });
        let mk = m_inv * k;
        let md = m_inv * d;
        let mut a = DMatrix::<f64>::zeros(n, n);
        for r in 0..3 {
            a[(r, 3 + r)] = 1.0;
            for s in 0..3 {
                a[(3 + r, s)] = -mk[(r, s)];
                a[(3 + r, 3 + s)] = -md[(r, s)];
            }
            if integral {
                for s in 0..3 {
                    a[(3 + r, 6 + s)] = m_inv[(r, s)] * c.ki[s];
                }
                a[(6 + r, r)] = -1.0;
            }
        }
        eigenvalues(a)
    }
}

/// Eigenvalues of a real square matrix; if the Schur iteration does not converge, a single
/// real "eigenvalue" equal to the infinity norm, an upper bound of every |lambda|.
fn eigenvalues(a: DMatrix<f64>) -> Vec<(f64, f64)> {
    let norm_inf = a
        .row_iter()
        .map(|r| r.iter().map(|x| x.abs()).sum::<f64>())
        .fold(0.0, f64::max);
    match a.try_schur(1e-14, 10_000) {
        Some(schur) => schur
            .complex_eigenvalues()
            .iter()
            .map(|z| (z.re, z.im))
            .collect(),
        None => vec![(-norm_inf, 0.0)],
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::fixtures;

    #[test]
    fn undamped_rate_equals_the_highest_natural_frequency() {
        let mut p = fixtures::params();
        p.servo_damping = [0.0; 3];
        let robot = Scara::try_new(p).unwrap();
        let q = [0.2, 1.1, -0.4];
        let f = robot.natural_frequencies(q);
        let rate = robot.fastest_rate(q, &ExtraImpedance::default());
        let want = 2.0 * std::f64::consts::PI * f[2];
        assert!((rate - want).abs() < 1e-8 * want, "{rate} vs {want}");
        assert!(f[0] <= f[1] && f[1] <= f[2]);
    }

    #[test]
    fn single_mode_damping_ratio_matches_the_textbook_formula() {
        // With the elbow and wrist made very stiff, the lowest mode is the shoulder alone:
        // zeta = Kd / (2 sqrt(Kp J)) with J = M11 at the pose.
        let mut p = fixtures::params();
        p.servo_stiffness = [1.0e3, 1.0e9, 1.0e9];
        p.servo_damping = [20.0, 0.0, 0.0];
        let robot = Scara::try_new(p).unwrap();
        let q = [0.0, 0.9, 0.0];
        let j = robot.mass_matrix(q)[0][0];
        let (f, z) = robot.natural_modes(q);
        let omega = (1.0e3 / j).sqrt();
        assert!((2.0 * std::f64::consts::PI * f[0] - omega).abs() < 1e-4 * omega);
        assert!((z[0] - 20.0 / (2.0 * (1.0e3 * j).sqrt())).abs() < 1e-4);
    }
}
