//! The estimator registry: every filter and every model formulation fastarm can estimate with,
//! by name, and the one place that builds any filter on any of them. The CLI, the Python
//! package, the C ABI and the Monte Carlo take their names and their filters from here.
//!
//! Stable Rust cannot compute `2 NX + 1` in a type, so each model's sigma-point counts are
//! spelled out once, in [`EstimationModel::build`] and the type aliases below.
//!
//! Adding a filter: its file, one [`FilterKind`] entry (name, description, the arm in
//! [`build_for`]), and its tests. Adding a model: its file in `models/`, one
//! [`EstimationModel`] variant with its sizes.

use nalgebra::{SMatrix, SVector};

use crate::error::{Error, EstimationError};
use crate::estimate::ekf::Iteration;
use crate::estimate::engine::{Estimator, Initialisation, OnlineEstimator};
use crate::estimate::run::Log;
use crate::estimate::stuck::StuckDetection;
use crate::estimate::tuning::{self, NoiseStructure, Tuned, TuningOptions};
use crate::estimate::{
    AdditiveSquareRootUnscentedKalmanFilter, AdditiveUnscentedKalmanFilter, ExtendedKalmanFilter, Filter,
    FilterSettings, InnovationGate, RepairPolicy, SquareRootUnscentedKalmanFilter, UnscentedKalmanFilter,
    UnscentedScaling,
};
use crate::model::{Model, Outputs};
use crate::models::arm::{AnyArm, arm_dispatch};
use crate::models::fivebar::{FiveBar, FiveBarConsistent, FiveBarEncoders, FiveBarPaper};
use crate::scenarios::arm::ArmDefaults;
use crate::scenarios::fivebar_paper;

/// Which filter: the names are those of the command line, Python and the C ABI.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum FilterKind {
    /// `ekf`: the extended Kalman filter `[E (3.3)-(3.4)]`.
    ExtendedKalman,
    /// `ukf`: the paper's augmented unscented Kalman filter `[E (4.5)-(4.9)]`.
    Unscented,
    /// `ukf-additive`: the additive-noise unscented Kalman filter.
    AdditiveUnscented,
    /// `iekf`: the iterated extended Kalman filter ([`crate::estimate::ekf::Iteration::DEFAULT`]).
    IteratedExtendedKalman,
    /// `sr-ukf`: the augmented unscented Kalman filter in square-root form
    /// ([`crate::estimate::ukf_square_root`]).
    SquareRootUnscented,
    /// `sr-ukf-additive`: the additive-noise unscented Kalman filter in square-root form.
    AdditiveSquareRootUnscented,
}

impl FilterKind {
    /// Every filter, in the order the names are listed.
    pub const ALL: [FilterKind; 6] = [
        FilterKind::ExtendedKalman,
        FilterKind::Unscented,
        FilterKind::AdditiveUnscented,
        FilterKind::IteratedExtendedKalman,
        FilterKind::SquareRootUnscented,
        FilterKind::AdditiveSquareRootUnscented,
    ];

    /// The filter's name.
    pub fn name(self) -> &'static str {
        match self {
            FilterKind::ExtendedKalman => "ekf",
            FilterKind::Unscented => "ukf",
            FilterKind::AdditiveUnscented => "ukf-additive",
            FilterKind::IteratedExtendedKalman => "iekf",
            FilterKind::SquareRootUnscented => "sr-ukf",
            FilterKind::AdditiveSquareRootUnscented => "sr-ukf-additive",
        }
    }

    /// One line on what the filter is.
    pub fn description(self) -> &'static str {
        match self {
            FilterKind::ExtendedKalman => {
                "extended Kalman filter (3.3)-(3.4): exact Jacobian of the RK4 map by automatic differentiation, \
                 Joseph-form update"
            }
            FilterKind::Unscented => {
                "the paper's augmented unscented Kalman filter (4.5)-(4.9): state, process and measurement noise \
                 in one sigma set, L = 2n + m"
            }
            FilterKind::AdditiveUnscented => {
                "additive-noise unscented Kalman filter: L = n, Q added after propagation, sigma points redrawn \
                 before the update"
            }
            FilterKind::IteratedExtendedKalman => {
                "iterated extended Kalman filter: the EKF whose update relinearises the measurement at its own \
                 estimate (Gauss-Newton, up to 10 times); the EKF for a linear measurement"
            }
            FilterKind::SquareRootUnscented => {
                "the augmented UKF in square-root form (Van der Merwe & Wan 2001): propagates the Cholesky factor \
                 of P by QR, sigma points without a factorisation, positive semi-definite by construction"
            }
            FilterKind::AdditiveSquareRootUnscented => {
                "the additive-noise UKF in square-root form (Van der Merwe & Wan 2001): propagates the Cholesky \
                 factor of P by QR, sigma points without a factorisation, positive semi-definite by construction"
            }
        }
    }

    /// The filter called `name`.
    ///
    /// # Errors
    /// [`EstimationError::Input`] naming the known filters.
    pub fn by_name(name: &str) -> Result<Self, Error> {
        Self::ALL.into_iter().find(|kind| kind.name() == name).ok_or_else(|| {
            EstimationError::Input(format!("unknown filter '{name}'; choose one of: {}", names(&Self::ALL))).into()
        })
    }
}

