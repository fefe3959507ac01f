//! On a linear model every filter must equal the Kalman filter written out here in closed
//! form: the RK4 map of `x' = A x + B u` is exactly `Φ x + Γ u` with the fourth-order Taylor
//! polynomials below, its Jacobian is Φ, and the unscented transform of a linear map is exact.

use fastarm_core::error::{DataError, EstimationError};
use fastarm_core::estimate::ekf::Iteration;
use fastarm_core::estimate::engine::SmoothedBuffers;
use fastarm_core::estimate::run::{Log, run, run_smoothed};
use fastarm_core::estimate::{
    AdditiveSquareRootUnscentedKalmanFilter, AdditiveUnscentedKalmanFilter, Estimator, ExtendedKalmanFilter, Filter,
    FilterSettings, Initialisation, OnlineEstimator, SquareRootUnscentedKalmanFilter, UnscentedKalmanFilter,
    UnscentedScaling,
};
use fastarm_core::{Model, Outputs, Quantity, Real};
use nalgebra::{SMatrix, SVector, matrix, vector};

const TOLERANCE: f64 = 1e-9;

/// Two coupled damped oscillators, the first forced; positions measured.
#[derive(Debug, Clone, Copy)]
struct Linear;

fn a() -> SMatrix<f64, 4, 4> {
    matrix![
        0.0, 1.0, 0.0, 0.0;
        -4.0, -0.3, 1.0, 0.0;
        0.0, 0.0, 0.0, 1.0;
        0.5, 0.0, -9.0, -0.2
    ]
}

fn b() -> SVector<f64, 4> {
    vector![0.0, 1.0, 0.0, 0.5]
}

fn h() -> SMatrix<f64, 2, 4> {
    matrix![
        1.0, 0.0, 0.0, 0.0;
        0.0, 0.0, 1.0, 0.0
    ]
}

fn c() -> SMatrix<f64, 3, 4> {
    matrix![
        1.0, 0.0, 1.0, 0.0;
        0.0, 1.0, 0.0, -1.0;
        0.5, 0.0, 0.0, 2.0
    ]
}

const fn quantity(name: &'static str) -> Quantity {
    Quantity { name, unit: "1", description: "test quantity" }
}

impl Model<4, 1, 2> for Linear {
    const NAME: &'static str = "linear-test";
    const STATES: [Quantity; 4] = [quantity("x1"), quantity("x2"), quantity("x3"), quantity("x4")];
    const INPUTS: [Quantity; 1] = [quantity("u")];
    const MEASUREMENTS: [Quantity; 2] = [quantity("z1"), quantity("z2")];

    fn dynamics<T: Real>(&self, x: &SVector<T, 4>, u: &SVector<f64, 1>) -> SVector<T, 4> {
        let (a, b) = (a(), b());
        SVector::from_fn(|i, _| (0..4).fold(T::from(b[i] * u[0]), |sum, j| sum + x[j] * a[(i, j)]))
    }

    fn measure<T: Real>(&self, x: &SVector<T, 4>) -> SVector<T, 2> {
        let h = h();
        SVector::from_fn(|i, _| (0..4).fold(T::from(0.0), |sum, j| sum + x[j] * h[(i, j)]))
    }
}

impl Outputs<4, 1, 3> for Linear {
    const OUTPUTS: [Quantity; 3] = [quantity("y1"), quantity("y2"), quantity("y3")];

    fn outputs<T: Real>(&self, x: &SVector<T, 4>, _u: &SVector<f64, 1>) -> SVector<T, 3> {
        let c = c();
        SVector::from_fn(|i, _| (0..4).fold(T::from(0.0), |sum, j| sum + x[j] * c[(i, j)]))
    }
}

/// `(Φ, Γ)` of the RK4 map over `dt`: `x⁺ = Φ x + Γ u`.
fn transition(dt: f64) -> (SMatrix<f64, 4, 4>, SVector<f64, 4>) {
    let ha = a() * dt;
    let i = SMatrix::<f64, 4, 4>::identity();
    let ha2 = ha * ha;
    let ha3 = ha2 * ha;
    let phi = i + ha + ha2 / 2.0 + ha3 / 6.0 + ha3 * ha / 24.0;
    (phi, (i + ha / 2.0 + ha2 / 6.0 + ha3 / 24.0) * b() * dt)
}

