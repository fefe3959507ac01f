//! Noise covariances learned from a log: the Q and R under which the filter's innovations are
//! most likely (maximum likelihood by the prediction-error decomposition, Schweppe 1965; for
//! nonlinear filters the quasi-likelihood of the filter's own Gaussian innovations, Ljung 1999,
//! section 7.4). No truth is used.
//!
//! The innovations `ν_k` with covariances `S_k` of one forward pass give
//!
//! ```text
//! ln L(θ) = −½ Σ_k ( ν_kᵀ S_k⁻¹ ν_k + ln det S_k + m_k ln 2π )
//! ```
//!
//! over the rows that were updated (`m_k` components each). Q and R are linear in the
//! variances `σ_j² = e^{θ_j}`: `Q(θ) = Σ_j σ_j² B_j`, `R(θ) = Σ_k σ_k² e_k e_kᵀ`, where the
//! structure chooses the `B_j`:
//!
//! - `diagonal`: `B_j = e_j e_jᵀ`, one variance per state (n + m parameters);
//! - `physical`: one variance per disturbance the model declares
//!   ([`crate::model::Disturbance`]: an unmodelled torque on each body, say), held over a
//!   step: `B_j = Γ_j Γ_jᵀ` with `Γ_j = (Δt/2)(A + I) e_{s_j}`, the trapezoidal rule for
//!   `∫₀^Δt Φ(τ) e_{s_j} dτ`, `A` the RK4 map's Jacobian at the first filtered state, `Δt` the
//!   log's median step (exact `(Δt²/2, Δt)` on a double integrator). Few parameters, and Q has
//!   the correlations between position and velocity that the physics gives it.
//!
//! `−ln L` is minimised over θ by Nelder–Mead (derivative-free: a filter's likelihood is
//! continuous but not smooth where a covariance repair or a gate starts to act), restarted from
//! its best point until a restart gains less than the tolerance. The standard errors of θ are
//! those of the inverse Hessian of `−ln L` (central differences), i.e. the relative standard
//! errors of the variances.

use std::sync::Mutex;

use argmin::core::{CostFunction, Executor, State};
use argmin::solver::neldermead::NelderMead;
use nalgebra::{DMatrix, SMatrix, SVector};
use rayon::prelude::*;

use crate::error::{Error, EstimationError};
use crate::estimate::engine::OnlineEstimator;
use crate::estimate::run::Log;
use crate::model::{Model, Quantity};

/// How Q and R are parameterised (see the module documentation).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum NoiseStructure {
    /// One variance per state and per measurement component.
    Diagonal,
    /// One variance per disturbance the model declares, and per measurement component.
    Physical,
}

impl NoiseStructure {
    /// Every structure, `physical` (the default) first.
    pub const ALL: [NoiseStructure; 2] = [NoiseStructure::Physical, NoiseStructure::Diagonal];

    /// The structure's name.
    pub fn name(self) -> &'static str {
        match self {
            NoiseStructure::Diagonal => "diagonal",
            NoiseStructure::Physical => "physical",
        }
    }

    /// The structure called `name`.
    ///
    /// # Errors
    /// [`EstimationError::Input`] naming the known structures.
    pub fn by_name(name: &str) -> Result<Self, Error> {
        Self::ALL.into_iter().find(|s| s.name() == name).ok_or_else(|| {
            EstimationError::Input(format!("unknown noise structure '{name}'; choose 'physical' or 'diagonal'")).into()
        })
    }
}

/// One learned variance's identity: its name, the unit of its standard deviation, its meaning.
#[derive(Debug, Clone, PartialEq)]
pub struct NoiseTerm {
    /// Name, unit and meaning (a state, a disturbance or a measurement component).
    pub quantity: Quantity,
    /// Whether it is a measurement (R) variance; otherwise a process (Q) one.
    pub measurement: bool,
}

/// `Q(θ) = Σ_j e^{θ_j} B_j` over the process terms, `R(θ)` diagonal over the measurement ones.
#[derive(Debug, Clone, PartialEq)]
pub struct NoiseBasis<const NX: usize, const NZ: usize> {
    /// The parameters, process terms first.
    pub terms: Vec<NoiseTerm>,
    /// `B_j` of each process term.
    pub process: Vec<SMatrix<f64, NX, NX>>,
}

