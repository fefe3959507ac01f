//! The arm models of `fastarm_core::models::arm` (issue #18): one elastic joint against the
//! five-bar's joint equations, the elastic arm's link acceleration against the forward dynamics
//! (and Pinocchio's fixtures), the exact jerk against finite differences, energy conservation,
//! the rigid arm's disturbance and armature, the elasticity table's errors, [`AnyChain`].
//!
//! The measured numbers are printed (`--nocapture`) and quoted in docs/rigid_body.md.

use fastarm_core::integrate::{discrete_jacobian, discrete_step, rk4_step};
use fastarm_core::model::{Model, Outputs};
use fastarm_core::models::arm::{
    AnyChain, Drive, ElasticArm, ElasticArm1, ElasticArm2, ElasticArm7, ElasticJoint, ElasticityTable, RigidArm2,
    RigidArm7, RigidArmNominal2, named_columns,
};
use fastarm_core::models::fivebar::{Joint as FiveBarJoint, LinkAngle};
use fastarm_core::rigid_body::urdf::{Options, Robot, parse};
use fastarm_core::rigid_body::{Chain, forward_dynamics, gravity_torque, inverse_dynamics, mass_matrix};
use nalgebra::{SVector, Vector3};
use num_dual::DualSVec64;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::Value;

fn fixtures() -> String {
    format!("{}/../../tests/fixtures/rigid_body", env!("CARGO_MANIFEST_DIR"))
}

fn robot(file: &str, tip: Option<&str>, locked: &[(&str, f64)]) -> Robot {
    let path = format!("{}/urdf/{file}", fixtures());
    let text = std::fs::read_to_string(&path).unwrap();
    let locked = locked.iter().map(|(name, q)| ((*name).to_owned(), *q)).collect();
    parse(&text, &path, &Options { tip_link: tip.map(str::to_owned), locked }).unwrap()
}

fn pendulum() -> Robot {
    robot("double_pendulum.urdf", Some("link2"), &[])
}

fn panda() -> Robot {
    robot("panda.urdf", Some("panda_hand_tcp"), &[("panda_finger_joint1", 0.015), ("panda_finger_joint2", 0.025)])
}

fn gravity() -> Vector3<f64> {
    Vector3::new(0.0, 0.0, -9.81)
}

fn random<const N: usize>(rng: &mut ChaCha8Rng, bound: f64) -> SVector<f64, N> {
    SVector::from_fn(|_, _| rng.random_range(-bound..bound))
}

/// An elasticity table giving every joint of `robot` the same values.
fn table_for(robot: &Robot, body: &str) -> ElasticityTable {
    let text: String = robot.joints.iter().map(|joint| format!("[{}]\n{body}\n", joint.name)).collect();
    ElasticityTable::parse(&text, "test.toml").unwrap()
}

/// One revolute joint about z carrying a point mass `m` at `l` along x (with a small inertia,
/// since a body needs a positive definite one), under gravity along −y: the five-bar's joint.
fn point_mass_urdf(mass: f64, length: f64, inertia: f64) -> String {
    format!(
        r#"<robot name="point">
  <link name="base"/>
  <link name="arm">
    <inertial>
      <origin xyz="{length} 0 0"/>
      <mass value="{mass}"/>
      <inertia ixx="{inertia}" ixy="0" ixz="0" iyy="{inertia}" iyz="0" izz="{inertia}"/>
    </inertial>
  </link>
  <joint name="joint" type="revolute">
    <parent link="base"/>
    <child link="arm"/>
    <axis xyz="0 0 1"/>
  </joint>
</robot>"#
    )
}

