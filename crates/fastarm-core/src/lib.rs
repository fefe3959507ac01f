//! fastarm-core: the numerical core of fastarm.
//!
//! Models, integrators, simulators, estimators, controllers, trajectories and the sampled-data
//! closed loop for fast and flexible robot manipulators. The core does no I/O and never
//! prints: it takes numbers and returns numbers or an [`Error`].
//! [`rigid_body`] has the rigid-body dynamics of any serial arm read from its URDF (Featherstone's algorithms).
//!
//! Equation tags such as `[E (2.5)]` refer to the five-bar estimation paper, `[C (4)]` to the
//! PAR2 control paper (both cited in full in `docs/references.md`), and
//! `[docs/fivebar.md, <section>]` / `[docs/par2.md, <section>]` to a section of the
//! repository's model pages, which state every erratum and decision.

// Bad input is an error, never a panic: no unwrap, expect or panic outside tests.
#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used, clippy::panic))]

pub mod control;
pub mod error;
pub mod estimate;
pub mod identify;
pub mod integrate;
pub mod model;
pub mod models;
pub mod parameters;
pub mod rigid_body;
pub mod scalar;
pub mod scenarios;
pub mod sim;
pub mod trajectory;
mod validate;

pub use error::Error;
pub use model::{Model, Outputs, Quantity};
pub use scalar::Real;
