//! An arm from its URDF through the C ABI: create from a URDF file (and an elasticity table for
//! an elastic arm), then the same step / read / reset / destroy as the five-bar's estimators.
//!
//! The arm's sizes are known once the URDF is read: `fastarm_arm_estimator_dimensions` gives
//! them, and `fastarm_arm_estimator_measurement_name` / `fastarm_arm_estimator_output_name`
//! name each entry by joint (`q_<joint>`, `q_m_<joint>`, ..., `ddq_<joint>`, `dddq_<joint>`).
//! Creating reads the files and allocates; `step` and `read` do not.

use std::ffi::{CString, c_char};

use fastarm_core::error::{DataError, EstimationError};
use fastarm_core::estimate::{
    EstimationModel, FilterKind, Initialisation, OnlineEstimator, RepairPolicy, UnscentedScaling,
};
use fastarm_core::models::arm::{AnyArm, ElasticityTable};
use fastarm_core::rigid_body::DEFAULT_GRAVITY;
use fastarm_core::rigid_body::urdf::{Options, parse};
use nalgebra::Vector3;

use crate::boundary::{Failure, FastarmStatus, guard, name, object, optional_slice};
use crate::estimator_spec::{spec, spec_fields};
use crate::registry::{fastarm_filter_name, fastarm_initialisation_name, fastarm_repair_name};

/// Settings of an arm estimator. Fill it with `fastarm_arm_estimator_default_config`, set
/// `urdf_path` (and `elasticity_path` for an elastic arm), then change what you need. Names are
/// NUL-terminated strings. Array pointers may be NULL for the default (docs/rigid_body.md,
/// default settings); otherwise they point to `states` values (x0), `states²` values row-major
/// (P0, Q over 1 s) or `measurements²` values (R), the sizes of
/// `fastarm_arm_estimator_dimensions`.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct FastarmArmEstimatorConfig {
    /// Path of the URDF file.
    pub urdf_path: *const c_char,
    /// Path of the elasticity table (TOML), or NULL for a rigid arm.
    pub elasticity_path: *const c_char,
    /// The chain's tip link, or NULL for the end of the unique chain of movable joints.
    pub tip_link: *const c_char,
    /// The filter: `ekf`, `ukf`, `ukf-additive`, `iekf`, `sr-ukf` or `sr-ukf-additive`.
    pub filter: *const c_char,
    /// The repair policy: `error`, `jitter`, `clamp` or `nearest`.
    pub repair: *const c_char,
    /// Where x0 comes from: `paper` (x0 as given) or `first-measurement`.
    pub initialisation: *const c_char,
    /// Unscented spread α (> 0).
    pub alpha: f64,
    /// Unscented β.
    pub beta: f64,
    /// Unscented κ.
    pub kappa: f64,
    /// Innovation gate: χ² threshold per component; 0 disables it.
    pub innovation_gate: f64,
    /// Initial state x0, or NULL.
    pub initial_state: *const f64,
    /// Length of `initial_state`.
    pub initial_state_len: usize,
    /// Initial covariance P0 (row-major), or NULL.
    pub initial_covariance: *const f64,
    /// Length of `initial_covariance`.
    pub initial_covariance_len: usize,
    /// Process noise density Q (row-major, per second), or NULL.
    pub process_noise: *const f64,
    /// Length of `process_noise`.
    pub process_noise_len: usize,
    /// Measurement noise covariance R (row-major), or NULL.
    pub measurement_noise: *const f64,
    /// Length of `measurement_noise`.
    pub measurement_noise_len: usize,
}

/// The sizes of an arm estimator.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default)]
pub struct FastarmArmDimensions {
    /// Movable joints of the chain.
    pub joints: usize,
    /// States of the filter.
    pub states: usize,
    /// Measurements per step (NaN = missing, e.g. a sensor the robot lacks).
    pub measurements: usize,
    /// Inputs per step: the applied torques, one per joint.
    pub inputs: usize,
    /// Estimated quantities.
    pub outputs: usize,
}

