//! Acceptance tests of the double-S law and the PAR2 pick-and-place cycle.

use fastarm_core::Error;
use fastarm_core::error::{DataError, ModelError, TrajectoryError};
use fastarm_core::models::par2::Par2Geometry;
use fastarm_core::trajectory::cycle::{TABLE_I_MAX_ACCELERATION, TABLE_I_MAX_VELOCITY};
use fastarm_core::trajectory::{CycleSettings, DoubleS, DoubleSLimits, PickAndPlaceCycle};
use nalgebra::SVector;
use proptest::prelude::*;

const RELATIVE: f64 = 1e-9;

/// Times spread over the law plus both sides of every segment boundary.
fn probe_times(law: &DoubleS) -> Vec<f64> {
    let total = law.duration();
    let mut times: Vec<f64> = (0..=2000).map(|k| total * k as f64 / 2000.0).collect();
    for boundary in law.segment_boundaries() {
        times.extend([boundary - 1e-12 * total, boundary, boundary + 1e-12 * total]);
    }
    times.sort_by(f64::total_cmp);
    times
}

fn check_law(law: &DoubleS, limits: &DoubleSLimits) -> Result<(), TestCaseError> {
    let (v, a, j) = (limits.max_velocity(), limits.max_acceleration(), limits.max_jerk());
    let start = law.evaluate(0.0);
    let end = law.evaluate(law.duration());
    prop_assert_eq!((start.position, start.velocity, start.acceleration), (0.0, 0.0, 0.0));
    prop_assert_eq!((end.position, end.velocity, end.acceleration), (law.distance(), 0.0, 0.0));
    let mut previous = 0.0;
    for t in probe_times(law) {
        let s = law.evaluate(t);
        prop_assert!(s.velocity >= -v * RELATIVE && s.velocity <= v * (1.0 + RELATIVE), "v({t}) = {}", s.velocity);
        prop_assert!(s.acceleration.abs() <= a * (1.0 + RELATIVE), "a({t}) = {}", s.acceleration);
        prop_assert!(s.jerk.abs() <= j, "j({t}) = {}", s.jerk);
        prop_assert!(s.position >= previous - 1e-12 * law.distance(), "position decreases at {t}");
        previous = s.position;
    }
    Ok(())
}

/// Velocity and acceleration are continuous across every boundary (position C²), and each is
/// the derivative of the one before.
fn check_smoothness(law: &DoubleS, limits: &DoubleSLimits) -> Result<(), TestCaseError> {
    let (v, a, j) = (limits.max_velocity(), limits.max_acceleration(), limits.max_jerk());
    let epsilon = 1e-9 * law.duration();
    for boundary in law.segment_boundaries() {
        let (before, after) = (law.evaluate(boundary - epsilon), law.evaluate(boundary + epsilon));
        prop_assert!((after.velocity - before.velocity).abs() <= 4.0 * a * epsilon + 1e-12 * v);
        prop_assert!((after.acceleration - before.acceleration).abs() <= 4.0 * j * epsilon + 1e-9 * a);
    }
    let h = 1e-7 * law.duration();
    for k in 1..100 {
        let t = law.duration() * k as f64 / 100.0;
        let (behind, here, ahead) = (law.evaluate(t - h), law.evaluate(t), law.evaluate(t + h));
        prop_assert!(((ahead.position - behind.position) / (2.0 * h) - here.velocity).abs() <= 1e-5 * v);
        prop_assert!(
            ((ahead.velocity - behind.velocity) / (2.0 * h) - here.acceleration).abs() <= 1e-4 * a + 2.0 * j * h
        );
    }
    Ok(())
}

