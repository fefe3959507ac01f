//! The online estimator engine: one filter on one model, fed one row at a time. It holds the
//! row convention once, for every caller (the batch runner, the Monte Carlo, the Python
//! binding, the C ABI and the closed loop):
//!
//! `(x̂₀, P₀)` of the filter describe the time of the first row. The first row gets a
//! measurement update only; every later row `k` gets one time update over `t[k] − t[k−1]` with
//! `u[k−1]` held (the input acting since the previous row), then a measurement update with
//! `z[k]`. Outputs at row `k` use `u[k]`, the input acting at `t[k]`.
//!
//! [`Estimator`] is the typed engine (fixed sizes, no allocation per step); [`OnlineEstimator`]
//! is the same engine behind slices, so that a binding can hold any filter on any model in one
//! `Box<dyn OnlineEstimator>` built by the registry ([`crate::estimate::registry`]).

use nalgebra::{SMatrix, SVector};

use crate::error::{Error, EstimationError};
use crate::estimate::smoother::{ForwardRow, Gaussian, smooth, smooth_segment};
use crate::estimate::stuck::{StuckDetection, StuckMonitor};
use crate::estimate::{Deviations, Diagnostics, Filter, Moments, Repair, RepairRecord, UpdateReport};
use crate::model::{Model, Outputs, Quantity};
use crate::sim::closed_loop::StateSource;

/// How the filter's initial state is taken at the first row.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[non_exhaustive]
pub enum Initialisation {
    /// `x̂₀` of the settings, as given.
    #[default]
    AsGiven,
    /// `x̂₀` with each directly measured state ([`Model::MEASURED_STATES`]) replaced by the
    /// first row's measurement where present (the five-bar paper's "taken as the first measured
    /// values" `[E 3.2]`). P₀ is unchanged.
    FirstMeasurement,
}

impl Initialisation {
    /// Both, in the order of their names.
    pub const ALL: [Initialisation; 2] = [Initialisation::AsGiven, Initialisation::FirstMeasurement];

    /// `paper` (as given; the settings' default is the paper's x₀) or `first-measurement`.
    pub fn name(self) -> &'static str {
        match self {
            Initialisation::AsGiven => "paper",
            Initialisation::FirstMeasurement => "first-measurement",
        }
    }

    /// The initialisation called `name`.
    ///
    /// # Errors
    /// [`EstimationError::Input`] naming the known ones.
    pub fn by_name(name: &str) -> Result<Self, Error> {
        Self::ALL.into_iter().find(|i| i.name() == name).ok_or_else(|| {
            EstimationError::Input(format!("unknown initialisation '{name}'; choose 'paper' or 'first-measurement'"))
                .into()
        })
    }
}

/// The row last processed: its time, its input (held over the next time update) and what its
/// measurement update did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Row<const NU: usize, const NZ: usize> {
    /// Time of the row (s).
    pub time: f64,
    /// Input acting from this row's time on.
    pub input: SVector<f64, NU>,
    /// The measurement update of this row.
    pub report: UpdateReport<NZ>,
    /// The channels found stuck at this row and not fused, as bits (channel `i` is bit `i`).
    pub stuck: u64,
}

/// One filter `F` on one model `M` of `NX` states, `NU` inputs, `NZ` measurements and `NY`
/// outputs, fed row by row (module documentation).
#[derive(Debug, Clone)]
pub struct Estimator<F, M, const NX: usize, const NU: usize, const NZ: usize, const NY: usize> {
    model: M,
    filter: F,
    initial: F,
    initialisation: Initialisation,
    last: Option<Row<NU, NZ>>,
    history: Option<History<NX, NU>>,
    stuck: Option<StuckMonitor<NZ>>,
    initial_stuck: Option<StuckMonitor<NZ>>,
}

/// The forward pass kept for the smoother: per row its estimates and its input.
#[derive(Debug, Clone, Default)]
struct History<const NX: usize, const NU: usize> {
    rows: Vec<ForwardRow<NX>>,
    inputs: Vec<SVector<f64, NU>>,
}

