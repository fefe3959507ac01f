//! The five-bar filters: type aliases with the sigma-point counts spelled out, and the paper's
//! filter settings `[E (3.6)-(3.8), 4.2]`, `[spec fivebar, filter settings]`.
//!
//! The consistent 8-state formulation has no settings in the paper; it takes the first eight
//! diagonal entries of the paper's x₀, P₀ and Q (the physical states), and the same R.

use nalgebra::{SMatrix, SVector};

use crate::estimate::ekf::ExtendedKalmanFilter;
use crate::estimate::settings::FilterSettings;
use crate::estimate::ukf::{AugmentedUnscentedKalmanFilter, UnscentedKalmanFilter};
use crate::scenarios::fivebar_paper as paper;

/// EKF on the paper's 12-state model.
pub type PaperExtendedKalmanFilter = ExtendedKalmanFilter<12, 4>;
/// Additive UKF on the paper's 12-state model: `S = 2·12 + 1 = 25`.
pub type PaperUnscentedKalmanFilter = UnscentedKalmanFilter<12, 4, 25>;
/// Augmented UKF on the paper's 12-state model: `L = 12 + 12 + 4 = 28`, `S = 57` `[E (4.9)]`.
pub type PaperAugmentedUnscentedKalmanFilter = AugmentedUnscentedKalmanFilter<12, 4, 28, 57>;
/// EKF on the consistent 8-state model.
pub type ConsistentExtendedKalmanFilter = ExtendedKalmanFilter<8, 4>;
/// Additive UKF on the consistent 8-state model: `S = 17`.
pub type ConsistentUnscentedKalmanFilter = UnscentedKalmanFilter<8, 4, 17>;
/// Augmented UKF on the consistent 8-state model: `L = 8 + 8 + 4 = 20`, `S = 41`.
pub type ConsistentAugmentedUnscentedKalmanFilter = AugmentedUnscentedKalmanFilter<8, 4, 20, 41>;

/// The paper's x₀, P₀, Q and R for the 12-state model, default repair policy.
pub fn paper_settings() -> FilterSettings<12, 4> {
    FilterSettings::new(
        SVector::from(paper::INITIAL_STATE),
        SMatrix::from_diagonal(&SVector::from(paper::INITIAL_COVARIANCE)),
        SMatrix::from_diagonal(&SVector::from(paper::PROCESS_NOISE)),
        SMatrix::from_diagonal(&SVector::from(paper::MEASUREMENT_NOISE)),
    )
}

/// The paper's settings restricted to the 8 physical states (module docs).
pub fn consistent_settings() -> FilterSettings<8, 4> {
    let paper = paper_settings();
    FilterSettings::new(
        paper.initial_state.fixed_rows::<8>(0).into_owned(),
        paper.initial_covariance.fixed_view::<8, 8>(0, 0).into_owned(),
        paper.process_noise.fixed_view::<8, 8>(0, 0).into_owned(),
        paper.measurement_noise,
    )
}

/// The initial state "taken as the first measured values" `[E 3.2]`, `[spec fivebar, filter
/// settings]`: `x0` with the link angles and velocities (states 1, 2, 5, 6) replaced by the
/// measured ones; a missing (NaN) component keeps `x0`'s entry.
pub fn initial_state_from_measurement<const NX: usize>(
    x0: &SVector<f64, NX>,
    measurement: &SVector<f64, 4>,
) -> SVector<f64, NX> {
    const { assert!(NX >= 6, "a five-bar state holds at least the link angles and velocities") };
    let mut x = *x0;
    for (row, state) in [0, 1, 4, 5].into_iter().enumerate() {
        if measurement[row].is_finite() {
            x[state] = measurement[row];
        }
    }
    x
}
