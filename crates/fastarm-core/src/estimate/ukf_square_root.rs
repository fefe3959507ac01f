//! The square-root unscented Kalman filter (Van der Merwe & Wan, "The square-root unscented
//! Kalman filter for state and parameter-estimation", ICASSP 2001), in the paper's augmented
//! form (`sr-ukf`, [`SquareRootUnscentedKalmanFilter`], the square-root twin of
//! [`crate::estimate::ukf`]) and in additive form (`sr-ukf-additive`,
//! [`AdditiveSquareRootUnscentedKalmanFilter`], the twin of [`crate::estimate::ukf_additive`]).
//!
//! Both propagate the lower-triangular Cholesky factor `L` of the state covariance,
//! `P = L Lᵀ`, instead of P. Sigma points are drawn from `L` directly, so no step factorises
//! P; every covariance is built as a factor from its square-root columns by orthogonal
//! (Givens) rotations, a QR decomposition of the stacked columns. With the centred sums of
//! [`crate::estimate::sigma_points`],
//!
//! ```text
//! P_y = Σ_{i≥1} W_i d_i d_iᵀ + (β − α²) m mᵀ = A Aᵀ,   A = [√W_1 d_1, …, √W_{2L} d_{2L}, √(β − α²) m]
//! ```
//!
//! is a sum of positive terms whenever β ≥ α² (the paper's α = 0.001, β = 2 included, whose centre
//! weight is ≈ −10⁶): its factor `qr(Aᵀ) = Rᵀ` needs no Cholesky downdate, and is positive
//! semi-definite by construction, not up to rounding. With β < α² the `m` column is a rank-one
//! downdate, the one place a step can fail and fall back to the repair policy.
//!
//! # The measurement update as one triangularisation
//!
//! Van der Merwe & Wan compute the posterior factor by rank-one downdates of the prior factor
//! with the columns of `U = K S_z`, where `S_z S_zᵀ = P_zz`. A downdate subtracts: with an
//! accurate measurement (R tiny against P⁻) it loses the posterior variance to rounding exactly
//! as `P⁻ − K P_zz Kᵀ` does, which is where the plain UKF needs a repair. Here the update
//! triangularises the joint square-root columns of `(z, x)` instead (the array form of
//! square-root filtering; Kailath, Sayed & Hassibi, *Linear Estimation*, 2000):
//!
//! ```text
//! [√W_i dz_i …, √(β − α²) m_z, √R' ]      [S_z  0 ]            S_z S_zᵀ = P_zz (+ R')
//! [√W_i dx_i …, √(β − α²) m_x,  0  ]  Θ = [U    L⁺],  Θ orthogonal:  U = P_xz S_z⁻ᵀ = K S_z,
//!                                                              L⁺ L⁺ᵀ = P⁻ − U Uᵀ = P⁻ − K P_zz Kᵀ
//! ```
//!
//! The lower-right block is the posterior factor, the Cholesky factor of the joint covariance's
//! Schur complement, without any subtraction: the same numbers as the downdates (and the plain
//! UKF) in exact arithmetic, and a factor of a positive semi-definite matrix in floating point.
//! Then `K = U S_z⁻¹` (one triangular solve), `x̂ = x̂⁻ + K ν`, `NIS = ‖S_z⁻¹ ν‖²` and
//! `ln det S = 2 Σ ln (S_z)_ii`. Missing components get zero rows in `dz`, `m_z` and `√R'`, and
//! a unit column `e_i` each, as [`crate::estimate::measurement`] adds the identity to S.
//!
//! [`Estimate::covariance`] still returns P: a copy `L Lᵀ`, symmetrised, kept with `L`. A
//! covariance given by [`Estimate::set_estimate`] is factorised at the next step under the
//! repair policy (counted), as the plain filters do.

use std::sync::Arc;

use nalgebra::{SMatrix, SVector};

use crate::error::{Error, EstimationError};
use crate::estimate::measurement::{GateMemory, MeasurementMask, UpdateReport, correction};
use crate::estimate::repair::{Repair, RepairPolicy, factorise};
use crate::estimate::settings::{FilterSettings, ValidatedSettings};
use crate::estimate::sigma_points::{
    CentredPoints, Moments, SigmaWeights, UnscentedScaling, add_block, column, draw, transform,
};
use crate::estimate::symmetric::{require_finite_and_symmetric, require_finite_vector, symmetrise};
use crate::estimate::unscented::{output_mean_of, output_moments_of, propagate};
use crate::estimate::{Diagnostics, Estimate, Filter, check_finite_result, check_prediction_arguments};
use crate::model::{Model, Outputs};

/// One rotation that moves the entry `e` of a column into the pivot `d` of a lower-triangular
/// factor: circular (Givens) for an update `L Lᵀ + x xᵀ`, hyperbolic for a downdate
/// `L Lᵀ − x xᵀ`.
#[derive(Debug, Clone, Copy)]
enum Rotation {
    /// `l ← c l + s x`, `x ← c x − s l`, with `c = d / r`, `s = e / r`, `r = √(d² + e²)`.
    Circular { c: f64, s: f64 },
    /// `l ← (l − s x) / c`, `x ← c x − s l_new`, with `c = r / d`, `s = e / d`, `r = √(d² − e²)`.
    Hyperbolic { c: f64, s: f64 },
}

/// A downdate that would leave a pivot that is not positive: the downdated matrix is not
/// (numerically) positive definite.
#[derive(Debug, Clone, Copy)]
struct NotPositive;

