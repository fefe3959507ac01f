//! The five-bar tracking loop: one composition of the generic sampled-data loop
//! ([`crate::sim::closed_loop`]) for the flexible-joint controllers of
//! [`crate::control::flexible_joint`], fed with link acceleration and jerk by a state source.
//!
//! - Plant: the consistent 8-state five-bar `[E (2.5)]`, RK4 with substeps of at most
//!   `plant_step` (0.1 ms), started at rest at the reference's initial posture (motor angles at
//!   their static deflection `θ = q + g c cos q / K`).
//! - Sensors: [`FiveBarSensing`] (default 14-bit link encoders, link velocity σ = 0.01 rad/s).
//! - State sources: the truth, or fastarm's EKF or augmented UKF on the consistent model seen
//!   through these sensors ([`FiveBarEncoders`]) running online at the control rate, with R from
//!   the sensors and Q from [`process_noise`].
//! - Controllers: feedback linearisation, the feed-forward PD, the rigid PD.
//! - Zero-order hold at `sample_period` (1 ms), each torque clipped to `±torque_limit`.

use std::sync::Arc;

use nalgebra::{SMatrix, SVector};

use super::closed_loop::{
    Actuator, ClosedLoop, FeedbackController, IntegratedPlant, LoopParts, LoopSample, ReferenceSource,
    SampledController, StateSource, TrueState, TruthReader, require_positive,
};
use super::fivebar_sensors::{FiveBarSensing, FiveBarSensors};
use super::sensors::GaussianNoise;
use crate::control::flexible_joint::{
    FeedbackLinearization, FeedbackLinearizationConfig, FlexibleJointEstimate, MotorPd, MotorPdGains, MotorReference,
    reference_torque,
};
use crate::error::{ControlError, Error};
use crate::estimate::engine::{Estimator, EstimatorSource, Initialisation};
use crate::estimate::filtered_differences::{Butterworth, FilteredDifferences};
use crate::estimate::high_gain_differentiator::HighGainDifferentiator;
use crate::estimate::levant::LevantDifferentiator;
use crate::estimate::{
    Diagnostics, ExtendedKalmanFilter, FilterSettings, RepairPolicy, UnscentedKalmanFilter, UnscentedScaling,
};
use crate::integrate::ReferenceIntegrator;
use crate::models::fivebar::{FiveBar, FiveBarConsistent, FiveBarDisturbed, FiveBarEncoders};
use crate::trajectory::smooth::{RestToRest, Sine, SmoothReference, SmoothTrajectory};
use crate::trajectory::spline::QuinticSpline;

/// The paper's initial link posture x0 (3.6): q_l = (π/2, π), the centre of the default sine
/// and the start of the default move.
pub const CENTRE: [f64; 2] = [std::f64::consts::FRAC_PI_2, std::f64::consts::PI];

/// A reference of the five-bar loop.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum FiveBarTrajectory {
    /// A sine on each joint.
    Sine(Sine<2>),
    /// A rest-to-rest move.
    Move(RestToRest<2>),
    /// A spline fitted to samples (shared, so that a study's runs do not copy it).
    Samples(Arc<QuinticSpline<2>>),
}

impl FiveBarTrajectory {
    /// The default sine: 0.5 rad at 0.5 Hz on both joints about [`CENTRE`].
    ///
    /// # Errors
    /// None in practice (the constants are valid); as [`Sine::new`].
    pub fn default_sine() -> Result<Self, Error> {
        Self::sine(0.5, 0.5)
    }

    /// A sine of `amplitude` (rad) at `frequency` (Hz) on both joints about [`CENTRE`].
    ///
    /// # Errors
    /// As [`Sine::new`].
    pub fn sine(amplitude: f64, frequency: f64) -> Result<Self, Error> {
        Ok(Self::Sine(Sine::new(SVector::from(CENTRE), SVector::repeat(amplitude), SVector::repeat(frequency))?))
    }

    /// A rest-to-rest move of `distance` (rad) on both joints in `duration` (s) from [`CENTRE`];
    /// the default move is 1 rad in 1 s.
    ///
    /// # Errors
    /// As [`RestToRest::new`].
    pub fn rest_to_rest(distance: f64, duration: f64) -> Result<Self, Error> {
        Ok(Self::Move(RestToRest::new(SVector::from(CENTRE), SVector::repeat(distance), duration)?))
    }

    /// The quintic spline fitted to link angles `positions` (rad) at `times` (s), with knots
    /// about every `knot_spacing` s ([`QuinticSpline::fit`]); held at its ends outside them.
    ///
    /// # Errors
    /// As [`QuinticSpline::fit`].
    pub fn samples(times: &[f64], positions: &[SVector<f64, 2>], knot_spacing: f64) -> Result<Self, Error> {
        Ok(Self::Samples(Arc::new(QuinticSpline::fit(times, positions, knot_spacing)?)))
    }
}

impl ReferenceSource for FiveBarTrajectory {
    type Reference = SmoothReference<2>;

    fn reference(&self, time: f64) -> Result<SmoothReference<2>, Error> {
        match self {
            Self::Sine(t) => t.evaluate(time),
            Self::Move(t) => t.evaluate(time),
            Self::Samples(t) => t.evaluate(time),
        }
    }
}

/// The truth as a flexible-joint estimate: link angle, velocity, acceleration and jerk and the
/// motor's angle and velocity, from the plant's state through its own model.
#[derive(Debug, Clone, Copy)]
pub struct FlexibleJointTruth(pub FiveBar);

impl TruthReader<8, 6> for FlexibleJointTruth {
    type Estimate = FlexibleJointEstimate<2>;