impl<const NX: usize, const NZ: usize> NoiseBasis<NX, NZ> {
    /// `diagonal`: one term per state of `M`, one per measurement.
    pub fn diagonal<M: Model<NX, NU, NZ>, const NU: usize>() -> Self {
        let terms = M::STATES.iter().map(|&quantity| NoiseTerm { quantity, measurement: false });
        let process = (0..NX)
            .map(|i| {
                let mut b = SMatrix::zeros();
                b[(i, i)] = 1.0;
                b
            })
            .collect();
        Self { terms: terms.chain(measurement_terms::<M, NX, NU, NZ>()).collect(), process }
    }

    /// `physical`: one term per disturbance of `M`, `B_j = Γ_j Γ_jᵀ` at `state`, `input`, `dt`.
    ///
    /// # Errors
    /// [`EstimationError::Input`] if `M` declares no disturbance.
    pub fn physical<M: Model<NX, NU, NZ>, const NU: usize>(
        model: &M,
        state: &SVector<f64, NX>,
        input: &SVector<f64, NU>,
        dt: f64,
    ) -> Result<Self, Error> {
        if M::DISTURBANCES.is_empty() {
            return Err(EstimationError::Input(format!(
                "the model {} declares no disturbances: use the noise structure 'diagonal'",
                M::NAME
            ))
            .into());
        }
        let (_, jacobian) = model.transition_jacobian(state, input, dt);
        let trapezoid = (jacobian + SMatrix::<f64, NX, NX>::identity()) * (0.5 * dt);
        let process = M::DISTURBANCES.iter().map(|d| unit_outer(&trapezoid.column(d.state).into_owned())).collect();
        let terms = M::DISTURBANCES.iter().map(|d| NoiseTerm { quantity: d.quantity, measurement: false });
        Ok(Self { terms: terms.chain(measurement_terms::<M, NX, NU, NZ>()).collect(), process })
    }

    /// `(Q, R)` for the variances `e^θ`, row-major.
    pub fn covariances(&self, theta: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let mut q = SMatrix::<f64, NX, NX>::zeros();
        for (b, t) in self.process.iter().zip(theta) {
            q += b * t.exp();
        }
        let r = SMatrix::<f64, NZ, NZ>::from_diagonal(&SVector::from_fn(|k, _| theta[self.process.len() + k].exp()));
        (q.transpose().as_slice().to_vec(), r.transpose().as_slice().to_vec())
    }

    /// The θ that reproduces the diagonal of `(q, r)` (row-major) term by term: for a process
    /// term, the variance whose `B_j` alone gives `q`'s entry at `B_j`'s largest diagonal
    /// element. Zero entries start at 1e-12 of that scale.
    pub fn start(&self, q: &[f64], r: &[f64]) -> Vec<f64> {
        let process = self.process.iter().map(|b| {
            let (i, scale) = b.diagonal().argmax();
            (q[i * NX + i] / scale).max(1e-12 * scale).ln()
        });
        let measurement = (0..NZ).map(|k| r[k * NZ + k].max(1e-300).ln());
        process.chain(measurement).collect()
    }
}

fn unit_outer<const N: usize>(v: &SVector<f64, N>) -> SMatrix<f64, N, N> {
    v * v.transpose()
}

fn measurement_terms<M: Model<NX, NU, NZ>, const NX: usize, const NU: usize, const NZ: usize>()
-> impl Iterator<Item = NoiseTerm> {
    M::MEASUREMENTS.into_iter().map(|quantity| NoiseTerm { quantity, measurement: true })
}

/// How long to search.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TuningOptions {
    /// Largest number of likelihood evaluations of the search (the Hessian's come on top).
    pub max_evaluations: usize,
    /// The search stops when the simplex's `−ln L` values have a standard deviation below this,
    /// and restarts stop when one gains less than ten times this.
    pub tolerance: f64,
}