#[test]
fn one_elastic_joint_with_a_point_mass_is_the_five_bar_joint() {
    let (mass, length, inertia, g) = (0.7, 0.3, 2e-3, 9.8);
    let (k, b, j) = (120.0, 0.15, 0.04);
    let robot = parse(&point_mass_urdf(mass, length, inertia), "point.urdf", &Options::default()).unwrap();
    let table = ElasticityTable::parse(
        &format!("[joint]\nstiffness = {k}\nrotor_inertia = {j}\nviscous_friction = {b}\n"),
        "point.toml",
    )
    .unwrap();
    let arm = ElasticArm1::from_robot(&robot, &table, Vector3::new(0.0, -g, 0.0)).unwrap();
    let five_bar = FiveBarJoint { d: mass * length * length + inertia, gc: g * mass * length, k, j, b };
    let mut rng = ChaCha8Rng::seed_from_u64(20261230);
    let (mut worst, mut largest_absolute): (f64, f64) = (0.0, 0.0);
    for _ in 0..200 {
        let x = random::<4>(&mut rng, 3.0);
        let u = SVector::<f64, 1>::new(rng.random_range(-5.0..5.0));
        let angle = LinkAngle::new(x[0]);
        let expected =
            [x[2], x[3], five_bar.link_acceleration(&angle, x[1]), five_bar.motor_acceleration(u[0], x[0], x[1], x[3])];
        let derivative = arm.dynamics(&x, &u);
        let jerk = arm.outputs(&x, &u)[3];
        let jerk_difference = (jerk - five_bar.link_jerk(&angle, x[2], x[3])).abs();
        let jerk_expected = five_bar.link_jerk(&angle, x[2], x[3]);
        // Relative to the entry (at least 1): the two evaluate the same formula in another order.
        let relative = |ours: f64, theirs: f64| (ours - theirs).abs() / theirs.abs().max(1.0);
        let difference =
            (0..4).map(|i| relative(derivative[i], expected[i])).fold(relative(jerk, jerk_expected), f64::max);
        worst = worst.max(difference);
        largest_absolute = largest_absolute.max(jerk_difference);
    }
    println!(
        "one elastic joint vs the five-bar's joint: largest relative difference {worst:.2e} \
         (largest absolute jerk difference {largest_absolute:.2e})"
    );
    assert!(worst <= 1e-12, "largest difference {worst:e}");
}

fn numbers(value: &Value) -> Vec<f64> {
    match value {
        Value::Array(items) => items.iter().flat_map(numbers).collect(),
        other => vec![other.as_f64().unwrap()],
    }
}

/// The elastic Panda's link acceleration, with `θ` placed so that the spring torque is the
/// fixture's `τ`, against Pinocchio's `aba(q, q̇, τ)`; and against `forward_dynamics` with the
/// spring torque, with damping, at random states.
#[test]
fn elastic_link_acceleration_is_the_forward_dynamics_of_the_spring_torque() {
    let robot = panda();
    let (k, d) = (800.0, 3.0);
    let table = table_for(&robot, &format!("stiffness = {k}\ndamping = {d}\nrotor_inertia = 0.2"));
    let arm = ElasticArm7::from_robot(&robot, &table, gravity()).unwrap();
    let text = std::fs::read_to_string(format!("{}/panda.json", fixtures())).unwrap();
    let fixture: Value = serde_json::from_str(&text).unwrap();
    let mut worst: f64 = 0.0;
    for sample in fixture["samples"].as_array().unwrap() {
        let (q, dq, tau, aba) =
            (numbers(&sample["q"]), numbers(&sample["dq"]), numbers(&sample["tau"]), numbers(&sample["aba"]));
        let x = SVector::<f64, 28>::from_fn(|i, _| match i / 7 {
            0 => q[i],
            1 => q[i - 7] + tau[i - 7] / k,
            _ => dq[i % 7],
        });
        let ddq = arm.dynamics(&x, &SVector::zeros()).fixed_rows::<7>(14).into_owned();
        let scale = aba.iter().fold(0.0f64, |m, a| m.max(a.abs()));
        worst = worst.max((0..7).map(|i| (ddq[i] - aba[i]).abs()).fold(0.0, f64::max) / scale);
    }
    println!("elastic Panda link acceleration vs Pinocchio's aba: largest relative error {worst:.2e}");
    assert!(worst <= 1e-10, "{worst:e}");
    let mut rng = ChaCha8Rng::seed_from_u64(20261231);
    for _ in 0..20 {
        let x = random::<28>(&mut rng, 1.0);
        let u = random::<7>(&mut rng, 10.0);
        let torque = arm.joint_torque(&x);
        let expected =
            forward_dynamics(arm.chain(), &x.fixed_rows::<7>(0).into(), &x.fixed_rows::<7>(14).into(), &torque);
        let derivative = arm.dynamics(&x, &u);
        assert_eq!(derivative.fixed_rows::<7>(14).into_owned(), expected);
        let outputs = arm.outputs(&x, &u);
        assert_eq!(outputs.fixed_rows::<7>(14).into_owned(), expected, "the output q̈ is the state's");
        assert_eq!(outputs.fixed_rows::<7>(42).into_owned(), torque);
        assert_eq!(arm.measure(&x).fixed_rows::<7>(28).into_owned(), torque);
        for i in 0..7 {
            let drive = &arm.joints()[i].drive;
            let motor = (u[i] - torque[i] - drive.friction(x[21 + i])) / drive.rotor_inertia;
            assert!((derivative[21 + i] - motor).abs() <= 1e-12 * motor.abs().max(1.0));
        }
    }
}