    fn read(&self, x: &SVector<f64, 8>, _measurement: &SVector<f64, 6>) -> FlexibleJointEstimate<2> {
        // Link acceleration and jerk do not depend on the input.
        let d = self.0.link_derivatives(&(*x).into(), &SVector::zeros());
        FlexibleJointEstimate {
            link_position: SVector::from([x[0], x[1]]),
            link_velocity: SVector::from([x[4], x[5]]),
            link_acceleration: SVector::from([d[0], d[1]]),
            link_jerk: SVector::from([d[2], d[3]]),
            motor_position: SVector::from([x[2], x[3]]),
            motor_velocity: SVector::from([x[6], x[7]]),
            link_disturbance: SVector::zeros(),
            motor_disturbance: SVector::zeros(),
        }
    }
}

/// The 12 output means of the five-bar's filters (`q_l, q_m, dq_l, dq_m, ddq_l, dddq_l`) as a
/// flexible-joint estimate without disturbances.
fn from_outputs(y: &SVector<f64, 12>) -> FlexibleJointEstimate<2> {
    FlexibleJointEstimate {
        link_position: SVector::from([y[0], y[1]]),
        link_velocity: SVector::from([y[4], y[5]]),
        link_acceleration: SVector::from([y[8], y[9]]),
        link_jerk: SVector::from([y[10], y[11]]),
        motor_position: SVector::from([y[2], y[3]]),
        motor_velocity: SVector::from([y[6], y[7]]),
        link_disturbance: SVector::zeros(),
        motor_disturbance: SVector::zeros(),
    }
}

/// The 16 output means of [`FiveBarDisturbed`] (the 12, then `w_l1, w_l2, w_m1, w_m2`).
fn from_disturbed_outputs(y: &SVector<f64, 16>) -> FlexibleJointEstimate<2> {
    FlexibleJointEstimate {
        link_disturbance: SVector::from([y[12], y[13]]),
        motor_disturbance: SVector::from([y[14], y[15]]),
        ..from_outputs(&y.fixed_rows::<12>(0).into_owned())
    }
}

/// The EKF on the consistent model seen through the loop's sensors.
pub type LoopExtendedKalmanFilter = ExtendedKalmanFilter<8, 6>;
/// The paper's augmented UKF on it: `L = 8 + 8 + 6 = 22`, `S = 45`.
pub type LoopUnscentedKalmanFilter = UnscentedKalmanFilter<8, 6, 22, 45>;
/// The EKF on the model with torque disturbances ([`FiveBarDisturbed`], 12 states).
pub type DisturbedExtendedKalmanFilter = ExtendedKalmanFilter<12, 6>;
/// The augmented UKF on it: `L = 12 + 12 + 6 = 30`, `S = 61`.
pub type DisturbedUnscentedKalmanFilter = UnscentedKalmanFilter<12, 6, 30, 61>;

type Source<F, M, const NX: usize, const NY: usize> = EstimatorSource<F, M, FlexibleJointEstimate<2>, NX, 2, 6, NY>;

/// Which state source feeds the controller.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum FiveBarStateSourceKind {
    /// `true`: the plant's state.
    True,
    /// `ekf`: the extended Kalman filter online.
    ExtendedKalman,
    /// `ukf`: the paper's augmented unscented Kalman filter online.
    Unscented,
    /// `filtered-differences`: Butterworth-filtered backward differences of the link encoders.
    FilteredDifferences,
    /// `levant`: Levant's third-order robust exact differentiator on the link encoders.
    Levant,
    /// `high-gain-observer`: the PAR2 loop's linear high-gain observer extended to fourth order,
    /// on the link encoders.
    HighGainObserver,
}

impl FiveBarStateSourceKind {
    /// Every source, in the order of the names.
    pub const ALL: [FiveBarStateSourceKind; 6] = [
        Self::True,
        Self::ExtendedKalman,
        Self::Unscented,
        Self::FilteredDifferences,
        Self::Levant,
        Self::HighGainObserver,
    ];

    /// The source's name.
    pub fn name(self) -> &'static str {
        match self {
            Self::True => "true",
            Self::ExtendedKalman => "ekf",
            Self::Unscented => "ukf",
            Self::FilteredDifferences => "filtered-differences",
            Self::Levant => "levant",
            Self::HighGainObserver => "high-gain-observer",
        }
    }

    /// The source called `name`.
    ///
    /// # Errors
    /// [`ControlError::Input`] naming the known sources.
    pub fn by_name(name: &str) -> Result<Self, Error> {
        Self::ALL.into_iter().find(|k| k.name() == name).ok_or_else(|| {
            let known = Self::ALL.map(Self::name).join(", ");
            ControlError::Input(format!("unknown state source '{name}'; choose one of: {known}")).into()
        })
    }
}

/// A five-bar loop's state source.
#[derive(Debug, Clone)]
#[allow(clippy::large_enum_variant)]
pub enum FiveBarStateSource {
    /// The truth.
    True(TrueState<FlexibleJointTruth>),
    /// The EKF.
    ExtendedKalman(Source<LoopExtendedKalmanFilter, FiveBarEncoders, 8, 12>),
    /// The augmented UKF.
    Unscented(Source<LoopUnscentedKalmanFilter, FiveBarEncoders, 8, 12>),
    /// The EKF estimating the torque disturbances too.
    DisturbedExtendedKalman(Source<DisturbedExtendedKalmanFilter, FiveBarDisturbed, 12, 16>),
    /// The augmented UKF estimating the torque disturbances too.
    DisturbedUnscented(Source<DisturbedUnscentedKalmanFilter, FiveBarDisturbed, 12, 16>),
    /// A model-free differentiator of the link encoders.
    Differences(DifferencesSource),
}

/// A model-free differentiator of the link angles: their first three derivatives per sample.
/// Held by value, as every source is, so that a step copies it without allocating.
#[derive(Debug, Clone, Copy)]
#[allow(clippy::large_enum_variant)]
pub enum Differentiator {
    /// Butterworth-filtered backward differences.
    FilteredDifferences(FilteredDifferences<2>),
    /// Levant's robust exact differentiator.
    Levant(LevantDifferentiator<2>),
    /// The fourth-order linear high-gain observer.
    HighGain(HighGainDifferentiator<2>),
}