impl Rotation {
    /// The rotation for pivot `d` and entry `e`, with the new pivot; `None` if `e` is zero
    /// (nothing to rotate).
    fn new(d: f64, e: f64, downdate: bool) -> Result<Option<(Self, f64)>, NotPositive> {
        if e == 0.0 {
            return Ok(None);
        }
        if downdate {
            let squared = (d - e) * (d + e);
            if !(d > 0.0 && squared > 0.0) {
                return Err(NotPositive);
            }
            let r = squared.sqrt();
            Ok(Some((Rotation::Hyperbolic { c: r / d, s: e / d }, r)))
        } else {
            let r = d.hypot(e);
            Ok(Some((Rotation::Circular { c: d / r, s: e / r }, r)))
        }
    }

    /// Applies the rotation to one entry `l` of the pivot's column below it and the column's
    /// entry `x` in the same row.
    fn apply(self, l: &mut f64, x: &mut f64) {
        match self {
            Rotation::Circular { c, s } => {
                let (old_l, old_x) = (*l, *x);
                *l = c * old_l + s * old_x;
                *x = c * old_x - s * old_l;
            }
            Rotation::Hyperbolic { c, s } => {
                *l = (*l - s * *x) / c;
                *x = c * *x - s * *l;
            }
        }
    }
}

/// Rank-one update (`downdate` false) or downdate of the lower-triangular `factor` with
/// `column`: `L' L'ᵀ = L Lᵀ ± x xᵀ` (`column` is used up). Allocation-free, O(N²).
///
/// # Errors
/// [`NotPositive`] if a downdate would make a pivot non-positive; `factor` is then partly
/// changed and must be discarded.
fn rotate_in<const N: usize>(
    factor: &mut SMatrix<f64, N, N>,
    column: &mut SVector<f64, N>,
    downdate: bool,
) -> Result<(), NotPositive> {
    for k in 0..N {
        if let Some((rotation, pivot)) = Rotation::new(factor[(k, k)], column[k], downdate)? {
            factor[(k, k)] = pivot;
            column[k] = 0.0;
            for i in (k + 1)..N {
                rotation.apply(&mut factor[(i, k)], &mut column[i]);
            }
        }
    }
    Ok(())
}

/// The lower-triangular factor of the joint covariance of `(z, x)` with its blocks kept apart
/// (`NZ + NX` cannot be written as a type): `[[S_z, 0], [U, L]]`.
#[derive(Debug, Clone, Copy)]
struct JointFactor<const NZ: usize, const NX: usize> {
    /// `S_z`, the factor of the innovation covariance.
    innovation: SMatrix<f64, NZ, NZ>,
    /// `U = P_xz S_z⁻ᵀ = K S_z`.
    coupling: SMatrix<f64, NX, NZ>,
    /// `L`, the factor of `P_xx − U Uᵀ`: the posterior factor.
    posterior: SMatrix<f64, NX, NX>,
}

impl<const NZ: usize, const NX: usize> JointFactor<NZ, NX> {
    fn zeros() -> Self {
        Self { innovation: SMatrix::zeros(), coupling: SMatrix::zeros(), posterior: SMatrix::zeros() }
    }

    /// Rank-one update (or downdate) with the joint column `(z, x)`.
    fn rotate_in(
        &mut self,
        mut z: SVector<f64, NZ>,
        mut x: SVector<f64, NX>,
        downdate: bool,
    ) -> Result<(), NotPositive> {
        for k in 0..NZ {
            if let Some((rotation, pivot)) = Rotation::new(self.innovation[(k, k)], z[k], downdate)? {
                self.innovation[(k, k)] = pivot;
                z[k] = 0.0;
                for i in (k + 1)..NZ {
                    rotation.apply(&mut self.innovation[(i, k)], &mut z[i]);
                }
                for i in 0..NX {
                    rotation.apply(&mut self.coupling[(i, k)], &mut x[i]);
                }
            }
        }
        rotate_in(&mut self.posterior, &mut x, downdate)
    }
}

/// `(√W, √|β − α²|, β < α²)`: the column scales of the centred sums and whether the `m` column
/// is a downdate.
fn column_scales(weights: &SigmaWeights) -> (f64, f64, bool) {
    (weights.outer.sqrt(), weights.offset.abs().sqrt(), weights.offset < 0.0)
}

/// The factor `L` of `Σ_{i≥1} W_i d_i d_iᵀ + (β − α²) m mᵀ + N Nᵀ` for the centred points
/// `points` and the noise factor `noise` (the additive form's `√(Q Δt / T)`): a QR
/// decomposition of the stacked square-root columns (module docs). The `m` column comes last,
/// so that a downdate (β < α²) subtracts from the fullest matrix; if it fails, the covariance
/// is formed and factorised under `policy`, and the repair returned.
fn predicted_factor<const N: usize, const S: usize>(
    points: &CentredPoints<N, S>,
    noise: Option<&SMatrix<f64, N, N>>,
    weights: &SigmaWeights,
    policy: &RepairPolicy,
) -> Result<(SMatrix<f64, N, N>, Option<Repair>), Error> {
    let (point_scale, offset_scale, downdate) = column_scales(weights);
    let mut factor = SMatrix::<f64, N, N>::zeros();
    for i in 1..S {
        let _ = rotate_in(&mut factor, &mut (column(&points.deviations, i) * point_scale), false);
    }
    if let Some(noise) = noise {
        for j in 0..N {
            let _ = rotate_in(&mut factor, &mut column(noise, j), false);
        }
    }
    if rotate_in(&mut factor, &mut (points.offset * offset_scale), downdate).is_ok() {
        return Ok((factor, None));
    }
    let mut covariance = points.covariance(weights);
    if let Some(noise) = noise {
        covariance = symmetrise(&(covariance + noise * noise.transpose()));
    }
    let factorisation = factorise(&covariance, policy, "predicted covariance P⁻")?;
    Ok((factorisation.lower(), factorisation.repair))
}

