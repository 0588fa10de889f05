//! Cost of the closed loop ([`simulate_insertion_batch`], fixed-step RK4) on each instruction
//! set, per case-step, and a breakdown of one step into its components; with a check that every
//! instruction set and thread count gives the same bits.
//!
//! ```text
//! cargo bench -p peginsert-core --features bench-api --bench closed_loop              # 2,048 cases, best of 5
//! cargo bench -p peginsert-core --features bench-api --bench closed_loop -- --quick   # 512 cases, best of 3
//! cargo bench -p peginsert-core --features bench-api --bench closed_loop -- --cases 4096 --repeats 7
//! ```
//!
//! **The workload** is the study's, as `benches/bench_insertion.py` runs it ("the plan's window"):
//! the default robot (`python/peginsert/data/adept_one.toml`, read at compile time), the default
//! scenario's row (a 20 mm peg with a 1 mm x 45 deg chamfer into a 20.05 mm sharp hole, off by
//! (-0.3, -0.1) mm and 0.1 deg), each case's `dx`, `dy` drawn around it (normal, 30 um rms, from
//! a seeded generator: not numpy's numbers), following the nominal varying-speed plan's
//! verification window (approach stop, touch, chamfer crossing, bore, settle: 1,686 steps of
//! dt = 1e-4 s; `bench_insertion.py` counts 1,685, rounding), no sensor, no samples (the per-case summaries only, as a study runs). The
//! window's knots are `plan_insertion(Scenario.default(), baseline=False).varying.profile
//! .window(window_start)`, printed once from Python and written out below. A second run with a
//! sample every 10 steps checks the sampled outputs too (it is not timed).
//!
//! **The whole loop** is timed as in `benches/response.rs`: a hand-rolled timer (`harness =
//! false`, no criterion), one warm-up run then `--repeats` runs, the best reported with the
//! spread `max/min - 1`, in nanoseconds per case-step per core; and (1) the least CPU time of
//! the process's threads over the runs (`CLOCK_PROCESS_CPUTIME_ID`) per case-step, which on a
//! machine shared with other work leaves out the waits for a CPU (figures compared side by side
//! with another build use it). `--isa NAME` runs one instruction set only, `--no-breakdown`
//! skips the breakdown. The portable kernels (scalar, a libm call per fused multiply-add) run
//! the first eighth of the cases. Every output field of
//! every run is compared bit for bit with the first instruction set's single-threaded run (and a
//! case run alone with the same case in the batch); a digest of all the bits is printed, so that
//! two builds can be compared by eye. Exits non-zero on any difference.
//!
//! **The breakdown** (`closed_loop/breakdown.rs`) times each component of a step alone on the
//! states of a real run; see that file for the method and its limits.

#[path = "common/splitmix.rs"]
#[allow(dead_code)] // each bench uses some of its draws
mod splitmix;
use splitmix::SplitMix64;

#[path = "common/options.rs"]
#[allow(dead_code)] // each bench reads some of the options
mod options;
use options::Options;

use std::f64::consts::{FRAC_PI_2, FRAC_PI_4};
use std::process::ExitCode;
use std::time::Instant;

use peginsert_core::lanes::Isa;
use peginsert_core::{
    Command, Dtype, FieldView, InsertionBuffers, InsertionOutputs, InsertionSetup, Integrator,
    LaneEnd, N_COLUMNS, OUTPUT_FIELDS, Profile, Scara, ScaraParams, Status, TimeGrid, batch,
    simulate_insertion_batch,
};

#[path = "closed_loop/breakdown.rs"]
mod breakdown;

#[path = "../tests/common/adept_one.rs"]
mod adept_one_toml;