/// Central differences of `q̈(x(t))` along an RK4 trajectory against the exact jerk output.
/// The largest relative difference between the exact jerk and central differences of
/// `q̈(x(t))` over two RK4 steps of `h` along the trajectory from `x`, every millisecond for
/// 20 ms.
fn jerk_error<const N: usize, const NX: usize, const NZ: usize, const NY: usize>(
    arm: &ElasticArm<N, NX, NZ, NY>,
    mut x: SVector<f64, NX>,
    u: &SVector<f64, N>,
    h: f64,
) -> f64 {
    let step = |x: &SVector<f64, NX>| rk4_step(|x| arm.dynamics(x, u), x, h);
    let acceleration = |x: &SVector<f64, NX>| arm.accelerations(x, u).1;
    let every = (1e-3 / h).round() as usize;
    let mut worst: f64 = 0.0;
    let mut previous = x;
    x = step(&x);
    for k in 1..=20 * every {
        let next = step(&x);
        if k % every == 0 {
            let difference = (acceleration(&next) - acceleration(&previous)) / (2.0 * h);
            let exact = arm.jerk(&x, u);
            worst = worst.max((difference - exact).abs().max() / exact.abs().max());
        }
        (previous, x) = (x, next);
    }
    worst
}

/// The central differences converge to the exact jerk as `h²`: their error falls about
/// fourfold when `h` halves, down to rounding.
#[test]
fn jerk_matches_finite_differences() {
    let robot = pendulum();
    let body =
        "stiffness = 4.0\ndamping = 0.02\nrotor_inertia = 0.01\nviscous_friction = 0.01\ncoulomb_friction = 0.05";
    let pendulum_arm = ElasticArm2::from_robot(&robot, &table_for(&robot, body), gravity()).unwrap();
    let pendulum_start = SVector::from([0.5, -1.0, 0.7, -0.6, 1.0, 2.0, -0.5, 0.3]);
    let pendulum_input = SVector::from([0.05, -0.02]);
    let robot = panda();
    let body = "stiffness = 500.0\ndamping = 1.0\nrotor_inertia = 0.1\nviscous_friction = 0.2\ncoulomb_friction = 0.5";
    let panda_arm = ElasticArm7::from_robot(&robot, &table_for(&robot, body), gravity()).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(20261232);
    let (panda_start, panda_input) = (random::<28>(&mut rng, 1.0), random::<7>(&mut rng, 5.0));
    let mut previous: Option<(f64, f64)> = None;
    for h in [2e-5, 1e-5, 5e-6] {
        let pendulum_error = jerk_error(&pendulum_arm, pendulum_start, &pendulum_input, h);
        let panda_error = jerk_error(&panda_arm, panda_start, &panda_input, h);
        println!("jerk vs central differences, h = {h:.0e} s: pendulum {pendulum_error:.2e}, Panda {panda_error:.2e}");
        assert!(pendulum_error < 1e-5 && panda_error < 1e-4, "{pendulum_error:e} {panda_error:e}");
        if let Some((_, panda_before)) = previous {
            assert!(panda_error < 0.35 * panda_before, "O(h²): {panda_error:e} after {panda_before:e}");
        }
        previous = Some((pendulum_error, panda_error));
    }
}