impl<F, M, const NX: usize, const NU: usize, const NZ: usize, const NY: usize> Estimator<F, M, NX, NU, NZ, NY>
where
    F: Filter<NX, NU, NZ> + Clone,
    M: Model<NX, NU, NZ> + Outputs<NX, NU, NY>,
{
    /// An engine before its first row: `filter` at `(x̂₀, P₀)`.
    pub fn new(model: M, filter: F, initialisation: Initialisation) -> Self {
        const { assert!(NZ <= 64, "stuck channels are reported as the bits of a u64") };
        Self {
            model,
            initial: filter.clone(),
            filter,
            initialisation,
            last: None,
            history: None,
            stuck: None,
            initial_stuck: None,
        }
    }

    /// The same engine detecting stuck sensors ([`crate::estimate::stuck`]; `None`: never).
    #[must_use]
    pub fn with_stuck_detection(self, detection: Option<StuckDetection>) -> Self {
        let noise = self.filter.settings().measurement_noise;
        let monitor = detection.map(|d| StuckMonitor::new(d, &noise));
        Self { stuck: monitor, initial_stuck: monitor, ..self }
    }

    /// Processes one row at `time` (s): `measurement` (NaN = missing component) and `input`
    /// acting from `time` until the next row. Allocation-free; on error the engine is unchanged.
    ///
    /// # Errors
    /// [`EstimationError::Input`] for a non-finite time or input or a time that does not
    /// increase; the errors of [`Filter::predict`] and [`Filter::update`].
    pub fn step(
        &mut self,
        time: f64,
        measurement: &SVector<f64, NZ>,
        input: &SVector<f64, NU>,
    ) -> Result<&Row<NU, NZ>, Error> {
        check_row::<M, NX, NU, NZ>(time, input, self.last.as_ref().map(|row| row.time))?;
        // Copies, not allocations: the filter and the monitor are committed only if both halves succeed.
        let mut monitor = self.stuck;
        let before = monitor.map(|_| self.model.measure(self.filter.state()));
        let mut filter = self.filter.clone();
        let mut prediction = None;
        match &self.last {
            Some(last) => {
                filter.predict(&self.model, &last.input, time - last.time)?;
                if self.history.is_some() {
                    let predicted = Gaussian { state: *filter.state(), covariance: *filter.covariance() };
                    prediction = Some((predicted, *filter.smoothing_cross_covariance()));
                }
            }
            None if self.initialisation == Initialisation::FirstMeasurement => {
                let state = initial_state_from_measurement::<M, NX, NU, NZ>(filter.state(), measurement);
                let covariance = *filter.covariance();
                filter.set_estimate(&state, &covariance)?;
            }
            None => {}
        }
        let screened = monitor.as_mut().zip(before).map(|(m, before)| {
            let motion = self.model.measure(filter.state()) - before;
            m.screen(time, measurement, &motion)
        });
        let report = filter.update(&self.model, screened.as_ref().unwrap_or(measurement))?;
        if let Some(history) = self.history.as_mut() {
            let filtered = Gaussian { state: *filter.state(), covariance: *filter.covariance() };
            history.rows.push(ForwardRow { filtered, prediction });
            history.inputs.push(*input);
        }
        self.filter = filter;
        self.stuck = monitor;
        let stuck = monitor.map_or(0, |m| m.stuck_mask());
        Ok(self.last.insert(Row { time, input: *input, report, stuck }))
    }

    /// Mean and covariance of the outputs at the last row, with its input.
    ///
    /// # Errors
    /// [`EstimationError::Input`] before the first row; as [`Filter::output_moments`].
    pub fn output_moments(&self) -> Result<Moments<NY>, Error> {
        self.filter.output_moments(&self.model, &self.last_row()?.input)
    }

    /// The mean of [`Estimator::output_moments`] and the standard deviations on its diagonal,
    /// for less work ([`Filter::output_deviations`]).
    ///
    /// # Errors
    /// As [`Estimator::output_moments`].
    pub fn output_deviations(&self) -> Result<Deviations<NY>, Error> {
        self.filter.output_deviations(&self.model, &self.last_row()?.input)
    }

    /// The mean of [`Estimator::output_moments`] alone, and the repair it needed.
    ///
    /// # Errors
    /// As [`Estimator::output_moments`].
    pub fn output_mean(&self) -> Result<(SVector<f64, NY>, Option<Repair>), Error> {
        self.filter.output_mean(&self.model, &self.last_row()?.input)
    }

    /// The filter, at the last row's posterior.
    pub fn filter(&self) -> &F {
        &self.filter
    }

    /// The model.
    pub fn model(&self) -> &M {
        &self.model
    }

    /// The last row processed, if any.
    pub fn last(&self) -> Option<&Row<NU, NZ>> {
        self.last.as_ref()
    }

    /// Replaces the input held from the last row on. A closed loop knows a sample's input only
    /// after the controller has used the sample's estimate: it steps with the input held so
    /// far, then holds the new one here. Before the first row it does nothing.
    pub fn hold_input(&mut self, input: &SVector<f64, NU>) {
        if let Some(row) = self.last.as_mut() {
            row.input = *input;
        }
    }

    /// Back to the state just after [`Estimator::new`] (a recording goes on, emptied).
    pub fn reset(&mut self) {
        self.filter = self.initial.clone();
        self.stuck = self.initial_stuck;
        self.last = None;
        if let Some(history) = self.history.as_mut() {
            *history = History::default();
        }
    }

    /// Starts (`true`, from the next row on, emptying any earlier recording) or stops keeping
    /// every row's estimates for [`Estimator::smoothed`]. Recording allocates as rows come in;
    /// without it, a step does not allocate.
    pub fn record(&mut self, on: bool) {
        self.history = on.then(History::default);
        self.filter.keep_smoothing_cross_covariance(on);
        self.initial.keep_smoothing_cross_covariance(on);
    }

    /// The smoothed state estimates of the recorded rows, each with the row's input
    /// ([`crate::estimate::smoother`]).
    ///
    /// # Errors
    /// [`EstimationError::Input`] when nothing was recorded; the smoother's errors.
    pub fn smoothed(&self) -> Result<Vec<(Gaussian<NX>, SVector<f64, NU>)>, Error> {
        let history = self.recorded()?;
        Ok(smooth(&history.rows)?.into_iter().zip(history.inputs.iter().copied()).collect())
    }

    fn recorded(&self) -> Result<&History<NX, NU>, Error> {
        self.history.as_ref().ok_or_else(|| {
            EstimationError::Input("smoothing needs the rows recorded: call record(true) first".into()).into()
        })
    }

    /// Writes the smoothed estimates `smoothed` (rows from `first_row` on, each with its input
    /// from `inputs`), their standard deviations and the output moments at them into `out`.
    fn write_smoothed(
        &self,
        smoothed: &[Gaussian<NX>],
        inputs: &[SVector<f64, NU>],
        first_row: usize,
        out: SmoothedBuffers<'_>,
    ) -> Result<RepairRecord, Error> {
        let rows = smoothed.len();
        out.check(rows, NX, NY)?;
        if let (Some(first), false) = (smoothed.first(), out.first.is_empty()) {
            first.pack(out.first);
        }
        let mut repairs = RepairRecord::default();
        for (k, (estimate, input)) in smoothed.iter().zip(inputs).enumerate() {
            let at_row = |error: Error| error.in_context(&format!("smoothed row {}", first_row + k));
            // A fresh copy per row: a square-root filter keeps its factor across `set_estimate`
            // when the covariance is its own, so the moments must not depend on the rows before.
            let mut filter = self.filter.clone();
            filter.set_estimate(&estimate.state, &estimate.covariance).map_err(at_row)?;
            let outputs = filter.output_deviations(&self.model, input).map_err(at_row)?;
            repairs.record(outputs.repair);
            out.states[k * NX..(k + 1) * NX].copy_from_slice(estimate.state.as_slice());
            out.state_std[k * NX..(k + 1) * NX].copy_from_slice(standard_deviations(&estimate.covariance).as_slice());
            out.outputs[k * NY..(k + 1) * NY].copy_from_slice(outputs.mean.as_slice());
            out.output_std[k * NY..(k + 1) * NY].copy_from_slice(outputs.standard_deviations.as_slice());
        }
        Ok(repairs)
    }

    fn last_row(&self) -> Result<&Row<NU, NZ>, Error> {
        self.last.as_ref().ok_or_else(|| EstimationError::Input("no row has been processed yet".into()).into())
    }
}

