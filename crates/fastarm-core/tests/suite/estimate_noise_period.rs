//! Process noise over a period: with `process_noise_period = T`, every filter's time update
//! over Δt adds `Q Δt / T`, a continuous-time density, so that a dropped row (a step of 2T)
//! carries twice one step's noise; without a period Q is added per step, whatever its length.

use fastarm_core::estimate::registry::FORMULATIONS;
use fastarm_core::estimate::{
    AdditiveUnscentedKalmanFilter, EstimationModel, EstimatorSpec, ExtendedKalmanFilter, Filter, FilterSettings,
    UnscentedKalmanFilter, UnscentedScaling,
};
use fastarm_core::models::fivebar::FiveBar;
use fastarm_core::scenarios::fivebar_paper as paper;
use fastarm_core::{Model, Quantity, Real};
use nalgebra::{SMatrix, SVector, matrix, vector};

const PERIOD: f64 = 0.01;

const fn quantity(name: &'static str) -> Quantity {
    Quantity { name, unit: "1", description: "test quantity" }
}

/// `x' = A x`, both states measured: its RK4 map is the fourth-order Taylor polynomial of `e^{A Δt}`.
#[derive(Debug, Clone, Copy)]
struct Linear;

fn a() -> SMatrix<f64, 2, 2> {
    matrix![0.0, 1.0; -3.0, -0.4]
}

impl Model<2, 1, 2> for Linear {
    const NAME: &'static str = "linear-test";
    const STATES: [Quantity; 2] = [quantity("x1"), quantity("x2")];
    const INPUTS: [Quantity; 1] = [quantity("u")];
    const MEASUREMENTS: [Quantity; 2] = [quantity("z1"), quantity("z2")];

    fn dynamics<T: Real>(&self, x: &SVector<T, 2>, _u: &SVector<f64, 1>) -> SVector<T, 2> {
        let a = a();
        SVector::from([
            x[0] * T::from(a[(0, 0)]) + x[1] * T::from(a[(0, 1)]),
            x[0] * T::from(a[(1, 0)]) + x[1] * T::from(a[(1, 1)]),
        ])
    }

    fn measure<T: Real>(&self, x: &SVector<T, 2>) -> SVector<T, 2> {
        *x
    }
}

fn settings() -> FilterSettings<2, 2> {
    FilterSettings::new(
        vector![0.2, -0.1],
        matrix![0.3, 0.05; 0.05, 0.2],
        matrix![0.01, 0.002; 0.002, 0.04],
        matrix![0.01, 0.0; 0.0, 0.02],
    )
    .with_process_noise_period(Some(PERIOD))
}

/// `Φ P Φᵀ + Q Δt / T`, with Φ the RK4 polynomial.
fn expected(dt: f64) -> SMatrix<f64, 2, 2> {
    let s = settings();
    let h = a() * dt;
    let phi = SMatrix::<f64, 2, 2>::identity() + h + h * h / 2.0 + h * h * h / 6.0 + h * h * h * h / 24.0;
    phi * s.initial_covariance * phi.transpose() + s.process_noise * (dt / PERIOD)
}

fn predicted<F: Filter<2, 1, 2>>(mut filter: F, dt: f64) -> SMatrix<f64, 2, 2> {
    filter.predict(&Linear, &vector![0.0], dt).unwrap();
    *filter.covariance()
}

#[test]
fn every_filter_adds_the_noise_of_its_time_step() {
    let scaling = UnscentedScaling { alpha: 0.5, beta: 2.0, kappa: 0.0 };
    for dt in [PERIOD, 2.0 * PERIOD, 0.37 * PERIOD] {
        let covariances = [
            ("ekf", predicted(ExtendedKalmanFilter::<2, 2>::new(settings()).unwrap(), dt)),
            (
                "ukf-additive",
                predicted(AdditiveUnscentedKalmanFilter::<2, 2, 5>::new(settings(), scaling).unwrap(), dt),
            ),
            ("ukf", predicted(UnscentedKalmanFilter::<2, 2, 6, 13>::new(settings(), scaling).unwrap(), dt)),
        ];
        for (name, covariance) in covariances {
            let error = (covariance - expected(dt)).abs().max();
            assert!(error < 1e-12, "{name}, dt = {dt}: off by {error:e}");
        }
    }
}

#[test]
fn without_a_period_q_is_added_per_step() {
    let per_step = settings().with_process_noise_period(None);
    let dt = 3.0 * PERIOD;
    let covariance = predicted(ExtendedKalmanFilter::<2, 2>::new(per_step).unwrap(), dt);
    let error = (covariance - (expected(dt) - settings().process_noise * 2.0)).abs().max();
    assert!(error < 1e-12, "off by {error:e}");
}

#[test]
fn the_registry_gives_the_paper_q_over_its_sample_period_and_refuses_a_bad_period() {
    let model = EstimationModel::fivebar("consistent", FiveBar::default()).unwrap();
    for (formulation, entry) in ["paper", "consistent", "encoders"].into_iter().zip(FORMULATIONS) {
        let model = EstimationModel::fivebar(formulation, FiveBar::default()).unwrap();
        let built = model.build(&EstimatorSpec::default()).unwrap();
        assert_eq!(built.settings().process_noise_period, Some(paper::SAMPLE_PERIOD), "{}", entry.name);
    }
    let spec = EstimatorSpec { process_noise_period: Some(0.001), ..EstimatorSpec::default() };
    assert_eq!(model.build(&spec).unwrap().settings().process_noise_period, Some(0.001));
    for bad in [0.0, -0.014, f64::NAN, f64::INFINITY] {
        let spec = EstimatorSpec { process_noise_period: Some(bad), ..EstimatorSpec::default() };
        let error = model.build(&spec).err().expect("a bad period is refused").to_string();
        assert!(error.contains("process noise period") && error.contains("must be a positive time"), "{error}");
    }
}
