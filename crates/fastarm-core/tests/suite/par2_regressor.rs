//! Acceptance tests of the PAR2 simplified model and its regressor.

use fastarm_core::error::ParameterError;
use fastarm_core::models::par2::{Par2Parameters, Par2Plant, Par2Simplified, parameter_vector, regressor};
use fastarm_core::parameters::with_overrides;
use fastarm_core::{Error, Model};
use nalgebra::SVector;
use proptest::prelude::*;

fn pair() -> impl Strategy<Value = SVector<f64, 2>> {
    proptest::array::uniform2(-50.0f64..50.0).prop_map(SVector::from)
}

/// Joint angles of a random platform point in the working mode.
fn configuration() -> impl Strategy<Value = SVector<f64, 2>> {
    (-0.45f64..0.45, -1.1f64..-0.7).prop_map(|(x, z)| {
        Par2Plant::default().geometry().inverse(&SVector::from([x, z])).unwrap_or_else(|_| SVector::zeros())
    })
}

#[test]
fn parameter_vector_matches_the_plant_exactly() {
    let parameters = Par2Parameters::default();
    let a = parameter_vector(&parameters);
    let plant = Par2Plant::default();
    assert_eq!(a[0], plant.constants().joint_inertia);
    assert_eq!(a[1], plant.constants().joint_inertia);
    assert_eq!(a[2], 0.05);
    assert_eq!(a[3] * parameters.arm_length, plant.constants().arm_gravity);
    // (18): a1 = I_m + I_a + L² m2/2 with I_m = r² J_rotor, I_a = M1 L²/3.
    let p = &parameters;
    let printed =
        21.0f64.powi(2) * p.rotor_inertia + p.arm_mass * 0.4f64.powi(2) / 3.0 + 0.4f64.powi(2) * p.forearm_mass / 2.0;
    assert!((a[0] - printed).abs() < 1e-16);
}

proptest! {
    #[test]
    fn regressor_times_parameters_is_the_simplified_inverse_dynamics(
        q in configuration(), dq in pair(), dq_r in pair(), ddq_r in pair()
    ) {
        let model = Par2Simplified::default();
        let y = regressor(0.4, &q, &dq, &dq_r, &ddq_r);
        let torque = y * model.parameter_vector();
        let expected = model.inverse_dynamics(&q, &dq_r, &ddq_r);
        prop_assert!((torque - expected).norm() <= 1e-14 * (1.0 + expected.norm()), "{torque:?} vs {expected:?}");
        prop_assert_eq!(model.regressor(&q, &dq, &dq_r, &ddq_r), y);
    }

    #[test]
    fn regressor_reproduces_the_plant_without_platform_and_dry_friction(
        q in configuration(), dq in pair(), ddq in pair()
    ) {
        // [docs/par2.md, erratum 3]: the gravity column is +L cos q.
        let parameters = with_overrides(&Par2Parameters::default(), [("f_d", 0.0)]).unwrap();
        let plant = Par2Plant::new(parameters).unwrap().without_platform();
        let y = regressor(parameters.arm_length, &q, &dq, &dq, &ddq);
        let torque = y * parameter_vector(&parameters);
        let expected = plant.inverse_dynamics(&q, &dq, &ddq).unwrap();
        prop_assert!((torque - expected).norm() <= 1e-13 * (1.0 + expected.norm()), "{torque:?} vs {expected:?}");
    }

    #[test]
    fn regressor_reproduces_a_plant_whose_forearms_and_platform_are_massless(
        q in configuration(), dq in pair(), ddq in pair()
    ) {
        let parameters = with_overrides(&Par2Parameters::default(), [("f_d", 0.0), ("M_p", 0.0), ("M2", 0.0)]).unwrap();
        let plant = Par2Plant::new(parameters).unwrap();
        let torque = regressor(parameters.arm_length, &q, &dq, &dq, &ddq) * parameter_vector(&parameters);
        let expected = plant.inverse_dynamics(&q, &dq, &ddq).unwrap();
        prop_assert!((torque - expected).norm() <= 1e-13 * (1.0 + expected.norm()));
    }

    #[test]
    fn the_paper_printed_gravity_sign_would_not_reproduce_the_plant(q in configuration()) {
        let parameters = with_overrides(&Par2Parameters::default(), [("f_d", 0.0)]).unwrap();
        let plant = Par2Plant::new(parameters).unwrap().without_platform();
        let gravity = plant.inverse_dynamics(&q, &SVector::zeros(), &SVector::zeros()).unwrap();
        let a = parameter_vector(&parameters);
        let printed = q.map(|angle| -parameters.arm_length * angle.cos() * a[3]);
        // Along the workspace cos q is far from 0 for at least one arm.
        prop_assert!((gravity - printed).norm() > 0.1 * gravity.norm());
    }

    #[test]
    fn simplified_forward_dynamics_inverts_its_inverse_dynamics(q in configuration(), dq in pair(), ddq in pair()) {
        let model = Par2Simplified::default();
        let torque = model.inverse_dynamics(&q, &dq, &ddq);
        let back = model.acceleration(&q, &dq, &torque);
        prop_assert!((back - ddq).norm() < 1e-10 * (1.0 + ddq.norm()));
        let f = model.dynamics(&SVector::from([q[0], q[1], dq[0], dq[1]]), &torque);
        prop_assert_eq!(SVector::from([f[2], f[3]]), back);
    }
}

#[test]
fn simplified_model_from_a_parameter_vector_is_validated() {
    let good = SVector::from([0.0067, 0.0067, 0.05, 0.29]);
    assert!(Par2Simplified::from_parameter_vector(&good, 0.4).is_ok());
    let bad_inertia = SVector::from([0.0067, -1.0, 0.05, 0.29]);
    assert!(
        matches!(Par2Simplified::from_parameter_vector(&bad_inertia, 0.4), Err(Error::Parameter(ParameterError::Parameter(m))) if m.contains("a2"))
    );
    let nan = SVector::from([0.0067, 0.0067, f64::NAN, 0.29]);
    assert!(
        matches!(Par2Simplified::from_parameter_vector(&nan, 0.4), Err(Error::Parameter(ParameterError::Parameter(m))) if m.contains("a3"))
    );
    assert!(Par2Simplified::from_parameter_vector(&good, 0.0).is_err());
    assert_eq!(Par2Simplified::new(&Par2Parameters::default()).unwrap(), Par2Simplified::default());
}