/// The engine as a closed loop's state source: each sample is a row (its measurement, the
/// input held since the previous sample), and the controller gets `read` of the output means.
#[derive(Debug, Clone)]
pub struct EstimatorSource<F, M, E, const NX: usize, const NU: usize, const NZ: usize, const NY: usize> {
    engine: Estimator<F, M, NX, NU, NZ, NY>,
    read: fn(&SVector<f64, NY>) -> E,
    output_repairs: RepairRecord,
}

impl<F, M, E, const NX: usize, const NU: usize, const NZ: usize, const NY: usize>
    EstimatorSource<F, M, E, NX, NU, NZ, NY>
{
    /// `engine` before its first row, its outputs read by `read`.
    pub fn new(engine: Estimator<F, M, NX, NU, NZ, NY>, read: fn(&SVector<f64, NY>) -> E) -> Self {
        Self { engine, read, output_repairs: RepairRecord::default() }
    }

    /// The engine.
    pub fn engine(&self) -> &Estimator<F, M, NX, NU, NZ, NY> {
        &self.engine
    }

    /// The filter's counters, with the repairs the output estimates needed.
    pub fn diagnostics(&self) -> Diagnostics
    where
        F: Filter<NX, NU, NZ>,
    {
        self.engine.filter.diagnostics().with_output_repairs(self.output_repairs)
    }
}

