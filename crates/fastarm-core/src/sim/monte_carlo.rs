//! Parallel Monte Carlo of the five-bar paper scenario `[E 5]`: many measurement-noise draws
//! of the same truth, every requested filter on each, reduced to RMSE and NEES statistics.
//!
//! Run `i` (0-based) draws its measurement noise from the seed `base_seed + i` with
//! [`GaussianNoise`] of the paper's R, row after row, exactly as `fastarm.simulate(seed=…)`
//! does; its truth is the paper scenario's, the same for every run (the consistent 8-state
//! model from x₀ (3.6) with the constant input (2, 5) N m, integrated by the
//! [`ReferenceIntegrator`] at 1 ms, sampled every 14 ms for 10 s, 715 rows), with link
//! acceleration and jerk from [`FiveBar::link_derivatives`]. Each filter starts from the
//! paper's settings ([`crate::scenarios::fivebar_paper::paper_settings`],
//! [`crate::scenarios::fivebar_paper::consistent_settings`]), built by the registry, and runs in the
//! online engine ([`crate::estimate::engine`]): update only at the first row, then predict and update.
//!
//! What is measured, per case (filter × formulation) and run, over the rows with `t > 1 s`
//! (the window of the paper reproduction):
//! - RMSE of each of the 12 quantities `q_l1 … dddq_l2`: the root of the mean over those rows
//!   of the squared error of the output estimate;
//! - NEES of the state, `ε_k = (x_k − x̂_k)ᵀ P_k⁻¹ (x_k − x̂_k)` with the filter's own state: 12
//!   entries for the paper formulation (the 8 physical states, then the true link acceleration
//!   and jerk for x9..x12), 8 for the consistent one. Per run: its mean over the rows, and the
//!   fraction of rows with `ε_k` inside the two-sided 95 % interval of χ²(n) (a consistent
//!   filter, on truth drawn from its own model, has 95 %).
//!
//! The reduction over runs ([`summarise`]) is a sequential pass in run order over per-run
//! results collected into a `Vec` indexed by run, so a result is bit-for-bit the same whatever
//! the number of threads and however the runs were split into chunks.
//!
//! Note that the truth here has no process noise and an exactly known x₀, while the filters
//! assume the paper's generous Q: NEES well below `n` means conservative, not broken.

use std::ops::Range;

use nalgebra::{SMatrix, SVector};
use rayon::prelude::*;

use crate::error::{Error, EstimationError};
use crate::estimate::OnlineEstimator;
use crate::estimate::registry::{EstimationModel, EstimatorSpec, FilterKind, Formulation};
use crate::estimate::statistics::{Spread, chi_square_interval};
use crate::integrate::ReferenceIntegrator;
use crate::model::Model;
use crate::models::fivebar::{FiveBar, FiveBarConsistent};
use crate::scenarios::fivebar_paper as paper;
use crate::sim::sensors::GaussianNoise;
use crate::sim::simulate::simulate;

/// Quantities whose RMSE is reported: the 12 of
/// [`crate::models::fivebar::FIVEBAR_QUANTITIES`], in that order.
pub const QUANTITIES: usize = 12;

/// RMSE and NEES are taken over the rows with `t >` this, in s.
pub const EVALUATE_AFTER: f64 = 1.0;

/// One filter in one formulation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Case {
    /// The filter.
    pub filter: FilterKind,
    /// The five-bar formulation, from [`crate::estimate::registry::FORMULATIONS`].
    pub formulation: Formulation,
}

/// The shared truth of every run: times, inputs, true states and the 12 true quantities.
#[derive(Debug, Clone)]
struct Truth {
    times: Vec<f64>,
    inputs: Vec<SVector<f64, 2>>,
    states: Vec<SVector<f64, 8>>,
    quantities: Vec<SVector<f64, QUANTITIES>>,
    /// First row with `t > EVALUATE_AFTER`.
    first_evaluated: usize,
}