/// Closed-form Kalman filter on the reduced measurement.
#[derive(Clone)]
struct KalmanFilter {
    x: SVector<f64, 4>,
    p: SMatrix<f64, 4, 4>,
    q: SMatrix<f64, 4, 4>,
    r: SMatrix<f64, 2, 2>,
}

struct KalmanUpdate {
    innovation: Vec<f64>,
    innovation_covariance: Vec<Vec<f64>>,
    nis: f64,
}

impl KalmanFilter {
    fn predict(&mut self, u: f64, dt: f64) {
        let (phi, gamma) = transition(dt);
        self.x = phi * self.x + gamma * u;
        self.p = phi * self.p * phi.transpose() + self.q;
    }

    /// Update with the rows of `z` that are not NaN, by explicit reduction and inversion.
    fn update(&mut self, z: &SVector<f64, 2>) -> Option<KalmanUpdate> {
        let rows: Vec<usize> = (0..2).filter(|&i| !z[i].is_nan()).collect();
        if rows.is_empty() {
            return None;
        }
        let m = rows.len();
        let h = h();
        let hr = nalgebra::DMatrix::from_fn(m, 4, |i, j| h[(rows[i], j)]);
        let rr = nalgebra::DMatrix::from_fn(m, m, |i, j| self.r[(rows[i], rows[j])]);
        let zr = nalgebra::DVector::from_fn(m, |i, _| z[rows[i]]);
        let p = nalgebra::DMatrix::from_column_slice(4, 4, self.p.as_slice());
        let x = nalgebra::DVector::from_column_slice(self.x.as_slice());
        let s = &hr * &p * hr.transpose() + rr;
        let s_inv = s.clone().try_inverse().unwrap();
        let k = &p * hr.transpose() * &s_inv;
        let nu = zr - &hr * &x;
        let x_new = x + &k * &nu;
        let p_new = (nalgebra::DMatrix::identity(4, 4) - &k * &hr) * p;
        self.x = SVector::from_column_slice(x_new.as_slice());
        self.p = SMatrix::from_column_slice(p_new.as_slice());
        Some(KalmanUpdate {
            innovation: nu.iter().copied().collect(),
            innovation_covariance: (0..m).map(|i| (0..m).map(|j| s[(i, j)]).collect()).collect(),
            nis: (nu.transpose() * s_inv * &nu)[(0, 0)],
        })
    }
}

fn settings() -> FilterSettings<4, 2> {
    let l = matrix![
        0.5, 0.0, 0.0, 0.0;
        0.1, 0.8, 0.0, 0.0;
        -0.2, 0.05, 0.3, 0.0;
        0.0, 0.3, -0.1, 0.6
    ];
    let lq = matrix![
        0.05, 0.0, 0.0, 0.0;
        0.01, 0.2, 0.0, 0.0;
        0.0, 0.02, 0.04, 0.0;
        0.0, 0.0, 0.05, 0.3
    ];
    FilterSettings::new(
        vector![0.3, -0.2, 0.1, 0.4],
        l * l.transpose(),
        lq * lq.transpose(),
        matrix![0.04, 0.01; 0.01, 0.09],
    )
}

fn reference() -> KalmanFilter {
    let s = settings();
    KalmanFilter { x: s.initial_state, p: s.initial_covariance, q: s.process_noise, r: s.measurement_noise }
}

/// Inputs, periods and measurements; row 3 misses z2, row 5 misses z1, row 6 misses both.
fn steps() -> Vec<(f64, f64, SVector<f64, 2>)> {
    let nan = f64::NAN;
    vec![
        (1.0, 0.02, vector![0.31, 0.12]),
        (0.5, 0.03, vector![0.29, 0.08]),
        (-1.0, 0.01, vector![0.35, 0.15]),
        (0.0, 0.05, vector![0.25, nan]),
        (2.0, 0.02, vector![0.20, 0.05]),
        (1.5, 0.04, vector![nan, 0.02]),
        (1.0, 0.02, vector![nan, nan]),
        (-0.5, 0.03, vector![0.10, -0.05]),
        (0.3, 0.02, vector![0.12, -0.02]),
    ]
}

fn largest_difference<const R: usize, const C: usize>(a: &SMatrix<f64, R, C>, b: &SMatrix<f64, R, C>) -> f64 {
    (a - b).abs().max()
}

