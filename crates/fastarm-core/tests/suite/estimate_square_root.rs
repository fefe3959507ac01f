//! The square-root UKFs (`sr-ukf`, `sr-ukf-additive`): on well-conditioned problems they equal
//! the plain UKF of the same form; where the plain UKF's covariance loses its definiteness to
//! rounding and needs a repair, they carry on without one. (On the linear model they equal the
//! closed-form Kalman filter and smoother: `estimate_linear.rs`.)

use fastarm_core::error::EstimationError;
use fastarm_core::estimate::registry::{
    ConsistentAdditiveSquareRootUnscentedKalmanFilter, ConsistentAdditiveUnscentedKalmanFilter,
    ConsistentSquareRootUnscentedKalmanFilter, ConsistentUnscentedKalmanFilter,
    PaperAdditiveSquareRootUnscentedKalmanFilter, PaperAdditiveUnscentedKalmanFilter,
    PaperSquareRootUnscentedKalmanFilter, PaperUnscentedKalmanFilter,
};
use fastarm_core::estimate::symmetric::smallest_eigenvalue;
use fastarm_core::estimate::{
    AdditiveSquareRootUnscentedKalmanFilter, AdditiveUnscentedKalmanFilter, Estimate, EstimationModel, EstimatorSpec,
    Filter, FilterKind, FilterSettings, RepairPolicy, SquareRootUnscentedKalmanFilter, UnscentedKalmanFilter,
    UnscentedScaling,
};
use fastarm_core::integrate::ReferenceIntegrator;
use fastarm_core::models::fivebar::{FiveBar, FiveBarConsistent, FiveBarPaper};
use fastarm_core::scenarios::fivebar_paper as paper;
use fastarm_core::scenarios::fivebar_paper::{consistent_settings, paper_settings};
use fastarm_core::sim::sensors::GaussianNoise;
use fastarm_core::sim::simulate::simulate;
use fastarm_core::{Model, Outputs, Quantity, Real};
use nalgebra::{SMatrix, SVector, matrix, vector};

/// Rows of the paper scenario compared.
const ROWS: usize = 300;

/// The paper scenario's noisy measurements (u = (2, 5), 14 ms rows, the paper's R).
fn paper_measurements(seed: u64) -> Vec<SVector<f64, 4>> {
    let model = FiveBarConsistent::default();
    let x0: SVector<f64, 8> = SVector::from_fn(|i, _| paper::INITIAL_STATE[i]);
    let inputs = vec![SVector::from(paper::INPUT); ROWS];
    let integrator = ReferenceIntegrator::new(paper::TRUTH_STEP).unwrap();
    let states = simulate(&model, &x0, &inputs, paper::SAMPLE_PERIOD, &integrator).unwrap();
    let mut noise = GaussianNoise::new(&paper_settings().measurement_noise, seed).unwrap();
    states.iter().map(|x| model.measure(x) + noise.sample()).collect()
}

/// Largest relative differences `(state, covariance)` of two estimates: `‖x − x_ref‖∞ / ‖x_ref‖∞`
/// and `max |P − P_ref| / max |P_ref|`.
fn relative_difference<const N: usize>(
    (x, p): (&SVector<f64, N>, &SMatrix<f64, N, N>),
    (x_ref, p_ref): (&SVector<f64, N>, &SMatrix<f64, N, N>),
) -> (f64, f64) {
    ((x - x_ref).abs().max() / x_ref.abs().max(), (p - p_ref).abs().max() / p_ref.abs().max())
}

/// The largest difference of the states in units of the reference's standard deviations,
/// `max_i |x_i − x_ref,i| / √P_ref,ii`: the scale-free measure, dominated by rounding in the
/// unscented sums at α = 0.001 (see the test below).
fn difference_in_deviations<const N: usize>(
    x: &SVector<f64, N>,
    x_ref: &SVector<f64, N>,
    p_ref: &SMatrix<f64, N, N>,
) -> f64 {
    (0..N).map(|i| (x[i] - x_ref[i]).abs() / p_ref[(i, i)].sqrt()).fold(0.0, f64::max)
}

