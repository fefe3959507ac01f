//! Simulation of truth trajectories and of sensors, and the sampled-data closed loop.

use crate::error::{DataError, Error};

/// Largest number of samples one simulated or sampled series may have: 10⁸ rows of a
/// 12-column series are about 10 GB, beyond which memory, not time, runs out. A larger
/// request is an error naming it, not an out-of-memory abort.
pub const MAX_SAMPLES: usize = 100_000_000;

/// Checks a requested number of samples (`what` names the request) against [`MAX_SAMPLES`].
pub fn check_sample_count(what: &str, count: f64) -> Result<usize, Error> {
    if count.is_finite() && count <= MAX_SAMPLES as f64 {
        Ok(count as usize)
    } else {
        Err(DataError::Input(format!(
            "{what} asks for {count:e} samples, more than the {MAX_SAMPLES} one run may hold: use a longer \
             sampling period or a shorter run"
        ))
        .into())
    }
}

pub mod arm_simulation;
pub mod calibration;
pub mod closed_loop;
pub mod closed_loop_metrics;
pub mod fivebar_closed_loop;
pub mod fivebar_control_study;
pub mod fivebar_derivative_benchmark;
pub mod fivebar_identification_study;
pub mod fivebar_sensors;
pub mod monte_carlo;
pub mod par2_closed_loop;
pub mod quantization;
pub mod sensors;
pub mod simulate;