impl Truth {
    fn paper(robot: &FiveBar) -> Result<Self, Error> {
        let model = FiveBarConsistent(*robot);
        let rows = (paper::DURATION / paper::SAMPLE_PERIOD + 1e-9).floor() as usize + 1;
        let inputs = vec![SVector::from(paper::INPUT); rows];
        let x0: SVector<f64, 8> = SVector::from_fn(|i, _| paper::INITIAL_STATE[i]);
        let integrator = ReferenceIntegrator::new(paper::TRUTH_STEP)?;
        let states = simulate(&model, &x0, &inputs, paper::SAMPLE_PERIOD, &integrator)?;
        let quantities = states
            .iter()
            .zip(&inputs)
            .map(|(x, u)| {
                let d = robot.link_derivatives(&(*x).into(), u);
                SVector::from_fn(|i, _| if i < 8 { x[i] } else { d[i - 8] })
            })
            .collect();
        // The same floats as NumPy's `np.arange(rows) * dt`.
        let times: Vec<f64> = (0..rows).map(|k| k as f64 * paper::SAMPLE_PERIOD).collect();
        let first_evaluated = times.iter().position(|&t| t > EVALUATE_AFTER).unwrap_or(rows);
        if first_evaluated == rows {
            return Err(EstimationError::Input(format!("no row after t = {EVALUATE_AFTER} s to evaluate")).into());
        }
        Ok(Self { times, inputs, states, quantities, first_evaluated })
    }

    fn evaluated_rows(&self) -> usize {
        self.times.len() - self.first_evaluated
    }
}

/// What to run: the cases, the seeds, the robot. Validated and immutable; built once, it
/// serves any number of run ranges ([`run_range`]).
pub struct MonteCarloConfig {
    cases: Vec<Case>,
    base_seed: u64,
    robot: FiveBar,
    /// One estimator per case, built and validated once, copied for every run.
    prototypes: Vec<Box<dyn OnlineEstimator>>,
    truth: Truth,
    nees_intervals: Vec<(f64, f64)>,
}

impl MonteCarloConfig {
    /// The paper scenario with the filters `filters` in each formulation of `formulations`
    /// (names of [`crate::estimate::registry::FORMULATIONS`] for the five-bar; cases in that
    /// order: for each filter, each formulation), noise seeds from `base_seed`, robot `robot`
    /// (the paper's: [`FiveBar::default`]). Every filter starts from the paper's settings.
    ///
    /// # Errors
    /// [`EstimationError::Input`] for no filter or no formulation, one given twice, an unknown
    /// formulation or one whose measurements are not the paper's four; errors of the truth
    /// simulation.
    pub fn paper_scenario(
        filters: &[FilterKind],
        formulations: &[&str],
        base_seed: u64,
        robot: FiveBar,
    ) -> Result<Self, Error> {
        if filters.is_empty() || formulations.is_empty() {
            return Err(EstimationError::Input(
                "a Monte Carlo study needs at least one filter and one formulation".into(),
            )
            .into());
        }
        if let Some(kind) = first_repeated(filters) {
            return Err(EstimationError::Input(format!("filter '{}' is given twice", kind.name())).into());
        }
        if let Some(name) = first_repeated(formulations) {
            return Err(EstimationError::Input(format!("formulation '{name}' is given twice")).into());
        }
        let models =
            formulations.iter().map(|name| EstimationModel::fivebar(name, robot)).collect::<Result<Vec<_>, _>>()?;
        if let Some(model) = models.iter().find(|m| m.formulation().measurements != 4) {
            return Err(EstimationError::Input(format!(
                "formulation '{}' measures {} quantities; the paper scenario measures the link angles and \
                 velocities (4)",
                model.formulation().name,
                model.formulation().measurements
            ))
            .into());
        }
        let mut cases = Vec::with_capacity(filters.len() * models.len());
        let mut prototypes = Vec::with_capacity(cases.capacity());
        for &filter in filters {
            for model in &models {
                cases.push(Case { filter, formulation: model.formulation() });
                prototypes.push(model.build(&EstimatorSpec { filter, ..EstimatorSpec::default() })?);
            }
        }
        let nees_intervals =
            cases.iter().map(|case| chi_square_interval(case.formulation.states, 0.95)).collect::<Result<_, _>>()?;
        Ok(Self { cases, base_seed, robot, prototypes, truth: Truth::paper(&robot)?, nees_intervals })
    }

    /// The cases, in result order.
    pub fn cases(&self) -> &[Case] {
        &self.cases
    }

    /// Seed of run 0; run `i` uses `base_seed + i`.
    pub fn base_seed(&self) -> u64 {
        self.base_seed
    }

    /// The robot.
    pub fn robot(&self) -> &FiveBar {
        &self.robot
    }

    /// Rows of every run (715).
    pub fn rows(&self) -> usize {
        self.truth.times.len()
    }

    /// Rows evaluated (`t > 1 s`).
    pub fn evaluated_rows(&self) -> usize {
        self.truth.evaluated_rows()
    }