/// Runs `filter` and the closed-form Kalman filter side by side; returns the largest deviation
/// of any compared quantity.
fn deviation_from_kalman<F: Filter<4, 1, 2>>(filter: &mut F) -> f64 {
    let mut reference = reference();
    let mut worst: f64 = 0.0;
    let check = |worst: &mut f64, value: f64, what: &str, step: usize| {
        assert!(value <= TOLERANCE, "{what} at step {step} deviates by {value:e}");
        *worst = worst.max(value);
    };
    for (step, (u, dt, z)) in steps().into_iter().enumerate() {
        filter.predict(&Linear, &vector![u], dt).unwrap();
        reference.predict(u, dt);
        check(&mut worst, largest_difference(filter.state(), &reference.x), "predicted state", step);
        check(&mut worst, largest_difference(filter.covariance(), &reference.p), "predicted covariance", step);

        let report = filter.update(&Linear, &z).unwrap();
        let expected = reference.update(&z);
        check(&mut worst, largest_difference(filter.state(), &reference.x), "updated state", step);
        check(&mut worst, largest_difference(filter.covariance(), &reference.p), "updated covariance", step);
        match expected {
            None => {
                assert!(report.is_skipped() && report.innovation.iter().all(|v| v.is_nan()), "step {step}");
                assert!(report.normalised_innovation_squared.is_nan());
            }
            Some(expected) => {
                let rows: Vec<usize> = (0..2).filter(|&i| !z[i].is_nan()).collect();
                assert_eq!(report.rows_used, rows.len());
                for (a, &i) in rows.iter().enumerate() {
                    check(&mut worst, (report.innovation[i] - expected.innovation[a]).abs(), "innovation", step);
                    for (b, &j) in rows.iter().enumerate() {
                        let s = report.innovation_covariance[(i, j)];
                        check(
                            &mut worst,
                            (s - expected.innovation_covariance[a][b]).abs(),
                            "innovation covariance",
                            step,
                        );
                    }
                }
                for i in (0..2).filter(|&i| z[i].is_nan()) {
                    assert!(report.innovation[i].is_nan(), "missing innovation {i} must be NaN");
                    assert!(report.innovation_covariance[(i, i)].is_nan());
                }
                check(&mut worst, (report.normalised_innovation_squared - expected.nis).abs(), "NIS", step);
            }
        }
    }
    let moments = filter.output_moments::<Linear, 3>(&Linear, &vector![0.0]).unwrap();
    check(&mut worst, largest_difference(&moments.mean, &(c() * reference.x)), "output mean", 99);
    check(
        &mut worst,
        largest_difference(&moments.covariance, &(c() * reference.p * c().transpose())),
        "output covariance",
        99,
    );
    assert_eq!(filter.diagnostics().skipped_updates, 1);
    assert_eq!(filter.diagnostics().updates, steps().len() as u64 - 1);
    assert_eq!(filter.diagnostics().repairs(), 0);
    worst
}

const SCALINGS: [UnscentedScaling; 4] = [
    UnscentedScaling::PAPER,
    UnscentedScaling { alpha: 0.5, beta: 2.0, kappa: 0.0 },
    UnscentedScaling { alpha: 1.0, beta: 0.0, kappa: 1.0 },
    UnscentedScaling { alpha: 1.0, beta: 2.0, kappa: -1.0 },
];

#[test]
fn extended_kalman_filter_equals_the_closed_form_kalman_filter() {
    let worst = deviation_from_kalman(&mut ExtendedKalmanFilter::new(settings()).unwrap());
    println!("EKF: largest deviation from the closed-form KF {worst:e}");
}

#[test]
fn iterated_extended_kalman_filter_equals_the_closed_form_kalman_filter() {
    let mut filter = ExtendedKalmanFilter::iterated(settings(), Iteration::DEFAULT).unwrap();
    let worst = deviation_from_kalman(&mut filter);
    println!("iterated EKF: largest deviation from the closed-form KF {worst:e}");
}

#[test]
fn additive_unscented_filter_equals_the_closed_form_kalman_filter() {
    for scaling in SCALINGS {
        let mut filter = AdditiveUnscentedKalmanFilter::<4, 2, 9>::new(settings(), scaling).unwrap();
        let worst = deviation_from_kalman(&mut filter);
        println!("additive UKF {scaling:?}: largest deviation from the closed-form KF {worst:e}");
    }
}

