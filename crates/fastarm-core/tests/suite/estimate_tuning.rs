//! Noise covariances learned from data drawn from the filter's own model with known Q and R:
//! the learned variances converge to the true ones, the learned likelihood is at least the
//! true one's, and the search's record only improves.

use fastarm_core::estimate::engine::{Estimator, Initialisation, OnlineEstimator};
use fastarm_core::estimate::run::Log;
use fastarm_core::estimate::tuning::{Builder, NoiseBasis, Tuned, TuningOptions, tune};
use fastarm_core::estimate::{ExtendedKalmanFilter, FilterSettings};
use fastarm_core::integrate::discrete_step;
use fastarm_core::model::Disturbance;
use fastarm_core::sim::sensors::GaussianNoise;
use fastarm_core::{Model, Outputs, Quantity, Real};
use nalgebra::{SMatrix, SVector, matrix, vector};

const DT: f64 = 0.01;
const ROWS: usize = 4000;
const R: [f64; 2] = [1e-6, 1e-4];

const fn quantity(name: &'static str) -> Quantity {
    Quantity { name, unit: "1", description: "test quantity" }
}

/// A damped oscillator driven by a known input, its position and velocity measured.
#[derive(Debug, Clone, Copy)]
struct Oscillator;

impl Model<2, 1, 2> for Oscillator {
    const NAME: &'static str = "oscillator-test";
    const STATES: [Quantity; 2] = [quantity("x"), quantity("v")];
    const INPUTS: [Quantity; 1] = [quantity("u")];
    const MEASUREMENTS: [Quantity; 2] = [quantity("z_x"), quantity("z_v")];
    const DISTURBANCES: &'static [Disturbance] = &[Disturbance { quantity: quantity("w"), state: 1 }];

    fn dynamics<T: Real>(&self, x: &SVector<T, 2>, u: &SVector<f64, 1>) -> SVector<T, 2> {
        SVector::from([x[1], x[0] * T::from(-4.0) - x[1] * T::from(0.4) + T::from(u[0])])
    }

    fn measure<T: Real>(&self, x: &SVector<T, 2>) -> SVector<T, 2> {
        *x
    }
}

impl Outputs<2, 1, 2> for Oscillator {
    const OUTPUTS: [Quantity; 2] = [quantity("x"), quantity("v")];

    fn outputs<T: Real>(&self, x: &SVector<T, 2>, _u: &SVector<f64, 1>) -> SVector<T, 2> {
        *x
    }
}

fn input(k: usize) -> f64 {
    (k as f64 * DT * 3.0).sin()
}

/// `ROWS` rows of truth `x_k = F(x_{k−1}, u) + w`, `w ~ N(0, q)`, measured with `R`.
fn log(q: &SMatrix<f64, 2, 2>, seed: u64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    // GaussianNoise needs a positive definite covariance: a rank-one Q is drawn as g·n.
    let (values, vectors) = (q.symmetric_eigen().eigenvalues, q.symmetric_eigen().eigenvectors);
    let mut process = GaussianNoise::new(&SMatrix::<f64, 2, 2>::identity(), seed).unwrap();
    let mut sensor = GaussianNoise::new(&SMatrix::from_diagonal(&SVector::from(R)), seed + 1).unwrap();
    let root = vectors * SMatrix::from_diagonal(&values.map(|v| v.max(0.0).sqrt()));
    let mut x = vector![0.1, 0.0];
    let (mut times, mut measurements, mut inputs) = (vec![], vec![], vec![]);
    for k in 0..ROWS {
        if k > 0 {
            let u = SVector::from([input(k - 1)]);
            x = discrete_step::<_, f64, 2, 1, 2>(&Oscillator, &x, &u, DT) + root * process.sample();
        }
        times.push(k as f64 * DT);
        measurements.extend((x + sensor.sample()).iter());
        inputs.push(input(k));
    }
    (times, measurements, inputs)
}

fn build(q: &[f64], r: &[f64]) -> Result<Box<dyn OnlineEstimator>, fastarm_core::Error> {
    let settings = FilterSettings::new(
        vector![0.1, 0.0],
        SMatrix::from_diagonal(&vector![1e-2, 1e-2]),
        SMatrix::from_row_slice(q),
        SMatrix::from_row_slice(r),
    );
    let filter = ExtendedKalmanFilter::<2, 2>::new(settings)?;
    Ok(Box::new(Estimator::<_, _, 2, 1, 2, 2>::new(Oscillator, filter, Initialisation::AsGiven)))
}

fn learn(basis: &NoiseBasis<2, 2>, q: &SMatrix<f64, 2, 2>, start: &[f64], seed: u64) -> (Tuned, Vec<f64>) {
    let (times, measurements, inputs) = log(q, seed);
    let log = Log { times: &times, measurements: &measurements, inputs: &inputs };
    let builder: &Builder<'_> = &build;
    (tune(builder, basis, start, &log, &TuningOptions::default()).unwrap(), times)
}