proptest! {
    #[test]
    fn double_s_starts_and_ends_at_rest_within_its_limits(
        distance in 1e-4f64..3.0, v in 0.05f64..10.0, a in 0.5f64..400.0, j in 5.0f64..1e5
    ) {
        let limits = DoubleSLimits::new(v, a, j).unwrap();
        let law = DoubleS::new(distance, &limits).unwrap();
        check_law(&law, &limits)?;
        check_smoothness(&law, &limits)?;
        prop_assert!(law.duration() >= limits.minimum_duration(distance) * (1.0 - RELATIVE));
        prop_assert!(law.peak_velocity() <= v * (1.0 + RELATIVE));
        prop_assert!(law.peak_acceleration() <= a * (1.0 + RELATIVE));
        // Minimum time: whenever a limit is not reached, the next phase starts at once.
        let reaches_velocity = (law.peak_velocity() - v).abs() <= 1e-9 * v;
        prop_assert!(reaches_velocity || law.cruise_time() == 0.0);
        let reaches_acceleration = (law.peak_acceleration() - a).abs() <= 1e-9 * a;
        prop_assert!(reaches_acceleration || law.acceleration_time() == 2.0 * law.jerk_time());
    }

    #[test]
    fn cartesian_move_between_random_points_within_random_limits(
        start in (-0.4f64..0.4, -1.05f64..-0.8), end in (-0.4f64..0.4, -1.05f64..-0.8),
        v in 0.5f64..10.0, a in 10.0f64..300.0, j in 1e3f64..1e5
    ) {
        let settings = CycleSettings {
            start: [start.0, start.1], end: [end.0, end.1], max_velocity: v, max_acceleration: a,
            max_jerk: j, period: 10.0, cycles: 1,
        };
        prop_assume!(SVector::from(settings.start).metric_distance(&SVector::from(settings.end)) > 1e-6);
        let cycle = PickAndPlaceCycle::new(settings, &Par2Geometry::default()).unwrap();
        let geometry = Par2Geometry::default();
        let duration = cycle.law().duration();
        for k in 0..=400 {
            let point = cycle.evaluate(duration * k as f64 / 400.0).unwrap();
            prop_assert!(point.velocity.norm() <= v * (1.0 + RELATIVE));
            prop_assert!(point.acceleration.norm() <= a * (1.0 + RELATIVE));
            let kinematics = geometry.kinematics(&point.joint_position, &point.joint_velocity).unwrap();
            prop_assert!((kinematics.position - point.position).norm() < 1e-12);
            prop_assert!((kinematics.velocity - point.velocity).norm() < 1e-11 * (1.0 + v));
            let acceleration = kinematics.jacobian * point.joint_acceleration + kinematics.bias_acceleration;
            prop_assert!((acceleration - point.acceleration).norm() < 1e-10 * (1.0 + a));
        }
        let (first, arrival) = (cycle.evaluate(0.0).unwrap(), cycle.evaluate(duration).unwrap());
        prop_assert_eq!(first.position, SVector::from(settings.start));
        prop_assert!((arrival.position - SVector::from(settings.end)).norm() < 1e-12);
        for rest in [first, arrival] {
            prop_assert!(rest.velocity.norm() == 0.0 && rest.acceleration.norm() == 0.0);
            prop_assert!(rest.joint_velocity.norm() == 0.0 && rest.joint_acceleration.norm() == 0.0);
        }
    }
}

fn table_one() -> PickAndPlaceCycle {
    PickAndPlaceCycle::new(CycleSettings::default(), &Par2Geometry::default()).unwrap()
}

#[test]
fn table_one_move_reaches_its_limits_close_to_the_minimum_time() {
    let cycle = table_one();
    let law = cycle.law();
    assert_eq!(law.peak_velocity(), TABLE_I_MAX_VELOCITY);
    assert!((law.peak_acceleration() - TABLE_I_MAX_ACCELERATION).abs() < 1e-12 * TABLE_I_MAX_ACCELERATION);
    let report = cycle.path_report();
    let minimum = 0.7 / 8.0 + 8.0 / 196.2;
    assert!((report.minimum_move_duration - minimum).abs() < 1e-15);
    let excess = report.move_duration / minimum - 1.0;
    assert!(excess > 0.0 && excess < 0.05, "move {} s vs minimum {minimum} s", report.move_duration);
    // The sampled Cartesian speed and acceleration reach the limits too.
    let samples = cycle.sample(1e-4).unwrap();
    let speed = samples.dx.iter().zip(&samples.dz).map(|(x, z)| x.hypot(*z)).fold(0.0, f64::max);
    let acceleration = samples.ddx.iter().zip(&samples.ddz).map(|(x, z)| x.hypot(*z)).fold(0.0, f64::max);
    assert!((speed - 8.0).abs() < 1e-9 && (acceleration - 196.2).abs() < 1e-9, "{speed} m/s, {acceleration} m/s^2");
}

#[test]
fn table_one_path_is_well_conditioned_and_far_from_the_reach_limit() {
    let report = *table_one().path_report();
    // [docs/par2.md]: cond(J) within about [1.5, 1.7], reach margin about 0.23 m.
    assert!(report.min_condition_number >= 1.5 && report.max_condition_number <= 1.7, "{report:?}");
    assert!(report.max_condition_number - report.min_condition_number > 0.1, "{report:?}");
    assert!((report.reach_margin - 0.2265).abs() < 5e-4 && report.reach_margin > 0.2, "{report:?}");
    assert!(report.min_singularity_measure > 0.8, "{report:?}");
    assert_eq!(report.points_checked, 701);
}

