//! Estimation: the core's registry (names of filters, formulations, repair policies and
//! initialisations), one estimator built by it and run over a log, packed as numpy arrays.

use fastarm_core::Error;
use fastarm_core::error::DataError;
use fastarm_core::estimate::engine::SmoothedBuffers;
use fastarm_core::estimate::registry::FORMULATIONS;
use fastarm_core::estimate::run::{EstimationRun, Log, run, run_smoothed};
use fastarm_core::estimate::stuck::StuckDetection;
use fastarm_core::estimate::tuning::{NoiseStructure, TuningOptions};
use fastarm_core::estimate::{
    EstimationModel, EstimatorSpec, FilterKind, Initialisation, InnovationGate, OnlineEstimator, RepairPolicy,
    UnscentedScaling,
};
use fastarm_core::models::fivebar::FiveBarParameters;
use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::convert::{flat, to_matrix};
use crate::errors::IntoPyResult;
use crate::robot::PyRobot;

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(filters, m)?)?;
    m.add_function(wrap_pyfunction!(formulations, m)?)?;
    m.add_function(wrap_pyfunction!(repair_policies, m)?)?;
    m.add_function(wrap_pyfunction!(initialisations, m)?)?;
    m.add_class::<PyOnlineEstimator>()?;
    m.add_function(wrap_pyfunction!(tune, m)?)?;
    m.add_function(wrap_pyfunction!(noise_structures, m)?)?;
    let StuckDetection { after, threshold } = StuckDetection::DEFAULT;
    m.add("STUCK_DETECTION", (after, threshold))?;
    let UnscentedScaling { alpha, beta, kappa } = UnscentedScaling::PAPER;
    m.add("UNSCENTED_SCALING", (alpha, beta, kappa))?;
    Ok(())
}

/// `[(name, description), ...]` of every filter, in the registry's order.
#[pyfunction]
fn filters() -> Vec<(&'static str, &'static str)> {
    FilterKind::ALL.iter().map(|k| (k.name(), k.description())).collect()
}

/// `[(robot, name, states, measurements, description), ...]` of every formulation.
#[pyfunction]
fn formulations() -> Vec<(&'static str, &'static str, usize, usize, &'static str)> {
    FORMULATIONS.iter().map(|f| (f.robot, f.name, f.states, f.measurements, f.description)).collect()
}

/// The noise structures' names, the default first.
#[pyfunction]
fn noise_structures() -> Vec<&'static str> {
    NoiseStructure::ALL.iter().map(|s| s.name()).collect()
}

/// The repair policies' names.
#[pyfunction]
fn repair_policies() -> Vec<&'static str> {
    RepairPolicy::NAMES.to_vec()
}

/// The initialisations' names.
#[pyfunction]
fn initialisations() -> Vec<&'static str> {
    Initialisation::ALL.iter().map(|i| i.name()).collect()
}

/// One estimator of the registry, built once and fed a log in one piece or in consecutive
/// batches (a long log in constant memory): `filter` on the five-bar `formulation`, or on the
/// arm model of `robot` (`formulation` then its kind, `rigid` or `elastic`); `x0`, `p0`, `q`,
/// `r` replace the defaults (`None`: keep them), covariances as full matrices.
#[pyclass(name = "OnlineEstimator", module = "fastarm._core")]
struct PyOnlineEstimator {
    inner: Box<dyn OnlineEstimator>,
}