#[test]
fn augmented_unscented_filter_equals_the_closed_form_kalman_filter() {
    for scaling in SCALINGS {
        let mut filter = UnscentedKalmanFilter::<4, 2, 10, 21>::new(settings(), scaling).unwrap();
        let worst = deviation_from_kalman(&mut filter);
        println!("augmented UKF {scaling:?}: largest deviation from the closed-form KF {worst:e}");
    }
}

#[test]
fn additive_square_root_unscented_filter_equals_the_closed_form_kalman_filter() {
    for scaling in SCALINGS {
        let mut filter = AdditiveSquareRootUnscentedKalmanFilter::<4, 2, 9>::new(settings(), scaling).unwrap();
        let worst = deviation_from_kalman(&mut filter);
        println!("additive square-root UKF {scaling:?}: largest deviation from the closed-form KF {worst:e}");
    }
}

#[test]
fn augmented_square_root_unscented_filter_equals_the_closed_form_kalman_filter() {
    for scaling in SCALINGS {
        let mut filter = SquareRootUnscentedKalmanFilter::<4, 2, 10, 21>::new(settings(), scaling).unwrap();
        let worst = deviation_from_kalman(&mut filter);
        println!("augmented square-root UKF {scaling:?}: largest deviation from the closed-form KF {worst:e}");
    }
}

#[test]
fn augmented_filter_updates_without_a_preceding_prediction() {
    // The runner's first row is an update only: the augmented form then draws its points from
    // the current estimate without process noise.
    fn check<F: Filter<4, 1, 2>>(mut filter: F) {
        let mut reference = reference();
        let z = vector![0.33, 0.05];
        filter.update(&Linear, &z).unwrap();
        reference.update(&z);
        assert!(largest_difference(filter.state(), &reference.x) <= TOLERANCE);
        assert!(largest_difference(filter.covariance(), &reference.p) <= TOLERANCE);
    }
    check(UnscentedKalmanFilter::<4, 2, 10, 21>::new(settings(), UnscentedScaling::PAPER).unwrap());
    check(SquareRootUnscentedKalmanFilter::<4, 2, 10, 21>::new(settings(), UnscentedScaling::PAPER).unwrap());
}

/// A Gaussian estimate per row.
type Estimates = Vec<(SVector<f64, 4>, SMatrix<f64, 4, 4>)>;

/// The closed-form Kalman filter over rows with the engine's convention: per row the filtered
/// estimate, and per row after the first the prediction into it.
fn closed_form_pass(
    times: &[f64],
    inputs: &[SVector<f64, 1>],
    measurements: &[SVector<f64, 2>],
) -> (Estimates, Estimates) {
    let mut reference = reference();
    let (mut filtered, mut predicted) = (Vec::new(), Vec::new());
    for k in 0..times.len() {
        if k > 0 {
            reference.predict(inputs[k - 1][0], times[k] - times[k - 1]);
            predicted.push((reference.x, reference.p));
        }
        reference.update(&measurements[k]);
        filtered.push((reference.x, reference.p));
    }
    (filtered, predicted)
}

/// A log of uneven rows: row 2 misses z2, row 3 both.
fn log_rows() -> ([f64; 7], Vec<SVector<f64, 1>>, Vec<SVector<f64, 2>>) {
    let times = [0.0, 0.02, 0.05, 0.06, 0.11, 0.13, 0.2];
    let inputs = [1.0, 0.5, -1.0, 0.0, 2.0, 7.0, 0.0].iter().map(|&u| vector![u]).collect();
    let nan = f64::NAN;
    let measurements = vec![
        vector![0.30, 0.11],
        vector![0.31, 0.12],
        vector![0.29, nan],
        vector![nan, nan],
        vector![0.35, 0.15],
        vector![0.25, 0.1],
        vector![0.2, 0.3],
    ];
    (times, inputs, measurements)
}

