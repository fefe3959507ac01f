//! The extended Kalman filter `[E (3.3)-(3.4)]` with the exact Jacobian of the discrete RK4
//! map `[docs/fivebar.md, errata 5 and 6]` and the Joseph-form covariance update; and the
//! iterated EKF, whose update relinearises the measurement at its own estimate (Gauss–Newton
//! on the update's MAP cost; Bell & Cathey 1993).

use std::sync::Arc;

use nalgebra::{SMatrix, SVector};

use crate::error::{Error, EstimationError};
use crate::estimate::engine::square_roots;
use crate::estimate::measurement::{
    Correction, GateMemory, MeasurementMask, UpdateReport, correction, covariance_times_transpose, each_gain_column,
    sensitivity_times, sensitivity_times_diagonal,
};
use crate::estimate::repair::Repair;
use crate::estimate::settings::{FilterSettings, ValidatedSettings};
use crate::estimate::sigma_points::Moments;
use crate::estimate::symmetric::{
    propagate_covariance, require_finite_and_symmetric, require_finite_vector, symmetrise,
};
use crate::estimate::{
    Deviations, Diagnostics, Estimate, Filter, check_finite_result, check_finite_vector_result,
    check_prediction_arguments,
};
use crate::integrate::measurement_jacobian;
use crate::model::{Model, Outputs};

/// Extended Kalman filter of `NX` states and `NZ` measurements, noise additive (W = V = I in
/// (3.3)-(3.4)).
#[derive(Debug, Clone, PartialEq)]
pub struct ExtendedKalmanFilter<const NX: usize, const NZ: usize> {
    settings: Arc<ValidatedSettings<NX, NZ>>,
    iteration: Iteration,
    state: SVector<f64, NX>,
    covariance: SMatrix<f64, NX, NX>,
    diagnostics: Diagnostics,
    gate_memory: GateMemory<NZ>,
    cross: SMatrix<f64, NX, NX>,
    keep_cross: bool,
}

impl<const NX: usize, const NZ: usize> ExtendedKalmanFilter<NX, NZ> {
    /// A filter at `(x̂₀, P₀)` of `settings`, which are validated here once.
    ///
    /// # Errors
    /// an error of kind [`ErrorKind::Input`](crate::error::ErrorKind::Input) naming the quantity, the index and the value: a non-finite entry, an
    /// asymmetric covariance, P₀ or R not positive definite, Q not positive semi-definite, or
    /// invalid repair-policy parameters.
    pub fn new(settings: FilterSettings<NX, NZ>) -> Result<Self, Error> {
        let settings = Arc::new(ValidatedSettings::new(&settings)?);
        Ok(Self {
            iteration: Iteration::ONCE,
            state: settings.settings.initial_state,
            covariance: settings.settings.initial_covariance,
            settings,
            diagnostics: Diagnostics::default(),
            gate_memory: GateMemory::default(),
            cross: SMatrix::zeros(),
            keep_cross: false,
        })
    }

    /// The iterated EKF at `(x̂₀, P₀)` of `settings`: each update relinearises the measurement
    /// at its own estimate, at most `iteration.max_iterations` times (1: the EKF).
    ///
    /// # Errors
    /// As [`ExtendedKalmanFilter::new`]; [`EstimationError::Input`] for no iteration or a
    /// tolerance that is not a positive number.
    pub fn iterated(settings: FilterSettings<NX, NZ>, iteration: Iteration) -> Result<Self, Error> {
        if iteration.max_iterations == 0 || !(iteration.tolerance > 0.0 && iteration.tolerance.is_finite()) {
            return Err(EstimationError::Input(format!(
                "iterated EKF: {} iterations at most, tolerance {}: need at least 1 and a positive tolerance",
                iteration.max_iterations, iteration.tolerance
            ))
            .into());
        }
        Ok(Self { iteration, ..Self::new(settings)? })
    }

