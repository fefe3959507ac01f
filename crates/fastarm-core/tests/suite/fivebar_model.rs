//! Acceptance tests of the five-bar model and the integrators.

use std::f64::consts::PI;

use fastarm_core::error::ParameterError;
use fastarm_core::integrate::{ReferenceIntegrator, discrete_jacobian, discrete_step, measurement_jacobian};
use fastarm_core::models::fivebar::{FiveBar, FiveBarConsistent, FiveBarPaper, FiveBarParameters};
use fastarm_core::parameters::{ParameterSet, from_toml, with_overrides};
use fastarm_core::{Error, Model, Outputs};
use nalgebra::{SMatrix, SVector};
use proptest::prelude::*;

const PAPER_X0: [f64; 8] = [PI / 2.0, PI, PI / 4.0, PI / 2.0, 0.0, 0.0, 0.0, 0.0];

fn paper_u() -> SVector<f64, 2> {
    SVector::from([2.0, 5.0])
}

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol
}

#[test]
fn derived_constants_match_the_spec() {
    let robot = FiveBar::default();
    let [d11, d22] = robot.link_inertias();
    let [c1, c2] = robot.gravity_coefficients();
    assert!(close(d11, 2.0506, 5e-5), "d11 = {d11}");
    assert!(close(d22, 4.0071, 5e-5), "d22 = {d22}");
    assert!(close(c1, 0.20763, 5e-6), "c1 = {c1}");
    assert!(close(c2, 0.02401, 5e-6), "c2 = {c2}");
}

fn frictionless() -> FiveBar {
    let p = with_overrides(&FiveBarParameters::default(), [("B1", 0.0), ("B2", 0.0)]).unwrap();
    FiveBar::new(p).unwrap()
}

#[test]
fn reference_integrator_conserves_energy_without_friction_and_input() {
    let robot = frictionless();
    let model = FiveBarConsistent(robot);
    let integrator = ReferenceIntegrator::new(1e-3).unwrap();
    let x0 = SVector::from([0.3, -1.2, 0.9, -0.4, 1.5, -2.0, 0.5, 3.0]);
    let e0 = robot.energy(&x0.into());
    let mut x = x0;
    let mut worst: f64 = 0.0;
    for _ in 0..1000 {
        x = integrator.advance(&model, &x, &SVector::zeros(), 0.01);
        worst = worst.max(((robot.energy(&x.into()) - e0) / e0).abs());
    }
    assert!(worst < 1e-9, "relative energy drift {worst:e} over 10 s");
}

#[test]
fn energy_does_not_stay_constant_with_friction() {
    // The conservation test is meaningful only if the energy check can see dissipation.
    let robot = FiveBar::default();
    let model = FiveBarConsistent(robot);
    let integrator = ReferenceIntegrator::new(1e-3).unwrap();
    let x0 = SVector::from([0.3, -1.2, 0.9, -0.4, 1.5, -2.0, 0.5, 3.0]);
    let x = integrator.advance(&model, &x0, &SVector::zeros(), 1.0);
    let drift = (robot.energy(&x.into()) - robot.energy(&x0.into())).abs() / robot.energy(&x0.into()).abs();
    assert!(drift > 1e-3, "friction dissipated only {drift:e}");
}

#[test]
fn rk4_converges_at_fourth_order() {
    let model = FiveBarConsistent::default();
    let x0 = SVector::from(PAPER_X0);
    let exact = ReferenceIntegrator::new(1e-5).unwrap().advance(&model, &x0, &paper_u(), 0.5);
    let error = |h: f64| {
        let steps = (0.5 / h).round() as usize;
        let x = (0..steps).fold(x0, |x, _| discrete_step(&model, &x, &paper_u(), h));
        (x - exact).norm()
    };
    let ratio = error(0.02) / error(0.01);
    assert!((14.0..18.0).contains(&ratio), "error ratio {ratio} when the step halves");
}

/// Runs the paper model beside the consistent truth for 1 s at 1 ms.
fn paper_minus_truth(x9_to_12: [f64; 4]) -> Vec<[f64; 4]> {
    let robot = FiveBar::default();
    let paper = FiveBarPaper(robot);
    let mut x = SVector::<f64, 12>::zeros();
    x.fixed_rows_mut::<8>(0).copy_from(&SVector::from(PAPER_X0));
    x.fixed_rows_mut::<4>(8).copy_from(&SVector::from(x9_to_12));
    let mut gaps = Vec::new();
    for _ in 0..1000 {
        x = discrete_step(&paper, &x, &paper_u(), 1e-3);
        let physical: [f64; 8] = x.fixed_rows::<8>(0).into_owned().into();
        let d = robot.link_derivatives(&physical, &paper_u());
        gaps.push([x[8] - d[0], x[9] - d[1], x[10] - d[2], x[11] - d[3]]);
    }
    gaps
}