#[test]
fn runner_follows_the_row_convention() {
    let (times, inputs, measurements) = log_rows();
    let (expected_states, _) = closed_form_pass(&times, &inputs, &measurements);
    fn check<F: Filter<4, 1, 2> + Clone + Send + Sync + 'static>(
        filter: F,
        times: &[f64],
        measurements: &[SVector<f64, 2>],
        inputs: &[SVector<f64, 1>],
        expected: &[(SVector<f64, 4>, SMatrix<f64, 4, 4>)],
    ) {
        let mut estimator = Estimator::<F, Linear, 4, 1, 2, 3>::new(Linear, filter, Initialisation::AsGiven);
        for (k, (x, p)) in expected.iter().enumerate() {
            estimator.step(times[k], &measurements[k], &inputs[k]).unwrap();
            assert!(largest_difference(estimator.filter().state(), x) <= TOLERANCE, "row {k}");
            assert!(largest_difference(estimator.filter().covariance(), p) <= TOLERANCE, "row {k}");
            let outputs = estimator.output_moments().unwrap();
            let y_std = (c() * p * c().transpose()).diagonal().map(f64::sqrt);
            assert!(largest_difference(&outputs.covariance.diagonal().map(f64::sqrt), &y_std) <= 1e-8, "row {k}");
            assert!(largest_difference(&outputs.mean, &(c() * x)) <= TOLERANCE, "row {k}");
        }
        // The batch runner over the same rows gives the engine's numbers and its bookkeeping.
        let last_state = *estimator.filter().state();
        estimator.reset();
        let (z, u) = (flat(measurements), flat(inputs));
        let run = run(&mut estimator, &Log { times, measurements: &z, inputs: &u }).unwrap();
        assert_eq!(run.rows, times.len());
        assert_eq!(&run.states[run.states.len() - 4..], last_state.as_slice());
        assert_eq!(run.rows_used, vec![2, 2, 1, 0, 2, 2, 2]);
        assert!(run.innovations[6..8].iter().all(|v| v.is_nan()) && run.innovations[5].is_nan());
        assert_eq!(run.diagnostics.skipped_updates, 1);
        assert_eq!(run.diagnostics.predictions, 6);
    }
    check(ExtendedKalmanFilter::new(settings()).unwrap(), &times, &measurements, &inputs, &expected_states);
    let ukf = AdditiveUnscentedKalmanFilter::<4, 2, 9>::new(settings(), UnscentedScaling::PAPER).unwrap();
    check(ukf, &times, &measurements, &inputs, &expected_states);
    let augmented = UnscentedKalmanFilter::<4, 2, 10, 21>::new(settings(), UnscentedScaling::PAPER).unwrap();
    check(augmented, &times, &measurements, &inputs, &expected_states);
    let square_root =
        AdditiveSquareRootUnscentedKalmanFilter::<4, 2, 9>::new(settings(), UnscentedScaling::PAPER).unwrap();
    check(square_root, &times, &measurements, &inputs, &expected_states);
    let square_root =
        SquareRootUnscentedKalmanFilter::<4, 2, 10, 21>::new(settings(), UnscentedScaling::PAPER).unwrap();
    check(square_root, &times, &measurements, &inputs, &expected_states);
}

/// The smoothed means as the batch least-squares solution of the whole linear-Gaussian problem:
/// the prior on x₀, each transition `x_k − Φ x_{k−1} − Γ u` with weight Q⁻¹, each available
/// measurement with weight R⁻¹ (of its rows); the covariance is the inverse of the normal
/// matrix. Independent of any recursion.
fn batch_least_squares(
    times: &[f64],
    measurements: &[SVector<f64, 2>],
    inputs: &[SVector<f64, 1>],
) -> Vec<(SVector<f64, 4>, SMatrix<f64, 4, 4>)> {
    use nalgebra::{DMatrix, DVector};
    let s = settings();
    let n = times.len();
    let mut normal = DMatrix::<f64>::zeros(4 * n, 4 * n);
    let mut rhs = DVector::<f64>::zeros(4 * n);
    let mut add = |blocks: &[(usize, SMatrix<f64, 4, 4>)], target: SVector<f64, 4>, weight: SMatrix<f64, 4, 4>| {
        for &(i, a) in blocks {
            for &(j, b) in blocks {
                let mut view = normal.view_mut((4 * i, 4 * j), (4, 4));
                view += a.transpose() * weight * b;
            }
            let mut view = rhs.rows_mut(4 * i, 4);
            view += a.transpose() * weight * target;
        }
    };
    let identity = SMatrix::<f64, 4, 4>::identity();
    add(&[(0, identity)], s.initial_state, s.initial_covariance.try_inverse().unwrap());
    let q_inverse = s.process_noise.try_inverse().unwrap();
    for k in 1..n {
        let (phi, gamma) = transition(times[k] - times[k - 1]);
        add(&[(k, identity), (k - 1, -phi)], gamma * inputs[k - 1][0], q_inverse);
    }
    for (k, z) in measurements.iter().enumerate() {
        let rows: Vec<usize> = (0..2).filter(|&i| !z[i].is_nan()).collect();
        if rows.is_empty() {
            continue;
        }
        let r = DMatrix::from_fn(rows.len(), rows.len(), |i, j| s.measurement_noise[(rows[i], rows[j])]);
        let h_rows = DMatrix::from_fn(rows.len(), 4, |i, j| h()[(rows[i], j)]);
        let weight = h_rows.transpose() * r.try_inverse().unwrap();
        let z_rows = DVector::from_fn(rows.len(), |i, _| z[rows[i]]);
        let mut view = normal.view_mut((4 * k, 4 * k), (4, 4));
        view += &weight * &h_rows;
        let mut view = rhs.rows_mut(4 * k, 4);
        view += &weight * z_rows;
    }
    let covariance = normal.try_inverse().unwrap();
    let mean = &covariance * rhs;
    (0..n)
        .map(|k| {
            let x = SVector::from_fn(|i, _| mean[4 * k + i]);
            (x, SMatrix::from_fn(|i, j| covariance[(4 * k + i, 4 * k + j)]))
        })
        .collect()
}

