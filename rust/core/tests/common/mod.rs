//! Shared helpers of the integration tests: the illustrative Adept One, random robots and poses
//! from a small deterministic generator, finite differences, and a driver that runs a batch into
//! owned buffers.

#![allow(dead_code)]

use peginsert_core::{
    ResponseOutputs, Scara, ScaraParams, TimeGrid, WrenchFrame, simulate_response_batch,
};

pub const DEG: f64 = std::f64::consts::PI / 180.0;

mod adept_one;

/// The default robot's parameters: `python/peginsert/data/adept_one.toml`, read at compile time.
pub use adept_one::adept_params;

pub fn adept() -> Scara {
    Scara::try_new(adept_params()).expect("the Adept One parameters are valid")
}

/// A pose with the elbow well bent and the tool yaw nonzero.
pub const POSE: [f64; 3] = [0.3, 1.2, -0.8];
/// A step wrench (N, N, N m).
pub const WRENCH: [f64; 3] = [30.0, -20.0, 2.0];

/// SplitMix64: a tiny deterministic generator (no dev-dependency needed).
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Self(seed)
    }

    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `[lo, hi)`.
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        let unit = (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
        lo + (hi - lo) * unit
    }

    pub fn vec3(&mut self, lo: [f64; 3], hi: [f64; 3]) -> [f64; 3] {
        [
            self.uniform(lo[0], hi[0]),
            self.uniform(lo[1], hi[1]),
            self.uniform(lo[2], hi[2]),
        ]
    }

    /// A pose inside (-pi, pi) on every joint.
    pub fn pose(&mut self) -> [f64; 3] {
        self.vec3([-2.5, -2.8, -2.5], [2.5, 2.8, 2.5])
    }
}

/// A random, physically plausible SCARA (sizes and gains within a decade of the Adept One),
/// with joint limits (-pi, pi).
pub fn random_params(rng: &mut Rng) -> ScaraParams {
    let (a1, a2) = (rng.uniform(0.15, 0.7), rng.uniform(0.15, 0.7));
    let pi = std::f64::consts::PI;
    ScaraParams {
        link_lengths: [a1, a2],
        masses: rng.vec3([2.0, 1.0, 0.2], [30.0, 20.0, 5.0]),
        com_distances: [rng.uniform(0.0, a1), rng.uniform(0.0, a2)],
        inertias: rng.vec3([0.02, 0.01, 0.002], [1.0, 0.5, 0.05]),
        servo_stiffness: rng.vec3([3e3, 1e3, 50.0], [5e4, 2e4, 1000.0]),
        servo_damping: rng.vec3([0.0; 3], [200.0, 60.0, 2.0]),
        joint_limits: [[-pi, pi]; 3],
        ..adept_params()
    }
}

pub fn random_robot(rng: &mut Rng) -> Scara {
    Scara::try_new(random_params(rng)).expect("random parameters are valid")
}

/// `d f / d x_j` by central differences, as columns.
pub fn central_difference(f: impl Fn([f64; 3]) -> [f64; 3], x: [f64; 3], h: f64) -> [[f64; 3]; 3] {
    let mut d = [[0.0; 3]; 3];
    for j in 0..3 {
        let (mut xp, mut xm) = (x, x);
        xp[j] += h;
        xm[j] -= h;
        let (fp, fm) = (f(xp), f(xm));
        for i in 0..3 {
            d[i][j] = (fp[i] - fm[i]) / (2.0 * h);
        }
    }
    d
}

pub fn max_abs_diff(a: &[[f64; 3]; 3], b: &[[f64; 3]; 3]) -> f64 {
    let mut m: f64 = 0.0;
    for i in 0..3 {
        for j in 0..3 {
            m = m.max((a[i][j] - b[i][j]).abs());
        }
    }
    m
}

pub fn mat_vec(a: &[[f64; 3]; 3], x: [f64; 3]) -> [f64; 3] {
    [0, 1, 2].map(|i| (0..3).map(|k| a[i][k] * x[k]).sum())
}

pub fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Owned outputs of a batch: `(N, S, 3)` arrays flattened, and statuses.
#[derive(Debug, Clone, PartialEq)]
pub struct Run {
    pub n: usize,
    pub samples: usize,
    pub q: Vec<f64>,
    pub qd: Vec<f64>,
    pub deflection: Vec<f64>,
    pub rate: Vec<f64>,
    pub status: Vec<u8>,
    pub steps: Vec<u32>,
    pub rejected: Vec<u32>,
}

impl Run {
    /// Sample `s` of case `i` of an output array.
    pub fn at(&self, field: &[f64], i: usize, s: usize) -> [f64; 3] {
        let b = (i * self.samples + s) * 3;
        [field[b], field[b + 1], field[b + 2]]
    }

    /// The values of case `i` of every array, as bits (NaN-aware bitwise comparison).
    pub fn case_bits(&self, i: usize) -> Vec<u64> {
        let per = self.samples * 3;
        [&self.q, &self.qd, &self.deflection, &self.rate]
            .iter()
            .flat_map(|a| a[i * per..(i + 1) * per].iter().map(|x| x.to_bits()))
            .collect()
    }
}

pub fn simulate(
    robot: &Scara,
    q0s: &[[f64; 3]],
    wrenches: &[[f64; 3]],
    frame: WrenchFrame,
    grid: &TimeGrid,
) -> Run {
    simulate_with(
        robot,
        q0s,
        wrenches,
        frame,
        grid,
        peginsert_core::Integrator::Fixed,
    )
}

pub fn simulate_with(
    robot: &Scara,
    q0s: &[[f64; 3]],
    wrenches: &[[f64; 3]],
    frame: WrenchFrame,
    grid: &TimeGrid,
    integrator: peginsert_core::Integrator,
) -> Run {
    let (n, samples) = (q0s.len(), grid.n_samples());
    let mut out = ResponseOutputs::try_new(n, samples).expect("a small batch");
    simulate_response_batch(robot, q0s, wrenches, frame, grid, integrator, out.buffers())
        .expect("valid inputs");
    let ResponseOutputs {
        q,
        qd,
        deflection,
        deflection_rate: rate,
        status,
        steps,
        rejected,
        ..
    } = out;
    Run {
        n,
        samples,
        q,
        qd,
        deflection,
        rate,
        status,
        steps,
        rejected,
    }
}

pub fn grid(dt: f64, duration: f64, sample_every: usize) -> TimeGrid {
    TimeGrid::try_new(dt, duration, sample_every).expect("valid grid")
}