const DT: f64 = 1e-4;
const SEED: u64 = 20_261_214;
/// The default scenario's insertion pose (rad).
const Q0: [f64; 3] = [0.0, FRAC_PI_2, -FRAC_PI_2];
/// `Scenario.default().row()`: dx, dy, dyaw, dz, peg width, chamfer width, angle, hole width,
/// chamfer width, angle, friction, servo stiffness and damping scales, contact stiffness,
/// damping.
const ROW: [f64; N_COLUMNS] = [
    -0.0003,
    -0.0001,
    0.001_745_329_251_994_329_6,
    0.0,
    0.02,
    0.001,
    FRAC_PI_4,
    0.02005,
    0.0,
    FRAC_PI_4,
    0.1,
    1.0,
    1.0,
    1.0e7,
    1500.0,
];
/// The nominal plan's verification window, `(t, z, v, a)` per segment (s, m, m/s, m/s^2).
const KNOTS: [[f64; 4]; 18] = [
    [0.0, -0.000_500_000_000_000_000_4, 0.0, 10.0],
    [
        0.010_991_228_320_801_988,
        0.000_104_035_499_999_998_59,
        0.109_912_283_208_019_93,
        -10.0,
    ],
    [
        0.021_982_456_641_603_976,
        0.000_708_070_999_999_997_6,
        0.0,
        10.0,
    ],
    [
        0.023_487_456_641_603_982,
        0.000_719_396_124_999_997_6,
        0.015_05,
        0.0,
    ],
    [
        0.031_647_416_804_394_56,
        0.000_842_203_525_449_995_9,
        0.015_05,
        -10.0,
    ],
    [
        0.032_202_716_804_394_57,
        0.000_849_018_999_999_996,
        0.009_497,
        0.0,
    ],
    [
        0.041_093_482_499_667_1,
        0.000_933_454_601_807_999_3,
        0.009_497,
        -10.0,
    ],
    [
        0.041_970_722_499_667_1,
        0.000_937_937_999_999_999_3,
        0.000_724_6,
        0.0,
    ],
    [
        0.060_695_536_189_976_97,
        0.000_951_505_999_999_997_8,
        0.000_724_6,
        10.0,
    ],
    [
        0.060_946_876_189_976_96,
        0.000_952_003_979_941_997_8,
        0.003_238,
        0.0,
    ],
    [
        0.070_007_101_344_393_06,
        0.000_981_340_988_991_997,
        0.003_238,
        -10.0,
    ],
    [
        0.070_244_621_344_393_05,
        0.000_981_827_999_999_997,
        0.000_862_8,
        0.0,
    ],
    [
        0.088_970_861_492_750_44,
        0.000_997_984_999_999_999_8,
        0.000_862_8,
        10.0,
    ],
    [
        0.089_239_981_492_750_45,
        0.000_998_579_324_608,
        0.003_554,
        0.0,
    ],
    [
        0.098_258_025_834_899_79,
        0.001_030_629_454_199_998_7,
        0.003_554,
        -10.0,
    ],
    [
        0.098_613_425_834_899_79,
        0.001_031_260_999_999_998_6,
        0.0,
        10.0,
    ],
    [
        0.128_561_278_846_426_35,
        0.005_515_630_500_000_001,
        0.299_478_530_115_265_6,
        -10.0,
    ],
    [
        0.158_509_131_857_952_93,
        0.010_000_000_000_000_002,
        0.0,
        0.0,
    ],
];
/// Ends of the phases touch, chamfer, bore (s); settle runs on.
const PHASE_ENDS: [f64; 3] = [
    0.021_982_456_641_603_976,
    0.098_613_425_834_899_79,
    0.158_509_131_857_952_93,
];
/// The window's duration (s): the plan's cycle time less the window's start, plus 10 ms.
const DURATION: f64 = 0.168_509_131_857_952_94;

/// The default robot, `python/peginsert/data/adept_one.toml` (illustrative dynamics).
pub(crate) fn adept_one() -> Scara {
    Scara::try_new(adept_one_toml::adept_params()).expect("the default robot is valid")
}

/// The window's command.
pub(crate) fn command() -> Command {
    Command::plain(Profile::try_new("window", KNOTS.to_vec(), PHASE_ENDS.to_vec()).expect("valid"))
}