/// How far one filter's run is from another's.
#[derive(Debug, Clone, Copy, Default)]
struct Deviation {
    /// `‖Δx‖∞ / ‖x‖∞`, over every prior, posterior and the final output mean.
    state: f64,
    /// `max |ΔP| / max |P|`, likewise (the output covariance included).
    covariance: f64,
    /// Of the NIS and `ln det S`, relative to max(1, |value|).
    innovation: f64,
    /// The states' difference in standard deviations ([`difference_in_deviations`]).
    in_deviations: f64,
}

/// Runs `filter` and `reference` side by side over `ROWS` rows of the paper scenario by the
/// runner's convention; neither may repair.
fn deviation_over_the_paper_scenario<F, G, M, const NX: usize>(mut filter: F, mut reference: G, model: &M) -> Deviation
where
    F: Filter<NX, 2, 4>,
    G: Filter<NX, 2, 4>,
    M: Model<NX, 2, 4> + Outputs<NX, 2, 12>,
{
    let z = paper_measurements(5);
    let u = SVector::from(paper::INPUT);
    let mut worst = Deviation::default();
    let compare = |worst: &mut Deviation, filter: &F, reference: &G| {
        let (state, covariance) =
            relative_difference((filter.state(), filter.covariance()), (reference.state(), reference.covariance()));
        worst.state = worst.state.max(state);
        worst.covariance = worst.covariance.max(covariance);
        let sigmas = difference_in_deviations(filter.state(), reference.state(), reference.covariance());
        worst.in_deviations = worst.in_deviations.max(sigmas);
    };
    for (k, measurement) in z.iter().enumerate() {
        if k > 0 {
            filter.predict(model, &u, paper::SAMPLE_PERIOD).unwrap();
            reference.predict(model, &u, paper::SAMPLE_PERIOD).unwrap();
            compare(&mut worst, &filter, &reference);
        }
        let a = filter.update(model, measurement).unwrap();
        let b = reference.update(model, measurement).unwrap();
        compare(&mut worst, &filter, &reference);
        let relative = |x: f64, y: f64| (x - y).abs() / y.abs().max(1.0);
        worst.innovation = worst
            .innovation
            .max(relative(a.normalised_innovation_squared, b.normalised_innovation_squared))
            .max(relative(a.log_determinant, b.log_determinant));
    }
    let a = filter.output_moments::<M, 12>(model, &u).unwrap();
    let b = reference.output_moments::<M, 12>(model, &u).unwrap();
    let (mean, covariance) = relative_difference((&a.mean, &a.covariance), (&b.mean, &b.covariance));
    worst.state = worst.state.max(mean);
    worst.covariance = worst.covariance.max(covariance);
    assert_eq!(filter.diagnostics().repairs(), 0, "a repair on a well-conditioned run");
    assert_eq!(reference.diagnostics().repairs(), 0, "a repair on a well-conditioned run");
    worst
}

/// The same settings with x̂₀'s first entry moved by one part in 10¹⁵ (a few ulps).
fn nudged<const NX: usize>(mut settings: FilterSettings<NX, 4>) -> FilterSettings<NX, 4> {
    settings.initial_state[0] *= 1.0 + 1e-15;
    settings
}

