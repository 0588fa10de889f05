//! Hooks for `benches/closed_loop.rs` alone (hidden; not part of the API and not stable): the
//! cost of each component of the fixed-step closed loop, timed alone on the states of a real run.
//!
//! The method: one block of [`LANES`] cases of the batch is run through the fixed-step loop
//! once, its right-hand side wrapped so as to keep the state of every evaluation (4 per step) of
//! every `stride`-th step, with its stage; then each component's inputs are computed from those
//! states, and each component is timed alone, as a loop over the kept evaluations (or steps)
//! compiled for the current instruction set like the kernel ([`crate::multiversion`]), in runs
//! of [`CHUNK`] states each looped over `passes` times (so that a run's inputs are in L1). Each
//! loop adds its outputs' bits into a checksum (a 64-bit add per lane: one vector instruction),
//! which keeps the work alive and lets the bench check that every instruction set computes the
//! same bits.
//!
//! Its limits: a component alone is not a component inside the kernel. Alone, its inputs come
//! from memory (L1) rather than registers, its outputs are folded rather than consumed, its
//! block-level branches (which pairs to skip) see the same states again on every pass, and it
//! does not overlap with its neighbours' work as it does in the kernel's instruction stream; the
//! kept steps are a sample of the run (every `stride`-th). So the parts do not sum to the whole;
//! [`Part::Whole`] rows (the right-hand side as the kernel evaluates it, on the same states,
//! and the real loop of the block) measure that gap.

use crate::dynamics::ServoTerms;
use crate::error::Result;
use crate::lanes::{LANES, Lanes};
use crate::rk4::{BlockRhs, Rk4, Stage};
use crate::scenario::{N_COLUMNS, Scenario};
use crate::status::Status;

use super::InsertionSetup;
use super::block::{Block, BlockOut, DEPTH, DEPTH_RATE, KernelSetup, State, park};
use super::bounds::out_of_bounds;
use super::kernel::insertion_block;
use super::rate_bound::RateBound;
use super::record::record_step;
use super::rhs::{
    Closed, Kinematics, arm_lane, frames, kinematics, pair_contact, pair_force, quill_lane,
    store_record,
};
use super::soa::{ContactLanes, FrameLanes, GeometryLanes, PegLanes, WrenchLanes};
use super::{N_KINDS, case_steps, kernel_setup};
use crate::contact::{corner_candidates, least_candidate};

/// What a row of the breakdown counts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Part {
    /// A component of one evaluation of the right-hand side (4 per step).
    Eval,
    /// A component of the step outside the right-hand side (once per step).
    Step,
    /// A whole, to compare the sum of the parts with.
    Whole,
}

/// One row of the breakdown.
#[derive(Debug, Clone)]
pub struct Component {
    /// What is timed.
    pub name: &'static str,
    /// What it counts.
    pub part: Part,
    /// Its cost per case-step (ns): an [`Part::Eval`] component's cost per evaluation times 4.
    pub ns_per_case_step: f64,
    /// The fold of its outputs' bits (the same on every instruction set).
    pub checksum: u64,
}

/// What the kept evaluations are like.
#[derive(Debug, Clone, Copy)]
pub struct Coverage {
    /// Evaluations kept.
    pub evals: usize,
    /// Of them, those with some tip below the top face (the contact pass runs).
    pub contact_evals: usize,
    /// Corner-side pairs (of 8) per kept evaluation whose forces are computed (some lane
    /// touches), on average.
    pub pairs_touching: f64,
    /// Pairs per kept evaluation that pass the reach test (their geometry is computed).
    pub pairs_reachable: f64,
    /// Pairs per kept evaluation that touch with some lane near an edge (the blend runs).
    pub pairs_blended: f64,
    /// Steps kept.
    pub steps: usize,
    /// Steps of the run.
    pub run_steps: usize,
}

/// The kept states and each component's inputs computed from them.
struct Kept {
    si: Vec<usize>,
    stage: Vec<Stage>,
    ys: Vec<State>,
    kins: Vec<Kinematics>,
    frames: Vec<Option<FrameLanes>>,
    contacts: Vec<[Option<ContactLanes>; 8]>,
    wrenches: Vec<WrenchLanes>,
    /// The times of the kept steps (s).
    ts: Vec<f64>,
}