    /// The update of the prior `(x̂⁻, P⁻)` by `innovation` through the (masked) `sensitivity`
    /// with the masked noise R' `[E (3.4)]`:
    ///
    /// ```text
    /// C = P⁻ Hᵀ,  S = H C + R',  K = C S⁻¹,  x̂ = x̂⁻ + K ν
    /// P = (I − K H) P⁻ (I − K H)ᵀ + K R' Kᵀ = P⁻ − K Cᵀ − C Kᵀ + K S Kᵀ = P⁻ + (X + Xᵀ),
    /// X = (½ K S − C) Kᵀ
    /// ```
    ///
    /// The Joseph form multiplied out holds for any K, so a gain from a repaired S still gets
    /// its true covariance, at one `NX × NX` product over the used measurements. `X + Xᵀ` is
    /// symmetric to the last bit, and so is `P⁻` (symmetrised by the prediction or by
    /// [`Estimate::set_estimate`]), hence `P` too.
    fn corrected(
        &self,
        sensitivity: &SMatrix<f64, NZ, NX>,
        innovation: &SVector<f64, NZ>,
        noise: &SMatrix<f64, NZ, NZ>,
        mask: &MeasurementMask<NZ>,
        diagnostics: &mut Diagnostics,
    ) -> Result<(SVector<f64, NX>, SMatrix<f64, NX, NX>, Correction<NX, NZ>), Error> {
        let cross = covariance_times_transpose(&self.covariance, sensitivity);
        let mut innovation_covariance = sensitivity_times(sensitivity, &cross);
        innovation_covariance += noise;
        let gain =
            correction(&cross, &innovation_covariance, innovation, &mask.available, &self.settings.settings.repair)?;
        diagnostics.innovation_covariance.record(gain.repair);
        let state = self.state + gain.gain * innovation;
        let spread = joseph_spread(&gain.gain, &innovation_covariance, &cross, &mask.available);
        // In place, as (Xᵀ + X) + P⁻: entries (i, j) and (j, i) add the same two numbers.
        let mut covariance = spread.transpose();
        covariance += spread;
        covariance += self.covariance;
        Ok((state, covariance, gain))
    }

    /// The iterated EKF's update with the measurement linearised at `at` (Bell & Cathey 1993):
    /// `H_i = ∂h/∂x (x_i)`, `ν_i = z − h(x_i) − H_i (x̂⁻ − x_i)`, then [`Self::corrected`], with
    /// the components of `mask` (the gate's choice at the prior).
    fn relinearised<M: Model<NX, NU, NZ>, const NU: usize>(
        &self,
        model: &M,
        mask: &MeasurementMask<NZ>,
        measurement: &SVector<f64, NZ>,
        at: &SVector<f64, NX>,
        noise: &SMatrix<f64, NZ, NZ>,
        diagnostics: &mut Diagnostics,
    ) -> Result<(SVector<f64, NX>, SMatrix<f64, NX, NX>), Error> {
        let (predicted, mut sensitivity) = measurement_jacobian::<M, NX, NU, NZ>(model, at);
        let mut innovation = measurement - predicted - sensitivity * (self.state - at);
        mask.zero_missing(&mut innovation);
        mask.zero_missing_rows(&mut sensitivity);
        let (state, covariance, _) = self.corrected(&sensitivity, &innovation, noise, mask, diagnostics)?;
        Ok((state, covariance))
    }

    /// What both [`Filter::output_moments`] and [`Filter::output_deviations`] are made of: the
    /// outputs, their Jacobian `G` and the cross-covariance `P Gᵀ` at the estimate.
    fn linearised_outputs<O: Outputs<NX, NU, NY>, const NU: usize, const NY: usize>(
        &self,
        model: &O,
        input: &SVector<f64, NU>,
    ) -> Result<LinearisedOutputs<NX, NY>, Error> {
        require_finite_vector("input u", input)?;
        let (mean, sensitivity) = model.output_jacobian(&self.state, input);
        let cross = covariance_times_transpose(&self.covariance, &sensitivity);
        Ok(LinearisedOutputs { mean, sensitivity, cross })
    }
}

/// `X = (½ K S − C) Kᵀ` of [`ExtendedKalmanFilter::corrected`], summed over the used columns
/// of `K` alone (those of missing or rejected measurements are zero): `m` rank-one updates for
/// `m` used measurements.
fn joseph_spread<const NX: usize, const NZ: usize>(
    gain: &SMatrix<f64, NX, NZ>,
    innovation_covariance: &SMatrix<f64, NZ, NZ>,
    cross: &SMatrix<f64, NX, NZ>,
    available: &[bool; NZ],
) -> SMatrix<f64, NX, NX> {
    let mut spread = SMatrix::<f64, NX, NX>::zeros();
    each_gain_column(gain, innovation_covariance, available, |a, product| {
        spread.ger(1.0, &(product * 0.5 - cross.column(a)), &gain.column(a), 1.0);
    });
    spread
}

/// The outputs `g(x̂, u)`, their Jacobian `G` and the cross-covariance `P Gᵀ`.
struct LinearisedOutputs<const NX: usize, const NY: usize> {
    mean: SVector<f64, NY>,
    sensitivity: SMatrix<f64, NY, NX>,
    cross: SMatrix<f64, NX, NY>,
}