/// What the last step did, and the diagnostics so far.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default)]
pub struct FastarmArmStepInfo {
    /// Time of the last step (s).
    pub time: f64,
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

/// An arm estimator created by `fastarm_arm_estimator_create` (opaque).
pub struct FastarmArmEstimator {
    estimator: Box<dyn OnlineEstimator>,
    measurement_names: Vec<CString>,
    output_names: Vec<CString>,
}

/// Fills `config` with the defaults: the EKF, jitter repair, the first measurement as x0,
/// α = 0.001, β = 2, κ = 0, no gate, NULL paths and arrays (set `urdf_path` before creating).
///
/// # Safety
/// `config` is NULL or points to a writable config.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fastarm_arm_estimator_default_config(config: *mut FastarmArmEstimatorConfig) -> FastarmStatus {
    guard(|| {
        // SAFETY: a non-null `config` points to a writable struct (the caller's contract).
        let config = unsafe { object("config", config) }?;
        let UnscentedScaling { alpha, beta, kappa } = UnscentedScaling::PAPER;
        let index_of = |names: &[&str], name: &str| names.iter().position(|n| *n == name).unwrap_or(0);
        let initialisations = Initialisation::ALL.map(Initialisation::name);
        *config = FastarmArmEstimatorConfig {
            urdf_path: std::ptr::null(),
            elasticity_path: std::ptr::null(),
            tip_link: std::ptr::null(),
            filter: fastarm_filter_name(index_of(&FilterKind::ALL.map(FilterKind::name), "ekf")),
            repair: fastarm_repair_name(index_of(&RepairPolicy::NAMES, "jitter")),
            initialisation: fastarm_initialisation_name(index_of(&initialisations, "first-measurement")),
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

/// The text of the file at `path`, or an error naming it.
fn read(path: &str, what: &str) -> Result<String, Failure> {
    std::fs::read_to_string(path)
        .map_err(|error| Failure::Core(DataError::Input(format!("{path}: cannot read the {what} ({error})")).into()))
}

/// The arm of the config's files.
///
/// # Safety
/// The config's non-null strings are NUL-terminated.
unsafe fn arm(config: &FastarmArmEstimatorConfig) -> Result<AnyArm, Failure> {
    // SAFETY: forwarded from the caller's contract on the config's strings.
    unsafe {
        let path = name("urdf_path", config.urdf_path)?;
        let tip = if config.tip_link.is_null() { None } else { Some(name("tip_link", config.tip_link)?.to_owned()) };
        let robot = parse(&read(path, "URDF")?, path, &Options { tip_link: tip, locked: Vec::new() })?;
        let joints = if config.elasticity_path.is_null() {
            None
        } else {
            let table_path = name("elasticity_path", config.elasticity_path)?;
            Some(ElasticityTable::parse(&read(table_path, "elasticity table")?, table_path)?.joints(&robot)?)
        };
        Ok(AnyArm::new(&robot, joints.as_deref(), Vector3::from(DEFAULT_GRAVITY))?)
    }
}

/// C strings of names (which never hold a NUL: they are URDF names and fixed families).
fn c_names(names: Vec<String>) -> Vec<CString> {
    names.into_iter().filter_map(|name| CString::new(name).ok()).collect()
}

/// The estimator `config` asks for.
///
/// # Safety
/// As [`fastarm_arm_estimator_create`].
unsafe fn build(config: &FastarmArmEstimatorConfig) -> Result<FastarmArmEstimator, Failure> {
    // SAFETY: forwarded from the caller's contract.
    unsafe {
        let arm = arm(config)?;
        let quantities = arm.quantities();
        let fields = spec_fields!(config);
        let spec = spec(&fields, quantities.states.len(), quantities.measurements.len())?;
        let estimator = EstimationModel::Arm(arm).build(&spec)?;
        Ok(FastarmArmEstimator {
            estimator,
            measurement_names: c_names(quantities.measurements),
            output_names: c_names(quantities.outputs),
        })
    }
}

/// Reads the URDF (and elasticity table), builds the estimator and writes its handle to `out`.
/// Allocates here; steps do not.
///
/// # Safety
/// `config` points to a valid config whose non-null strings are NUL-terminated and whose
/// non-null arrays have their stated lengths; `out` is writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fastarm_arm_estimator_create(
    config: *const FastarmArmEstimatorConfig,
    out: *mut *mut FastarmArmEstimator,
) -> FastarmStatus {
    guard(|| {
        // SAFETY: checked for NULL; the caller's contract covers the rest.
        let config = unsafe { config.as_ref() }.ok_or(Failure::Null("config"))?;
        let out = unsafe { out.as_mut() }.ok_or(Failure::Null("out"))?;
        let estimator = unsafe { build(config) }?;
        *out = Box::into_raw(Box::new(estimator));
        Ok(())
    })
}

/// Writes the estimator's sizes to `out`.
///
/// # Safety
/// `estimator` is a live handle; `out` is writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fastarm_arm_estimator_dimensions(
    estimator: *mut FastarmArmEstimator,
    out: *mut FastarmArmDimensions,
) -> FastarmStatus {
    guard(|| {
        // SAFETY: the caller's contract.
        let estimator = unsafe { object("estimator", estimator) }?;
        let out = unsafe { object("out", out) }?;
        let dims = estimator.estimator.dimensions();
        *out = FastarmArmDimensions {
            joints: dims.inputs,
            states: dims.states,
            measurements: dims.measurements,
            inputs: dims.inputs,
            outputs: dims.outputs,
        };
        Ok(())
    })
}

/// The name of measurement `index` (e.g. `q_m_elbow`), valid while the handle lives; NULL
/// past the end or for a NULL handle.
///
/// # Safety
/// `estimator` is NULL or a live handle.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fastarm_arm_estimator_measurement_name(
    estimator: *const FastarmArmEstimator,
    index: usize,
) -> *const c_char {
    // SAFETY: the caller's contract.
    unsafe { estimator.as_ref() }
        .and_then(|e| e.measurement_names.get(index))
        .map_or(std::ptr::null(), |name| name.as_ptr())
}

/// The name of output `index` (e.g. `dddq_elbow`), valid while the handle lives; NULL past the
/// end or for a NULL handle.
///
/// # Safety
/// `estimator` is NULL or a live handle.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fastarm_arm_estimator_output_name(
    estimator: *const FastarmArmEstimator,
    index: usize,
) -> *const c_char {
    // SAFETY: the caller's contract.
    unsafe { estimator.as_ref() }.and_then(|e| e.output_names.get(index)).map_or(std::ptr::null(), |name| name.as_ptr())
}