fn names(kinds: &[FilterKind]) -> String {
    kinds.iter().map(|k| k.name()).collect::<Vec<_>>().join(", ")
}

/// EKF on the paper's 12-state five-bar model.
pub type PaperExtendedKalmanFilter = ExtendedKalmanFilter<12, 4>;
/// The paper's augmented UKF on its 12-state model: `L = 12 + 12 + 4 = 28`, `S = 57` `[E (4.9)]`.
pub type PaperUnscentedKalmanFilter = UnscentedKalmanFilter<12, 4, 28, 57>;
/// Additive UKF on the paper's 12-state model: `S = 2·12 + 1 = 25`.
pub type PaperAdditiveUnscentedKalmanFilter = AdditiveUnscentedKalmanFilter<12, 4, 25>;
/// The augmented square-root UKF on the paper's 12-state model: `L = 28`, `S = 57`.
pub type PaperSquareRootUnscentedKalmanFilter = SquareRootUnscentedKalmanFilter<12, 4, 28, 57>;
/// The additive square-root UKF on the paper's 12-state model: `S = 25`.
pub type PaperAdditiveSquareRootUnscentedKalmanFilter = AdditiveSquareRootUnscentedKalmanFilter<12, 4, 25>;
/// EKF on the consistent 8-state five-bar model.
pub type ConsistentExtendedKalmanFilter = ExtendedKalmanFilter<8, 4>;
/// Augmented UKF on the consistent 8-state model: `L = 8 + 8 + 4 = 20`, `S = 41`.
pub type ConsistentUnscentedKalmanFilter = UnscentedKalmanFilter<8, 4, 20, 41>;
/// Additive UKF on the consistent 8-state model: `S = 17`.
pub type ConsistentAdditiveUnscentedKalmanFilter = AdditiveUnscentedKalmanFilter<8, 4, 17>;
/// The augmented square-root UKF on the consistent 8-state model: `L = 20`, `S = 41`.
pub type ConsistentSquareRootUnscentedKalmanFilter = SquareRootUnscentedKalmanFilter<8, 4, 20, 41>;
/// The additive square-root UKF on the consistent 8-state model: `S = 17`.
pub type ConsistentAdditiveSquareRootUnscentedKalmanFilter = AdditiveSquareRootUnscentedKalmanFilter<8, 4, 17>;

/// A model the filters run on: a robot in one formulation.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum EstimationModel {
    /// The five-bar's 12-state model as printed in the paper (`fivebar`, `paper`).
    FiveBarPaper(FiveBarPaper),
    /// The five-bar's 8 physical states, acceleration and jerk as outputs (`fivebar`,
    /// `consistent`).
    FiveBarConsistent(FiveBarConsistent),
    /// The consistent model measured by link and motor encoders and link velocity sensors
    /// (`fivebar`, `encoders`).
    FiveBarEncoders(FiveBarEncoders),
    /// An arm from its URDF, rigid or elastic, of 1 to 7 joints (`arm`, [`crate::models::arm::ArmKind`]).
    Arm(AnyArm),
}