/// A model-free differentiator of the link encoders as a state source: the link angles are the
/// readings, their first three derivatives the differentiator's; the motor's angle and velocity
/// follow from them through the nominal link equation
/// (`θ = q + (d q̈ + g c cos q) / K`, `θ̇ = q̇ + (d q⃛ − g c sin q · q̇) / K`).
#[derive(Debug, Clone, Copy)]
pub struct DifferencesSource {
    differentiator: Differentiator,
    nominal: FiveBar,
}

impl StateSource<8, 6, 2> for DifferencesSource {
    type Estimate = FlexibleJointEstimate<2>;

    fn estimate(
        &mut self,
        _time: f64,
        measurement: &SVector<f64, 6>,
        _truth: Option<&SVector<f64, 8>>,
    ) -> Result<FlexibleJointEstimate<2>, Error> {
        let angles = SVector::from([measurement[0], measurement[1]]);
        let [velocity, acceleration, jerk] = match &mut self.differentiator {
            Differentiator::FilteredDifferences(d) => d.step(&angles)?,
            Differentiator::Levant(d) => d.step(&angles)?,
            Differentiator::HighGain(d) => d.step(&angles)?,
        };
        let [j1, j2] = &self.nominal.joints;
        let motor = |j: &crate::models::fivebar::Joint, i: usize| {
            let (sin, cos) = angles[i].sin_cos();
            let position = angles[i] + (j.d * acceleration[i] + j.gc * cos) / j.k;
            let velocity = velocity[i] + (j.d * jerk[i] - j.gc * sin * velocity[i]) / j.k;
            (position, velocity)
        };
        let (m1, m2) = (motor(j1, 0), motor(j2, 1));
        Ok(FlexibleJointEstimate {
            link_position: angles,
            link_velocity: velocity,
            link_acceleration: acceleration,
            link_jerk: jerk,
            motor_position: SVector::from([m1.0, m2.0]),
            motor_velocity: SVector::from([m1.1, m2.1]),
            link_disturbance: SVector::zeros(),
            motor_disturbance: SVector::zeros(),
        })
    }

    fn hold(&mut self, _input: &SVector<f64, 2>) {}
}

impl FiveBarStateSource {
    /// The filter's counters, if the source is a filter.
    pub fn diagnostics(&self) -> Option<Diagnostics> {
        match self {
            Self::True(_) => None,
            Self::ExtendedKalman(s) => Some(s.diagnostics()),
            Self::Unscented(s) => Some(s.diagnostics()),
            Self::DisturbedExtendedKalman(s) => Some(s.diagnostics()),
            Self::DisturbedUnscented(s) => Some(s.diagnostics()),
            Self::Differences(_) => None,
        }
    }
}

impl StateSource<8, 6, 2> for FiveBarStateSource {
    type Estimate = FlexibleJointEstimate<2>;

    fn estimate(
        &mut self,
        time: f64,
        measurement: &SVector<f64, 6>,
        truth: Option<&SVector<f64, 8>>,
    ) -> Result<FlexibleJointEstimate<2>, Error> {
        match self {
            Self::True(s) => StateSource::<8, 6, 2>::estimate(s, time, measurement, truth),
            Self::ExtendedKalman(s) => StateSource::<8, 6, 2>::estimate(s, time, measurement, truth),
            Self::Unscented(s) => StateSource::<8, 6, 2>::estimate(s, time, measurement, truth),
            Self::DisturbedExtendedKalman(s) => StateSource::<8, 6, 2>::estimate(s, time, measurement, truth),
            Self::DisturbedUnscented(s) => StateSource::<8, 6, 2>::estimate(s, time, measurement, truth),
            Self::Differences(s) => s.estimate(time, measurement, truth),
        }
    }

    fn hold(&mut self, input: &SVector<f64, 2>) {
        match self {
            Self::True(s) => StateSource::<8, 6, 2>::hold(s, input),
            Self::ExtendedKalman(s) => StateSource::<8, 6, 2>::hold(s, input),
            Self::Unscented(s) => StateSource::<8, 6, 2>::hold(s, input),
            Self::DisturbedExtendedKalman(s) => StateSource::<8, 6, 2>::hold(s, input),
            Self::DisturbedUnscented(s) => StateSource::<8, 6, 2>::hold(s, input),
            Self::Differences(s) => s.hold(input),
        }
    }
}

/// Which controller closes the five-bar loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum FiveBarControllerKind {
    /// `feedback-linearization`.
    FeedbackLinearization,
    /// `feedback-linearization-integral`: with integral action on the link error.
    FeedbackLinearizationIntegral,
    /// `feedback-linearization-disturbance`: its filters estimate a torque disturbance on every
    /// link and motor, and the law cancels it.
    FeedbackLinearizationDisturbance,
    /// `feedforward-pd`.
    FeedforwardPd,
    /// `rigid-pd`.
    RigidPd,
    /// `motor-pd`: a PD on the motor about the link reference, without a model term (the
    /// controller of identification experiments).
    MotorPd,
}

impl FiveBarControllerKind {
    /// Every controller, in the order of the names.
    pub const ALL: [FiveBarControllerKind; 6] = [
        Self::FeedbackLinearization,
        Self::FeedbackLinearizationIntegral,
        Self::FeedbackLinearizationDisturbance,
        Self::FeedforwardPd,
        Self::RigidPd,
        Self::MotorPd,
    ];

