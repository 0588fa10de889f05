//! Throughput of [`simulate_response_batch`] on each instruction set, and a check that every
//! instruction set and thread count gives the same bits.
//!
//! ```text
//! cargo bench -p peginsert-core --bench response              # 10,000 cases, best of 3 (~20 s)
//! cargo bench -p peginsert-core --bench response -- --quick   # 2,000 cases (~5 s)
//! cargo bench -p peginsert-core --bench response -- --repeats 5 --cases 20000
//! ```
//!
//! The workload is the one of `benches/bench_response.py`: the default robot
//! (`python/peginsert/data/adept_one.toml`, read at compile time), 2,000 RK4 steps of
//! dt = 1e-4 s, hand-frame step wrenches, a sample every 100 steps; poses and wrenches from a
//! seeded generator over the same ranges (not the same numbers: this crate has no numpy). A hand-rolled
//! timer (`harness = false`, no criterion) keeps the workspace's dependencies unchanged: each
//! configuration is run once to warm up, then `--repeats` times; the best is reported with the
//! spread `max/min - 1`. The portable kernels (scalar, a libm call per fused multiply-add) are
//! timed on the first tenth of the cases. Exits non-zero if any output differs by a single bit
//! from the first instruction set's single-threaded run.

#[path = "common/splitmix.rs"]
#[allow(dead_code)] // each bench uses some of its draws
mod splitmix;
use splitmix::SplitMix64;

#[path = "common/options.rs"]
#[allow(dead_code)] // each bench reads some of the options
mod options;
use options::Options;

use std::process::ExitCode;
use std::time::Instant;

use peginsert_core::lanes::Isa;
use peginsert_core::{
    ResponseOutputs, Scara, ScaraParams, Status, TimeGrid, WrenchFrame, batch,
    simulate_response_batch,
};

const DT: f64 = 1e-4;
const DURATION: f64 = 0.2;
const SAMPLE_EVERY: usize = 100;
const SEED: u64 = 20_240_602;

#[path = "../tests/common/adept_one.rs"]
mod adept_one_toml;

/// The default robot, `python/peginsert/data/adept_one.toml` (illustrative dynamics).
fn adept_one() -> Scara {
    Scara::try_new(adept_one_toml::adept_params()).expect("the default robot is valid")
}

/// Poses over the workspace (elbow at least 0.3 rad from straight) and wrenches of up to
/// 40 N and 2 N m, as in the Python benchmark.
fn workload(n: usize) -> (Vec<[f64; 3]>, Vec<[f64; 3]>) {
    let mut g = SplitMix64(SEED);
    let mut q0s = Vec::with_capacity(n);
    let mut wrenches = Vec::with_capacity(n);
    for _ in 0..n {
        let elbow_sign = if g.uniform() < 0.5 { -1.0 } else { 1.0 };
        q0s.push([
            g.range(-2.4, 2.4),
            elbow_sign * g.range(0.3, 2.3),
            g.range(-3.0, 3.0),
        ]);
        wrenches.push([
            g.range(-40.0, 40.0),
            g.range(-40.0, 40.0),
            g.range(-2.0, 2.0),
        ]);
    }
    (q0s, wrenches)
}

/// The output arrays of one run: the core's own buffers.
struct Outputs(ResponseOutputs);

impl Outputs {
    fn new(n: usize, grid: &TimeGrid) -> Self {
        Self(ResponseOutputs::try_new(n, grid.n_samples()).expect("a small request"))
    }

    /// True when every value of the first `k` cases has the same bits as in `other` (NaN
    /// included).
    fn same_prefix(&self, other: &Self, k: usize) -> bool {
        let (a, b) = (&self.0, &other.0);
        let len = k * a.sample_dims()[1] * 3;
        let same = |x: &[f64], y: &[f64]| {
            x.len() >= len
                && y.len() >= len
                && x[..len]
                    .iter()
                    .zip(&y[..len])
                    .all(|(p, q)| p.to_bits() == q.to_bits())
        };
        same(&a.q, &b.q)
            && same(&a.qd, &b.qd)
            && same(&a.deflection, &b.deflection)
            && same(&a.deflection_rate, &b.deflection_rate)
            && a.status[..k] == b.status[..k]
            && a.steps[..k] == b.steps[..k]
            && a.rejected[..k] == b.rejected[..k]
    }
}

fn run(
    robot: &Scara,
    q0s: &[[f64; 3]],
    wrenches: &[[f64; 3]],
    grid: &TimeGrid,
    threads: usize,
    out: &mut Outputs,
) {
    batch::install(Some(threads), || {
        simulate_response_batch(
            robot,
            q0s,
            wrenches,
            WrenchFrame::Hand,
            grid,
            peginsert_core::Integrator::Fixed,
            out.0.buffers(),
        )
    })
    .expect("a pool of this size starts")
    .expect("the workload is valid");
}

struct Args {
    cases: usize,
    repeats: usize,
}