impl<F, M, E, const NP: usize, const NX: usize, const NU: usize, const NZ: usize, const NY: usize>
    StateSource<NP, NZ, NU> for EstimatorSource<F, M, E, NX, NU, NZ, NY>
where
    F: Filter<NX, NU, NZ> + Clone,
    M: Model<NX, NU, NZ> + Outputs<NX, NU, NY> + Clone,
    E: Copy,
{
    type Estimate = E;

    fn estimate(
        &mut self,
        time: f64,
        measurement: &SVector<f64, NZ>,
        _truth: Option<&SVector<f64, NP>>,
    ) -> Result<E, Error> {
        let held = self.engine.last().map_or_else(SVector::zeros, |row| row.input);
        self.engine.step(time, measurement, &held)?;
        let (mean, repair) = self.engine.output_mean()?;
        self.output_repairs.record(repair);
        Ok((self.read)(&mean))
    }

    fn hold(&mut self, input: &SVector<f64, NU>) {
        self.engine.hold_input(input);
    }
}

/// Checks one step's time and input (named by the model) against the previous step's time.
fn check_row<M, const NX: usize, const NU: usize, const NZ: usize>(
    time: f64,
    input: &SVector<f64, NU>,
    previous: Option<f64>,
) -> Result<(), Error>
where
    M: Model<NX, NU, NZ>,
{
    if !time.is_finite() {
        return Err(EstimationError::Input(format!("time = {time}: must be finite")).into());
    }
    if let Some((i, v)) = input.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(EstimationError::Input(format!("input {} = {v}: must be finite", M::INPUTS[i].name)).into());
    }
    match previous {
        Some(previous) if time <= previous => {
            Err(EstimationError::Input(format!("time {time} is not greater than the previous step's {previous}"))
                .into())
        }
        _ => Ok(()),
    }
}