/// Both square-root forms against the plain UKF of the same form, on both formulations of the
/// paper scenario (α = 0.001, W₀ ≈ −10⁶): equal to 1e-9 relative in state, covariance, NIS and
/// `ln det S`. In standard deviations the states differ by a few 1e-9: no more than the plain
/// UKF differs from itself when x̂₀ moves by a few ulps (the rounding floor of the unscented sums
/// at this α, printed alongside).
#[test]
fn square_root_filters_equal_the_plain_ukfs_on_the_paper_scenario() {
    let scaling = UnscentedScaling::PAPER;
    let (paper_model, consistent) = (FiveBarPaper::default(), FiveBarConsistent::default());
    let (p, c) = (paper_settings(), consistent_settings());
    let cases = [
        (
            "sr-ukf, paper",
            deviation_over_the_paper_scenario(
                PaperSquareRootUnscentedKalmanFilter::new(p, scaling).unwrap(),
                PaperUnscentedKalmanFilter::new(p, scaling).unwrap(),
                &paper_model,
            ),
            deviation_over_the_paper_scenario(
                PaperUnscentedKalmanFilter::new(nudged(p), scaling).unwrap(),
                PaperUnscentedKalmanFilter::new(p, scaling).unwrap(),
                &paper_model,
            ),
        ),
        (
            "sr-ukf-additive, paper",
            deviation_over_the_paper_scenario(
                PaperAdditiveSquareRootUnscentedKalmanFilter::new(p, scaling).unwrap(),
                PaperAdditiveUnscentedKalmanFilter::new(p, scaling).unwrap(),
                &paper_model,
            ),
            deviation_over_the_paper_scenario(
                PaperAdditiveUnscentedKalmanFilter::new(nudged(p), scaling).unwrap(),
                PaperAdditiveUnscentedKalmanFilter::new(p, scaling).unwrap(),
                &paper_model,
            ),
        ),
        (
            "sr-ukf, consistent",
            deviation_over_the_paper_scenario(
                ConsistentSquareRootUnscentedKalmanFilter::new(c, scaling).unwrap(),
                ConsistentUnscentedKalmanFilter::new(c, scaling).unwrap(),
                &consistent,
            ),
            deviation_over_the_paper_scenario(
                ConsistentUnscentedKalmanFilter::new(nudged(c), scaling).unwrap(),
                ConsistentUnscentedKalmanFilter::new(c, scaling).unwrap(),
                &consistent,
            ),
        ),
        (
            "sr-ukf-additive, consistent",
            deviation_over_the_paper_scenario(
                ConsistentAdditiveSquareRootUnscentedKalmanFilter::new(c, scaling).unwrap(),
                ConsistentAdditiveUnscentedKalmanFilter::new(c, scaling).unwrap(),
                &consistent,
            ),
            deviation_over_the_paper_scenario(
                ConsistentAdditiveUnscentedKalmanFilter::new(nudged(c), scaling).unwrap(),
                ConsistentAdditiveUnscentedKalmanFilter::new(c, scaling).unwrap(),
                &consistent,
            ),
        ),
    ];
    for (name, d, floor) in cases {
        println!(
            "{name:>28} over {ROWS} rows, largest relative difference from the plain UKF: state {:.1e}, \
             covariance {:.1e}, NIS and ln det S {:.1e}, state in σ {:.1e}; the plain UKF with x0 nudged by 1e-15: \
             {:.1e}, {:.1e}, {:.1e}, {:.1e}",
            d.state,
            d.covariance,
            d.innovation,
            d.in_deviations,
            floor.state,
            floor.covariance,
            floor.innovation,
            floor.in_deviations
        );
        // Where the plain UKF's own rounding floor is above 1e-9, within a few times of it.
        let bound = |floor: f64| 1e-9f64.max(4.0 * floor);
        assert!(d.covariance <= bound(floor.covariance), "{name}: {d:?} against {floor:?}");
        assert!(
            d.state <= bound(floor.state) && d.innovation <= bound(floor.innovation),
            "{name}: {d:?} against {floor:?}"
        );
        assert!(d.in_deviations <= bound(floor.in_deviations), "{name}: {d:?} against {floor:?}");
    }
}

/// A position and a velocity, `p' = v`, `v' = u`; the position measured.
#[derive(Debug, Clone, Copy)]
struct Cart;

const fn quantity(name: &'static str) -> Quantity {
    Quantity { name, unit: "1", description: "test quantity" }
}

impl Model<2, 1, 1> for Cart {
    const NAME: &'static str = "cart-test";
    const STATES: [Quantity; 2] = [quantity("p"), quantity("v")];
    const INPUTS: [Quantity; 1] = [quantity("u")];
    const MEASUREMENTS: [Quantity; 1] = [quantity("z")];

    fn dynamics<T: Real>(&self, x: &SVector<T, 2>, u: &SVector<f64, 1>) -> SVector<T, 2> {
        SVector::from([x[1], T::from(u[0])])
    }

    fn measure<T: Real>(&self, x: &SVector<T, 2>) -> SVector<T, 1> {
        SVector::from([x[0]])
    }
}