/// `len` readable values at `pointer`, exactly `expected` of them.
///
/// # Safety
/// A non-null `pointer` points to `len` readable values.
unsafe fn slice<'a>(
    name: &'static str,
    pointer: *const f64,
    len: usize,
    expected: usize,
) -> Result<&'a [f64], Failure> {
    // SAFETY: forwarded.
    unsafe { optional_slice(name, pointer, len, expected) }?.ok_or(Failure::Null(name))
}

/// Processes one measurement row at `time` (s): `measurement` holds the `measurements` values
/// of `fastarm_arm_estimator_dimensions` (NaN = missing), `input` the applied torques acting
/// from `time` until the next step. On failure the estimator is unchanged.
///
/// # Safety
/// `estimator` is a live handle; `measurement` and `input` point to their stated lengths.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fastarm_arm_estimator_step(
    estimator: *mut FastarmArmEstimator,
    time: f64,
    measurement: *const f64,
    measurement_len: usize,
    input: *const f64,
    input_len: usize,
) -> FastarmStatus {
    guard(|| {
        // SAFETY: the caller's contract.
        let estimator = unsafe { object("estimator", estimator) }?;
        let dims = estimator.estimator.dimensions();
        let z = unsafe { slice("measurement", measurement, measurement_len, dims.measurements) }?;
        let u = unsafe { slice("input", input, input_len, dims.inputs) }?;
        estimator.estimator.step(time, z, u)?;
        Ok(())
    })
}

/// Writes the estimate after the last step: `mean` and `standard_deviation` hold the `outputs`
/// values of `fastarm_arm_estimator_dimensions` (named by `fastarm_arm_estimator_output_name`),
/// `info` the step's record and the diagnostics.
///
/// # Safety
/// `estimator` is a live handle; `mean` and `standard_deviation` point to `len` writable values
/// each; `info` is writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fastarm_arm_estimator_read(
    estimator: *mut FastarmArmEstimator,
    mean: *mut f64,
    standard_deviation: *mut f64,
    len: usize,
    info: *mut FastarmArmStepInfo,
) -> FastarmStatus {
    guard(|| {
        // SAFETY: the caller's contract.
        let estimator = unsafe { object("estimator", estimator) }?;
        let info = unsafe { object("info", info) }?;
        let outputs = estimator.estimator.dimensions().outputs;
        if mean.is_null() || standard_deviation.is_null() {
            return Err(Failure::Null(if mean.is_null() { "mean" } else { "standard_deviation" }));
        }
        if len != outputs {
            return Err(Failure::Size { name: "mean", expected: outputs, found: len });
        }
        let last = estimator
            .estimator
            .last_step()
            .ok_or_else(|| EstimationError::Input("no step has been made yet".into()))?;
        // SAFETY: checked non-null; the caller guarantees `len` writable values at each.
        let (mean, std) = unsafe {
            (std::slice::from_raw_parts_mut(mean, len), std::slice::from_raw_parts_mut(standard_deviation, len))
        };
        estimator.estimator.outputs_to(mean, Some(std))?;
        let diagnostics = estimator.estimator.diagnostics();
        *info = FastarmArmStepInfo {
            time: last.time,
            normalised_innovation_squared: last.normalised_innovation_squared,
            rows_used: last.rows_used as u32,
            repairs: diagnostics.repairs(),
            largest_correction: diagnostics.largest_correction(),
            skipped_updates: diagnostics.skipped_updates,
            rejected_components: diagnostics.rejected_components,
        };
        Ok(())
    })
}

/// Returns the estimator to its initial state and covariance, as just created.
///
/// # Safety
/// `estimator` is a live handle.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fastarm_arm_estimator_reset(estimator: *mut FastarmArmEstimator) -> FastarmStatus {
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
pub unsafe extern "C" fn fastarm_arm_estimator_destroy(estimator: *mut FastarmArmEstimator) {
    if !estimator.is_null() {
        // SAFETY: created by Box::into_raw in `fastarm_arm_estimator_create`.
        drop(unsafe { Box::from_raw(estimator) });
    }
}