/// The factor to draw sigma points from: the filter's own, or (after
/// [`Estimate::set_estimate`]) that of `covariance`, factorised under `policy`, with its repair.
fn factor_of<const N: usize>(
    factor: &Option<SMatrix<f64, N, N>>,
    covariance: &SMatrix<f64, N, N>,
    policy: &RepairPolicy,
) -> Result<(SMatrix<f64, N, N>, Option<Repair>), Error> {
    match factor {
        Some(factor) => Ok((*factor, None)),
        None => {
            let factorisation = factorise(covariance, policy, "state covariance P")?;
            Ok((factorisation.lower(), factorisation.repair))
        }
    }
}

/// `L Lᵀ`, symmetrised: the covariance a factor stands for.
fn covariance_of<const N: usize>(factor: &SMatrix<f64, N, N>) -> SMatrix<f64, N, N> {
    symmetrise(&(factor * factor.transpose()))
}

/// P₀'s factor, if it factorises as given (it is validated positive definite); otherwise the
/// first step factorises it under the repair policy and counts the repair.
fn initial_factor<const N: usize>(covariance: &SMatrix<f64, N, N>) -> Option<SMatrix<f64, N, N>> {
    factorise(covariance, &RepairPolicy::Error, "initial covariance P0").ok().map(|f| f.lower())
}

/// A posterior mean and covariance factor, not yet committed.
type FactorPosterior<const NX: usize> = (SVector<f64, NX>, SMatrix<f64, NX, NX>);

/// The measurement update shared by both forms (module docs): the innovation gate, then the
/// joint triangularisation of the state points `states` (centred; their covariance is the prior
/// `P⁻ = prior_factor prior_factorᵀ`) and the measurement points `measurements` of one sigma set.
/// `additive_noise` is true for the additive form, whose R enters as `√R'` columns; the
/// augmented form's points already carry R.
///
/// If the triangularisation fails (a failed downdate, only possible for β < α², whose `m` column
/// is one; or a singular or non-finite `S_z`) the update falls back to the plain UKF's `P⁻ − K P_zz Kᵀ` and factorises it under the repair
/// policy, counted. Counts into `diagnostics` and `gate_memory`, which the caller commits with
/// the returned posterior; `None` for the posterior when no component is left to update with.
#[allow(clippy::too_many_arguments)]
fn square_root_update<const NX: usize, const NZ: usize, const S: usize>(
    state: &SVector<f64, NX>,
    prior_factor: &SMatrix<f64, NX, NX>,
    states: &CentredPoints<NX, S>,
    measurements: &SMatrix<f64, NZ, S>,
    measurement: &SVector<f64, NZ>,
    mut mask: MeasurementMask<NZ>,
    additive_noise: bool,
    weights: &SigmaWeights,
    settings: &ValidatedSettings<NX, NZ>,
    gate_memory: &mut GateMemory<NZ>,
    diagnostics: &mut Diagnostics,
) -> Result<(Option<FactorPosterior<NX>>, UpdateReport<NZ>), Error> {
    let noise = &settings.settings.measurement_noise;
    let mut measurement_points = CentredPoints::new(measurements, weights);
    // ẑ⁻ = Σ W^m Z_i.
    let mut innovation = measurement - measurement_points.mean();
    let rejected = match &settings.settings.innovation_gate {
        Some(gate) => {
            let noise_variances = if additive_noise { noise.diagonal() } else { SVector::zeros() };
            let variances = measurement_points.covariance(weights).diagonal() + noise_variances;
            diagnostics.record_gate(mask.gate(&innovation, &variances, gate, gate_memory))
        }
        None => 0,
    };
    if mask.rows == 0 {
        diagnostics.skipped_updates += 1;
        return Ok((None, UpdateReport::skipped(rejected)));
    }
    mask.zero_missing(&mut innovation);
    mask.zero_missing_rows(&mut measurement_points.deviations);
    mask.zero_missing(&mut measurement_points.offset);

    // The joint factor [[S_z, 0], [U, L⁺]] of the square-root columns (module docs).
    let (point_scale, offset_scale, downdate) = column_scales(weights);
    let mut joint = JointFactor::<NZ, NX>::zeros();
    let no_state = SVector::<f64, NX>::zeros();
    for i in (0..NZ).filter(|&i| !mask.available[i]) {
        let mut unit = SVector::<f64, NZ>::zeros();
        unit[i] = 1.0;
        let _ = joint.rotate_in(unit, no_state, false);
    }
    if additive_noise {
        for j in 0..NZ {
            let mut noise_column = column(&settings.measurement_noise_factor, j);
            mask.zero_missing(&mut noise_column);
            let _ = joint.rotate_in(noise_column, no_state, false);
        }
    }
    for i in 1..S {
        let z = column(&measurement_points.deviations, i) * point_scale;
        let _ = joint.rotate_in(z, column(&states.deviations, i) * point_scale, false);
    }
    let triangularised =
        joint.rotate_in(measurement_points.offset * offset_scale, states.offset * offset_scale, downdate).is_ok()
            && joint.innovation.diagonal().iter().all(|d| d.is_finite() && *d > 0.0);

    let (gain, posterior_factor, innovation_covariance, normalised_innovation_squared, log_determinant) =
        if triangularised {
            let factor = &joint.innovation;
            // K = U S_z⁻¹, from S_zᵀ Kᵀ = Uᵀ; NIS = ‖S_z⁻¹ ν‖².
            let solved = factor.tr_solve_lower_triangular(&joint.coupling.transpose());
            let whitened = factor.solve_lower_triangular(&innovation);
            let (Some(gain_transpose), Some(whitened)) = (solved, whitened) else {
                return Err(EstimationError::Numerical(
                    "square-root UKF update: the innovation covariance factor is singular".into(),
                )
                .into());
            };
            let log_determinant = 2.0 * factor.diagonal().iter().map(|d| d.ln()).sum::<f64>();
            (
                gain_transpose.transpose(),
                joint.posterior,
                covariance_of(factor),
                whitened.norm_squared(),
                log_determinant,
            )
        } else {
            // The plain UKF's update, with its repairs: the factor of P⁺ comes from P⁺.
            let added = if additive_noise { mask.masked_noise(noise) } else { mask.missing_identity() };
            let innovation_covariance = symmetrise(&(measurement_points.covariance(weights) + added));
            let cross = states.cross_covariance(&measurement_points, weights);
            let plain =
                correction(&cross, &innovation_covariance, &innovation, &mask.available, &settings.settings.repair)?;
            let k = plain.gain;
            let posterior =
                symmetrise(&(covariance_of(prior_factor) - k * plain.innovation_covariance * k.transpose()));
            check_finite_result("square-root UKF update", &(state + k * innovation), &posterior)?;
            let factorisation = factorise(&posterior, &settings.settings.repair, "posterior covariance P")?;
            diagnostics.innovation_covariance.record(plain.repair);
            diagnostics.state_covariance.record(factorisation.repair);
            (
                k,
                factorisation.lower(),
                plain.innovation_covariance,
                plain.normalised_innovation_squared,
                plain.log_determinant,
            )
        };
    let new_state = state + gain * innovation;
    let new_covariance = covariance_of(&posterior_factor);
    check_finite_result("square-root UKF update", &new_state, &new_covariance)?;
    diagnostics.updates += 1;
    let report = UpdateReport {
        innovation: mask.report_vector(&innovation),
        innovation_covariance: mask.report_matrix(&innovation_covariance),
        normalised_innovation_squared,
        log_determinant,
        rows_used: mask.rows,
        rejected,
    };
    Ok((Some((new_state, posterior_factor)), report))
}

