//! The five-bar's joint parameters from a log `[docs/identification.md]`: per decoupled joint
//! the link inertia d, the gravity moment c, the stiffness K, the motor inertia J and its
//! friction B, from the link and motor encoders and the torque (the two-encoder form).
//!
//! # Equations
//! The joint model `[E (2.5)]` is linear in `p = (d, c, K, J, B)`:
//! - link: `d q̈ + c g cos q − K (θ − q) = 0`,
//! - motor: `K (θ − q) + J θ̈ + B θ̇ = u`,
//!
//! q the link angle, θ the motor angle, u the torque (the inverse dynamic identification model,
//! IDIM, of Gautier & Khalil). The angles pass through the zero-phase Butterworth filter of
//! [`spectrum::derivative_cutoff`]'s cut-off, and so does the torque: one linear filter on both
//! sides of an equation that is linear in the signals keeps it, and the nonlinear `cos q` is
//! smooth within the band.
//!
//! The torque of a log is held from its sample to the next (zero-order hold), so the motor
//! equation holds exactly as its average over `[t_k, t_{k+1}]`:
//! `K (θ − q)‾ + J (θ̇_{k+1} − θ̇_k)/T + B (θ_{k+1} − θ_k)/T = u_k`. With central-difference
//! velocities this reads `θ̈ ≈ (θ_{k+2} − θ_{k+1} − θ_k + θ_{k−1}) / (2T²)`, `θ̇ ≈ (θ_{k+1} − θ_k)/T`
//! and `(θ − q)‾ ≈` the mean of samples k and k + 1: the regressor at the half sample. (At the
//! sample, the friction column would lag the torque by T/2, a bias that B, the smallest term,
//! cannot absorb.) The link equation holds at every sample, `q̈_k ≈ (q_{k+1} − 2q_k + q_{k−1})/T²`.
//!
//! The filtered equations are kept every `r = ⌊1 / (2 f_c T)⌋` samples (Gautier's parallel
//! decimation): the filter leaves nothing above f_c, so the kept equations' errors are nearly
//! independent, as the intervals of [`least_squares`] assume. The first and last `3 / f_c`
//! seconds, where the filter starts, are dropped. The instruments of IV are the equations
//! `3 / f_c` s earlier, beyond the reach of the filter's impulse response.

use nalgebra::{DMatrix, DVector};

use crate::error::{DataError, Error};
use crate::identify::least_squares::{EquationBlock, LinearFit, Method, identify};
use crate::identify::prediction::TorquePrediction;
use crate::identify::sampling::Sampling;
use crate::identify::{fivebar_link_only, fivebar_output_error};

/// The identified parameters of one joint, in this order.
pub const PARAMETERS: [&str; 5] = ["d", "c", "K", "J", "B"];

/// A log of the five-bar: uniformly sampled times, and per joint the link angle, the motor angle
/// (if the motors have encoders) and the torque held from each sample to the next.
#[derive(Debug, Clone, Copy)]
pub struct FiveBarLog<'a> {
    /// Sample times (s), uniformly spaced.
    pub time: &'a [f64],
    /// Link angles q per joint (rad).
    pub link: [&'a [f64]; 2],
    /// Motor angles θ per joint (rad), if measured.
    pub motor: Option<[&'a [f64]; 2]>,
    /// Torques u per joint (N m).
    pub torque: [&'a [f64]; 2],
}

/// A log's signals as owned columns: `(time, [link1, link2], [motor1, motor2] if measured,
/// [torque1, torque2])`.
pub type LogColumns = (Vec<f64>, [Vec<f64>; 2], Option<[Vec<f64>; 2]>, [Vec<f64>; 2]);

impl<'a> FiveBarLog<'a> {
    /// The log over owned columns.
    pub fn of(columns: &'a LogColumns) -> Self {
        let (time, link, motor, torque) = columns;
        Self {
            time,
            link: [&link[0], &link[1]],
            motor: motor.as_ref().map(|m| [m[0].as_slice(), m[1].as_slice()]),
            torque: [&torque[0], &torque[1]],
        }
    }
}

/// How to identify.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IdentificationSettings {
    /// The sensors used.
    pub sensors: SensorSet,
    /// The linear method.
    pub method: Method,
    /// The derivative filter's cut-off (Hz); `None` for the data's rule.
    pub cutoff: Option<f64>,
    /// Gravitational acceleration (m/s²), known: c is identified, g c is the torque.
    pub gravity: f64,
}

/// Which sensors an identification uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SensorSet {
    /// Link and motor encoders and the torques.
    TwoEncoder,
    /// Link encoders and the torques (the paper's sensors).
    LinkOnly,
}

