//! What every filter is configured with: initial estimate, noise covariances, repair policy.
//! Validated once, when a filter is built; steps never re-check it.

use nalgebra::{SMatrix, SVector};

use crate::error::{Error, EstimationError};
use crate::estimate::measurement::InnovationGate;
use crate::estimate::repair::RepairPolicy;
use crate::estimate::symmetric::{Definiteness, require_finite_vector, square_root, validate_covariance};

/// Settings shared by all filters, with additive noise in discrete time
/// `x_k = F(x_{k−1}, u) + w`, `z_k = h(x_k) + v` `[docs/fivebar.md, filter settings]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FilterSettings<const NX: usize, const NZ: usize> {
    /// Initial state estimate x̂₀, at the time of the first measurement row.
    pub initial_state: SVector<f64, NX>,
    /// Initial state covariance P₀: symmetric positive definite.
    pub initial_covariance: SMatrix<f64, NX, NX>,
    /// Process noise covariance Q of `w` over [`FilterSettings::process_noise_period`] (per
    /// filter step if that is `None`): symmetric positive semi-definite.
    pub process_noise: SMatrix<f64, NX, NX>,
    /// Measurement noise covariance R of `v`: symmetric positive definite.
    pub measurement_noise: SMatrix<f64, NZ, NZ>,
    /// What to do when a covariance cannot be factorised.
    pub repair: RepairPolicy,
    /// Innovation gate: a component whose normalised innovation `ν_i² / S_ii` exceeds its χ²
    /// threshold is rejected as an outlier and treated as missing; `None` gates nothing.
    pub innovation_gate: Option<InnovationGate>,
    /// The time T (s) that Q is the process noise of: a step of Δt adds `Q Δt / T`, the first
    /// order discretisation of the continuous-time density `Q / T`, so that a dropped row (a
    /// step of 2T) adds twice the noise of one step. `None`: Q per step, whatever its length.
    pub process_noise_period: Option<f64>,
}

impl<const NX: usize, const NZ: usize> FilterSettings<NX, NZ> {
    /// Settings with the default repair policy ([`RepairPolicy::jitter`]).
    pub fn new(
        initial_state: SVector<f64, NX>,
        initial_covariance: SMatrix<f64, NX, NX>,
        process_noise: SMatrix<f64, NX, NX>,
        measurement_noise: SMatrix<f64, NZ, NZ>,
    ) -> Self {
        Self {
            initial_state,
            initial_covariance,
            process_noise,
            measurement_noise,
            repair: RepairPolicy::default(),
            innovation_gate: None,
            process_noise_period: None,
        }
    }

    /// The same settings with another repair policy.
    #[must_use]
    pub fn with_repair(self, repair: RepairPolicy) -> Self {
        Self { repair, ..self }
    }

    /// The same settings with Q over `period` seconds (`None`: Q per step).
    #[must_use]
    pub fn with_process_noise_period(self, period: Option<f64>) -> Self {
        Self { process_noise_period: period, ..self }
    }

    /// The same settings with an innovation gate (`None`: no gate).
    #[must_use]
    pub fn with_innovation_gate(self, gate: Option<InnovationGate>) -> Self {
        Self { innovation_gate: gate, ..self }
    }
}

/// Settings after validation, with the factors the unscented filters reuse every step. The
/// filters hold them behind an `Arc`: they never change after construction, and the engine
/// copies its filter at every step (to commit it only if the whole step succeeds), which would
/// otherwise copy these matrices too (39 kB on the elastic Panda, NX = 28, NZ = 35).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct ValidatedSettings<const NX: usize, const NZ: usize> {
    /// The settings, covariances symmetrised.
    pub settings: FilterSettings<NX, NZ>,
    /// `F Fᵀ = Q`.
    pub process_noise_factor: SMatrix<f64, NX, NX>,
    /// `F Fᵀ = R`.
    pub measurement_noise_factor: SMatrix<f64, NZ, NZ>,
}

impl<const NX: usize, const NZ: usize> ValidatedSettings<NX, NZ> {
    /// The factor `Δt / T` of Q for a step of `time_step` (1 without a period).
    pub fn process_noise_scale(&self, time_step: f64) -> f64 {
        self.settings.process_noise_period.map_or(1.0, |period| time_step / period)
    }

    pub fn new(settings: &FilterSettings<NX, NZ>) -> Result<Self, Error> {
        const { assert!(NX > 0 && NZ > 0, "a filter needs at least one state and one measurement") };
        require_finite_vector("initial state x0", &settings.initial_state)?;
        let initial_covariance =
            validate_covariance("initial covariance P0", &settings.initial_covariance, Definiteness::Positive)?;
        let process_noise =
            validate_covariance("process noise covariance Q", &settings.process_noise, Definiteness::SemiPositive)?;
        let measurement_noise =
            validate_covariance("measurement noise covariance R", &settings.measurement_noise, Definiteness::Positive)?;
        settings.repair.validate()?;
        if let Some(period) = settings.process_noise_period {
            if !(period.is_finite() && period > 0.0) {
                return Err(EstimationError::Input(format!(
                    "process noise period = {period} s: must be a positive time (the period Q is the noise of)"
                ))
                .into());
            }
        }
        if let Some(gate) = settings.innovation_gate {
            if !(gate.threshold.is_finite() && gate.threshold > 0.0) {
                return Err(EstimationError::Input(format!(
                    "innovation gate threshold = {}: must be a positive chi-square value",
                    gate.threshold
                ))
                .into());
            }
        }
        Ok(Self {
            settings: FilterSettings {
                initial_state: settings.initial_state,
                initial_covariance,
                process_noise,
                measurement_noise,
                repair: settings.repair,
                innovation_gate: settings.innovation_gate,
                process_noise_period: settings.process_noise_period,
            },
            process_noise_factor: square_root(&process_noise),
            measurement_noise_factor: square_root(&measurement_noise),
        })
    }
}