    /// The seed of run `run`.
    ///
    /// # Errors
    /// an error of kind [`ErrorKind::Input`](crate::error::ErrorKind::Input) if `base_seed + run` overflows.
    pub fn seed(&self, run: usize) -> Result<u64, Error> {
        u64::try_from(run).ok().and_then(|run| self.base_seed.checked_add(run)).ok_or_else(|| {
            Error::from(EstimationError::Input(format!("seed {} + run {run} does not fit in 64 bits", self.base_seed)))
        })
    }
}

/// The first entry that appears earlier in `items` too.
fn first_repeated<T: PartialEq>(items: &[T]) -> Option<&T> {
    items.iter().enumerate().find_map(|(i, item)| items[..i].contains(item).then_some(item))
}

/// One case's result in one run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CaseRun {
    /// RMSE of each quantity over the evaluated rows.
    pub rmse: [f64; QUANTITIES],
    /// Mean NEES of the state over the evaluated rows.
    pub nees_mean: f64,
    /// Fraction of the evaluated rows with NEES inside the 95 % interval of χ²(n).
    pub nees_inside: f64,
    /// Covariance repairs the filter made, and those its output estimates needed.
    pub repairs: u64,
}

/// One run's results, one entry per case in [`MonteCarloConfig::cases`] order.
#[derive(Debug, Clone, PartialEq)]
pub struct RunResult {
    /// Run index.
    pub run: usize,
    /// Noise seed.
    pub seed: u64,
    /// Per case.
    pub cases: Vec<CaseRun>,
}

/// Runs `runs` (indices, e.g. `0..1000` or one chunk of them) on the current rayon thread
/// pool (the global one unless called inside `ThreadPool::install`), results in run order.
///
/// # Errors
/// The error of the lowest-numbered run that failed, naming the run, its seed and the case.
pub fn run_range(config: &MonteCarloConfig, runs: Range<usize>) -> Result<Vec<RunResult>, Error> {
    let results: Vec<Result<RunResult, Error>> = runs.into_par_iter().map(|run| run_one(config, run)).collect();
    results.into_iter().collect()
}