/// The breakdown of block `block` of the batch `scenarios` (every case following
/// `setup.commands[0]`, keys 0) with the fixed step, every `stride`-th step kept; each
/// component timed `repeats` times by `clock` (s; the best kept), each time over `passes` loops
/// of the kept evaluations. The inputs must be valid (see [`super::simulate_insertion_batch`]); the
/// integrator is taken to be the fixed step whatever `setup` says.
pub fn breakdown(
    setup: &InsertionSetup<'_>,
    scenarios: &[[f64; N_COLUMNS]],
    block: usize,
    stride: usize,
    repeats: usize,
    passes: usize,
    clock: &dyn Fn() -> f64,
) -> Result<(Vec<Component>, Coverage)> {
    let n = scenarios.len();
    let steps_per_sample = setup
        .sensor
        .map(|s| s.steps_per_sample(setup.grid.dt()))
        .transpose()?;
    let rows: Vec<Scenario> = scenarios.iter().map(Scenario::from_row).collect();
    let rates = RateBound::at(setup.robot, setup);
    let mut k = kernel_setup(setup, steps_per_sample);
    k.integrator = crate::Integrator::Fixed;
    let per_case = case_steps(&rates, k.integrator, setup.grid.dt());
    let (ids, keys) = (vec![0usize; n], vec![0u64; n]);
    let gather = || Block::gather(block, n, &k, setup.q0, &rows, &ids, &keys, per_case);
    let kept = keep(&k, &mut gather(), stride.max(1));
    let n_steps = k.grid.n_steps();
    let touching: usize = kept
        .contacts
        .iter()
        .map(|c| c.iter().filter(|p| p.is_some()).count())
        .sum();
    let (mut reachable, mut blended) = (0, 0);
    for (kin, f) in kept.kins.iter().zip(&kept.frames) {
        if let Some(f) = f {
            let (r, e) = pair_stats(&gather().geo, &kin.peg, f);
            reachable += r;
            blended += e;
        }
    }
    let coverage = Coverage {
        pairs_reachable: reachable as f64 / kept.ys.len() as f64,
        pairs_blended: blended as f64 / kept.ys.len() as f64,
        evals: kept.ys.len(),
        contact_evals: kept.frames.iter().filter(|f| f.is_some()).count(),
        pairs_touching: touching as f64 / kept.ys.len() as f64,
        steps: kept.ts.len(),
        run_steps: n_steps,
    };
    let evals = kept.ys.len() * passes;
    let steps = kept.ts.len() * passes;
    let per_eval = |s: f64| 1e9 * s * 4.0 / (evals * LANES) as f64;
    let per_step = |s: f64| 1e9 * s / (steps * LANES) as f64;
    let mut rows_out = Vec::new();
    let mut row = |name, part, ns, checksum| {
        rows_out.push(Component {
            name,
            part,
            ns_per_case_step: ns,
            checksum,
        });
    };
    let b = gather();
    let time = |f: &mut dyn FnMut(&mut u64)| -> (f64, u64) {
        let mut sum = 0;
        f(&mut sum); // warm-up
        let mut best = f64::INFINITY;
        for _ in 0..repeats.max(1) {
            let mut s = 0;
            let t = clock();
            f(&mut s);
            best = best.min(clock() - t);
            sum = s;
        }
        (best, sum)
    };
    let (s, h) = time(&mut |h| time_kinematics(&k, &b, &kept, passes, h));
    row(
        "kinematics (joint trig, tool point, J_0, peg pose in the hole frame)",
        Part::Eval,
        per_eval(s),
        h,
    );
    let (s, h) = time(&mut |h| time_frames(&b, &kept, passes, h));
    row(
        "corner frames (yaw trig, peg-chamfer normalisation)",
        Part::Eval,
        per_eval(s),
        h,
    );
    let (s, h) = time(&mut |h| time_corners(&b, &kept, passes, h));
    row(
        "contact corners (8 pairs: reach test, candidates, least, blend)",
        Part::Eval,
        per_eval(s),
        h,
    );
    let (s, h) = time(&mut |h| time_forces(&k, &b, &kept, passes, h));
    row(
        "contact forces (normal, friction, moments; touching pairs)",
        Part::Eval,
        per_eval(s),
        h,
    );
    let terms = ServoTerms::of(&k.c);
    let (s, h) = time(&mut |h| time_arm(&k, terms, &b, &kept, passes, h));
    row(
        "arm (J_0^T F, joint servo, bias, mass solve)",
        Part::Eval,
        per_eval(s),
        h,
    );
    let (s, h) = time(&mut |h| time_quill(&k, &b, &kept, passes, h));
    row("quill servo", Part::Eval, per_eval(s), h);
    let (s, h) = time(&mut |h| time_store(&b, &kept, passes, h));
    row("record stores (first stage)", Part::Eval, per_eval(s), h);
    let (s, h) = time(&mut |h| time_rk4(passes * kept.ts.len(), h));
    row(
        "RK4 combination (4 stages' sums, 8 states)",
        Part::Step,
        per_step(s),
        h,
    );
    let mut cb = gather();
    let (s, h) = time(&mut |h| time_command(&k, &mut cb, &kept, passes, h));
    row(
        "command (depth, speed at the 3 stage times)",
        Part::Step,
        per_step(s),
        h,
    );
    let mut pb = gather();
    kept_record(&kept, &mut pb);
    let (s, h) = time(&mut |h| time_peaks(&k, &mut pb, &kept, passes, h));
    row(
        "peaks and first contact (record_step)",
        Part::Step,
        per_step(s),
        h,
    );
    let (s, h) = time(&mut |h| time_bounds(&k, &b, &kept, passes, h));
    row("bounds check", Part::Step, per_step(s), h);
    let steps_per_sense = k.sensor.map_or(0, |(_, m)| m);
    row(
        if steps_per_sense == 0 {
            "sensor (no sensor in this workload: not run)"
        } else {
            "sensor (not timed)"
        },
        Part::Step,
        0.0,
        0,
    );
    let mut rb = gather();
    let (s, h) = time(&mut |h| time_rhs(&k, terms, &mut rb, &kept, passes, h));
    row(
        "the right-hand side as the kernel evaluates it, x4",
        Part::Whole,
        per_eval(s),
        h,
    );
    let (s, h) = time(&mut |h| time_block(&k, &gather, h));
    row(
        "the whole loop of this block (insertion_block)",
        Part::Whole,
        1e9 * s / (n_steps * LANES) as f64,
        h,
    );
    Ok((rows_out, coverage))
}

