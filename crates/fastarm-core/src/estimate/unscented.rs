//! What both forms of the scaled unscented Kalman filter `[E 4]` share: sigma points of the
//! state, their propagation through the RK4 map, output moments, and the measurement update
//! `[E (4.8)]` with the innovation gate. The forms are [`crate::estimate::ukf`] (the paper's
//! augmented form, `ukf`) and [`crate::estimate::ukf_additive`] (`ukf-additive`).
//!
//! Both stay numerically healthy at α = 0.001 (centre weight ≈ −10⁶): sums are taken relative
//! to the propagated centre point (see [`crate::estimate::sigma_points`]), every covariance is
//! symmetrised when computed, and a failed factorisation goes to the [`RepairPolicy`] and is
//! counted in [`Diagnostics`].

use nalgebra::{SMatrix, SVector};

use crate::error::Error;
use crate::estimate::measurement::{GateMemory, MeasurementMask, UpdateReport, correction, gain_sandwich};
use crate::estimate::repair::{Repair, RepairPolicy, factorise};
use crate::estimate::settings::FilterSettings;
use crate::estimate::sigma_points::{CentredPoints, Moments, SigmaWeights, column, draw, transform};
use crate::estimate::symmetric::symmetrise;
use crate::estimate::{Diagnostics, check_finite_result, check_finite_vector_result};
use crate::integrate::discrete_increment;
use crate::model::{Model, Outputs};

/// Sigma points of `(x̂, P)` and the repair of `P` they needed.
pub(crate) fn state_sigma_points<const NX: usize, const S: usize>(
    state: &SVector<f64, NX>,
    covariance: &SMatrix<f64, NX, NX>,
    weights: &SigmaWeights,
    repair: &RepairPolicy,
) -> Result<(SMatrix<f64, NX, S>, Option<Repair>), Error> {
    // [E (4.1)]
    let factorisation = factorise(covariance, repair, "state covariance P")?;
    Ok((draw::<NX, S>(state, &factorisation.lower(), weights), factorisation.repair))
}

/// `F(χ_i, u)` of every state point `[E (4.2), (4.7)]`, column 0 the centre. A point equal to
/// the centre in the [`Model::DRIVING_STATES`] leading entries gets the centre's RK4 increment
/// instead of an integration of its own: the same numbers, since every RK4 stage reads only
/// those entries. For the paper's 12-state model 17 points are integrated, of 25 (additive)
/// or 57 (augmented, whose noise points share the centre's state).
pub(crate) fn propagate<M, const NX: usize, const NU: usize, const NZ: usize, const S: usize>(
    model: &M,
    states: &SMatrix<f64, NX, S>,
    input: &SVector<f64, NU>,
    time_step: f64,
) -> SMatrix<f64, NX, S>
where
    M: Model<NX, NU, NZ>,
{
    let centre = column(states, 0);
    let centre_increment = discrete_increment::<M, f64, NX, NU, NZ>(model, &centre, input, time_step);
    let driving = M::DRIVING_STATES;
    let mut propagated = SMatrix::<f64, NX, S>::zeros();
    for i in 0..S {
        let point = column(states, i);
        let increment = if point.as_slice()[..driving] == centre.as_slice()[..driving] {
            centre_increment
        } else {
            discrete_increment::<M, f64, NX, NU, NZ>(model, &point, input, time_step)
        };
        propagated.set_column(i, &(point + increment));
    }
    propagated
}

/// The outputs `Y_i = g(χ_i, u)` of the state parts of a sigma set, centred `[E (4.2)]`.
pub(crate) fn output_points<O, const NX: usize, const NU: usize, const NY: usize, const S: usize>(
    model: &O,
    input: &SVector<f64, NU>,
    states: &SMatrix<f64, NX, S>,
    weights: &SigmaWeights,
) -> CentredPoints<NY, S>
where
    O: Outputs<NX, NU, NY>,
{
    CentredPoints::new(&transform(states, |x| model.outputs(x, input)), weights)
}

/// Output moments `[E (4.2)-(4.3)]` from the state parts of a sigma set.
pub(crate) fn output_moments_of<O, const NX: usize, const NU: usize, const NY: usize, const S: usize>(
    model: &O,
    input: &SVector<f64, NU>,
    states: &SMatrix<f64, NX, S>,
    weights: &SigmaWeights,
    repair: Option<Repair>,
) -> Result<Moments<NY>, Error>
where
    O: Outputs<NX, NU, NY>,
{
    let outputs = output_points(model, input, states, weights);
    let (mean, covariance) = (outputs.mean(), outputs.covariance(weights));
    check_finite_result("UKF output moments", &mean, &covariance)?;
    Ok(Moments { mean, covariance, repair })
}

