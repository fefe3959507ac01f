//! Acceptance tests of the PAR2 plant.

use fastarm_core::error::ModelError;
use fastarm_core::error::ParameterError;
use fastarm_core::integrate::{ReferenceIntegrator, discrete_step};
use fastarm_core::models::par2::{HEAVIER_PLATFORM_FACTOR, Par2Parameters, Par2Plant};
use fastarm_core::parameters::{ParameterSet, with_overrides};
use fastarm_core::{Error, Model, Outputs};
use nalgebra::{SMatrix, SVector};
use proptest::prelude::*;

fn plant_with(overrides: &[(&str, f64)]) -> Par2Plant {
    Par2Plant::new(with_overrides(&Par2Parameters::default(), overrides.iter().copied()).unwrap()).unwrap()
}

fn state_at(plant: &Par2Plant, x: f64, z: f64, velocities: [f64; 2]) -> SVector<f64, 4> {
    let q = plant.geometry().inverse(&SVector::from([x, z])).unwrap();
    SVector::from([q[0], q[1], velocities[0], velocities[1]])
}

fn angles(state: &SVector<f64, 4>) -> SVector<f64, 2> {
    SVector::from([state[0], state[1]])
}

#[test]
fn default_plant_is_the_validated_default_parameters() {
    assert_eq!(Par2Plant::default(), Par2Plant::new(Par2Parameters::default()).unwrap());
    let c = Par2Plant::default().constants().to_owned();
    let p = Par2Parameters::default();
    // I = r² J_rotor + M1 L²/3 + L² M2/2 with L = 0.4, r = 21.
    let inertia = 441.0 * p.rotor_inertia + p.arm_mass * 0.16 / 3.0 + 0.16 * p.forearm_mass / 2.0;
    assert!((c.joint_inertia - inertia).abs() < 1e-15, "I = {}", c.joint_inertia);
    assert!((c.carried_mass - (p.platform_mass + p.forearm_mass)).abs() < 1e-18);
    assert!((c.arm_gravity - 0.5 * 9.81 * (p.arm_mass + p.forearm_mass) * 0.4).abs() < 1e-15);
    // The reference plant of docs/par2.md, by hand: I = 21² 7.22e-6 + 0.0481 0.16/3 + 0.16 0.012/2.
    let reference = Par2Plant::new(Par2Parameters::reference_values()).unwrap().constants().to_owned();
    assert!((reference.joint_inertia - (441.0 * 7.22e-6 + 0.0481 * 0.16 / 3.0 + 0.16 * 0.006)).abs() < 1e-15);
}

#[test]
fn every_parameter_says_where_its_default_comes_from() {
    for info in Par2Parameters::PARAMETERS {
        let d = info.description;
        assert!(d.contains("paper") || d.contains("ours") || d.contains("standard"), "{}: {d}", info.name);
        assert!(Par2Parameters::default().get(info.name).is_some(), "{}", info.name);
    }
}

#[test]
fn heavier_platform_variant() {
    let heavy = Par2Parameters::heavier_platform();
    heavy.validate().unwrap();
    assert_eq!(heavy.platform_mass, HEAVIER_PLATFORM_FACTOR * Par2Parameters::default().platform_mass);
    assert_eq!(heavy.arm_mass, Par2Parameters::default().arm_mass);
    let doubled = Par2Parameters::default().with_platform_mass_factor(2.0).unwrap();
    assert_eq!(doubled.platform_mass, 2.0 * Par2Parameters::default().platform_mass);
    assert!(matches!(
        Par2Parameters::default().with_platform_mass_factor(0.0),
        Err(Error::Parameter(ParameterError::Parameter(_)))
    ));
    assert!(
        matches!(with_overrides(&Par2Parameters::default(), [("M1", -1.0)]), Err(Error::Parameter(ParameterError::Parameter(m))) if m.contains("M1"))
    );
}