/// On the linear model every filter's smoother equals the closed-form Rauch–Tung–Striebel
/// recursion over the closed-form Kalman filter and the batch least-squares solution, to 1e-9,
/// with a row missing a component and a row missing both; no smoothed variance exceeds the
/// filtered one.
#[test]
fn every_filter_smooths_to_the_closed_form_and_the_batch_solution() {
    let (times, inputs, measurements) = log_rows();
    // Closed-form RTS over the closed-form KF.
    let (filtered, predicted) = closed_form_pass(&times, &inputs, &measurements);
    let mut expected = filtered.clone();
    for k in (0..times.len() - 1).rev() {
        let (phi, _) = transition(times[k + 1] - times[k]);
        let (x, p) = filtered[k];
        let (x_pred, p_pred) = predicted[k];
        let gain = p * phi.transpose() * p_pred.try_inverse().unwrap();
        expected[k] =
            (x + gain * (expected[k + 1].0 - x_pred), p + gain * (expected[k + 1].1 - p_pred) * gain.transpose());
    }
    let batch = batch_least_squares(&times, &measurements, &inputs);
    for k in 0..times.len() {
        assert!(largest_difference(&expected[k].0, &batch[k].0) <= TOLERANCE, "row {k}: RTS against batch");
        assert!(largest_difference(&expected[k].1, &batch[k].1) <= TOLERANCE, "row {k}: RTS against batch");
    }
    fn check<F: Filter<4, 1, 2> + Clone + Send + Sync + 'static>(
        filter: F,
        times: &[f64],
        measurements: &[SVector<f64, 2>],
        inputs: &[SVector<f64, 1>],
        expected: &[(SVector<f64, 4>, SMatrix<f64, 4, 4>)],
        filtered: &[(SVector<f64, 4>, SMatrix<f64, 4, 4>)],
    ) {
        let mut estimator = Estimator::<F, Linear, 4, 1, 2, 3>::new(Linear, filter, Initialisation::AsGiven);
        let (z, u) = (flat(measurements), flat(inputs));
        let run = run_smoothed(&mut estimator, &Log { times, measurements: &z, inputs: &u }).unwrap();
        for (k, (x, p)) in expected.iter().enumerate() {
            let state = SVector::<f64, 4>::from_column_slice(&run.states[4 * k..4 * k + 4]);
            assert!(largest_difference(&state, x) <= TOLERANCE, "row {k}: {state} against {x}");
            let std = SVector::<f64, 4>::from_column_slice(&run.state_standard_deviations[4 * k..4 * k + 4]);
            assert!(largest_difference(&std, &p.diagonal().map(f64::sqrt)) <= 1e-8, "row {k}");
            assert!(std.iter().zip(filtered[k].1.diagonal().iter()).all(|(s, v)| *s <= v.sqrt() + 1e-12), "row {k}");
            let y = SVector::<f64, 3>::from_column_slice(&run.output_means[3 * k..3 * k + 3]);
            assert!(largest_difference(&y, &(c() * x)) <= TOLERANCE, "row {k}");
        }
        assert_eq!(run.rows_used, vec![2, 2, 1, 0, 2, 2, 2], "the forward pass's bookkeeping stays");
        assert!(estimator.smoothed().is_err(), "the recording ends with the run");
        let whole = [run.states, run.state_standard_deviations, run.output_means, run.output_standard_deviations];
        for segment in [1, 3, 7] {
            let log = Log { times, measurements: &z, inputs: &u };
            for (part, (got, want)) in
                smoothed_in_segments(&mut estimator, &log, segment).iter().zip(&whole).enumerate()
            {
                let first = got.iter().zip(want).position(|(a, b)| a.to_bits() != b.to_bits());
                assert_eq!(first, None, "{}: segments of {segment} rows, part {part}", std::any::type_name::<F>());
            }
        }
    }
    let (t, m, i, e, f) = (&times, &measurements, &inputs, &expected, &filtered);
    check(ExtendedKalmanFilter::new(settings()).unwrap(), t, m, i, e, f);
    for scaling in SCALINGS {
        check(AdditiveUnscentedKalmanFilter::<4, 2, 9>::new(settings(), scaling).unwrap(), t, m, i, e, f);
        check(UnscentedKalmanFilter::<4, 2, 10, 21>::new(settings(), scaling).unwrap(), t, m, i, e, f);
        check(AdditiveSquareRootUnscentedKalmanFilter::<4, 2, 9>::new(settings(), scaling).unwrap(), t, m, i, e, f);
        check(SquareRootUnscentedKalmanFilter::<4, 2, 10, 21>::new(settings(), scaling).unwrap(), t, m, i, e, f);
    }
}

