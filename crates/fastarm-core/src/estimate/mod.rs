//! State estimators: the extended Kalman filter `[E 3]`, the scaled unscented Kalman filter in
//! additive and augmented form `[E 4]` and its square-root twins, and a runner over a log.
//!
//! Every filter implements [`Filter`]: a constant model is passed to each step (filters never
//! own it), a step never allocates on success and never panics, and a step that returns an
//! error leaves the filter exactly as it was (each step computes into locals and commits at
//! its end). Noise is additive in discrete time, `x_k = F(x_{k−1}, u) + w`, `z = h(x) + v`,
//! with `F` one RK4 step `[docs/fivebar.md, measurements and discretisation]`.
//!
//! Files: the filters [`ekf`] (`ekf`), [`ukf`] (the paper's augmented form, `ukf`) and
//! [`ukf_additive`] (`ukf-additive`), [`ukf_square_root`] (both forms propagating `√P`: `sr-ukf`,
//! `sr-ukf-additive`), what the unscented forms share (`unscented`,
//! [`sigma_points`]), [`repair`] (policies for covariances that are not positive definite),
//! [`measurement`] (missing components, the gate, the shared gain), [`smoother`] (the
//! Rauch–Tung–Striebel backward pass over a log), [`settings`], [`symmetric`]
//! (symmetric-matrix helpers); the [`registry`] of filters and formulations by name, the online
//! [`engine`] that holds the row convention, the batch [`run()`](run::run) over a log; the PAR2's
//! [`high_gain_observer`] and the Monte Carlo [`statistics`].

pub mod ekf;
pub mod engine;
pub mod filtered_differences;
pub mod high_gain_differentiator;
pub mod high_gain_observer;
pub mod levant;
pub mod measurement;
pub mod registry;
pub mod repair;
pub mod run;
pub mod settings;
pub mod sigma_points;
pub mod smoother;
pub mod statistics;
pub mod stuck;
pub mod symmetric;
pub mod tuning;
pub mod ukf;
pub mod ukf_additive;
pub mod ukf_square_root;
mod unscented;

use nalgebra::{SMatrix, SVector};

pub use ekf::ExtendedKalmanFilter;
pub use engine::{Estimator, Initialisation, OnlineEstimator};
pub use measurement::{InnovationGate, UpdateReport};
pub use registry::{EstimationModel, EstimatorSpec, FilterKind};
pub use repair::{Repair, RepairPolicy};
pub use run::{EstimationRun, run, run_smoothed};
pub use settings::FilterSettings;
pub use sigma_points::{Moments, UnscentedScaling};
pub use ukf::UnscentedKalmanFilter;
pub use ukf_additive::AdditiveUnscentedKalmanFilter;
pub use ukf_square_root::{AdditiveSquareRootUnscentedKalmanFilter, SquareRootUnscentedKalmanFilter};

use crate::error::{Error, EstimationError};
use crate::estimate::engine::standard_deviations;
use crate::model::{Model, Outputs};

/// What every filter holds: the current estimate and its diagnostics. Separate from [`Filter`]
/// so that these accessors resolve on a concrete filter without naming the input size.
pub trait Estimate<const NX: usize> {
    /// The current state estimate (a posteriori after an update, a priori after a predict).
    fn state(&self) -> &SVector<f64, NX>;

    /// The current state covariance, symmetric.
    fn covariance(&self) -> &SMatrix<f64, NX, NX>;

    /// Counters of steps and repairs so far.
    fn diagnostics(&self) -> &Diagnostics;

    /// `C_k = Cov(x_{k−1}, x_k | z_{1..k−1})`, the cross-covariance of the estimate before and
    /// after the last time update: what the Rauch–Tung–Striebel smoother needs from the forward
    /// pass ([`smoother`]). Zero before the first time update and unless
    /// [`Estimate::keep_smoothing_cross_covariance`] asked for it.
    fn smoothing_cross_covariance(&self) -> &SMatrix<f64, NX, NX>;

    /// Whether each time update computes [`Estimate::smoothing_cross_covariance`]: only for a
    /// smoother, so that a real-time step does not pay for it.
    fn keep_smoothing_cross_covariance(&mut self, on: bool);

