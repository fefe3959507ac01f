//! Properties of the rigid-body functions that hold for any chain, checked on the committed
//! URDFs (UR5, Panda arm, double pendulum, the prismatic test arm) at seeded random states, and
//! the URDF reader's errors.

use fastarm_core::integrate::rk4_step;
use fastarm_core::rigid_body::urdf::{Options, parse};
use fastarm_core::rigid_body::{
    Chain, Pose, forward_dynamics, forward_dynamics_derivatives, forward_kinematics, gravity_torque, inverse_dynamics,
    mass_matrix,
};
use nalgebra::{SMatrix, SVector, Vector3};
use num_dual::{DualSVec64, jacobian};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn urdf_text(file: &str) -> (String, String) {
    let path = format!("{}/../../tests/fixtures/rigid_body/urdf/{file}", env!("CARGO_MANIFEST_DIR"));
    (std::fs::read_to_string(&path).unwrap(), path)
}

fn chain<const N: usize>(file: &str, tip: Option<&str>) -> Chain<N> {
    let (text, path) = urdf_text(file);
    let options = Options { tip_link: tip.map(str::to_owned), locked: Vec::new() };
    parse(&text, &path, &options).unwrap().chain::<N>().unwrap()
}

fn ur5() -> Chain<6> {
    chain("ur5_robot.urdf", None)
}

fn panda() -> Chain<7> {
    chain("panda.urdf", Some("panda_hand"))
}

fn pendulum() -> Chain<2> {
    chain("double_pendulum.urdf", None)
}

/// Revolute, prismatic (oblique axis) and revolute joints; the side branch locked at 0.
fn prismatic_arm() -> Chain<3> {
    chain("prismatic_arm.urdf", Some("tool"))
}

fn random<const N: usize>(rng: &mut ChaCha8Rng, bound: f64) -> SVector<f64, N> {
    SVector::from_fn(|_, _| rng.random_range(-bound..bound))
}

fn close<const R: usize, const C: usize>(a: &SMatrix<f64, R, C>, b: &SMatrix<f64, R, C>, tolerance: f64) -> bool {
    (a - b).abs().max() <= tolerance * b.abs().max().max(1.0)
}

/// Runs `check` at 50 seeded random states `[q, q̇, q̈]`.
fn each_state<const N: usize>(chain: &Chain<N>, seed: u64, mut check: impl FnMut(&Chain<N>, [SVector<f64, N>; 3])) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    for _ in 0..50 {
        let state = [random(&mut rng, 3.0), random(&mut rng, 2.0), random(&mut rng, 5.0)];
        check(chain, state);
    }
}

fn mass_matrix_is_symmetric_positive_definite<const N: usize>(chain: &Chain<N>, seed: u64) {
    each_state(chain, seed, |chain, [q, _, _]| {
        let m = mass_matrix(chain, &q);
        assert_eq!(m, m.transpose());
        assert!(m.cholesky().is_some(), "M(q) not positive definite at {q}");
    });
}

#[test]
fn mass_matrices_are_symmetric_positive_definite() {
    mass_matrix_is_symmetric_positive_definite(&ur5(), 1);
    mass_matrix_is_symmetric_positive_definite(&panda(), 2);
    mass_matrix_is_symmetric_positive_definite(&pendulum(), 3);
    mass_matrix_is_symmetric_positive_definite(&prismatic_arm(), 13);
}

fn forward_inverts_inverse<const N: usize>(chain: &Chain<N>, seed: u64) {
    each_state(chain, seed, |chain, [q, dq, ddq]| {
        let tau = inverse_dynamics(chain, &q, &dq, &ddq);
        let back = forward_dynamics(chain, &q, &dq, &tau);
        assert!(close(&back, &ddq, 1e-10), "FD(ID(q̈)) = {back} ≠ {ddq}");
    });
}

