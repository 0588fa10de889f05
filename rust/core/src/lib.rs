//! # peginsert-core
//!
//! The numerical core of peginsert: a compliant SCARA robot (joint-servo compliance, closed-form
//! kinematics and dynamics), classic RK4 (a fixed step, or each case's own error-controlled
//! step), and batched drivers that integrate many cases at once across SIMD lanes and threads.
//! Pure Rust; the Python bindings live in a separate crate.
//!
//! Conventions (docs/method.md, "Frames" and "The arm"): SI units; joint angles `(theta1, theta2, theta4)`
//! in rad, positive counter-clockwise seen from above; the base frame `0` has z up; the hand
//! frame `H` sits at the tool point and turns with the tool yaw `phi = theta1 + theta2 +
//! theta4`. Matrices are row-major `[[f64; 3]; 3]`.
//!
//! Design: the model ([`Scara`]) is immutable and validated once; states are plain arrays;
//! scratch memory belongs to the thread running a block. Bad input is an [`Error`] naming the
//! field, its value and the allowed range; what a simulation finds is a [`Status`].

pub mod batch;
pub mod command;
pub mod contact;
pub mod dynamics;
pub mod error;
pub mod grid;
pub mod insertion;
pub mod integrator;
pub mod kinematics;
pub mod lanes;
mod memory;
pub mod model;
pub mod modes;
pub mod profile;
pub mod response;
pub mod rk4;
pub mod scenario;
pub mod sensor;
pub mod status;
pub mod trig;

pub use command::{Command, Finish, Reaction};
pub use contact::ContactLaw;
pub use error::{Error, Result};
pub use grid::TimeGrid;
pub use insertion::{
    Abort, Dtype, FieldValues, FieldView, InsertionBuffers, InsertionOutputs, InsertionSetup,
    LaneEnd, OUTPUT_FIELDS, OutputColumns, OutputField, PEAK_KINDS, PerCase, resolved_force_scales,
    simulate_insertion_batch,
};
pub use integrator::{Integrator, Tolerances};
pub use kinematics::Mat3;
pub use model::{Scara, ScaraParams};
pub use profile::Profile;
pub use response::{ResponseBuffers, ResponseOutputs, WrenchFrame, simulate_response_batch};
pub use scenario::{ColumnRule, ColumnSpec, N_COLUMNS, SCENARIO_COLUMNS, SCENARIO_RULES, Scenario};
pub use sensor::{Measure, WristSensor};
pub use status::Status;