/// `x0` with each directly measured state replaced by its measured value where present.
pub fn initial_state_from_measurement<M, const NX: usize, const NU: usize, const NZ: usize>(
    x0: &SVector<f64, NX>,
    measurement: &SVector<f64, NZ>,
) -> SVector<f64, NX>
where
    M: Model<NX, NU, NZ>,
{
    let mut x = *x0;
    for (row, state) in M::MEASURED_STATES.into_iter().enumerate() {
        if let Some(state) = state {
            if measurement[row].is_finite() {
                x[state] = measurement[row];
            }
        }
    }
    x
}

/// The sizes of an estimator's vectors.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Dimensions {
    /// States of the filter.
    pub states: usize,
    /// Inputs per row.
    pub inputs: usize,
    /// Measurements per row.
    pub measurements: usize,
    /// Outputs (the physical quantities reported).
    pub outputs: usize,
}

/// What one row's update did, without its vectors.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepSummary {
    /// Time of the row (s).
    pub time: f64,
    /// Normalised innovation squared over the available components; NaN if skipped.
    pub normalised_innovation_squared: f64,
    /// `ln det S` over the available components; NaN if skipped.
    pub log_determinant: f64,
    /// Measurement components used; 0 if the update was skipped.
    pub rows_used: usize,
    /// Components the innovation gate rejected.
    pub rejected: usize,
    /// The channels found stuck and not fused, as bits (channel `i` is bit `i`).
    pub stuck: u64,
}

/// Where a smoothed segment goes: per row (row-major) the state estimate, its standard
/// deviations, the output means and theirs; and the first row's smoothed estimate packed as
/// [`Gaussian::pack`] (empty: not wanted).
#[derive(Debug)]
pub struct SmoothedBuffers<'a> {
    /// `rows × n` state estimates.
    pub states: &'a mut [f64],
    /// `rows × n` their standard deviations.
    pub state_std: &'a mut [f64],
    /// `rows × q` output means.
    pub outputs: &'a mut [f64],
    /// `rows × q` their standard deviations.
    pub output_std: &'a mut [f64],
    /// The first row's smoothed estimate (`n + n (n + 1) / 2` values), or empty.
    pub first: &'a mut [f64],
}

impl SmoothedBuffers<'_> {
    fn check(&self, rows: usize, states: usize, outputs: usize) -> Result<(), Error> {
        for (name, buffer, width) in [
            ("state", &*self.states, states),
            ("state std", &*self.state_std, states),
            ("output", &*self.outputs, outputs),
            ("output std", &*self.output_std, outputs),
        ] {
            if buffer.len() != rows * width {
                return Err(EstimationError::Input(format!(
                    "smoothed {name} buffer has {} values, expected {}",
                    buffer.len(),
                    rows * width
                ))
                .into());
            }
        }
        Ok(())
    }
}

/// The settings of a built estimator: x̂₀ and row-major P₀, Q, R.
#[derive(Debug, Clone, PartialEq)]
pub struct ResolvedSettings {
    /// x̂₀ (n values).
    pub initial_state: Vec<f64>,
    /// P₀ (n × n).
    pub initial_covariance: Vec<f64>,
    /// Q (n × n).
    pub process_noise: Vec<f64>,
    /// R (m × m).
    pub measurement_noise: Vec<f64>,
    /// The period Q is the noise of (s); `None`: Q per step.
    pub process_noise_period: Option<f64>,
}

/// The engine behind slices: any filter on any model, as the registry builds it. Slices must
/// have the lengths of [`OnlineEstimator::dimensions`] (a wrong length is an
/// [`EstimationError::Input`]); matrices are row-major. No method allocates but those that
/// return a `Vec` or a `Box`.
pub trait OnlineEstimator: Send + Sync {
    /// The sizes of the state, input, measurement and output vectors.
    fn dimensions(&self) -> Dimensions;

    /// Names, units and descriptions of the filter's states.
    fn state_quantities(&self) -> Vec<Quantity>;

    /// Names, units and descriptions of the outputs.
    fn output_quantities(&self) -> Vec<Quantity>;

