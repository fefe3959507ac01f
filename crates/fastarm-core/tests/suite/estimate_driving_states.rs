//! The work that [`Model::DRIVING_STATES`] and the five-bar's analytic transition Jacobian let
//! the filters skip changes no number beyond rounding: the paper's 12-state five-bar (8 driving
//! states, analytic Jacobian) filtered as it is and wrapped as a model that declares all 12
//! states driving (automatic Jacobian over all 12) gives bit-identical estimates, covariances and
//! reports over the paper scenario for both UKFs (sigma points that moved only x9..x12 reuse the
//! centre's RK4 increment), and for the EKF the same to 1e-12 of each matrix's largest entry
//! (the two Jacobians agree to rounding, `crates/fastarm-core/tests/suite/fivebar_jacobian.rs`); and the shortcut does
//! skip work: a UKF time update integrates 17 sigma points, not 25 or 57.

use fastarm_core::estimate::registry::{
    PaperAdditiveUnscentedKalmanFilter, PaperExtendedKalmanFilter, PaperUnscentedKalmanFilter,
};
use fastarm_core::estimate::{Filter, UnscentedScaling};
use fastarm_core::integrate::ReferenceIntegrator;
use fastarm_core::models::fivebar::{FiveBarConsistent, FiveBarPaper};
use fastarm_core::scalar::Real;
use fastarm_core::scenarios::fivebar_paper as paper;
use fastarm_core::scenarios::fivebar_paper::paper_settings;
use fastarm_core::sim::sensors::GaussianNoise;
use fastarm_core::sim::simulate::simulate;
use fastarm_core::{Model, Quantity};
use nalgebra::{SMatrix, SVector};
use std::sync::atomic::{AtomicUsize, Ordering};

/// The paper model, declaring (truthfully but uselessly) that its dynamics read all 12 states.
struct AllDriving(FiveBarPaper);

impl Model<12, 2, 4> for AllDriving {
    const NAME: &'static str = "fivebar-paper-all-driving";
    const STATES: [Quantity; 12] = FiveBarPaper::STATES;
    const INPUTS: [Quantity; 2] = FiveBarPaper::INPUTS;
    const MEASUREMENTS: [Quantity; 4] = FiveBarPaper::MEASUREMENTS;

    fn dynamics<T: Real>(&self, x: &SVector<T, 12>, u: &SVector<f64, 2>) -> SVector<T, 12> {
        self.0.dynamics(x, u)
    }

    fn measure<T: Real>(&self, x: &SVector<T, 12>) -> SVector<T, 4> {
        self.0.measure(x)
    }
}

/// The paper model counting its evaluations of the dynamics.
#[derive(Default)]
struct Counting {
    model: FiveBarPaper,
    evaluations: AtomicUsize,
}

impl Model<12, 2, 4> for Counting {
    const NAME: &'static str = "fivebar-paper-counting";
    const STATES: [Quantity; 12] = FiveBarPaper::STATES;
    const INPUTS: [Quantity; 2] = FiveBarPaper::INPUTS;
    const MEASUREMENTS: [Quantity; 4] = FiveBarPaper::MEASUREMENTS;
    const DRIVING_STATES: usize = 8;

    fn dynamics<T: Real>(&self, x: &SVector<T, 12>, u: &SVector<f64, 2>) -> SVector<T, 12> {
        self.evaluations.fetch_add(1, Ordering::Relaxed);
        self.model.dynamics(x, u)
    }

    fn measure<T: Real>(&self, x: &SVector<T, 12>) -> SVector<T, 4> {
        self.model.measure(x)
    }
}

/// RK4 integrations in one time update of `filter`, after 20 steps of the paper scenario.
fn integrations_per_prediction<F: Filter<12, 2, 4>>(mut filter: F) -> usize {
    let model = Counting::default();
    let (measurements, input) = paper_log();
    for z in &measurements[..20] {
        filter.predict(&model, &input, paper::SAMPLE_PERIOD).unwrap();
        filter.update(&model, z).unwrap();
    }
    model.evaluations.store(0, Ordering::Relaxed);
    filter.predict(&model, &input, paper::SAMPLE_PERIOD).unwrap();
    model.evaluations.load(Ordering::Relaxed) / 4
}