    /// The controller's name.
    pub fn name(self) -> &'static str {
        match self {
            Self::FeedbackLinearization => "feedback-linearization",
            Self::FeedbackLinearizationIntegral => "feedback-linearization-integral",
            Self::FeedbackLinearizationDisturbance => "feedback-linearization-disturbance",
            Self::FeedforwardPd => "feedforward-pd",
            Self::RigidPd => "rigid-pd",
            Self::MotorPd => "motor-pd",
        }
    }

    /// The controller called `name`.
    ///
    /// # Errors
    /// [`ControlError::Input`] naming the known controllers.
    pub fn by_name(name: &str) -> Result<Self, Error> {
        Self::ALL.into_iter().find(|k| k.name() == name).ok_or_else(|| {
            let known = Self::ALL.map(Self::name).join(", ");
            ControlError::Input(format!("unknown controller '{name}'; choose one of: {known}")).into()
        })
    }
}

/// A built five-bar controller.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FiveBarController {
    /// Feedback linearisation.
    FeedbackLinearization(FeedbackLinearization),
    /// A motor PD: the feed-forward PD, the rigid PD or the motor PD.
    MotorPd(MotorPd),
}

impl FeedbackController<6, 2> for FiveBarController {
    type Reference = SmoothReference<2>;
    type Estimate = FlexibleJointEstimate<2>;
    type Report = ();

    fn control(
        &mut self,
        reference: &SmoothReference<2>,
        measurement: &SVector<f64, 6>,
        estimate: &FlexibleJointEstimate<2>,
        period: f64,
    ) -> Result<(SVector<f64, 2>, ()), Error> {
        match self {
            Self::FeedbackLinearization(c) => c.control(reference, measurement, estimate, period),
            Self::MotorPd(c) => c.control(reference, measurement, estimate, period),
        }
    }
}

/// The filtered differences' default order and cut-off: the best of a grid search (orders 1 to
/// 6, cut-offs 2 to 40 Hz) of feedback linearisation's link RMSE, measured on the truth, over
/// the default sine with the default sensors: the baseline's best chance, used on every
/// trajectory (`crates/fastarm-core/tests/suite/fivebar_control.rs` repeats the search).
pub const DIFFERENCE_ORDER: usize = 3;
/// See [`DIFFERENCE_ORDER`] (Hz).
pub const DIFFERENCE_CUTOFF: f64 = 20.0;

/// Levant's bound L (rad/s⁴) by rule: about twice the largest link snap |q⁽⁴⁾| the loop goes
/// through, which is in the transient from rest onto the default sine (7·10³ to 8·10³ rad/s⁴,
/// measured with feedback linearisation on the true state); the sine's own `A ω⁴` is 49.
pub const LEVANT_BOUND: f64 = 2.0e4;

/// ε of the high-gain observer (s), by the same grid search as the filtered differences (the
/// best link RMSE of feedback linearisation on the default sine, measured on the truth; the
/// test repeats it), to give this baseline its best chance.
pub const HIGH_GAIN_EPSILON: f64 = 0.007;

/// How the five-bar loop is sampled, sensed, estimated and integrated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FiveBarLoopSettings {
    /// Controller and estimator period (s).
    pub sample_period: f64,
    /// Largest RK4 substep of the plant (s), ≤ the sample period.
    pub plant_step: f64,
    /// Each torque component is clipped to `±torque_limit` (N m).
    pub torque_limit: f64,
    /// The sensors.
    pub sensing: FiveBarSensing,
    /// Seed of the sensors' noise.
    pub seed: u64,
    /// λ of feedback linearisation (rad/s): four poles at −λ.
    pub bandwidth: f64,
    /// How fast the disturbance filters let a torque disturbance drift (N m/√s): the random
    /// walk's standard deviation after 1 s.
    pub disturbance_drift: f64,
    /// Order of the filtered differences' Butterworth filter (1 to 8).
    pub difference_order: usize,
    /// Its cut-off (Hz).
    pub difference_cutoff: f64,
    /// The bound L on the link angles' fourth derivative that Levant's differentiator assumes
    /// (rad/s⁴).
    pub levant_bound: f64,
    /// ε of the high-gain observer (s): its four poles at −1/ε.
    pub high_gain_epsilon: f64,
}

impl Default for FiveBarLoopSettings {
    /// 1 kHz, RK4 at 0.1 ms, 100 N m limit, the default sensors, seed 1, λ = 15 rad/s.
    fn default() -> Self {
        Self {
            sample_period: 1e-3,
            plant_step: 1e-4,
            torque_limit: 100.0,
            sensing: FiveBarSensing::default(),
            seed: 1,
            bandwidth: 15.0,
            disturbance_drift: 10.0,
            difference_order: DIFFERENCE_ORDER,
            difference_cutoff: DIFFERENCE_CUTOFF,
            levant_bound: LEVANT_BOUND,
            high_gain_epsilon: HIGH_GAIN_EPSILON,
        }
    }
}

impl FiveBarLoopSettings {
    /// Checks the settings, naming the first that is invalid.
    ///
    /// # Errors
    /// [`ControlError::Input`] naming the setting.
    pub fn validate(&self) -> Result<(), Error> {
        require_positive("five-bar loop sample period", self.sample_period)?;
        require_positive("five-bar loop plant step", self.plant_step)?;
        require_positive("five-bar loop torque limit", self.torque_limit)?;
        require_positive("feedback linearisation bandwidth", self.bandwidth)?;
        require_positive("disturbance drift", self.disturbance_drift)?;
        if self.plant_step > self.sample_period {
            return Err(ControlError::Input(format!(
                "five-bar loop plant step = {} s: must be <= the sample period {} s",
                self.plant_step, self.sample_period
            ))
            .into());
        }
        self.sensing.validate()
    }
}

