//! Filter consistency (Bar-Shalom, Li, Kirubarajan, *Estimation with Applications to Tracking
//! and Navigation*, §5.4): on truth drawn from the filter's own discrete-time model,
//! `x_k = F(x_{k−1}, u) + w`, `w ~ N(0, Q)`, `z_k = h(x_k) + v`, `x_0 ~ N(x̂₀, P₀)`, the normalised
//! estimation error squared `ε_k = (x_k − x̂_k)ᵀ P_k⁻¹ (x_k − x̂_k)` averaged over N runs has
//! `N ε̄_k ~ χ²(N · NX)` for a consistent filter, and for a consistent smoother with its smoothed
//! estimates and covariances. Consistent 8-state five-bar model, N = 50.

use fastarm_core::Model;
use fastarm_core::estimate::registry::{
    ConsistentAdditiveUnscentedKalmanFilter, ConsistentExtendedKalmanFilter, ConsistentUnscentedKalmanFilter,
};
use fastarm_core::estimate::{Estimator, Filter, FilterSettings, Initialisation, UnscentedScaling};
use fastarm_core::integrate::discrete_step;
use fastarm_core::models::fivebar::FiveBarConsistent;
use fastarm_core::scenarios::fivebar_paper as paper;
use fastarm_core::scenarios::fivebar_paper::consistent_settings;
use fastarm_core::sim::sensors::GaussianNoise;
use nalgebra::SVector;

const RUNS: usize = 50;
const STEPS: usize = 300;
const STATES: usize = 8;

/// The `p` quantile of χ²(k) by the Wilson–Hilferty cube-root normal approximation, accurate
/// to about 10⁻³ relative for k in the hundreds.
fn chi_square_quantile(k: f64, standard_normal_quantile: f64) -> f64 {
    let c = 2.0 / (9.0 * k);
    k * (1.0 - c + standard_normal_quantile * c.sqrt()).powi(3)
}

/// Two-sided 95 % band of the run-averaged NEES.
fn band() -> (f64, f64) {
    let dof = (RUNS * STATES) as f64;
    let z = 1.959_963_984_540_054;
    (chi_square_quantile(dof, -z) / RUNS as f64, chi_square_quantile(dof, z) / RUNS as f64)
}

/// States and measurements of one run.
type Trajectory = (Vec<SVector<f64, 8>>, Vec<SVector<f64, 4>>);

/// One truth trajectory with its measurements, from the filter's own model.
fn truth(settings: &FilterSettings<8, 4>, seed: u64) -> Trajectory {
    let model = FiveBarConsistent::default();
    let u = SVector::from(paper::INPUT);
    let mut initial = GaussianNoise::new(&settings.initial_covariance, 3 * seed).unwrap();
    let mut process = GaussianNoise::new(&settings.process_noise, 3 * seed + 1).unwrap();
    let mut sensor = GaussianNoise::new(&settings.measurement_noise, 3 * seed + 2).unwrap();
    let mut x = settings.initial_state + initial.sample();
    let mut states = Vec::with_capacity(STEPS);
    let mut measurements = Vec::with_capacity(STEPS);
    for k in 0..STEPS {
        if k > 0 {
            x = discrete_step::<_, f64, 8, 2, 4>(&model, &x, &u, paper::SAMPLE_PERIOD) + process.sample();
        }
        states.push(x);
        measurements.push(model.measure(&x) + sensor.sample());
    }
    (states, measurements)
}

/// Run-averaged NEES per step.
fn average_nees<F: Filter<8, 2, 4> + Clone>(filter: &F, trajectories: &[Trajectory]) -> Vec<f64> {
    let model = FiveBarConsistent::default();
    let u = SVector::from(paper::INPUT);
    let mut sum = vec![0.0; STEPS];
    for (states, measurements) in trajectories {
        let mut filter = filter.clone();
        for k in 0..STEPS {
            if k > 0 {
                filter.predict(&model, &u, paper::SAMPLE_PERIOD).unwrap();
            }
            filter.update(&model, &measurements[k]).unwrap();
            let error = states[k] - filter.state();
            let cholesky = filter.covariance().cholesky().unwrap();
            sum[k] += error.dot(&cholesky.solve(&error));
        }
    }
    sum.iter().map(|s| s / RUNS as f64).collect()
}

/// Mean over the steps of the run-averaged NEES, and the fraction of steps inside the band.
fn summary(nees: &[f64]) -> (f64, f64) {
    let (low, high) = band();
    let inside = nees.iter().filter(|&&e| (low..=high).contains(&e)).count() as f64 / nees.len() as f64;
    (nees.iter().sum::<f64>() / nees.len() as f64, inside)
}

