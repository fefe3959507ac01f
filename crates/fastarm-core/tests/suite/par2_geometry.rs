//! Acceptance tests of the PAR2 geometry.

use fastarm_core::Error;
use fastarm_core::error::ModelError;
use fastarm_core::error::ParameterError;
use fastarm_core::models::par2::{Par2Geometry, Par2Parameters, condition_number};
use fastarm_core::parameters::{ParameterSet, from_toml, with_overrides};
use nalgebra::{SMatrix, SVector};
use num_dual::{DualSVec64, jacobian};
use proptest::prelude::*;

fn geometry() -> Par2Geometry {
    Par2Geometry::default()
}

fn point(x: f64, z: f64) -> SVector<f64, 2> {
    SVector::from([x, z])
}

/// The working-mode points of a grid over the region below the base.
fn workspace_grid() -> Vec<SVector<f64, 2>> {
    let g = geometry();
    let mut points = Vec::new();
    for i in 0..=60 {
        for k in 0..=40 {
            let p = point(-0.9 + 1.8 * i as f64 / 60.0, -1.35 + 1.0 * k as f64 / 40.0);
            if let Ok(q) = g.inverse(&p) {
                if g.kinematics(&q, &SVector::zeros()).is_ok() {
                    points.push(p);
                }
            }
        }
    }
    points
}

#[test]
fn default_parameters_are_valid_and_match_the_default_geometry() {
    let parameters = Par2Parameters::default();
    parameters.validate().unwrap();
    assert_eq!(parameters.geometry().unwrap(), Par2Geometry::default());
    let parsed = from_toml(&parameters, "L = 0.45\nsingularity_margin = 0.05").unwrap();
    assert_eq!(parsed.arm_length, 0.45);
    assert_eq!(parsed.geometry().unwrap().singularity_margin(), 0.05);
}

#[test]
fn invalid_geometry_parameters_are_refused() {
    let base = Par2Parameters::default();
    for (name, value) in
        [("L", 0.0), ("l", -0.9), ("d", 0.0), ("singularity_margin", 1.0), ("singularity_margin", -0.1)]
    {
        let error = with_overrides(&base, [(name, value)]).unwrap_err();
        assert!(
            matches!(&error, Error::Parameter(ParameterError::Parameter(m)) if m.contains(name)),
            "{name} = {value}: {error}"
        );
    }
}

#[test]
fn direct_of_inverse_is_the_identity_on_a_workspace_grid() {
    let g = geometry();
    let points = workspace_grid();
    assert!(points.len() > 1500, "only {} grid points in the working mode", points.len());
    for p in points {
        let back = g.direct(&g.inverse(&p).unwrap()).unwrap();
        assert!((back - p).norm() <= 1e-12, "DGM(IGM({p:?})) = {back:?}");
    }
}

#[test]
fn inverse_matches_the_spec_picture_at_the_table_one_end_points() {
    // Elbows outward: B1 left of the shoulders, B2 right; the arms point below horizontal.
    let g = geometry();
    for x in [-0.35, 0.35] {
        let q = g.inverse(&point(x, -0.95)).unwrap();
        let (b1, b2) = (g.elbow(0, q[0]), g.elbow(1, q[1]));
        assert!(b1[0] < -0.15 && b2[0] > 0.15, "elbows {b1:?} {b2:?}");
        assert!(b1[1] < 0.0 && b2[1] < 0.0, "elbows {b1:?} {b2:?}");
        for b in [b1, b2] {
            assert!(((point(x, -0.95) - b).norm() - 0.9).abs() < 1e-12);
        }
    }
}

fn central_dgm_jacobian(g: &Par2Geometry, q: &SVector<f64, 2>) -> SMatrix<f64, 2, 2> {
    let h = 1e-6;
    SMatrix::from_fn(|row, column| {
        let mut step = SVector::<f64, 2>::zeros();
        step[column] = h;
        (g.direct(&(q + step)).unwrap()[row] - g.direct(&(q - step)).unwrap()[row]) / (2.0 * h)
    })
}