impl SensorSet {
    /// Both, in documentation order.
    pub const ALL: [SensorSet; 2] = [Self::TwoEncoder, Self::LinkOnly];

    /// `two-encoder` or `link-only`.
    pub fn name(&self) -> &'static str {
        match self {
            Self::TwoEncoder => "two-encoder",
            Self::LinkOnly => "link-only",
        }
    }

    /// The highest derivative of an angle the form's equations hold: q̈ and θ̈, or q⁽⁴⁾.
    pub fn derivative_order(&self) -> i32 {
        match self {
            Self::TwoEncoder => 2,
            Self::LinkOnly => 4,
        }
    }

    /// The order of the Butterworth filter, applied forward and backward: its `|H|²` falls as
    /// `f^(−2·order)`, which must beat the `f^(2m)` growth of the m-th derivative's noise above
    /// the cut-off: order 4 for the 2nd derivative, 8 for the 4th.
    pub fn filter_order(&self) -> usize {
        match self {
            Self::TwoEncoder => 4,
            Self::LinkOnly => 8,
        }
    }

    /// The sensor set called `name`.
    ///
    /// # Errors
    /// [`DataError::Input`] for another name, listing the known ones.
    pub fn by_name(name: &str) -> Result<Self, Error> {
        Self::ALL.into_iter().find(|s| s.name() == name).ok_or_else(|| {
            DataError::Input(format!("unknown sensor set '{name}'; known: two-encoder, link-only")).into()
        })
    }
}

/// The identification of both joints.
#[derive(Debug, Clone, PartialEq)]
pub struct FiveBarIdentification {
    /// Joint 1 and joint 2: `(d, c, K, J, B)` as the fit's values, with their covariance (in the
    /// link-only form the fit is the last Gauss–Newton linearisation, its values p̂).
    pub joints: [LinearFit; 2],
    /// The derivative filter's cut-off (Hz).
    pub cutoff: f64,
    /// Its order (applied forward and backward).
    pub filter_order: usize,
    /// Samples per kept equation r.
    pub decimation: usize,
    /// The log's sampling period (s).
    pub period: f64,
    /// The method used.
    pub method: Method,
    /// The sensors used.
    pub sensors: SensorSet,
}

/// A five-bar log with its filter and kept samples.
pub(crate) struct Equations<'a> {
    pub(crate) log: &'a FiveBarLog<'a>,
    pub(crate) sampling: Sampling,
}

impl<'a> Equations<'a> {
    /// The filter of `sensors`' form (of cut-off `cutoff`, or the rule's from the angles the
    /// form uses) and the kept samples of `log`, after checking it.
    pub(crate) fn new(log: &'a FiveBarLog<'a>, cutoff: Option<f64>, sensors: SensorSet) -> Result<Self, Error> {
        let links = [("q_l1", log.link[0]), ("q_l2", log.link[1])];
        let mut signals = links.to_vec();
        if let Some([m1, m2]) = log.motor {
            signals.extend([("q_m1", m1), ("q_m2", m2)]);
        }
        let angles = if sensors == SensorSet::TwoEncoder { signals.clone() } else { links.to_vec() };
        signals.extend([("u1", log.torque[0]), ("u2", log.torque[1])]);
        let sampling =
            Sampling::new(log.time, &signals, &angles, cutoff, sensors.derivative_order(), sensors.filter_order())?;
        Ok(Self { log, sampling })
    }

    /// Joint i's link and motor equations.
    ///
    /// # Errors
    /// [`DataError::Input`] for a log without motor angles.
    fn joint(&self, i: usize, gravity: f64) -> Result<[EquationBlock; 2], Error> {
        let motor = self.log.motor.ok_or_else(|| {
            Error::from(DataError::Input(
                "identification: the two-encoder form needs the motor angles q_m1, q_m2; without them, use the \
                 link-only form"
                    .into(),
            ))
        })?;
        let q = self.sampling.filter.zero_phase(self.log.link[i]);
        let theta = self.sampling.filter.zero_phase(motor[i]);
        let u = self.sampling.filter.zero_phase(self.log.torque[i]);
        Ok(joint_equations(&q, &theta, &u, &self.sampling.kept, self.sampling.period, gravity))
    }
}

