//! The batch runner: any estimator of the registry over a whole log, row by row through the
//! online engine ([`crate::estimate::engine`], which holds the row convention), into flat
//! row-major arrays.

use crate::error::{DataError, Error};
use crate::estimate::engine::OnlineEstimator;
use crate::estimate::{Diagnostics, RepairRecord};

/// A log as flat row-major arrays: `rows` times, `rows × m` measurements, `rows × p` inputs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Log<'a> {
    /// Time of each row (s), finite and strictly increasing.
    pub times: &'a [f64],
    /// Measurements, one row per time; NaN marks a missing component, ±∞ is an error.
    pub measurements: &'a [f64],
    /// Inputs, one row per time, finite; row `k` acts over `[t_k, t_{k+1})`.
    pub inputs: &'a [f64],
}

/// Per-row results of a run, flat and row-major, and the final diagnostics.
#[derive(Debug, Clone, PartialEq)]
pub struct EstimationRun {
    /// Number of rows.
    pub rows: usize,
    /// Posterior state estimate, `rows × n`.
    pub states: Vec<f64>,
    /// Posterior state standard deviations, `rows × n`.
    pub state_standard_deviations: Vec<f64>,
    /// Posterior output means, `rows × q`.
    pub output_means: Vec<f64>,
    /// Posterior output standard deviations, `rows × q`.
    pub output_standard_deviations: Vec<f64>,
    /// Innovations, `rows × m`; NaN for missing components and skipped updates.
    pub innovations: Vec<f64>,
    /// Normalised innovation squared per row over the available components; NaN if skipped.
    pub normalised_innovation_squared: Vec<f64>,
    /// Measurement components used per row; 0 if the update was skipped.
    pub rows_used: Vec<usize>,
    /// Per row, the channels found stuck and not fused, as bits (channel `i` is bit `i`).
    pub stuck: Vec<u64>,
    /// The filter's diagnostics at the end, with the repairs made for the output moments.
    pub diagnostics: Diagnostics,
}

/// Runs `estimator` (just built, or reset) over `log`.
///
/// # Errors
/// [`DataError::Input`] for inconsistent lengths or a bad row, checked before any filtering;
/// the errors of the engine's steps, each naming the row and its time.
pub fn run(estimator: &mut dyn OnlineEstimator, log: &Log<'_>) -> Result<EstimationRun, Error> {
    let dims = estimator.dimensions();
    check_log(log, dims.measurements, dims.inputs)?;
    let rows = log.times.len();
    let mut run = EstimationRun {
        rows,
        states: vec![0.0; rows * dims.states],
        state_standard_deviations: vec![0.0; rows * dims.states],
        output_means: vec![0.0; rows * dims.outputs],
        output_standard_deviations: vec![0.0; rows * dims.outputs],
        innovations: vec![0.0; rows * dims.measurements],
        normalised_innovation_squared: Vec::with_capacity(rows),
        rows_used: Vec::with_capacity(rows),
        stuck: Vec::with_capacity(rows),
        diagnostics: Diagnostics::default(),
    };
    let mut output_repairs = RepairRecord::default();
    let (n, q, m, p) = (dims.states, dims.outputs, dims.measurements, dims.inputs);
    for k in 0..rows {
        let at_row = |error: Error| error.in_context(&format!("row {k} (t = {} s)", log.times[k]));
        let summary = estimator
            .step(log.times[k], &log.measurements[k * m..(k + 1) * m], &log.inputs[k * p..(k + 1) * p])
            .map_err(at_row)?;
        let repair = estimator
            .outputs_to(
                &mut run.output_means[k * q..(k + 1) * q],
                Some(&mut run.output_standard_deviations[k * q..(k + 1) * q]),
            )
            .map_err(at_row)?;
        output_repairs.record(repair);
        estimator.state_to(
            &mut run.states[k * n..(k + 1) * n],
            &mut run.state_standard_deviations[k * n..(k + 1) * n],
            None,
        )?;
        estimator.innovation_to(&mut run.innovations[k * m..(k + 1) * m])?;
        run.normalised_innovation_squared.push(summary.normalised_innovation_squared);
        run.rows_used.push(summary.rows_used);
        run.stuck.push(summary.stuck);
    }
    run.diagnostics = estimator.diagnostics().with_output_repairs(output_repairs);
    Ok(run)
}

/// Runs `estimator` (just built, or reset) over `log`, then the Rauch–Tung–Striebel smoother
/// back over it ([`crate::estimate::smoother`]): the states, outputs and their standard
/// deviations are the smoothed ones; innovations, NIS and rows used stay the forward pass's.
///
/// # Errors
/// As [`run`]; the smoother's errors, naming the row.
pub fn run_smoothed(estimator: &mut dyn OnlineEstimator, log: &Log<'_>) -> Result<EstimationRun, Error> {
    estimator.record(true);
    let result = run(estimator, log).and_then(|mut run| {
        let repairs = estimator.smoothed_to(
            &mut run.states,
            &mut run.state_standard_deviations,
            &mut run.output_means,
            &mut run.output_standard_deviations,
        )?;
        run.diagnostics = estimator.diagnostics().with_output_repairs(repairs);
        Ok(run)
    });
    estimator.record(false);
    result
}

pub(crate) fn check_log(log: &Log<'_>, measurements: usize, inputs: usize) -> Result<(), Error> {
    let rows = log.times.len();
    if log.measurements.len() != rows * measurements || log.inputs.len() != rows * inputs {
        return Err(DataError::Input(format!(
            "log has {rows} times, {} measurement values and {} input values: the lengths must agree ({} and {}, \
             {measurements} and {inputs} per row)",
            log.measurements.len(),
            log.inputs.len(),
            rows * measurements,
            rows * inputs
        ))
        .into());
    }
    for (k, &t) in log.times.iter().enumerate() {
        if !t.is_finite() {
            return Err(DataError::Input(format!("row {k}: time = {t} is not finite")).into());
        }
        if k > 0 && t <= log.times[k - 1] {
            return Err(DataError::Input(format!(
                "row {k}: time = {t} does not increase strictly (row {} has {})",
                k - 1,
                log.times[k - 1]
            ))
            .into());
        }
        let row = &log.measurements[k * measurements..(k + 1) * measurements];
        if let Some((i, value)) = row.iter().enumerate().find(|(_, v)| v.is_infinite()) {
            return Err(DataError::Input(format!(
                "row {k}: measurement {i} = {value} must be finite, or NaN for a missing component"
            ))
            .into());
        }
        let row = &log.inputs[k * inputs..(k + 1) * inputs];
        if let Some((i, value)) = row.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(DataError::Input(format!("row {k}: input {i} = {value} is not finite")).into());
        }
    }
    Ok(())
}
