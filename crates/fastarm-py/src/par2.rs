//! PAR2 parallel robot: parameters, geometry for drawing, and the pick-and-place reference.

use fastarm_core::models::par2::Par2Parameters;
use fastarm_core::trajectory::cycle::{CycleSettings, PickAndPlaceCycle};
use nalgebra::SVector;
use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::convert::{parameter_table, parameters, parameters_dict};
use crate::errors::IntoPyResult;

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(par2_parameter_table, m)?)?;
    m.add_function(wrap_pyfunction!(par2_parameters, m)?)?;
    m.add_function(wrap_pyfunction!(par2_trajectory_defaults, m)?)?;
    m.add_function(wrap_pyfunction!(par2_trajectory, m)?)?;
    m.add_function(wrap_pyfunction!(par2_pose, m)?)?;
    Ok(())
}

/// `[(name, unit, description, default), ...]` for every PAR2 parameter.
#[pyfunction]
fn par2_parameter_table() -> Vec<(&'static str, &'static str, &'static str, f64)> {
    parameter_table::<Par2Parameters>()
}

/// The full, validated parameter dict: defaults, then the TOML text, then the overrides.
#[pyfunction]
#[pyo3(signature = (toml_text=None, overrides=None))]
fn par2_parameters<'py>(
    py: Python<'py>,
    toml_text: Option<&str>,
    overrides: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyDict>> {
    let p: Par2Parameters = parameters(py, toml_text, overrides)?;
    parameters_dict(py, &p)
}

/// Table I's cycle settings (start, end, limits, period, cycles).
#[pyfunction]
fn par2_trajectory_defaults(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    let s = CycleSettings::default();
    let d = PyDict::new(py);
    d.set_item("start", s.start)?;
    d.set_item("end", s.end)?;
    d.set_item("max_velocity", s.max_velocity)?;
    d.set_item("max_acceleration", s.max_acceleration)?;
    d.set_item("max_jerk", s.max_jerk)?;
    d.set_item("period", s.period)?;
    d.set_item("cycles", s.cycles)?;
    Ok(d)
}

/// The pick-and-place reference sampled every `dt`: Cartesian and articular arrays, the path
/// report and the arrival times.
#[pyfunction]
#[pyo3(signature = (start, end, max_velocity, max_acceleration, max_jerk, period, cycles, dt, parameters=None))]
#[allow(clippy::too_many_arguments)]
fn par2_trajectory<'py>(
    py: Python<'py>,
    start: [f64; 2],
    end: [f64; 2],
    max_velocity: f64,
    max_acceleration: f64,
    max_jerk: f64,
    period: f64,
    cycles: usize,
    dt: f64,
    parameters: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyDict>> {
    let p: Par2Parameters = crate::convert::parameters(py, None, parameters)?;
    let geometry = p.geometry().py(py)?;
    let settings = CycleSettings { start, end, max_velocity, max_acceleration, max_jerk, period, cycles };
    let cycle = PickAndPlaceCycle::new(settings, &geometry).py(py)?;
    let samples = py.detach(|| cycle.sample(dt)).py(py)?;
    let out = PyDict::new(py);
    let columns = [
        ("t", &samples.time),
        ("x", &samples.x),
        ("z", &samples.z),
        ("dx", &samples.dx),
        ("dz", &samples.dz),
        ("ddx", &samples.ddx),
        ("ddz", &samples.ddz),
        ("q1", &samples.q1),
        ("q2", &samples.q2),
        ("dq1", &samples.dq1),
        ("dq2", &samples.dq2),
        ("ddq1", &samples.ddq1),
        ("ddq2", &samples.ddq2),
    ];
    for (name, values) in columns {
        out.set_item(name, PyArray1::from_slice(py, values))?;
    }
    let r = cycle.path_report();
    let report = PyDict::new(py);
    report.set_item("length", r.length)?;
    report.set_item("min_condition_number", r.min_condition_number)?;
    report.set_item("max_condition_number", r.max_condition_number)?;
    report.set_item("reach_margin", r.reach_margin)?;
    report.set_item("min_singularity_measure", r.min_singularity_measure)?;
    report.set_item("move_duration", r.move_duration)?;
    report.set_item("minimum_move_duration", r.minimum_move_duration)?;
    out.set_item("report", report)?;
    out.set_item("arrival_times", cycle.arrival_times())?;
    Ok(out)
}

/// Shoulders, elbows and platform point `(A1, B1, A2, B2, P)` of the configuration `q`, for
/// drawing the robot.
#[pyfunction]
#[pyo3(signature = (q1, q2, parameters=None))]
fn par2_pose(py: Python<'_>, q1: f64, q2: f64, parameters: Option<&Bound<'_, PyDict>>) -> PyResult<[[f64; 2]; 5]> {
    let p: Par2Parameters = crate::convert::parameters(py, None, parameters)?;
    let geometry = p.geometry().py(py)?;
    let platform = geometry.direct(&SVector::from([q1, q2])).py(py)?;
    let point = |v: SVector<f64, 2>| [v[0], v[1]];
    Ok([
        point(geometry.shoulder(0)),
        point(geometry.elbow(0, q1)),
        point(geometry.shoulder(1)),
        point(geometry.elbow(1, q2)),
        point(platform),
    ])
}