#[test]
fn table_one_cycle_goes_dwells_comes_back_and_dwells() {
    let cycle = table_one();
    assert!((cycle.duration() - 1.2).abs() < 1e-15);
    let move_duration = cycle.law().duration();
    for k in 0..3 {
        let begin = 0.4 * k as f64;
        let at = |t: f64| cycle.evaluate(begin + t).unwrap();
        assert!((at(move_duration).position - SVector::from([0.35, -0.95])).norm() < 1e-12);
        assert!((at(0.19).position - SVector::from([0.35, -0.95])).norm() < 1e-12);
        assert!(at(0.19).velocity.norm() == 0.0);
        assert!((at(0.2 + move_duration).position - SVector::from([-0.35, -0.95])).norm() < 1e-12);
        let middle = 0.5 * move_duration;
        assert!(at(middle).velocity[0] == 8.0 && at(0.2 + middle).velocity[0] == -8.0);
    }
    let after = cycle.evaluate(5.0).unwrap();
    assert_eq!(after.position, SVector::from([-0.35, -0.95]));
    let arrivals = cycle.arrival_times();
    assert_eq!(arrivals.len(), 6);
    assert!((arrivals[3] - (0.6 + move_duration)).abs() < 1e-15);
}

#[test]
fn sampled_joint_references_are_exact_not_differenced() {
    let cycle = table_one();
    let dt = 5e-4;
    let samples = cycle.sample(dt).unwrap();
    assert_eq!(samples.time.len(), 2401);
    assert!(samples.q1.len() == 2401 && samples.ddq2.len() == 2401);
    // The exact derivatives agree with differences of the samples to the differences' accuracy.
    for k in 1..samples.time.len() - 1 {
        let differenced = (samples.q1[k + 1] - samples.q1[k - 1]) / (2.0 * dt);
        let bound = 1e-3 * (1.0 + samples.dq1[k].abs()) + 0.5 * dt * dt * 5e5;
        assert!((differenced - samples.dq1[k]).abs() < bound, "k = {k}: {differenced} vs {}", samples.dq1[k]);
    }
    let point = cycle.evaluate(samples.time[200]).unwrap();
    assert_eq!(point.joint_acceleration[1], samples.ddq2[200]);
}

fn planned(settings: CycleSettings) -> Result<PickAndPlaceCycle, Error> {
    PickAndPlaceCycle::new(settings, &Par2Geometry::default())
}

#[test]
fn an_unreachable_target_is_a_geometry_error() {
    let error = planned(CycleSettings { end: [0.35, -1.4], ..CycleSettings::default() }).unwrap_err();
    assert!(
        matches!(&error, Error::Model(ModelError::Geometry(m)) if m.contains("out of reach") && m.contains("pick-and-place end")),
        "{error}"
    );
    let error = planned(CycleSettings { start: [-1.5, -0.95], ..CycleSettings::default() }).unwrap_err();
    assert!(
        matches!(&error, Error::Model(ModelError::Geometry(m)) if m.contains("out of reach") && m.contains("pick-and-place start")),
        "{error}"
    );
}

#[test]
fn zero_negative_or_infinite_limits_are_input_errors_that_name_them() {
    let base = CycleSettings::default();
    let cases = [
        (CycleSettings { max_velocity: 0.0, ..base }, "max_velocity = 0"),
        (CycleSettings { max_acceleration: -196.2, ..base }, "max_acceleration = -196.2"),
        (CycleSettings { max_jerk: f64::INFINITY, ..base }, "max_jerk = inf"),
        (CycleSettings { period: 0.2, ..base }, "period = 0.2"),
        (CycleSettings { period: f64::NAN, ..base }, "period = NaN"),
        (CycleSettings { cycles: 0, ..base }, "cycles = 0"),
        (CycleSettings { start: [f64::NAN, -0.95], ..base }, "start"),
        (CycleSettings { end: base.start, ..base }, "distinct"),
    ];
    for (settings, expected) in cases {
        let error = planned(settings).unwrap_err();
        assert!(
            matches!(&error, Error::Trajectory(TrajectoryError::Input(m)) if m.contains(expected)),
            "expected '{expected}': {error}"
        );
    }
    assert!(
        matches!(DoubleSLimits::new(1.0, 0.0, 1.0), Err(Error::Trajectory(TrajectoryError::Input(m))) if m.contains("max_acceleration"))
    );
    let limits = DoubleSLimits::new(1.0, 1.0, 1.0).unwrap();
    assert!(
        matches!(DoubleS::new(-1.0, &limits), Err(Error::Trajectory(TrajectoryError::Input(m))) if m.contains("distance"))
    );
    let cycle = table_one();
    assert!(matches!(cycle.evaluate(-0.1), Err(Error::Trajectory(TrajectoryError::Input(m))) if m.contains("time")));
    assert!(
        matches!(cycle.sample(0.0), Err(Error::Trajectory(TrajectoryError::Input(m))) if m.contains("sampling period"))
    );
}