const CART_STEP: f64 = 0.01;
const CART_ROWS: usize = 50;
/// R of the position sensor, against Q = 100 I per step: `R / Q = 1e-16`.
const ACCURATE: f64 = 1e-14;

/// A very accurate position sensor against a large process noise.
fn accurate_sensor_settings() -> FilterSettings<2, 1> {
    FilterSettings::new(vector![0.0, 1.0], SMatrix::identity(), SMatrix::identity() * 1e2, matrix![ACCURATE])
}

/// The cart moving at unit speed, `z_k = k Δt` without noise.
fn cart_measurement(k: usize) -> SVector<f64, 1> {
    vector![k as f64 * CART_STEP]
}

/// Runs `filter` over the cart's rows; the first error stops it and is returned with its row.
fn run_cart<F: Filter<2, 1, 1>>(filter: &mut F) -> Result<(), (usize, fastarm_core::Error)> {
    for k in 0..CART_ROWS {
        if k > 0 {
            filter.predict(&Cart, &vector![0.0], CART_STEP).map_err(|e| (k, e))?;
        }
        filter.update(&Cart, &cart_measurement(k)).map_err(|e| (k, e))?;
    }
    Ok(())
}

/// The closed-form Kalman filter of the cart, written so that nothing cancels: with
/// `S = P_pp + R`, the posterior `P_pp R / S`, `P_pv R / S`, `P_vv − P_pv² / S` (the RK4 map of
/// the cart is exactly `Φ = [[1, Δt], [0, 1]]`).
fn careful_kalman_filter() -> (SVector<f64, 2>, SMatrix<f64, 2, 2>) {
    let settings = accurate_sensor_settings();
    let (mut x, mut p) = (settings.initial_state, settings.initial_covariance);
    let phi = matrix![1.0, CART_STEP; 0.0, 1.0];
    for k in 0..CART_ROWS {
        if k > 0 {
            x = phi * x;
            p = phi * p * phi.transpose() + settings.process_noise;
        }
        let s = p[(0, 0)] + ACCURATE;
        let innovation = cart_measurement(k)[0] - x[0];
        x += p.column(0) / s * innovation;
        let (pp, pv, vv) = (p[(0, 0)] * ACCURATE / s, p[(0, 1)] * ACCURATE / s, p[(1, 1)] - p[(0, 1)] * p[(0, 1)] / s);
        p = matrix![pp, pv; pv, vv];
    }
    (x, p)
}