/// Augmented square-root unscented Kalman filter of `NX` states and `NZ` measurements,
/// augmented dimension `L = 2 NX + NZ` and `S = 2 L + 1` sigma points: the paper's augmented UKF
/// `[E (4.5)-(4.9)]` ([`crate::estimate::UnscentedKalmanFilter`]) propagating `√P` (module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct SquareRootUnscentedKalmanFilter<const NX: usize, const NZ: usize, const L: usize, const S: usize> {
    settings: Arc<ValidatedSettings<NX, NZ>>,
    scaling: UnscentedScaling,
    weights: SigmaWeights,
    state: SVector<f64, NX>,
    /// `L Lᵀ`, or the covariance [`Estimate::set_estimate`] gave.
    covariance: SMatrix<f64, NX, NX>,
    /// The lower-triangular `L` with `L Lᵀ = P`; `None` until a covariance given by
    /// [`Estimate::set_estimate`] is factorised at the next step.
    factor: Option<SMatrix<f64, NX, NX>>,
    diagnostics: Diagnostics,
    gate_memory: GateMemory<NZ>,
    cross: SMatrix<f64, NX, NX>,
    keep_cross: bool,
    /// The state parts `χ^x_{k|k−1}` of the sigma points a time update propagated, for the
    /// measurement update after it.
    prior: Option<SMatrix<f64, NX, S>>,
}

impl<const NX: usize, const NZ: usize, const L: usize, const S: usize> SquareRootUnscentedKalmanFilter<NX, NZ, L, S> {
    const SIZES_AGREE: () = assert!(
        L == 2 * NX + NZ && S == 2 * L + 1,
        "the augmented square-root UKF has L = 2 NX + NZ and S = 2 L + 1 sigma points"
    );

    /// A filter at `(x̂₀, P₀)` of `settings` with the scaling `scaling`, validated here once;
    /// `x̂₀^a = (x̂₀, 0, 0)`, `√P₀^a = blockdiag(√P₀, √Q, √R)` `[E (4.5)]`.
    ///
    /// # Errors
    /// As [`crate::estimate::UnscentedKalmanFilter::new`].
    pub fn new(settings: FilterSettings<NX, NZ>, scaling: UnscentedScaling) -> Result<Self, Error> {
        let () = Self::SIZES_AGREE;
        let settings = Arc::new(ValidatedSettings::new(&settings)?);
        let weights = scaling.weights(L)?;
        Ok(Self {
            state: settings.settings.initial_state,
            covariance: settings.settings.initial_covariance,
            factor: initial_factor(&settings.settings.initial_covariance),
            settings,
            scaling,
            weights,
            diagnostics: Diagnostics::default(),
            gate_memory: GateMemory::default(),
            cross: SMatrix::zeros(),
            keep_cross: false,
            prior: None,
        })
    }

    /// The scaling α, β, κ.
    pub fn scaling(&self) -> &UnscentedScaling {
        &self.scaling
    }

    /// The weights for the augmented dimension `L`.
    pub fn weights(&self) -> &SigmaWeights {
        &self.weights
    }

    /// The lower-triangular factor `L` of the state covariance, `P = L Lᵀ`, and the repair its
    /// factorisation needed if the covariance was given by [`Estimate::set_estimate`].
    ///
    /// # Errors
    /// As [`crate::estimate::repair::factorise`] for a given covariance.
    pub fn covariance_factor(&self) -> Result<(SMatrix<f64, NX, NX>, Option<Repair>), Error> {
        factor_of(&self.factor, &self.covariance, &self.settings.settings.repair)
    }

    /// The state parts of the augmented sigma points of `(x̂, L)`: `x̂ ± γ L_i` at points `1 + i`,
    /// `1 + L + i`, `x̂` elsewhere (see [`crate::estimate::UnscentedKalmanFilter`]).
    fn state_points(&self, factor: &SMatrix<f64, NX, NX>) -> SMatrix<f64, NX, S> {
        let mut states = SMatrix::from_fn(|i, _| self.state[i]);
        add_block::<NX, S, L>(&mut states, factor, 0, self.weights.spread);
        states
    }
}

