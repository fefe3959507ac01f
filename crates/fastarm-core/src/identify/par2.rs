//! PAR2's identifiable parameters from encoder angles and torques `[docs/identification.md,
//! PAR2]`.
//!
//! # Equations
//! The plant `[docs/par2.md, plant]` is linear in five combinations of its parameters,
//! `p = (I, m_p, A, f_v, f_d)`:
//!
//! `τ_i = I q̈_i + m_p [Jᵀ (J q̈ + J̇ q̇ + (0, g))]_i + A cos q_i + f_v q̇_i + f_d tanh(q̇_i / v_s)`
//!
//! - `I = r² J_rotor + M1 L²/3 + L² M2/2`, the joint inertia (rotor and arm);
//! - `m_p = M_p + M2`, the mass the platform point carries (platform and forearm halves);
//! - `A = (g/2)(M1 + M2) L`, the arms' gravity moment;
//! - `f_v`, `f_d`, the viscous and the dry friction.
//!
//! The geometry (d, L, l), the gear ratio r, g and the dry friction's smoothing velocity v_s are
//! known. Both joints share the parameters; their equations are two blocks (weighted apart by
//! WLS). The torque is held over each sample, so each equation is the average over
//! `[t_k, t_{k+1}]`: `q̇ = (q_{k+1} − q_k)/T`, `q̈` the difference of the central-difference
//! velocities at the interval's ends over T, and the nonlinear terms at the interval's middle.
//! Equations within `2 / f_c` of a velocity reversal are left out (see [`equations`]).
//! The angles and torques pass through the zero-phase filter of [`crate::identify::spectrum`]'s
//! rule, as for the five-bar.
//!
//! Of the five named masses and inertias, three combinations are identifiable: M1, M2, M_p and
//! J_rotor are four unknowns. [`Par2Identification::parameters`] maps back with M2 as given.

use nalgebra::{DMatrix, DVector, SVector};

use crate::error::{Error, EstimationError, ParameterError};
use crate::identify::least_squares::{EquationBlock, LinearFit, Method, identify};
use crate::identify::prediction::TorquePrediction;
use crate::identify::sampling::Sampling;
use crate::models::par2::{Par2Parameters, Par2Plant};
use crate::parameters::ParameterSet;

/// The identified combinations, in this order (module documentation).
pub const PARAMETERS: [&str; 5] = ["I", "m_p", "A", "f_v", "f_d"];
/// The filter's order (the model has second derivatives).
const FILTER_ORDER: usize = 4;

