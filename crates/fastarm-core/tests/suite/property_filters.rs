//! Property: after every filter step the state covariance is symmetric and positive
//! semi-definite, or the step's repair counter moved; a step that fails leaves the filter as it
//! was. Over random runs of the EKF and both UKFs on the consistent five-bar model: random
//! measurement noise (including 10σ outliers and missing components), random time steps,
//! scaled P0, Q and R, random α, every repair policy; for the unscented filters sometimes an
//! indefinite covariance set mid-run (as a checkpoint restore may), so that the repair path is
//! exercised. Not for the EKF: it propagates P without factorising it and factorises only the
//! innovation covariance, so an indefinite P set from outside can persist unrepaired (by
//! design, see crates/fastarm-core/tests/suite/estimate_repair.rs); from valid settings its Joseph-form update keeps P
//! positive semi-definite, which is what is checked.
//!
//! Also here, as a property over random states and stiffnesses (the test in fivebar_model.rs
//! checks one state): without friction and input the five-bar truth conserves its energy.

use fastarm_core::estimate::registry::{
    ConsistentAdditiveUnscentedKalmanFilter, ConsistentExtendedKalmanFilter, ConsistentUnscentedKalmanFilter,
};
use fastarm_core::estimate::symmetric::smallest_eigenvalue;
use fastarm_core::estimate::{Filter, RepairPolicy, UnscentedScaling};
use fastarm_core::integrate::{ReferenceIntegrator, discrete_step};
use fastarm_core::models::fivebar::{FiveBar, FiveBarConsistent, FiveBarParameters};
use fastarm_core::parameters::with_overrides;
use fastarm_core::scenarios::fivebar_paper as paper;
use fastarm_core::scenarios::fivebar_paper::consistent_settings;
use nalgebra::{SMatrix, SVector};
use proptest::prelude::*;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

const POLICIES: [RepairPolicy; 4] = [
    RepairPolicy::Error,
    RepairPolicy::jitter(),
    RepairPolicy::clamp_eigenvalues(),
    RepairPolicy::NearestPositiveDefinite,
];

/// One random run's settings (the proptest input).
#[derive(Debug, Clone)]
struct Scenario {
    seed: u64,
    initial_scale: f64,
    process_scale: f64,
    measurement_scale: f64,
    alpha: f64,
    policy: usize,
    steps: usize,
    /// Step at which an indefinite covariance is set, if any.
    indefinite_at: Option<usize>,
}

fn scenarios() -> impl Strategy<Value = Scenario> {
    (
        any::<u64>(),
        -4.0f64..2.0,
        -8.0f64..2.0,
        -3.0f64..2.0,
        -3.0f64..0.0,
        0usize..POLICIES.len(),
        5usize..40,
        proptest::option::of(0usize..40),
    )
        .prop_map(|(seed, p, q, r, a, policy, steps, indefinite_at)| Scenario {
            seed,
            initial_scale: 10f64.powf(p),
            process_scale: 10f64.powf(q),
            measurement_scale: 10f64.powf(r),
            alpha: 10f64.powf(a),
            policy,
            steps,
            indefinite_at,
        })
}

/// The covariance is symmetric and PSD up to rounding relative to its size.
fn check_covariance(covariance: &SMatrix<f64, 8, 8>) -> Result<(), String> {
    let scale = covariance.abs().max().max(f64::MIN_POSITIVE);
    let asymmetry = (covariance - covariance.transpose()).abs().max();
    if asymmetry > 1e-12 * scale {
        return Err(format!("asymmetry {asymmetry:e} (scale {scale:e})"));
    }
    let (index, smallest) = smallest_eigenvalue(covariance);
    if smallest < -1e-9 * scale {
        return Err(format!("eigenvalue {index} = {smallest:e} (scale {scale:e})"));
    }
    Ok(())
}

/// Runs `filter` over a random log and checks the property after every predict and update;
/// fails with the list of every step that broke it (a failed step ends the run).
fn run<F>(filter: F, scenario: &Scenario, inject: bool) -> Result<(), TestCaseError>
where
    F: Filter<8, 2, 4> + Clone + PartialEq + std::fmt::Debug,
{
    let failures = failing_steps(filter, scenario, inject);
    prop_assert!(failures.is_empty(), "{} failing steps ({scenario:?}):\n{}", failures.len(), failures.join("\n"));
    Ok(())
}