#[pymethods]
impl PyOnlineEstimator {
    #[new]
    #[pyo3(signature = (
        filter, formulation, *, x0=None, p0=None, q=None, r=None, q_period=None, alpha, beta, kappa, repair,
        initialisation, gate=None, stuck=None, parameters=None, robot=None
    ))]
    #[allow(clippy::too_many_arguments)]
    fn new<'py>(
        py: Python<'py>,
        filter: &str,
        formulation: &str,
        x0: Option<PyReadonlyArray1<'py, f64>>,
        p0: Option<PyReadonlyArray2<'py, f64>>,
        q: Option<PyReadonlyArray2<'py, f64>>,
        r: Option<PyReadonlyArray2<'py, f64>>,
        q_period: Option<f64>,
        alpha: f64,
        beta: f64,
        kappa: f64,
        repair: &str,
        initialisation: &str,
        gate: Option<f64>,
        stuck: Option<(f64, f64)>,
        parameters: Option<&Bound<'py, PyDict>>,
        robot: Option<PyRef<'py, PyRobot>>,
    ) -> PyResult<Self> {
        let model = estimation_model(py, formulation, parameters, robot.as_deref())?;
        let (x0, p0, q, r) =
            (x0.map(|a| a.as_array().to_vec()), p0.map(|a| flat(&a)), q.map(|a| flat(&a)), r.map(|a| flat(&a)));
        let covariances =
            Covariances { x0: x0.as_deref(), p0: p0.as_deref(), q: q.as_deref(), r: r.as_deref(), q_period };
        let options = Options { filter, alpha, beta, kappa, repair, initialisation, gate, stuck };
        let spec = options.spec(py, &covariances)?;
        Ok(Self { inner: model.build(&spec).py(py)? })
    }

    /// Runs the rows `(t, z, u)`, which continue the rows run before (their times later);
    /// `smooth` adds the Rauch–Tung–Striebel backward pass over these rows (states and outputs
    /// then smoothed; only for a log run in one piece). Returns the per-row arrays and the
    /// diagnostics so far.
    #[pyo3(signature = (t, z, u, *, smooth=false))]
    fn run<'py>(
        &mut self,
        py: Python<'py>,
        t: PyReadonlyArray1<'py, f64>,
        z: PyReadonlyArray2<'py, f64>,
        u: PyReadonlyArray2<'py, f64>,
        smooth: bool,
    ) -> PyResult<Bound<'py, PyDict>> {
        let (times, measurements, inputs) = (t.as_array().to_vec(), flat(&z), flat(&u));
        let log = Log { times: &times, measurements: &measurements, inputs: &inputs };
        let pass = if smooth { run_smoothed } else { run };
        let estimator = &mut *self.inner;
        let result = py.detach(|| pass(estimator, &log)).py(py)?;
        let dims = self.inner.dimensions();
        pack(py, &result, dims.states, dims.outputs, dims.measurements)
    }

    /// Starts (`True`, emptying any earlier recording) or stops keeping the forward pass's
    /// rows for `drain_recorded` (a smoother over a log run in batches).
    fn record(&mut self, on: bool) {
        self.inner.record(on);
    }

    /// The rows recorded since `record(True)` or the last drain, packed `(rows, width)`; the
    /// recording goes on, empty.
    fn drain_recorded<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let width = self.inner.forward_row_length();
        let packed = self.inner.drain_recorded();
        let rows = packed.len() / width;
        PyArray1::from_vec(py, packed).reshape([rows, width])
    }

    /// The smoother's backward pass over the drained rows `forward`, the first of them row
    /// `first_row` of the log; `next_forward` and `next_smoothed` (both or neither) are the
    /// drained row after them and the `first` this method returned for it. Returns the
    /// smoothed `state`, `state_std`, `outputs`, `outputs_std`, `first` (this segment's first
    /// row, for the segment before), `output_covariance_repairs` and
    /// `output_covariance_largest_correction` (the repairs the smoothed output moments needed).
    #[pyo3(signature = (forward, first_row, next_forward=None, next_smoothed=None))]
    fn smooth_segment<'py>(
        &self,
        py: Python<'py>,
        forward: PyReadonlyArray2<'py, f64>,
        first_row: usize,
        next_forward: Option<PyReadonlyArray1<'py, f64>>,
        next_smoothed: Option<PyReadonlyArray1<'py, f64>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let (dims, width) = (self.inner.dimensions(), self.inner.forward_row_length());
        if forward.as_array().ncols() != width {
            return Err(Error::from(DataError::Input(format!("forward rows must have {width} columns, as drained"))))
                .py(py);
        }
        let next = match (next_forward, next_smoothed) {
            (Some(row), Some(estimate)) => Some((row.as_array().to_vec(), estimate.as_array().to_vec())),
            (None, None) => None,
            _ => {
                return Err(Error::from(DataError::Input("give next_forward and next_smoothed together".into())))
                    .py(py);
            }
        };
        let forward = flat(&forward);
        let rows = forward.len() / width;
        let (n, q) = (dims.states, dims.outputs);
        let (mut states, mut state_std) = (vec![0.0; rows * n], vec![0.0; rows * n]);
        let (mut outputs, mut output_std) = (vec![0.0; rows * q], vec![0.0; rows * q]);
        let mut first = vec![0.0; n + n * (n + 1) / 2];
        let out = SmoothedBuffers {
            states: &mut states,
            state_std: &mut state_std,
            outputs: &mut outputs,
            output_std: &mut output_std,
            first: &mut first,
        };
        let next = next.as_ref().map(|(row, estimate)| (row.as_slice(), estimate.as_slice()));
        let estimator = &*self.inner;
        let repairs = py.detach(|| estimator.smooth_segment(&forward, next, first_row, out)).py(py)?;
        let table = |values: Vec<f64>, columns: usize| PyArray1::from_vec(py, values).reshape([rows, columns]);
        let result = PyDict::new(py);
        result.set_item("state", table(states, n)?)?;
        result.set_item("state_std", table(state_std, n)?)?;
        result.set_item("outputs", table(outputs, q)?)?;
        result.set_item("outputs_std", table(output_std, q)?)?;
        result.set_item("first", PyArray1::from_vec(py, first))?;
        result.set_item("output_covariance_repairs", repairs.count)?;
        result.set_item("output_covariance_largest_correction", repairs.largest_correction)?;
        Ok(result)
    }
    /// The settings the filter runs with: x0, P0, Q, R and Q_period.
    fn settings<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let (settings, dims) = (self.inner.settings(), self.inner.dimensions());
        let resolved = PyDict::new(py);
        resolved.set_item("x0", PyArray1::from_vec(py, settings.initial_state))?;
        resolved.set_item("P0", to_matrix(py, settings.initial_covariance, dims.states)?)?;
        resolved.set_item("Q", to_matrix(py, settings.process_noise, dims.states)?)?;
        resolved.set_item("R", to_matrix(py, settings.measurement_noise, dims.measurements)?)?;
        resolved.set_item("Q_period", settings.process_noise_period)?;
        Ok(resolved)
    }
}