/// A formulation's entry in the registry (an arm's sizes are its joint count times
/// [`crate::models::arm::ArmKind::states_per_joint`] and
/// [`crate::models::arm::ArmKind::measurements_per_joint`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Formulation {
    /// The robot it models, e.g. `fivebar`.
    pub robot: &'static str,
    /// Its name, e.g. `consistent`.
    pub name: &'static str,
    /// Size of the filter's state.
    pub states: usize,
    /// Size of a measurement row.
    pub measurements: usize,
    /// One line on what it is.
    pub description: &'static str,
}

/// Every formulation, by robot and name.
pub const FORMULATIONS: [Formulation; 3] = [
    Formulation {
        robot: "fivebar",
        name: "paper",
        states: 12,
        measurements: 4,
        description: "the paper's 12-state model (2.5): link acceleration and jerk as integrator states",
    },
    Formulation {
        robot: "fivebar",
        name: "consistent",
        states: 8,
        measurements: 4,
        description: "the 8 physical states; link acceleration and jerk computed from the state",
    },
    Formulation {
        robot: "fivebar",
        name: "encoders",
        states: 8,
        measurements: 6,
        description: "the consistent model measured by link and motor encoders and link velocities \
                      (q_l1, q_l2, q_m1, q_m2, dq_l1, dq_l2)",
    },
];

impl EstimationModel {
    /// The five-bar `robot` in the formulation called `name`.
    ///
    /// # Errors
    /// [`EstimationError::Input`] naming the known formulations.
    pub fn fivebar(name: &str, robot: FiveBar) -> Result<Self, Error> {
        match name {
            "paper" => Ok(Self::FiveBarPaper(FiveBarPaper(robot))),
            "consistent" => Ok(Self::FiveBarConsistent(FiveBarConsistent(robot))),
            "encoders" => Ok(Self::FiveBarEncoders(FiveBarEncoders(robot))),
            other => Err(EstimationError::Input(format!(
                "unknown formulation '{other}'; choose 'paper', 'consistent' or 'encoders'"
            ))
            .into()),
        }
    }

    /// The registry entry of this formulation.
    pub fn formulation(&self) -> Formulation {
        match self {
            Self::FiveBarPaper(_) => FORMULATIONS[0],
            Self::FiveBarConsistent(_) => FORMULATIONS[1],
            Self::FiveBarEncoders(_) => FORMULATIONS[2],
            Self::Arm(arm) => {
                let (kind, joints) = (arm.kind(), arm.joint_count());
                Formulation {
                    robot: "arm",
                    name: kind.name(),
                    states: kind.states_per_joint() * joints,
                    measurements: kind.measurements_per_joint() * joints,
                    description: kind.description(),
                }
            }
        }
    }

    /// `f(x, u)` of this model.
    ///
    /// # Errors
    /// [`EstimationError::Input`] for a state or input of the wrong length.
    pub fn dynamics(&self, state: &[f64], input: &[f64]) -> Result<Vec<f64>, Error> {
        fn of<M: Model<NX, NU, NZ>, const NX: usize, const NU: usize, const NZ: usize>(
            model: &M,
            state: &[f64],
            input: &[f64],
        ) -> Result<Vec<f64>, Error> {
            let x = SVector::<f64, NX>::from_column_slice(exactly("state x", state, NX)?);
            let u = SVector::<f64, NU>::from_column_slice(exactly("input u", input, NU)?);
            Ok(model.dynamics(&x, &u).as_slice().to_vec())
        }
        match self {
            Self::FiveBarPaper(model) => of(model, state, input),
            Self::FiveBarConsistent(model) => of(model, state, input),
            Self::FiveBarEncoders(model) => of(model, state, input),
            Self::Arm(arm) => {
                arm_dispatch!(arm, model, [N, NX, NZ, NY, S, L, SA] => of::<_, NX, N, NZ>(&**model, state, input))
            }
        }
    }