/// The output mean `[E (4.3)]` from the state parts of a sigma set.
pub(crate) fn output_mean_of<O, const NX: usize, const NU: usize, const NY: usize, const S: usize>(
    model: &O,
    input: &SVector<f64, NU>,
    states: &SMatrix<f64, NX, S>,
    weights: &SigmaWeights,
    repair: Option<Repair>,
) -> Result<(SVector<f64, NY>, Option<Repair>), Error>
where
    O: Outputs<NX, NU, NY>,
{
    let mean = output_points(model, input, states, weights).mean();
    check_finite_vector_result("UKF output mean", "output", &mean)?;
    Ok((mean, repair))
}

/// The measurement update shared by both forms: the innovation gate, then `[E (4.8)]`, from
/// the state points `states` and measurement points `measurements` of one sigma set.
/// `additive_noise` is R for the additive form; the augmented form's points already carry R
/// (`None`). Counts into `diagnostics` and `gate_memory`, which the caller commits with the
/// returned posterior; `None` for the posterior when no component is left to update with.
#[allow(clippy::too_many_arguments)]
pub(crate) fn unscented_update<const NX: usize, const NZ: usize, const S: usize>(
    state: &SVector<f64, NX>,
    covariance: &SMatrix<f64, NX, NX>,
    states: &SMatrix<f64, NX, S>,
    measurements: &SMatrix<f64, NZ, S>,
    measurement: &SVector<f64, NZ>,
    mut mask: MeasurementMask<NZ>,
    additive_noise: Option<&SMatrix<f64, NZ, NZ>>,
    weights: &SigmaWeights,
    settings: &FilterSettings<NX, NZ>,
    gate_memory: &mut GateMemory<NZ>,
    diagnostics: &mut Diagnostics,
) -> Result<(Option<Posterior<NX>>, UpdateReport<NZ>), Error> {
    let state_points = CentredPoints::new(states, weights);
    let mut measurement_points = CentredPoints::new(measurements, weights);
    // [E (4.7)]: ẑ⁻ = Σ W^m Z_i.
    let mut innovation = measurement - measurement_points.mean();
    let rejected = match &settings.innovation_gate {
        Some(gate) => {
            let noise_variances = additive_noise.map_or_else(SVector::zeros, |r| r.diagonal());
            let variances = measurement_points.covariance(weights).diagonal() + noise_variances;
            diagnostics.record_gate(mask.gate(&innovation, &variances, gate, gate_memory))
        }
        None => 0,
    };
    if mask.rows == 0 {
        diagnostics.skipped_updates += 1;
        return Ok((None, UpdateReport::skipped(rejected)));
    }
    let added_noise = match additive_noise {
        Some(r) => mask.masked_noise(r),
        None => mask.missing_identity(),
    };
    mask.zero_missing(&mut innovation);
    mask.zero_missing_rows(&mut measurement_points.deviations);
    mask.zero_missing(&mut measurement_points.offset);
    // [E (4.8)]
    let innovation_covariance = symmetrise(&(measurement_points.covariance(weights) + added_noise));
    let cross = state_points.cross_covariance(&measurement_points, weights);
    let gain = correction(&cross, &innovation_covariance, &innovation, &mask.available, &settings.repair)?;
    let k = gain.gain;
    // [E (4.8)]; the gain's columns for missing measurements are zero: the products skip them.
    let new_state = state + k * innovation;
    // P⁻ and K S Kᵀ are both symmetric to the last bit, so P is too.
    let new_covariance = covariance - gain_sandwich(&k, &gain.innovation_covariance, &mask.available);
    check_finite_result("UKF update", &new_state, &new_covariance)?;
    diagnostics.innovation_covariance.record(gain.repair);
    diagnostics.updates += 1;
    let report = UpdateReport {
        innovation: mask.report_vector(&innovation),
        innovation_covariance: mask.report_matrix(&gain.innovation_covariance),
        normalised_innovation_squared: gain.normalised_innovation_squared,
        log_determinant: gain.log_determinant,
        rows_used: mask.rows,
        rejected,
    };
    Ok((Some((new_state, new_covariance)), report))
}

/// A posterior mean and covariance, not yet committed.
pub(crate) type Posterior<const NX: usize> = (SVector<f64, NX>, SMatrix<f64, NX, NX>);