/// Learns Q and R from the log `(t, z, u)` for `filter` on the five-bar `formulation`, in
/// `structure` (`physical` or `diagonal`), starting from `q` and `r` (`None`: the paper's);
/// the other settings as for `estimate`. Returns the learned variances with their standard
/// errors, Q, R, the fit before and after, and the search's record.
#[pyfunction]
#[pyo3(signature = (
    filter, formulation, t, z, u, *, structure, x0=None, p0=None, q=None, r=None, q_period=None, alpha, beta, kappa,
    repair, initialisation, gate=None, stuck=None, parameters=None, robot=None, max_evaluations, tolerance
))]
#[allow(clippy::too_many_arguments)]
fn tune<'py>(
    py: Python<'py>,
    filter: &str,
    formulation: &str,
    t: PyReadonlyArray1<'py, f64>,
    z: PyReadonlyArray2<'py, f64>,
    u: PyReadonlyArray2<'py, f64>,
    structure: &str,
    x0: Option<PyReadonlyArray1<'py, f64>>,
    p0: Option<PyReadonlyArray2<'py, f64>>,
    q: Option<PyReadonlyArray2<'py, f64>>,
    r: Option<PyReadonlyArray2<'py, f64>>,
    q_period: Option<f64>,
    alpha: f64,
    beta: f64,
    kappa: f64,
    repair: &str,
    initialisation: &str,
    gate: Option<f64>,
    stuck: Option<(f64, f64)>,
    parameters: Option<&Bound<'py, PyDict>>,
    robot: Option<PyRef<'py, PyRobot>>,
    max_evaluations: usize,
    tolerance: f64,
) -> PyResult<Bound<'py, PyDict>> {
    let model = estimation_model(py, formulation, parameters, robot.as_deref())?;
    let structure = NoiseStructure::by_name(structure).py(py)?;
    let (x0, p0, q, r) =
        (x0.map(|a| a.as_array().to_vec()), p0.map(|a| flat(&a)), q.map(|a| flat(&a)), r.map(|a| flat(&a)));
    let covariances = Covariances { x0: x0.as_deref(), p0: p0.as_deref(), q: q.as_deref(), r: r.as_deref(), q_period };
    let options = Options { filter, alpha, beta, kappa, repair, initialisation, gate, stuck };
    let spec = options.spec(py, &covariances)?;
    let (times, measurements, inputs) = (t.as_array().to_vec(), flat(&z), flat(&u));
    let log = Log { times: &times, measurements: &measurements, inputs: &inputs };
    let search = TuningOptions { max_evaluations, tolerance };
    let tuned = py.detach(|| model.tune(&spec, structure, &log, &search)).py(py)?;
    let dims = model.formulation();
    let result = PyDict::new(py);
    let variances = tuned
        .variances
        .iter()
        .map(|v| {
            let entry = PyDict::new(py);
            entry.set_item("name", v.term.quantity.name)?;
            entry.set_item("unit", v.term.quantity.unit)?;
            entry.set_item("description", v.term.quantity.description)?;
            entry.set_item("kind", if v.term.measurement { "measurement" } else { "process" })?;
            entry.set_item("initial", v.initial)?;
            entry.set_item("value", v.value)?;
            // None where the log does not determine it (JSON has no NaN).
            entry.set_item("log_std", v.log_standard_error.is_finite().then_some(v.log_standard_error))?;
            entry.set_item("at_bound", v.at_bound)?;
            Ok(entry)
        })
        .collect::<PyResult<Vec<_>>>()?;
    result.set_item("variances", variances)?;
    result.set_item("Q", to_matrix(py, tuned.process_noise, dims.states)?)?;
    result.set_item("R", to_matrix(py, tuned.measurement_noise, dims.measurements)?)?;
    result.set_item("Q_period", tuned.process_noise_period)?;
    for (name, fit) in [("before", tuned.before), ("after", tuned.after)] {
        let entry = PyDict::new(py);
        entry.set_item("log_likelihood", fit.log_likelihood)?;
        entry.set_item("mean_nis", fit.mean_nis)?;
        entry.set_item("mean_components", fit.mean_components)?;
        entry.set_item("rows", fit.rows)?;
        result.set_item(name, entry)?;
    }
    result.set_item("convergence", PyArray1::from_vec(py, tuned.convergence))?;
    result.set_item("restarts", tuned.restarts)?;
    result.set_item("converged", tuned.converged)?;
    result.set_item("hessian_positive_definite", tuned.hessian_positive_definite)?;
    Ok(result)
}

