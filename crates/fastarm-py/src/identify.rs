//! Identification from logs: the core's methods, results packed as dicts.

use fastarm_core::error::DataError;
use fastarm_core::identify::fivebar::{
    FiveBarLog, IdentificationSettings, LogColumns, PARAMETERS, SensorSet, identify_fivebar, predict_torque,
};
use fastarm_core::identify::least_squares::{LinearFit, Method};
use fastarm_core::identify::par2::{
    PARAMETERS as PAR2_PARAMETERS, Par2Log, identify_par2, predict_torque as par2_predict, true_combinations,
};
use fastarm_core::identify::prediction::TorquePrediction;
use fastarm_core::models::par2::{Par2Parameters, Par2Plant};
use numpy::{PyArray1, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::convert::{parameters_dict, rows, to_matrix};
use crate::errors::IntoPyResult;

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(identification_methods, m)?)?;
    m.add_function(wrap_pyfunction!(identification_sensor_sets, m)?)?;
    m.add_function(wrap_pyfunction!(fivebar_identify, m)?)?;
    m.add_function(wrap_pyfunction!(fivebar_predict_torque, m)?)?;
    m.add_function(wrap_pyfunction!(par2_identify, m)?)?;
    m.add_function(wrap_pyfunction!(par2_combinations, m)?)?;
    m.add_function(wrap_pyfunction!(par2_predict_torque, m)?)?;
    Ok(())
}

/// The linear identification methods' names.
#[pyfunction]
fn identification_methods() -> Vec<&'static str> {
    Method::ALL.iter().map(Method::name).collect()
}

/// The sensor sets' names.
#[pyfunction]
fn identification_sensor_sets() -> Vec<&'static str> {
    SensorSet::ALL.iter().map(SensorSet::name).collect()
}

/// The five-bar's joint parameters `(d, c, K, J, B)` from times `t` (n,), link angles `link`,
/// motor angles `motor` (None if not measured) and torques `torque` (each (n, 2)) with the
/// sensor set `sensors` and `method`; `cutoff` None for the data's rule. Returns `{sensors,
/// method, cutoff_hz, filter_order, decimation, period, joints: [{values, std, covariance, condition_number,
/// equations}, ...]}`.
#[pyfunction]
#[pyo3(signature = (t, link, motor, torque, sensors, method, cutoff, gravity))]
#[allow(clippy::too_many_arguments)]
fn fivebar_identify<'py>(
    py: Python<'py>,
    t: PyReadonlyArray1<'py, f64>,
    link: PyReadonlyArray2<'py, f64>,
    motor: Option<PyReadonlyArray2<'py, f64>>,
    torque: PyReadonlyArray2<'py, f64>,
    sensors: &str,
    method: &str,
    cutoff: Option<f64>,
    gravity: f64,
) -> PyResult<Bound<'py, PyDict>> {
    let owned = log_columns(py, &t, &link, &motor, &torque)?;
    let settings = IdentificationSettings {
        sensors: SensorSet::by_name(sensors).py(py)?,
        method: Method::by_name(method).py(py)?,
        cutoff,
        gravity,
    };
    let log = FiveBarLog::of(&owned);
    let result = py.detach(|| identify_fivebar(&log, &settings)).py(py)?;
    let d = PyDict::new(py);
    d.set_item("sensors", result.sensors.name())?;
    d.set_item("method", result.method.name())?;
    d.set_item("cutoff_hz", result.cutoff)?;
    d.set_item("filter_order", result.filter_order)?;
    d.set_item("decimation", result.decimation)?;
    d.set_item("period", result.period)?;
    let joints = result.joints.iter().map(|j| fit_dict(py, j, &PARAMETERS)).collect::<PyResult<Vec<_>>>()?;
    d.set_item("joints", joints)?;
    Ok(d)
}

