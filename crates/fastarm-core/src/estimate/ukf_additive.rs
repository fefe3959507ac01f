//! The additive-noise scaled unscented Kalman filter (`ukf-additive`), `L = NX`: Q is added to
//! the propagated covariance and the sigma points are drawn again from `(x̂⁻, P⁻)` before the
//! update, as FilterPy does `[E 4]`.
//!
//! Stable Rust cannot write `2 NX + 1` in a type, so the sigma-point count `S` is an extra
//! const parameter, checked at compile time when a filter is built; the registry
//! ([`crate::estimate::registry`]) spells it out for every model.

use std::sync::Arc;

use nalgebra::{SMatrix, SVector};

use crate::error::Error;
use crate::estimate::measurement::{GateMemory, MeasurementMask, UpdateReport};
use crate::estimate::repair::Repair;
use crate::estimate::settings::{FilterSettings, ValidatedSettings};
use crate::estimate::sigma_points::{CentredPoints, Moments, SigmaWeights, UnscentedScaling, transform};
use crate::estimate::symmetric::{require_finite_and_symmetric, require_finite_vector, symmetrise};
use crate::estimate::unscented::{output_mean_of, output_moments_of, propagate, state_sigma_points, unscented_update};
use crate::estimate::{Diagnostics, Estimate, Filter, check_finite_result, check_prediction_arguments};
use crate::model::{Model, Outputs};

/// Additive-noise unscented Kalman filter of `NX` states and `NZ` measurements with
/// `S = 2 NX + 1` sigma points.
#[derive(Debug, Clone, PartialEq)]
pub struct AdditiveUnscentedKalmanFilter<const NX: usize, const NZ: usize, const S: usize> {
    settings: Arc<ValidatedSettings<NX, NZ>>,
    scaling: UnscentedScaling,
    weights: SigmaWeights,
    state: SVector<f64, NX>,
    covariance: SMatrix<f64, NX, NX>,
    diagnostics: Diagnostics,
    gate_memory: GateMemory<NZ>,
    cross: SMatrix<f64, NX, NX>,
    keep_cross: bool,
}

impl<const NX: usize, const NZ: usize, const S: usize> AdditiveUnscentedKalmanFilter<NX, NZ, S> {
    const SIZES_AGREE: () = assert!(S == 2 * NX + 1, "the additive UKF has S = 2 NX + 1 sigma points");

    /// A filter at `(x̂₀, P₀)` of `settings` with the scaling `scaling`, both validated here
    /// once.
    ///
    /// # Errors
    /// an error of kind [`ErrorKind::Input`](crate::error::ErrorKind::Input) naming the quantity, the index and the value (see
    /// [`crate::estimate::ExtendedKalmanFilter::new`]), or an invalid α, β, κ.
    pub fn new(settings: FilterSettings<NX, NZ>, scaling: UnscentedScaling) -> Result<Self, Error> {
        let () = Self::SIZES_AGREE;
        let settings = Arc::new(ValidatedSettings::new(&settings)?);
        let weights = scaling.weights(NX)?;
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
}

impl<const NX: usize, const NU: usize, const NZ: usize, const S: usize> Filter<NX, NU, NZ>
    for AdditiveUnscentedKalmanFilter<NX, NZ, S>
{
    fn settings(&self) -> &FilterSettings<NX, NZ> {
        &self.settings.settings
    }

    /// Time update.
    ///
    /// # Equations
    /// ```text
    /// χ_{k−1}  = [x̂, x̂ + γ √P, x̂ − γ √P]                 [E (4.1)], L = NX
    /// χ_i⁻     = F(χ_{i,k−1}, u)                         [E (4.2)]
    /// x̂⁻       = Σ W^m_i χ_i⁻                             [E (4.3)], relative to χ_0⁻
    /// P⁻       = Σ W^c_i (χ_i⁻ − x̂⁻)(χ_i⁻ − x̂⁻)ᵀ + Q Δt/T [E (4.3)], additive noise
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
        let noise = self.settings.settings.process_noise * self.settings.process_noise_scale(time_step);
        let covariance = symmetrise(&(propagated.covariance(&self.weights) + noise));
        check_finite_result("UKF prediction", &state, &covariance)?;
        if self.keep_cross {
            // Σ W^c (χ_i − x̂)(F(χ_i) − x̂⁻)ᵀ, for the smoother (Särkkä 2008).
            self.cross = CentredPoints::new(&points, &self.weights).cross_covariance(&propagated, &self.weights);
        }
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

impl<const NX: usize, const NZ: usize, const S: usize> Estimate<NX> for AdditiveUnscentedKalmanFilter<NX, NZ, S> {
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
        Ok(())
    }
}
