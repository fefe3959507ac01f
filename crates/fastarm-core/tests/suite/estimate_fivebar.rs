//! The five-bar paper scenario `[E 5]`, `[docs/fivebar.md]`: truth simulated finely from the 8
//! physical states, measurements with the paper's R, 714 rows of 14 ms, u = (2, 5); every
//! filter with the paper's x₀, P₀, Q, R and α = 0.001, β = 2, κ = 0 must run through it with
//! its covariance symmetric and positive semi-definite after every step, and report its
//! repairs.

use fastarm_core::estimate::engine::initial_state_from_measurement;
use fastarm_core::estimate::registry::{
    ConsistentAdditiveSquareRootUnscentedKalmanFilter, ConsistentAdditiveUnscentedKalmanFilter,
    ConsistentExtendedKalmanFilter, ConsistentSquareRootUnscentedKalmanFilter, ConsistentUnscentedKalmanFilter,
    PaperAdditiveSquareRootUnscentedKalmanFilter, PaperAdditiveUnscentedKalmanFilter, PaperExtendedKalmanFilter,
    PaperSquareRootUnscentedKalmanFilter, PaperUnscentedKalmanFilter,
};
use fastarm_core::estimate::run::{EstimationRun, Log, run};
use fastarm_core::estimate::symmetric::smallest_eigenvalue;
use fastarm_core::estimate::{Estimate, Estimator, Filter, Initialisation, UnscentedScaling};
use fastarm_core::integrate::ReferenceIntegrator;
use fastarm_core::models::fivebar::{FiveBar, FiveBarConsistent, FiveBarPaper};
use fastarm_core::scenarios::fivebar_paper as paper;
use fastarm_core::scenarios::fivebar_paper::{consistent_settings, paper_settings};
use fastarm_core::sim::sensors::GaussianNoise;
use fastarm_core::sim::simulate::simulate;
use fastarm_core::{Model, Outputs};
use nalgebra::{SMatrix, SVector};

const ROWS: usize = 714;

struct Scenario {
    times: Vec<f64>,
    inputs: Vec<SVector<f64, 2>>,
    measurements: Vec<SVector<f64, 4>>,
    truth: Vec<SVector<f64, 8>>,
    /// True link acceleration and jerk `(a1, a2, j1, j2)` from the physical state.
    derivatives: Vec<[f64; 4]>,
}

fn scenario(seed: u64) -> Scenario {
    let robot = FiveBar::default();
    let model = FiveBarConsistent(robot);
    let x0: SVector<f64, 8> = paper_settings().initial_state.fixed_rows::<8>(0).into_owned();
    let u = SVector::from(paper::INPUT);
    let inputs = vec![u; ROWS];
    let integrator = ReferenceIntegrator::new(1e-3).unwrap();
    let truth = simulate(&model, &x0, &inputs, paper::SAMPLE_PERIOD, &integrator).unwrap();
    let mut noise = GaussianNoise::new(&paper_settings().measurement_noise, seed).unwrap();
    let measurements = truth.iter().map(|x| model.measure(x) + noise.sample()).collect();
    let derivatives = truth
        .iter()
        .map(|x| {
            let d = robot.link_derivatives(&(*x).into(), &u);
            [d[0], d[1], d[2], d[3]]
        })
        .collect();
    let times = (0..ROWS).map(|k| k as f64 * paper::SAMPLE_PERIOD).collect();
    Scenario { times, inputs, measurements, truth, derivatives }
}

fn check_covariance<const N: usize>(p: &SMatrix<f64, N, N>, what: &str, row: usize) {
    assert_eq!(*p, p.transpose(), "{what} at row {row} is not symmetric");
    let (_, smallest) = smallest_eigenvalue(p);
    let largest = p.abs().max();
    assert!(smallest >= -1e-12 * largest, "{what} at row {row}: eigenvalue {smallest:e} (largest entry {largest:e})");
}

/// Steps the filter by the runner's convention, checking the covariance after every step.
fn step_and_check<F, M, const NX: usize>(filter: &mut F, model: &M, s: &Scenario, name: &str)
where
    F: Filter<NX, 2, 4>,
    M: Model<NX, 2, 4>,
{
    for k in 0..ROWS {
        if k > 0 {
            filter.predict(model, &s.inputs[k - 1], s.times[k] - s.times[k - 1]).unwrap();
            check_covariance(filter.covariance(), &format!("{name} prior"), k);
        }
        filter.update(model, &s.measurements[k]).unwrap();
        check_covariance(filter.covariance(), &format!("{name} posterior"), k);
    }
}

struct Errors {
    angle: f64,
    velocity: f64,
    acceleration: f64,
    jerk: f64,
}

fn root_mean_square(values: impl Iterator<Item = f64>) -> f64 {
    let (sum, n) = values.fold((0.0, 0usize), |(s, n), v| (s + v * v, n + 1));
    (sum / n as f64).sqrt()
}