/// How the iterated EKF iterates its update: at most `max_iterations` linearisations, stopping
/// when a step moves no state by more than `tolerance` of its prior standard deviation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Iteration {
    /// Linearisations per update, at least 1.
    pub max_iterations: usize,
    /// The stopping rule: `max_j |Δx_j| / sqrt(P⁻_jj) < tolerance`.
    pub tolerance: f64,
}

impl Iteration {
    /// One linearisation, at the prior: the EKF.
    pub const ONCE: Iteration = Iteration { max_iterations: 1, tolerance: 1.0 };
    /// The `iekf` of the registry: up to 10 linearisations, until no state moves by more than
    /// 10⁻⁸ of its prior standard deviation.
    pub const DEFAULT: Iteration = Iteration { max_iterations: 10, tolerance: 1e-8 };
}

impl<const NX: usize, const NU: usize, const NZ: usize> Filter<NX, NU, NZ> for ExtendedKalmanFilter<NX, NZ> {
    fn settings(&self) -> &FilterSettings<NX, NZ> {
        &self.settings.settings
    }

    /// Time update.
    ///
    /// # Equations
    /// ```text
    /// x̂⁻_k = F(x̂_{k−1}, u)                       [E (3.3)], [docs/fivebar.md, erratum 6]
    /// A_k  = ∂F/∂x (x̂_{k−1}, u)                  [docs/fivebar.md, erratum 5]
    /// P⁻_k = A_k P_{k−1} A_kᵀ + Q Δt / T          [E (3.3)], W = I, T the noise period
    /// ```
    /// `F` is one RK4 step over `time_step`; `A_k` its exact Jacobian by forward-mode automatic
    /// differentiation, not the Jacobian of the continuous right-hand side.
    fn predict<M: Model<NX, NU, NZ>>(
        &mut self,
        model: &M,
        input: &SVector<f64, NU>,
        time_step: f64,
    ) -> Result<(), Error> {
        check_prediction_arguments(input, time_step)?;
        // [E (3.3)], [docs/fivebar.md, errata 5 and 6]: the a posteriori estimate through the RK4 map.
        let (state, transition) = model.transition_jacobian(&self.state, input, time_step);
        // [E (3.3)]
        let noise = self.settings.settings.process_noise * self.settings.process_noise_scale(time_step);
        let covariance = propagate_covariance(&transition, &self.covariance, M::DRIVING_STATES) + noise;
        check_finite_result("EKF prediction", &state, &covariance)?;
        if self.keep_cross {
            // Cov(x_{k−1}, A x_{k−1} + w) = P Aᵀ, for the smoother.
            self.cross = self.covariance * transition.transpose();
        }
        self.state = state;
        self.covariance = covariance;
        self.diagnostics.predictions += 1;
        Ok(())
    }

