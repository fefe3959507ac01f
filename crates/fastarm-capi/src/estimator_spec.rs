//! The settings every estimator config of the C ABI carries (filter, repair, initialisation,
//! unscented scaling, gate and the optional x0, P0, Q, R), turned into the core's
//! [`EstimatorSpec`] once for the five-bar's and the arm's estimators.

use std::ffi::c_char;

use fastarm_core::estimate::{
    EstimatorSpec, FilterKind, Initialisation, InnovationGate, RepairPolicy, UnscentedScaling,
};

use crate::boundary::{Failure, name, optional_slice};

/// A config's filter settings, as pointers and lengths from the C struct.
pub(crate) struct SpecFields {
    pub filter: *const c_char,
    pub repair: *const c_char,
    pub initialisation: *const c_char,
    pub scaling: UnscentedScaling,
    pub innovation_gate: f64,
    pub initial_state: (*const f64, usize),
    pub initial_covariance: (*const f64, usize),
    pub process_noise: (*const f64, usize),
    pub measurement_noise: (*const f64, usize),
}

/// The [`SpecFields`] of a config struct with the common fields (`filter`, `repair`,
/// `initialisation`, `alpha`, `beta`, `kappa`, `innovation_gate` and the four arrays with
/// their lengths).
macro_rules! spec_fields {
    ($config:expr) => {{
        let config = $config;
        $crate::estimator_spec::SpecFields {
            filter: config.filter,
            repair: config.repair,
            initialisation: config.initialisation,
            scaling: fastarm_core::estimate::UnscentedScaling {
                alpha: config.alpha,
                beta: config.beta,
                kappa: config.kappa,
            },
            innovation_gate: config.innovation_gate,
            initial_state: (config.initial_state, config.initial_state_len),
            initial_covariance: (config.initial_covariance, config.initial_covariance_len),
            process_noise: (config.process_noise, config.process_noise_len),
            measurement_noise: (config.measurement_noise, config.measurement_noise_len),
        }
    }};
}
pub(crate) use spec_fields;

/// The spec of `fields` for a model of `states` states and `measurements` measurements (the
/// arrays' expected lengths); Q over the model's own period, stuck sensors detected.
///
/// # Safety
/// The fields' non-null strings are NUL-terminated and their non-null arrays have their
/// stated lengths, all outliving the result.
pub(crate) unsafe fn spec<'a>(
    fields: &SpecFields,
    states: usize,
    measurements: usize,
) -> Result<EstimatorSpec<'a>, Failure> {
    let (n, m) = (states, measurements);
    // SAFETY: forwarded from the caller's contract.
    unsafe {
        Ok(EstimatorSpec {
            filter: FilterKind::by_name(name("filter", fields.filter)?)?,
            initial_state: optional_slice("initial_state", fields.initial_state.0, fields.initial_state.1, n)?,
            initial_covariance: optional_slice(
                "initial_covariance",
                fields.initial_covariance.0,
                fields.initial_covariance.1,
                n * n,
            )?,
            process_noise: optional_slice("process_noise", fields.process_noise.0, fields.process_noise.1, n * n)?,
            process_noise_period: None,
            measurement_noise: optional_slice(
                "measurement_noise",
                fields.measurement_noise.0,
                fields.measurement_noise.1,
                m * m,
            )?,
            scaling: fields.scaling,
            repair: RepairPolicy::by_name(name("repair", fields.repair)?)?,
            innovation_gate: (fields.innovation_gate != 0.0).then(|| InnovationGate::new(fields.innovation_gate)),
            initialisation: Initialisation::by_name(name("initialisation", fields.initialisation)?)?,
            stuck_detection: Some(fastarm_core::estimate::stuck::StuckDetection::DEFAULT),
        })
    }
}