/// The smoother over `log` segment by segment from its end, through the packed forward rows, as
/// a log too long for memory is smoothed: states, their standard deviations, outputs, theirs.
fn smoothed_in_segments(estimator: &mut dyn OnlineEstimator, log: &Log<'_>, segment: usize) -> [Vec<f64>; 4] {
    estimator.reset();
    estimator.record(true);
    run(estimator, log).unwrap();
    let (packed, width, rows) = (estimator.drain_recorded(), estimator.forward_row_length(), log.times.len());
    let (n, q) = (estimator.dimensions().states, estimator.dimensions().outputs);
    let [mut states, mut state_std] = [vec![0.0; rows * n], vec![0.0; rows * n]];
    let [mut outputs, mut output_std] = [vec![0.0; rows * q], vec![0.0; rows * q]];
    let mut next: Option<(Vec<f64>, Vec<f64>)> = None;
    for start in (0..rows).step_by(segment).rev() {
        let end = (start + segment).min(rows);
        let mut first = vec![0.0; n + n * (n + 1) / 2];
        let out = SmoothedBuffers {
            states: &mut states[start * n..end * n],
            state_std: &mut state_std[start * n..end * n],
            outputs: &mut outputs[start * q..end * q],
            output_std: &mut output_std[start * q..end * q],
            first: &mut first,
        };
        let after = next.as_ref().map(|(row, estimate)| (row.as_slice(), estimate.as_slice()));
        estimator.smooth_segment(&packed[start * width..end * width], after, start, out).unwrap();
        next = Some((packed[start * width..(start + 1) * width].to_vec(), first));
    }
    estimator.record(false);
    [states, state_std, outputs, output_std]
}

fn flat<const N: usize>(rows: &[SVector<f64, N>]) -> Vec<f64> {
    rows.iter().flat_map(|row| row.iter().copied()).collect()
}

#[test]
fn runner_errors_name_the_row() {
    let filter = ExtendedKalmanFilter::new(settings()).unwrap();
    let mut estimator = Estimator::<_, Linear, 4, 1, 2, 3>::new(Linear, filter, Initialisation::AsGiven);
    let inputs = flat(&[vector![0.0]; 3]);
    let z = flat(&[vector![0.0, 0.0]; 3]);
    let mut message = |times: &[f64], measurements: &[f64], inputs: &[f64]| match run(
        &mut estimator,
        &Log { times, measurements, inputs },
    ) {
        Err(fastarm_core::Error::Data(DataError::Input(m))) => m,
        other => panic!("expected an input error, got {other:?}"),
    };
    let m = message(&[0.0, 0.1, 0.1], &z, &inputs);
    assert!(m.contains("row 2") && m.contains("strictly"), "{m}");
    let m = message(&[0.0, f64::NAN, 0.2], &z, &inputs);
    assert!(m.contains("row 1"), "{m}");
    let bad_z = flat(&[vector![0.0, 0.0], vector![0.0, f64::INFINITY], vector![0.0, 0.0]]);
    let m = message(&[0.0, 0.1, 0.2], &bad_z, &inputs);
    assert!(m.contains("row 1") && m.contains("measurement 1"), "{m}");
    let bad_u = flat(&[vector![0.0], vector![f64::NAN], vector![0.0]]);
    let m = message(&[0.0, 0.1, 0.2], &z, &bad_u);
    assert!(m.contains("row 1") && m.contains("input 0"), "{m}");
    let m = message(&[0.0, 0.1], &z, &inputs);
    assert!(m.contains("lengths"), "{m}");
    // Nothing was filtered: the checks run before the first step.
    assert_eq!(OnlineEstimator::diagnostics(&estimator).updates, 0);
}