/// Each learned variance within `relative` of the truth and within four of its standard errors.
fn assert_close(tuned: &Tuned, truth: &[f64], relative: f64) {
    println!("evaluations {}, restarts {}", tuned.convergence.len(), tuned.restarts);
    for (learned, &truth) in tuned.variances.iter().zip(truth) {
        let error = (learned.value / truth).ln();
        assert!(
            error.abs() < relative && error.abs() < 4.0 * learned.log_standard_error,
            "{}: learned {:e}, truth {truth:e}, ln-error {error:.3}, standard error {:.3}",
            learned.term.quantity.name,
            learned.value,
            learned.log_standard_error
        );
        assert!(!learned.at_bound);
    }
    assert!(tuned.converged && tuned.hessian_positive_definite);
    assert!(tuned.convergence.windows(2).all(|w| w[1] <= w[0]), "the best value only improves");
    assert!(tuned.after.log_likelihood > tuned.before.log_likelihood);
}

#[test]
fn diagonal_variances_converge_to_the_true_q_and_r() {
    let truth = [1e-7, 1e-4];
    let q = SMatrix::from_diagonal(&SVector::from(truth));
    let basis = NoiseBasis::<2, 2>::diagonal::<Oscillator, 1>();
    // Start a factor 100 away from the truth in every variance.
    let start: Vec<f64> = truth.iter().chain(&R).map(|v| (v * 100.0).ln()).collect();
    let (tuned, _) = learn(&basis, &q, &start, 11);
    assert_close(&tuned, &[truth[0], truth[1], R[0], R[1]], 0.25);
    // The truth's likelihood cannot beat the optimum.
    let truth_theta: Vec<f64> = truth.iter().chain(&R).map(|v| v.ln()).collect();
    let (qt, rt) = basis.covariances(&truth_theta);
    let expected = [truth[0], 0.0, 0.0, truth[1], R[0], 0.0, 0.0, R[1]];
    for (value, expected) in qt.iter().chain(&rt).zip(expected) {
        assert!((value - expected).abs() <= 1e-12 * expected, "{value} against {expected}");
    }
    let (times, measurements, inputs) = log(&q, 11);
    let log = Log { times: &times, measurements: &measurements, inputs: &inputs };
    let at_truth = tune(&build, &basis, &truth_theta, &log, &TuningOptions { max_evaluations: 0, tolerance: 1e-4 })
        .unwrap()
        .before
        .log_likelihood;
    assert!(tuned.after.log_likelihood >= at_truth - 1e-6, "{} < {at_truth}", tuned.after.log_likelihood);
    // A consistent filter's mean NIS is the number of components, within its sampling error.
    assert!((tuned.after.mean_nis - 2.0).abs() < 0.15, "mean NIS {}", tuned.after.mean_nis);
}

#[test]
fn a_physical_disturbance_variance_converges_to_the_true_one() {
    let sigma2 = 4.0;
    let (x, u) = (vector![0.1, 0.0], vector![0.0]);
    let basis = NoiseBasis::<2, 2>::physical(&Oscillator, &x, &u, DT).unwrap();
    // Γ = (Δt/2)(A + I) e_v: nearly (Δt²/2, Δt) for this slow oscillator.
    let g =
        matrix![basis.process[0][(0, 1)].signum() * basis.process[0][(0, 0)].sqrt(); basis.process[0][(1, 1)].sqrt()];
    assert!((g[0] / (DT * DT / 2.0) - 1.0).abs() < 0.02 && (g[1] / DT - 1.0).abs() < 0.01, "{g}");
    let q = basis.process[0] * sigma2;
    let start = [(sigma2 / 50.0f64).ln(), (R[0] * 50.0).ln(), (R[1] / 50.0).ln()];
    let (tuned, _) = learn(&basis, &q, &start, 23);
    assert_close(&tuned, &[sigma2, R[0], R[1]], 0.2);
}

#[test]
fn a_model_without_disturbances_is_told_to_use_the_diagonal_structure() {
    #[derive(Debug, Clone, Copy)]
    struct Plain;
    impl Model<1, 1, 1> for Plain {
        const NAME: &'static str = "plain";
        const STATES: [Quantity; 1] = [quantity("x")];
        const INPUTS: [Quantity; 1] = [quantity("u")];
        const MEASUREMENTS: [Quantity; 1] = [quantity("z")];
        fn dynamics<T: Real>(&self, x: &SVector<T, 1>, _u: &SVector<f64, 1>) -> SVector<T, 1> {
            -x
        }
        fn measure<T: Real>(&self, x: &SVector<T, 1>) -> SVector<T, 1> {
            *x
        }
    }
    let error = NoiseBasis::<1, 1>::physical(&Plain, &vector![0.0], &vector![0.0], DT).unwrap_err();
    assert!(error.to_string().contains("declares no disturbances: use the noise structure 'diagonal'"), "{error}");
}

