//! The five-bar estimators through the C ABI: create / reset / step / read / destroy.
//!
//! One handle holds one estimator of the core's registry: a filter (`ekf`, `ukf` (the paper's
//! augmented UKF), `ukf-additive`, `iekf`, `sr-ukf`, `sr-ukf-additive`) on a formulation
//! (`paper` 12-state or `consistent` 8-state), chosen by name (`fastarm_filter_name`,
//! `fastarm_formulation_name` list them). `step` is the core's online engine
//! (`fastarm_core::estimate::engine`), which holds the row convention: the first call is an
//! update only; each later call predicts from the previous call's time with the previous call's
//! input held, then updates.

use std::ffi::c_char;

use fastarm_core::error::EstimationError;
use fastarm_core::estimate::{
    EstimationModel, EstimatorSpec, FilterKind, OnlineEstimator, RepairPolicy, UnscentedScaling,
};
use fastarm_core::models::fivebar::FiveBar;

use crate::boundary::{Failure, FastarmStatus, array, guard, name, object};
use crate::estimator_spec::{spec, spec_fields};
use crate::registry::{
    fastarm_filter_name, fastarm_formulation_name, fastarm_initialisation_name, fastarm_repair_name,
};

/// Number of estimated quantities: q_l1, q_l2, q_m1, q_m2, dq_l1, dq_l2, dq_m1, dq_m2, ddq_l1,
/// ddq_l2, dddq_l1, dddq_l2.
pub const FASTARM_FIVEBAR_QUANTITIES: usize = 12;
/// Number of measurements per step: q_l1, q_l2, dq_l1, dq_l2 (NaN = missing).
pub const FASTARM_FIVEBAR_MEASUREMENTS: usize = 4;
/// Number of inputs per step: u1, u2 (N m).
pub const FASTARM_FIVEBAR_INPUTS: usize = 2;

/// Settings of a five-bar estimator. Fill it with `fastarm_fivebar_estimator_default_config`
/// (the paper's settings), then change what you need. Names are NUL-terminated strings of the
/// registry (`fastarm_filter_name`, `fastarm_formulation_name`, `fastarm_repair_name`,
/// `fastarm_initialisation_name` list them). Array pointers may be NULL for the paper's value;
/// otherwise they point to `state_dimension` values (x0) or `state_dimension²` values in
/// row-major order (P0, Q), or 16 values (R), where `state_dimension` is 12 (paper) or 8
/// (consistent).
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct FastarmFiveBarEstimatorConfig {
    /// The filter: `ekf`, `ukf` (the paper's augmented UKF), `ukf-additive`, `iekf` (the
    /// iterated EKF), `sr-ukf` or `sr-ukf-additive` (the two UKFs in square-root form).
    pub filter: *const c_char,
    /// The formulation: `paper` or `consistent`.
    pub formulation: *const c_char,
    /// The repair policy: `error`, `jitter`, `clamp` or `nearest`.
    pub repair: *const c_char,
    /// Where x0 comes from: `paper` (x0 as given) or `first-measurement` (the measured states
    /// replaced by the first step's measurement).
    pub initialisation: *const c_char,
    /// Unscented spread α (> 0).
    pub alpha: f64,
    /// Unscented β.
    pub beta: f64,
    /// Unscented κ.
    pub kappa: f64,
    /// Innovation gate: χ² threshold (1 degree of freedom) per measurement component above
    /// which the component is rejected as an outlier (re-opened after 10 rejections in a row);
    /// 0 disables the gate.
    pub innovation_gate: f64,
    /// Initial state x0, or NULL.
    pub initial_state: *const f64,
    /// Length of `initial_state`.
    pub initial_state_len: usize,
    /// Initial covariance P0 (row-major), or NULL.
    pub initial_covariance: *const f64,
    /// Length of `initial_covariance`.
    pub initial_covariance_len: usize,
    /// Process noise covariance Q (row-major), or NULL.
    pub process_noise: *const f64,
    /// Length of `process_noise`.
    pub process_noise_len: usize,
    /// Measurement noise covariance R (row-major, 4 x 4), or NULL.
    pub measurement_noise: *const f64,
    /// Length of `measurement_noise`.
    pub measurement_noise_len: usize,
}

