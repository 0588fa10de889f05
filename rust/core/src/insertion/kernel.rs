//! The closed-loop kernel of one block: the fixed-step RK4 loop (and the dispatch to the
//! error-controlled one, [`super::adaptive`]) over the right-hand side of [`super::rhs`].

use crate::dynamics::ServoTerms;
use crate::integrator::Integrator;
use crate::lanes::LANES;
use crate::rk4::{BlockRhs, Rk4, Stage};
use crate::status::Status;

use super::adaptive::run_adaptive;
use super::block::{
    Block, BlockOut, DEPTH, DEPTH_RATE, KernelSetup, State, any_ending, end_lanes, park,
};
use super::bounds::stop_lanes;
use super::record::{fill_stopped, finish, record_step, write_sample};
use super::rhs::Closed;
use super::trigger::sense;

crate::multiversion! {
    pub(super) fn insertion_block(k: &KernelSetup<'_>, block: &mut Block, out: &mut BlockOut<'_>) {
        // Two versions of each loop (see `ServoTerms`): four, one per combination of the
        // terms, cost half the core's build time for no measurable speed.
        let terms = ServoTerms::of(&k.c);
        match (k.integrator, terms.any()) {
            (Integrator::Fixed, false) => run::<false>(k, terms, block, out),
            (Integrator::Fixed, true) => run::<true>(k, terms, block, out),
            (Integrator::Adaptive(t), false) => run_adaptive::<false>(k, terms, block, out, t),
            (Integrator::Adaptive(t), true) => run_adaptive::<true>(k, terms, block, out, t),
        }
    }
}

#[inline(always)]
fn run<const EXTRAS: bool>(
    k: &KernelSetup<'_>,
    terms: ServoTerms,
    block: &mut Block,
    out: &mut BlockOut<'_>,
) {
    let dt = k.grid.dt();
    let n_steps = k.grid.n_steps();
    let mut y: State = [[0.0; LANES]; 11];
    y[..3].copy_from_slice(&block.q0);
    // The quill starts on its command, tracking it.
    block.command_step(k.commands, 0.0, dt);
    y[DEPTH] = block.cmd_z[0];
    y[DEPTH_RATE] = block.cmd_v[0];
    for l in 0..LANES {
        if block.status[l] != Status::Ok as u8 {
            park(block, &mut y, l);
        }
    }
    let mut stepper = Rk4::<11>::default();
    let mut sample = 0;
    let steps_per_sense = k.sensor.map_or(usize::MAX, |(_, n)| n);
    for step in 0..=n_steps {
        let t = step as f64 * dt;
        block.command_step(k.commands, t, dt);
        // A lane whose end has come (it reacted) takes this step's record and sample at `t`,
        // as a run whose grid ends here would, and stops after them.
        let ending = (step < n_steps && any_ending(block, t)).then_some(y[DEPTH]);
        if step < n_steps {
            stepper.step(
                &mut Closed::<EXTRAS> {
                    k,
                    terms,
                    b: block,
                    keep: None,
                },
                &mut y,
                dt,
            );
            for l in 0..LANES {
                block.steps[l] += u32::from(!block.parked[l]);
            }
        } else {
            // The last sample: record the final state without stepping.
            let mut scratch = [[0.0; LANES]; 11];
            Closed::<EXTRAS> {
                k,
                terms,
                b: block,
                keep: None,
            }
            .eval(Stage::First, &y, &mut scratch);
        }
        record_step(k, block, t);
        if step % steps_per_sense == 0 {
            sense(k, block, t, (step / steps_per_sense) as u64);
        }
        if out.ns > 0 && k.grid.is_sampled(step) {
            write_sample(k, block, out, sample);
            sample += 1;
        }
        if let Some(depth) = ending {
            end_lanes(block, &mut y, t, &depth);
        }
        // The last sample's state is not stepped from: its bounds are not checked.
        if stop_lanes(k, block, &mut y, step < n_steps) {
            // Nothing left to integrate: the remaining samples of every case are NaN.
            fill_stopped(block, out, sample);
            break;
        }
    }
    finish(block, out, &y);
}
