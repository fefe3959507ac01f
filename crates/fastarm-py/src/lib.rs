//! `fastarm._core`: the private extension module behind the `fastarm` Python package.
//!
//! This crate only converts (numpy arrays and dicts to fixed-size vectors and parameter sets),
//! checks shapes and dispatches to `fastarm-core`; it holds no numerics of its own.

// Bad input is an error, never a panic: no unwrap, expect or panic outside tests.
#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used, clippy::panic))]

mod convert;
mod errors;
mod estimate;
mod fivebar;
mod fivebar_control;
mod identify;
mod monte_carlo;
mod par2;
mod par2_control;
mod robot;

use pyo3::prelude::*;

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("MAX_SAMPLES", fastarm_core::sim::MAX_SAMPLES)?;
    fivebar::register(m)?;
    fivebar_control::register(m)?;
    estimate::register(m)?;
    identify::register(m)?;
    par2::register(m)?;
    par2_control::register(m)?;
    monte_carlo::register(m)?;
    robot::register(m)?;
    Ok(())
}
