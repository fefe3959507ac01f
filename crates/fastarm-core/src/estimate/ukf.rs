//! The scaled unscented Kalman filter `[E 4]` in two forms:
//! - [`UnscentedKalmanFilter`], additive noise, `L = NX`: Q is added to the propagated
//!   covariance and the sigma points are drawn again from `(x̂⁻, P⁻)` before the update, as
//!   FilterPy does;
//! - [`AugmentedUnscentedKalmanFilter`], the paper's form `[E (4.5)-(4.9)]`: the state is
//!   augmented with the process and measurement noise, `L = NX + NX + NZ`, and one sigma set
//!   serves both the time and the measurement update.
//!
//! Stable Rust cannot write `2 NX + 1` in a type, so the sigma-point count `S` (and the
//! augmented dimension `L`) are extra const parameters, checked at compile time when a filter
//! is built; the five-bar cases have aliases in [`crate::estimate::fivebar`].
//!
//! Both stay numerically healthy at α = 0.001 (centre weight ≈ −10⁶): sums are taken relative
//! to the propagated centre point (see [`crate::estimate::sigma_points`]), every covariance is
//! symmetrised when computed, and a failed factorisation goes to the [`RepairPolicy`] and is
//! counted in [`Diagnostics`].

use nalgebra::{SMatrix, SVector};

use crate::error::Error;
use crate::estimate::measurement::{GateMemory, MeasurementMask, UpdateReport, correction};
use crate::estimate::repair::{Repair, RepairPolicy, factorise};
use crate::estimate::settings::{FilterSettings, ValidatedSettings};
use crate::estimate::sigma_points::{
    CentredPoints, Moments, SigmaWeights, UnscentedScaling, add_block, column, draw, transform,
};
use crate::estimate::symmetric::{require_finite_and_symmetric, require_finite_vector, symmetrise};
use crate::estimate::{
    Diagnostics, Estimate, Filter, check_finite_result, check_finite_vector_result, check_prediction_arguments,
};
use crate::integrate::discrete_increment;
use crate::model::{Model, Outputs};