fn parse_args() -> Args {
    let o = Options::from_env();
    Args {
        cases: o
            .number("--cases")
            .unwrap_or(if o.flag("--quick") { 2_000 } else { 10_000 }),
        repeats: o.number("--repeats").map_or(3, |r| r.max(1)),
    }
}

fn main() -> ExitCode {
    let args = parse_args();
    let robot = adept_one();
    let grid = TimeGrid::try_new(DT, DURATION, SAMPLE_EVERY).expect("valid grid");
    let (q0s, wrenches) = workload(args.cases);
    let n = q0s.len();
    let cores = std::thread::available_parallelism().map_or(1, usize::from);
    let detected = Isa::detect();
    println!(
        "peginsert-core simulate_response_batch: {n} cases x {} RK4 steps (dt = {DT} s), hand frame, \
         sample every {SAMPLE_EVERY}; best of {}; {cores} logical CPUs; best ISA on this CPU: {}",
        grid.n_steps(),
        args.repeats,
        detected.name()
    );
    println!(
        "| isa      | threads |  cases | best (s) | spread | traj-steps/s | per core  | bit-identical |"
    );
    println!(
        "|----------|---------|--------|----------|--------|--------------|-----------|---------------|"
    );

    let mut reference: Option<(Isa, Outputs)> = None;
    let mut all_identical = true;
    let (mut best_of_detected, mut k_detected) = ([f64::NAN; 2], n);
    for isa in [Isa::Avx512, Isa::Avx2, Isa::Portable] {
        if Isa::select(isa) != isa {
            println!("| {:<8} | not supported by this CPU: skipped", isa.name());
            continue;
        }
        // The portable kernels are scalar with a libm call per fused multiply-add, some 40x
        // slower: they are timed on the first tenth of the cases (each case is independent, so
        // those outputs are a prefix of the reference's).
        let k = if isa == Isa::Portable {
            n.div_ceil(10)
        } else {
            n
        };
        let mut out = Outputs::new(k, &grid);
        for threads in [1usize, 2] {
            run(&robot, &q0s[..k], &wrenches[..k], &grid, threads, &mut out); // warm-up
            let mut times = Vec::with_capacity(args.repeats);
            for _ in 0..args.repeats {
                let t = Instant::now();
                run(&robot, &q0s[..k], &wrenches[..k], &grid, threads, &mut out);
                times.push(t.elapsed().as_secs_f64());
            }
            let best = times.iter().copied().fold(f64::INFINITY, f64::min);
            let worst = times.iter().copied().fold(0.0, f64::max);
            let identical = match &reference {
                None => {
                    reference = Some((isa, std::mem::replace(&mut out, Outputs::new(k, &grid))));
                    true
                }
                Some((_, r)) => out.same_prefix(r, k),
            };
            all_identical &= identical;
            if isa == detected {
                best_of_detected[threads - 1] = best;
                k_detected = k;
            }
            let rate = (k * grid.n_steps()) as f64 / best;
            println!(
                "| {:<8} | {threads:>7} | {k:>6} | {best:8.3} | {:5.1}% | {rate:12.3e} | {:9.3e} | {:<13} |",
                isa.name(),
                100.0 * (worst / best - 1.0),
                rate / threads as f64,
                if identical { "yes" } else { "NO" }
            );
        }
    }
    Isa::select(detected);
    // The fixed cost of a call: input checks, the per-case dt check, the first sample; one step.
    let one_step = TimeGrid::try_new(DT, DT, 1).expect("valid grid");
    let k = k_detected;
    let mut out = Outputs::new(k, &one_step);
    for threads in [1usize, 2] {
        run(
            &robot,
            &q0s[..k],
            &wrenches[..k],
            &one_step,
            threads,
            &mut out,
        );
        let fixed = (0..args.repeats)
            .map(|_| {
                let t = Instant::now();
                run(
                    &robot,
                    &q0s[..k],
                    &wrenches[..k],
                    &one_step,
                    threads,
                    &mut out,
                );
                t.elapsed().as_secs_f64()
            })
            .fold(f64::INFINITY, f64::min);
        let whole = best_of_detected[threads - 1];
        let kernel = (k * (grid.n_steps() - 1)) as f64 / (whole - fixed) / threads as f64;
        println!(
            "{} threads={threads}: fixed cost of a {k}-case call (1 step) {:.1} ms = {:.0}% of the run; \
             the other steps: {kernel:.3e} traj-steps/s per core",
            detected.name(),
            1e3 * fixed,
            100.0 * fixed / whole
        );
    }
    let (ref_isa, r) = reference.expect("the portable kernels always run");
    let r = &r.0;
    let ok = r.status.iter().filter(|&&s| s == Status::Ok as u8).count();
    println!(
        "reference: {} threads=1; {ok}/{n} cases ok; last deflection sample {:.9e} m",
        ref_isa.name(),
        r.deflection[r.deflection.len() - 3]
    );
    if all_identical {
        println!("every instruction set and thread count gave bit-identical outputs");
        ExitCode::SUCCESS
    } else {
        println!("MISMATCH: some run differs from the reference");
        ExitCode::FAILURE
    }
}