#[test]
fn a_path_through_a_serial_singularity_is_refused_where_it_happens() {
    // At z = −0.503 m the line passes 3 mm outside the inner reach circle of arm 1 (|P − A1| ≥
    // |l − L| = 0.5 m), where arm 1 folds back over its rod.
    let settings = CycleSettings { start: [-0.5, -0.503], end: [0.2, -0.503], ..CycleSettings::default() };
    let geometry = Par2Geometry::default();
    for end_point in [settings.start, settings.end] {
        let motion = geometry.articular_motion(&SVector::from(end_point), &SVector::zeros(), &SVector::zeros());
        assert!(motion.is_ok(), "end point {end_point:?} should be fine: {motion:?}");
    }
    let error = planned(settings).unwrap_err();
    assert!(
        matches!(&error, Error::Model(ModelError::Geometry(m)) if m.contains("serial singularity of arm 1")),
        "{error}"
    );
}

#[test]
fn a_path_through_a_parallel_singularity_is_refused() {
    // With d = 0.6 m the rods align horizontally when the platform rises to the elbows' height.
    let geometry = Par2Geometry::new(0.6, 0.4, 0.9, 0.1).unwrap();
    let settings = CycleSettings { start: [0.0, -0.7], end: [0.0, -0.2], ..CycleSettings::default() };
    let error = PickAndPlaceCycle::new(settings, &geometry).unwrap_err();
    assert!(matches!(&error, Error::Model(ModelError::Geometry(m)) if m.contains("parallel singularity")), "{error}");
}

#[test]
fn double_s_known_answers_in_each_case() {
    let (v, a, j) = (8.0, 196.2, 40_000.0);
    let limits = DoubleSLimits::new(v, a, j).unwrap();
    // Both limits reached (Table I): T = D/v + v/a + a/j.
    let law = DoubleS::new(0.7, &limits).unwrap();
    assert!((law.duration() - (0.7 / v + v / a + a / j)).abs() < 1e-15);
    // Acceleration reached, velocity not: v_peak = (−a²/j + √(a⁴/j² + 4 D a))/2, no cruise.
    let law = DoubleS::new(0.1, &limits).unwrap();
    let peak = 0.5 * (-a * a / j + (a.powi(4) / (j * j) + 0.4 * a).sqrt());
    assert!((law.peak_velocity() - peak).abs() < 1e-12 && law.cruise_time() == 0.0);
    assert!((law.duration() - 2.0 * (a / j + peak / a)).abs() < 1e-15);
    assert!((law.peak_acceleration() - a).abs() < 1e-12);
    // Neither reached: T_j = (D/(2j))^{1/3}, T = 4 T_j.
    let law = DoubleS::new(1e-4, &limits).unwrap();
    let jerk_time = (1e-4 / (2.0 * j)).cbrt();
    assert!((law.duration() - 4.0 * jerk_time).abs() < 1e-15 && law.peak_acceleration() < a);
    // Velocity reached, acceleration not (v j < a²): T_a = 2√(v/j).
    let slow = DoubleSLimits::new(0.1, a, j).unwrap();
    let law = DoubleS::new(0.7, &slow).unwrap();
    let acceleration_time = 2.0 * (0.1f64 / j).sqrt();
    assert!((law.duration() - (0.7 / 0.1 + acceleration_time)).abs() < 1e-12);
    assert!((law.peak_acceleration() - j * 0.5 * acceleration_time).abs() < 1e-9);
    // Halfway the position is D/2 by symmetry.
    assert!((law.evaluate(0.5 * law.duration()).position - 0.35).abs() < 1e-15);
}

#[test]
fn a_sampling_that_would_not_fit_in_memory_is_an_input_error() {
    // Found by hand while fuzzing: dt = 1e-15 used to abort the process out of memory.
    let cycle = PickAndPlaceCycle::new(CycleSettings::default(), &Par2Geometry::default()).unwrap();
    let error = cycle.sample(1e-15).unwrap_err();
    assert!(matches!(&error, Error::Data(DataError::Input(m)) if m.contains("samples")), "{error}");
}