/// The estimate after the last step.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default)]
pub struct FastarmFiveBarEstimate {
    /// Time of the last step (s).
    pub time: f64,
    /// Posterior means of the 12 quantities (see FASTARM_FIVEBAR_QUANTITIES).
    pub mean: [f64; 12],
    /// Their posterior standard deviations.
    pub standard_deviation: [f64; 12],
    /// Normalised innovation squared of the last update (NaN if skipped).
    pub normalised_innovation_squared: f64,
    /// Measurement components used by the last update.
    pub rows_used: u32,
    /// Covariance repairs made since creation or reset.
    pub repairs: u64,
    /// Largest repair correction (Frobenius norm).
    pub largest_correction: f64,
    /// Updates skipped because every measurement was missing or rejected.
    pub skipped_updates: u64,
    /// Measurement components rejected by the innovation gate since creation or reset.
    pub rejected_components: u64,
}

/// An estimator created by `fastarm_fivebar_estimator_create` (opaque).
pub struct FastarmFiveBarEstimator {
    estimator: Box<dyn OnlineEstimator>,
}

impl FastarmFiveBarEstimator {
    fn read(&self) -> Result<FastarmFiveBarEstimate, Failure> {
        let last =
            self.estimator.last_step().ok_or_else(|| EstimationError::Input("no step has been made yet".into()))?;
        let mut estimate = FastarmFiveBarEstimate::default();
        self.estimator.outputs_to(&mut estimate.mean, Some(&mut estimate.standard_deviation))?;
        let diagnostics = self.estimator.diagnostics();
        Ok(FastarmFiveBarEstimate {
            time: last.time,
            normalised_innovation_squared: last.normalised_innovation_squared,
            rows_used: last.rows_used as u32,
            repairs: diagnostics.repairs(),
            largest_correction: diagnostics.largest_correction(),
            skipped_updates: diagnostics.skipped_updates,
            rejected_components: diagnostics.rejected_components,
            ..estimate
        })
    }
}

/// Fills `config` with the paper's settings: augmented UKF (`ukf`), consistent formulation,
/// jitter repair, x0 as given, α = 0.001, β = 2, κ = 0, no innovation gate, and NULL arrays
/// (the paper's x0, P0, Q, R).
///
/// # Safety
/// `config` is NULL or points to a writable config.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fastarm_fivebar_estimator_default_config(
    config: *mut FastarmFiveBarEstimatorConfig,
) -> FastarmStatus {
    guard(|| {
        // SAFETY: a non-null `config` points to a writable struct (the caller's contract).
        let config = unsafe { object("config", config) }?;
        let spec = EstimatorSpec::default();
        let UnscentedScaling { alpha, beta, kappa } = spec.scaling;
        let index_of = |names: &[&str], name: &str| names.iter().position(|n| *n == name).unwrap_or(0);
        *config = FastarmFiveBarEstimatorConfig {
            filter: fastarm_filter_name(index_of(&FilterKind::ALL.map(FilterKind::name), spec.filter.name())),
            formulation: fastarm_formulation_name(1),
            repair: fastarm_repair_name(index_of(&RepairPolicy::NAMES, "jitter")),
            initialisation: fastarm_initialisation_name(0),
            alpha,
            beta,
            kappa,
            innovation_gate: 0.0,
            initial_state: std::ptr::null(),
            initial_state_len: 0,
            initial_covariance: std::ptr::null(),
            initial_covariance_len: 0,
            process_noise: std::ptr::null(),
            process_noise_len: 0,
            measurement_noise: std::ptr::null(),
            measurement_noise_len: 0,
        };
        Ok(())
    })
}