/// Runs the fixed-step loop on `b` (without sensor, abort or samples: the breakdown's
/// workload), keeping every evaluation of every `stride`-th step and each component's inputs.
fn keep(k: &KernelSetup<'_>, b: &mut Block, stride: usize) -> Kept {
    let dt = k.grid.dt();
    let mut y: State = [[0.0; LANES]; 11];
    y[..3].copy_from_slice(&b.q0);
    b.command_step(k.commands, 0.0, dt);
    y[DEPTH] = b.cmd_z[0];
    y[DEPTH_RATE] = b.cmd_v[0];
    for l in 0..LANES {
        if b.status[l] != Status::Ok as u8 {
            park(b, &mut y, l);
        }
    }
    let mut log = Log {
        si: Vec::new(),
        stage: Vec::new(),
        ys: Vec::new(),
        on: false,
    };
    let terms = ServoTerms::of(&k.c);
    let mut stepper = Rk4::<11>::default();
    let mut ts = Vec::new();
    for step in 0..k.grid.n_steps() {
        let t = step as f64 * dt;
        b.command_step(k.commands, t, dt);
        log.on = step % stride == 0;
        if log.on {
            ts.push(t);
        }
        if terms.any() {
            stepper.step(&mut Logged::<true>::new(k, terms, b, &mut log), &mut y, dt);
        } else {
            stepper.step(&mut Logged::<false>::new(k, terms, b, &mut log), &mut y, dt);
        }
        record_step(k, b, t);
    }
    let kins: Vec<Kinematics> = log.ys.iter().map(|y| kinematics(&k.c, b, y)).collect();
    let frames: Vec<Option<FrameLanes>> = kins
        .iter()
        .map(|kin| any_below(&kin.peg).then(|| frames(b, &kin.peg)))
        .collect();
    let contacts: Vec<[Option<ContactLanes>; 8]> = kins
        .iter()
        .zip(&frames)
        .map(|(kin, f)| {
            f.as_ref()
                .map_or([const { None }; 8], |f| corners(b, &kin.peg, f))
        })
        .collect();
    let wrenches = kins
        .iter()
        .zip(&frames)
        .zip(&contacts)
        .map(|((kin, f), c)| {
            let mut w = WrenchLanes::default();
            if let Some(f) = f {
                forces(k, b, &kin.peg, f, c, &mut w);
            }
            w
        })
        .collect();
    Kept {
        si: log.si,
        stage: log.stage,
        ys: log.ys,
        kins,
        frames,
        contacts,
        wrenches,
        ts,
    }
}