#[test]
fn paper_model_initialised_consistently_tracks_acceleration_and_jerk() {
    let d = FiveBar::default().link_derivatives(&PAPER_X0, &paper_u());
    for gap in paper_minus_truth([d[0], d[1], d[2], d[3]]) {
        assert!(gap.iter().all(|g| g.abs() <= 1e-6), "gap {gap:?}");
    }
}

#[test]
fn paper_model_with_paper_x0_carries_a_constant_offset() {
    // x9..x12 start at 0 while the true acceleration at x0 is a(x0): the gap stays -a(x0)
    // (for the jerk the gap is -j(x0) = 0 since x0 is at rest).
    let d = FiveBar::default().link_derivatives(&PAPER_X0, &paper_u());
    assert!(d[0].abs() > 10.0, "a(x0) = {} should be large", d[0]);
    for gap in paper_minus_truth([0.0; 4]) {
        for (g, expected) in gap.iter().zip([-d[0], -d[1], -d[2], -d[3]]) {
            assert!((g - expected).abs() <= 1e-6 * (1.0 + expected.abs()), "gap {g} expected {expected}");
        }
    }
}

#[test]
fn second_joint_uses_its_own_stiffness() {
    // Erratum 2: x6' uses K2. Changing K1 must not change joint 2's acceleration.
    let x = SVector::from([0.1, 0.2, 0.3, 0.5, 0.0, 0.0, 0.0, 0.0]);
    let base = FiveBarConsistent::default().dynamics(&x, &paper_u());
    let p = with_overrides(&FiveBarParameters::default(), [("K1", 150.0)]).unwrap();
    let changed = FiveBarConsistent(FiveBar::new(p).unwrap()).dynamics(&x, &paper_u());
    assert_eq!(base[5], changed[5]);
    assert_ne!(base[4], changed[4]);
    let expected = (-9.8 * 0.0240075 * 0.2f64.cos() - 200.0 * (0.2 - 0.5)) / 4.0071;
    assert!(close(base[5], expected, 1e-3), "{} vs {expected}", base[5]);
}

fn central_jacobian<const N: usize>(
    f: impl Fn(&SVector<f64, N>) -> SVector<f64, N>,
    x: &SVector<f64, N>,
) -> SMatrix<f64, N, N> {
    let mut j = SMatrix::<f64, N, N>::zeros();
    for c in 0..N {
        let h = 1e-6 * (1.0 + x[c].abs());
        let mut e = SVector::<f64, N>::zeros();
        e[c] = h;
        j.set_column(c, &((f(&(x + e)) - f(&(x - e))) / (2.0 * h)));
    }
    j
}

proptest! {
    #[test]
    fn paper_dynamics_read_only_the_driving_states(
        x in proptest::array::uniform12(-3.0f64..3.0), rest in proptest::array::uniform4(-100.0f64..100.0)
    ) {
        let model = FiveBarPaper::default();
        let x = SVector::from(x);
        let mut moved = x;
        moved.fixed_rows_mut::<4>(<FiveBarPaper as Model<12, 2, 4>>::DRIVING_STATES).copy_from_slice(&rest);
        prop_assert_eq!(model.dynamics(&x, &paper_u()), model.dynamics(&moved, &paper_u()));
    }

    #[test]
    fn ad_jacobian_of_the_rk4_map_matches_central_differences(
        x in proptest::array::uniform12(-3.0f64..3.0), dt in 0.001f64..0.03
    ) {
        let model = FiveBarPaper::default();
        let x = SVector::from(x);
        let (value, jac) = model.transition_jacobian(&x, &paper_u(), dt);
        prop_assert!((value - discrete_step(&model, &x, &paper_u(), dt)).norm() == 0.0);
        // The model's analytic Jacobian is the automatic one to rounding; automatic
        // differentiation over the 8 driving states or over all 12 gives the same numbers.
        let (automatic_value, automatic) = discrete_jacobian::<_, 12, 12, 2, 4>(&model, &x, &paper_u(), dt);
        prop_assert_eq!(value, automatic_value);
        prop_assert!((jac - automatic).abs().max() <= 1e-12 * automatic.abs().max());
        prop_assert_eq!(
            discrete_jacobian::<_, 8, 12, 2, 4>(&model, &x, &paper_u(), dt),
            (automatic_value, automatic)
        );
        let numeric = central_jacobian(|x| discrete_step(&model, x, &paper_u(), dt), &x);
        let err = (jac - numeric).abs().max();
        prop_assert!(err < 1e-6 * (1.0 + jac.abs().max()), "max error {err:e}");
    }
}

