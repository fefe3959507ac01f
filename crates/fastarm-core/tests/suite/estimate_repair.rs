//! Every repair policy on a deliberately indefinite covariance: `Error` refuses and leaves the
//! filter unchanged; `Jitter` and `ClampEigenvalues` succeed and count the repair.

use fastarm_core::Error;
use fastarm_core::error::EstimationError;
use fastarm_core::estimate::registry::{
    ConsistentAdditiveSquareRootUnscentedKalmanFilter, ConsistentAdditiveUnscentedKalmanFilter,
    ConsistentExtendedKalmanFilter, ConsistentSquareRootUnscentedKalmanFilter, ConsistentUnscentedKalmanFilter,
};
use fastarm_core::estimate::repair::factorise;
use fastarm_core::estimate::symmetric::smallest_eigenvalue;
use fastarm_core::estimate::{Diagnostics, Estimate, Filter, RepairPolicy, UnscentedScaling};
use fastarm_core::models::fivebar::FiveBarConsistent;
use fastarm_core::scenarios::fivebar_paper as paper;
use fastarm_core::scenarios::fivebar_paper::consistent_settings;
use nalgebra::{SMatrix, SVector, matrix};

const POLICIES: [RepairPolicy; 4] = [
    RepairPolicy::Error,
    RepairPolicy::jitter(),
    RepairPolicy::clamp_eigenvalues(),
    RepairPolicy::NearestPositiveDefinite,
];

#[test]
fn factorise_follows_each_policy() {
    let indefinite = matrix![
        2.0, 1.0, 0.0;
        1.0, -0.5, 0.3;
        0.0, 0.3, 1.0
    ];
    assert!(smallest_eigenvalue(&indefinite).1 < -0.5);
    for policy in POLICIES {
        let result = factorise(&indefinite, &policy, "test matrix");
        match policy {
            RepairPolicy::Error => match result {
                Err(Error::Estimation(EstimationError::Numerical(m))) => {
                    assert!(m.contains("test matrix") && m.contains("eigenvalue"), "{m}")
                }
                other => panic!("expected a numerical error, got {other:?}"),
            },
            _ => {
                let f = result.unwrap();
                let repair = f.repair.unwrap();
                let l = f.lower();
                assert!((l * l.transpose() - f.matrix).abs().max() < 1e-12);
                assert!((repair.correction - (f.matrix - indefinite).norm()).abs() < 1e-12);
                assert!(smallest_eigenvalue(&f.matrix).1 > 0.0);
                println!("{policy:?}: correction {:e} after {} attempts", repair.correction, repair.attempts);
            }
        }
    }
    // A positive definite matrix passes untouched under every policy.
    let fine = matrix![2.0, 0.5; 0.5, 1.0];
    for policy in POLICIES {
        let f = factorise(&fine, &policy, "fine").unwrap();
        assert!(f.repair.is_none() && f.matrix == fine);
    }
}

#[test]
fn clamping_changes_less_than_jitter_on_one_bad_direction() {
    // One negative eigenvalue among large ones: clamping touches that direction only, jitter
    // inflates every direction.
    let m = SMatrix::<f64, 4, 4>::from_diagonal(&SVector::from([100.0, 50.0, -1e-3, 10.0]));
    let clamp = factorise(&m, &RepairPolicy::clamp_eigenvalues(), "m").unwrap().repair.unwrap();
    let jitter = factorise(&m, &RepairPolicy::jitter(), "m").unwrap().repair.unwrap();
    assert!(clamp.correction < jitter.correction, "{clamp:?} vs {jitter:?}");
}

#[test]
fn higham_nearest_is_the_frobenius_projection_onto_the_semidefinite_cone() {
    // For a symmetric matrix the nearest PSD matrix clips the negative eigenvalues to zero: its
    // distance is the norm of the negative part, here |−2| in one direction, up to the tiny shift
    // that Cholesky needs; and no policy changes the matrix less.
    let rotation = nalgebra::Rotation3::from_euler_angles(0.3, -0.7, 1.1).into_inner();
    let m = rotation * SMatrix::<f64, 3, 3>::from_diagonal(&SVector::from([5.0, -2.0, 1.0])) * rotation.transpose();
    let nearest = factorise(&m, &RepairPolicy::NearestPositiveDefinite, "m").unwrap();
    let correction = nearest.repair.unwrap().correction;
    assert!((correction - 2.0).abs() < 1e-12, "correction {correction}");
    for policy in [RepairPolicy::jitter(), RepairPolicy::clamp_eigenvalues()] {
        let other = factorise(&m, &policy, "m").unwrap().repair.unwrap().correction;
        assert!(correction <= other + 1e-12, "{policy:?} changed {other} < {correction}");
    }
    let smallest = nalgebra::SymmetricEigen::new(nearest.matrix).eigenvalues.min();
    assert!(smallest > 0.0 && smallest < 1e-12, "smallest eigenvalue {smallest}");
}