/// Sigma points of `(x̂, P)` and the repair of `P` they needed.
fn state_sigma_points<const NX: usize, const S: usize>(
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
fn propagate<M, const NX: usize, const NU: usize, const NZ: usize, const S: usize>(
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
fn output_points<O, const NX: usize, const NU: usize, const NY: usize, const S: usize>(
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
fn output_moments_of<O, const NX: usize, const NU: usize, const NY: usize, const S: usize>(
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
fn output_mean_of<O, const NX: usize, const NU: usize, const NY: usize, const S: usize>(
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
fn unscented_update<const NX: usize, const NZ: usize, const S: usize>(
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
    let gain = correction(&cross, &innovation_covariance, &innovation, &settings.repair)?;
    let k = gain.gain;
    // [E (4.8)]
    let new_state = state + k * innovation;
    let new_covariance = symmetrise(&(covariance - k * gain.innovation_covariance * k.transpose()));
    check_finite_result("UKF update", &new_state, &new_covariance)?;
    diagnostics.innovation_covariance.record(gain.repair);
    diagnostics.updates += 1;
    let report = UpdateReport {
        innovation: mask.report_vector(&innovation),
        innovation_covariance: mask.report_matrix(&gain.innovation_covariance),
        normalised_innovation_squared: gain.normalised_innovation_squared,
        rows_used: mask.rows,
        rejected,
    };
    Ok((Some((new_state, new_covariance)), report))
}

/// A posterior mean and covariance, not yet committed.
type Posterior<const NX: usize> = (SVector<f64, NX>, SMatrix<f64, NX, NX>);

/// Additive-noise unscented Kalman filter of `NX` states and `NZ` measurements with
/// `S = 2 NX + 1` sigma points.
#[derive(Debug, Clone, PartialEq)]
pub struct UnscentedKalmanFilter<const NX: usize, const NZ: usize, const S: usize> {
    settings: ValidatedSettings<NX, NZ>,
    scaling: UnscentedScaling,
    weights: SigmaWeights,
    state: SVector<f64, NX>,
    covariance: SMatrix<f64, NX, NX>,
    diagnostics: Diagnostics,
    gate_memory: GateMemory<NZ>,
}

impl<const NX: usize, const NZ: usize, const S: usize> UnscentedKalmanFilter<NX, NZ, S> {
    const SIZES_AGREE: () = assert!(S == 2 * NX + 1, "the additive UKF has S = 2 NX + 1 sigma points");

    /// A filter at `(x̂₀, P₀)` of `settings` with the scaling `scaling`, both validated here
    /// once.
    ///
    /// # Errors
    /// [`Error::Input`] naming the quantity, the index and the value (see
    /// [`crate::estimate::ExtendedKalmanFilter::new`]), or an invalid α, β, κ.
    pub fn new(settings: FilterSettings<NX, NZ>, scaling: UnscentedScaling) -> Result<Self, Error> {
        let () = Self::SIZES_AGREE;
        let settings = ValidatedSettings::new(&settings)?;
        let weights = scaling.weights(NX)?;
        Ok(Self {
            state: settings.settings.initial_state,
            covariance: settings.settings.initial_covariance,
            settings,
            scaling,
            weights,
            diagnostics: Diagnostics::default(),
            gate_memory: GateMemory::default(),
        })
    }

    /// The validated settings (covariances symmetrised).
    pub fn settings(&self) -> &FilterSettings<NX, NZ> {
        &self.settings.settings
    }

    /// The scaling α, β, κ.
    pub fn scaling(&self) -> &UnscentedScaling {
        &self.scaling
    }

    /// The weights for `L = NX`.
    pub fn weights(&self) -> &SigmaWeights {
        &self.weights
    }
}

impl<const NX: usize, const NU: usize, const NZ: usize, const S: usize> Filter<NX, NU, NZ>
    for UnscentedKalmanFilter<NX, NZ, S>
{
    /// Time update.
    ///
    /// # Equations
    /// ```text
    /// χ_{k−1}  = [x̂, x̂ + γ √P, x̂ − γ √P]                 [E (4.1)], L = NX
    /// χ_i⁻     = F(χ_{i,k−1}, u)                         [E (4.2)]
    /// x̂⁻       = Σ W^m_i χ_i⁻                             [E (4.3)], relative to χ_0⁻
    /// P⁻       = Σ W^c_i (χ_i⁻ − x̂⁻)(χ_i⁻ − x̂⁻)ᵀ + Q      [E (4.3)], additive noise
    /// ```
    fn predict<M: Model<NX, NU, NZ>>(
        &mut self,
        model: &M,
        input: &SVector<f64, NU>,
        time_step: f64,
    ) -> Result<(), Error> {
        check_prediction_arguments(input, time_step)?;
        let mut diagnostics = self.diagnostics;
        let (points, repair) =
            state_sigma_points::<NX, S>(&self.state, &self.covariance, &self.weights, &self.settings.settings.repair)?;
        diagnostics.state_covariance.record(repair);
        // [E (4.2)]
        let propagated =
            CentredPoints::new(&propagate::<M, NX, NU, NZ, S>(model, &points, input, time_step), &self.weights);
        // [E (4.3)]
        let state = propagated.mean();
        let covariance = symmetrise(&(propagated.covariance(&self.weights) + self.settings.settings.process_noise));
        check_finite_result("UKF prediction", &state, &covariance)?;
        diagnostics.predictions += 1;
        self.state = state;
        self.covariance = covariance;
        self.diagnostics = diagnostics;
        Ok(())
    }

    /// Measurement update, from sigma points drawn again from `(x̂⁻, P⁻)`.
    ///
    /// # Equations
    /// ```text
    /// χ       = [x̂⁻, x̂⁻ + γ √P⁻, x̂⁻ − γ √P⁻]                  [E (4.1)]
    /// Z_i     = h(χ_i)                                        [E (4.7)]
    /// ẑ⁻      = Σ W^m_i Z_i                                    [E (4.7)]
    /// P_zz    = Σ W^c_i (Z_i − ẑ⁻)(Z_i − ẑ⁻)ᵀ + R'               [E (4.8)], additive noise
    /// P_xz    = Σ W^c_i (χ_i − x̂⁻)(Z_i − ẑ⁻)ᵀ                    [E (4.8)]
    /// K       = P_xz P_zz⁻¹                                    [E (4.8)]
    /// x̂       = x̂⁻ + K (z − ẑ⁻)                                [E (4.8)]
    /// P       = P⁻ − K P_zz Kᵀ                                 [E (4.8)]
    /// ```
    /// Missing components: rows of `Z_i − ẑ⁻` and of the innovation zeroed, R' = R with
    /// identity rows and columns for them ([`crate::estimate::measurement`]).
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
        let settings = &self.settings.settings;
        let (points, repair) =
            state_sigma_points::<NX, S>(&self.state, &self.covariance, &self.weights, &settings.repair)?;
        diagnostics.state_covariance.record(repair);
        // [E (4.7)]
        let measurements = transform(&points, |x| model.measure(x));
        let (posterior, report) = unscented_update(
            &self.state,
            &self.covariance,
            &points,
            &measurements,
            measurement,
            mask,
            Some(&settings.measurement_noise),
            &self.weights,
            settings,
            &mut gate_memory,
            &mut diagnostics,
        )?;
        if let Some((state, covariance)) = posterior {
            self.state = state;
            self.covariance = covariance;
        }
        self.diagnostics = diagnostics;
        self.gate_memory = gate_memory;
        Ok(report)
    }

    /// Output moments through sigma points of the current estimate.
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
        let (points, repair) =
            state_sigma_points::<NX, S>(&self.state, &self.covariance, &self.weights, &self.settings.settings.repair)?;
        output_moments_of(model, input, &points, &self.weights, repair)
    }

    /// `ȳ = Σ W^m_i g(χ_i, u)` `[E (4.1)-(4.3)]`.
    fn output_mean<O: Outputs<NX, NU, NY>, const NY: usize>(
        &self,
        model: &O,
        input: &SVector<f64, NU>,
    ) -> Result<(SVector<f64, NY>, Option<Repair>), Error> {
        require_finite_vector("input u", input)?;
        let (points, repair) =
            state_sigma_points::<NX, S>(&self.state, &self.covariance, &self.weights, &self.settings.settings.repair)?;
        output_mean_of(model, input, &points, &self.weights, repair)
    }
}

impl<const NX: usize, const NZ: usize, const S: usize> Estimate<NX> for UnscentedKalmanFilter<NX, NZ, S> {
    fn state(&self) -> &SVector<f64, NX> {
        &self.state
    }

    fn covariance(&self) -> &SMatrix<f64, NX, NX> {
        &self.covariance
    }

    fn diagnostics(&self) -> &Diagnostics {
        &self.diagnostics
    }

    fn set_estimate(&mut self, state: &SVector<f64, NX>, covariance: &SMatrix<f64, NX, NX>) -> Result<(), Error> {
        require_finite_vector("state estimate", state)?;
        require_finite_and_symmetric("state covariance", covariance)?;
        self.state = *state;
        self.covariance = symmetrise(covariance);
        Ok(())
    }
}

/// Augmented unscented Kalman filter `[E (4.5)-(4.9)]` of `NX` states and `NZ` measurements,
/// augmented dimension `L = 2 NX + NZ` and `S = 2 L + 1` sigma points.
#[derive(Debug, Clone, PartialEq)]
pub struct AugmentedUnscentedKalmanFilter<const NX: usize, const NZ: usize, const L: usize, const S: usize> {
    settings: ValidatedSettings<NX, NZ>,
    scaling: UnscentedScaling,
    weights: SigmaWeights,
    state: SVector<f64, NX>,
    covariance: SMatrix<f64, NX, NX>,
    diagnostics: Diagnostics,
    gate_memory: GateMemory<NZ>,
    /// The state parts `χ^x_{k|k−1}` of the sigma points a time update propagated, for the
    /// measurement update after it `[E (4.7)]`.
    prior: Option<SMatrix<f64, NX, S>>,
}

impl<const NX: usize, const NZ: usize, const L: usize, const S: usize> AugmentedUnscentedKalmanFilter<NX, NZ, L, S> {
    const SIZES_AGREE: () =
        assert!(L == 2 * NX + NZ && S == 2 * L + 1, "the augmented UKF has L = 2 NX + NZ and S = 2 L + 1 sigma points");

    /// A filter at `(x̂₀, P₀)` of `settings` with the scaling `scaling`, validated here once;
    /// the augmented initial estimate is `x̂₀^a = (x̂₀, 0, 0)`, `P₀^a = blockdiag(P₀, Q, R)`
    /// `[E (4.5)]`.
    ///
    /// # Errors
    /// As [`UnscentedKalmanFilter::new`]; κ is checked against `L`.
    pub fn new(settings: FilterSettings<NX, NZ>, scaling: UnscentedScaling) -> Result<Self, Error> {
        let () = Self::SIZES_AGREE;
        let settings = ValidatedSettings::new(&settings)?;
        let weights = scaling.weights(L)?;
        Ok(Self {
            state: settings.settings.initial_state,
            covariance: settings.settings.initial_covariance,
            settings,
            scaling,
            weights,
            diagnostics: Diagnostics::default(),
            gate_memory: GateMemory::default(),
            prior: None,
        })
    }

    /// The validated settings (covariances symmetrised).
    pub fn settings(&self) -> &FilterSettings<NX, NZ> {
        &self.settings.settings
    }

    /// The scaling α, β, κ.
    pub fn scaling(&self) -> &UnscentedScaling {
        &self.scaling
    }

    /// The weights for the augmented dimension `L`.
    pub fn weights(&self) -> &SigmaWeights {
        &self.weights
    }

    /// The state parts `χ^x` of the augmented sigma points `[E (4.5), (4.6), (4.9)]` of
    /// `x̂^a = (x̂, 0, 0)`, `P^a = blockdiag(P, Q, R)`.
    ///
    /// `√P^a = blockdiag(√P, √Q, √R)`, so a column of one block moves only that block's part of
    /// its two sigma points: the state parts are `x̂ ± γ √P_i` at points `1 + i`, `1 + L + i` and
    /// `x̂` elsewhere; the noise parts `χ^w`, `χ^v` are `± γ √Q_i`, `± γ √R_i` at their points and
    /// zero elsewhere, and are added where they enter ([`add_block`]).
    fn state_points(&self) -> Result<(SMatrix<f64, NX, S>, Option<Repair>), Error> {
        let factorisation = factorise(&self.covariance, &self.settings.settings.repair, "state covariance P")?;
        let mut states = SMatrix::from_fn(|i, _| self.state[i]);
        add_block::<NX, S, L>(&mut states, &factorisation.lower(), 0, self.weights.spread);
        Ok((states, factorisation.repair))
    }
}

impl<const NX: usize, const NU: usize, const NZ: usize, const L: usize, const S: usize> Filter<NX, NU, NZ>
    for AugmentedUnscentedKalmanFilter<NX, NZ, L, S>
{
    /// Time update; keeps the propagated sigma points for the measurement update.
    ///
    /// # Equations
    /// ```text
    /// χ^a_{k−1}   = [x̂^a, x̂^a + γ √P^a, x̂^a − γ √P^a]            [E (4.6)], x̂^a = (x̂, 0, 0),
    ///                                                            P^a = blockdiag(P, Q, R) [E (4.5)]
    /// χ^x_{k|k−1} = F(χ^x_{k−1}, u) + χ^w_{k−1}                   [E (4.7)], additive noise
    /// x̂⁻          = Σ W^m_i χ^x_{i,k|k−1}                         [E (4.7)]
    /// P⁻          = Σ W^c_i (χ^x_i − x̂⁻)(χ^x_i − x̂⁻)ᵀ               [E (4.7)], Q enters through χ^w
    /// ```
    fn predict<M: Model<NX, NU, NZ>>(
        &mut self,
        model: &M,
        input: &SVector<f64, NU>,
        time_step: f64,
    ) -> Result<(), Error> {
        check_prediction_arguments(input, time_step)?;
        let mut diagnostics = self.diagnostics;
        let (points, repair) = self.state_points()?;
        diagnostics.state_covariance.record(repair);
        // [E (4.7)]: F(χ^x) + χ^w.
        let mut states = propagate::<M, NX, NU, NZ, S>(model, &points, input, time_step);
        add_block::<NX, S, L>(&mut states, &self.settings.process_noise_factor, NX, self.weights.spread);
        let centred = CentredPoints::new(&states, &self.weights);
        // [E (4.7)]
        let state = centred.mean();
        let covariance = centred.covariance(&self.weights);
        check_finite_result("augmented UKF prediction", &state, &covariance)?;
        diagnostics.predictions += 1;
        self.prior = Some(states);
        self.state = state;
        self.covariance = covariance;
        self.diagnostics = diagnostics;
        Ok(())
    }

    /// Measurement update from the sigma points of the preceding time update (or, with none
    /// before it, from sigma points of the current estimate without process noise).
    ///
    /// # Equations
    /// ```text
    /// Z_i   = h(χ^x_{i,k|k−1}) + χ^v_{i,k−1}                    [E (4.7)], additive noise
    /// ẑ⁻    = Σ W^m_i Z_i                                      [E (4.7)]
    /// P_zz  = Σ W^c_i (Z_i − ẑ⁻)(Z_i − ẑ⁻)ᵀ                       [E (4.8)], R enters through χ^v
    /// P_xz  = Σ W^c_i (χ^x_i − x̂⁻)(Z_i − ẑ⁻)ᵀ                    [E (4.8)]
    /// K     = P_xz P_zz⁻¹,  x̂ = x̂⁻ + K (z − ẑ⁻),  P = P⁻ − K P_zz Kᵀ   [E (4.8)]
    /// ```
    /// Missing components: rows of `Z_i − ẑ⁻` and of the innovation zeroed, and the identity
    /// added to `P_zz` in their rows.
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
        let drawn;
        let prior = match &self.prior {
            Some(prior) => prior,
            None => {
                let (points, repair) = self.state_points()?;
                diagnostics.state_covariance.record(repair);
                drawn = points;
                &drawn
            }
        };
        // [E (4.7)]: h(χ^x) + χ^v.
        let mut measurements = transform(prior, |x| model.measure(x));
        add_block::<NZ, S, L>(&mut measurements, &self.settings.measurement_noise_factor, 2 * NX, self.weights.spread);
        let (posterior, report) = unscented_update(
            &self.state,
            &self.covariance,
            prior,
            &measurements,
            measurement,
            mask,
            None,
            &self.weights,
            &self.settings.settings,
            &mut gate_memory,
            &mut diagnostics,
        )?;
        if let Some((state, covariance)) = posterior {
            self.state = state;
            self.covariance = covariance;
        }
        self.prior = None;
        self.diagnostics = diagnostics;
        self.gate_memory = gate_memory;
        Ok(report)
    }

    /// Output moments through the state parts of the augmented sigma points of the current
    /// estimate (the set the next time update would draw, weights for dimension `L`).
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
        let (points, repair) = self.state_points()?;
        output_moments_of(model, input, &points, &self.weights, repair)
    }

    /// `ȳ = Σ W^m_i g(χ^x_i, u)` `[E (4.1)-(4.3)]`.
    fn output_mean<O: Outputs<NX, NU, NY>, const NY: usize>(
        &self,
        model: &O,
        input: &SVector<f64, NU>,
    ) -> Result<(SVector<f64, NY>, Option<Repair>), Error> {
        require_finite_vector("input u", input)?;
        let (points, repair) = self.state_points()?;
        output_mean_of(model, input, &points, &self.weights, repair)
    }
}

impl<const NX: usize, const NZ: usize, const L: usize, const S: usize> Estimate<NX>
    for AugmentedUnscentedKalmanFilter<NX, NZ, L, S>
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

    fn set_estimate(&mut self, state: &SVector<f64, NX>, covariance: &SMatrix<f64, NX, NX>) -> Result<(), Error> {
        require_finite_vector("state estimate", state)?;
        require_finite_and_symmetric("state covariance", covariance)?;
        self.state = *state;
        self.covariance = symmetrise(covariance);
        self.prior = None;
        Ok(())
    }
}