#[test]
fn measurement_jacobian_selects_links() {
    let (z, h) = measurement_jacobian(&FiveBarConsistent::default(), &SVector::from(PAPER_X0));
    assert_eq!(z, SVector::from([PI / 2.0, PI, 0.0, 0.0]));
    let mut expected = SMatrix::<f64, 4, 8>::zeros();
    for (row, col) in [(0, 0), (1, 1), (2, 4), (3, 5)] {
        expected[(row, col)] = 1.0;
    }
    assert_eq!(h, expected);
}

#[test]
fn consistent_outputs_are_the_paper_right_hand_sides() {
    let x8 = SVector::from([0.4, 2.0, 0.1, 1.7, 0.3, -0.2, 1.1, 0.8]);
    let robot = FiveBar::default();
    let y = FiveBarConsistent(robot).outputs(&x8, &paper_u());
    let mut x12 = SVector::<f64, 12>::zeros();
    x12.fixed_rows_mut::<8>(0).copy_from(&x8);
    let f = FiveBarPaper(robot).dynamics(&x12, &paper_u());
    assert_eq!([y[8], y[9], y[10], y[11]], [f[4], f[5], f[8], f[9]]);
}

#[test]
fn parameters_by_name_and_from_toml() {
    let p = from_toml(&FiveBarParameters::default(), "K1 = 120\ng = 9.81\n").unwrap();
    assert_eq!((p.stiffness[0], p.gravity), (120.0, 9.81));
    assert_eq!(p.get("K2"), Some(200.0));
    for name in FiveBarParameters::PARAMETERS.iter().map(|p| p.name) {
        assert!(FiveBarParameters::default().get(name).is_some(), "{name} has no slot");
    }
}

fn parameter_error(text: &str) -> String {
    match from_toml(&FiveBarParameters::default(), text) {
        Err(Error::Parameter(ParameterError::Parameter(message))) => message,
        other => panic!("expected a parameter error for {text:?}, got {other:?}"),
    }
}

#[test]
fn bad_parameters_are_errors_that_name_them() {
    assert!(parameter_error("K3 = 1").contains("'K3'"));
    assert!(parameter_error("K1 = \"stiff\"").contains("'K1' must be a number"));
    assert!(parameter_error("K1 = ").contains("malformed"));
    assert!(parameter_error("J1 = -1").contains("'J1' = -1"));
    assert!(parameter_error("m1 = nan").contains("'m1'"));
    assert!(parameter_error("lc4 = 0.2").contains("parallelogram"));
}

/// d11, d22, c1, c2 may stand in for the link data they are derived from: the robot then uses
/// them; a file that also gives the link data they stand for is refused, naming both, while
/// the link data at their defaults do not count as given.
#[test]
fn link_constants_stand_in_for_the_link_data_and_conflicts_are_refused() {
    let base = FiveBarParameters::default();
    let given = with_overrides(&base, [("d11", 2.5), ("c2", -0.01), ("K1", 120.0)]).unwrap();
    let robot = FiveBar::new(given).unwrap();
    assert_eq!(robot.link_inertias()[0], 2.5);
    assert_eq!(robot.gravity_coefficients()[1], -0.01);
    let paper = FiveBar::default();
    assert_eq!(robot.link_inertias()[1], paper.link_inertias()[1], "d22 still derived");
    assert_eq!(robot.gravity_coefficients()[0], paper.gravity_coefficients()[0], "c1 still derived");
    let error = from_toml(&base, "d11 = 2.5\nI3 = 1.2\n").unwrap_err().to_string();
    assert!(error.contains("'d11' stands in") && error.contains("I3 is also given"), "{error}");
    let error = with_overrides(&base, [("c1", 0.2), ("m1", 0.3), ("lc1", 0.2)]).unwrap_err().to_string();
    assert!(error.contains("m1, lc1 are also given"), "{error}");
    // m3 stands in d22's data too: giving m3 with c1 only is a conflict for c1.
    assert!(with_overrides(&base, [("c1", 0.2), ("m3", 0.4)]).is_err());
    assert!(with_overrides(&base, [("d11", 2.5), ("m1", 0.288)]).is_ok(), "a default value is not given");
    assert!(with_overrides(&base, [("d11", -1.0)]).unwrap_err().to_string().contains("> 0"));
    assert_eq!(FiveBarParameters::default(), FiveBarParameters::default(), "equal, though NaN marks not given");
}