#[test]
fn forward_dynamics_inverts_inverse_dynamics() {
    forward_inverts_inverse(&ur5(), 4);
    forward_inverts_inverse(&panda(), 5);
    forward_inverts_inverse(&pendulum(), 6);
    forward_inverts_inverse(&prismatic_arm(), 14);
}

fn inverse_is_affine_in_acceleration<const N: usize>(chain: &Chain<N>, seed: u64) {
    each_state(chain, seed, |chain, [q, dq, ddq]| {
        let bias = inverse_dynamics(chain, &q, &dq, &SVector::zeros());
        let tau = inverse_dynamics(chain, &q, &dq, &ddq);
        assert!(close(&(tau - bias), &(mass_matrix(chain, &q) * ddq), 1e-11));
        let gravity = inverse_dynamics(chain, &q, &SVector::zeros(), &SVector::zeros());
        assert!(close(&gravity_torque(chain, &q), &gravity, 1e-13));
    });
}

#[test]
fn inverse_dynamics_is_linear_in_acceleration_with_the_mass_matrix() {
    inverse_is_affine_in_acceleration(&ur5(), 7);
    inverse_is_affine_in_acceleration(&panda(), 8);
    inverse_is_affine_in_acceleration(&pendulum(), 9);
    inverse_is_affine_in_acceleration(&prismatic_arm(), 15);
}

/// The dual-number Jacobian of `ID` with respect to `q` against central differences.
fn dual_jacobian_matches_differences<const N: usize>(chain: &Chain<N>, seed: u64) {
    each_state(chain, seed, |chain, [q, dq, ddq]| {
        let (dq_dual, ddq_dual) = (dq.map(DualSVec64::<N>::from), ddq.map(DualSVec64::<N>::from));
        let (value, exact) =
            jacobian(|q: SVector<DualSVec64<N>, N>| inverse_dynamics(chain, &q, &dq_dual, &ddq_dual), &q);
        assert!(close(&value, &inverse_dynamics(chain, &q, &dq, &ddq), 1e-14));
        let h = 1e-6;
        let differences = SMatrix::<f64, N, N>::from_fn(|row, column| {
            let step = SVector::<f64, N>::from_fn(|i, _| if i == column { h } else { 0.0 });
            let ahead = inverse_dynamics(chain, &(q + step), &dq, &ddq)[row];
            let behind = inverse_dynamics(chain, &(q - step), &dq, &ddq)[row];
            (ahead - behind) / (2.0 * h)
        });
        assert!(close(&exact, &differences, 1e-7), "dual {exact} differences {differences}");
    });
}

#[test]
fn dual_number_jacobian_of_inverse_dynamics_matches_finite_differences() {
    dual_jacobian_matches_differences(&ur5(), 10);
    dual_jacobian_matches_differences(&panda(), 11);
    dual_jacobian_matches_differences(&pendulum(), 12);
    dual_jacobian_matches_differences(&prismatic_arm(), 16);
}

