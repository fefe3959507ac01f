//! The five-bar's two-encoder identification on closed-loop logs of the motor PD tracking the
//! excitation: 20 s at 1 kHz, 16-bit link and motor encoders, 1 % torque noise.

use fastarm_core::identify::fivebar::{FiveBarLog, IdentificationSettings, SensorSet, identify_fivebar};
use fastarm_core::identify::least_squares::Method;
use fastarm_core::models::fivebar::{FiveBar, FiveBarParameters};
use fastarm_core::parameters::with_overrides;
use fastarm_core::sim::fivebar_closed_loop::{
    CENTRE, FiveBarControllerKind, FiveBarExperiment, FiveBarLoopSettings, FiveBarStateSourceKind, FiveBarTrajectory,
};
use fastarm_core::sim::fivebar_identification_study::{identification_study, log_columns, true_parameters};
use fastarm_core::sim::fivebar_sensors::FiveBarSensing;
use fastarm_core::trajectory::fivebar_excitation::{ExcitationSettings, fivebar_excitation};
use fastarm_core::trajectory::smooth::SmoothTrajectory;
use nalgebra::SVector;

fn experiment(plant: &FiveBar) -> FiveBarExperiment {
    let excitation = fivebar_excitation(plant, &ExcitationSettings::about(SVector::from(CENTRE))).unwrap();
    let times: Vec<f64> = (0..=20000).map(|k| k as f64 * 1e-3).collect();
    let positions: Vec<_> = times.iter().map(|&t| excitation.evaluate(t).unwrap().derivatives[0]).collect();
    FiveBarExperiment {
        controller: FiveBarControllerKind::by_name("motor-pd").unwrap(),
        source: FiveBarStateSourceKind::by_name("true").unwrap(),
        trajectory: FiveBarTrajectory::samples(&times, &positions, 0.05).unwrap(),
        settings: FiveBarLoopSettings {
            sensing: FiveBarSensing::Encoders { bits: 16, velocity_noise: Some(0.01), motor_encoders: true },
            ..FiveBarLoopSettings::default()
        },
        duration: 20.0,
        torque_noise: 0.01,
        parameter_error: 0.0,
        parameter_seed: 1,
    }
}

fn settings(method: Method) -> IdentificationSettings {
    IdentificationSettings { sensors: SensorSet::TwoEncoder, method, cutoff: None, gravity: 9.8 }
}

fn other_robot() -> FiveBar {
    let other = with_overrides(
        &FiveBarParameters::default(),
        [("K1", 140.0), ("K2", 150.0), ("J1", 0.7), ("J2", 2.0), ("B1", 0.3), ("B2", 0.12), ("I1", 1.4), ("I4", 1.5)],
    )
    .unwrap();
    FiveBar::new(other).unwrap()
}

/// The study's records of `sensors` with WLS over 100 logs of `plant` meet `limits` (% of the
/// truth, on every log) with 95 % intervals covering the truth in at least 90 of them.
fn meets_targets(plant: &FiveBar, sensors: SensorSet, limits: [f64; 5]) {
    let settings = IdentificationSettings { sensors, ..settings(Method::WeightedLeastSquares) };
    let records =
        identification_study(plant, &experiment(plant), &settings, &[Method::WeightedLeastSquares], 100).unwrap();
    for (i, joint) in records[0].parameters.iter().enumerate() {
        for (p, record) in joint.iter().enumerate() {
            let name = fastarm_core::identify::fivebar::PARAMETERS[p];
            assert!(record.max_error_pct < limits[p], "{} joint {} {name}: {record:?}", sensors.name(), i + 1);
            assert!(record.coverage >= 0.9, "{} joint {} {name}: {record:?}", sensors.name(), i + 1);
        }
    }
}

/// The two-encoder targets: d, K and J within 0.5 %, B within 3 %, c within 5 % on every one of
/// 100 logs, and the 95 % intervals containing the truth in at least 90 of them, for the
/// weighted least squares (the default) on the paper's robot and on one whose every joint
/// parameter differs. (B's error is absolute, about 1e-3 N m s/rad here whatever B: the torque
/// noise in the motion's band over the motor velocity, so a friction much below the paper's 0.1
/// misses 3 %.)
#[test]
fn weighted_least_squares_meets_the_targets_with_honest_intervals() {
    for plant in [FiveBar::default(), other_robot()] {
        meets_targets(&plant, SensorSet::TwoEncoder, [0.5, 5.0, 0.5, 0.5, 3.0]);
    }
}