/// The motor PD gains of the three PD controllers, by rule: a second-order motor loop of inertia
/// `J + d` (the rigid view: rotor and link together) at the feedback linearisation's bandwidth
/// λ, damping 1.
pub fn motor_pd_gains(nominal: &FiveBar, bandwidth: f64) -> MotorPdGains {
    let inertia = nominal.joints.map(|j| j.j + j.d);
    MotorPdGains::second_order(inertia, bandwidth, 1.0)
}

/// Q of the loop's filters, by rule: a white torque disturbance of standard deviation
/// `torque_std` (N m) on each link and each motor, its acceleration `τ/d` and `τ/J` integrated
/// over one period `T` as white-noise acceleration: per joint and side,
/// `q_c [[T³/3, T²/2], [T²/2, T]]` with `q_c = (σ_τ / I)² T` on (angle, velocity).
pub fn process_noise(nominal: &FiveBar, torque_std: f64, period: f64) -> SMatrix<f64, 8, 8> {
    let mut q = SMatrix::<f64, 8, 8>::zeros();
    let t = period;
    for (i, joint) in nominal.joints.iter().enumerate() {
        for (angle, inertia) in [(i, joint.d), (2 + i, joint.j)] {
            let density = (torque_std / inertia).powi(2) * t;
            let velocity = angle + 4;
            q[(angle, angle)] = density * t * t / 3.0;
            q[(angle, velocity)] = density * t / 2.0;
            q[(velocity, angle)] = density * t / 2.0;
            q[(velocity, velocity)] = density;
        }
    }
    q
}

/// The consistent state at rest at link angles `q`: motor angles at their static deflection.
pub fn rest_state(robot: &FiveBar, q: &SVector<f64, 2>) -> SVector<f64, 8> {
    let [j1, j2] = &robot.joints;
    let motor = |j: &crate::models::fivebar::Joint, q: f64| q + j.gc * q.cos() / j.k;
    SVector::from([q[0], q[1], motor(j1, q[0]), motor(j2, q[1]), 0.0, 0.0, 0.0, 0.0])
}

/// The station of the five-bar loop: the chosen source and controller on the `nominal` robot
/// (what the controller and the estimator believe), started at rest at `start`.
///
/// # Errors
/// Invalid settings.
pub fn fivebar_controller(
    controller: FiveBarControllerKind,
    source: FiveBarStateSourceKind,
    nominal: &FiveBar,
    settings: &FiveBarLoopSettings,
    start: &SVector<f64, 2>,
) -> Result<SampledController<FiveBarStateSource, FiveBarController, 2>, Error> {
    settings.validate()?;
    let linearization = |integral: bool, compensate_disturbance: bool| -> Result<FiveBarController, Error> {
        let config = FeedbackLinearizationConfig { bandwidth: settings.bandwidth, integral, compensate_disturbance };
        Ok(FiveBarController::FeedbackLinearization(FeedbackLinearization::new(config, *nominal)?))
    };
    let motor_pd = |reference: MotorReference| -> Result<FiveBarController, Error> {
        let gains = motor_pd_gains(nominal, settings.bandwidth);
        Ok(FiveBarController::MotorPd(MotorPd::new(gains, *nominal, reference)?))
    };
    let disturbed = controller == FiveBarControllerKind::FeedbackLinearizationDisturbance;
    let law = match controller {
        FiveBarControllerKind::FeedbackLinearization => linearization(false, false)?,
        FiveBarControllerKind::FeedbackLinearizationIntegral => linearization(true, false)?,
        FiveBarControllerKind::FeedbackLinearizationDisturbance => linearization(false, true)?,
        FiveBarControllerKind::FeedforwardPd => motor_pd(MotorReference::InverseDynamics)?,
        FiveBarControllerKind::RigidPd => motor_pd(MotorReference::Rigid)?,
        FiveBarControllerKind::MotorPd => motor_pd(MotorReference::Link)?,
    };
    let source = fivebar_state_source(source, disturbed, nominal, settings, start)?;
    SampledController::new(source, law, SVector::repeat(settings.torque_limit), settings.sample_period)
}

/// The state source `kind` on the `nominal` robot, started at rest at `start`; with
/// `disturbed`, a filter source estimates the torque disturbances too ([`FiveBarDisturbed`]).
///
/// # Errors
/// Invalid filter or differentiator settings.
pub fn fivebar_state_source(
    kind: FiveBarStateSourceKind,
    disturbed: bool,
    nominal: &FiveBar,
    settings: &FiveBarLoopSettings,
    start: &SVector<f64, 2>,
) -> Result<FiveBarStateSource, Error> {
    settings.validate()?;
    let scaling = UnscentedScaling::PAPER;
    Ok(match (kind, disturbed) {
        (FiveBarStateSourceKind::True, _) => FiveBarStateSource::True(TrueState(FlexibleJointTruth(*nominal))),
        (FiveBarStateSourceKind::ExtendedKalman, false) => {
            let filter = ExtendedKalmanFilter::new(filter_settings(nominal, settings, start))?;
            FiveBarStateSource::ExtendedKalman(source_of(FiveBarEncoders(*nominal), filter, from_outputs))
        }
        (FiveBarStateSourceKind::Unscented, false) => {
            let filter = UnscentedKalmanFilter::new(filter_settings(nominal, settings, start), scaling)?;
            FiveBarStateSource::Unscented(source_of(FiveBarEncoders(*nominal), filter, from_outputs))
        }
        (FiveBarStateSourceKind::ExtendedKalman, true) => {
            let filter = ExtendedKalmanFilter::new(disturbed_filter_settings(nominal, settings, start))?;
            let model = FiveBarDisturbed(*nominal);
            FiveBarStateSource::DisturbedExtendedKalman(source_of(model, filter, from_disturbed_outputs))
        }
        (FiveBarStateSourceKind::FilteredDifferences, _) => {
            let filter =
                Butterworth::new(settings.difference_order, settings.difference_cutoff, settings.sample_period)?;
            let differences = FilteredDifferences::at_rest(filter, settings.sample_period, start);
            let differentiator = Differentiator::FilteredDifferences(differences);
            FiveBarStateSource::Differences(DifferencesSource { differentiator, nominal: *nominal })
        }
        (FiveBarStateSourceKind::Levant, _) => {
            let levant = LevantDifferentiator::at_rest(settings.levant_bound, settings.sample_period, start)?;
            let differentiator = Differentiator::Levant(levant);
            FiveBarStateSource::Differences(DifferencesSource { differentiator, nominal: *nominal })
        }
        (FiveBarStateSourceKind::HighGainObserver, _) => {
            let observer = HighGainDifferentiator::at_rest(settings.high_gain_epsilon, settings.sample_period, start)?;
            let differentiator = Differentiator::HighGain(observer);
            FiveBarStateSource::Differences(DifferencesSource { differentiator, nominal: *nominal })
        }
        (FiveBarStateSourceKind::Unscented, true) => {
            let filter = UnscentedKalmanFilter::new(disturbed_filter_settings(nominal, settings, start), scaling)?;
            let model = FiveBarDisturbed(*nominal);
            FiveBarStateSource::DisturbedUnscented(source_of(model, filter, from_disturbed_outputs))
        }
    })
}