/// Puts the record of a kept first stage in contact (the last one) into `b`, for the peaks.
fn kept_record(kept: &Kept, b: &mut Block) {
    if let Some(i) = (0..kept.ys.len())
        .rev()
        .find(|&i| kept.stage[i] == Stage::First && kept.frames[i].is_some())
    {
        let kin = &kept.kins[i];
        store_record(
            &mut b.rec,
            &kept.wrenches[i],
            &kin.peg,
            &kept.ys[i],
            &b.cmd_z[0],
        );
    }
}

/// The kept evaluations.
struct Log {
    si: Vec<usize>,
    stage: Vec<Stage>,
    ys: Vec<State>,
    on: bool,
}

/// The kernel's right-hand side, its evaluations logged.
struct Logged<'a, 'k, const EXTRAS: bool> {
    rhs: Closed<'a, 'k, EXTRAS>,
    log: &'a mut Log,
}

impl<'a, 'k, const EXTRAS: bool> Logged<'a, 'k, EXTRAS> {
    fn new(k: &'a KernelSetup<'k>, terms: ServoTerms, b: &'a mut Block, log: &'a mut Log) -> Self {
        Self {
            rhs: Closed {
                k,
                terms,
                b,
                keep: None,
            },
            log,
        }
    }
}

impl<const EXTRAS: bool> BlockRhs<11> for Logged<'_, '_, EXTRAS> {
    fn active(&self) -> usize {
        self.rhs.active()
    }

    fn eval(&mut self, stage: Stage, y: &State, dy: &mut State) {
        if self.log.on {
            self.log.si.push(match stage {
                Stage::First => 0,
                Stage::Middle => 1,
                Stage::Last => 2,
            });
            self.log.stage.push(stage);
            self.log.ys.push(*y);
        }
        self.rhs.eval(stage, y, dy);
    }
}

/// Whether some tip is below the top face (the contact pass runs).
#[inline(always)]
fn any_below(peg: &PegLanes) -> bool {
    peg.depth.iter().fold(false, |a, &d| a | (d > 0.0))
}

/// The eight pairs' contacts (None: the pair touches in no lane).
#[inline(always)]
fn corners(b: &Block, peg: &PegLanes, f: &FrameLanes) -> [Option<ContactLanes>; 8] {
    let g = &b.geo;
    [
        pair_contact::<0, 0>(g, peg, f),
        pair_contact::<0, 1>(g, peg, f),
        pair_contact::<1, 0>(g, peg, f),
        pair_contact::<1, 1>(g, peg, f),
        pair_contact::<2, 0>(g, peg, f),
        pair_contact::<2, 1>(g, peg, f),
        pair_contact::<3, 0>(g, peg, f),
        pair_contact::<3, 1>(g, peg, f),
    ]
}

/// The eight pairs' forces, added to `w`, for the pairs that touch.
#[inline(always)]
fn forces(
    k: &KernelSetup<'_>,
    b: &Block,
    peg: &PegLanes,
    f: &FrameLanes,
    c: &[Option<ContactLanes>; 8],
    w: &mut WrenchLanes,
) {
    let (g, laws) = (&b.geo, (&b.contact_k, &b.contact_c, k.friction_velocity));
    macro_rules! add {
        ($i:expr, $s:expr, $c:expr) => {
            if let Some(kc) = &c[$i] {
                pair_force::<$s, $c>(g, laws, peg, f, kc, w);
            }
        };
    }
    add!(0, 0, 0);
    add!(1, 0, 1);
    add!(2, 1, 0);
    add!(3, 1, 1);
    add!(4, 2, 0);
    add!(5, 2, 1);
    add!(6, 3, 0);
    add!(7, 3, 1);
}

