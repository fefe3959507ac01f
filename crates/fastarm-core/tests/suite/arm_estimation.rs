//! Arms through the registry (issue #18): the simulated log of `sim::arm_simulation` (the
//! controllers track, the truth is the model's, the sensors are seeded) and the filters of
//! `EstimationModel::Arm` on it, against the truth the simulation records.
//!
//! The measured numbers are printed (`--nocapture`) and quoted in docs/rigid_body.md.

use fastarm_core::estimate::run::{Log, run};
use fastarm_core::estimate::{EstimationModel, EstimatorSpec, FilterKind, Initialisation};
use fastarm_core::models::arm::{AnyArm, ArmKind, ElasticityTable};
use fastarm_core::rigid_body::DEFAULT_GRAVITY;
use fastarm_core::rigid_body::urdf::{Options, Robot, parse};
use fastarm_core::sim::arm_simulation::{ArmLog, ArmReference, ArmSensors, ArmSimulation};
use nalgebra::Vector3;

fn examples() -> String {
    format!("{}/../../examples/robots", env!("CARGO_MANIFEST_DIR"))
}

fn arm3() -> Robot {
    let path = format!("{}/arm3.urdf", examples());
    parse(&std::fs::read_to_string(&path).unwrap(), &path, &Options::default()).unwrap()
}

fn arm(elastic: bool) -> AnyArm {
    let robot = arm3();
    let joints = elastic.then(|| {
        let path = format!("{}/arm3_elasticity.toml", examples());
        let table = ElasticityTable::parse(&std::fs::read_to_string(&path).unwrap(), &path).unwrap();
        table.joints(&robot).unwrap()
    });
    AnyArm::new(&robot, joints.as_deref(), Vector3::from(DEFAULT_GRAVITY)).unwrap()
}

fn simulation(duration: f64) -> ArmSimulation {
    ArmSimulation { duration, ..ArmSimulation::default() }
}

fn column<'a>(log: &'a ArmLog, name: &str) -> impl Iterator<Item = f64> + 'a {
    let width = log.columns.len();
    let j = log.columns.iter().position(|c| c == name).unwrap_or_else(|| panic!("no column {name}"));
    log.values.chunks_exact(width).map(move |row| row[j])
}

#[test]
fn the_log_names_its_columns_by_joint() {
    let log = simulation(0.01).run(&arm(true)).unwrap();
    let expected = [
        "t",
        "q_waist",
        "q_shoulder",
        "q_elbow",
        "q_m_waist",
        "q_m_shoulder",
        "q_m_elbow",
        "tau_waist",
        "tau_shoulder",
        "tau_elbow",
    ];
    assert_eq!(&log.columns[..expected.len()], expected);
    assert!(log.columns.contains(&"true_dddq_elbow".to_owned()) && log.columns.contains(&"true_dq_m_waist".to_owned()));
    assert_eq!(log.values.len(), 11 * log.columns.len());
    let rigid = simulation(0.01).run(&arm(false)).unwrap();
    assert!(!rigid.columns.iter().any(|c| c.starts_with("q_m_") || c.contains("dddq")));
}

#[test]
fn the_sensors_quantise_and_the_seed_repeats_the_noise() {
    let sensors = ArmSensors { velocity_std: Some(0.01), torque_std: Some(0.1), ..ArmSensors::default() };
    let settings = ArmSimulation { sensors, ..simulation(0.2) };
    let (log, again) = (settings.run(&arm(true)).unwrap(), settings.run(&arm(true)).unwrap());
    assert_eq!(log, again);
    let count = std::f64::consts::TAU / 65536.0;
    for (measured, truth) in column(&log, "q_shoulder").zip(column(&log, "true_q_shoulder")) {
        assert!((measured - truth).abs() <= 0.5 * count + 1e-15);
        assert!((measured / count - (measured / count).round()).abs() < 1e-6);
    }
    let noise: Vec<f64> = column(&log, "dq_elbow").zip(column(&log, "true_dq_elbow")).map(|(m, t)| m - t).collect();
    let std = (noise.iter().map(|e| e * e).sum::<f64>() / noise.len() as f64).sqrt();
    assert!((std - 0.01).abs() < 0.002, "velocity noise std {std}");
    let other = ArmSimulation { sensors: ArmSensors { seed: 7, ..sensors }, ..settings };
    assert_ne!(other.run(&arm(true)).unwrap().values, log.values);
}