impl<const NX: usize, const NU: usize, const NZ: usize, const L: usize, const S: usize> Filter<NX, NU, NZ>
    for SquareRootUnscentedKalmanFilter<NX, NZ, L, S>
{
    fn settings(&self) -> &FilterSettings<NX, NZ> {
        &self.settings.settings
    }

    /// Time update; keeps the propagated sigma points for the measurement update.
    ///
    /// # Equations
    /// ```text
    /// χ^a_{k−1}   = [x̂^a, x̂^a + γ √P^a, x̂^a − γ √P^a],  √P^a = blockdiag(L, √(Q Δt/T), √R)
    /// χ^x_{k|k−1} = F(χ^x_{k−1}, u) + χ^w_{k−1},  d_i = χ^x_i − χ^x_0,  m = Σ_{i≥1} W_i d_i
    /// x̂⁻          = χ^x_0 + m
    /// L⁻          = qr([√W_1 d_1, …, √W_{2L} d_{2L}, √(β − α²) m]ᵀ)ᵀ      Q enters through χ^w
    /// ```
    /// (Van der Merwe & Wan 2001, the centred sums of [`crate::estimate::sigma_points`]); no
    /// factorisation, no repair unless β < α².
    fn predict<M: Model<NX, NU, NZ>>(
        &mut self,
        model: &M,
        input: &SVector<f64, NU>,
        time_step: f64,
    ) -> Result<(), Error> {
        check_prediction_arguments(input, time_step)?;
        let mut diagnostics = self.diagnostics;
        let (factor, repair) = self.covariance_factor()?;
        diagnostics.state_covariance.record(repair);
        let points = self.state_points(&factor);
        let mut states = propagate::<M, NX, NU, NZ, S>(model, &points, input, time_step);
        // √(Q Δt / T): the noise points scaled with the step.
        let noise = self.settings.process_noise_factor * self.settings.process_noise_scale(time_step).sqrt();
        add_block::<NX, S, L>(&mut states, &noise, NX, self.weights.spread);
        let centred = CentredPoints::new(&states, &self.weights);
        let state = centred.mean();
        let (predicted, repair) = predicted_factor(&centred, None, &self.weights, &self.settings.settings.repair)?;
        let covariance = covariance_of(&predicted);
        check_finite_result("augmented square-root UKF prediction", &state, &covariance)?;
        diagnostics.state_covariance.record(repair);
        if self.keep_cross {
            // Σ W^c (χ^x_i − x̂)(χ_{i,k|k−1} − x̂⁻)ᵀ, for the smoother (Särkkä 2008).
            self.cross = CentredPoints::new(&points, &self.weights).cross_covariance(&centred, &self.weights);
        }
        diagnostics.predictions += 1;
        self.prior = Some(states);
        self.state = state;
        self.covariance = covariance;
        self.factor = Some(predicted);
        self.diagnostics = diagnostics;
        Ok(())
    }

    /// Measurement update from the sigma points of the preceding time update (or, with none
    /// before it, from sigma points of the current estimate without process noise), by one
    /// triangularisation of the joint square-root columns (module docs).
    ///
    /// # Equations
    /// ```text
    /// Z_i = h(χ^x_{i,k|k−1}) + χ^v_{i,k−1},  dz_i = Z_i − Z_0,  m_z = Σ_{i≥1} W_i dz_i,  ẑ⁻ = Z_0 + m_z
    /// [[S_z, 0], [U, L⁺]] = qr([[√W_i dz_i …, √(β − α²) m_z, e_missing], [√W_i dx_i …, √(β − α²) m_x, 0]]ᵀ)ᵀ
    /// K = U S_z⁻¹,  x̂ = x̂⁻ + K (z − ẑ⁻),  L = L⁺                     (R enters through χ^v)
    /// ```
    fn update<M: Model<NX, NU, NZ>>(
        &mut self,
        model: &M,
        measurement: &SVector<f64, NZ>,
    ) -> Result<UpdateReport<NZ>, Error> {
        let mask = MeasurementMask::of(measurement)?;
        if mask.rows == 0 {
            self.diagnostics.skipped_updates += 1;
            self.prior = None;
            return Ok(UpdateReport::skipped(0));
        }
        let mut diagnostics = self.diagnostics;
        let mut gate_memory = self.gate_memory;
        let (factor, repair) = self.covariance_factor()?;
        diagnostics.state_covariance.record(repair);
        let prior = match &self.prior {
            Some(prior) => *prior,
            None => self.state_points(&factor),
        };
        let mut measurements = transform(&prior, |x| model.measure(x));
        add_block::<NZ, S, L>(&mut measurements, &self.settings.measurement_noise_factor, 2 * NX, self.weights.spread);
        let (posterior, report) = square_root_update(
            &self.state,
            &factor,
            &CentredPoints::new(&prior, &self.weights),
            &measurements,
            measurement,
            mask,
            false,
            &self.weights,
            &self.settings,
            &mut gate_memory,
            &mut diagnostics,
        )?;
        if let Some((state, factor)) = posterior {
            self.state = state;
            self.covariance = covariance_of(&factor);
            self.factor = Some(factor);
        }
        self.prior = None;
        self.diagnostics = diagnostics;
        self.gate_memory = gate_memory;
        Ok(report)
    }

    /// Output moments through the state parts of the augmented sigma points of `(x̂, L)`.
    ///
    /// # Equations
    /// ```text
    /// Y_i = g(χ^x_i, u),  ȳ = Σ W^m_i Y_i,  P_y = Σ W^c_i (Y_i − ȳ)(Y_i − ȳ)ᵀ   [E (4.1)-(4.3)]
    /// ```
    fn output_moments<O: Outputs<NX, NU, NY>, const NY: usize>(
        &self,
        model: &O,
        input: &SVector<f64, NU>,
    ) -> Result<Moments<NY>, Error> {
        require_finite_vector("input u", input)?;
        let (factor, repair) = self.covariance_factor()?;
        output_moments_of(model, input, &self.state_points(&factor), &self.weights, repair)
    }

    /// `ȳ = Σ W^m_i g(χ^x_i, u)` `[E (4.1)-(4.3)]`.
    fn output_mean<O: Outputs<NX, NU, NY>, const NY: usize>(
        &self,
        model: &O,
        input: &SVector<f64, NU>,
    ) -> Result<(SVector<f64, NY>, Option<Repair>), Error> {
        require_finite_vector("input u", input)?;
        let (factor, repair) = self.covariance_factor()?;
        output_mean_of(model, input, &self.state_points(&factor), &self.weights, repair)
    }
}