/// Identifies both joints' `(d, c, K, J, B)` from `log` with the sensors of `settings`: the
/// two-encoder form of the module documentation, or the link-only form of
/// [`crate::identify::fivebar_link_only`].
///
/// # Errors
/// [`DataError::Input`] for series of different lengths, a non-finite value (naming the
/// signal and the row), times that are not uniformly spaced, a log too short for the filter, an
/// angle that does not move, or the two-encoder form without motor angles; the errors of
/// [`identify`] and of the link-only form's recovery.
pub fn identify_fivebar(
    log: &FiveBarLog<'_>,
    settings: &IdentificationSettings,
) -> Result<FiveBarIdentification, Error> {
    if (settings.method, settings.sensors) == (Method::OutputError, SensorSet::LinkOnly) {
        return Err(DataError::Input(
            "output-error identification needs the motor encoders (the two-encoder form): without them a window's \
             motor state comes from filtered derivatives, which bias d, K and J by percents; use wls"
                .into(),
        )
        .into());
    }
    let equations = Equations::new(log, settings.cutoff, settings.sensors)?;
    // Output error starts from the weighted fit.
    let linear = match settings.method {
        Method::OutputError => IdentificationSettings { method: Method::WeightedLeastSquares, ..*settings },
        _ => *settings,
    };
    let joint = |i: usize| -> Result<LinearFit, Error> {
        let fit = match settings.sensors {
            SensorSet::TwoEncoder => equations
                .joint(i, settings.gravity)
                .and_then(|blocks| identify(&blocks, &PARAMETERS, linear.method, equations.sampling.instrument_lag)),
            SensorSet::LinkOnly => fivebar_link_only::joint(&equations, i, &linear),
        };
        let result = match settings.method {
            Method::OutputError => fit.and_then(|f| fivebar_output_error::refine(&equations, i, &f, settings.gravity)),
            _ => fit,
        };
        result.map_err(|e| e.in_context(&format!("joint {}", i + 1)))
    };
    Ok(FiveBarIdentification {
        joints: [joint(0)?, joint(1)?],
        cutoff: equations.sampling.cutoff,
        filter_order: settings.sensors.filter_order(),
        decimation: equations.sampling.decimation,
        period: equations.sampling.period,
        method: settings.method,
        sensors: settings.sensors,
    })
}

/// The torques `values` (`(d, c, K, J, B)` per joint) predict on `log`, through the filter of
/// cut-off `cutoff` (`None`: the data's rule): a model's validation on a log it was not
/// identified from.
///
/// # Errors
/// As [`identify_fivebar`]'s log errors.
pub fn predict_torque(
    log: &FiveBarLog<'_>,
    values: &[[f64; 5]; 2],
    cutoff: Option<f64>,
    gravity: f64,
) -> Result<TorquePrediction, Error> {
    let sensors = if log.motor.is_some() { SensorSet::TwoEncoder } else { SensorSet::LinkOnly };
    let equations = Equations::new(log, cutoff, sensors)?;
    let time = equations.sampling.kept.iter().map(|&k| 0.5 * (log.time[k] + log.time[k + 1])).collect();
    let mut measured: [Vec<f64>; 2] = Default::default();
    let mut predicted: [Vec<f64>; 2] = Default::default();
    for i in 0..2 {
        let p = DVector::from_row_slice(&values[i]);
        let (regressor, observation) = match log.motor {
            Some(_) => {
                let [_, motor] = equations.joint(i, gravity)?;
                (motor.regressor * p, motor.observation)
            }
            None => {
                let block = fivebar_link_only::link_equation(&equations, i);
                let a = fivebar_link_only::combinations(&nalgebra::SVector::from(values[i]), gravity);
                (block.regressor * DVector::from_iterator(7, a.iter().copied()), block.observation)
            }
        };
        predicted[i] = regressor.iter().copied().collect();
        measured[i] = observation.iter().copied().collect();
    }
    Ok(TorquePrediction::new(time, measured, predicted))
}

/// The link and motor equations of one joint at the samples `kept` (module documentation).
fn joint_equations(
    q: &[f64],
    theta: &[f64],
    u: &[f64],
    kept: &[usize],
    period: f64,
    gravity: f64,
) -> [EquationBlock; 2] {
    let m = kept.len();
    let t2 = period * period;
    let mut link = DMatrix::zeros(m, 5);
    let mut motor = DMatrix::zeros(m, 5);
    let mut torque = DVector::zeros(m);
    for (row, &k) in kept.iter().enumerate() {
        link[(row, 0)] = (q[k + 1] - 2.0 * q[k] + q[k - 1]) / t2;
        link[(row, 1)] = gravity * q[k].cos();
        link[(row, 2)] = -(theta[k] - q[k]);
        motor[(row, 2)] = 0.5 * (theta[k] + theta[k + 1] - q[k] - q[k + 1]);
        motor[(row, 3)] = (theta[k + 2] - theta[k + 1] - theta[k] + theta[k - 1]) / (2.0 * t2);
        motor[(row, 4)] = (theta[k + 1] - theta[k]) / period;
        torque[row] = u[k];
    }
    [
        EquationBlock { name: "link", regressor: link, observation: DVector::zeros(m) },
        EquationBlock { name: "motor", regressor: motor, observation: torque },
    ]
}