    /// [`Estimator::step`].
    ///
    /// # Errors
    /// As [`Estimator::step`], and a wrong slice length.
    fn step(&mut self, time: f64, measurement: &[f64], input: &[f64]) -> Result<StepSummary, Error>;

    /// The summary of the last row, if any.
    fn last_step(&self) -> Option<StepSummary>;

    /// Writes the state estimate, its standard deviations and (if given) the covariance.
    ///
    /// # Errors
    /// A wrong slice length.
    fn state_to(&self, mean: &mut [f64], std: &mut [f64], covariance: Option<&mut [f64]>) -> Result<(), Error>;

    /// Writes the output means and, if given, their standard deviations at the last row; the
    /// repair of the state covariance they needed is returned, not counted.
    ///
    /// # Errors
    /// As [`Estimator::output_moments`], and a wrong slice length.
    fn outputs_to(&self, mean: &mut [f64], std: Option<&mut [f64]>) -> Result<Option<Repair>, Error>;

    /// Writes the innovation of the last row (NaN for missing components).
    ///
    /// # Errors
    /// Before the first row, and a wrong slice length.
    fn innovation_to(&self, innovation: &mut [f64]) -> Result<(), Error>;

    /// `(x − x̂)ᵀ P⁻¹ (x − x̂)` for the true state `truth`.
    ///
    /// # Errors
    /// [`EstimationError::Numerical`] if P is not positive definite; a wrong slice length.
    fn normalised_error_squared(&self, truth: &[f64]) -> Result<f64, Error>;

    /// The settings the filter runs with, covariances symmetrised and row-major.
    fn settings(&self) -> ResolvedSettings;

    /// The filter's counters.
    fn diagnostics(&self) -> Diagnostics;

    /// Back to the state just after creation.
    fn reset(&mut self);

    /// [`Estimator::record`].
    fn record(&mut self, on: bool);

    /// Writes, per recorded row, the smoothed state estimate and its standard deviations and
    /// the output means and standard deviations at it (each `rows × n` or `rows × q`,
    /// row-major); returns the repairs the output moments needed.
    ///
    /// # Errors
    /// As [`Estimator::smoothed`], naming the row; the output moments' errors; a wrong slice
    /// length.
    fn smoothed_to(
        &self,
        states: &mut [f64],
        state_std: &mut [f64],
        outputs: &mut [f64],
        output_std: &mut [f64],
    ) -> Result<RepairRecord, Error>;

    /// Values per row of [`OnlineEstimator::drain_recorded`]: the packed forward row
    /// ([`ForwardRow::pack`]), then the row's input.
    fn forward_row_length(&self) -> usize;

    /// The rows recorded so far (since [`OnlineEstimator::record`] or the last drain), packed
    /// `rows × forward_row_length` row-major, leaving the recording on and empty: a long log's
    /// forward pass goes to a file batch by batch, for [`OnlineEstimator::smooth_segment`].
    fn drain_recorded(&mut self) -> Vec<f64>;

    /// The backward pass over the packed forward rows `forward` (as drained), the first of
    /// them row `first_row` of the log ([`crate::estimate::smoother::smooth_segment`]): `next`
    /// is `None` when they end the log, else the packed forward row after them and its smoothed
    /// estimate packed as [`Gaussian::pack`]. Writes into `out` as
    /// [`OnlineEstimator::smoothed_to`] does, and the first row's smoothed estimate, packed,
    /// for the segment before; returns the repairs the output moments needed.
    ///
    /// # Errors
    /// As [`OnlineEstimator::smoothed_to`]; wrong slice lengths.
    fn smooth_segment(
        &self,
        forward: &[f64],
        next: Option<(&[f64], &[f64])>,
        first_row: usize,
        out: SmoothedBuffers<'_>,
    ) -> Result<RepairRecord, Error>;

    /// A copy, e.g. one per Monte Carlo run from a prototype.
    fn clone_box(&self) -> Box<dyn OnlineEstimator>;
}

impl<F, M, const NX: usize, const NU: usize, const NZ: usize, const NY: usize> OnlineEstimator
    for Estimator<F, M, NX, NU, NZ, NY>