/// Of the eight pairs, how many pass the reach test, and how many touch with some lane near an
/// edge (as [`pair_contact`] decides).
fn pair_stats(geo: &GeometryLanes, peg: &PegLanes, f: &FrameLanes) -> (usize, usize) {
    let (mut reachable, mut blended) = (0, 0);
    for side in 0..4 {
        for corner in 0..2 {
            let (mut reach, mut touching, mut near) = (false, false, false);
            for l in 0..LANES {
                let (x, y) = (peg.x[l], peg.y[l]);
                let c_n = [x, y, -x, -y][side];
                reach |= f.m[corner][l].mul_add(geo.peg_half[l], c_n) > geo.hole_half[l];
                let c = corner_candidates(
                    &geo.get(l),
                    c_n,
                    f.m[corner][l],
                    peg.depth[l],
                    f.inv_norm[corner][l],
                );
                let (best, w) = least_candidate(&c);
                touching |= best.overlap > 0.0;
                near |= w > 1.0;
            }
            reachable += usize::from(reach);
            blended += usize::from(reach && touching && near);
        }
    }
    (reachable, blended)
}

/// Adds the bits of `v` into the per-lane checksum `h` (a 64-bit integer add: one vector
/// instruction, so that the checksum costs little beside the work it checks).
#[inline(always)]
fn fold(h: &mut [u64; LANES], v: &Lanes) {
    for l in 0..LANES {
        h[l] = h[l].wrapping_add(v[l].to_bits());
    }
}

/// The kept evaluations (or steps) of `n`, in runs of [`CHUNK`]: each timer loops `passes`
/// times over one run before the next, so that a run's inputs are in L1 as the kernel's are.
fn chunks(n: usize) -> impl Iterator<Item = std::ops::Range<usize>> {
    (0..n).step_by(CHUNK).map(move |c| c..(c + CHUNK).min(n))
}

/// Kept evaluations per run of [`chunks`] (some 40 kB of inputs at most).
const CHUNK: usize = 8;

/// The lanes' checksums as one.
fn total(h: &[u64; LANES]) -> u64 {
    h.iter().fold(0, |a: u64, &x| a.rotate_left(7) ^ x)
}

crate::multiversion! {
    fn time_kinematics(k: &KernelSetup<'_>, b: &Block, kept: &Kept, passes: usize, out: &mut u64) {
        let mut h = [0u64; LANES];
        for r in chunks(kept.ys.len()) {
            for _ in 0..passes {
                for y in &kept.ys[r.clone()] {
                    let o = kinematics(&k.c, b, y);
                    for v in [&o.peg.x, &o.peg.y, &o.peg.psi, &o.peg.depth, &o.peg.vx, &o.peg.vy] {
                        fold(&mut h, v);
                    }
                    for v in [&o.peg.wpsi, &o.j11, &o.j12, &o.j21, &o.j22, &o.s2, &o.c2] {
                        fold(&mut h, v);
                    }
                }
            }
        }
        *out = total(&h);
    }
}

crate::multiversion! {
    fn time_frames(b: &Block, kept: &Kept, passes: usize, out: &mut u64) {
        let mut h = [0u64; LANES];
        for r in chunks(kept.ys.len()) {
            for _ in 0..passes {
                for (kin, f) in kept.kins[r.clone()].iter().zip(&kept.frames[r.clone()]) {
                    if f.is_some() {
                        let o = frames(b, &kin.peg);
                        for c in 0..2 {
                            fold(&mut h, &o.m[c]);
                            fold(&mut h, &o.t[c]);
                            fold(&mut h, &o.inv_norm[c]);
                        }
                    }
                }
            }
        }
        *out = total(&h);
    }
}