#[test]
fn outputs_take_dual_numbers() {
    let robot = pendulum();
    let arm = ElasticArm2::from_robot(&robot, &table_for(&robot, "stiffness = 4.0\nrotor_inertia = 0.01"), gravity())
        .unwrap();
    let x = SVector::<f64, 8>::from([0.5, -1.0, 0.7, -0.6, 1.0, 2.0, -0.5, 0.3]);
    let u = SVector::from([0.1, 0.0]);
    let seeded = SVector::<DualSVec64<8>, 8>::from_fn(|i, _| DualSVec64::from_re(x[i]).derivative(i));
    let dual = arm.outputs(&seeded, &u);
    let plain = arm.outputs(&x, &u);
    for i in 0..14 {
        assert_eq!(dual[i].re, plain[i]);
    }
    // The jerk's gradient with respect to q̇₁ against a central difference.
    let delta = 1e-6;
    let (mut up, mut down) = (x, x);
    up[4] += delta;
    down[4] -= delta;
    let difference = (arm.jerk(&up, &u)[0] - arm.jerk(&down, &u)[0]) / (2.0 * delta);
    let exact = dual[6].eps.0.unwrap()[4];
    assert!((difference - exact).abs() <= 1e-6 * exact.abs().max(1.0), "{difference} vs {exact}");
}

#[test]
fn energy_is_conserved_without_damping_and_friction() {
    let robot = pendulum();
    let arm = ElasticArm2::from_robot(&robot, &table_for(&robot, "stiffness = 5.0\nrotor_inertia = 0.01"), gravity())
        .unwrap();
    // The potential in `energy` is that of the gravity torque: ∂V/∂q = g(q).
    let q = SVector::<f64, 2>::from([0.4, -0.9]);
    for i in 0..2 {
        let mut x = SVector::<f64, 8>::zeros();
        let (mut up, mut down) = (x, x);
        (up[i], down[i]) = (q[i] + 1e-6, q[i] - 1e-6);
        up[i + 2] = up[i];
        down[i + 2] = down[i];
        x[i] = q[i];
        let slope = (arm.energy(&up) - arm.energy(&down)) / 2e-6;
        let mut at = SVector::<f64, 2>::zeros();
        at[i] = q[i];
        let torque = gravity_torque(arm.chain(), &at)[i];
        assert!((slope - torque).abs() < 1e-7, "{slope} vs {torque}");
    }
    let mut x = SVector::<f64, 8>::from([1.0, -0.5, 1.3, -0.2, 0.5, 2.0, -1.0, 0.0]);
    let start = arm.energy(&x);
    let (mut lowest, mut highest) = (start, start);
    let u = SVector::zeros();
    // 3 s in RK4 steps of 0.1 ms.
    for _ in 0..30_000 {
        x = rk4_step(|x| arm.dynamics(x, &u), &x, 1e-4);
        let energy = arm.energy(&x);
        (lowest, highest) = (lowest.min(energy), highest.max(energy));
    }
    let drift = (highest - lowest) / start.abs();
    println!("elastic double pendulum, 3 s of RK4 at 0.1 ms: energy {start:.6} J, relative drift {drift:.2e}");
    assert!(drift < 1e-8, "{drift:e}");
}

/// A model's own transition Jacobian against dual numbers over every state through the RK4 map,
/// at seeded states: the same map and the same Jacobian to rounding.
fn transition_jacobian_is_the_dual_number_one<M, const NX: usize, const NU: usize, const NZ: usize>(
    model: &M,
    seed: u64,
    dt: f64,
) where
    M: Model<NX, NU, NZ>,
{
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    for _ in 0..10 {
        let x = random::<NX>(&mut rng, 1.0);
        let u = random::<NU>(&mut rng, 5.0);
        let (state, jacobian) = model.transition_jacobian(&x, &u, dt);
        let (expected_state, expected) = discrete_jacobian::<M, NX, NX, NU, NZ>(model, &x, &u, dt);
        let scale = expected.abs().max();
        assert!((state - expected_state).abs().max() < 1e-13 * expected_state.abs().max().max(1.0), "F(x) at {x}");
        let error = (jacobian - expected).abs().max() / scale;
        assert!(error < 1e-12, "{}: ∂F/∂x off by {error:e} of its largest entry at {x}", M::NAME);
    }
}