fn source_of<F, M, const NX: usize, const NY: usize>(
    model: M,
    filter: F,
    read: fn(&SVector<f64, NY>) -> FlexibleJointEstimate<2>,
) -> Source<F, M, NX, NY>
where
    F: crate::estimate::Filter<NX, 2, 6> + Clone,
    M: crate::model::Model<NX, 2, 6> + crate::model::Outputs<NX, 2, NY> + Clone,
{
    EstimatorSource::new(Estimator::new(model, filter, Initialisation::FirstMeasurement), read)
}

/// The filters' settings, by rule: x̂₀ at rest at `start` (the measured angles replace it at
/// the first row), P₀ with 0.01 rad and 0.1 rad/s standard deviations, Q of [`process_noise`]
/// with a 0.1 N m torque disturbance, R of the sensors, jitter repair.
fn filter_settings(nominal: &FiveBar, settings: &FiveBarLoopSettings, start: &SVector<f64, 2>) -> FilterSettings<8, 6> {
    let p0 = SVector::from([1e-4, 1e-4, 1e-4, 1e-4, 1e-2, 1e-2, 1e-2, 1e-2]);
    FilterSettings::new(
        rest_state(nominal, start),
        SMatrix::from_diagonal(&p0),
        process_noise(nominal, 0.1, settings.sample_period),
        SMatrix::from_diagonal(&settings.sensing.measurement_noise()),
    )
    .with_repair(RepairPolicy::default())
}

/// The settings of the disturbance filters: those of [`filter_settings`] for the physical
/// states; each disturbance starts at 0 with a 1 N m standard deviation and drifts as a random
/// walk of `settings.disturbance_drift` (N m/√s): `Q = drift² T` per step.
fn disturbed_filter_settings(
    nominal: &FiveBar,
    settings: &FiveBarLoopSettings,
    start: &SVector<f64, 2>,
) -> FilterSettings<12, 6> {
    let physical = filter_settings(nominal, settings, start);
    let mut x0 = SVector::<f64, 12>::zeros();
    x0.fixed_rows_mut::<8>(0).copy_from(&physical.initial_state);
    let mut p0 = SMatrix::<f64, 12, 12>::identity();
    p0.fixed_view_mut::<8, 8>(0, 0).copy_from(&physical.initial_covariance);
    let mut q = SMatrix::<f64, 12, 12>::identity() * (settings.disturbance_drift.powi(2) * settings.sample_period);
    q.fixed_view_mut::<8, 8>(0, 0).copy_from(&physical.process_noise);
    FilterSettings::new(x0, p0, q, physical.measurement_noise).with_repair(physical.repair)
}

/// The five-bar's actuators: the held torque plus, optionally, seeded white noise drawn per
/// sample and held over it (a torque error the controller does not see).
#[derive(Debug, Clone)]
pub struct NoisyActuator {
    noise: Option<GaussianNoise<2>>,
}

impl NoisyActuator {
    /// Noise of standard deviation `std` (N m, ≥ 0; 0 for none) on each motor, from `seed`.
    ///
    /// # Errors
    /// [`ControlError::Input`] for a negative or non-finite standard deviation.
    pub fn new(std: f64, seed: u64) -> Result<Self, Error> {
        if !(std.is_finite() && std >= 0.0) {
            return Err(ControlError::Input(format!("torque noise = {std} N m: must be a finite number >= 0")).into());
        }
        let noise =
            if std > 0.0 { Some(GaussianNoise::new(&(SMatrix::identity() * (std * std)), seed)?) } else { None };
        Ok(Self { noise })
    }
}

impl Actuator<2> for NoisyActuator {
    fn apply(&mut self, torque: &SVector<f64, 2>) -> SVector<f64, 2> {
        match self.noise.as_mut() {
            Some(noise) => torque + noise.sample(),
            None => *torque,
        }
    }
}

/// The simulated five-bar loop.
pub type FiveBarLoop = ClosedLoop<
    IntegratedPlant<FiveBarConsistent, 4>,
    NoisyActuator,
    FiveBarSensors,
    FiveBarStateSource,
    FiveBarController,
    FiveBarTrajectory,
    8,
    2,
>;