/// RMS errors of joint 1 over the second half (after the initial transient).
fn errors(run: &EstimationRun, s: &Scenario) -> Errors {
    let rows = || (ROWS / 2)..ROWS;
    let output = |k: usize, i: usize| run.output_means[k * 12 + i];
    Errors {
        angle: root_mean_square(rows().map(|k| output(k, 0) - s.truth[k][0])),
        velocity: root_mean_square(rows().map(|k| output(k, 4) - s.truth[k][4])),
        acceleration: root_mean_square(rows().map(|k| output(k, 8) - s.derivatives[k][0])),
        jerk: root_mean_square(rows().map(|k| output(k, 10) - s.derivatives[k][2])),
    }
}

/// The scenario's log as the batch runner takes it, and the run of `filter` over it.
fn run_scenario<F, M, const NX: usize>(filter: F, model: &M, s: &Scenario) -> EstimationRun
where
    F: Filter<NX, 2, 4> + Clone + Send + Sync + 'static,
    M: Model<NX, 2, 4> + Outputs<NX, 2, 12> + Clone + Send + Sync + 'static,
{
    let measurements: Vec<f64> = s.measurements.iter().flat_map(|z| z.iter().copied()).collect();
    let inputs: Vec<f64> = s.inputs.iter().flat_map(|u| u.iter().copied()).collect();
    let log = Log { times: &s.times, measurements: &measurements, inputs: &inputs };
    let mut estimator = Estimator::<F, M, NX, 2, 4, 12>::new(model.clone(), filter, Initialisation::AsGiven);
    run(&mut estimator, &log).unwrap()
}

fn run_and_report<F, M, const NX: usize>(filter: F, model: &M, s: &Scenario, name: &str) -> Errors
where
    F: Filter<NX, 2, 4> + Clone + Send + Sync + 'static,
    M: Model<NX, 2, 4> + Outputs<NX, 2, 12> + Clone + Send + Sync + 'static,
{
    step_and_check(&mut filter.clone(), model, s, name);
    let run = run_scenario(filter, model, s);
    let d = run.diagnostics;
    let e = errors(&run, s);
    println!(
        "{name:>28}: repairs {} (state {}, innovation {}, output {}), largest correction {:e}; \
         RMS joint 1 over t > 5 s: angle {:.2e} rad, velocity {:.2e} rad/s, acceleration {:.2e}, jerk {:.2e}",
        d.repairs(),
        d.state_covariance.count,
        d.innovation_covariance.count,
        d.output_covariance.count,
        d.largest_correction(),
        e.angle,
        e.velocity,
        e.acceleration,
        e.jerk
    );
    assert!(run.output_standard_deviations.iter().all(|v| v.is_finite()));
    assert_eq!(d.updates, ROWS as u64);
    e
}

#[test]
fn paper_scenario_runs_with_the_paper_settings() {
    let s = scenario(3);
    let paper = FiveBarPaper::default();
    let consistent = FiveBarConsistent::default();
    let scaling = UnscentedScaling::PAPER;
    // The paper's Q allows (3°)² of angle change per 14 ms step against R's (5°)², so the
    // filters lean on the measurements (about 2.9° RMS here); they must still beat the raw
    // measurement noise (5°, 2 rad/s) clearly, whatever they do with acceleration and jerk.
    let limit = 0.75 * 5.0f64.to_radians();
    let results = [
        run_and_report(PaperExtendedKalmanFilter::new(paper_settings()).unwrap(), &paper, &s, "paper EKF"),
        run_and_report(
            PaperAdditiveUnscentedKalmanFilter::new(paper_settings(), scaling).unwrap(),
            &paper,
            &s,
            "paper UKF",
        ),
        run_and_report(
            PaperUnscentedKalmanFilter::new(paper_settings(), scaling).unwrap(),
            &paper,
            &s,
            "paper augmented UKF",
        ),
        run_and_report(
            ConsistentExtendedKalmanFilter::new(consistent_settings()).unwrap(),
            &consistent,
            &s,
            "consistent EKF",
        ),
        run_and_report(
            ConsistentAdditiveUnscentedKalmanFilter::new(consistent_settings(), scaling).unwrap(),
            &consistent,
            &s,
            "consistent UKF",
        ),
        run_and_report(
            ConsistentUnscentedKalmanFilter::new(consistent_settings(), scaling).unwrap(),
            &consistent,
            &s,
            "consistent augmented UKF",
        ),
        run_and_report(
            PaperAdditiveSquareRootUnscentedKalmanFilter::new(paper_settings(), scaling).unwrap(),
            &paper,
            &s,
            "paper square-root UKF",
        ),
        run_and_report(
            PaperSquareRootUnscentedKalmanFilter::new(paper_settings(), scaling).unwrap(),
            &paper,
            &s,
            "paper augmented SR-UKF",
        ),
        run_and_report(
            ConsistentAdditiveSquareRootUnscentedKalmanFilter::new(consistent_settings(), scaling).unwrap(),
            &consistent,
            &s,
            "consistent square-root UKF",
        ),
        run_and_report(
            ConsistentSquareRootUnscentedKalmanFilter::new(consistent_settings(), scaling).unwrap(),
            &consistent,
            &s,
            "consistent augmented SR-UKF",
        ),
    ];
    for e in &results {
        assert!(e.angle < limit, "angle RMS {} rad", e.angle);
        assert!(e.velocity < 0.9 * 2.0, "velocity RMS {} rad/s (measurement noise 2 rad/s)", e.velocity);
    }
}