/// The arm model of `robot` (whose kind `formulation` must name), or the five-bar in
/// `formulation` with `parameters`.
fn estimation_model(
    py: Python<'_>,
    formulation: &str,
    parameters: Option<&Bound<'_, PyDict>>,
    robot: Option<&PyRobot>,
) -> PyResult<EstimationModel> {
    if let Some(robot) = robot {
        let arm = robot.arm().py(py)?;
        let kind = arm.kind().name();
        if formulation != kind {
            let message = format!("formulation '{formulation}' for a {kind} arm: give '{kind}'");
            return Err(Error::from(DataError::Input(message))).py(py);
        }
        return Ok(EstimationModel::Arm(arm));
    }
    let p: FiveBarParameters = crate::convert::parameters(py, None, parameters)?;
    let robot = fastarm_core::models::fivebar::FiveBar::new(p).py(py)?;
    EstimationModel::fivebar(formulation, robot).py(py)
}

/// x̂₀ and the covariances of a spec, flat row-major (`None`: the formulation's default).
struct Covariances<'a> {
    x0: Option<&'a [f64]>,
    p0: Option<&'a [f64]>,
    q: Option<&'a [f64]>,
    r: Option<&'a [f64]>,
    q_period: Option<f64>,
}

/// A spec's names and numbers as Python passes them.
struct Options<'a> {
    filter: &'a str,
    alpha: f64,
    beta: f64,
    kappa: f64,
    repair: &'a str,
    initialisation: &'a str,
    gate: Option<f64>,
    /// `(after, threshold)` of the stuck-sensor detection; `None`: none.
    stuck: Option<(f64, f64)>,
}

