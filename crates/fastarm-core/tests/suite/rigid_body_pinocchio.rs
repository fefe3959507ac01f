//! fastarm's rigid-body dynamics against Pinocchio's, on the fixtures that
//! tests/fixtures/rigid_body/make_fixtures.py recorded for UR5, Panda (arm chain, fingers
//! locked) and a double pendulum from example-robot-data, and for the repository's test arm with a
//! prismatic joint and a locked prismatic branch: 100 seeded states each.
//!
//! Error measure, per sample and quantity: the largest absolute entry difference divided by the
//! largest absolute entry of Pinocchio's value (∞-norm of the entries, vector or matrix), which
//! must be ≤ 1e-10. The largest measured errors are printed (`--nocapture`) and quoted in
//! docs/rigid_body.md.

use fastarm_core::rigid_body::urdf::{Options, parse};
use fastarm_core::rigid_body::{Chain, forward_dynamics, gravity_torque, inverse_dynamics, mass_matrix, tip_pose};
use nalgebra::{DMatrix, SMatrix, SVector, Vector3};
use serde_json::Value;

const TOLERANCE: f64 = 1e-10;
const QUANTITIES: [&str; 6] = ["rnea", "crba", "aba", "gravity", "tip_rotation", "tip_translation"];

fn fixture_directory() -> String {
    format!("{}/../../tests/fixtures/rigid_body", env!("CARGO_MANIFEST_DIR"))
}

fn read_fixture(name: &str) -> Value {
    let path = format!("{}/{name}.json", fixture_directory());
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    serde_json::from_str(&text).unwrap()
}

fn numbers(value: &Value) -> Vec<f64> {
    match value {
        Value::Array(items) => items.iter().flat_map(numbers).collect(),
        other => vec![other.as_f64().unwrap()],
    }
}

fn vector<const N: usize>(value: &Value) -> SVector<f64, N> {
    SVector::from_column_slice(&numbers(value))
}

/// A row-major nested array as a matrix.
fn matrix(value: &Value) -> DMatrix<f64> {
    let rows = value.as_array().unwrap().len();
    let entries = numbers(value);
    DMatrix::from_row_slice(rows, entries.len() / rows, &entries)
}

fn relative_error(ours: &[f64], reference: &[f64]) -> f64 {
    assert_eq!(ours.len(), reference.len());
    let difference = ours.iter().zip(reference).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
    let scale = reference.iter().map(|b| b.abs()).fold(0.0, f64::max);
    difference / scale
}

/// The chain of a fixture's URDF with the fixture's tip, locked joints and gravity.
fn chain_of<const N: usize>(fixture: &Value) -> Chain<N> {
    let urdf = fixture["urdf"].as_str().unwrap();
    let path = format!("{}/{urdf}", fixture_directory());
    let text = std::fs::read_to_string(&path).unwrap();
    let locked = fixture["locked"].as_object().unwrap().iter().map(|(k, v)| (k.clone(), v.as_f64().unwrap()));
    let options =
        Options { tip_link: Some(fixture["tip_link"].as_str().unwrap().to_owned()), locked: locked.collect() };
    let robot = parse(&text, &path, &options).unwrap();
    let names: Vec<&str> = robot.joints.iter().map(|joint| joint.name.as_str()).collect();
    let expected: Vec<&str> = fixture["joint_names"].as_array().unwrap().iter().map(|n| n.as_str().unwrap()).collect();
    assert_eq!(names, expected, "the chain's joints are Pinocchio's, in its order");
    let gravity = Vector3::from_column_slice(&numbers(&fixture["gravity"]));
    robot.chain::<N>().unwrap().with_gravity(gravity).unwrap()
}

/// Compares every sample of the fixture; returns the largest error of each quantity.
fn compare<const N: usize>(name: &str) -> [f64; 6] {
    let fixture = read_fixture(name);
    let chain = chain_of::<N>(&fixture);
    let samples = fixture["samples"].as_array().unwrap();
    assert_eq!(samples.len(), 100);
    let mut worst = [0.0f64; 6];
    for (index, sample) in samples.iter().enumerate() {
        let (q, dq) = (vector::<N>(&sample["q"]), vector::<N>(&sample["dq"]));
        let (ddq, tau) = (vector::<N>(&sample["ddq"]), vector::<N>(&sample["tau"]));
        let mass: SMatrix<f64, N, N> = mass_matrix(&chain, &q);
        let pose = tip_pose(&chain, &q);
        let ours: [Vec<f64>; 6] = [
            inverse_dynamics(&chain, &q, &dq, &ddq).as_slice().to_vec(),
            mass.transpose().as_slice().to_vec(),
            forward_dynamics(&chain, &q, &dq, &tau).as_slice().to_vec(),
            gravity_torque(&chain, &q).as_slice().to_vec(),
            pose.rotation.transpose().as_slice().to_vec(),
            pose.translation.as_slice().to_vec(),
        ];
        for (k, quantity) in QUANTITIES.iter().enumerate() {
            let reference = match *quantity {
                "crba" | "tip_rotation" => matrix(&sample[*quantity]).transpose().as_slice().to_vec(),
                _ => numbers(&sample[*quantity]),
            };
            let error = relative_error(&ours[k], &reference);
            assert!(error <= TOLERANCE, "{name} sample {index}: {quantity} relative error {error:e}");
            worst[k] = worst[k].max(error);
        }
    }
    let report: Vec<String> = QUANTITIES.iter().zip(worst).map(|(q, e)| format!("{q} {e:.1e}")).collect();
    println!("{name} (pinocchio {}): largest relative errors: {}", fixture["pinocchio"], report.join(", "));
    worst
}

#[test]
fn ur5_matches_pinocchio() {
    compare::<6>("ur5");
}

#[test]
fn panda_arm_matches_pinocchio() {
    compare::<7>("panda");
}

#[test]
fn double_pendulum_matches_pinocchio() {
    compare::<2>("double_pendulum");
}

#[test]
fn prismatic_arm_matches_pinocchio() {
    compare::<3>("prismatic_arm");
}

#[test]
fn fixtures_record_their_provenance() {
    for name in ["ur5", "panda", "double_pendulum", "prismatic_arm"] {
        let fixture = read_fixture(name);
        for key in ["pinocchio", "example_robot_data", "seed", "source", "generator"] {
            assert!(!fixture[key].is_null(), "{name}.json has no '{key}'");
        }
    }
}