impl<const NX: usize, const NZ: usize, const L: usize, const S: usize> Estimate<NX>
    for SquareRootUnscentedKalmanFilter<NX, NZ, L, S>
{
    fn state(&self) -> &SVector<f64, NX> {
        &self.state
    }

    fn covariance(&self) -> &SMatrix<f64, NX, NX> {
        &self.covariance
    }

    fn diagnostics(&self) -> &Diagnostics {
        &self.diagnostics
    }

    fn smoothing_cross_covariance(&self) -> &SMatrix<f64, NX, NX> {
        &self.cross
    }

    fn keep_smoothing_cross_covariance(&mut self, on: bool) {
        self.keep_cross = on;
    }

    /// Replaces the estimate; a covariance other than the current one is factorised at the next
    /// step, under the repair policy.
    fn set_estimate(&mut self, state: &SVector<f64, NX>, covariance: &SMatrix<f64, NX, NX>) -> Result<(), Error> {
        require_finite_vector("state estimate", state)?;
        require_finite_and_symmetric("state covariance", covariance)?;
        let covariance = symmetrise(covariance);
        if covariance != self.covariance {
            self.factor = None;
        }
        self.state = *state;
        self.covariance = covariance;
        self.prior = None;
        Ok(())
    }
}

/// Additive-noise square-root unscented Kalman filter of `NX` states and `NZ` measurements with
/// `S = 2 NX + 1` sigma points: [`crate::estimate::AdditiveUnscentedKalmanFilter`] propagating
/// `√P` (module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct AdditiveSquareRootUnscentedKalmanFilter<const NX: usize, const NZ: usize, const S: usize> {
    settings: Arc<ValidatedSettings<NX, NZ>>,
    scaling: UnscentedScaling,
    weights: SigmaWeights,
    state: SVector<f64, NX>,
    /// `L Lᵀ`, or the covariance [`Estimate::set_estimate`] gave.
    covariance: SMatrix<f64, NX, NX>,
    /// The lower-triangular `L` with `L Lᵀ = P`; `None` until a covariance given by
    /// [`Estimate::set_estimate`] is factorised at the next step.
    factor: Option<SMatrix<f64, NX, NX>>,
    diagnostics: Diagnostics,
    gate_memory: GateMemory<NZ>,
    cross: SMatrix<f64, NX, NX>,
    keep_cross: bool,
}

impl<const NX: usize, const NZ: usize, const S: usize> AdditiveSquareRootUnscentedKalmanFilter<NX, NZ, S> {
    const SIZES_AGREE: () = assert!(S == 2 * NX + 1, "the additive square-root UKF has S = 2 NX + 1 sigma points");

    /// A filter at `(x̂₀, P₀)` of `settings` with the scaling `scaling`, both validated here
    /// once.
    ///
    /// # Errors
    /// As [`crate::estimate::AdditiveUnscentedKalmanFilter::new`].
    pub fn new(settings: FilterSettings<NX, NZ>, scaling: UnscentedScaling) -> Result<Self, Error> {
        let () = Self::SIZES_AGREE;
        let settings = Arc::new(ValidatedSettings::new(&settings)?);
        let weights = scaling.weights(NX)?;
        Ok(Self {
            state: settings.settings.initial_state,
            covariance: settings.settings.initial_covariance,
            factor: initial_factor(&settings.settings.initial_covariance),
            settings,
            scaling,
            weights,
            diagnostics: Diagnostics::default(),
            gate_memory: GateMemory::default(),
            cross: SMatrix::zeros(),
            keep_cross: false,
        })
    }

    /// The scaling α, β, κ.
    pub fn scaling(&self) -> &UnscentedScaling {
        &self.scaling
    }

    /// The weights for `L = NX`.
    pub fn weights(&self) -> &SigmaWeights {
        &self.weights
    }

    /// The lower-triangular factor `L` of the state covariance, `P = L Lᵀ`, and the repair its
    /// factorisation needed if the covariance was given by [`Estimate::set_estimate`].
    ///
    /// # Errors
    /// As [`crate::estimate::repair::factorise`] for a given covariance.
    pub fn covariance_factor(&self) -> Result<(SMatrix<f64, NX, NX>, Option<Repair>), Error> {
        factor_of(&self.factor, &self.covariance, &self.settings.settings.repair)
    }
}