#[test]
fn the_controllers_track_the_reference() {
    for elastic in [false, true] {
        let log = simulation(4.0).run(&arm(elastic)).unwrap();
        let times: Vec<f64> = column(&log, "t").collect();
        let worst = ["waist", "shoulder", "elbow"]
            .iter()
            .enumerate()
            .map(|(i, joint)| {
                let middle = [0.0, -0.5, -1.0][i];
                let phase = std::f64::consts::TAU * i as f64 / 3.0;
                column(&log, &format!("true_q_{joint}"))
                    .zip(&times)
                    .map(|(q, t)| (q - middle - 0.3 * (std::f64::consts::TAU * 0.3 * t + phase).sin()).abs())
                    .fold(0.0, f64::max)
            })
            .fold(0.0, f64::max);
        println!("{} arm3: largest tracking error {worst:.2e} rad", if elastic { "elastic" } else { "rigid" });
        assert!(worst < if elastic { 0.05 } else { 1e-3 }, "{worst}");
    }
}

#[test]
fn a_reference_of_the_wrong_width_or_a_bad_setting_is_an_error() {
    let reference = ArmReference::Samples { times: vec![0.0, 1.0], positions: vec![0.0; 4] };
    let error = ArmSimulation { reference, ..simulation(1.0) }.run(&arm(false)).unwrap_err().to_string();
    assert!(error.contains("3 joints need 6"), "{error}");
    let error = ArmSimulation { period: 0.0, ..simulation(1.0) }.run(&arm(false)).unwrap_err().to_string();
    assert!(error.contains("period = 0"), "{error}");
}

/// RMSE over `t > 1 s` of an estimate against the truth, and the truth's RMS.
fn errors(log: &ArmLog, estimates: &[f64], names: &[String], quantity: &str) -> (f64, f64) {
    let times: Vec<f64> = column(log, "t").collect();
    let j = names.iter().position(|n| n == quantity).unwrap();
    let (mut error, mut power, mut count) = (0.0, 0.0, 0.0);
    for ((truth, t), row) in
        column(log, &format!("true_{quantity}")).zip(&times).zip(estimates.chunks_exact(names.len()))
    {
        if *t > 1.0 {
            error += (row[j] - truth).powi(2);
            power += truth * truth;
            count += 1.0;
        }
    }
    ((error / count).sqrt(), (power / count).sqrt())
}

/// `(times, measurements, inputs)` of a simulated log in the model's measurement order.
fn log_rows(log: &ArmLog, arm: &AnyArm) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let quantities = arm.quantities();
    let times: Vec<f64> = column(log, "t").collect();
    let mut measurements = vec![f64::NAN; times.len() * quantities.measurements.len()];
    for (m, name) in quantities.measurements.iter().enumerate() {
        if log.columns.contains(name) {
            for (k, value) in column(log, name).enumerate() {
                measurements[k * quantities.measurements.len() + m] = value;
            }
        }
    }
    let mut inputs = vec![0.0; times.len() * quantities.inputs.len()];
    for (i, name) in quantities.inputs.iter().enumerate() {
        for (k, value) in column(log, name).enumerate() {
            inputs[k * quantities.inputs.len() + i] = value;
        }
    }
    (times, measurements, inputs)
}

#[test]
fn the_ekf_estimates_an_elastic_arms_acceleration_and_jerk() {
    let model = arm(true);
    let log = simulation(5.0).run(&model).unwrap();
    let (times, measurements, inputs) = log_rows(&log, &model);
    let names = model.quantities().outputs;
    assert_eq!(model.kind(), ArmKind::Elastic);
    let estimation = EstimationModel::Arm(model);
    assert_eq!(estimation.formulation().states, 12);
    let spec = EstimatorSpec {
        filter: FilterKind::ExtendedKalman,
        initialisation: Initialisation::FirstMeasurement,
        ..EstimatorSpec::default()
    };
    let mut estimator = estimation.build(&spec).unwrap();
    let result = run(&mut *estimator, &Log { times: &times, measurements: &measurements, inputs: &inputs }).unwrap();
    for joint in ["waist", "shoulder", "elbow"] {
        let (acceleration, acceleration_rms) = errors(&log, &result.output_means, &names, &format!("ddq_{joint}"));
        let (jerk, jerk_rms) = errors(&log, &result.output_means, &names, &format!("dddq_{joint}"));
        println!(
            "arm3 elastic EKF, {joint}: acceleration RMSE {:.1} % of its RMS, jerk {:.1} %",
            100.0 * acceleration / acceleration_rms,
            100.0 * jerk / jerk_rms
        );
        assert!(acceleration < 0.05 * acceleration_rms && jerk < 0.15 * jerk_rms, "{joint}");
    }
    assert_eq!(result.diagnostics.repairs(), 0);
}