/// With `R / Q = 1e-16`, `P⁻ − K P_zz Kᵀ` cancels the position's posterior variance (≈ R)
/// entirely: the plain UKFs' covariance loses its definiteness after almost every update and
/// is repaired at the next prediction (and under the `error` policy they stop). The square-root
/// forms triangularise instead of subtracting: no repair, and the careful closed form's
/// covariance to 1e-6 (position variance), 1e-9 (velocity variance, and the correlation).
#[test]
fn an_accurate_sensor_makes_the_plain_ukfs_repair_and_not_the_square_root_ones() {
    let scaling = UnscentedScaling::PAPER;
    let settings = accurate_sensor_settings();
    let (x, p) = careful_kalman_filter();
    let check_square_root = |name: &str, state: &SVector<f64, 2>, covariance: &SMatrix<f64, 2, 2>, repairs: u64| {
        let position = (covariance[(0, 0)] - p[(0, 0)]).abs() / p[(0, 0)];
        let velocity = (covariance[(1, 1)] - p[(1, 1)]).abs() / p[(1, 1)];
        let correlation = (covariance[(0, 1)] - p[(0, 1)]).abs() / (p[(0, 0)] * p[(1, 1)]).sqrt();
        let state_error = (state - x).component_div(&p.diagonal().map(f64::sqrt)).abs().max();
        println!(
            "{name}: {repairs} repairs; against the careful closed form: position variance {:.3e} (expected \
             {:.3e}, relative {position:.1e}), velocity variance relative {velocity:.1e}, correlation {correlation:.1e}, \
             state {state_error:.1e} σ",
            covariance[(0, 0)],
            p[(0, 0)]
        );
        assert_eq!(repairs, 0, "{name}");
        assert!(position <= 1e-6 && velocity <= 1e-9 && correlation <= 1e-8, "{name}");
        assert!(state_error <= 1e-3, "{name}: state {state} against {x}");
        assert!(smallest_eigenvalue(covariance).1 >= 0.0, "{name}");
    };
    let check_plain = |name: &str, covariance: &SMatrix<f64, 2, 2>, repairs: u64, predictions: u64| {
        println!(
            "{name}: {repairs} repairs of the state covariance in {predictions} predictions; final position \
             variance {:.3e} (expected {:.3e})",
            covariance[(0, 0)],
            p[(0, 0)]
        );
        assert!(repairs > 0, "{name}: expected the plain UKF to repair its covariance");
    };

    let mut plain = UnscentedKalmanFilter::<2, 1, 5, 11>::new(settings, scaling).unwrap();
    run_cart(&mut plain).unwrap();
    let d = plain.diagnostics();
    check_plain("ukf", plain.covariance(), d.state_covariance.count, d.predictions);
    let mut plain = AdditiveUnscentedKalmanFilter::<2, 1, 5>::new(settings, scaling).unwrap();
    run_cart(&mut plain).unwrap();
    let d = plain.diagnostics();
    check_plain("ukf-additive", plain.covariance(), d.state_covariance.count, d.predictions);

    let mut square_root = SquareRootUnscentedKalmanFilter::<2, 1, 5, 11>::new(settings, scaling).unwrap();
    run_cart(&mut square_root).unwrap();
    check_square_root("sr-ukf", square_root.state(), square_root.covariance(), square_root.diagnostics().repairs());
    let mut square_root = AdditiveSquareRootUnscentedKalmanFilter::<2, 1, 5>::new(settings, scaling).unwrap();
    run_cart(&mut square_root).unwrap();
    check_square_root(
        "sr-ukf-additive",
        square_root.state(),
        square_root.covariance(),
        square_root.diagnostics().repairs(),
    );

    // Under the `error` policy the plain UKFs stop with a numerical error; the square-root ones
    // never need the policy.
    let strict = settings.with_repair(RepairPolicy::Error);
    let (row, error) = run_cart(&mut UnscentedKalmanFilter::<2, 1, 5, 11>::new(strict, scaling).unwrap()).unwrap_err();
    println!("ukf under `error`: stops at row {row}: {error}");
    assert!(matches!(error, fastarm_core::Error::Estimation(EstimationError::Numerical(_))));
    let (row, error) =
        run_cart(&mut AdditiveUnscentedKalmanFilter::<2, 1, 5>::new(strict, scaling).unwrap()).unwrap_err();
    println!("ukf-additive under `error`: stops at row {row}: {error}");
    assert!(matches!(error, fastarm_core::Error::Estimation(EstimationError::Numerical(_))));
    run_cart(&mut SquareRootUnscentedKalmanFilter::<2, 1, 5, 11>::new(strict, scaling).unwrap()).unwrap();
    run_cart(&mut AdditiveSquareRootUnscentedKalmanFilter::<2, 1, 5>::new(strict, scaling).unwrap()).unwrap();
}

/// The registry builds both names on every formulation, and they run the paper scenario's rows.
#[test]
fn the_registry_builds_both_square_root_filters() {
    let z = paper_measurements(2);
    for name in ["sr-ukf", "sr-ukf-additive"] {
        let filter = FilterKind::by_name(name).unwrap();
        assert!(filter.description().contains("square-root"));
        for formulation in ["paper", "consistent"] {
            let model = EstimationModel::fivebar(formulation, FiveBar::default()).unwrap();
            let mut estimator = model.build(&EstimatorSpec { filter, ..EstimatorSpec::default() }).unwrap();
            for (k, row) in z.iter().enumerate().take(50) {
                estimator.step(k as f64 * paper::SAMPLE_PERIOD, row.as_slice(), &paper::INPUT).unwrap();
            }
            assert_eq!(estimator.diagnostics().repairs(), 0, "{name} on {formulation}");
        }
    }
}
