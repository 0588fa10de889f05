//! The wrist force sensor of a touch-triggered insertion: what it measures, when, with what
//! noise, and when the controller reacts (docs/method.md, "Touch-triggered insertion").
//!
//! The sensor samples the contact wrench every `sample_period` seconds of a case's clock (at
//! `t = k * sample_period`, which must be a whole number of integration steps), adds noise to
//! each force component, and reports a touch at the first sample whose measured force (the
//! resultant, or the axial component) exceeds `threshold_n`. The signal reaches the controller
//! `latency` later; a controller with a `signal_cycle` (Adept V+: its 16 ms major cycle) sees it
//! at its next tick, the ticks at `phase + k * signal_cycle` of the case's clock, the phase drawn
//! per case, uniform over the cycle ([`WristSensor::reaction_time`]). The noise of sample `k`
//! and the phase of a case come from a counter-based generator keyed by the case's key (and `k`)
//! alone, so a case's result does not depend on the cases run beside it.

use crate::error::{Error, Result, check};

/// Which force the sensor compares with its threshold.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum Measure {
    /// `|(Fx, Fy, Fz)|` (N).
    Resultant = 0,
    /// `|Fz|`, along the insertion axis (N).
    Axial = 1,
}

impl Measure {
    /// All measures, in code order.
    pub const ALL: [Self; 2] = [Self::Resultant, Self::Axial];

    /// Lower-case name, as the scenario TOML spells it.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Resultant => "resultant",
            Self::Axial => "axial",
        }
    }

    /// The measure with that name.
    #[must_use]
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|m| m.name() == name)
    }
}

/// The smallest threshold-to-noise ratio accepted. With noise `sigma` on each of three
/// components, a sample's noise alone exceeds `5 sigma` in magnitude with probability about
/// 1.5e-5 (chi with 3 degrees of freedom; the generator's noise is bounded by `6 sigma` per
/// component), so over the hundred-odd samples of a guarded descent a false trigger stays below
/// about one case in 500 for the resultant, and far below for the axial measure.
pub const MIN_THRESHOLD_TO_NOISE: f64 = 5.0;

/// The longest sample period and latency accepted (s): a slower sensor or signal is not a
/// touch trigger of a sub-second insertion.
pub const MAX_PERIOD: f64 = 0.1;

/// A wrist force sensor and the controller's reaction to it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WristSensor {
    /// Time between samples (s), a whole number of integration steps.
    pub sample_period: f64,
    /// Noise added to each force component of each sample, rms (N), >= 0.
    pub noise_n: f64,
    /// A touch is a sample whose measured force exceeds this (N), > `MIN_THRESHOLD_TO_NOISE`
    /// times the noise.
    pub threshold_n: f64,
    /// Which force is compared with the threshold.
    pub measure: Measure,
    /// Time from the detecting sample until the signal reaches the controller (s), at least one
    /// step; with `signal_cycle = 0` the controller reacts then.
    pub latency: f64,
    /// The controller's cycle for a digital input (s), >= 0: it reacts at its first tick at or
    /// after the signal arrives. 0: it reacts as the signal arrives (a real-time controller).
    pub signal_cycle: f64,
}

impl WristSensor {
    /// Checks the sensor's own values (each in its range; the threshold above the noise):
    /// [`Error::Parameter`] naming the field (`sensor.threshold_n`) in the core's words.
    pub fn check(&self) -> Result<()> {
        let (zero, inf) = ((0.0, false), (f64::INFINITY, false));
        check::range(
            "sensor.sample_period",
            self.sample_period,
            zero,
            (MAX_PERIOD, true),
            "s",
        )?;
        check::range("sensor.noise_n", self.noise_n, (0.0, true), inf, "N")?;
        check::range("sensor.threshold_n", self.threshold_n, zero, inf, "N")?;
        check::range(
            "sensor.latency",
            self.latency,
            zero,
            (MAX_PERIOD, true),
            "s",
        )?;
        check::range(
            "controller.signal_cycle",
            self.signal_cycle,
            (0.0, true),
            inf,
            "s",
        )?;
        if !(self.threshold_n > MIN_THRESHOLD_TO_NOISE * self.noise_n) {
            return Err(Error::parameter(
                "sensor.threshold_n",
                self.threshold_n,
                format!(
                    "> {MIN_THRESHOLD_TO_NOISE} x noise_n = {} (N): a threshold this close to the noise \
                     triggers on noise alone",
                    MIN_THRESHOLD_TO_NOISE * self.noise_n
                ),
            ));
        }
        Ok(())
    }