/// The estimator `config` asks for, built by the core's registry.
///
/// # Safety
/// The config's non-null pointers point to NUL-terminated strings and to as many values as
/// their lengths say.
unsafe fn build(config: &FastarmFiveBarEstimatorConfig) -> Result<Box<dyn OnlineEstimator>, Failure> {
    // SAFETY: forwarded from the caller's contract on the config's pointers.
    unsafe {
        let model = EstimationModel::fivebar(name("formulation", config.formulation)?, FiveBar::default())?;
        if model.formulation().measurements != FASTARM_FIVEBAR_MEASUREMENTS {
            return Err(EstimationError::Input(format!(
                "formulation '{}' takes {} measurements; the C estimator takes {FASTARM_FIVEBAR_MEASUREMENTS} (q_l1, \
                 q_l2, dq_l1, dq_l2)",
                model.formulation().name,
                model.formulation().measurements
            ))
            .into());
        }
        let fields = spec_fields!(config);
        // Q over the formulation's period (the paper's 14 ms), scaled with each step.
        let spec = spec(&fields, model.formulation().states, FASTARM_FIVEBAR_MEASUREMENTS)?;
        Ok(model.build(&spec)?)
    }
}

/// Creates an estimator on the paper's robot (Tables 1 and 2) and writes its handle to `out`.
/// Allocates once, here; steps do not allocate.
///
/// # Safety
/// `config` points to a valid config whose non-null strings are NUL-terminated and whose
/// non-null arrays have their stated lengths; `out` is writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fastarm_fivebar_estimator_create(
    config: *const FastarmFiveBarEstimatorConfig,
    out: *mut *mut FastarmFiveBarEstimator,
) -> FastarmStatus {
    guard(|| {
        // SAFETY: checked for NULL; the caller's contract covers the rest.
        let config = unsafe { config.as_ref() }.ok_or(Failure::Null("config"))?;
        let out = unsafe { out.as_mut() }.ok_or(Failure::Null("out"))?;
        let estimator = unsafe { build(config) }?;
        *out = Box::into_raw(Box::new(FastarmFiveBarEstimator { estimator }));
        Ok(())
    })
}

/// Processes one measurement row at `time` (s): `measurement` holds q_l1, q_l2, dq_l1, dq_l2
/// (NaN = missing), `input` holds u1, u2 acting from `time` until the next step. On failure
/// the estimator is unchanged.
///
/// # Safety
/// `estimator` is a live handle; `measurement` and `input` point to their stated lengths.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fastarm_fivebar_estimator_step(
    estimator: *mut FastarmFiveBarEstimator,
    time: f64,
    measurement: *const f64,
    measurement_len: usize,
    input: *const f64,
    input_len: usize,
) -> FastarmStatus {
    guard(|| {
        // SAFETY: the caller's contract.
        let estimator = unsafe { object("estimator", estimator) }?;
        let z = unsafe { array::<4>("measurement", measurement, measurement_len) }?;
        let u = unsafe { array::<2>("input", input, input_len) }?;
        estimator.estimator.step(time, &z, &u)?;
        Ok(())
    })
}

/// Writes the estimate after the last step to `out`.
///
/// # Safety
/// `estimator` is a live handle; `out` is writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fastarm_fivebar_estimator_read(
    estimator: *mut FastarmFiveBarEstimator,
    out: *mut FastarmFiveBarEstimate,
) -> FastarmStatus {
    guard(|| {
        // SAFETY: the caller's contract.
        let estimator = unsafe { object("estimator", estimator) }?;
        let out = unsafe { object("out", out) }?;
        *out = estimator.read()?;
        Ok(())
    })
}

/// Returns the estimator to its initial state and covariance, as just created.
///
/// # Safety
/// `estimator` is a live handle.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fastarm_fivebar_estimator_reset(estimator: *mut FastarmFiveBarEstimator) -> FastarmStatus {
    guard(|| {
        // SAFETY: the caller's contract.
        unsafe { object("estimator", estimator) }?.estimator.reset();
        Ok(())
    })
}

/// Frees an estimator. NULL is accepted and does nothing.
///
/// # Safety
/// `estimator` is NULL or a live handle, not used afterwards.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fastarm_fivebar_estimator_destroy(estimator: *mut FastarmFiveBarEstimator) {
    if !estimator.is_null() {
        // SAFETY: created by Box::into_raw in `fastarm_fivebar_estimator_create`.
        drop(unsafe { Box::from_raw(estimator) });
    }
}