/// `n` scenario rows: the default's, the offsets of all but the first drawn around it.
pub(crate) fn rows(n: usize) -> Vec<[f64; N_COLUMNS]> {
    let mut g = SplitMix64(SEED);
    (0..n)
        .map(|i| {
            let mut r = ROW;
            if i > 0 {
                r[0] += 3e-5 * g.normal();
                r[1] += 3e-5 * g.normal();
            }
            r
        })
        .collect()
}

/// The grid of the window, sampled every `sample_every` steps.
pub(crate) fn grid(sample_every: usize) -> TimeGrid {
    TimeGrid::try_new(DT, DURATION, sample_every).expect("valid grid")
}

/// The batch's shared setup (the default scenario's contact and limits).
pub(crate) fn setup<'a>(
    robot: &'a Scara,
    commands: &'a [Command],
    grid: TimeGrid,
) -> InsertionSetup<'a> {
    InsertionSetup {
        robot,
        q0: Q0,
        friction_velocity: 2e-3,
        sensor_height: 0.1,
        force_scale: 100.0,
        grid,
        commands,
        sensor: None,
        abort: None,
        reacted_end: LaneEnd::Grid,
        integrator: Integrator::Fixed,
    }
}

/// Every output field of one run: the core's own buffers.
struct Outputs(InsertionOutputs);

impl Outputs {
    fn new(n: usize, samples: usize, phases: usize) -> Self {
        Self(InsertionOutputs::try_new(n, samples, phases).expect("a small request"))
    }

    fn buffers(&mut self) -> InsertionBuffers<'_> {
        self.0.buffers()
    }

    /// The bits of every value, field after field (each field's per-case chunk for the first
    /// `k` of `n` cases).
    fn bits(&self, k: usize, n: usize) -> Vec<u64> {
        let mut out = Vec::new();
        for (_, view) in self.0.fields() {
            match view {
                FieldView::F64(a) => out.extend(a[..a.len() / n * k].iter().map(|x| x.to_bits())),
                FieldView::U32(a) => out.extend(a[..a.len() / n * k].iter().map(|&x| u64::from(x))),
                FieldView::U8(a) => out.extend(a[..a.len() / n * k].iter().map(|&x| u64::from(x))),
            }
        }
        out
    }

    /// The status of every case.
    fn status(&self) -> &[u8] {
        match self.0.fields().find(|(f, _)| f.name == "status") {
            Some((_, FieldView::U8(a))) => a,
            _ => unreachable!("the table has a u8 status"),
        }
    }
}

/// CPU time of every thread of this process so far (s), `clock_gettime(CLOCK_PROCESS_CPUTIME_ID)`
/// (to the nanosecond): on a shared machine, unlike the wall clock, it leaves out the time the
/// threads wait for a CPU (not what other work on the same core does to the caches). NaN off
/// 64-bit Linux.
#[cfg(all(target_os = "linux", target_pointer_width = "64"))]
pub(crate) fn cpu_seconds() -> f64 {
    /// `struct timespec` of 64-bit Linux.
    #[repr(C)]
    struct Timespec {
        sec: i64,
        nsec: i64,
    }
    unsafe extern "C" {
        fn clock_gettime(clock: i32, tp: *mut Timespec) -> i32;
    }
    const CLOCK_PROCESS_CPUTIME_ID: i32 = 2;
    let mut t = Timespec { sec: 0, nsec: 0 };
    // SAFETY: clock_gettime (libc, which std links) writes one timespec through a valid pointer.
    let rc = unsafe { clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &raw mut t) };
    if rc == 0 {
        t.sec as f64 + t.nsec as f64 * 1e-9
    } else {
        f64::NAN
    }
}

/// CPU time (s): not measured here.
#[cfg(not(all(target_os = "linux", target_pointer_width = "64")))]
pub(crate) fn cpu_seconds() -> f64 {
    f64::NAN
}

/// FNV-1a over the bits: a digest to compare two builds by.
fn digest(bits: &[u64]) -> u64 {
    bits.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ b).wrapping_mul(0x0100_0000_01b3)
    })
}