    /// Learns Q and R from `log` for the filter `spec` asks for, in `structure`, starting from
    /// `spec`'s Q and R ([`crate::estimate::tuning`]); `spec`'s other settings stay.
    ///
    /// # Errors
    /// As [`EstimationModel::build`] and [`tuning::tune_model`].
    pub fn tune(
        &self,
        spec: &EstimatorSpec<'_>,
        structure: NoiseStructure,
        log: &Log<'_>,
        options: &TuningOptions,
    ) -> Result<Tuned, Error> {
        let build = |q: &[f64], r: &[f64]| {
            self.build(&EstimatorSpec { process_noise: Some(q), measurement_noise: Some(r), ..*spec })
        };
        let base = self.build(spec)?;
        match self {
            Self::FiveBarPaper(model) => tuning::tune_model(model, base, &build, structure, log, options),
            Self::FiveBarConsistent(model) => tuning::tune_model(model, base, &build, structure, log, options),
            Self::FiveBarEncoders(model) => tuning::tune_model(model, base, &build, structure, log, options),
            Self::Arm(arm) => arm_dispatch!(arm, model, [N, NX, NZ, NY, S, L, SA] => {
                tuning::tune_model::<_, NX, N, NZ>(&**model, base, &build, structure, log, options)
            }),
        }
    }

    /// Builds the filter `spec` asks for on this model, in the engine.
    ///
    /// # Errors
    /// The settings' validation errors ([`FilterSettings`], [`UnscentedScaling`]), naming the
    /// quantity, and wrong array lengths.
    pub fn build(&self, spec: &EstimatorSpec<'_>) -> Result<Box<dyn OnlineEstimator>, Error> {
        match self {
            Self::FiveBarPaper(model) => {
                build_for::<_, 12, 2, 4, 12, 25, 28, 57>(*model, fivebar_paper::paper_settings(), spec)
            }
            Self::FiveBarConsistent(model) => {
                build_for::<_, 8, 2, 4, 12, 17, 20, 41>(*model, fivebar_paper::consistent_settings(), spec)
            }
            Self::FiveBarEncoders(model) => {
                build_for::<_, 8, 2, 6, 12, 17, 22, 45>(*model, fivebar_paper::encoder_settings(), spec)
            }
            Self::Arm(arm) => arm_dispatch!(arm, model, [N, NX, NZ, NY, S, L, SA] => {
                let defaults = model.default_settings();
                build_for::<_, NX, N, NZ, NY, S, L, SA>((**model).clone(), defaults, spec)
            }),
        }
    }
}

/// What to build: the filter and every setting, each `None` for the formulation's default
/// (the paper's). Matrices are row-major.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EstimatorSpec<'a> {
    /// The filter.
    pub filter: FilterKind,
    /// x̂₀ (n values).
    pub initial_state: Option<&'a [f64]>,
    /// P₀ (n × n).
    pub initial_covariance: Option<&'a [f64]>,
    /// Q (n × n).
    pub process_noise: Option<&'a [f64]>,
    /// R (m × m).
    pub measurement_noise: Option<&'a [f64]>,
    /// The period (s) Q is the noise of (the formulation's: the paper's 14 ms step).
    pub process_noise_period: Option<f64>,
    /// α, β, κ of the unscented filters.
    pub scaling: UnscentedScaling,
    /// What to do when a covariance cannot be factorised.
    pub repair: RepairPolicy,
    /// The innovation gate, if any.
    pub innovation_gate: Option<InnovationGate>,
    /// Where x̂₀ comes from.
    pub initialisation: Initialisation,
    /// Stuck-sensor detection ([`crate::estimate::stuck`]; `None`: none).
    pub stuck_detection: Option<StuckDetection>,
}

impl Default for EstimatorSpec<'_> {
    /// The paper's augmented UKF with its settings: α = 0.001, β = 2, κ = 0, jitter repair, no
    /// gate, x̂₀ as given; stuck sensors detected ([`StuckDetection::DEFAULT`]).
    fn default() -> Self {
        Self {
            filter: FilterKind::Unscented,
            initial_state: None,
            initial_covariance: None,
            process_noise: None,
            measurement_noise: None,
            process_noise_period: None,
            scaling: UnscentedScaling::PAPER,
            repair: RepairPolicy::default(),
            innovation_gate: None,
            initialisation: Initialisation::AsGiven,
            stuck_detection: Some(StuckDetection::DEFAULT),
        }
    }
}