/// The paper scenario `[E 5]` (714 rows of 14 ms, u = (2, 5), the paper's R), the truth
/// started from `x₀ ~ N(x̂₀, P₀)` as a consistency test needs: truth and measurements of one
/// seed.
fn paper_log(seed: u64) -> (Vec<f64>, Vec<f64>, Vec<f64>, Vec<SVector<f64, 8>>) {
    use fastarm_core::integrate::ReferenceIntegrator;
    use fastarm_core::models::fivebar::FiveBarConsistent;
    use fastarm_core::scenarios::fivebar_paper as paper;
    use fastarm_core::sim::simulate::simulate;
    let model = FiveBarConsistent::default();
    let settings = paper::consistent_settings();
    let x0 = settings.initial_state + GaussianNoise::new(&settings.initial_covariance, seed + 1000).unwrap().sample();
    let inputs = vec![SVector::from(paper::INPUT); 714];
    let truth = simulate(&model, &x0, &inputs, paper::SAMPLE_PERIOD, &ReferenceIntegrator::new(1e-3).unwrap()).unwrap();
    let mut noise = GaussianNoise::new(&paper::paper_settings().measurement_noise, seed).unwrap();
    let measurements =
        truth.iter().flat_map(|x| (model.measure(x) + noise.sample()).iter().copied().collect::<Vec<_>>());
    let times = (0..714).map(|k| k as f64 * paper::SAMPLE_PERIOD).collect();
    (times, measurements.collect(), inputs.iter().flat_map(|u| u.iter().copied()).collect(), truth)
}

/// Tuned on one log of the paper scenario, the EKF is consistent on 50 others: the
/// run-averaged NEES (Bar-Shalom et al. §5.4) lies in its two-sided 95 % band at most steps.
#[test]
fn tuned_on_the_paper_scenario_the_ekf_is_consistent() {
    use fastarm_core::estimate::tuning::NoiseStructure;
    use fastarm_core::estimate::{EstimationModel, EstimatorSpec, FilterKind};
    use fastarm_core::models::fivebar::FiveBar;
    let model = EstimationModel::fivebar("consistent", FiveBar::default()).unwrap();
    let spec = EstimatorSpec { filter: FilterKind::ExtendedKalman, ..EstimatorSpec::default() };
    let (times, measurements, inputs, _) = paper_log(1);
    let log = Log { times: &times, measurements: &measurements, inputs: &inputs };
    let tuned = model.tune(&spec, NoiseStructure::Physical, &log, &TuningOptions::default()).unwrap();
    assert!(tuned.converged, "the search converged");
    let tuned_spec = EstimatorSpec {
        process_noise: Some(&tuned.process_noise),
        measurement_noise: Some(&tuned.measurement_noise),
        ..spec
    };
    let (low, high) = nees_band();
    let (mean, inside) = mean_nees(&model, &tuned_spec);
    println!("NEES band [{low:.2}, {high:.2}]; tuned: mean {mean:.2}, {:.1} % of steps inside", 100.0 * inside);
    assert!(inside >= 0.8 && mean > low && mean < high, "NEES mean {mean:.2}, {:.1} % inside", 100.0 * inside);
    // The check can fail: with the paper's generous Q the same filter is far from consistent.
    let (paper_mean, _) = mean_nees(&model, &spec);
    assert!(paper_mean < low, "the paper's Q: NEES mean {paper_mean:.2}");
}

const RUNS: usize = 50;

/// The two-sided 95 % band of the run-averaged NEES of 8 states, χ²(50·8)/50 by Wilson–Hilferty.
fn nees_band() -> (f64, f64) {
    let (dof, z) = ((RUNS * 8) as f64, 1.959_963_984_540_054);
    let quantile = |z: f64| dof * (1.0 - 2.0 / (9.0 * dof) + z * (2.0 / (9.0 * dof)).sqrt()).powi(3) / RUNS as f64;
    (quantile(-z), quantile(z))
}

/// Over `RUNS` seeded runs of the paper scenario after its first second: the mean of the
/// run-averaged NEES, and the fraction of steps where it lies in [`nees_band`].
fn mean_nees(
    model: &fastarm_core::estimate::EstimationModel,
    spec: &fastarm_core::estimate::EstimatorSpec<'_>,
) -> (f64, f64) {
    let mut nees = vec![0.0; 714];
    for seed in 100..100 + RUNS as u64 {
        let (times, measurements, inputs, truth) = paper_log(seed);
        let mut estimator = model.build(spec).unwrap();
        for k in 0..714 {
            estimator.step(times[k], &measurements[4 * k..4 * k + 4], &inputs[2 * k..2 * k + 2]).unwrap();
            nees[k] += estimator.normalised_error_squared(truth[k].as_slice()).unwrap() / RUNS as f64;
        }
    }
    let (low, high) = nees_band();
    let after = &nees[72..];
    let inside = after.iter().filter(|&&e| e >= low && e <= high).count() as f64 / after.len() as f64;
    (after.iter().sum::<f64>() / after.len() as f64, inside)
}