/// Runs the batch of `rows` on `threads` threads into `out`.
fn run(setup: &InsertionSetup<'_>, rows: &[[f64; N_COLUMNS]], threads: usize, out: &mut Outputs) {
    let n = rows.len();
    let (ids, keys) = (vec![0usize; n], vec![0u64; n]);
    batch::install(Some(threads), || {
        simulate_insertion_batch(setup, rows, &ids, &keys, out.buffers())
    })
    .expect("a pool of this size starts")
    .expect("the workload is valid");
}

struct Args {
    cases: usize,
    repeats: usize,
    breakdown: bool,
    /// Only this instruction set (None: every one the CPU has).
    isa: Option<String>,
}

fn parse_args() -> Args {
    let o = Options::from_env();
    let (cases, repeats) = if o.flag("--quick") {
        (512, 3)
    } else {
        (2048, 5)
    };
    Args {
        cases: o.number("--cases").map_or(cases, |c| c.max(16)),
        repeats: o.number("--repeats").map_or(repeats, |r| r.max(1)),
        breakdown: !o.flag("--no-breakdown"),
        isa: o.value("--isa").map(str::to_owned),
    }
}

/// The ISAs this CPU has, best first (only `--isa`'s, if given).
fn isas() -> Vec<Isa> {
    let only = parse_args().isa;
    [Isa::Avx512, Isa::Avx2, Isa::Portable]
        .into_iter()
        .filter(|&i| Isa::select(i) == i)
        .filter(|i| only.as_deref().is_none_or(|o| o == i.name()))
        .collect()
}

fn cpu_model() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|m| m.trim().to_owned())
        })
        .unwrap_or_else(|| "unknown CPU".to_owned())
}