/// A PAR2 log: uniformly sampled times, the joint angles from the encoders and the torques held
/// from each sample to the next, per joint.
#[derive(Debug, Clone, Copy)]
pub struct Par2Log<'a> {
    /// Sample times (s).
    pub time: &'a [f64],
    /// Joint angles q1, q2 (rad).
    pub angles: [&'a [f64]; 2],
    /// Joint torques τ1, τ2 (N m).
    pub torque: [&'a [f64]; 2],
}

/// The identification of PAR2's combinations.
#[derive(Debug, Clone, PartialEq)]
pub struct Par2Identification {
    /// `(I, m_p, A, f_v, f_d)` as the fit's values, with their covariance, the condition number
    /// and the residuals per joint.
    pub fit: LinearFit,
    /// The filter's cut-off (Hz).
    pub cutoff: f64,
    /// Its order.
    pub filter_order: usize,
    /// Samples per kept equation.
    pub decimation: usize,
    /// The log's period (s).
    pub period: f64,
    /// The method.
    pub method: Method,
}

/// The plant's combinations `(I, m_p, A, f_v, f_d)`, the truth of an identification.
pub fn true_combinations(plant: &Par2Plant) -> [f64; 5] {
    let c = plant.constants();
    [c.joint_inertia, c.carried_mass, c.arm_gravity, c.viscous_friction, c.dry_friction]
}

impl Par2Identification {
    /// The named parameters that give the identified combinations, with everything that is not
    /// identified (the geometry, r, g, v_s, the limits, and M2, which only the sums hold) taken
    /// from `known`: `M1 = 2A/(gL) − M2`, `M_p = m_p − M2`,
    /// `J_rotor = (I − M1 L²/3 − L² M2/2) / r²`, f_v and f_d as identified.
    ///
    /// # Errors
    /// [`ParameterError::Parameter`] when the combinations need a negative mass or inertia for
    /// the given M2 (naming it).
    pub fn parameters(&self, known: &Par2Parameters) -> Result<Par2Parameters, Error> {
        let [inertia, carried, moment, viscous, dry] = std::array::from_fn(|j| self.fit.values[j]);
        let (l, m2, r, g) = (known.arm_length, known.forearm_mass, known.gear_ratio, known.gravity);
        let m1 = 2.0 * moment / (g * l) - m2;
        let p = Par2Parameters {
            arm_mass: m1,
            platform_mass: carried - m2,
            rotor_inertia: (inertia - m1 * l * l / 3.0 - l * l * m2 / 2.0) / (r * r),
            viscous_friction: viscous,
            dry_friction: dry,
            ..*known
        };
        p.validate().map_err(|e| {
            Error::from(ParameterError::Parameter(format!(
                "the identified combinations with M2 = {m2} kg give {}; give another M2 (--set M2=...)",
                e.message()
            )))
        })?;
        Ok(p)
    }
}

/// Identifies `(I, m_p, A, f_v, f_d)` from `log` of a robot with the geometry and known
/// constants of `plant`, by `method`, the filter's cut-off `cutoff` (None: the rule's).
///
/// # Errors
/// The log errors of [`crate::identify::fivebar::identify_fivebar`]; a sample outside the
/// workspace or within the singularity margin (naming it); the errors of [`identify`].
pub fn identify_par2(
    log: &Par2Log<'_>,
    plant: &Par2Plant,
    method: Method,
    cutoff: Option<f64>,
) -> Result<Par2Identification, Error> {
    if method == Method::OutputError {
        return Err(EstimationError::Input(
            "PAR2: output-error identification is offered for the five-bar only; use ls, wls or iv".into(),
        )
        .into());
    }
    let sampling = sampling(log, cutoff)?;
    let Equations { blocks, .. } = equations(log, plant, &sampling)?;
    let fit = identify(&blocks, &PARAMETERS, method, sampling.instrument_lag)?;
    Ok(Par2Identification {
        fit,
        cutoff: sampling.cutoff,
        filter_order: FILTER_ORDER,
        decimation: sampling.decimation,
        period: sampling.period,
        method,
    })
}

/// The torques the combinations `values` (`(I, m_p, A, f_v, f_d)`) predict on `log` of a robot
/// with the geometry and known constants of `plant`, through the filter of cut-off `cutoff`
/// (`None`: the data's rule), at every kept sample; NaN where the identification leaves the
/// equation out (near a velocity reversal).
///
/// # Errors
/// As [`identify_par2`]'s log and workspace errors.
pub fn predict_torque(
    log: &Par2Log<'_>,
    plant: &Par2Plant,
    values: &[f64; 5],
    cutoff: Option<f64>,
) -> Result<TorquePrediction, Error> {
    let sampling = sampling(log, cutoff)?;
    let equations = equations(log, plant, &sampling)?;
    let p = DVector::from_row_slice(values);
    let series = |i: usize, column: &DVector<f64>| {
        let mut s = vec![f64::NAN; sampling.kept.len()];
        for (row, &position) in equations.positions[i].iter().enumerate() {
            s[position] = column[row];
        }
        s
    };
    let blocks = &equations.blocks;
    let time = sampling.kept.iter().map(|&k| 0.5 * (log.time[k] + log.time[k + 1])).collect();
    let measured = [0, 1].map(|i| series(i, &blocks[i].observation));
    let predicted = [0, 1].map(|i| series(i, &(&blocks[i].regressor * &p)));
    Ok(TorquePrediction::new(time, measured, predicted))
}

/// The log's checks, filter and kept samples (the rule's cut-off unless `cutoff` is given).
fn sampling(log: &Par2Log<'_>, cutoff: Option<f64>) -> Result<Sampling, Error> {
    let angles = [("q1", log.angles[0]), ("q2", log.angles[1])];
    let signals = [angles[0], angles[1], ("tau1", log.torque[0]), ("tau2", log.torque[1])];
    Sampling::new(log.time, &signals, &angles, cutoff, 2, FILTER_ORDER)
}

/// Both joints' equations and, per row, the position of its sample among the kept ones.
struct Equations {
    blocks: [EquationBlock; 2],
    positions: [Vec<usize>; 2],
}

/// Both joints' equations at the kept samples (module documentation), but those within
/// `2 / f_c` of a reversal of the joint's velocity: there the filter smooths the dry friction's
/// jump in the torque, while `tanh(q̇ / v_s)` of the filtered velocity stays a sharp step, and
/// the two no longer agree.
fn equations(log: &Par2Log<'_>, plant: &Par2Plant, sampling: &Sampling) -> Result<Equations, Error> {
    let q = log.angles.map(|a| sampling.filter.zero_phase(a));
    let tau = log.torque.map(|t| sampling.filter.zero_phase(t));
    let t = sampling.period;
    let n = log.time.len();
    let central = |k: usize| SVector::from([0, 1].map(|i| (q[i][k + 1] - q[i][k - 1]) / (2.0 * t)));
    let reach = (2.0 / (sampling.cutoff * t)).ceil() as usize;
    let near_reversal = |i: usize, k: usize| {
        let (from, to) = (k.saturating_sub(reach).max(1), (k + reach + 1).min(n - 1));
        (from..to).any(|j| (q[i][j] - q[i][j - 1]) * (q[i][j + 1] - q[i][j]) <= 0.0)
    };
    let constants = plant.constants();
    let mut rows: [Vec<[f64; 5]>; 2] = Default::default();
    let mut torques: [Vec<f64>; 2] = Default::default();
    let mut positions: [Vec<usize>; 2] = Default::default();
    for (position, &k) in sampling.kept.iter().enumerate() {
        let middle = SVector::from([0, 1].map(|i| 0.5 * (q[i][k] + q[i][k + 1])));
        let velocity = SVector::from([0, 1].map(|i| (q[i][k + 1] - q[i][k]) / t));
        let acceleration = (central(k + 1) - central(k)) / t;
        let kinematics = plant
            .geometry()
            .kinematics(&middle, &velocity)
            .map_err(|e| e.in_context(&format!("identification, sample {k} (t = {} s)", log.time[k])))?;
        let platform = kinematics.jacobian.transpose()
            * (kinematics.jacobian * acceleration
                + kinematics.bias_acceleration
                + SVector::from([0.0, constants.gravity]));
        for i in 0..2 {
            if near_reversal(i, k) {
                continue;
            }
            rows[i].push([
                acceleration[i],
                platform[i],
                middle[i].cos(),
                velocity[i],
                (velocity[i] / constants.friction_smoothing_velocity).tanh(),
            ]);
            torques[i].push(tau[i][k]);
            positions[i].push(position);
        }
    }
    let block = |name: &'static str, i: usize| EquationBlock {
        name,
        regressor: DMatrix::from_fn(rows[i].len(), 5, |r, j| rows[i][r][j]),
        observation: DVector::from_vec(torques[i].clone()),
    };
    Ok(Equations { blocks: [block("joint 1", 0), block("joint 2", 1)], positions })
}