#[test]
fn jacobian_matches_central_differences_and_automatic_differentiation() {
    let g = geometry();
    for p in workspace_grid().into_iter().step_by(7) {
        let q = g.inverse(&p).unwrap();
        let kinematics = g.kinematics(&q, &SVector::zeros()).unwrap();
        let numerical = central_dgm_jacobian(&g, &q);
        let error = (kinematics.jacobian - numerical).norm() / kinematics.jacobian.norm();
        assert!(error < 1e-8, "J at P = {p:?}: relative error {error:e}");
        let (_, automatic) = jacobian(
            |q: SVector<DualSVec64<2>, 2>| g.direct(&q).unwrap_or_else(|_| SVector::from([q[0] * f64::NAN, q[1]])),
            &q,
        );
        assert!((kinematics.jacobian - automatic).norm() < 1e-12 * kinematics.jacobian.norm(), "AD J at P = {p:?}");
    }
}

/// J̇ q̇ = (d/dt) J(q(t)) q̇ along q(t) = q0 + q̇ t.
fn differenced_bias(g: &Par2Geometry, q: &SVector<f64, 2>, dq: &SVector<f64, 2>) -> SVector<f64, 2> {
    let h = 1e-6;
    let jacobian_at = |t: f64| g.kinematics(&(q + dq * t), &SVector::zeros()).unwrap().jacobian;
    (jacobian_at(h) - jacobian_at(-h)) / (2.0 * h) * dq
}

proptest! {
    #[test]
    fn bias_acceleration_matches_differences_of_the_jacobian(
        x in -0.45f64..0.45, z in -1.1f64..-0.7, dq1 in -20.0f64..20.0, dq2 in -20.0f64..20.0
    ) {
        let g = geometry();
        let q = g.inverse(&point(x, z)).unwrap();
        let dq = SVector::from([dq1, dq2]);
        let kinematics = g.kinematics(&q, &dq).unwrap();
        let expected = differenced_bias(&g, &q, &dq);
        let scale = 1.0 + expected.norm();
        prop_assert!((kinematics.bias_acceleration - expected).norm() < 1e-6 * scale,
            "J̇q̇ = {:?}, differences {:?}", kinematics.bias_acceleration, expected);
        prop_assert!((kinematics.velocity - kinematics.jacobian * dq).norm() < 1e-12 * scale);
    }

    #[test]
    fn platform_acceleration_is_j_ddq_plus_bias_along_a_motion(
        x in -0.45f64..0.45, z in -1.1f64..-0.7, dq in proptest::array::uniform2(-10.0f64..10.0),
        ddq in proptest::array::uniform2(-500.0f64..500.0)
    ) {
        let g = geometry();
        let q0 = g.inverse(&point(x, z)).unwrap();
        let (dq, ddq) = (SVector::from(dq), SVector::from(ddq));
        let at = |t: f64| g.direct(&(q0 + dq * t + ddq * (0.5 * t * t))).unwrap();
        let h = 1e-4;
        let second_difference = (at(h) - at(0.0) * 2.0 + at(-h)) / (h * h);
        let kinematics = g.kinematics(&q0, &dq).unwrap();
        let exact = kinematics.jacobian * ddq + kinematics.bias_acceleration;
        prop_assert!((exact - second_difference).norm() < 1e-4 * (1.0 + exact.norm()),
            "exact {exact:?} vs differences {second_difference:?}");
    }

    #[test]
    fn articular_motion_inverts_the_kinematics(
        x in -0.45f64..0.45, z in -1.1f64..-0.7, v in proptest::array::uniform2(-8.0f64..8.0),
        a in proptest::array::uniform2(-200.0f64..200.0)
    ) {
        let g = geometry();
        let (p, v, a) = (point(x, z), SVector::from(v), SVector::from(a));
        let motion = g.articular_motion(&p, &v, &a).unwrap();
        let kinematics = g.kinematics(&motion.position, &motion.velocity).unwrap();
        prop_assert!((kinematics.position - p).norm() < 1e-12);
        prop_assert!((kinematics.velocity - v).norm() < 1e-11 * (1.0 + v.norm()));
        let acceleration = kinematics.jacobian * motion.acceleration + kinematics.bias_acceleration;
        prop_assert!((acceleration - a).norm() < 1e-10 * (1.0 + a.norm()));
    }
}