#[test]
fn ukfs_integrate_only_the_points_that_moved_a_driving_state() {
    // The centre and 2 x 8 points from the columns of the lower-triangular √P that reach x1..x8.
    let additive = PaperAdditiveUnscentedKalmanFilter::new(paper_settings(), UnscentedScaling::PAPER).unwrap();
    assert_eq!(integrations_per_prediction(additive), 17);
    let augmented = PaperUnscentedKalmanFilter::new(paper_settings(), UnscentedScaling::PAPER).unwrap();
    assert_eq!(integrations_per_prediction(augmented), 17);
}

/// Measurements of the paper scenario, seed 1, and the constant input.
fn paper_log() -> (Vec<SVector<f64, 4>>, SVector<f64, 2>) {
    let model = FiveBarConsistent::default();
    let rows = (paper::DURATION / paper::SAMPLE_PERIOD + 1e-9).floor() as usize + 1;
    let input = SVector::from(paper::INPUT);
    let x0: SVector<f64, 8> = SVector::from_fn(|i, _| paper::INITIAL_STATE[i]);
    let integrator = ReferenceIntegrator::new(paper::TRUTH_STEP).unwrap();
    let states = simulate(&model, &x0, &vec![input; rows], paper::SAMPLE_PERIOD, &integrator).unwrap();
    let r = SMatrix::from_diagonal(&SVector::from(paper::MEASUREMENT_NOISE));
    let mut noise = GaussianNoise::new(&r, 1).unwrap();
    (states.iter().map(|x| model.measure(x) + noise.sample()).collect(), input)
}

/// Runs `filter` over the log with `model`, collecting every estimate and covariance.
fn estimates<F, M>(mut filter: F, model: &M) -> Vec<(SVector<f64, 12>, SMatrix<f64, 12, 12>)>
where
    F: Filter<12, 2, 4>,
    M: Model<12, 2, 4>,
{
    let (measurements, input) = paper_log();
    let mut out = Vec::with_capacity(measurements.len());
    for (k, z) in measurements.iter().enumerate() {
        if k > 0 {
            filter.predict(model, &input, paper::SAMPLE_PERIOD).unwrap();
        }
        filter.update(model, z).unwrap();
        out.push((*filter.state(), *filter.covariance()));
    }
    out
}

/// Equal to `tolerance` of each quantity's largest entry (0: bit for bit).
fn assert_same<F: Filter<12, 2, 4> + Clone>(filter: F, tolerance: f64) {
    let shortcut = estimates(filter.clone(), &FiveBarPaper::default());
    let full = estimates(filter, &AllDriving(FiveBarPaper::default()));
    assert_eq!(shortcut.len(), 715);
    for (k, ((x, p), (x_full, p_full))) in shortcut.iter().zip(&full).enumerate() {
        if tolerance == 0.0 {
            assert_eq!((x, p), (x_full, p_full), "row {k}");
        } else {
            assert!((x - x_full).abs().max() <= tolerance * x_full.abs().max(), "state at row {k}");
            assert!((p - p_full).abs().max() <= tolerance * p_full.abs().max(), "covariance at row {k}");
        }
    }
}

#[test]
fn ekf_over_the_driving_states_is_the_full_ekf() {
    assert_same(PaperExtendedKalmanFilter::new(paper_settings()).unwrap(), 1e-12);
}

#[test]
fn additive_ukf_reusing_increments_is_the_full_additive_ukf() {
    assert_same(PaperAdditiveUnscentedKalmanFilter::new(paper_settings(), UnscentedScaling::PAPER).unwrap(), 0.0);
}

#[test]
fn augmented_ukf_reusing_increments_is_the_full_augmented_ukf() {
    assert_same(PaperUnscentedKalmanFilter::new(paper_settings(), UnscentedScaling::PAPER).unwrap(), 0.0);
}