/// The link-only form on the same logs, their motor angles unused: on the paper's robot d, K and
/// J within 5 % (c within 5 %, B within 10 %). On the other robot's joint 2 the split of J + d
/// rests on a weak friction (B d / K) alone, since at the centre π gravity barely varies: d, K
/// and J within 10 %, and still inside their intervals.
#[test]
fn the_link_only_form_meets_its_targets_with_honest_intervals() {
    meets_targets(&FiveBar::default(), SensorSet::LinkOnly, [5.0, 5.0, 5.0, 5.0, 10.0]);
    meets_targets(&other_robot(), SensorSet::LinkOnly, [10.0, 5.0, 10.0, 10.0, 20.0]);
}

/// Output error is exact on exact data: on a log of 24-bit encoders without torque noise, the
/// simulated model matches the log at the true parameters, and output error finds d, K and J
/// within 0.01 %. (On noisy logs it is less accurate than the weighted fit, and its intervals are
/// too narrow: the coverage table of docs/identification.md.) The link-only form refuses it.
#[test]
fn output_error_finds_the_parameters_of_an_exact_log() {
    let plant = other_robot();
    let mut exact = experiment(&plant);
    exact.torque_noise = 0.0;
    exact.settings.sensing = FiveBarSensing::Encoders { bits: 24, velocity_noise: None, motor_encoders: true };
    let run = exact.run(&plant).unwrap();
    let columns = log_columns(&run);
    let log = FiveBarLog::of(&columns);
    let truth = true_parameters(&plant);
    let result = identify_fivebar(&log, &settings(Method::OutputError)).unwrap();
    for (i, joint) in result.joints.iter().enumerate() {
        for p in [0, 2, 3] {
            let error = joint.values[p] / truth[i][p] - 1.0;
            assert!(error.abs() < 1e-4, "joint {} parameter {p}: {error}", i + 1);
        }
    }
    let link_only = IdentificationSettings { sensors: SensorSet::LinkOnly, ..settings(Method::OutputError) };
    let error = identify_fivebar(&log, &link_only).unwrap_err().to_string();
    assert!(error.contains("needs the motor encoders"), "{error}");
}

#[test]
fn every_method_identifies_a_log_and_reports_its_health() {
    let plant = FiveBar::default();
    let run = experiment(&plant).run(&plant).unwrap();
    let columns = log_columns(&run);
    let log = FiveBarLog::of(&columns);
    let truth = true_parameters(&plant);
    for method in Method::ALL {
        let result = identify_fivebar(&log, &settings(method)).unwrap();
        assert_eq!((result.sensors, result.filter_order), (SensorSet::TwoEncoder, 4));
        assert!(result.cutoff > 5.0 && result.cutoff < 20.0, "{}: cut-off {}", method.name(), result.cutoff);
        for (i, joint) in result.joints.iter().enumerate() {
            for p in [0, 2, 3] {
                let error = (joint.values[p] / truth[i][p] - 1.0).abs();
                assert!(error < 0.01, "{} joint {i} parameter {p}: {error}", method.name());
            }
            assert!(joint.condition_number > 1.0 && joint.condition_number < 100.0);
            assert_eq!(joint.blocks.len(), 2);
        }
    }
}

#[test]
fn bad_logs_are_errors_that_say_what_is_wrong() {
    let t: Vec<f64> = (0..3000).map(|k| k as f64 * 1e-3).collect();
    let moving: Vec<f64> = t.iter().map(|t| (3.0 * t).sin()).collect();
    let still = vec![0.0; t.len()];
    let mut uneven = t.clone();
    uneven[100] += 3e-4;
    let mut with_nan = moving.clone();
    with_nan[7] = f64::NAN;
    let check = |time: &[f64], link: &[f64], motor: &[f64], expected: &str| {
        let log = FiveBarLog { time, link: [link, &moving], motor: Some([motor, &moving]), torque: [&moving, &moving] };
        let error = identify_fivebar(&log, &settings(Method::WeightedLeastSquares)).unwrap_err().to_string();
        assert!(error.contains(expected), "{error}");
    };
    check(&uneven, &moving, &moving, "not uniformly spaced");
    check(&t, &with_nan, &moving, "q_l1 at row 7");
    check(&t, &still, &moving, "q_l1 does not move");
    check(&t[..10], &moving[..10], &moving[..10], "has 3000 samples");
    let without_motor = FiveBarLog { time: &t, link: [&moving, &moving], motor: None, torque: [&moving, &moving] };
    let error = identify_fivebar(&without_motor, &settings(Method::LeastSquares)).unwrap_err().to_string();
    assert!(error.contains("needs the motor angles"), "{error}");
}