    /// Measurement update.
    ///
    /// # Equations
    /// ```text
    /// H_k  = ∂h/∂x (x̂⁻_k), missing rows zeroed            [E (3.4)], V = I
    /// ν    = z_k − h(x̂⁻_k), missing entries zeroed         [E (3.4)]
    /// R'   = R, missing rows and columns of the identity
    /// S    = H_k P⁻_k H_kᵀ + R'                             [E (3.4)]
    /// K_k  = P⁻_k H_kᵀ S⁻¹                                  [E (3.4)]
    /// x̂_k  = x̂⁻_k + K_k ν                                   [E (3.4)]
    /// P_k  = (I − K_k H_k) P⁻_k (I − K_k H_k)ᵀ + K_k R' K_kᵀ   Joseph form of [E (3.4)]
    ///      = P⁻_k + (X + Xᵀ),   X = (½ K_k S − C) K_kᵀ,   C = P⁻_k H_kᵀ, as computed
    /// NIS  = νᵀ S⁻¹ ν
    /// ```
    /// The Joseph form equals (3.4)'s `(I − K H) P⁻` for the optimal gain and holds for any
    /// gain, so after a repaired `S` the covariance is still that of the estimate made.
    fn update<M: Model<NX, NU, NZ>>(
        &mut self,
        model: &M,
        measurement: &SVector<f64, NZ>,
    ) -> Result<UpdateReport<NZ>, Error> {
        let mut mask = MeasurementMask::of(measurement)?;
        if mask.rows == 0 {
            self.diagnostics.skipped_updates += 1;
            return Ok(UpdateReport::skipped(0));
        }
        // [E (3.4)]
        let (predicted, mut sensitivity) = measurement_jacobian::<M, NX, NU, NZ>(model, &self.state);
        let mut innovation = measurement - predicted;
        let mut diagnostics = self.diagnostics;
        let mut gate_memory = self.gate_memory;
        let rejected = match &self.settings.settings.innovation_gate {
            Some(gate) => {
                let cross = covariance_times_transpose(&self.covariance, &sensitivity);
                let variances = sensitivity_times_diagonal(&sensitivity, &cross)
                    + self.settings.settings.measurement_noise.diagonal();
                diagnostics.record_gate(mask.gate(&innovation, &variances, gate, &mut gate_memory))
            }
            None => 0,
        };
        if mask.rows == 0 {
            diagnostics.skipped_updates += 1;
            self.diagnostics = diagnostics;
            self.gate_memory = gate_memory;
            return Ok(UpdateReport::skipped(rejected));
        }
        mask.zero_missing(&mut innovation);
        mask.zero_missing_rows(&mut sensitivity);
        let noise = mask.masked_noise(&self.settings.settings.measurement_noise);
        // [E (3.4)]
        let (mut state, mut covariance, gain) =
            self.corrected(&sensitivity, &innovation, &noise, &mask, &mut diagnostics)?;
        for _ in 1..self.iteration.max_iterations {
            let (next_state, next_covariance) =
                self.relinearised(model, &mask, measurement, &state, &noise, &mut diagnostics)?;
            let step = (next_state - state).component_div(&self.covariance.diagonal().map(f64::sqrt)).amax();
            (state, covariance) = (next_state, next_covariance);
            if step < self.iteration.tolerance {
                break;
            }
        }
        check_finite_result("EKF update", &state, &covariance)?;
        diagnostics.updates += 1;
        self.state = state;
        self.covariance = covariance;
        self.diagnostics = diagnostics;
        self.gate_memory = gate_memory;
        Ok(UpdateReport {
            innovation: mask.report_vector(&innovation),
            innovation_covariance: mask.report_matrix(&gain.innovation_covariance),
            normalised_innovation_squared: gain.normalised_innovation_squared,
            log_determinant: gain.log_determinant,
            rows_used: mask.rows,
            rejected,
        })
    }

    /// Output moments by linearisation.
    ///
    /// # Equations
    /// ```text
    /// ȳ   = g(x̂, u)
    /// P_y = G P Gᵀ,   G = ∂g/∂x (x̂, u) ([`Outputs::output_jacobian`]: automatic
    ///                 differentiation unless the model supplies it)
    /// ```
    fn output_moments<O: Outputs<NX, NU, NY>, const NY: usize>(
        &self,
        model: &O,
        input: &SVector<f64, NU>,
    ) -> Result<Moments<NY>, Error> {
        let LinearisedOutputs { mean, sensitivity, cross } = self.linearised_outputs(model, input)?;
        let covariance = sensitivity_times(&sensitivity, &cross);
        check_finite_result("EKF output moments", &mean, &covariance)?;
        Ok(Moments { mean, covariance, repair: None })
    }

    /// [`Filter::output_moments`]' mean and standard deviations without the off-diagonal of
    /// `G P Gᵀ`: `P_y,ii = gᵢᵀ (P Gᵀ)ᵢ`, summed as there, so the same numbers (49 sums instead
    /// of 49² on an elastic 7-joint arm).
    fn output_deviations<O: Outputs<NX, NU, NY>, const NY: usize>(
        &self,
        model: &O,
        input: &SVector<f64, NU>,
    ) -> Result<Deviations<NY>, Error> {
        let LinearisedOutputs { mean, sensitivity, cross } = self.linearised_outputs(model, input)?;
        let variances = sensitivity_times_diagonal(&sensitivity, &cross);
        check_finite_vector_result("EKF output moments", "output", &mean)?;
        check_finite_vector_result("EKF output moments", "output variance", &variances)?;
        Ok(Deviations { mean, standard_deviations: square_roots(&variances), repair: None })
    }

    /// `ȳ = g(x̂, u)`.
    fn output_mean<O: Outputs<NX, NU, NY>, const NY: usize>(
        &self,
        model: &O,
        input: &SVector<f64, NU>,
    ) -> Result<(SVector<f64, NY>, Option<Repair>), Error> {
        require_finite_vector("input u", input)?;
        let mean = model.outputs(&self.state, input);
        check_finite_vector_result("EKF output mean", "output", &mean)?;
        Ok((mean, None))
    }
}

impl<const NX: usize, const NZ: usize> Estimate<NX> for ExtendedKalmanFilter<NX, NZ> {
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