impl Default for TuningOptions {
    /// 20 000 evaluations, 1e-4 (a likelihood ratio of 1.0001).
    fn default() -> Self {
        Self { max_evaluations: 20_000, tolerance: 1e-4 }
    }
}

/// The likelihood, the NIS and the parameters' fit of one forward pass.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fit {
    /// `ln L`.
    pub log_likelihood: f64,
    /// Mean NIS over the updated rows.
    pub mean_nis: f64,
    /// Mean number of components per updated row: the mean NIS of a consistent filter.
    pub mean_components: f64,
    /// Rows updated.
    pub rows: usize,
}

/// One learned variance.
#[derive(Debug, Clone, PartialEq)]
pub struct LearnedVariance {
    /// What it is.
    pub term: NoiseTerm,
    /// Its starting value.
    pub initial: f64,
    /// The learned value.
    pub value: f64,
    /// Standard error of `ln value` (≈ the relative standard error of `value`); NaN where the
    /// likelihood's Hessian is not positive definite (a term the log cannot determine).
    pub log_standard_error: f64,
    /// Whether the search stopped at the edge of its range (`e^{θ₀−30}` to `e^{θ₀+15}`):
    /// the log asks for less (or more) noise than the range holds.
    pub at_bound: bool,
}

/// The result: the learned Q and R, each variance with its uncertainty, and the search.
#[derive(Debug, Clone, PartialEq)]
pub struct Tuned {
    /// Every parameter, process terms first.
    pub variances: Vec<LearnedVariance>,
    /// Learned Q, row-major.
    pub process_noise: Vec<f64>,
    /// Learned R, row-major.
    pub measurement_noise: Vec<f64>,
    /// The period (s) the learned Q is the noise of, as the filter scales it (see
    /// [`crate::estimate::FilterSettings::process_noise_period`]); `None`: per step.
    pub process_noise_period: Option<f64>,
    /// The fit with the starting Q and R.
    pub before: Fit,
    /// The fit with the learned ones.
    pub after: Fit,
    /// The best `−ln L` after each evaluation of the search, in order.
    pub convergence: Vec<f64>,
    /// Restarts of the search (0: the first search already met the tolerance on restart).
    pub restarts: usize,
    /// Whether the search met its tolerance within its evaluations.
    pub converged: bool,
    /// Whether the Hessian at the optimum is positive definite.
    pub hessian_positive_definite: bool,
}

/// Builds an estimator with row-major Q and R.
pub type Builder<'a> = dyn Fn(&[f64], &[f64]) -> Result<Box<dyn OnlineEstimator>, Error> + Sync + 'a;

/// Learns the variances of `basis` from `log`, starting at `start` (one θ per term).
///
/// # Errors
/// The builder's and the forward pass's errors at the start (a log the starting filter cannot
/// run); [`EstimationError::Input`] for a `start` of the wrong length, or a log with no update.
pub fn tune<const NX: usize, const NZ: usize>(
    build: &Builder<'_>,
    basis: &NoiseBasis<NX, NZ>,
    start: &[f64],
    log: &Log<'_>,
    options: &TuningOptions,
) -> Result<Tuned, Error> {
    if start.len() != basis.terms.len() {
        return Err(EstimationError::Input(format!(
            "{} starting values for {} noise terms",
            start.len(),
            basis.terms.len()
        ))
        .into());
    }
    let problem = Likelihood { build, basis, log, start };
    let before = problem.fit(start)?;
    if before.rows == 0 {
        return Err(
            EstimationError::Input("the log has no row with a measurement: nothing to learn from".into()).into()
        );
    }
    let Search { theta, restarts, converged, convergence } = problem.search(options);
    let theta = problem.clamp(&theta);
    let after = problem.fit(&theta)?;
    let (errors, positive) = problem.standard_errors(&theta);
    let (q, r) = basis.covariances(&theta);
    let variances = basis
        .terms
        .iter()
        .enumerate()
        .map(|(j, term)| LearnedVariance {
            term: term.clone(),
            initial: start[j].exp(),
            value: theta[j].exp(),
            log_standard_error: errors[j],
            at_bound: theta[j] <= start[j] + LOWER + 0.5 || theta[j] >= start[j] + UPPER - 0.5,
        })
        .collect();
    Ok(Tuned {
        variances,
        process_noise: q,
        measurement_noise: r,
        process_noise_period: None,
        before,
        after,
        convergence,
        restarts,
        converged,
        hessian_positive_definite: positive,
    })
}