/// The analytic derivatives of the forward dynamics against dual numbers: through the ABA
/// without armature; with armature, `(M + B)⁻¹` and `−(M + B)⁻¹ ∂ID/∂(q, q̇)` with the RNEA's
/// derivatives in dual numbers at the returned `q̈`, and `along` against those matrices times
/// the directions, at seeded states.
fn analytic_derivatives_match_dual_numbers<const N: usize>(chain: &Chain<N>, seed: u64) {
    let constant = |v: &SVector<f64, N>| v.map(DualSVec64::from_re);
    each_state(chain, seed, |chain, [q, dq, tau]| {
        let derivatives = forward_dynamics_derivatives(chain, &q, &dq, &tau, &SVector::zeros());
        let (acceleration, by_position) =
            jacobian(|q| forward_dynamics(chain, &q, &constant(&dq), &constant(&tau)), &q);
        let (_, by_velocity) = jacobian(|dq| forward_dynamics(chain, &constant(&q), &dq, &constant(&tau)), &dq);
        let (_, by_torque) = jacobian(|tau| forward_dynamics(chain, &constant(&q), &constant(&dq), &tau), &tau);
        assert!(close(&derivatives.acceleration, &acceleration, 1e-11), "q̈ at {q}");
        assert!(close(&derivatives.by_position(), &by_position, 1e-10), "∂q̈/∂q at {q}");
        assert!(close(&derivatives.by_velocity(), &by_velocity, 1e-10), "∂q̈/∂q̇ at {q}");
        assert!(close(&derivatives.by_torque, &by_torque, 1e-10), "∂q̈/∂τ at {q}");
    });
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let armature = random::<N>(&mut rng, 1.0).abs();
    each_state(chain, seed, |chain, [q, dq, tau]| {
        let derivatives = forward_dynamics_derivatives(chain, &q, &dq, &tau, &armature);
        let ddq = derivatives.acceleration;
        let inertia = mass_matrix(chain, &q) + SMatrix::from_diagonal(&armature);
        assert!(close(&(inertia * derivatives.by_torque), &SMatrix::identity(), 1e-12), "(M + B)⁻¹ at {q}");
        let balance = inverse_dynamics(chain, &q, &dq, &ddq) + armature.component_mul(&ddq);
        assert!(close(&balance, &tau, 1e-11), "ID(q̈) + B q̈ = {balance} ≠ τ = {tau}");
        let (_, by_q) = jacobian(|q| inverse_dynamics(chain, &q, &constant(&dq), &constant(&ddq)), &q);
        let (_, by_dq) = jacobian(|dq| inverse_dynamics(chain, &constant(&q), &dq, &constant(&ddq)), &dq);
        assert!(close(&derivatives.by_position(), &-(inertia.cholesky().unwrap().solve(&by_q)), 1e-10), "∂q̈/∂q at {q}");
        assert!(close(&derivatives.by_velocity(), &-(inertia.cholesky().unwrap().solve(&by_dq)), 1e-10), "∂q̈/∂q̇");
        // Along directions, (M + B)⁻¹ applied last: the formed derivatives times the directions.
        let positions = SMatrix::<f64, N, 3>::from_fn(|i, j| ((3 * i + j) as f64 * 0.7).sin());
        let (velocities, torques) = (positions.map(|v| v.cos()), positions.map(|v| 2.0 * v - 0.3));
        let formed = derivatives.by_position() * positions
            + derivatives.by_velocity() * velocities
            + derivatives.by_torque * torques;
        assert!(close(&derivatives.along(&positions, &velocities, &torques), &formed, 1e-12), "along at {q}");
    });
}

#[test]
fn analytic_dynamics_derivatives_match_dual_numbers() {
    analytic_derivatives_match_dual_numbers(&ur5(), 21);
    analytic_derivatives_match_dual_numbers(&panda(), 22);
    analytic_derivatives_match_dual_numbers(&pendulum(), 23);
    analytic_derivatives_match_dual_numbers(&prismatic_arm(), 24);
}

/// Kinetic plus potential energy of the chain, `½ q̇ᵀ M q̇ − Σ mᵢ g · cᵢ`.
fn energy<const N: usize>(chain: &Chain<N>, q: &SVector<f64, N>, dq: &SVector<f64, N>) -> f64 {
    let kinetic = 0.5 * (dq.transpose() * mass_matrix(chain, q) * dq)[0];
    let poses = forward_kinematics(chain, q);
    let potential: f64 = chain
        .joints()
        .iter()
        .zip(&poses)
        .map(|(joint, pose)| {
            let center = pose.translation + pose.rotation * joint.body.center_of_mass;
            -joint.body.mass * chain.gravity().dot(&center)
        })
        .sum();
    kinetic + potential
}