#[test]
fn the_arms_analytic_transition_jacobians_are_the_dual_number_ones() {
    let friction = "viscous_friction = 0.2\ncoulomb_friction = 0.5\ncoulomb_velocity = 0.3";
    let body = format!("stiffness = 3000.0\ndamping = 2.0\nrotor_inertia = 0.1\n{friction}");
    let robot = panda();
    let elastic = ElasticArm7::from_robot(&robot, &table_for(&robot, &body), gravity()).unwrap();
    assert!(elastic.substeps(1e-3) > 1);
    transition_jacobian_is_the_dual_number_one(&elastic, 41, 1e-3);
    let pendulum = pendulum();
    let elastic = ElasticArm2::from_robot(&pendulum, &table_for(&pendulum, &body), gravity()).unwrap();
    transition_jacobian_is_the_dual_number_one(&elastic, 42, 2e-3);
    let drive = Drive { rotor_inertia: 0.02, viscous_friction: 0.1, coulomb_friction: 0.3, coulomb_velocity: 0.5 };
    let chain: Chain<7> = robot.chain::<7>().unwrap().with_gravity(gravity()).unwrap();
    transition_jacobian_is_the_dual_number_one(&RigidArm7::new(chain, [drive; 7]).unwrap(), 43, 1e-3);
    let chain: Chain<2> = pendulum.chain().unwrap();
    transition_jacobian_is_the_dual_number_one(&RigidArmNominal2::new(chain, [Drive::default(); 2]).unwrap(), 44, 1e-2);
}

#[test]
fn the_elastic_arms_output_jacobian_is_the_dual_number_one() {
    let body = "stiffness = 3000.0\ndamping = 2.0\nrotor_inertia = 0.1\nviscous_friction = 0.2\ncoulomb_friction = 0.5\ncoulomb_velocity = 0.3";
    let robot = panda();
    let arm = ElasticArm7::from_robot(&robot, &table_for(&robot, body), gravity()).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(45);
    for _ in 0..10 {
        let x = random::<28>(&mut rng, 1.0);
        let u = random::<7>(&mut rng, 5.0);
        let (outputs, sensitivity) = arm.output_jacobian(&x, &u);
        let (expected_outputs, expected) = num_dual::jacobian(|x: SVector<DualSVec64<28>, 28>| arm.outputs(&x, &u), &x);
        assert!((outputs - expected_outputs).abs().max() < 1e-12 * expected_outputs.abs().max(), "outputs at {x}");
        for (row, quantity) in <ElasticArm7 as Outputs<28, 7, 49>>::OUTPUTS.iter().enumerate() {
            let scale = expected.row(row).abs().max().max(1.0);
            let error = (sensitivity.row(row) - expected.row(row)).abs().max() / scale;
            assert!(error < 1e-11, "∂{}/∂x off by {error:e} of the row's largest entry", quantity.name);
        }
    }
}

#[test]
fn the_rigid_arm_adds_the_disturbance_to_the_torque() {
    let robot = panda();
    let arm = RigidArm7::from_robot(&robot, gravity()).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(20261233);
    for _ in 0..20 {
        let x = random::<21>(&mut rng, 1.5);
        let u = random::<7>(&mut rng, 10.0);
        let (q, dq, d) = (x.fixed_rows::<7>(0).into_owned(), x.fixed_rows::<7>(7).into_owned(), x.fixed_rows::<7>(14));
        let expected = forward_dynamics(arm.chain(), &q, &dq, &(u + d));
        let derivative = arm.dynamics(&x, &u);
        assert_eq!(derivative.fixed_rows::<7>(7).into_owned(), expected);
        assert_eq!(derivative.fixed_rows::<7>(0).into_owned(), dq);
        assert_eq!(derivative.fixed_rows::<7>(14).into_owned(), SVector::<f64, 7>::zeros());
        let outputs = arm.outputs(&x, &u);
        let torque = inverse_dynamics(arm.chain(), &q, &dq, &expected);
        assert!((outputs.fixed_rows::<7>(21) - torque).abs().max() < 1e-9 * torque.abs().max());
        assert_eq!(outputs.fixed_rows::<7>(28).into_owned(), d.into_owned());
    }
}