/// The search range of each θ about its start.
const LOWER: f64 = -30.0;
const UPPER: f64 = 15.0;
/// The starting simplex's step in θ (a factor e² ≈ 7.4 in variance).
const SIMPLEX_STEP: f64 = 2.0;
/// The central differences' step in θ for the Hessian.
const HESSIAN_STEP: f64 = 0.1;
const RESTARTS: usize = 5;
/// How much smaller a knock-out start makes its term (a factor e⁸ ≈ 3000 in variance).
const KNOCK_OUT: f64 = 8.0;
/// The tolerance of the first, parallel searches.
const SCOUT_TOLERANCE: f64 = 1e-2;

struct Likelihood<'a, const NX: usize, const NZ: usize> {
    build: &'a Builder<'a>,
    basis: &'a NoiseBasis<NX, NZ>,
    log: &'a Log<'a>,
    start: &'a [f64],
}

impl<const NX: usize, const NZ: usize> Likelihood<'_, NX, NZ> {
    fn clamp(&self, theta: &[f64]) -> Vec<f64> {
        theta.iter().zip(self.start).map(|(t, s)| t.clamp(s + LOWER, s + UPPER)).collect()
    }

    /// One forward pass at θ.
    fn fit(&self, theta: &[f64]) -> Result<Fit, Error> {
        let (q, r) = self.basis.covariances(theta);
        let mut estimator = (self.build)(&q, &r)?;
        let dims = estimator.dimensions();
        let (m, p) = (dims.measurements, dims.inputs);
        let (mut log_likelihood, mut nis, mut components, mut rows) = (0.0, 0.0, 0usize, 0usize);
        for (k, &time) in self.log.times.iter().enumerate() {
            let step =
                estimator.step(time, &self.log.measurements[k * m..(k + 1) * m], &self.log.inputs[k * p..(k + 1) * p]);
            let summary = step.map_err(|e| e.in_context(&format!("row {k} (t = {time} s)")))?;
            if summary.rows_used > 0 {
                let used = summary.rows_used as f64;
                log_likelihood -= 0.5
                    * (summary.normalised_innovation_squared
                        + summary.log_determinant
                        + used * std::f64::consts::TAU.ln());
                nis += summary.normalised_innovation_squared;
                components += summary.rows_used;
                rows += 1;
            }
        }
        let per_row = |v: f64| if rows == 0 { f64::NAN } else { v / rows as f64 };
        Ok(Fit { log_likelihood, mean_nis: per_row(nis), mean_components: per_row(components as f64), rows })
    }

    /// `−ln L` at θ clamped to its range, plus a quadratic pull back into the range; +∞ where
    /// the filter fails.
    fn objective(&self, theta: &[f64]) -> f64 {
        let clamped = self.clamp(theta);
        let excess: f64 = theta.iter().zip(&clamped).map(|(t, c)| (t - c).powi(2)).sum();
        match self.fit(&clamped) {
            Ok(fit) if fit.log_likelihood.is_finite() => -fit.log_likelihood + excess,
            _ => f64::INFINITY,
        }
    }

    /// The search: Nelder–Mead to a loose tolerance from the start and from each knock-out
    /// start (one process term e⁻⁸ smaller), in parallel, since a term the search has made small
    /// no longer moves the likelihood and the search cannot bring it back (the likelihood has
    /// such local optima where two disturbances explain the same model error); then from the
    /// best of them to the tolerance, restarted until a restart gains less than ten times it.
    fn search(&self, options: &TuningOptions) -> Search {
        let starts: Vec<Vec<f64>> = std::iter::once(self.start.to_vec())
            .chain((0..self.basis.process.len()).map(|j| {
                let mut start = self.start.to_vec();
                start[j] -= KNOCK_OUT;
                start
            }))
            .collect();
        let budget = options.max_evaluations / 4 / starts.len();
        let scouts: Vec<Option<NelderMeadRun>> =
            starts.par_iter().map(|start| self.nelder_mead(start, SCOUT_TOLERANCE, budget)).collect();
        let mut trace: Vec<f64> = Vec::new();
        let mut best: Option<NelderMeadRun> = None;
        for run in scouts.into_iter().flatten() {
            trace.extend(&run.trace);
            if best.as_ref().is_none_or(|b| run.cost < b.cost) {
                best = Some(run);
            }
        }
        let mut best = best.unwrap_or_else(|| {
            let cost = self.objective(self.start);
            NelderMeadRun { theta: self.start.to_vec(), cost, converged: false, trace: vec![cost] }
        });
        let mut restarts = 0;
        let converged = loop {
            let budget = options.max_evaluations.saturating_sub(trace.len());
            let Some(run) = self.nelder_mead(&best.theta, options.tolerance, budget) else {
                break false;
            };
            trace.extend(&run.trace);
            let gain = best.cost - run.cost;
            let run_converged = run.converged;
            if run.cost < best.cost {
                best = run;
            }
            if !run_converged || gain < 10.0 * options.tolerance || restarts == RESTARTS {
                break run_converged && gain < 10.0 * options.tolerance;
            }
            restarts += 1;
        };
        // The best after each evaluation, in the order above.
        let mut lowest = f64::INFINITY;
        let record = trace.iter().map(|&v| {
            lowest = lowest.min(v);
            lowest
        });
        Search { theta: best.theta, restarts, converged, convergence: record.collect() }
    }

    fn nelder_mead(&self, from: &[f64], tolerance: f64, budget: usize) -> Option<NelderMeadRun> {
        // Each iteration evaluates one to n + 2 points; the budget bounds the iterations.
        if budget <= from.len() + 1 {
            return None;
        }
        let simplex = std::iter::once(from.to_vec())
            .chain((0..from.len()).map(|i| {
                let mut vertex = from.to_vec();
                vertex[i] += SIMPLEX_STEP;
                vertex
            }))
            .collect();
        let solver = NelderMead::new(simplex).with_sd_tolerance(tolerance).ok()?;
        let cost = Cost { likelihood: self, trace: Mutex::new(Vec::new()) };
        let result = Executor::new(cost, solver).configure(|state| state.max_iters((budget / 2) as u64)).run().ok()?;
        let state = result.state();
        let converged = matches!(
            state.get_termination_status(),
            argmin::core::TerminationStatus::Terminated(argmin::core::TerminationReason::SolverConverged)
        );
        let (theta, cost) = (state.get_best_param()?.clone(), state.get_best_cost());
        let trace = result.problem.problem?.trace.into_inner().unwrap_or_else(|e| e.into_inner());
        Some(NelderMeadRun { theta, cost, converged, trace })
    }

    /// Standard errors of θ from the inverse Hessian of `−ln L`, and whether the Hessian is
    /// positive definite (NaN errors if not).
    fn standard_errors(&self, theta: &[f64]) -> (Vec<f64>, bool) {
        let n = theta.len();
        let at = |steps: &[(usize, f64)]| {
            let mut point = theta.to_vec();
            for &(i, s) in steps {
                point[i] += s * HESSIAN_STEP;
            }
            self.fit(&point).map(|f| -f.log_likelihood).unwrap_or(f64::NAN)
        };
        let pairs: Vec<(usize, usize)> = (0..n).flat_map(|i| (i..n).map(move |j| (i, j))).collect();
        let centre = at(&[]);
        let entries: Vec<f64> = pairs
            .par_iter()
            .map(|&(i, j)| {
                if i == j {
                    (at(&[(i, 1.0)]) - 2.0 * centre + at(&[(i, -1.0)])) / HESSIAN_STEP.powi(2)
                } else {
                    (at(&[(i, 1.0), (j, 1.0)]) - at(&[(i, 1.0), (j, -1.0)]) - at(&[(i, -1.0), (j, 1.0)])
                        + at(&[(i, -1.0), (j, -1.0)]))
                        / (4.0 * HESSIAN_STEP.powi(2))
                }
            })
            .collect();
        let mut hessian = DMatrix::<f64>::zeros(n, n);
        for (&(i, j), &value) in pairs.iter().zip(&entries) {
            hessian[(i, j)] = value;
            hessian[(j, i)] = value;
        }
        if !hessian.iter().all(|v| v.is_finite()) {
            return (vec![f64::NAN; n], false);
        }
        match hessian.cholesky() {
            Some(cholesky) => {
                let inverse = cholesky.inverse();
                ((0..n).map(|i| inverse[(i, i)].sqrt()).collect(), true)
            }
            _ => (vec![f64::NAN; n], false),
        }
    }
}