#[test]
fn condition_number_of_known_matrices() {
    assert!((condition_number(&SMatrix::<f64, 2, 2>::new(3.0, 0.0, 0.0, -1.5)) - 2.0).abs() < 1e-15);
    let rotation = SMatrix::<f64, 2, 2>::new(0.6, -0.8, 0.8, 0.6);
    assert!((condition_number(&rotation) - 1.0).abs() < 1e-12);
    assert_eq!(condition_number(&SMatrix::<f64, 2, 2>::new(1.0, 2.0, 2.0, 4.0)), f64::INFINITY);
}

#[test]
fn unreachable_points_are_geometry_errors_naming_point_and_arm() {
    let g = geometry();
    // |P − A2| = 1.45 m > L + l = 1.3 m; and a point 0.2 m from A1, inside |l − L| = 0.5 m.
    for (p, arm) in [(point(-0.9, -1.0), "arm 2"), (point(-0.15, -0.2), "arm 1")] {
        match g.inverse(&p) {
            Err(Error::Model(ModelError::Geometry(message))) => {
                assert!(message.contains("out of reach") && message.contains(arm), "{message}");
                assert!(message.contains(&format!("{:.6}", p[0])), "{message}");
            }
            other => panic!("IGM({p:?}) gave {other:?}"),
        }
    }
    assert!(matches!(g.inverse(&point(f64::NAN, -1.0)), Err(Error::Model(ModelError::Input(_)))));
    // Elbows 2 m apart cannot be joined by rods of 0.9 m.
    let apart = Par2Geometry::new(0.6, 0.4, 0.9, 0.1).unwrap();
    assert!(
        matches!(apart.direct(&SVector::from([std::f64::consts::PI, 0.0])), Err(Error::Model(ModelError::Geometry(m))) if m.contains("cannot be assembled"))
    );
}

#[test]
fn a_serial_singularity_is_refused_with_its_arm() {
    let g = geometry();
    // Arm 2 and its rod aligned: P on the outer reach circle of arm 2.
    let direction = point(-0.5, -0.95).normalize();
    let p = g.shoulder(1) + direction * (1.3 - 1e-6);
    let q = g.inverse(&p).unwrap();
    let measures = g.singularity_measures(&q).unwrap();
    assert!(measures.serial[1].abs() < 0.01, "{measures:?}");
    match g.kinematics(&q, &SVector::zeros()) {
        Err(Error::Model(ModelError::Geometry(m))) => assert!(m.contains("serial singularity of arm 2"), "{m}"),
        other => panic!("{other:?}"),
    }
    assert!(matches!(
        g.articular_motion(&p, &SVector::zeros(), &SVector::zeros()),
        Err(Error::Model(ModelError::Geometry(_)))
    ));
}

#[test]
fn a_parallel_singularity_is_refused() {
    // With d + L > l the elbows can be 2 l apart: rods horizontal and aligned, P between them.
    let g = Par2Geometry::new(0.6, 0.4, 0.9, 0.1).unwrap();
    // cos q1 = −0.7499: the elbows are 1.79992 m apart, the rods 1.1° from aligned.
    let angle = -(-0.7499f64).acos();
    let q = SVector::from([angle, -std::f64::consts::PI - angle]);
    let p = g.direct(&q).unwrap();
    assert!(p[0].abs() < 1e-12 && p[1] < angle.sin() * 0.4, "P = {p:?}");
    let measures = g.singularity_measures(&q).unwrap();
    assert!(measures.parallel > 0.0 && measures.parallel < 0.05, "{measures:?}");
    assert!(measures.serial.iter().all(|s| *s > 0.5), "{measures:?}");
    match g.kinematics(&q, &SVector::zeros()) {
        Err(Error::Model(ModelError::Geometry(m))) => assert!(m.contains("parallel singularity"), "{m}"),
        other => panic!("{other:?}"),
    }
}

#[test]
fn an_inward_elbow_is_outside_the_working_mode() {
    let g = geometry();
    let outward = g.inverse(&point(0.0, -1.0)).unwrap();
    // Mirror arm 1 about the line A1P: the same P reached with elbow 1 inward.
    let direction = (point(0.0, -1.0) - g.shoulder(0)).normalize();
    let base = direction[1].atan2(direction[0]);
    let inward = SVector::from([2.0 * base - outward[0], outward[1]]);
    match g.kinematics(&inward, &SVector::zeros()) {
        Err(Error::Model(ModelError::Geometry(m))) => assert!(m.contains("elbow 1 inward"), "{m}"),
        other => panic!("{other:?}"),
    }
}