impl EstimatorSpec<'_> {
    /// `base` with the arrays this spec gives, its repair policy and its gate.
    ///
    /// # Errors
    /// [`EstimationError::Input`] for an array of the wrong length.
    pub fn settings<const NX: usize, const NZ: usize>(
        &self,
        base: FilterSettings<NX, NZ>,
    ) -> Result<FilterSettings<NX, NZ>, Error> {
        let mut settings = base;
        if let Some(values) = self.initial_state {
            settings.initial_state = SVector::from_column_slice(exactly("initial state x0", values, NX)?);
        }
        if let Some(values) = self.initial_covariance {
            settings.initial_covariance = row_major("initial covariance P0", values)?;
        }
        if let Some(values) = self.process_noise {
            settings.process_noise = row_major("process noise covariance Q", values)?;
        }
        if let Some(values) = self.measurement_noise {
            settings.measurement_noise = row_major("measurement noise covariance R", values)?;
        }
        if let Some(period) = self.process_noise_period {
            settings.process_noise_period = Some(period);
        }
        Ok(settings.with_repair(self.repair).with_innovation_gate(self.innovation_gate))
    }
}

fn exactly<'a>(name: &str, values: &'a [f64], expected: usize) -> Result<&'a [f64], Error> {
    if values.len() == expected {
        Ok(values)
    } else {
        Err(EstimationError::Input(format!("{name} has {} values, expected {expected}", values.len())).into())
    }
}

fn row_major<const N: usize>(name: &str, values: &[f64]) -> Result<SMatrix<f64, N, N>, Error> {
    Ok(SMatrix::from_row_slice(exactly(name, values, N * N)?))
}

/// Builds `spec`'s filter on `model` of `NX` states (`NU` inputs, `NZ` measurements, `NY`
/// outputs), the additive UKFs (plain and square-root) with `S` sigma points, the augmented ones
/// with dimension `L` and `SA` sigma points; `defaults` are the model's settings.
///
/// # Errors
/// As [`EstimationModel::build`].
#[allow(clippy::type_complexity)]
pub fn build_for<
    M,
    const NX: usize,
    const NU: usize,
    const NZ: usize,
    const NY: usize,
    const S: usize,
    const L: usize,
    const SA: usize,
>(
    model: M,
    defaults: FilterSettings<NX, NZ>,
    spec: &EstimatorSpec<'_>,
) -> Result<Box<dyn OnlineEstimator>, Error>
where
    M: Model<NX, NU, NZ> + Outputs<NX, NU, NY> + Clone + Send + Sync + 'static,
{
    let settings = spec.settings(defaults)?;
    if let Some(detection) = spec.stuck_detection {
        detection.validate()?;
    }
    Ok(match spec.filter {
        FilterKind::ExtendedKalman => engine::<_, _, NX, NU, NZ, NY>(model, ExtendedKalmanFilter::new(settings)?, spec),
        FilterKind::IteratedExtendedKalman => {
            engine::<_, _, NX, NU, NZ, NY>(model, ExtendedKalmanFilter::iterated(settings, Iteration::DEFAULT)?, spec)
        }
        FilterKind::Unscented => engine::<_, _, NX, NU, NZ, NY>(
            model,
            UnscentedKalmanFilter::<NX, NZ, L, SA>::new(settings, spec.scaling)?,
            spec,
        ),
        FilterKind::AdditiveUnscented => engine::<_, _, NX, NU, NZ, NY>(
            model,
            AdditiveUnscentedKalmanFilter::<NX, NZ, S>::new(settings, spec.scaling)?,
            spec,
        ),
        FilterKind::SquareRootUnscented => engine::<_, _, NX, NU, NZ, NY>(
            model,
            SquareRootUnscentedKalmanFilter::<NX, NZ, L, SA>::new(settings, spec.scaling)?,
            spec,
        ),
        FilterKind::AdditiveSquareRootUnscented => engine::<_, _, NX, NU, NZ, NY>(
            model,
            AdditiveSquareRootUnscentedKalmanFilter::<NX, NZ, S>::new(settings, spec.scaling)?,
            spec,
        ),
    })
}

fn engine<F, M, const NX: usize, const NU: usize, const NZ: usize, const NY: usize>(
    model: M,
    filter: F,
    spec: &EstimatorSpec<'_>,
) -> Box<dyn OnlineEstimator>
where
    F: Filter<NX, NU, NZ> + Clone + Send + Sync + 'static,
    M: Model<NX, NU, NZ> + Outputs<NX, NU, NY> + Clone + Send + Sync + 'static,
{
    Box::new(
        Estimator::<F, M, NX, NU, NZ, NY>::new(model, filter, spec.initialisation)
            .with_stuck_detection(spec.stuck_detection),
    )
}