impl<const NX: usize, const NU: usize, const NZ: usize, const S: usize> Filter<NX, NU, NZ>
    for AdditiveSquareRootUnscentedKalmanFilter<NX, NZ, S>
{
    fn settings(&self) -> &FilterSettings<NX, NZ> {
        &self.settings.settings
    }

    /// Time update.
    ///
    /// # Equations
    /// ```text
    /// χ_{k−1} = [x̂, x̂ + γ L, x̂ − γ L]                                 [E (4.1)], L = NX
    /// χ_i⁻    = F(χ_{i,k−1}, u),  d_i = χ_i⁻ − χ_0⁻,  m = Σ_{i≥1} W_i d_i  [E (4.2)]
    /// x̂⁻      = χ_0⁻ + m                                              [E (4.3)]
    /// L⁻      = qr([√W_1 d_1, …, √W_{2L} d_{2L}, √(Q Δt/T), √(β − α²) m]ᵀ)ᵀ
    /// ```
    /// (Van der Merwe & Wan 2001, with the centred sums); no factorisation, no repair unless
    /// β < α².
    fn predict<M: Model<NX, NU, NZ>>(
        &mut self,
        model: &M,
        input: &SVector<f64, NU>,
        time_step: f64,
    ) -> Result<(), Error> {
        check_prediction_arguments(input, time_step)?;
        let mut diagnostics = self.diagnostics;
        let (factor, repair) = self.covariance_factor()?;
        diagnostics.state_covariance.record(repair);
        let points = draw::<NX, S>(&self.state, &factor, &self.weights);
        let propagated =
            CentredPoints::new(&propagate::<M, NX, NU, NZ, S>(model, &points, input, time_step), &self.weights);
        let state = propagated.mean();
        let noise = self.settings.process_noise_factor * self.settings.process_noise_scale(time_step).sqrt();
        let (predicted, repair) =
            predicted_factor(&propagated, Some(&noise), &self.weights, &self.settings.settings.repair)?;
        let covariance = covariance_of(&predicted);
        check_finite_result("square-root UKF prediction", &state, &covariance)?;
        diagnostics.state_covariance.record(repair);
        if self.keep_cross {
            // Σ W^c (χ_i − x̂)(F(χ_i) − x̂⁻)ᵀ, for the smoother (Särkkä 2008).
            self.cross = CentredPoints::new(&points, &self.weights).cross_covariance(&propagated, &self.weights);
        }
        diagnostics.predictions += 1;
        self.state = state;
        self.covariance = covariance;
        self.factor = Some(predicted);
        self.diagnostics = diagnostics;
        Ok(())
    }

    /// Measurement update from sigma points drawn again from `(x̂⁻, L⁻)`, by one triangularisation
    /// of the joint square-root columns (module docs).
    ///
    /// # Equations
    /// ```text
    /// χ = [x̂⁻, x̂⁻ + γ L⁻, x̂⁻ − γ L⁻],  Z_i = h(χ_i),  dz_i = Z_i − Z_0,  ẑ⁻ = Z_0 + m_z   [E (4.7)]
    /// [[S_z, 0], [U, L⁺]] = qr([[√W_i dz_i …, √(β − α²) m_z, √R', e_missing], [±L⁻_i / √2 …, 0, 0, 0]]ᵀ)ᵀ
    /// K = U S_z⁻¹,  x̂ = x̂⁻ + K (z − ẑ⁻),  L = L⁺
    /// ```
    /// The state deviations are `±γ L⁻_i` exactly (`√W γ = 1/√2`), not differences of points;
    /// `√R'` is `√R` with the rows of missing components zeroed.
    fn update<M: Model<NX, NU, NZ>>(
        &mut self,
        model: &M,
        measurement: &SVector<f64, NZ>,
    ) -> Result<UpdateReport<NZ>, Error> {
        let mask = MeasurementMask::of(measurement)?;
        if mask.rows == 0 {
            self.diagnostics.skipped_updates += 1;
            return Ok(UpdateReport::skipped(0));
        }
        let mut diagnostics = self.diagnostics;
        let mut gate_memory = self.gate_memory;
        let (factor, repair) = self.covariance_factor()?;
        diagnostics.state_covariance.record(repair);
        let points = draw::<NX, S>(&self.state, &factor, &self.weights);
        let measurements = transform(&points, |x| model.measure(x));
        let mut deviations = SMatrix::<f64, NX, S>::zeros();
        add_block::<NX, S, NX>(&mut deviations, &factor, 0, self.weights.spread);
        let states = CentredPoints { centre: self.state, deviations, offset: SVector::zeros() };
        let (posterior, report) = square_root_update(
            &self.state,
            &factor,
            &states,
            &measurements,
            measurement,
            mask,
            true,
            &self.weights,
            &self.settings,
            &mut gate_memory,
            &mut diagnostics,
        )?;
        if let Some((state, factor)) = posterior {
            self.state = state;
            self.covariance = covariance_of(&factor);
            self.factor = Some(factor);
        }
        self.diagnostics = diagnostics;
        self.gate_memory = gate_memory;
        Ok(report)
    }

    /// Output moments through sigma points of `(x̂, L)`.
    ///
    /// # Equations
    /// ```text
    /// Y_i = g(χ_i, u),  ȳ = Σ W^m_i Y_i,  P_y = Σ W^c_i (Y_i − ȳ)(Y_i − ȳ)ᵀ   [E (4.1)-(4.3)]
    /// ```
    fn output_moments<O: Outputs<NX, NU, NY>, const NY: usize>(
        &self,
        model: &O,
        input: &SVector<f64, NU>,
    ) -> Result<Moments<NY>, Error> {
        require_finite_vector("input u", input)?;
        let (factor, repair) = self.covariance_factor()?;
        output_moments_of(model, input, &draw::<NX, S>(&self.state, &factor, &self.weights), &self.weights, repair)
    }

    /// `ȳ = Σ W^m_i g(χ_i, u)` `[E (4.1)-(4.3)]`.
    fn output_mean<O: Outputs<NX, NU, NY>, const NY: usize>(
        &self,
        model: &O,
        input: &SVector<f64, NU>,
    ) -> Result<(SVector<f64, NY>, Option<Repair>), Error> {
        require_finite_vector("input u", input)?;
        let (factor, repair) = self.covariance_factor()?;
        output_mean_of(model, input, &draw::<NX, S>(&self.state, &factor, &self.weights), &self.weights, repair)
    }
}