/// One Nelder–Mead run: its best point and value, whether it met its tolerance, and every
/// value it evaluated.
struct NelderMeadRun {
    theta: Vec<f64>,
    cost: f64,
    converged: bool,
    trace: Vec<f64>,
}

struct Search {
    theta: Vec<f64>,
    restarts: usize,
    converged: bool,
    convergence: Vec<f64>,
}

/// The objective as argmin sees it, recording each value.
struct Cost<'a, 'b, const NX: usize, const NZ: usize> {
    likelihood: &'a Likelihood<'b, NX, NZ>,
    trace: Mutex<Vec<f64>>,
}

impl<const NX: usize, const NZ: usize> CostFunction for Cost<'_, '_, NX, NZ> {
    type Param = Vec<f64>;
    type Output = f64;

    fn cost(&self, theta: &Self::Param) -> Result<Self::Output, argmin::core::Error> {
        let value = self.likelihood.objective(theta);
        if let Ok(mut trace) = self.trace.lock() {
            trace.push(value);
        }
        Ok(value)
    }
}

/// Learns Q and R for `model` from `log` in `structure`, starting from the settings of `base`
/// (the estimator as the user configured it, just built), each trial built by `build`.
///
/// # Errors
/// [`crate::error::DataError::Input`] for a bad log (as [`crate::estimate::run::run`]), fewer
/// than two rows; as [`NoiseBasis::physical`] and [`tune`].
pub fn tune_model<M, const NX: usize, const NU: usize, const NZ: usize>(
    model: &M,
    mut base: Box<dyn OnlineEstimator>,
    build: &Builder<'_>,
    structure: NoiseStructure,
    log: &Log<'_>,
    options: &TuningOptions,
) -> Result<Tuned, Error>
where
    M: Model<NX, NU, NZ>,
{
    crate::estimate::run::check_log(log, NZ, NU)?;
    if log.times.len() < 2 {
        return Err(crate::error::DataError::Input(format!(
            "the log has {} row: learning noise needs at least two",
            log.times.len()
        ))
        .into());
    }
    let settings = base.settings();
    let basis = match structure {
        NoiseStructure::Diagonal => NoiseBasis::diagonal::<M, NU>(),
        NoiseStructure::Physical => {
            base.step(log.times[0], &log.measurements[..NZ], &log.inputs[..NU])?;
            let (mut mean, mut std) = ([0.0; NX], [0.0; NX]);
            base.state_to(&mut mean, &mut std, None)?;
            let input = SVector::<f64, NU>::from_column_slice(&log.inputs[..NU]);
            let dt = median_step(log.times);
            let mut basis = NoiseBasis::physical(model, &SVector::from(mean), &input, dt)?;
            // The filter scales Q by Δt / T: over T, so that a median step gets σ² Γ Γᵀ.
            let scale = settings.process_noise_period.map_or(1.0, |period| period / dt);
            basis.process.iter_mut().for_each(|b| *b *= scale);
            basis
        }
    };
    let start = basis.start(&settings.process_noise, &settings.measurement_noise);
    let tuned = tune(build, &basis, &start, log, options)?;
    Ok(Tuned { process_noise_period: settings.process_noise_period, ..tuned })
}

fn median_step(times: &[f64]) -> f64 {
    let mut steps: Vec<f64> = times.windows(2).map(|w| w[1] - w[0]).collect();
    steps.sort_by(f64::total_cmp);
    steps[steps.len() / 2]
}