fn input_error<T: std::fmt::Debug>(result: Result<T, fastarm_core::Error>) -> String {
    match result {
        Err(fastarm_core::Error::Estimation(EstimationError::Input(m))) => m,
        other => panic!("expected an input error, got {other:?}"),
    }
}

#[test]
fn invalid_settings_are_errors_that_name_them() {
    let mut s = settings();
    s.initial_state[2] = f64::NAN;
    let m = input_error(ExtendedKalmanFilter::new(s));
    assert!(m.contains("x0") && m.contains("entry 2") && m.contains("NaN"), "{m}");

    let mut s = settings();
    s.process_noise[(1, 3)] += 0.1;
    let m = input_error(ExtendedKalmanFilter::new(s));
    assert!(m.contains("Q") && m.contains("not symmetric") && m.contains("(3, 1)"), "{m}");

    let mut s = settings();
    s.process_noise[(0, 0)] = -0.01;
    let m = input_error(ExtendedKalmanFilter::new(s));
    assert!(m.contains("Q") && m.contains("semi-definite") && m.contains("eigenvalue"), "{m}");

    let mut s = settings();
    s.measurement_noise = SMatrix::zeros();
    let m = input_error(ExtendedKalmanFilter::new(s));
    assert!(m.contains("R") && m.contains("positive definite"), "{m}");

    let mut s = settings();
    s.initial_covariance[(3, 3)] = f64::INFINITY;
    let m = input_error(ExtendedKalmanFilter::new(s));
    assert!(m.contains("P0") && m.contains("(3, 3)") && m.contains("inf"), "{m}");

    // A singular Q (no noise on some states) is allowed.
    let mut s = settings();
    s.process_noise = SMatrix::from_diagonal(&vector![0.0, 0.1, 0.0, 0.2]);
    assert!(UnscentedKalmanFilter::<4, 2, 10, 21>::new(s, UnscentedScaling::PAPER).is_ok());

    let bad = UnscentedScaling { alpha: 0.0, ..UnscentedScaling::PAPER };
    assert!(input_error(AdditiveUnscentedKalmanFilter::<4, 2, 9>::new(settings(), bad)).contains("alpha = 0"));
    let bad = UnscentedScaling { beta: f64::NAN, ..UnscentedScaling::PAPER };
    assert!(input_error(AdditiveUnscentedKalmanFilter::<4, 2, 9>::new(settings(), bad)).contains("beta"));
    let bad = UnscentedScaling { kappa: -4.0, ..UnscentedScaling::PAPER };
    assert!(input_error(AdditiveUnscentedKalmanFilter::<4, 2, 9>::new(settings(), bad)).contains("L = 4"));
    // κ is checked against the augmented dimension L = 10.
    let fine = UnscentedScaling { kappa: -5.0, ..UnscentedScaling::PAPER };
    assert!(UnscentedKalmanFilter::<4, 2, 10, 21>::new(settings(), fine).is_ok());
}

#[test]
fn bad_step_arguments_are_errors_and_change_nothing() {
    let mut filter = AdditiveUnscentedKalmanFilter::<4, 2, 9>::new(settings(), UnscentedScaling::PAPER).unwrap();
    let before = filter.clone();
    assert!(input_error(filter.predict(&Linear, &vector![0.0], 0.0)).contains("time step"));
    assert!(input_error(filter.predict(&Linear, &vector![f64::NAN], 0.01)).contains("input"));
    assert!(input_error(filter.update(&Linear, &vector![0.0, f64::NEG_INFINITY])).contains("measurement 1"));
    assert_eq!(filter, before);
}
