//! Estimation: the core's registry (names of filters, formulations, repair policies and
//! initialisations), one estimator built by it and run over a log, packed as numpy arrays.

use fastarm_core::estimate::registry::FORMULATIONS;
use fastarm_core::estimate::run::{EstimationRun, Log, run, run_smoothed};
use fastarm_core::estimate::{
    EstimationModel, EstimatorSpec, FilterKind, Initialisation, InnovationGate, RepairPolicy, UnscentedScaling,
};
use fastarm_core::models::fivebar::FiveBarParameters;
use numpy::{PyArray1, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::convert::{flat, to_matrix};
use crate::errors::IntoPyResult;

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(filters, m)?)?;
    m.add_function(wrap_pyfunction!(formulations, m)?)?;
    m.add_function(wrap_pyfunction!(repair_policies, m)?)?;
    m.add_function(wrap_pyfunction!(initialisations, m)?)?;
    m.add_function(wrap_pyfunction!(estimate, m)?)?;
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

/// Runs `filter` on the five-bar `formulation` over the log `(t, z, u)`. `x0`, `p0`, `q`, `r`
/// replace the paper's (`None`: keep it); covariances are full matrices; `smooth` adds the
/// Rauch–Tung–Striebel backward pass (states and outputs then smoothed). Returns the per-row
/// arrays, the diagnostics and the settings the filter ran with.
#[pyfunction]
#[pyo3(signature = (
    filter, formulation, t, z, u, *, x0=None, p0=None, q=None, r=None, alpha, beta, kappa, repair, initialisation,
    gate=None, parameters=None, smooth=false
))]
#[allow(clippy::too_many_arguments)]
fn estimate<'py>(
    py: Python<'py>,
    filter: &str,
    formulation: &str,
    t: PyReadonlyArray1<'py, f64>,
    z: PyReadonlyArray2<'py, f64>,
    u: PyReadonlyArray2<'py, f64>,
    x0: Option<PyReadonlyArray1<'py, f64>>,
    p0: Option<PyReadonlyArray2<'py, f64>>,
    q: Option<PyReadonlyArray2<'py, f64>>,
    r: Option<PyReadonlyArray2<'py, f64>>,
    alpha: f64,
    beta: f64,
    kappa: f64,
    repair: &str,
    initialisation: &str,
    gate: Option<f64>,
    parameters: Option<&Bound<'py, PyDict>>,
    smooth: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let p: FiveBarParameters = crate::convert::parameters(py, None, parameters)?;
    let robot = fastarm_core::models::fivebar::FiveBar::new(p).py(py)?;
    let model = EstimationModel::fivebar(formulation, robot).py(py)?;
    let (x0, p0, q, r) =
        (x0.map(|a| a.as_array().to_vec()), p0.map(|a| flat(&a)), q.map(|a| flat(&a)), r.map(|a| flat(&a)));
    let spec = EstimatorSpec {
        filter: FilterKind::by_name(filter).py(py)?,
        initial_state: x0.as_deref(),
        initial_covariance: p0.as_deref(),
        process_noise: q.as_deref(),
        measurement_noise: r.as_deref(),
        scaling: UnscentedScaling { alpha, beta, kappa },
        repair: RepairPolicy::by_name(repair).py(py)?,
        innovation_gate: gate.map(InnovationGate::new),
        initialisation: Initialisation::by_name(initialisation).py(py)?,
    };
    let mut estimator = model.build(&spec).py(py)?;
    let (times, measurements, inputs) = (t.as_array().to_vec(), flat(&z), flat(&u));
    let log = Log { times: &times, measurements: &measurements, inputs: &inputs };
    let pass = if smooth { run_smoothed } else { run };
    let result = py.detach(|| pass(&mut *estimator, &log)).py(py)?;
    let settings = estimator.settings();
    let dims = estimator.dimensions();
    let packed = pack(py, &result, dims.states, dims.outputs, dims.measurements)?;
    let resolved = PyDict::new(py);
    resolved.set_item("x0", PyArray1::from_vec(py, settings.initial_state))?;
    resolved.set_item("P0", to_matrix(py, settings.initial_covariance, dims.states)?)?;
    resolved.set_item("Q", to_matrix(py, settings.process_noise, dims.states)?)?;
    resolved.set_item("R", to_matrix(py, settings.measurement_noise, dims.measurements)?)?;
    packed.set_item("settings", resolved)?;
    Ok(packed)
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
    let d = &run.diagnostics;
    let diagnostics = PyDict::new(py);
    diagnostics.set_item("repairs", d.repairs())?;
    diagnostics.set_item("largest_correction", d.largest_correction())?;
    diagnostics.set_item("skipped_updates", d.skipped_updates)?;
    diagnostics.set_item("rejected_components", d.rejected_components)?;
    diagnostics.set_item("gate_reopenings", d.gate_reopenings)?;
    diagnostics.set_item("state_covariance_repairs", d.state_covariance.count)?;
    diagnostics.set_item("innovation_covariance_repairs", d.innovation_covariance.count)?;
    diagnostics.set_item("output_covariance_repairs", d.output_covariance.count)?;
    result.set_item("diagnostics", diagnostics)?;
    Ok(result)
}