    /// Replaces the estimate, e.g. to re-initialise from a measurement or restore a checkpoint.
    /// The covariance must be finite and symmetric; it need not be positive definite (the repair
    /// policy deals with that at the next step).
    fn set_estimate(&mut self, state: &SVector<f64, NX>, covariance: &SMatrix<f64, NX, NX>) -> Result<(), Error>;
}

/// The steps every filter offers, so that one runner works with any filter and any model.
///
/// `NX` states, `NU` inputs, `NZ` measurements, as in [`Model`].
pub trait Filter<const NX: usize, const NU: usize, const NZ: usize>: Estimate<NX> {
    /// The validated settings the filter was built with (covariances symmetrised).
    fn settings(&self) -> &FilterSettings<NX, NZ>;

    /// Time update over `time_step` seconds with `input` held constant.
    ///
    /// # Parameters
    /// - `model`: the model whose RK4 map is propagated.
    /// - `input`: the input `u` acting over the step (finite).
    /// - `time_step`: length of the step in seconds (finite, > 0).
    ///
    /// # Errors
    /// an error of kind [`ErrorKind::Input`](crate::error::ErrorKind::Input) for a bad argument, an error of kind [`ErrorKind::Numerical`](crate::error::ErrorKind::Numerical) for a non-finite result or a
    /// factorisation that failed under [`RepairPolicy::Error`]; the filter is then unchanged.
    fn predict<M: Model<NX, NU, NZ>>(
        &mut self,
        model: &M,
        input: &SVector<f64, NU>,
        time_step: f64,
    ) -> Result<(), Error>;

    /// Measurement update with `measurement`; NaN entries are missing components, and a
    /// measurement with every component missing skips the update (counted in
    /// [`Diagnostics::skipped_updates`]).
    ///
    /// # Errors
    /// As [`Filter::predict`]; ±∞ in `measurement` is an an error of kind [`ErrorKind::Input`](crate::error::ErrorKind::Input).
    fn update<M: Model<NX, NU, NZ>>(
        &mut self,
        model: &M,
        measurement: &SVector<f64, NZ>,
    ) -> Result<UpdateReport<NZ>, Error>;

    /// Mean and covariance of the model's outputs `y = g(x, u)` under the current estimate,
    /// for the input `input` acting at its time. The filter is not changed; a repair of the
    /// state covariance needed for it is returned in [`Moments::repair`], not counted.
    fn output_moments<M: Outputs<NX, NU, NY>, const NY: usize>(
        &self,
        model: &M,
        input: &SVector<f64, NU>,
    ) -> Result<Moments<NY>, Error>;

    /// The mean of [`Filter::output_moments`] and the standard deviations of its covariance's
    /// diagonal (`√P_y,ii`, negative rounding clamped to 0), for callers that need no
    /// cross-covariance (the estimate's `_std` columns): the same numbers, for less work where
    /// the filter can skip the off-diagonal (the EKF); with the repair, as in
    /// [`Moments::repair`].
    ///
    /// # Errors
    /// As [`Filter::output_moments`].
    fn output_deviations<M: Outputs<NX, NU, NY>, const NY: usize>(
        &self,
        model: &M,
        input: &SVector<f64, NU>,
    ) -> Result<Deviations<NY>, Error> {
        let moments = self.output_moments(model, input)?;
        Ok(Deviations {
            mean: moments.mean,
            standard_deviations: standard_deviations(&moments.covariance),
            repair: moments.repair,
        })
    }

    /// The mean of [`Filter::output_moments`] without the covariance, for callers that need
    /// only the estimate (the Monte Carlo RMSE): the same numbers, for less work; with it the
    /// repair of the state covariance it needed, as in [`Moments::repair`].
    ///
    /// # Errors
    /// As [`Filter::output_moments`].
    fn output_mean<M: Outputs<NX, NU, NY>, const NY: usize>(
        &self,
        model: &M,
        input: &SVector<f64, NU>,
    ) -> Result<(SVector<f64, NY>, Option<Repair>), Error>;
}

/// The outputs' mean and standard deviations, [`Filter::output_deviations`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Deviations<const N: usize> {
    /// Mean, as in [`Moments::mean`].
    pub mean: SVector<f64, N>,
    /// `√Pᵢᵢ` of the covariance, negative rounding clamped to 0.
    pub standard_deviations: SVector<f64, N>,
    /// The repair of the state covariance needed, as in [`Moments::repair`].
    pub repair: Option<Repair>,
}