crate::multiversion! {
    fn time_corners(b: &Block, kept: &Kept, passes: usize, out: &mut u64) {
        let mut h = [0u64; LANES];
        for r in chunks(kept.ys.len()) {
            for _ in 0..passes {
                for (kin, f) in kept.kins[r.clone()].iter().zip(&kept.frames[r.clone()]) {
                    if let Some(f) = f {
                        for c in corners(b, &kin.peg, f).iter().flatten() {
                            fold(&mut h, &c.overlap);
                            fold(&mut h, &c.dir_n);
                            fold(&mut h, &c.dir_depth);
                            fold(&mut h, &c.height);
                        }
                    }
                }
            }
        }
        *out = total(&h);
    }
}

crate::multiversion! {
    fn time_forces(k: &KernelSetup<'_>, b: &Block, kept: &Kept, passes: usize, out: &mut u64) {
        let mut h = [0u64; LANES];
        for r in chunks(kept.ys.len()) {
            for _ in 0..passes {
                for ((kin, f), c) in kept.kins[r.clone()].iter().zip(&kept.frames[r.clone()]).zip(&kept.contacts[r.clone()]) {
                    if let Some(f) = f {
                        let mut w = WrenchLanes::default();
                        forces(k, b, &kin.peg, f, c, &mut w);
                        for v in [&w.fx, &w.fy, &w.fz, &w.mx, &w.my, &w.mz, &w.penetration, &w.normal_max] {
                            fold(&mut h, v);
                        }
                    }
                }
            }
        }
        *out = total(&h);
    }
}

crate::multiversion! {
    fn time_arm(k: &KernelSetup<'_>, terms: ServoTerms, b: &Block, kept: &Kept, passes: usize, out: &mut u64) {
        let mut h = [0u64; LANES];
        for r in chunks(kept.ys.len()) {
            for _ in 0..passes {
                for ((y, kin), w) in kept.ys[r.clone()].iter().zip(&kept.kins[r.clone()]).zip(&kept.wrenches[r.clone()]) {
                    let mut a = [[0.0; LANES]; 3];
                    for l in 0..LANES {
                        let r = arm_lane(&k.c, terms, b, y, kin, &w.get(l), l);
                        for j in 0..3 {
                            a[j][l] = r[j];
                        }
                    }
                    for v in &a {
                        fold(&mut h, v);
                    }
                }
            }
        }
        *out = total(&h);
    }
}

crate::multiversion! {
    fn time_quill(k: &KernelSetup<'_>, b: &Block, kept: &Kept, passes: usize, out: &mut u64) {
        let mut h = [0u64; LANES];
        let inv_mz = 1.0 / k.quill[0];
        for r in chunks(kept.ys.len()) {
            for _ in 0..passes {
                for ((y, &si), w) in kept.ys[r.clone()].iter().zip(&kept.si[r.clone()]).zip(&kept.wrenches[r.clone()]) {
                    let mut a = [0.0; LANES];
                    for l in 0..LANES {
                        let cmd = (b.cmd_z[si][l], b.cmd_v[si][l]);
                        a[l] = quill_lane(k.quill, inv_mz, cmd, y, w.fz[l], l);
                    }
                    fold(&mut h, &a);
                }
            }
        }
        *out = total(&h);
    }
}

crate::multiversion! {
    fn time_store(b: &Block, kept: &Kept, passes: usize, out: &mut u64) {
        let mut h = [0u64; LANES];
        let mut rec = super::block::Record::default();
        for r in chunks(kept.ys.len()) {
            for _ in 0..passes {
                for (((y, kin), w), &stage) in kept.ys[r.clone()].iter().zip(&kept.kins[r.clone()]).zip(&kept.wrenches[r.clone()]).zip(&kept.stage[r.clone()]) {
                    if stage == Stage::First {
                        store_record(&mut rec, w, &kin.peg, y, &b.cmd_z[0]);
                        fold(&mut h, &rec.fx);
                    }
                }
            }
        }
        *out = total(&h);
    }
}

/// A right-hand side that leaves the derivative as it was: the RK4 step's own work alone.
struct Still;

impl BlockRhs<11> for Still {
    #[inline(always)]
    fn active(&self) -> usize {
        8
    }
    #[inline(always)]
    fn eval(&mut self, _: Stage, _: &State, _: &mut State) {}
}

crate::multiversion! {
    fn time_rk4(steps: usize, out: &mut u64) {
        let mut stepper = Rk4::<11>::default();
        let mut y: State = [[1.0; LANES]; 11];
        for _ in 0..steps {
            stepper.step(&mut Still, &mut y, 1e-4);
            std::hint::black_box(&mut y);
        }
        let mut h = [0u64; LANES];
        fold(&mut h, &y[0]);
        *out = total(&h);
    }
}