impl Options<'_> {
    fn spec<'c>(&self, py: Python<'_>, covariances: &Covariances<'c>) -> PyResult<EstimatorSpec<'c>> {
        Ok(EstimatorSpec {
            filter: FilterKind::by_name(self.filter).py(py)?,
            initial_state: covariances.x0,
            initial_covariance: covariances.p0,
            process_noise: covariances.q,
            measurement_noise: covariances.r,
            process_noise_period: covariances.q_period,
            scaling: UnscentedScaling { alpha: self.alpha, beta: self.beta, kappa: self.kappa },
            repair: RepairPolicy::by_name(self.repair).py(py)?,
            innovation_gate: self.gate.map(InnovationGate::new),
            initialisation: Initialisation::by_name(self.initialisation).py(py)?,
            stuck_detection: self.stuck.map(|(after, threshold)| StuckDetection { after, threshold }),
        })
    }
}

fn pack<'py>(
    py: Python<'py>,
    run: &EstimationRun,
    states: usize,
    outputs: usize,
    measurements: usize,
) -> PyResult<Bound<'py, PyDict>> {
    let rows = run.rows;
    let table = |values: &[f64], columns: usize| PyArray1::from_slice(py, values).reshape([rows, columns]);
    let result = PyDict::new(py);
    result.set_item("state", table(&run.states, states)?)?;
    result.set_item("state_std", table(&run.state_standard_deviations, states)?)?;
    result.set_item("outputs", table(&run.output_means, outputs)?)?;
    result.set_item("outputs_std", table(&run.output_standard_deviations, outputs)?)?;
    result.set_item("innovation", table(&run.innovations, measurements)?)?;
    result.set_item("nis", PyArray1::from_slice(py, &run.normalised_innovation_squared))?;
    result.set_item("stuck", PyArray1::from_slice(py, &run.stuck))?;
    let d = &run.diagnostics;
    let diagnostics = PyDict::new(py);
    diagnostics.set_item("repairs", d.repairs())?;
    diagnostics.set_item("largest_correction", d.largest_correction())?;
    diagnostics.set_item("skipped_updates", d.skipped_updates)?;
    diagnostics.set_item("rejected_components", d.rejected_components)?;
    diagnostics.set_item("gate_reopenings", d.gate_reopenings)?;
    diagnostics.set_item("stuck_episodes", d.stuck_episodes)?;
    diagnostics.set_item("state_covariance_repairs", d.state_covariance.count)?;
    diagnostics.set_item("innovation_covariance_repairs", d.innovation_covariance.count)?;
    diagnostics.set_item("output_covariance_repairs", d.output_covariance.count)?;
    for (name, record) in [
        ("state_covariance", d.state_covariance),
        ("innovation_covariance", d.innovation_covariance),
        ("output_covariance", d.output_covariance),
    ] {
        diagnostics.set_item(format!("{name}_largest_correction"), record.largest_correction)?;
    }
    result.set_item("diagnostics", diagnostics)?;
    Ok(result)
}