/// Relative energy error over 1 s of RK4 at 1e-5 s, and the largest kinetic energy reached.
fn energy_drift(plant: &Par2Plant, x0: SVector<f64, 4>, torque: SVector<f64, 2>) -> (f64, f64) {
    let integrator = ReferenceIntegrator::new(1e-5).unwrap();
    // A constant torque is conservative too: its potential is −τᵀq.
    let total = |x: &SVector<f64, 4>| plant.energy(x).unwrap() - torque.dot(&angles(x));
    let e0 = total(&x0);
    let (mut x, mut worst, mut kinetic) = (x0, 0.0f64, 0.0f64);
    for _ in 0..1000 {
        x = integrator.advance(plant, &x, &torque, 1e-3);
        worst = worst.max((total(&x) - e0).abs());
        kinetic = kinetic.max(0.5 * plant.constants().joint_inertia * (x[2] * x[2] + x[3] * x[3]));
    }
    (worst / e0.abs(), worst / kinetic)
}

#[test]
fn plant_conserves_energy_without_friction_gravity_and_input() {
    // Without gravity the energy is kinetic only, so this checks D(q) and the Coriolis term
    // Jᵀ m_p J̇ q̇ against each other. The platform carries a heavy mass to make the coupling
    // dominate the joint inertia.
    let plant = plant_with(&[("f_v", 0.0), ("f_d", 0.0), ("g", 0.0), ("M_p", 0.5)]);
    let x0 = state_at(&plant, 0.0, -0.95, [0.4, 0.2]);
    let (relative, against_kinetic) = energy_drift(&plant, x0, SVector::zeros());
    assert!(
        relative < 1e-9 && against_kinetic < 1e-9,
        "drift {relative:e} ({against_kinetic:e} of the kinetic energy)"
    );
}

#[test]
fn plant_conserves_energy_with_gravity_about_a_held_configuration() {
    // Free under gravity the platform falls to the edge of the workspace (full stretch, a
    // serial singularity) within a fraction of a second, so the robot is held by the constant
    // torque that balances gravity at the centre of the Table I path, and oscillates about it.
    let plant = plant_with(&[("f_v", 0.0), ("f_d", 0.0)]);
    let rest = state_at(&plant, 0.0, -0.95, [0.0, 0.0]);
    let holding = plant.inverse_dynamics(&angles(&rest), &SVector::zeros(), &SVector::zeros()).unwrap();
    let x0 = SVector::from([rest[0], rest[1], 1.5, -0.5]);
    let (relative, against_kinetic) = energy_drift(&plant, x0, holding);
    assert!(
        relative < 1e-9 && against_kinetic < 1e-9,
        "drift {relative:e} ({against_kinetic:e} of the kinetic energy)"
    );
}

#[test]
fn friction_dissipates_energy() {
    let plant = plant_with(&[("g", 0.0)]);
    let integrator = ReferenceIntegrator::new(1e-5).unwrap();
    let mut x = state_at(&plant, 0.0, -0.95, [0.4, 0.2]);
    let mut energy = plant.energy(&x).unwrap();
    let e0 = energy;
    for _ in 0..50 {
        x = integrator.advance(&plant, &x, &SVector::zeros(), 1e-3);
        let next = plant.energy(&x).unwrap();
        assert!(next < energy, "energy rose from {energy} to {next}");
        energy = next;
    }
    assert!(energy < 0.5 * e0, "friction dissipated only {} of {e0}", e0 - energy);
}

fn potential(plant: &Par2Plant, q: &SVector<f64, 2>) -> f64 {
    plant.energy(&SVector::from([q[0], q[1], 0.0, 0.0])).unwrap()
}