crate::multiversion! {
    fn time_command(k: &KernelSetup<'_>, b: &mut Block, kept: &Kept, passes: usize, out: &mut u64) {
        let mut h = [0u64; LANES];
        let dt = k.grid.dt();
        for r in chunks(kept.ts.len()) {
            let segment = b.segment;
            for _ in 0..passes {
                b.segment = segment;
                for &t in &kept.ts[r.clone()] {
                    b.command_step(k.commands, t, dt);
                    fold(&mut h, &b.cmd_z[1]);
                }
            }
        }
        *out = total(&h);
    }
}

crate::multiversion! {
    fn time_peaks(k: &KernelSetup<'_>, b: &mut Block, kept: &Kept, passes: usize, out: &mut u64) {
        let mut h = [0u64; LANES];
        for r in chunks(kept.ts.len()) {
            for _ in 0..passes {
                for &t in &kept.ts[r.clone()] {
                    record_step(k, b, t);
                }
            }
        }
        for kind in 0..N_KINDS {
            fold(&mut h, &b.peak[kind]);
        }
        fold(&mut h, &b.first_contact);
        *out = total(&h);
    }
}

crate::multiversion! {
    fn time_bounds(k: &KernelSetup<'_>, b: &Block, kept: &Kept, passes: usize, out: &mut u64) {
        let mut bad = 0u64;
        for r in chunks(kept.ys.len()) {
            for _ in 0..passes {
                for (y, &stage) in kept.ys[r.clone()].iter().zip(&kept.stage[r.clone()]) {
                    if stage == Stage::First {
                        bad += u64::from(out_of_bounds(&k.limits, b, y));
                    }
                }
            }
        }
        *out = bad;
    }
}

crate::multiversion! {
    fn time_rhs(k: &KernelSetup<'_>, terms: ServoTerms, b: &mut Block, kept: &Kept, passes: usize, out: &mut u64) {
        let mut h = [0u64; LANES];
        let mut dy: State = [[0.0; LANES]; 11];
        for r in chunks(kept.ys.len()) {
            for _ in 0..passes {
                for (y, &stage) in kept.ys[r.clone()].iter().zip(&kept.stage[r.clone()]) {
                    if terms.any() {
                        Closed::<true> { k, terms, b, keep: None }.eval(stage, y, &mut dy);
                    } else {
                        Closed::<false> { k, terms, b, keep: None }.eval(stage, y, &mut dy);
                    }
                    for v in &dy[..8] {
                        fold(&mut h, v);
                    }
                }
            }
        }
        *out = total(&h);
    }
}

/// The real loop of one freshly gathered block (no samples), its summaries folded.
fn time_block(k: &KernelSetup<'_>, gather: &dyn Fn() -> Block, out: &mut u64) {
    let mut b = gather();
    let p = k.commands[0].n_phases();
    let mut peaks = vec![0.0; LANES * p * N_KINDS];
    let (mut fd, mut fc, mut dt) = ([0.0; LANES], [0.0; LANES], [0.0; LANES]);
    let (mut steps, mut rejected, mut status) = ([0u32; LANES], [0u32; LANES], [0u8; LANES]);
    let mut o = BlockOut {
        force_hand: &mut [],
        moment_hand: &mut [],
        sensor_moment: &mut [],
        pose_hole: &mut [],
        depth: &mut [],
        depth_cmd: &mut [],
        penetration: &mut [],
        peaks: &mut peaks,
        final_depth: &mut fd,
        first_contact: &mut fc,
        detect_time: &mut dt,
        steps: &mut steps,
        rejected: &mut rejected,
        status: &mut status,
        ns: 0,
        n_phases: p,
    };
    insertion_block(k, &mut b, &mut o);
    let mut h = [0u64; LANES];
    fold(&mut h, &fd);
    fold(&mut h, &fc);
    for c in peaks.chunks(LANES) {
        let mut v = [0.0; LANES];
        v[..c.len()].copy_from_slice(c);
        fold(&mut h, &v);
    }
    *out = total(&h);
}