/// One run: its measurements, then every case on them.
///
/// # Errors
/// As [`run_range`].
pub fn run_one(config: &MonteCarloConfig, run: usize) -> Result<RunResult, Error> {
    let seed = config.seed(run)?;
    let truth = &config.truth;
    let r = SMatrix::from_diagonal(&SVector::from(paper::MEASUREMENT_NOISE));
    let mut noise = GaussianNoise::<4>::new(&r, seed)?;
    let sensor = FiveBarConsistent(config.robot);
    let measurements: Vec<SVector<f64, 4>> = truth.states.iter().map(|x| sensor.measure(x) + noise.sample()).collect();
    let cases = config
        .prototypes
        .iter()
        .zip(&config.cases)
        .zip(&config.nees_intervals)
        .map(|((prototype, case), &interval)| {
            run_case(prototype.clone_box(), truth, &measurements, interval).map_err(|e| {
                e.in_context(&format!(
                    "Monte Carlo run {run} (seed {seed}), {} {}",
                    case.filter.name(),
                    case.formulation.name
                ))
            })
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok(RunResult { run, seed, cases })
}

/// One estimator over one run's measurements, accumulating errors without storing the run.
/// The true value of the filter's state is the first `n` of the 12 true quantities: the
/// physical states, then (paper formulation, 12 states) the true link acceleration and jerk.
fn run_case(
    mut estimator: Box<dyn OnlineEstimator>,
    truth: &Truth,
    measurements: &[SVector<f64, 4>],
    interval: (f64, f64),
) -> Result<CaseRun, Error> {
    let states = estimator.dimensions().states;
    let mut squared_error = SVector::<f64, QUANTITIES>::zeros();
    let mut outputs = SVector::<f64, QUANTITIES>::zeros();
    let (mut nees_sum, mut inside, mut output_repairs) = (0.0, 0_usize, 0_u64);
    for (k, measurement) in measurements.iter().enumerate() {
        let at_row = |error: Error| error.in_context(&format!("row {k} (t = {} s)", truth.times[k]));
        estimator.step(truth.times[k], measurement.as_slice(), truth.inputs[k].as_slice()).map_err(at_row)?;
        if k < truth.first_evaluated {
            continue;
        }
        let repair = estimator.outputs_to(outputs.as_mut_slice(), None).map_err(at_row)?;
        output_repairs += u64::from(repair.is_some());
        squared_error += (outputs - truth.quantities[k]).map(|e| e * e);
        let nees = estimator.normalised_error_squared(&truth.quantities[k].as_slice()[..states]).map_err(at_row)?;
        nees_sum += nees;
        inside += usize::from((interval.0..=interval.1).contains(&nees));
    }
    let rows = truth.evaluated_rows() as f64;
    let mut rmse = [0.0; QUANTITIES];
    for (value, sum) in rmse.iter_mut().zip(squared_error.iter()) {
        *value = (sum / rows).sqrt();
    }
    Ok(CaseRun {
        rmse,
        nees_mean: nees_sum / rows,
        nees_inside: inside as f64 / rows,
        repairs: estimator.diagnostics().repairs() + output_repairs,
    })
}

/// One case's statistics over all runs.
#[derive(Debug, Clone, PartialEq)]
pub struct CaseSummary {
    /// The case.
    pub case: Case,
    /// Size of the filter's state (NEES degrees of freedom).
    pub states: usize,
    /// Per quantity, the run-to-run spread of the RMSE over `t > 1 s`.
    pub rmse: [Spread; QUANTITIES],
    /// Mean NEES over runs and evaluated rows (every run has the same rows), and the spread of
    /// the per-run means.
    pub nees: Spread,
    /// Fraction of all (run, row) NEES values inside the 95 % interval of χ²(n).
    pub nees_inside: f64,
    /// That interval, `(χ²_{0.025}(n), χ²_{0.975}(n))`.
    pub nees_interval: (f64, f64),
    /// Covariance repairs over all runs.
    pub repairs: u64,
}

/// The study's result.
#[derive(Debug, Clone, PartialEq)]
pub struct MonteCarloSummary {
    /// Number of runs.
    pub runs: usize,
    /// Seed of run 0.
    pub base_seed: u64,
    /// Rows per run, and rows evaluated (`t > 1 s`).
    pub rows: usize,
    /// Rows evaluated per run.
    pub evaluated_rows: usize,
    /// Per case, in [`MonteCarloConfig::cases`] order.
    pub cases: Vec<CaseSummary>,
}

/// Reduces the results of runs `0..results.len()` in run order.
///
/// # Errors
/// an error of kind [`ErrorKind::Input`](crate::error::ErrorKind::Input) if there are no results, or `results[i]` is not run `i` of `config`.
pub fn summarise(config: &MonteCarloConfig, results: &[RunResult]) -> Result<MonteCarloSummary, Error> {
    if results.is_empty() {
        return Err(EstimationError::Input("a Monte Carlo summary needs at least one run".into()).into());
    }
    for (i, result) in results.iter().enumerate() {
        if result.run != i || result.seed != config.seed(i)? || result.cases.len() != config.cases.len() {
            return Err(EstimationError::Input(format!(
                "Monte Carlo result {i} is run {} (seed {}, {} cases): expected run {i} of this study",
                result.run,
                result.seed,
                result.cases.len()
            ))
            .into());
        }
    }
    let cases = config
        .cases
        .iter()
        .enumerate()
        .map(|(c, &case)| {
            let per_run = || results.iter().map(move |r| r.cases[c]);
            let mut rmse = [Spread { mean: 0.0, p05: 0.0, p50: 0.0, p95: 0.0 }; QUANTITIES];
            for (q, spread) in rmse.iter_mut().enumerate() {
                *spread = Spread::of(&mut per_run().map(|r| r.rmse[q]).collect::<Vec<_>>())?;
            }
            let nees = Spread::of(&mut per_run().map(|r| r.nees_mean).collect::<Vec<_>>())?;
            let nees_inside = per_run().map(|r| r.nees_inside).sum::<f64>() / results.len() as f64;
            Ok(CaseSummary {
                case,
                states: case.formulation.states,
                rmse,
                nees,
                nees_inside,
                nees_interval: config.nees_intervals[c],
                repairs: per_run().map(|r| r.repairs).sum(),
            })
        })
        .collect::<Result<_, Error>>()?;
    Ok(MonteCarloSummary {
        runs: results.len(),
        base_seed: config.base_seed,
        rows: config.rows(),
        evaluated_rows: config.evaluated_rows(),
        cases,
    })
}

/// Runs `0..runs` on the current rayon pool and reduces them.
///
/// # Errors
/// an error of kind [`ErrorKind::Input`](crate::error::ErrorKind::Input) for `runs == 0`; as [`run_range`] and [`summarise`].
pub fn run(config: &MonteCarloConfig, runs: usize) -> Result<MonteCarloSummary, Error> {
    if runs == 0 {
        return Err(EstimationError::Input("runs = 0: a Monte Carlo study needs at least one run".into()).into());
    }
    summarise(config, &run_range(config, 0..runs)?)
}