/// How often one kind of repair was made, and the largest of them.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RepairRecord {
    /// Number of repairs.
    pub count: u64,
    /// Largest correction `‖M_repaired − M‖_F` (0 if none).
    pub largest_correction: f64,
}

impl RepairRecord {
    /// Counts `repair`, if there was one.
    pub fn record(&mut self, repair: Option<Repair>) {
        if let Some(repair) = repair {
            self.count += 1;
            self.largest_correction = self.largest_correction.max(repair.correction);
        }
    }
}

/// Counters a filter keeps so that no repair goes unreported `[docs/fivebar.md, filter settings]`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Diagnostics {
    /// Time updates made.
    pub predictions: u64,
    /// Measurement updates made (skipped ones not included).
    pub updates: u64,
    /// Measurement updates skipped because every component was missing or rejected.
    pub skipped_updates: u64,
    /// Measurement components rejected by the innovation gate.
    pub rejected_components: u64,
    /// Components the gate accepted after too many consecutive rejections.
    pub gate_reopenings: u64,
    /// Stuck-sensor episodes found (counted by the engine, [`crate::estimate::stuck`]).
    pub stuck_episodes: u64,
    /// Repairs of the state covariance before drawing sigma points (unscented filters).
    pub state_covariance: RepairRecord,
    /// Repairs of the innovation covariance before computing the gain.
    pub innovation_covariance: RepairRecord,
    /// Repairs of the state covariance for output moments (counted by the runner, since
    /// [`Filter::output_moments`] does not change the filter).
    pub output_covariance: RepairRecord,
}

impl Diagnostics {
    /// Counts what the innovation gate did in one update; returns the components rejected.
    pub(crate) fn record_gate(&mut self, counts: measurement::GateCounts) -> usize {
        self.rejected_components += counts.rejected as u64;
        self.gate_reopenings += counts.reopened as u64;
        counts.rejected
    }

    /// The same counters with `outputs` (the repairs the output estimates needed, which the
    /// filter does not count itself) added to [`Diagnostics::output_covariance`].
    #[must_use]
    pub fn with_output_repairs(mut self, outputs: RepairRecord) -> Self {
        self.output_covariance.count += outputs.count;
        self.output_covariance.largest_correction =
            self.output_covariance.largest_correction.max(outputs.largest_correction);
        self
    }

    /// Total number of repairs of any kind.
    pub fn repairs(&self) -> u64 {
        self.state_covariance.count + self.innovation_covariance.count + self.output_covariance.count
    }

    /// Largest correction of any repair.
    pub fn largest_correction(&self) -> f64 {
        self.state_covariance
            .largest_correction
            .max(self.innovation_covariance.largest_correction)
            .max(self.output_covariance.largest_correction)
    }
}

/// Checks the arguments of a time update.
pub(crate) fn check_prediction_arguments<const NU: usize>(
    input: &SVector<f64, NU>,
    time_step: f64,
) -> Result<(), Error> {
    if !(time_step.is_finite() && time_step > 0.0) {
        return Err(EstimationError::Input(format!("time step = {time_step}: must be a positive number")).into());
    }
    symmetric::require_finite_vector("input u", input)
}

/// Checks that a step's result is finite before it is committed.
pub(crate) fn check_finite_result<const NX: usize>(
    step: &str,
    state: &SVector<f64, NX>,
    covariance: &SMatrix<f64, NX, NX>,
) -> Result<(), Error> {
    check_finite_vector_result(step, "state", state)?;
    if let Some((i, j, value)) = symmetric::first_non_finite(covariance) {
        return Err(EstimationError::Numerical(format!(
            "{step} produced a non-finite covariance: entry ({i}, {j}) = {value}"
        ))
        .into());
    }
    Ok(())
}

/// A an error of kind [`ErrorKind::Numerical`](crate::error::ErrorKind::Numerical) naming `step`, `what` and the entry if `vector` is not finite.
pub(crate) fn check_finite_vector_result<const N: usize>(
    step: &str,
    what: &str,
    vector: &SVector<f64, N>,
) -> Result<(), Error> {
    match symmetric::first_non_finite(vector) {
        Some((i, _, value)) => {
            Err(EstimationError::Numerical(format!("{step} produced a non-finite {what}: entry {i} = {value}")).into())
        }
        None => Ok(()),
    }
}