#[test]
fn initial_state_from_the_first_measurement() {
    let x0 = paper_settings().initial_state;
    let z = SVector::from([1.4, 3.0, f64::NAN, -0.5]);
    let x = initial_state_from_measurement::<FiveBarPaper, 12, 2, 4>(&x0, &z);
    assert_eq!([x[0], x[1], x[4], x[5]], [1.4, 3.0, x0[4], -0.5]);
    assert_eq!(x.fixed_rows::<4>(8), x0.fixed_rows::<4>(8));
    // Through the engine: the first row's update starts from that state.
    let mut settings = paper_settings();
    settings.initial_state = x;
    let mut given = Estimator::<_, _, 12, 2, 4, 12>::new(
        FiveBarPaper::default(),
        PaperExtendedKalmanFilter::new(settings).unwrap(),
        Initialisation::AsGiven,
    );
    let mut measured = Estimator::<_, _, 12, 2, 4, 12>::new(
        FiveBarPaper::default(),
        PaperExtendedKalmanFilter::new(paper_settings()).unwrap(),
        Initialisation::FirstMeasurement,
    );
    let u = SVector::from(paper::INPUT);
    given.step(0.0, &z, &u).unwrap();
    measured.step(0.0, &z, &u).unwrap();
    assert_eq!(given.filter().state(), measured.filter().state());
    assert_eq!(given.filter().covariance(), measured.filter().covariance());
}

#[test]
fn output_moments_of_the_consistent_model_carry_acceleration_uncertainty() {
    // The consistent model's acceleration is a function of the state: its variance comes from
    // the state covariance through the linearisation (EKF) or the sigma points (UKF), and both
    // agree to first order for a small covariance.
    let model = FiveBarConsistent::default();
    let mut settings = consistent_settings();
    settings.initial_covariance *= 1e-4;
    let u = SVector::from(paper::INPUT);
    let ekf = ConsistentExtendedKalmanFilter::new(settings).unwrap();
    let ukf = ConsistentAdditiveUnscentedKalmanFilter::new(settings, UnscentedScaling::PAPER).unwrap();
    let a = ekf.output_moments::<FiveBarConsistent, 12>(&model, &u).unwrap();
    let b = ukf.output_moments::<FiveBarConsistent, 12>(&model, &u).unwrap();
    let truth = model.outputs(ekf.state(), &u);
    assert!((a.mean - truth).abs().max() < 1e-12);
    assert!(a.covariance[(8, 8)] > 0.0);
    let relative = (a.covariance - b.covariance).abs().max() / a.covariance.abs().max();
    assert!(relative < 1e-2, "EKF and UKF output covariances differ by {relative:e}");
}

/// `output_mean` is `output_moments`' mean, and `output_deviations` its mean and the square roots
/// of its covariance's diagonal, bit for bit, after a run of `filter`.
fn assert_output_mean_is_the_moments_mean<F: Filter<8, 2, 4> + Clone>(filter: F) {
    let model = FiveBarConsistent::default();
    let s = scenario(1);
    let mut estimator = Estimator::<F, FiveBarConsistent, 8, 2, 4, 12>::new(model, filter, Initialisation::AsGiven);
    for k in 0..ROWS {
        estimator.step(s.times[k], &s.measurements[k], &s.inputs[k]).unwrap();
    }
    let (mean, repair) = estimator.output_mean().unwrap();
    let moments = estimator.output_moments().unwrap();
    assert_eq!((mean, repair), (moments.mean, moments.repair));
    let outputs = estimator.output_deviations().unwrap();
    let expected = moments.covariance.diagonal().map(|v| v.max(0.0).sqrt());
    assert_eq!((outputs.mean, outputs.standard_deviations, outputs.repair), (moments.mean, expected, moments.repair));
}

#[test]
fn output_mean_and_deviations_are_those_of_the_output_moments() {
    let settings = consistent_settings();
    assert_output_mean_is_the_moments_mean(ConsistentExtendedKalmanFilter::new(settings).unwrap());
    assert_output_mean_is_the_moments_mean(
        ConsistentAdditiveUnscentedKalmanFilter::new(settings, UnscentedScaling::PAPER).unwrap(),
    );
    assert_output_mean_is_the_moments_mean(
        ConsistentUnscentedKalmanFilter::new(settings, UnscentedScaling::PAPER).unwrap(),
    );
    assert_output_mean_is_the_moments_mean(
        ConsistentAdditiveSquareRootUnscentedKalmanFilter::new(settings, UnscentedScaling::PAPER).unwrap(),
    );
    assert_output_mean_is_the_moments_mean(
        ConsistentSquareRootUnscentedKalmanFilter::new(settings, UnscentedScaling::PAPER).unwrap(),
    );
}