/// The loop on `plant` (the true robot) with the station of [`fivebar_controller`] on `nominal`,
/// the plant at rest at the reference's initial posture, the actuators adding white noise of
/// `torque_noise` N m (0 for none; its seed is the sensors' seed + 1).
///
/// # Errors
/// Invalid settings, or a reference that cannot be evaluated at 0.
pub fn fivebar_loop(
    plant: &FiveBar,
    nominal: &FiveBar,
    controller: FiveBarControllerKind,
    source: FiveBarStateSourceKind,
    trajectory: FiveBarTrajectory,
    settings: &FiveBarLoopSettings,
    torque_noise: f64,
) -> Result<FiveBarLoop, Error> {
    let start = *trajectory.reference(0.0)?.position();
    let station = fivebar_controller(controller, source, nominal, settings, &start)?;
    let parts = LoopParts {
        plant: IntegratedPlant {
            model: FiveBarConsistent(*plant),
            integrator: ReferenceIntegrator::new(settings.plant_step)?,
        },
        actuator: NoisyActuator::new(torque_noise, settings.seed.wrapping_add(1))?,
        sensors: settings.sensing.sensors(settings.seed)?,
        reference: trajectory,
    };
    Ok(ClosedLoop::new(parts, station, rest_state(plant, &start), 0))
}

/// One sample of the five-bar loop.
pub type FiveBarSample = LoopSample<SmoothReference<2>, FlexibleJointEstimate<2>, (), 8, 6, 2>;

/// What the controller and the estimator believe when their stiffness, link inertia and motor
/// inertia are off the plant's by up to `±error` (relative): each factor drawn uniformly from
/// `[1 − error, 1 + error]` from `seed` (ChaCha8), `error` in `[0, 1)`.
///
/// # Errors
/// [`ControlError::Input`] for an error outside `[0, 1)`.
pub fn perturbed(plant: &FiveBar, error: f64, seed: u64) -> Result<FiveBar, Error> {
    use rand::{RngExt, SeedableRng};
    if !(error.is_finite() && (0.0..1.0).contains(&error)) {
        return Err(ControlError::Input(format!("parameter error = {error}: must be in [0, 1)")).into());
    }
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut factor = || rng.random_range(1.0 - error..=1.0 + error);
    let (k, d, j) = ([factor(), factor()], [factor(), factor()], [factor(), factor()]);
    plant.scaled(k, d, j)
}

/// Link errors are evaluated after this time (s): the transient from rest has decayed.
pub const SETTLE_TIME: f64 = 2.0;
/// A run whose link error exceeds this (rad) has lost the reference: it counts as unstable.
/// 0.5 rad is the largest sine amplitude of the benchmarks: an error beyond it is no tracking.
pub const LOST_ERROR: f64 = 0.5;

/// How a five-bar run went.
#[derive(Debug, Clone, PartialEq)]
pub struct FiveBarMetrics {
    /// RMS of the link error over both joints for `t > 2 s` (rad); `None` for an unstable run.
    pub link_rmse: Option<f64>,
    /// Largest |link error| for `t > 2 s` (rad), over the samples run.
    pub link_max_error: f64,
    /// RMS of the applied torque τˢ over both joints and the whole run (N m).
    pub torque_rms: f64,
    /// Samples at which a torque component was clipped.
    pub saturations: usize,
    /// Whether the run completed, stayed finite, and its link error stayed below [`LOST_ERROR`].
    pub stable: bool,
    /// Why a run is unstable (the error, or the error bound crossed).
    pub failure: Option<String>,
    /// Median wall time of the station's step (state source and controller), µs.
    pub us_per_step: f64,
}

/// The samples of a five-bar run, each a row-major table, and its metrics.
#[derive(Debug, Clone, PartialEq)]
pub struct FiveBarRun {
    /// t_k (s).
    pub time: Vec<f64>,
    /// q_d, `rows × 2`.
    pub reference: Vec<f64>,
    /// The plant's 8 states, `rows × 8`.
    pub state: Vec<f64>,
    /// The true link acceleration and jerk, `rows × 4` (`ddq_l1, ddq_l2, dddq_l1, dddq_l2`).
    pub true_derivatives: Vec<f64>,
    /// The sensors' readings, `rows × 6` (NaN for an absent sensor).
    pub measurement: Vec<f64>,
    /// The estimate the controller used, `rows × 12` in the order of the five-bar's quantities
    /// (`q_l, q_m, dq_l, dq_m, ddq_l, dddq_l`).
    pub estimate: Vec<f64>,
    /// τ before saturation, `rows × 2`.
    pub commanded: Vec<f64>,
    /// τˢ held over the sample, `rows × 2`.
    pub torque: Vec<f64>,
    /// The metrics.
    pub metrics: FiveBarMetrics,
    /// The filter's counters at the end, for a filter source.
    pub diagnostics: Option<Diagnostics>,
}

impl FiveBarRun {
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.time.len()
    }

    /// Whether no sample was run.
    pub fn is_empty(&self) -> bool {
        self.time.is_empty()
    }

    fn push(&mut self, sample: &FiveBarSample, robot: &FiveBar) {
        let x = &sample.state;
        let e = &sample.control.estimate;
        let d = robot.link_derivatives(&(*x).into(), &sample.control.torque);
        self.time.push(sample.time);
        self.reference.extend_from_slice(sample.reference.position().as_slice());
        self.state.extend_from_slice(x.as_slice());
        self.true_derivatives.extend_from_slice(&d[..4]);
        self.measurement.extend_from_slice(sample.measurement.as_slice());
        for v in
            [e.link_position, e.motor_position, e.link_velocity, e.motor_velocity, e.link_acceleration, e.link_jerk]
        {
            self.estimate.extend_from_slice(v.as_slice());
        }
        self.commanded.extend_from_slice(sample.control.commanded.as_slice());
        self.torque.extend_from_slice(sample.control.torque.as_slice());
    }
}