/// Every step of the run that broke the property, one line each.
fn failing_steps<F>(mut filter: F, scenario: &Scenario, inject: bool) -> Vec<String>
where
    F: Filter<8, 2, 4> + Clone + PartialEq + std::fmt::Debug,
{
    let mut failures = Vec::new();
    let model = FiveBarConsistent::default();
    let mut rng = ChaCha8Rng::seed_from_u64(scenario.seed);
    let mut truth: SVector<f64, 8> = SVector::from_column_slice(&paper::INITIAL_STATE[..8]);
    let sigma = paper::MEASUREMENT_NOISE.map(f64::sqrt);
    for step in 0..scenario.steps {
        if inject && scenario.indefinite_at == Some(step) {
            let mut p = *filter.covariance();
            p[(0, 0)] = -p[(0, 0)].abs() - 1e-3;
            let state = *filter.state();
            if let Err(error) = filter.set_estimate(&state, &p) {
                failures.push(format!("step {step}: set_estimate failed ({error})"));
            }
        }
        let u = SVector::from([rng.random_range(-20.0..20.0), rng.random_range(-20.0..20.0)]);
        let dt = rng.random_range(1e-3..0.05);
        truth = discrete_step(&model, &truth, &u, dt);
        let mut z = SVector::from([truth[0], truth[1], truth[4], truth[5]]);
        for (i, value) in z.iter_mut().enumerate() {
            let draw: f64 = rng.sample(StandardNormal);
            let outlier = if rng.random_bool(0.05) { 10.0 } else { 1.0 };
            *value += outlier * sigma[i] * draw;
            if rng.random_bool(0.1) {
                *value = f64::NAN;
            }
        }
        for (what, result) in [("predict", 0), ("update", 1)] {
            let before = filter.clone();
            let repairs = before.diagnostics().repairs();
            let outcome = if result == 0 {
                filter.predict(&model, &u, dt).map(|_| ())
            } else {
                filter.update(&model, &z).map(|_| ())
            };
            match outcome {
                Ok(()) => {
                    if let Err(problem) = check_covariance(filter.covariance()) {
                        if filter.diagnostics().repairs() <= repairs {
                            failures.push(format!("step {step} {what}: {problem}, and no repair counted"));
                        }
                    }
                }
                Err(error) => {
                    if filter != before {
                        failures.push(format!("step {step} {what}: failed ({error}) but changed the filter"));
                    }
                    return failures;
                }
            }
        }
    }
    failures
}

fn settings(scenario: &Scenario) -> fastarm_core::estimate::FilterSettings<8, 4> {
    let mut s = consistent_settings().with_repair(POLICIES[scenario.policy]);
    s.initial_covariance *= scenario.initial_scale;
    s.process_noise *= scenario.process_scale;
    s.measurement_noise *= scenario.measurement_scale;
    s
}

fn scaling(scenario: &Scenario) -> UnscentedScaling {
    UnscentedScaling { alpha: scenario.alpha, ..UnscentedScaling::PAPER }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(128))]

    #[test]
    fn ekf_covariance_stays_symmetric_psd_or_is_repaired(scenario in scenarios()) {
        run(ConsistentExtendedKalmanFilter::new(settings(&scenario)).unwrap(), &scenario, false)?;
    }

    #[test]
    fn additive_ukf_covariance_stays_symmetric_psd_or_is_repaired(scenario in scenarios()) {
        run(ConsistentAdditiveUnscentedKalmanFilter::new(settings(&scenario), scaling(&scenario)).unwrap(), &scenario, true)?;
    }

    #[test]
    fn augmented_ukf_covariance_stays_symmetric_psd_or_is_repaired(scenario in scenarios()) {
        run(ConsistentUnscentedKalmanFilter::new(settings(&scenario), scaling(&scenario)).unwrap(), &scenario, true)?;
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]

    #[test]
    fn frictionless_truth_without_input_conserves_energy(
        angles in proptest::array::uniform4(-3.2f64..3.2),
        velocities in proptest::array::uniform4(-3.0f64..3.0),
        stiffness in proptest::array::uniform2(50.0f64..400.0),
    ) {
        let parameters = with_overrides(
            &FiveBarParameters::default(),
            [("B1", 0.0), ("B2", 0.0), ("K1", stiffness[0]), ("K2", stiffness[1])],
        ).unwrap();
        let robot = FiveBar::new(parameters).unwrap();
        let model = FiveBarConsistent(robot);
        let integrator = ReferenceIntegrator::new(1e-3).unwrap();
        let mut x = SVector::<f64, 8>::from_iterator(angles.into_iter().chain(velocities));
        let e0 = robot.energy(&x.into());
        let scale = e0.abs().max(1.0);
        for step in 0..200 {
            x = integrator.advance(&model, &x, &SVector::zeros(), 0.01);
            let drift = (robot.energy(&x.into()) - e0).abs() / scale;
            prop_assert!(drift < 1e-8, "energy drift {:e} after {} s (E0 = {})", drift, 0.01 * (step + 1) as f64, e0);
        }
    }
}