#[test]
fn the_rigid_arm_solves_with_armature_and_friction() {
    let robot = pendulum();
    let chain: Chain<2> = robot.chain().unwrap();
    let drive = Drive { rotor_inertia: 0.02, viscous_friction: 0.1, coulomb_friction: 0.3, coulomb_velocity: 0.05 };
    let arm = RigidArm2::new(chain.clone(), [drive; 2]).unwrap();
    let nominal = RigidArmNominal2::new(chain, [drive; 2]).unwrap();
    let x = SVector::<f64, 6>::from([0.3, -0.8, 1.2, -0.4, 0.2, -0.1]);
    let u = SVector::from([0.05, -0.02]);
    let ddq = arm.dynamics(&x, &u).fixed_rows::<2>(2).into_owned();
    let (q, dq) = (x.fixed_rows::<2>(0).into_owned(), x.fixed_rows::<2>(2).into_owned());
    // (M + diag B) q̈ + C q̇ + g = τ + d − friction.
    let residual = SVector::<f64, 2>::from_fn(|i, _| {
        inverse_dynamics(arm.chain(), &q, &dq, &ddq)[i] + drive.rotor_inertia * ddq[i] - u[i] - x[4 + i]
            + drive.friction(dq[i])
    });
    assert!(residual.abs().max() < 1e-12, "{residual}");
    let without = nominal.dynamics(&x.fixed_rows::<4>(0).into_owned(), &(u + x.fixed_rows::<2>(4)));
    assert!((without.fixed_rows::<2>(2) - ddq).abs().max() < 1e-12);
    let mass = mass_matrix(arm.chain(), &q);
    assert!(mass[(0, 0)] > 0.0);
}

#[test]
fn quantities_name_the_joints_by_index() {
    type Pendulum = RigidArm2;
    let names: Vec<&str> = <Pendulum as Model<6, 2, 4>>::STATES.iter().map(|s| s.name).collect();
    assert_eq!(names, ["q_1", "q_2", "dq_1", "dq_2", "d_1", "d_2"]);
    assert_eq!(<Pendulum as Model<6, 2, 4>>::DISTURBANCES.len(), 4);
    assert_eq!(<RigidArmNominal2 as Model<4, 2, 4>>::DISTURBANCES.len(), 2);
    assert_eq!(<RigidArmNominal2 as Model<4, 2, 4>>::NAME, "rigid-arm-nominal");
    let outputs: Vec<&str> = <ElasticArm2 as Outputs<8, 2, 14>>::OUTPUTS.iter().map(|s| s.name).collect();
    assert_eq!(
        outputs,
        [
            "q_1", "q_2", "dq_1", "dq_2", "ddq_1", "ddq_2", "dddq_1", "dddq_2", "q_m_1", "q_m_2", "dq_m_1", "dq_m_2",
            "tau_j_1", "tau_j_2"
        ]
    );
    let disturbed: Vec<usize> = <ElasticArm2 as Model<8, 2, 10>>::DISTURBANCES.iter().map(|d| d.state).collect();
    assert_eq!(disturbed, [4, 5, 6, 7]);
    assert_eq!(<ElasticArm2 as Model<8, 2, 10>>::MEASURED_STATES[8], None);
    let robot = pendulum();
    let arm = ElasticArm2::from_robot(&robot, &table_for(&robot, "stiffness = 4.0\nrotor_inertia = 0.01"), gravity())
        .unwrap();
    let columns = named_columns(&<ElasticArm2 as Model<8, 2, 10>>::MEASUREMENTS, arm.joint_names());
    assert_eq!(columns[0], "q_joint1");
    assert_eq!(columns[2], "q_m_joint1");
    assert_eq!(columns[9], "tau_sensor_joint2");
}