#[test]
fn free_double_pendulum_conserves_energy() {
    let chain = pendulum();
    let mut x = SVector::<f64, 4>::from([2.0, -1.0, 0.5, 3.0]);
    let split = |x: &SVector<f64, 4>| (SVector::from([x[0], x[1]]), SVector::from([x[2], x[3]]));
    let start = {
        let (q, dq) = split(&x);
        energy(&chain, &q, &dq)
    };
    let dynamics = |x: &SVector<f64, 4>| {
        let (q, dq) = split(x);
        let ddq = forward_dynamics(&chain, &q, &dq, &SVector::zeros());
        SVector::from([dq[0], dq[1], ddq[0], ddq[1]])
    };
    let (mut lowest, mut highest) = (start, start);
    // 1 s in RK4 steps of 0.1 ms: the energy error of RK4 falls as h⁴, to ~1e-10 relative here.
    for _ in 0..10_000 {
        x = rk4_step(dynamics, &x, 1e-4);
        let (q, dq) = split(&x);
        let e = energy(&chain, &q, &dq);
        (lowest, highest) = (lowest.min(e), highest.max(e));
    }
    let kinetic_scale = {
        let (q, dq) = split(&x);
        0.5 * (dq.transpose() * mass_matrix(&chain, &q) * dq)[0]
    };
    assert!(kinetic_scale > 1e-3, "the pendulum moves");
    assert!((highest - lowest) <= 1e-9 * kinetic_scale.max(start.abs()), "energy in [{lowest}, {highest}]");
}

/// A two-link robot whose pieces the error tests replace.
const GOOD: &str = r#"<?xml version="1.0"?>
<robot name="test">
  <link name="base"/>
  <link name="arm">
    <inertial>
      <origin xyz="0 0 0.5" rpy="0 0 0"/>
      <mass value="2"/>
      <inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.01"/>
    </inertial>
  </link>
  <joint name="shoulder" type="revolute">
    <parent link="base"/>
    <child link="arm"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1" upper="1" effort="10" velocity="1"/>
  </joint>
</robot>
"#;

fn error_of(text: &str) -> String {
    match parse(text, "test.urdf", &Options::default()) {
        Ok(_) => panic!("no error"),
        Err(error) => error.to_string(),
    }
}

#[test]
fn the_test_robot_is_valid() {
    let robot = parse(GOOD, "test.urdf", &Options::default()).unwrap();
    assert_eq!((robot.root_link.as_str(), robot.tip_link.as_str()), ("base", "arm"));
    let chain = robot.chain::<1>().unwrap();
    // A rod of 2 kg, centre 0.5 m out, about a horizontal axis: M = 0.1 + 2 · 0.5².
    let m = mass_matrix(&chain, &SVector::<f64, 1>::zeros())[0];
    assert!((m - 0.6).abs() < 1e-15, "{m}");
    let message = robot.chain::<2>().unwrap_err().to_string();
    assert!(message.contains("has 1 movable joints") && message.contains("not 2"), "{message}");
}

#[test]
fn a_joint_without_child_link_names_file_line_and_joint() {
    let message = error_of(&GOOD.replace("    <child link=\"arm\"/>\n", ""));
    assert_eq!(message, "test.urdf:11: <joint 'shoulder'>: joint without <child link=…>");
    let message = error_of(&GOOD.replace("<child link=\"arm\"/>", "<child link=\"forearm\"/>"));
    assert_eq!(message, "test.urdf:13: <joint 'shoulder'>: unknown child link 'forearm'");
}

#[test]
fn a_missing_mass_names_file_line_and_link() {
    let message = error_of(&GOOD.replace("      <mass value=\"2\"/>\n", ""));
    assert_eq!(message, "test.urdf:5: <link 'arm'>: <inertial> has no <mass>");
}

#[test]
fn a_non_positive_definite_inertia_names_file_line_and_link() {
    let message = error_of(&GOOD.replace("izz=\"0.01\"", "izz=\"-0.01\""));
    assert!(
        message.starts_with("test.urdf:8: <link 'arm'>: inertia (ixx ixy ixz iyy iyz izz = 0.1 0 0 0.1 0 -0.01)"),
        "{message}"
    );
    assert!(message.contains("positive definite"), "{message}");
}