fn main() -> ExitCode {
    let args = parse_args();
    let robot = adept_one();
    let commands = [command()];
    let grid = grid(1);
    let setup = setup(&robot, &commands, grid);
    let rows = rows(args.cases);
    let n = rows.len();
    let steps = grid.n_steps();
    let phases = commands[0].n_phases();
    let cores = std::thread::available_parallelism().map_or(1, usize::from);
    let detected = Isa::detect();
    println!(
        "peginsert-core closed loop (simulate_insertion_batch, fixed step): {n} cases x {steps} \
         RK4 steps (dt = {DT} s), the plan's window, no samples; best of {}; {} ({cores} logical \
         CPUs); best ISA on this CPU: {}",
        args.repeats,
        cpu_model(),
        detected.name()
    );
    println!(
        "| isa      | threads |  cases | best (s) | spread | ns per case-step per core | CPU ns (1) | bit-identical |"
    );
    println!(
        "|----------|---------|--------|----------|--------|---------------------------|--------------|---------------|"
    );
    let mut reference: Option<Vec<u64>> = None;
    let mut all_identical = true;
    let mut reference_status = Vec::new();
    for isa in isas() {
        Isa::select(isa);
        let k = if isa == Isa::Portable {
            n.div_ceil(8)
        } else {
            n
        };
        let mut out = Outputs::new(k, 0, phases);
        for threads in [1usize, 2] {
            run(&setup, &rows[..k], threads, &mut out); // warm-up
            let mut times = Vec::with_capacity(args.repeats);
            let mut cpu = f64::INFINITY;
            for _ in 0..args.repeats {
                let (t, c) = (Instant::now(), cpu_seconds());
                run(&setup, &rows[..k], threads, &mut out);
                times.push(t.elapsed().as_secs_f64());
                cpu = cpu.min(cpu_seconds() - c);
            }
            let best = times.iter().copied().fold(f64::INFINITY, f64::min);
            let worst = times.iter().copied().fold(0.0, f64::max);
            let bits = out.bits(k, k);
            let identical = match &reference {
                None => {
                    reference_status = out.status().to_vec();
                    reference = Some(bits);
                    true
                }
                Some(r) => {
                    let per = r.len() / n;
                    bits.len() == per * k && same_prefix(r, &bits, n, k)
                }
            };
            all_identical &= identical;
            println!(
                "| {:<8} | {threads:>7} | {k:>6} | {best:8.3} | {:5.1}% | {:>25.1} | {:>12.1} | {:<13} |",
                isa.name(),
                100.0 * (worst / best - 1.0),
                1e9 * best * threads as f64 / (k * steps) as f64,
                1e9 * cpu / (k * steps) as f64,
                if identical { "yes" } else { "NO" }
            );
        }
    }
    Isa::select(detected);
    let reference = reference.expect("the portable kernels always run");
    let ok = reference_status
        .iter()
        .filter(|&&s| s == Status::Ok as u8)
        .count();
    // A case alone equals the same case in the batch.
    let mut alone = Outputs::new(1, 0, phases);
    run(&setup, &rows[3..4], 1, &mut alone);
    let mut batch = Outputs::new(n, 0, phases);
    run(&setup, &rows, 1, &mut batch);
    let alone_ok = alone.bits(1, 1) == case_bits(&batch.bits(n, n), n, 3);
    all_identical &= alone_ok;
    println!(
        "{ok}/{n} cases ok; case 3 alone equals case 3 in the batch: {}; digest of every output \
         bit (summaries, {n} cases): {:016x}",
        if alone_ok { "yes" } else { "NO" },
        digest(&reference)
    );
    // The sampled outputs too (every 10 steps), once per ISA: not timed.
    let sampled_grid = self::grid(10);
    let sampled = self::setup(&robot, &commands, sampled_grid);
    let m = n.min(64);
    let mut first: Option<Vec<u64>> = None;
    for isa in isas() {
        Isa::select(isa);
        let mut out = Outputs::new(m, sampled_grid.n_samples(), phases);
        run(&sampled, &rows[..m], 2, &mut out);
        let bits = out.bits(m, m);
        match &first {
            None => {
                println!(
                    "sampled every 10 steps ({m} cases): digest {:016x}",
                    digest(&bits)
                );
                first = Some(bits);
            }
            Some(f) => {
                let same = *f == bits;
                all_identical &= same;
                println!(
                    "sampled every 10 steps on {}: {}",
                    isa.name(),
                    if same { "bit-identical" } else { "DIFFERS" }
                );
            }
        }
    }
    Isa::select(detected);
    if args.breakdown {
        all_identical &= breakdown::report(&setup, &rows, args.repeats);
    }
    if all_identical {
        println!("every instruction set and thread count gave bit-identical outputs");
        ExitCode::SUCCESS
    } else {
        println!("MISMATCH: some run differs from the reference");
        ExitCode::FAILURE
    }
}

/// Whether `bits` (all fields of the first `k` cases) is the prefix of every field of `r` (all
/// fields of `n` cases), field by field.
fn same_prefix(r: &[u64], bits: &[u64], n: usize, k: usize) -> bool {
    let (mut i, mut j) = (0, 0);
    for per_case in field_sizes() {
        if r[i..i + per_case * k] != bits[j..j + per_case * k] {
            return false;
        }
        i += per_case * n;
        j += per_case * k;
    }
    true
}

/// Case `c`'s values of every field, from all fields of `n` cases.
fn case_bits(r: &[u64], n: usize, c: usize) -> Vec<u64> {
    let mut out = Vec::new();
    let mut i = 0;
    for per_case in field_sizes() {
        out.extend_from_slice(&r[i + per_case * c..i + per_case * (c + 1)]);
        i += per_case * n;
    }
    out
}

/// The values per case of every field without samples, in the order of [`Outputs::bits`].
fn field_sizes() -> Vec<usize> {
    let phases = PHASE_ENDS.len() + 1;
    [Dtype::F64, Dtype::U32, Dtype::U8]
        .into_iter()
        .flat_map(|d| OUTPUT_FIELDS.iter().filter(move |f| f.dtype == d))
        .map(|f| f.per_case.len(0, phases).expect("small"))
        .collect()
}