where
    F: Filter<NX, NU, NZ> + Clone + Send + Sync + 'static,
    M: Model<NX, NU, NZ> + Outputs<NX, NU, NY> + Clone + Send + Sync + 'static,
{
    fn dimensions(&self) -> Dimensions {
        Dimensions { states: NX, inputs: NU, measurements: NZ, outputs: NY }
    }

    fn state_quantities(&self) -> Vec<Quantity> {
        M::STATES.to_vec()
    }

    fn output_quantities(&self) -> Vec<Quantity> {
        <M as Outputs<NX, NU, NY>>::OUTPUTS.to_vec()
    }

    fn step(&mut self, time: f64, measurement: &[f64], input: &[f64]) -> Result<StepSummary, Error> {
        let z = vector_of::<NZ>("measurement", measurement)?;
        let u = vector_of::<NU>("input", input)?;
        Ok(summary(Estimator::step(self, time, &z, &u)?))
    }

    fn last_step(&self) -> Option<StepSummary> {
        self.last.as_ref().map(summary)
    }

    fn state_to(&self, mean: &mut [f64], std: &mut [f64], covariance: Option<&mut [f64]>) -> Result<(), Error> {
        let p = self.filter.covariance();
        copy_to("state", self.filter.state(), mean)?;
        copy_to("state standard deviation", &standard_deviations(p), std)?;
        match covariance {
            Some(out) => copy_to("state covariance", &p.transpose(), out),
            None => Ok(()),
        }
    }

    fn outputs_to(&self, mean: &mut [f64], std: Option<&mut [f64]>) -> Result<Option<Repair>, Error> {
        match std {
            Some(std) => {
                let outputs = self.output_deviations()?;
                copy_to("output", &outputs.mean, mean)?;
                copy_to("output standard deviation", &outputs.standard_deviations, std)?;
                Ok(outputs.repair)
            }
            None => {
                let (values, repair) = self.output_mean()?;
                copy_to("output", &values, mean)?;
                Ok(repair)
            }
        }
    }

    fn innovation_to(&self, innovation: &mut [f64]) -> Result<(), Error> {
        copy_to("innovation", &self.last_row()?.report.innovation, innovation)
    }

    fn normalised_error_squared(&self, truth: &[f64]) -> Result<f64, Error> {
        let error = vector_of::<NX>("true state", truth)? - self.filter.state();
        self.filter.covariance().cholesky().map(|c| error.dot(&c.solve(&error))).ok_or_else(|| {
            EstimationError::Numerical("NEES: the state covariance is not positive definite".into()).into()
        })
    }

    fn settings(&self) -> ResolvedSettings {
        let s = self.filter.settings();
        ResolvedSettings {
            initial_state: s.initial_state.as_slice().to_vec(),
            initial_covariance: s.initial_covariance.transpose().as_slice().to_vec(),
            process_noise: s.process_noise.transpose().as_slice().to_vec(),
            measurement_noise: s.measurement_noise.transpose().as_slice().to_vec(),
            process_noise_period: s.process_noise_period,
        }
    }

    fn diagnostics(&self) -> Diagnostics {
        let stuck_episodes = self.stuck.map_or(0, |m| m.episodes().iter().sum());
        Diagnostics { stuck_episodes, ..*self.filter.diagnostics() }
    }

    fn reset(&mut self) {
        Estimator::reset(self);
    }

    fn record(&mut self, on: bool) {
        Estimator::record(self, on);
    }

    fn smoothed_to(
        &self,
        states: &mut [f64],
        state_std: &mut [f64],
        outputs: &mut [f64],
        output_std: &mut [f64],
    ) -> Result<RepairRecord, Error> {
        let history = self.recorded()?;
        let smoothed = smooth(&history.rows)?;
        let out = SmoothedBuffers { states, state_std, outputs, output_std, first: &mut [] };
        self.write_smoothed(&smoothed, &history.inputs, 0, out)
    }

    fn forward_row_length(&self) -> usize {
        ForwardRow::<NX>::PACKED + NU
    }

    fn drain_recorded(&mut self) -> Vec<f64> {
        let width = OnlineEstimator::forward_row_length(self);
        let Some(history) = self.history.as_mut() else { return Vec::new() };
        let mut packed = vec![0.0; history.rows.len() * width];
        for ((row, input), out) in history.rows.iter().zip(&history.inputs).zip(packed.chunks_exact_mut(width)) {
            row.pack(&mut out[..ForwardRow::<NX>::PACKED]);
            out[ForwardRow::<NX>::PACKED..].copy_from_slice(input.as_slice());
        }
        *history = History::default();
        packed
    }

    fn smooth_segment(
        &self,
        forward: &[f64],
        next: Option<(&[f64], &[f64])>,
        first_row: usize,
        out: SmoothedBuffers<'_>,
    ) -> Result<RepairRecord, Error> {
        let width = OnlineEstimator::forward_row_length(self);
        let lengths_agree = forward.len() % width == 0
            && next.is_none_or(|(row, estimate)| row.len() == width && estimate.len() == Gaussian::<NX>::PACKED)
            && (out.first.is_empty() || out.first.len() == Gaussian::<NX>::PACKED);
        if !lengths_agree {
            return Err(EstimationError::Input(format!(
                "smoother segment: forward rows of {width} values, a next row of {width} and a smoothed estimate of                  {} expected",
                Gaussian::<NX>::PACKED
            ))
            .into());
        }
        let rows: Vec<ForwardRow<NX>> = forward.chunks_exact(width).map(ForwardRow::unpack).collect();
        let inputs: Vec<SVector<f64, NU>> = forward
            .chunks_exact(width)
            .map(|row| SVector::from_column_slice(&row[ForwardRow::<NX>::PACKED..]))
            .collect();
        let next = next.map(|(row, estimate)| (ForwardRow::unpack(row), Gaussian::unpack(estimate)));
        let smoothed = smooth_segment(&rows, next.as_ref().map(|(row, estimate)| (row, estimate)), first_row)?;
        self.write_smoothed(&smoothed, &inputs, first_row, out)
    }

    fn clone_box(&self) -> Box<dyn OnlineEstimator> {
        Box::new(self.clone())
    }
}