/// The torques the motor equation predicts on a log with `values` ((2, 5): `(d, c, K, J, B)` per
/// joint): `{t, measured (m, 2), predicted (m, 2), normalised_rms_error [2]}`.
#[pyfunction]
#[pyo3(signature = (t, link, motor, torque, values, cutoff, gravity))]
#[allow(clippy::too_many_arguments)]
fn fivebar_predict_torque<'py>(
    py: Python<'py>,
    t: PyReadonlyArray1<'py, f64>,
    link: PyReadonlyArray2<'py, f64>,
    motor: Option<PyReadonlyArray2<'py, f64>>,
    torque: PyReadonlyArray2<'py, f64>,
    values: PyReadonlyArray2<'py, f64>,
    cutoff: Option<f64>,
    gravity: f64,
) -> PyResult<Bound<'py, PyDict>> {
    let owned = log_columns(py, &t, &link, &motor, &torque)?;
    let values = rows::<5>(py, "values", &values)?;
    if values.len() != 2 {
        return Err(fastarm_core::Error::from(DataError::Input(format!(
            "values must have shape (2, 5), found {} rows",
            values.len()
        ))))
        .py(py);
    }
    let values = [std::array::from_fn(|j| values[0][j]), std::array::from_fn(|j| values[1][j])];
    let log = FiveBarLog::of(&owned);
    let prediction = py.detach(|| predict_torque(&log, &values, cutoff, gravity)).py(py)?;
    prediction_dict(py, prediction)
}

/// The torques PAR2's combinations `values` ((5,): `(I, m_p, A, f_v, f_d)`) predict on a log
/// (`t` (n,), `angles`, `torque` (n, 2)) of a robot with the geometry and constants of
/// `parameters`: `{t, measured (m, 2), predicted (m, 2), normalised_rms_error [2]}`, NaN where
/// the identification leaves an equation out.
#[pyfunction]
#[pyo3(signature = (t, angles, torque, values, cutoff, parameters=None))]
fn par2_predict_torque<'py>(
    py: Python<'py>,
    t: PyReadonlyArray1<'py, f64>,
    angles: PyReadonlyArray2<'py, f64>,
    torque: PyReadonlyArray2<'py, f64>,
    values: PyReadonlyArray1<'py, f64>,
    cutoff: Option<f64>,
    parameters: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyDict>> {
    let known: Par2Parameters = crate::convert::parameters(py, None, parameters)?;
    let plant = Par2Plant::new(known).py(py)?;
    let given = values.as_slice()?;
    let values: [f64; 5] = given
        .try_into()
        .map_err(|_| {
            fastarm_core::Error::from(DataError::Input(format!(
                "values must hold the 5 combinations {}, found {}",
                PAR2_PARAMETERS.join(", "),
                given.len()
            )))
        })
        .py(py)?;
    let (time, angles, torque) =
        (t.as_array().to_vec(), columns(py, "angles", &angles)?, columns(py, "torque", &torque)?);
    let log = Par2Log { time: &time, angles: [&angles[0], &angles[1]], torque: [&torque[0], &torque[1]] };
    let prediction = py.detach(|| par2_predict(&log, &plant, &values, cutoff)).py(py)?;
    prediction_dict(py, prediction)
}

