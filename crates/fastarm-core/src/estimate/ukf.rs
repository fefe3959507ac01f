//! The paper's augmented scaled unscented Kalman filter (`ukf`) `[E (4.5)-(4.9)]`: the state
//! is augmented with the process and measurement noise, `L = NX + NX + NZ`, and one sigma set
//! serves both the time and the measurement update.
//!
//! Stable Rust cannot write `2 L + 1` in a type, so the augmented dimension `L` and the
//! sigma-point count `S` are extra const parameters, checked at compile time when a filter is
//! built; the registry ([`crate::estimate::registry`]) spells them out for every model.

use std::sync::Arc;

use nalgebra::{SMatrix, SVector};

use crate::error::Error;
use crate::estimate::measurement::{GateMemory, MeasurementMask, UpdateReport};
use crate::estimate::repair::{Repair, factorise};
use crate::estimate::settings::{FilterSettings, ValidatedSettings};
use crate::estimate::sigma_points::{CentredPoints, Moments, SigmaWeights, UnscentedScaling, add_block, transform};
use crate::estimate::symmetric::{require_finite_and_symmetric, require_finite_vector, symmetrise};
use crate::estimate::unscented::{output_mean_of, output_moments_of, propagate, unscented_update};
use crate::estimate::{Diagnostics, Estimate, Filter, check_finite_result, check_prediction_arguments};
use crate::model::{Model, Outputs};

/// Augmented unscented Kalman filter `[E (4.5)-(4.9)]` of `NX` states and `NZ` measurements,
/// augmented dimension `L = 2 NX + NZ` and `S = 2 L + 1` sigma points.
#[derive(Debug, Clone, PartialEq)]
pub struct UnscentedKalmanFilter<const NX: usize, const NZ: usize, const L: usize, const S: usize> {
    settings: Arc<ValidatedSettings<NX, NZ>>,
    scaling: UnscentedScaling,
    weights: SigmaWeights,
    state: SVector<f64, NX>,
    covariance: SMatrix<f64, NX, NX>,
    diagnostics: Diagnostics,
    gate_memory: GateMemory<NZ>,
    cross: SMatrix<f64, NX, NX>,
    keep_cross: bool,
    /// The state parts `χ^x_{k|k−1}` of the sigma points a time update propagated, for the
    /// measurement update after it `[E (4.7)]`.
    prior: Option<SMatrix<f64, NX, S>>,
}

impl<const NX: usize, const NZ: usize, const L: usize, const S: usize> UnscentedKalmanFilter<NX, NZ, L, S> {
    const SIZES_AGREE: () =
        assert!(L == 2 * NX + NZ && S == 2 * L + 1, "the augmented UKF has L = 2 NX + NZ and S = 2 L + 1 sigma points");

    /// A filter at `(x̂₀, P₀)` of `settings` with the scaling `scaling`, validated here once;
    /// the augmented initial estimate is `x̂₀^a = (x̂₀, 0, 0)`, `P₀^a = blockdiag(P₀, Q, R)`
    /// `[E (4.5)]`.
    ///
    /// # Errors
    /// As [`crate::estimate::AdditiveUnscentedKalmanFilter::new`]; κ is checked against `L`.
    pub fn new(settings: FilterSettings<NX, NZ>, scaling: UnscentedScaling) -> Result<Self, Error> {
        let () = Self::SIZES_AGREE;
        let settings = Arc::new(ValidatedSettings::new(&settings)?);
        let weights = scaling.weights(L)?;
        Ok(Self {
            state: settings.settings.initial_state,
            covariance: settings.settings.initial_covariance,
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
    for UnscentedKalmanFilter<NX, NZ, L, S>
{
    fn settings(&self) -> &FilterSettings<NX, NZ> {
        &self.settings.settings
    }

    /// Time update; keeps the propagated sigma points for the measurement update.
    ///
    /// # Equations
    /// ```text
    /// χ^a_{k−1}   = [x̂^a, x̂^a + γ √P^a, x̂^a − γ √P^a]            [E (4.6)], x̂^a = (x̂, 0, 0),
    ///                                                            P^a = blockdiag(P, Q Δt/T, R) [E (4.5)]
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
        // √(Q Δt / T): the noise points scaled with the step.
        let factor = self.settings.process_noise_factor * self.settings.process_noise_scale(time_step).sqrt();
        add_block::<NX, S, L>(&mut states, &factor, NX, self.weights.spread);
        let centred = CentredPoints::new(&states, &self.weights);
        // [E (4.7)]
        let state = centred.mean();
        let covariance = centred.covariance(&self.weights);
        check_finite_result("augmented UKF prediction", &state, &covariance)?;
        if self.keep_cross {
            // Σ W^c (χ^x_i − x̂)(χ_{i,k|k−1} − x̂⁻)ᵀ, for the smoother (Särkkä 2008); the
            // noise points leave χ^x at its mean and add nothing.
            self.cross = CentredPoints::new(&points, &self.weights).cross_covariance(&centred, &self.weights);
        }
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
    for UnscentedKalmanFilter<NX, NZ, L, S>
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

    fn set_estimate(&mut self, state: &SVector<f64, NX>, covariance: &SMatrix<f64, NX, NX>) -> Result<(), Error> {
        require_finite_vector("state estimate", state)?;
        require_finite_and_symmetric("state covariance", covariance)?;
        self.state = *state;
        self.covariance = symmetrise(covariance);
        self.prior = None;
        Ok(())
    }
}