fn summary<const NU: usize, const NZ: usize>(row: &Row<NU, NZ>) -> StepSummary {
    StepSummary {
        time: row.time,
        normalised_innovation_squared: row.report.normalised_innovation_squared,
        log_determinant: row.report.log_determinant,
        rows_used: row.report.rows_used,
        rejected: row.report.rejected,
        stuck: row.stuck,
    }
}

/// The square roots of a covariance's diagonal (negative rounding clamped to 0).
pub fn standard_deviations<const N: usize>(covariance: &SMatrix<f64, N, N>) -> SVector<f64, N> {
    square_roots(&covariance.diagonal())
}

/// The square roots of variances, negative rounding clamped to 0.
pub(crate) fn square_roots<const N: usize>(variances: &SVector<f64, N>) -> SVector<f64, N> {
    variances.map(|v| v.max(0.0).sqrt())
}

fn vector_of<const N: usize>(name: &str, values: &[f64]) -> Result<SVector<f64, N>, Error> {
    if values.len() != N {
        return Err(EstimationError::Input(format!("{name} has {} values, expected {N}", values.len())).into());
    }
    Ok(SVector::from_column_slice(values))
}

/// Copies a fixed-size matrix (column-major storage; pass the transpose for row-major) into
/// `out`, which must have exactly its length.
fn copy_to<const R: usize, const C: usize>(
    name: &str,
    values: &SMatrix<f64, R, C>,
    out: &mut [f64],
) -> Result<(), Error> {
    if out.len() != R * C {
        return Err(
            EstimationError::Input(format!("{name} buffer has {} values, expected {}", out.len(), R * C)).into()
        );
    }
    out.copy_from_slice(values.as_slice());
    Ok(())
}