    /// Checks the sensor ([`WristSensor::check`]) and against the integration step `dt`: the
    /// sample period a whole number of steps, the latency at least one; returns the steps per
    /// sample.
    pub fn steps_per_sample(&self, dt: f64) -> Result<usize> {
        self.check()?;
        let ratio = self.sample_period / dt;
        let steps = ratio.round();
        if !(steps >= 1.0 && (ratio - steps).abs() <= 1e-6 * steps) {
            return Err(Error::parameter(
                "sensor.sample_period",
                self.sample_period,
                format!(
                    "a whole number of steps of dt = {dt} s (the sensor samples at step starts)"
                ),
            ));
        }
        if !(self.latency >= dt * (1.0 - 1e-9)) {
            return Err(Error::parameter(
                "sensor.latency",
                self.latency,
                format!(">= dt = {dt} (s): the reaction cannot come before the next step"),
            ));
        }
        Ok(steps as usize)
    }

    /// When the controller reacts to a touch detected at `t_detect` (s, the case's clock) in the
    /// case keyed `key`: the signal arrives `latency` later, at `t_s`; with a `signal_cycle` `T`
    /// the reaction comes at the first tick `phase + k T >= t_s` (`k` an integer), `phase =
    /// T u` with `u` in `[0, 1)` from the key alone ([`cycle_phase`]), so the delay after the
    /// signal is uniform over `[0, T)` across cases and fixed for each.
    #[inline]
    #[must_use]
    pub fn reaction_time(&self, t_detect: f64, key: u64) -> f64 {
        let t_s = t_detect + self.latency;
        let period = self.signal_cycle;
        if !(period > 0.0) {
            return t_s;
        }
        let phase = period * cycle_phase(key);
        let ticks = ((t_s - phase) / period).ceil();
        let t = ticks.mul_add(period, phase);
        // The division may round a tick that is exactly `t_s` to the one before it.
        if t < t_s { t + period } else { t }
    }

    /// The longest time from a detecting sample to the reaction (s): `latency + signal_cycle`.
    #[must_use]
    pub fn max_delay(&self) -> f64 {
        self.latency + self.signal_cycle
    }

    /// Whether the measured force of a sample exceeds the threshold: `force` is the contact
    /// force on the peg `(Fx, Fy, Fz)` (any frame with z along the insertion axis, N), `key` the
    /// case's key and `sample` the sample's index on the case's clock.
    #[inline]
    #[must_use]
    pub fn triggers(&self, force: [f64; 3], key: u64, sample: u64) -> bool {
        let s = self.noise_n;
        let noisy = |c: usize| {
            if s > 0.0 {
                s.mul_add(noise(key, sample, c as u64), force[c])
            } else {
                force[c]
            }
        };
        let fz = noisy(2);
        let measured2 = match self.measure {
            Measure::Axial => fz * fz,
            Measure::Resultant => {
                let (fx, fy) = (noisy(0), noisy(1));
                fx.mul_add(fx, fy.mul_add(fy, fz * fz))
            }
        };
        measured2 > self.threshold_n * self.threshold_n
    }
}

/// Zero-mean, unit-variance noise for component `component` of sample `sample` of the case
/// keyed `key`: the sum of 12 uniforms minus 6 (Irwin-Hall; bounded by 6, its kurtosis 2.9
/// against a normal's 3), each uniform from the splitmix64 mixer of a distinct counter. Integer
/// operations and exact sums of 53-bit fractions only, so the same bits everywhere.
#[must_use]
pub fn noise(key: u64, sample: u64, component: u64) -> f64 {
    let base = mix(key ^ mix(sample.wrapping_mul(4).wrapping_add(component)));
    let mut sum = 0.0;
    for j in 0..12u64 {
        let bits = mix(base.wrapping_add(j.wrapping_mul(GOLDEN)));
        sum += (bits >> 11) as f64 * (1.0 / (1u64 << 53) as f64);
    }
    sum - 6.0
}