#[test]
fn tree_errors_name_the_element() {
    let second_parent = GOOD.replace(
        "</robot>",
        "  <link name=\"other\"/>\n  <joint name=\"again\" type=\"fixed\"><parent link=\"other\"/><child link=\"arm\"/></joint>\n</robot>",
    );
    let message = error_of(&second_parent);
    assert!(
        message.starts_with("test.urdf:18: <joint 'again'>: link 'arm' already has the parent joint 'shoulder'"),
        "{message}"
    );
    let unknown_parent = GOOD.replace("<parent link=\"base\"/>", "<parent link=\"nowhere\"/>");
    assert_eq!(error_of(&unknown_parent), "test.urdf:12: <joint 'shoulder'>: unknown parent link 'nowhere'");
    let malformed = GOOD.replace("</robot>", "");
    assert!(error_of(&malformed).starts_with("test.urdf:"), "{}", error_of(&malformed));
}

#[test]
fn several_chains_need_a_tip_and_the_error_names_the_candidates() {
    let (text, path) = urdf_text("panda.urdf");
    let message = match parse(&text, &path, &Options::default()) {
        Ok(_) => panic!("the Panda's fingers make two chains"),
        Err(error) => error.to_string(),
    };
    assert!(message.contains("'panda_leftfinger'") && message.contains("'panda_rightfinger'"), "{message}");
    assert!(message.contains("choose the tip link"), "{message}");
    let on_chain = Options { tip_link: Some("panda_hand".into()), locked: vec![("panda_joint3".into(), 0.1)] };
    let message = parse(&text, &path, &on_chain).unwrap_err().to_string();
    assert!(message.contains("<joint 'panda_joint3'>: on the chain to the tip"), "{message}");
}

#[test]
fn the_ur5_reads_its_transmissions_and_limits() {
    let (text, path) = urdf_text("ur5_robot.urdf");
    let robot = parse(&text, &path, &Options::default()).unwrap();
    assert_eq!(robot.tip_link, "wrist_3_link");
    assert!(robot.transmissions.iter().all(|t| t.as_ref().and_then(|t| t.reduction) == Some(1.0)));
    let elbow = &robot.joints[2];
    assert_eq!(elbow.name, "elbow_joint");
    // The file's 11-digit π: `lower="-3.14159265359" upper="3.14159265359"`.
    let limits = elbow.limits.unwrap();
    assert_eq!((limits.lower, limits.upper), ("-3.14159265359".parse().unwrap(), "3.14159265359".parse().unwrap()));
}

#[test]
fn chain_construction_names_the_joint_and_the_bad_value() {
    let gravity = Vector3::new(0.0, 0.0, -9.81);
    let mut joints = ur5().joints().clone();
    joints[2].body.mass = 0.0;
    let message = Chain::new(joints, Pose::identity(), gravity).unwrap_err().to_string();
    assert_eq!(message, "joint 'elbow_joint': mass = 0: must be a finite number > 0");
    let mut joints = ur5().joints().clone();
    joints[0].axis = Vector3::new(0.0, 0.0, 2.0);
    let message = Chain::new(joints, Pose::identity(), gravity).unwrap_err().to_string();
    assert!(message.starts_with("joint 'shoulder_pan_joint': axis [0.0, 0.0, 2.0] has length 2"), "{message}");
    let mut joints = ur5().joints().clone();
    joints[1].body.inertia[(2, 2)] = -1.0;
    let message = Chain::new(joints, Pose::identity(), gravity).unwrap_err().to_string();
    assert!(message.contains("'shoulder_lift_joint'") && message.contains("must be positive definite"), "{message}");
    let message = ur5().with_gravity(Vector3::new(0.0, f64::NAN, 0.0)).unwrap_err().to_string();
    assert_eq!(message, "gravity[1] = NaN: must be finite");
}