impl<const NX: usize, const NZ: usize, const S: usize> Estimate<NX>
    for AdditiveSquareRootUnscentedKalmanFilter<NX, NZ, S>
{
    fn state(&self) -> &SVector<f64, NX> {
        &self.state
    }

    fn covariance(&self) -> &SMatrix<f64, NX, NX> {
        &self.covariance
    }

    fn diagnostics(&self) -> &Diagnostics {
        &self.diagnostics
    }

    fn smoothing_cross_covariance(&self) -> &SMatrix<f64, NX, NX> {
        &self.cross
    }

    fn keep_smoothing_cross_covariance(&mut self, on: bool) {
        self.keep_cross = on;
    }

    /// Replaces the estimate; a covariance other than the current one is factorised at the next
    /// step, under the repair policy.
    fn set_estimate(&mut self, state: &SVector<f64, NX>, covariance: &SMatrix<f64, NX, NX>) -> Result<(), Error> {
        require_finite_vector("state estimate", state)?;
        require_finite_and_symmetric("state covariance", covariance)?;
        let covariance = symmetrise(covariance);
        if covariance != self.covariance {
            self.factor = None;
        }
        self.state = *state;
        self.covariance = covariance;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::matrix;

    #[test]
    fn rotations_update_and_downdate_a_factor() {
        let a = matrix![2.0, 0.0, 0.0; 0.5, 1.0, 0.0; -0.3, 0.2, 0.7];
        let x = SVector::from([0.4, -0.1, 0.3]);
        let mut updated = a;
        rotate_in(&mut updated, &mut x.clone(), false).unwrap();
        let expected = a * a.transpose() + x * x.transpose();
        assert!((updated * updated.transpose() - expected).abs().max() < 1e-14);
        assert!(updated.upper_triangle().iter().enumerate().all(|(k, v)| k % 4 == 0 || *v == 0.0));
        let mut downdated = updated;
        rotate_in(&mut downdated, &mut x.clone(), true).unwrap();
        assert!((downdated - a).abs().max() < 1e-14);
        // Downdating by more than the matrix holds fails.
        assert!(rotate_in(&mut a.clone(), &mut (x * 10.0), true).is_err());
    }

    #[test]
    fn rotating_columns_in_from_zero_factors_their_gram_matrix() {
        let columns = matrix![1.0, 0.0, 2.0, -1.0; 0.0, 0.0, 1.0, 3.0];
        let mut factor = SMatrix::<f64, 2, 2>::zeros();
        for j in 0..4 {
            rotate_in(&mut factor, &mut column(&columns, j), false).unwrap();
        }
        assert!((factor * factor.transpose() - columns * columns.transpose()).abs().max() < 1e-14);
        assert!(factor[(0, 0)] > 0.0 && factor[(1, 1)] > 0.0 && factor[(0, 1)] == 0.0);
    }

    #[test]
    fn the_joint_factor_holds_the_gain_and_the_schur_complement() {
        let z = matrix![1.0, 0.5, 0.0, 0.2, 0.1; 0.0, -0.3, 0.8, 0.1, 0.0];
        let x = matrix![0.7, 0.1, -0.2, 0.0, 0.0; 0.3, 0.3, 0.1, 0.0, 0.4; -0.1, 0.0, 0.5, 0.0, 0.0];
        let mut joint = JointFactor::<2, 3>::zeros();
        for j in 0..5 {
            joint.rotate_in(column(&z, j), column(&x, j), false).unwrap();
        }
        let (pzz, pxz, pxx) = (z * z.transpose(), x * z.transpose(), x * x.transpose());
        let s = joint.innovation;
        assert!((s * s.transpose() - pzz).abs().max() < 1e-14);
        assert!((joint.coupling * s.transpose() - pxz).abs().max() < 1e-14);
        let schur = pxx - pxz * pzz.try_inverse().unwrap() * pxz.transpose();
        assert!((joint.posterior * joint.posterior.transpose() - schur).abs().max() < 1e-14);
    }

    /// With β < α² the `m` column is a downdate; where it fails the covariance is formed and
    /// goes to the repair policy, whose repair is returned (or whose error, under `Error`).
    #[test]
    fn a_failed_downdate_falls_back_to_the_repair_policy() {
        let weights = UnscentedScaling { alpha: 1.0, beta: -5.0, kappa: 1.0 }.weights(1).unwrap();
        // Σ W d² = 0.5, (β − α²) m² = −6 · 0.25: the covariance is −1.
        let points = CentredPoints::<1, 3>::new(&matrix![0.0, 1.0, 1.0], &weights);
        assert!((points.covariance(&weights)[(0, 0)] + 1.0).abs() < 1e-15);
        let (factor, repair) = predicted_factor(&points, None, &weights, &RepairPolicy::jitter()).unwrap();
        assert!(repair.is_some() && factor[(0, 0)] > 0.0);
        assert!(predicted_factor(&points, None, &weights, &RepairPolicy::Error).is_err());
        // A downdate that leaves the matrix positive definite needs no repair.
        let points = CentredPoints::<1, 3>::new(&matrix![0.0, 1.0, -0.5], &weights);
        let expected = points.covariance(&weights)[(0, 0)];
        let (factor, repair) = predicted_factor(&points, None, &weights, &RepairPolicy::Error).unwrap();
        assert!(repair.is_none() && (factor[(0, 0)].powi(2) - expected).abs() < 1e-15, "{factor} {expected}");
    }
}