/// The phase of the controller's cycle for the case keyed `key`, as a fraction of the cycle, in
/// `[0, 1)`: a 53-bit uniform from the mixer of the counter no sample's noise uses (sample 0,
/// component 3).
#[must_use]
pub fn cycle_phase(key: u64) -> f64 {
    let bits = mix(key ^ mix(3));
    (bits >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

const GOLDEN: u64 = 0x9E37_79B9_7F4A_7C15;

/// The splitmix64 finaliser: a bijective mixer of 64-bit words.
#[inline]
fn mix(z: u64) -> u64 {
    let z = z.wrapping_add(GOLDEN);
    let z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    let z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sensor() -> WristSensor {
        WristSensor {
            sample_period: 1e-3,
            noise_n: 0.5,
            threshold_n: 5.0,
            measure: Measure::Resultant,
            latency: 2e-3,
            signal_cycle: 0.0,
        }
    }

    #[test]
    fn the_reaction_comes_at_the_first_tick_after_the_signal() {
        let realtime = sensor();
        assert_eq!(
            realtime.reaction_time(0.0123, 5).to_bits(),
            (0.0123f64 + 2e-3).to_bits()
        );
        let vplus = WristSensor {
            signal_cycle: 0.016,
            ..sensor()
        };
        assert_eq!(vplus.max_delay(), 2e-3 + 0.016);
        let mut phases = Vec::new();
        for key in 0..2000u64 {
            let phase = 0.016 * cycle_phase(key);
            phases.push(phase / 0.016);
            for t_detect in [0.0, 0.0071, 0.25, 1.3] {
                let t = vplus.reaction_time(t_detect, key);
                let t_s = t_detect + 2e-3;
                // A tick: phase + k T, at or after the signal, and the first one.
                let k = ((t - phase) / 0.016).round();
                assert!((t - (phase + k * 0.016)).abs() < 1e-12, "{t} not a tick");
                assert!(t >= t_s && t - t_s < 0.016, "{t} after {t_s}");
                assert_eq!(t.to_bits(), vplus.reaction_time(t_detect, key).to_bits());
            }
        }
        // The phase is uniform over the cycle: each tenth holds about a tenth of the keys.
        for d in 0..10 {
            let n = phases
                .iter()
                .filter(|&&u| u >= d as f64 / 10.0 && u < (d + 1) as f64 / 10.0)
                .count();
            assert!((150..250).contains(&n), "decile {d}: {n} of 2000");
        }
        // A signal exactly on a tick is seen at that tick.
        let key = 11;
        let phase = 0.016 * cycle_phase(key);
        let on_tick = phase + 20.0 * 0.016 - 2e-3;
        let t = vplus.reaction_time(on_tick, key);
        assert!((t - (phase + 20.0 * 0.016)).abs() < 1e-12, "{t}");
    }

    #[test]
    fn noise_has_zero_mean_unit_variance_and_is_bounded() {
        let n = 200_000u64;
        let (mut sum, mut sum2, mut worst) = (0.0, 0.0, 0.0f64);
        for k in 0..n {
            let x = noise(7, k, k % 3);
            sum += x;
            sum2 += x * x;
            worst = worst.max(x.abs());
        }
        let mean = sum / n as f64;
        let var = sum2 / n as f64 - mean * mean;
        // Standard errors: 1/sqrt(n) = 0.0022 for the mean, about 0.003 for the variance.
        assert!(mean.abs() < 0.01, "mean {mean}");
        assert!((var - 1.0).abs() < 0.015, "variance {var}");
        assert!(worst < 6.0 && worst > 3.5, "largest {worst}");
    }

    #[test]
    fn noise_depends_on_key_sample_and_component_alone() {
        assert_eq!(noise(3, 10, 1).to_bits(), noise(3, 10, 1).to_bits());
        let others = [noise(4, 10, 1), noise(3, 11, 1), noise(3, 10, 2)];
        assert!(others.iter().all(|&x| x != noise(3, 10, 1)));
        // Neighbouring keys are uncorrelated.
        let n = 20_000u64;
        let c: f64 = (0..n)
            .map(|k| noise(k, 5, 0) * noise(k + 1, 5, 0))
            .sum::<f64>()
            / n as f64;
        assert!(c.abs() < 0.03, "correlation {c}");
    }

    #[test]
    fn triggers_on_the_measure_above_the_threshold() {
        let quiet = WristSensor {
            noise_n: 0.0,
            ..sensor()
        };
        assert!(!quiet.triggers([3.0, 0.0, 4.0], 0, 0)); // |F| = 5: not above
        assert!(quiet.triggers([3.0, 0.0, 4.001], 0, 0));
        let axial = WristSensor {
            measure: Measure::Axial,
            ..quiet
        };
        assert!(!axial.triggers([100.0, 0.0, 4.9], 0, 0));
        assert!(axial.triggers([0.0, 0.0, -5.1], 0, 0));
        // With noise, a force well inside the threshold never triggers (bounded noise).
        let noisy = sensor();
        assert!((0..10_000).all(|k| !noisy.triggers([0.0, 0.0, 1.0], 9, k)));
    }

    #[test]
    fn checks_name_the_field() {
        let dt = 1e-4;
        assert_eq!(sensor().steps_per_sample(dt), Ok(10));
        let field = |s: WristSensor| match s.steps_per_sample(dt) {
            Err(Error::Parameter { field, .. }) => field,
            other => panic!("expected an error, got {other:?}"),
        };
        assert_eq!(
            field(WristSensor {
                threshold_n: 2.5,
                ..sensor()
            }),
            "sensor.threshold_n"
        );
        assert_eq!(
            field(WristSensor {
                sample_period: 1.5e-4,
                ..sensor()
            }),
            "sensor.sample_period"
        );
        assert_eq!(
            field(WristSensor {
                sample_period: 0.0,
                ..sensor()
            }),
            "sensor.sample_period"
        );
        assert_eq!(
            field(WristSensor {
                latency: 0.0,
                ..sensor()
            }),
            "sensor.latency"
        );
        assert_eq!(
            field(WristSensor {
                latency: 5e-5,
                ..sensor()
            }),
            "sensor.latency"
        );
        assert_eq!(
            field(WristSensor {
                noise_n: -1.0,
                ..sensor()
            }),
            "sensor.noise_n"
        );
        assert_eq!(
            field(WristSensor {
                signal_cycle: -1e-3,
                ..sensor()
            }),
            "controller.signal_cycle"
        );
    }
}