fn check(name: &str, nees: &[f64]) {
    let (low, high) = band();
    let (mean, inside) = summary(nees);
    println!(
        "{name}: mean of run-averaged NEES {mean:.6} (band [{low:.3}, {high:.3}]), {:.1} % of steps inside",
        100.0 * inside
    );
    // A consistent filter has 95 % of the steps inside; successive steps are correlated, so
    // allow a margin, but a filter that is over- or under-confident fails both checks.
    assert!(inside >= 0.85, "{name}: only {:.1} % of steps inside the 95 % band", 100.0 * inside);
    assert!((low..=high).contains(&mean), "{name}: mean NEES {mean} outside [{low}, {high}]");
}

/// The paper's settings on the 8 physical states. Its Q (velocities walking by 3 to 4.5 rad/s
/// per step) needs no reduction: the nonlinearity (gravity, `g c cos q`, against springs of
/// 100 and 200 N m/rad) is mild enough that all three filters stay consistent with it.
fn settings() -> FilterSettings<8, 4> {
    consistent_settings()
}

#[test]
fn filters_are_consistent_on_their_own_model() {
    let settings = settings();
    let trajectories: Vec<_> = (0..RUNS as u64).map(|seed| truth(&settings, seed)).collect();
    let scaling = UnscentedScaling::PAPER;
    check("EKF", &average_nees(&ConsistentExtendedKalmanFilter::new(settings).unwrap(), &trajectories));
    check(
        "UKF",
        &average_nees(&ConsistentAdditiveUnscentedKalmanFilter::new(settings, scaling).unwrap(), &trajectories),
    );
    check(
        "augmented UKF",
        &average_nees(&ConsistentUnscentedKalmanFilter::new(settings, scaling).unwrap(), &trajectories),
    );
}

/// Run-averaged NEES per step of the Rauch–Tung–Striebel smoother behind `filter`.
fn average_smoothed_nees<F: Filter<8, 2, 4> + Clone>(filter: &F, trajectories: &[Trajectory]) -> Vec<f64> {
    let u = SVector::from(paper::INPUT);
    let mut sum = vec![0.0; STEPS];
    for (states, measurements) in trajectories {
        let mut engine =
            Estimator::<_, _, 8, 2, 4, 12>::new(FiveBarConsistent::default(), filter.clone(), Initialisation::AsGiven);
        engine.record(true);
        for (k, z) in measurements.iter().enumerate() {
            engine.step(k as f64 * paper::SAMPLE_PERIOD, z, &u).unwrap();
        }
        for (k, (smoothed, _)) in engine.smoothed().unwrap().iter().enumerate() {
            let error = states[k] - smoothed.state;
            sum[k] += error.dot(&smoothed.covariance.cholesky().unwrap().solve(&error));
        }
    }
    sum.iter().map(|s| s / RUNS as f64).collect()
}

#[test]
fn smoothers_are_consistent_on_their_own_model() {
    let settings = settings();
    let trajectories: Vec<_> = (0..RUNS as u64).map(|seed| truth(&settings, seed)).collect();
    let scaling = UnscentedScaling::PAPER;
    check("EKF-RTS", &average_smoothed_nees(&ConsistentExtendedKalmanFilter::new(settings).unwrap(), &trajectories));
    check(
        "UKF-RTS",
        &average_smoothed_nees(
            &ConsistentAdditiveUnscentedKalmanFilter::new(settings, scaling).unwrap(),
            &trajectories,
        ),
    );
}

#[test]
fn an_overconfident_filter_fails_the_check() {
    // The check can fail: a filter that assumes a tenth of the true process noise.
    let truth_settings = settings();
    let trajectories: Vec<_> = (0..RUNS as u64).map(|seed| truth(&truth_settings, seed)).collect();
    let mut overconfident = truth_settings;
    overconfident.process_noise *= 0.1;
    let (mean, inside) =
        summary(&average_nees(&ConsistentExtendedKalmanFilter::new(overconfident).unwrap(), &trajectories));
    println!("overconfident EKF: mean NEES {mean:.3}, {:.1} % of steps inside", 100.0 * inside);
    assert!(mean > band().1 && inside < 0.5);
}

#[test]
fn chi_square_quantile_matches_tables() {
    // χ²(400): 2.5 % quantile 346.482, 97.5 % quantile 457.306 (tables / scipy.stats.chi2.ppf).
    let z = 1.959_963_984_540_054;
    assert!((chi_square_quantile(400.0, -z) - 346.482).abs() < 0.05);
    assert!((chi_square_quantile(400.0, z) - 457.306).abs() < 0.05);
}
