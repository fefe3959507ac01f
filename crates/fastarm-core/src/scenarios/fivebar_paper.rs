//! The five-bar paper's simulation set-up `[E (3.6)-(3.8), 4.2, 5]`, `[docs/fivebar.md]`.
//!
//! Covariances are stored as diagonals in the paper's 12-state order; the consistent
//! formulation uses their first 8 entries.

use std::f64::consts::PI;

use nalgebra::{SMatrix, SVector};

use crate::estimate::FilterSettings;

const fn deg(d: f64) -> f64 {
    d * PI / 180.0
}

/// Sampling period of the measurements and step of the filters' RK4 map: 14 ms `[E 3.2]`.
pub const SAMPLE_PERIOD: f64 = 0.014;
/// Simulated duration: 10 s, i.e. 715 rows and 714 filter steps.
pub const DURATION: f64 = 10.0;
/// Constant input torques (u1, u2) = (2, 5) N m (Table 2).
pub const INPUT: [f64; 2] = [2.0, 5.0];

/// x0 `[E (3.6)]` with the missing 12th entry 0 (erratum 1). Also the simulated truth's initial
/// physical state (first 8 entries): the paper does not state the true initial state, and this
/// choice makes the paper's x0 exact in position and velocity, so that what the 12-state model
/// gets wrong is only its acceleration and jerk offsets.
pub const INITIAL_STATE: [f64; 12] = [PI / 2.0, PI, PI / 4.0, PI / 2.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];

/// Diagonal of P0 `[E (3.7)]`.
pub const INITIAL_COVARIANCE: [f64; 12] = [
    deg(3.0) * deg(3.0),
    deg(3.0) * deg(3.0),
    deg(2.0) * deg(2.0),
    deg(2.0) * deg(2.0),
    1.0,
    1.0,
    1.0,
    1.0,
    1.0,
    1.0,
    1.0,
    1.0,
];

/// Diagonal of the process noise covariance Q `[E (3.8)]`.
pub const PROCESS_NOISE: [f64; 12] = [
    deg(3.0) * deg(3.0),
    deg(3.0) * deg(3.0),
    deg(2.0) * deg(2.0),
    deg(2.0) * deg(2.0),
    10.0,
    10.0,
    20.0,
    20.0,
    30.0,
    30.0,
    40.0,
    40.0,
];

/// Diagonal of the measurement noise covariance R `[E (3.8)]`, for (q_l1, q_l2, dq_l1, dq_l2).
/// The simulated sensors draw their noise from the same R.
pub const MEASUREMENT_NOISE: [f64; 4] = [deg(5.0) * deg(5.0), deg(5.0) * deg(5.0), 4.0, 4.0];

/// Unscented transform parameters (alpha, beta, kappa) = (0.001, 2, 0) `[E 4.2]`.
pub const UNSCENTED: [f64; 3] = [0.001, 2.0, 0.0];

/// Sub-step of the reference integrator that simulates the truth: 1 ms `[docs/fivebar.md]`.
pub const TRUTH_STEP: f64 = 0.001;

/// The paper's x₀, P₀, Q and R for the 12-state model, default repair policy; Q is the noise
/// of the paper's 14 ms step, scaled with the step for other ones `[docs/fivebar.md, decision 33]`.
pub fn paper_settings() -> FilterSettings<12, 4> {
    FilterSettings::new(
        SVector::from(INITIAL_STATE),
        SMatrix::from_diagonal(&SVector::from(INITIAL_COVARIANCE)),
        SMatrix::from_diagonal(&SVector::from(PROCESS_NOISE)),
        SMatrix::from_diagonal(&SVector::from(MEASUREMENT_NOISE)),
    )
    .with_process_noise_period(Some(SAMPLE_PERIOD))
}

/// The consistent settings for the `encoders` formulation `[docs/estimation.md, formulations]`:
/// R adds the motor angles with the variance the paper gives the link angles (the same
/// encoders' resolution through the same gear); the velocity sensors keep theirs.
pub fn encoder_settings() -> FilterSettings<8, 6> {
    let consistent = consistent_settings();
    let r = consistent.measurement_noise;
    FilterSettings::new(
        consistent.initial_state,
        consistent.initial_covariance,
        consistent.process_noise,
        SMatrix::from_diagonal(&SVector::from([r[(0, 0)], r[(1, 1)], r[(0, 0)], r[(1, 1)], r[(2, 2)], r[(3, 3)]])),
    )
    .with_process_noise_period(consistent.process_noise_period)
}

/// The paper's settings restricted to the 8 physical states: the consistent formulation has no
/// settings in the paper, so it takes the first eight diagonal entries of the paper's x₀, P₀
/// and Q, and the same R.
pub fn consistent_settings() -> FilterSettings<8, 4> {
    let paper = paper_settings();
    FilterSettings::new(
        paper.initial_state.fixed_rows::<8>(0).into_owned(),
        paper.initial_covariance.fixed_view::<8, 8>(0, 0).into_owned(),
        paper.process_noise.fixed_view::<8, 8>(0, 0).into_owned(),
        paper.measurement_noise,
    )
    .with_process_noise_period(paper.process_noise_period)
}