/// A torque prediction as `{t, measured (m, 2), predicted (m, 2), normalised_rms_error}`.
fn prediction_dict(py: Python<'_>, prediction: TorquePrediction) -> PyResult<Bound<'_, PyDict>> {
    let pair = |columns: &[Vec<f64>; 2]| {
        let flat: Vec<f64> = columns[0].iter().zip(&columns[1]).flat_map(|(a, b)| [*a, *b]).collect();
        PyArray1::from_vec(py, flat).reshape([columns[0].len(), 2])
    };
    let d = PyDict::new(py);
    d.set_item("t", PyArray1::from_vec(py, prediction.time))?;
    d.set_item("measured", pair(&prediction.measured)?)?;
    d.set_item("predicted", pair(&prediction.predicted)?)?;
    d.set_item("normalised_rms_error", prediction.normalised_rms_error)?;
    Ok(d)
}

/// PAR2's combinations `(I, m_p, A, f_v, f_d)` from times `t` (n,), encoder angles `angles` and
/// torques `torque` ((n, 2) each) of a robot with the known geometry and constants of
/// `parameters`, by `method`, with the cut-off `cutoff` (None: the rule). Returns `{method,
/// cutoff_hz, filter_order, decimation, period, names, values, std, covariance,
/// condition_number, equations, parameters}` with `parameters` the named ones (M2 as given).
#[pyfunction]
#[pyo3(signature = (t, angles, torque, method, cutoff, parameters=None))]
fn par2_identify<'py>(
    py: Python<'py>,
    t: PyReadonlyArray1<'py, f64>,
    angles: PyReadonlyArray2<'py, f64>,
    torque: PyReadonlyArray2<'py, f64>,
    method: &str,
    cutoff: Option<f64>,
    parameters: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyDict>> {
    let known: Par2Parameters = crate::convert::parameters(py, None, parameters)?;
    let plant = Par2Plant::new(known).py(py)?;
    let (time, angles, torque) =
        (t.as_array().to_vec(), columns(py, "angles", &angles)?, columns(py, "torque", &torque)?);
    let log = Par2Log { time: &time, angles: [&angles[0], &angles[1]], torque: [&torque[0], &torque[1]] };
    let method = Method::by_name(method).py(py)?;
    let result = py.detach(|| identify_par2(&log, &plant, method, cutoff)).py(py)?;
    let d = fit_dict(py, &result.fit, &PAR2_PARAMETERS)?;
    d.set_item("method", result.method.name())?;
    d.set_item("cutoff_hz", result.cutoff)?;
    d.set_item("filter_order", result.filter_order)?;
    d.set_item("decimation", result.decimation)?;
    d.set_item("period", result.period)?;
    d.set_item("truth_names", PAR2_PARAMETERS.to_vec())?;
    let named = result.parameters(&known).py(py)?;
    d.set_item("parameters", parameters_dict(py, &named)?)?;
    Ok(d)
}

/// The identifiable combinations `{I, m_p, A, f_v, f_d}` of the PAR2 plant `parameters`.
#[pyfunction]
#[pyo3(signature = (parameters=None))]
fn par2_combinations<'py>(py: Python<'py>, parameters: Option<&Bound<'py, PyDict>>) -> PyResult<Bound<'py, PyDict>> {
    let known: Par2Parameters = crate::convert::parameters(py, None, parameters)?;
    let plant = Par2Plant::new(known).py(py)?;
    let d = PyDict::new(py);
    for (name, value) in PAR2_PARAMETERS.iter().zip(true_combinations(&plant)) {
        d.set_item(*name, value)?;
    }
    Ok(d)
}

/// The two columns of an (n, 2) array `name`.
fn columns(py: Python<'_>, name: &str, array: &PyReadonlyArray2<'_, f64>) -> PyResult<[Vec<f64>; 2]> {
    let r = rows::<2>(py, name, array)?;
    Ok([r.iter().map(|v| v[0]).collect(), r.iter().map(|v| v[1]).collect()])
}

/// A log's columns from the arrays Python passes.
fn log_columns<'py>(
    py: Python<'py>,
    t: &PyReadonlyArray1<'py, f64>,
    link: &PyReadonlyArray2<'py, f64>,
    motor: &Option<PyReadonlyArray2<'py, f64>>,
    torque: &PyReadonlyArray2<'py, f64>,
) -> PyResult<LogColumns> {
    let motor = motor.as_ref().map(|m| columns(py, "motor", m)).transpose()?;
    Ok((t.as_array().to_vec(), columns(py, "link", link)?, motor, columns(py, "torque", torque)?))
}

/// A linear fit's values, standard deviations and covariance by `names`, condition number and
/// equations.
fn fit_dict<'py>(py: Python<'py>, fit: &LinearFit, names: &[&str]) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let (values, std) = (PyDict::new(py), PyDict::new(py));
    for (i, name) in names.iter().enumerate() {
        values.set_item(*name, fit.values[i])?;
        std.set_item(*name, fit.std(i))?;
    }
    d.set_item("names", names.to_vec())?;
    d.set_item("values", values)?;
    d.set_item("std", std)?;
    let n = fit.covariance.nrows();
    let row_major: Vec<f64> = (0..n * n).map(|k| fit.covariance[(k / n, k % n)]).collect();
    d.set_item("covariance", to_matrix(py, row_major, n)?)?;
    d.set_item("condition_number", fit.condition_number)?;
    let equations = fit
        .blocks
        .iter()
        .map(|b| {
            let e = PyDict::new(py);
            e.set_item("name", b.name)?;
            e.set_item("rows", b.rows)?;
            e.set_item("residual_rms", b.residual_rms)?;
            e.set_item("observation_rms", b.observation_rms)?;
            e.set_item("scale", b.scale)?;
            let w = PyDict::new(py);
            w.set_item("lags", b.whiteness.lags)?;
            w.set_item("statistic", b.whiteness.statistic)?;
            w.set_item("p_value", b.whiteness.p_value)?;
            w.set_item("lag_one", b.whiteness.lag_one)?;
            e.set_item("whiteness", w)?;
            Ok(e)
        })
        .collect::<PyResult<Vec<_>>>()?;
    d.set_item("equations", equations)?;
    Ok(d)
}