/// Runs `closed_loop` (on `plant`, for its true derivatives) for `duration` s. A loop that
/// fails (diverges, leaves its domain) or loses the reference ends the run there with
/// `stable = false`; it is not an error.
///
/// # Errors
/// [`ControlError::Input`] for a duration that is not a positive number, or more samples than a
/// run may hold.
pub fn run_fivebar_loop(mut closed_loop: FiveBarLoop, plant: &FiveBar, duration: f64) -> Result<FiveBarRun, Error> {
    require_positive("five-bar run duration (s)", duration)?;
    let period = closed_loop.station().period();
    let count = crate::sim::check_sample_count("the five-bar run", (duration / period).round() + 1.0)?;
    let mut run = FiveBarRun {
        time: Vec::with_capacity(count),
        reference: Vec::with_capacity(2 * count),
        state: Vec::with_capacity(8 * count),
        true_derivatives: Vec::with_capacity(4 * count),
        measurement: Vec::with_capacity(6 * count),
        estimate: Vec::with_capacity(12 * count),
        commanded: Vec::with_capacity(2 * count),
        torque: Vec::with_capacity(2 * count),
        metrics: FiveBarMetrics {
            link_rmse: None,
            link_max_error: 0.0,
            torque_rms: 0.0,
            saturations: 0,
            stable: true,
            failure: None,
            us_per_step: 0.0,
        },
        diagnostics: None,
    };
    let (mut squared, mut evaluated, mut torque_squared) = (0.0, 0_usize, 0.0);
    let mut step_times = Vec::with_capacity(count);
    for _ in 0..count {
        let sample = match closed_loop.step::<6>() {
            Ok(sample) => sample,
            Err(error) => {
                run.metrics.stable = false;
                run.metrics.failure = Some(error.to_string());
                break;
            }
        };
        run.push(&sample, plant);
        step_times.push(sample.control_seconds);
        torque_squared += sample.control.torque.norm_squared();
        run.metrics.saturations += usize::from(sample.control.saturated);
        let error = sample.reference.position() - SVector::from([sample.state[0], sample.state[1]]);
        let largest = error.abs().max();
        if error.iter().any(|v| !v.is_finite()) || largest >= LOST_ERROR {
            run.metrics.stable = false;
            run.metrics.failure = Some(format!(
                "link error {largest:.3} rad at t = {:.3} s: the loop lost the reference (bound {LOST_ERROR} rad)",
                sample.time
            ));
            break;
        }
        if sample.time > SETTLE_TIME {
            squared += error.norm_squared();
            evaluated += 2;
            run.metrics.link_max_error = run.metrics.link_max_error.max(largest);
        }
    }
    let rows = run.len().max(1) as f64;
    run.metrics.torque_rms = (torque_squared / (2.0 * rows)).sqrt();
    if run.metrics.stable && evaluated > 0 {
        run.metrics.link_rmse = Some((squared / evaluated as f64).sqrt());
    }
    step_times.sort_by(f64::total_cmp);
    run.metrics.us_per_step = step_times.get(step_times.len() / 2).map_or(0.0, |s| s * 1e6);
    run.diagnostics = closed_loop.station().source().diagnostics();
    Ok(run)
}

/// One five-bar experiment: what the command line, Python and the studies run.
#[derive(Debug, Clone, PartialEq)]
pub struct FiveBarExperiment {
    /// The controller.
    pub controller: FiveBarControllerKind,
    /// Its state source.
    pub source: FiveBarStateSourceKind,
    /// The reference.
    pub trajectory: FiveBarTrajectory,
    /// Sampling, sensors, limits, gains.
    pub settings: FiveBarLoopSettings,
    /// Length of the run (s).
    pub duration: f64,
    /// White torque noise on the plant's input, as a fraction (≥ 0) of the RMS torque the
    /// reference needs (its exact feed-forward on the plant, over the run).
    pub torque_noise: f64,
    /// The controller's and the estimator's K, d and J off the plant's by up to ± this
    /// (relative, in `[0, 1)`), drawn from `parameter_seed`.
    pub parameter_error: f64,
    /// Seed of the parameter-error draw.
    pub parameter_seed: u64,
}

impl FiveBarExperiment {
    /// Runs the experiment on the true robot `plant`.
    ///
    /// # Errors
    /// Invalid settings; an unstable loop is not an error ([`run_fivebar_loop`]).
    pub fn run(&self, plant: &FiveBar) -> Result<FiveBarRun, Error> {
        let nominal = if self.parameter_error > 0.0 {
            perturbed(plant, self.parameter_error, self.parameter_seed)?
        } else {
            *plant
        };
        if !(self.torque_noise.is_finite() && self.torque_noise >= 0.0) {
            return Err(ControlError::Input(format!(
                "torque noise = {}: must be a fraction >= 0 of the RMS torque",
                self.torque_noise
            ))
            .into());
        }
        let noise = self.torque_noise
            * reference_torque_rms(plant, &self.trajectory, self.duration, self.settings.sample_period)?;
        let closed_loop = fivebar_loop(
            plant,
            &nominal,
            self.controller,
            self.source,
            self.trajectory.clone(),
            &self.settings,
            noise,
        )?;
        run_fivebar_loop(closed_loop, plant, self.duration)
    }
}

/// The RMS over both joints of the torque that makes `robot` follow `trajectory` exactly,
/// sampled every `period` over `duration` (N m).
///
/// # Errors
/// A duration or period that is not a positive number; the trajectory's errors.
pub fn reference_torque_rms(
    robot: &FiveBar,
    trajectory: &FiveBarTrajectory,
    duration: f64,
    period: f64,
) -> Result<f64, Error> {
    require_positive("five-bar run duration (s)", duration)?;
    require_positive("five-bar loop sample period", period)?;
    let count = crate::sim::check_sample_count("the five-bar run", (duration / period).round() + 1.0)?;
    let mut sum = 0.0;
    for k in 0..count {
        sum += reference_torque(robot, &trajectory.reference(k as f64 * period)?).norm_squared();
    }
    Ok((sum / (2 * count) as f64).sqrt())
}