/// A covariance of the 8-state model that is symmetric but indefinite, with the link angle
/// of joint 1 at variance −1: its factorisation fails, and so does that of `H P Hᵀ + R`.
fn indefinite_covariance() -> SMatrix<f64, 8, 8> {
    let mut p = SMatrix::<f64, 8, 8>::identity() * 0.01;
    p[(0, 0)] = -1.0;
    p[(0, 4)] = 0.002;
    p[(4, 0)] = 0.002;
    p
}

fn measurement() -> SVector<f64, 4> {
    SVector::from([1.5, 3.1, 0.1, -0.2])
}

/// Runs one predict and one update on an indefinite covariance under `policy`; returns the
/// diagnostics, or checks the unchanged state under `Error`.
fn exercise<F: Filter<8, 2, 4> + Clone + PartialEq + std::fmt::Debug>(
    mut filter: F,
    policy: RepairPolicy,
    ekf: bool,
) -> Diagnostics {
    let model = FiveBarConsistent::default();
    let u = SVector::from(paper::INPUT);
    let state = *filter.state();
    filter.set_estimate(&state, &indefinite_covariance()).unwrap();
    let before = filter.clone();
    if policy == RepairPolicy::Error {
        // The EKF propagates P without factorising it; its update fails on S. The unscented
        // filters fail at their first factorisation of P.
        if ekf {
            filter.predict(&model, &u, paper::SAMPLE_PERIOD).unwrap();
            let predicted = filter.clone();
            assert!(matches!(
                filter.update(&model, &measurement()),
                Err(Error::Estimation(EstimationError::Numerical(_)))
            ));
            assert_eq!(filter, predicted, "a failed update changed the filter");
        } else {
            assert!(matches!(
                filter.predict(&model, &u, paper::SAMPLE_PERIOD),
                Err(Error::Estimation(EstimationError::Numerical(_)))
            ));
            assert_eq!(filter, before, "a failed predict changed the filter");
            assert!(matches!(
                filter.update(&model, &measurement()),
                Err(Error::Estimation(EstimationError::Numerical(_)))
            ));
            assert_eq!(filter, before, "a failed update changed the filter");
            assert!(filter.output_moments::<FiveBarConsistent, 12>(&model, &u).is_err());
        }
        return *filter.diagnostics();
    }
    filter.predict(&model, &u, paper::SAMPLE_PERIOD).unwrap();
    filter.update(&model, &measurement()).unwrap();
    let d = *filter.diagnostics();
    assert!(d.repairs() >= 1, "{policy:?}: no repair counted: {d:?}");
    assert!(d.largest_correction() > 0.0);
    if ekf {
        assert_eq!(d.innovation_covariance.count, 1);
    } else {
        assert!(d.state_covariance.count >= 1);
    }
    d
}

#[test]
fn every_filter_under_every_policy() {
    let scaling = UnscentedScaling::PAPER;
    for policy in POLICIES {
        let settings = consistent_settings().with_repair(policy);
        let d = exercise(ConsistentExtendedKalmanFilter::new(settings).unwrap(), policy, true);
        println!("EKF {policy:?}: {d:?}");
        let d = exercise(ConsistentAdditiveUnscentedKalmanFilter::new(settings, scaling).unwrap(), policy, false);
        println!("UKF {policy:?}: {d:?}");
        let d = exercise(ConsistentUnscentedKalmanFilter::new(settings, scaling).unwrap(), policy, false);
        println!("augmented UKF {policy:?}: {d:?}");
        // The square-root forms factorise a covariance given by set_estimate at their next step.
        let filter = ConsistentAdditiveSquareRootUnscentedKalmanFilter::new(settings, scaling).unwrap();
        println!("square-root UKF {policy:?}: {:?}", exercise(filter, policy, false));
        let filter = ConsistentSquareRootUnscentedKalmanFilter::new(settings, scaling).unwrap();
        println!("augmented square-root UKF {policy:?}: {:?}", exercise(filter, policy, false));
    }
}

#[test]
fn invalid_policy_parameters_are_rejected() {
    for policy in [
        RepairPolicy::Jitter { initial: 0.0, growth: 10.0, attempts: 5 },
        RepairPolicy::Jitter { initial: 1e-9, growth: 1.0, attempts: 5 },
        RepairPolicy::Jitter { initial: 1e-9, growth: 10.0, attempts: 0 },
        RepairPolicy::ClampEigenvalues { floor: f64::NAN },
    ] {
        let result = ConsistentExtendedKalmanFilter::new(consistent_settings().with_repair(policy));
        assert!(matches!(result, Err(Error::Estimation(EstimationError::Input(_)))), "{policy:?} accepted");
    }
}

#[test]
fn restoring_a_non_finite_or_asymmetric_covariance_is_refused() {
    let mut filter = ConsistentExtendedKalmanFilter::new(consistent_settings()).unwrap();
    let state = *filter.state();
    let mut p = SMatrix::<f64, 8, 8>::identity();
    p[(2, 5)] = 0.3;
    assert!(matches!(filter.set_estimate(&state, &p), Err(Error::Estimation(EstimationError::Input(_)))));
    p[(5, 2)] = 0.3;
    p[(1, 1)] = f64::NAN;
    assert!(matches!(filter.set_estimate(&state, &p), Err(Error::Estimation(EstimationError::Input(_)))));
}