proptest! {
    #[test]
    fn gravity_torque_is_the_gradient_of_the_potential(x in -0.45f64..0.45, z in -1.1f64..-0.7) {
        // With the angle convention (z up, q from +x counter-clockwise) this fixes the signs of
        // (g/2)(M1+M2) L cos q and Jᵀ(0, m_p g)ᵀ.
        let plant = plant_with(&[("f_v", 0.0), ("f_d", 0.0), ("M_p", 0.3)]);
        let q = angles(&state_at(&plant, x, z, [0.0, 0.0]));
        let gravity = plant.inverse_dynamics(&q, &SVector::zeros(), &SVector::zeros()).unwrap();
        let h = 1e-6;
        for i in 0..2 {
            let mut step = SVector::<f64, 2>::zeros();
            step[i] = h;
            let gradient = (potential(&plant, &(q + step)) - potential(&plant, &(q - step))) / (2.0 * h);
            prop_assert!((gravity[i] - gradient).abs() < 1e-7, "G{} = {} vs dV/dq = {gradient}", i + 1, gravity[i]);
        }
    }

    #[test]
    fn inverse_dynamics_inverts_the_forward_dynamics(
        x in -0.45f64..0.45, z in -1.1f64..-0.7, dq in proptest::array::uniform2(-20.0f64..20.0),
        torque in proptest::array::uniform2(-5.0f64..5.0)
    ) {
        let plant = Par2Plant::default();
        let q = angles(&state_at(&plant, x, z, [0.0, 0.0]));
        let (dq, torque) = (SVector::from(dq), SVector::from(torque));
        let ddq = plant.try_acceleration(&q, &dq, &torque).unwrap();
        let back = plant.inverse_dynamics(&q, &dq, &ddq).unwrap();
        prop_assert!((back - torque).norm() < 1e-10 * (1.0 + torque.norm()), "{back:?} vs {torque:?}");
        let kinematics = plant.geometry().kinematics(&q, &dq).unwrap();
        let mass = plant.mass_matrix(&kinematics);
        prop_assert!((mass - mass.transpose()).norm() == 0.0);
        prop_assert!(mass.symmetric_eigenvalues().min() >= plant.constants().joint_inertia * (1.0 - 1e-12));
    }

    #[test]
    fn ad_jacobian_of_the_plant_matches_central_differences(
        x in -0.45f64..0.45, z in -1.1f64..-0.7, dq in proptest::array::uniform2(-5.0f64..5.0)
    ) {
        let plant = Par2Plant::default();
        let state = state_at(&plant, x, z, dq);
        let torque = SVector::from([0.3, -0.2]);
        let (_, jacobian) = plant.transition_jacobian(&state, &torque, 5e-4);
        let numerical = SMatrix::<f64, 4, 4>::from_fn(|row, column| {
            let mut step = SVector::<f64, 4>::zeros();
            step[column] = 1e-6;
            let ahead = discrete_step(&plant, &(state + step), &torque, 5e-4);
            let behind = discrete_step(&plant, &(state - step), &torque, 5e-4);
            (ahead[row] - behind[row]) / 2e-6
        });
        prop_assert!((jacobian - numerical).norm() < 1e-5 * jacobian.norm(), "{jacobian} vs {numerical}");
    }
}

#[test]
fn outputs_report_the_platform_through_the_direct_model() {
    let plant = Par2Plant::default();
    let state = state_at(&plant, 0.2, -0.9, [1.0, -2.0]);
    let torque = SVector::from([0.5, 0.1]);
    let y = plant.outputs(&state, &torque);
    let kinematics = plant.geometry().kinematics(&angles(&state), &SVector::from([1.0, -2.0])).unwrap();
    assert!((y[6] - 0.2).abs() < 1e-12 && (y[7] + 0.9).abs() < 1e-12, "{y}");
    assert_eq!([y[8], y[9]], [kinematics.velocity[0], kinematics.velocity[1]]);
    let f = plant.dynamics(&state, &torque);
    assert_eq!([y[4], y[5]], [f[2], f[3]]);
    assert_eq!(plant.measure(&state), angles(&state));
}

#[test]
fn a_singular_state_is_an_error_and_the_trait_dynamics_is_nan() {
    let plant = Par2Plant::default();
    let p = plant.geometry().shoulder(1) + SVector::from([-0.5, -0.95]).normalize() * (1.3 - 1e-7);
    let q = plant.geometry().inverse(&p).unwrap();
    let result = plant.try_acceleration(&q, &SVector::zeros(), &SVector::zeros());
    assert!(
        matches!(&result, Err(Error::Model(ModelError::Geometry(m))) if m.contains("serial singularity of arm 2")),
        "{result:?}"
    );
    let f = plant.dynamics(&SVector::from([q[0], q[1], 0.0, 0.0]), &SVector::zeros());
    assert!(f[2].is_nan() && f[3].is_nan() && f[0] == 0.0, "{f}");
}