#[test]
fn the_sub_step_resolves_the_spring_frequency() {
    let (mass, length, inertia) = (0.7, 0.3, 2e-3);
    let robot = parse(&point_mass_urdf(mass, length, inertia), "point.urdf", &Options::default()).unwrap();
    let (k, b) = (4000.0, 0.01);
    let table = ElasticityTable::parse(&format!("[joint]\nstiffness = {k}\nrotor_inertia = {b}"), "t.toml").unwrap();
    let arm = ElasticArm1::from_robot(&robot, &table, gravity()).unwrap();
    let link = mass * length * length + inertia;
    let omega = (k * (1.0 / link + 1.0 / b)).sqrt();
    let expected = 2.0 * std::f64::consts::PI / (20.0 * omega);
    assert!((arm.max_step() - expected).abs() < 1e-12 * expected);
    assert_eq!(arm.substeps(1e-3), (1e-3 / expected).ceil() as usize);
    let robot = panda();
    let arm = ElasticArm7::from_robot(&robot, &table_for(&robot, "stiffness = 3000.0\nrotor_inertia = 0.1"), gravity())
        .unwrap();
    println!("elastic Panda (K = 3000 N m/rad, B = 0.1 kg m²): {} sub-steps per ms", arm.substeps(1e-3));
    let substeps = arm.substeps(1e-3);
    assert!(substeps >= 2);
    // The filters' discrete map takes them: F over 1 ms is `substeps` RK4 steps of 1 ms / n.
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let x: SVector<f64, 28> = random(&mut rng, 0.5);
    let u: SVector<f64, 7> = random(&mut rng, 5.0);
    let mut by_hand = x;
    for _ in 0..substeps {
        by_hand = rk4_step(|y| arm.dynamics(y, &u), &by_hand, 1e-3 / substeps as f64);
    }
    let mapped = discrete_step::<_, f64, 28, 7, 35>(&arm, &x, &u, 1e-3);
    assert!((mapped - by_hand).amax() <= 1e-12 * by_hand.amax(), "{}", (mapped - by_hand).amax());
    // and its exact Jacobian differentiates through them (dual arithmetic rounds differently in
    // the last bit; before num-dual's tanh overflowed, it was NaN here).
    let (image, _) = arm.transition_jacobian(&x, &u, 1e-3);
    assert!((image - mapped).amax() <= 1e-12 * mapped.amax());
}

fn table_error(text: &str, robot: &Robot) -> String {
    match ElasticityTable::parse(text, "arm.toml").and_then(|table| table.joints(robot)) {
        Ok(_) => panic!("accepted:\n{text}"),
        Err(error) => error.to_string(),
    }
}

#[test]
fn elasticity_table_errors_name_the_key_and_the_joint() {
    let robot = pendulum();
    let good = "[joint1]\nstiffness = 5.0\nrotor_inertia = 0.01\n[joint2]\nstiffness = 5.0\nrotor_inertia = 0.01\n";
    assert_eq!(ElasticityTable::parse(good, "arm.toml").unwrap().joints(&robot).unwrap().len(), 2);
    let unknown_key = good.replace("[joint2]\nstiffness", "[joint2]\nstifness");
    let message = table_error(&unknown_key, &robot);
    assert!(
        message.contains("arm.toml") && message.contains("[joint2]") && message.contains("'stifness'"),
        "{message}"
    );
    let unknown_joint = format!("{good}[joint3]\nstiffness = 1.0\nrotor_inertia = 1.0\n");
    let message = table_error(&unknown_joint, &robot);
    assert!(message.contains("'joint3'") && message.contains("joint1, joint2"), "{message}");
    let missing = "[joint1]\nstiffness = 5.0\nrotor_inertia = 0.01\n";
    let message = table_error(missing, &robot);
    assert!(message.contains("no table for joint 'joint2'"), "{message}");
    let negative = good.replace("[joint1]\nstiffness = 5.0", "[joint1]\nstiffness = -5.0");
    let message = table_error(&negative, &robot);
    assert!(message.contains("[joint1]: stiffness = -5: must be a finite number > 0"), "{message}");
    let no_rotor = good.replace("[joint1]\nstiffness = 5.0\nrotor_inertia = 0.01", "[joint1]\nstiffness = 5.0");
    assert!(table_error(&no_rotor, &robot).contains("[joint1]: no rotor inertia"));
    let both = good.replace("rotor_inertia = 0.01\n[joint2]", "rotor_inertia = 0.01\ngear_ratio = 10\n[joint2]");
    assert!(table_error(&both, &robot).contains("both given"));
    let text = good.replace("[joint2]\nstiffness = 5.0", "[joint2]\nstiffness = 'stiff'");
    assert!(table_error(&text, &robot).contains("stiffness must be a number, found string"));
    assert!(table_error("joint1 = 3", &robot).contains("must be a table"));
    assert!(table_error("[joint1", &robot).contains("malformed"));
}

#[test]
fn gear_ratio_and_motor_inertia_give_the_reflected_rotor_inertia() {
    let robot = pendulum();
    let text = "[joint1]\nstiffness = 5.0\ngear_ratio = 100\nmotor_inertia = 2e-6\n[joint2]\nstiffness = 6\nrotor_inertia = 0.03\n";
    let joints = ElasticityTable::parse(text, "arm.toml").unwrap().joints(&robot).unwrap();
    let expected = ElasticJoint {
        stiffness: 5.0,
        damping: 0.0,
        drive: Drive { rotor_inertia: 100.0 * 100.0 * 2e-6, ..Drive::default() },
    };
    assert!((joints[0].drive.rotor_inertia - 0.02).abs() < 1e-15);
    assert_eq!(joints[0].stiffness, expected.stiffness);
    assert_eq!(joints[1].drive.rotor_inertia, 0.03);
    // The UR5's transmissions state gear ratios only: its rotor inertia must come from the table.
    let ur5 = robot_ur5();
    let message =
        table_error(&ur5.joints.iter().map(|j| format!("[{}]\nstiffness = 1e4\n", j.name)).collect::<String>(), &ur5);
    assert!(message.contains("no rotor inertia"), "{message}");
}

fn robot_ur5() -> Robot {
    robot("ur5_robot.urdf", Some("tool0"), &[])
}

#[test]
fn any_chain_dispatches_on_the_joint_count_and_checks_lengths() {
    let robot = panda();
    let any = AnyChain::new(&robot, gravity()).unwrap();
    let chain: Chain<7> = robot.chain().unwrap();
    assert_eq!(any.joint_count(), 7);
    assert_eq!(any.joint_names()[6], "panda_joint7");
    let (q, dq, ddq) = ([0.1; 7], [0.2; 7], [0.3; 7]);
    let mut out = [0.0; 7];
    any.inverse_dynamics(&q, &dq, &ddq, &mut out).unwrap();
    let v = |a: [f64; 7]| SVector::<f64, 7>::from(a);
    assert_eq!(SVector::from(out), inverse_dynamics(&chain, &v(q), &v(dq), &v(ddq)));
    any.forward_dynamics(&q, &dq, &ddq, &mut out).unwrap();
    assert_eq!(SVector::from(out), forward_dynamics(&chain, &v(q), &v(dq), &v(ddq)));
    any.gravity_torque(&q, &mut out).unwrap();
    assert_eq!(SVector::from(out), gravity_torque(&chain, &v(q)));
    let mut matrix = [0.0; 49];
    any.mass_matrix(&q, &mut matrix).unwrap();
    let expected = mass_matrix(&chain, &v(q));
    assert!((0..49).all(|k| matrix[k] == expected[(k / 7, k % 7)]));
    let message = any.gravity_torque(&[0.0; 6], &mut out).unwrap_err().to_string();
    assert!(message.contains("q has 6 entries, the chain has 7 joints"), "{message}");
    let message = any.mass_matrix(&q, &mut out).unwrap_err().to_string();
    assert!(message.contains("room for 7 entries, 49 needed"), "{message}");
    let mut eight = robot.clone();
    eight.joints.push(eight.joints[6].clone());
    let message = AnyChain::new(&eight, gravity()).unwrap_err().to_string();
    assert!(message.contains("has 8 movable joints") && message.contains("1 to 7"), "{message}");
}
