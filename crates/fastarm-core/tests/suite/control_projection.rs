//! The discrete-time projection of the dual-mode adaptation `[C (9), (10)]`,
//! `[docs/par2.md, erratum 4]`: ‖θ̂‖ ≤ M_θ at every sample, in randomized seeded closed
//! loops (noise, references, gains), and at the controller level where a plain Euler step of
//! (9)-(10) would leave the ball. Also known answers and validation of the controllers.

use fastarm_core::Error;
use fastarm_core::control::registry::ControllerSettings;
use fastarm_core::control::{
    ControlInput, DualModeConfig, DualModeController, JointReference, LinearlyParameterized, ParameterProjection,
    ProportionalDerivativeConfig, ProportionalDerivativeController, dual_mode::smooth_saturation,
};
use fastarm_core::error::ControlError;
use fastarm_core::models::par2::{Par2Plant, Par2Simplified};
use fastarm_core::sim::par2_closed_loop::{ClosedLoopSettings, PositionNoise, VelocitySource, run_closed_loop};
use fastarm_core::trajectory::{CycleSettings, PickAndPlaceCycle};
use nalgebra::{SMatrix, SVector};
use proptest::prelude::*;

fn input(q_d: [f64; 2], dq_d: [f64; 2], ddq_d: [f64; 2], q: [f64; 2], dq: [f64; 2]) -> ControlInput<2> {
    ControlInput {
        reference: JointReference {
            position: SVector::from(q_d),
            velocity: SVector::from(dq_d),
            acceleration: SVector::from(ddq_d),
        },
        position: SVector::from(q),
        velocity: SVector::from(dq),
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]

    /// Random noise level and seed, random references (end points, speed, acceleration), random
    /// gains, both observers: every recorded θ̂ lies in the ball.
    #[test]
    fn parameter_estimate_stays_in_the_ball_at_every_sample(
        noise in 1e-6f64..2e-3,
        seed in 0u64..1_000_000,
        start_x in -0.4f64..-0.2,
        end_x in 0.2f64..0.4,
        height in -1.0f64..-0.9,
        max_velocity in 4.0f64..8.0,
        max_acceleration in 100.0f64..196.2,
        log_gain in -3.0f64..0.5,
        bound in 0.005f64..0.3,
        reference_gain in 5.0f64..50.0,
        linear in proptest::bool::ANY,
    ) {
        let plant = Par2Plant::default();
        let nominal = Par2Simplified::new(plant.parameters()).unwrap();
        let cycle_settings = CycleSettings {
            start: [start_x, height],
            end: [end_x, height],
            max_velocity,
            max_acceleration,
            // Room for the slowest move drawn: 0.8 m / 4 m/s + 4 m/s / 100 m/s² = 0.24 s.
            period: 0.8,
            cycles: 1,
            ..CycleSettings::default()
        };
        let cycle = PickAndPlaceCycle::new(cycle_settings, plant.geometry()).unwrap();
        let config = DualModeConfig {
            reference_gain,
            adaptation_gain: 10f64.powf(log_gain),
            projection: ParameterProjection::Ball { radius: bound },
            ..DualModeConfig::table2()
        };
        let settings = ClosedLoopSettings {
            position_noise: Some(PositionNoise { standard_deviation: noise, seed }),
            velocity_source: if linear { VelocitySource::LinearObserver } else { VelocitySource::ModelBasedObserver },
            pre_roll: 0.05,
            ..ClosedLoopSettings::default()
        };
        let run = run_closed_loop(&plant, &nominal, &cycle, &ControllerSettings::DualMode(config), &settings).unwrap();
        prop_assert_eq!(run.parameter_deviation.len(), run.len());
        for (k, theta) in run.parameter_deviation.iter().enumerate() {
            let norm = SVector::from(*theta).norm();
            prop_assert!(norm <= bound * (1.0 + 1e-12), "‖θ̂‖ = {} > M_θ = {} at t = {}", norm, bound, run.time[k]);
        }
    }

    /// At the controller level, with random inputs that push θ̂ outward: the update is on or
    /// inside the ball after every step, even where the Euler step of (9)-(10) leaves it.
    #[test]
    fn every_update_is_inside_the_ball(
        errors in proptest::collection::vec(proptest::array::uniform4(-1.0f64..1.0), 50),
        log_gain in -2.0f64..1.0,
    ) {
        let model = Par2Simplified::default();
        let radius = 0.02;
        let config = DualModeConfig { adaptation_gain: 10f64.powf(log_gain), projection: ParameterProjection::Ball { radius }, ..DualModeConfig::table2() };
        let mut controller = DualModeController::<2, 4>::new(config).unwrap();
        for e in &errors {
            let sample = input([0.5, 2.5], [3.0, -3.0], [400.0 * e[2], -400.0 * e[3]], [0.5 - 0.05 * e[0], 2.5 - 0.05 * e[1]], [3.0, -3.0]);
            let output = controller.step(&model, &sample, 5e-4).unwrap();
            prop_assert!(output.next_parameter_deviation.norm() <= radius * (1.0 + 1e-12));
            prop_assert_eq!(controller.parameter_deviation(), &output.next_parameter_deviation);
        }
    }
}

#[test]
fn on_the_boundary_the_euler_step_leaves_the_ball_and_the_projection_brings_it_back() {
    let model = Par2Simplified::default();
    let radius = 0.05;
    let config = DualModeConfig {
        adaptation_gain: 1.0,
        projection: ParameterProjection::Ball { radius },
        ..DualModeConfig::table2()
    };
    let mut controller = DualModeController::<2, 4>::new(config).unwrap();
    controller.set_parameter_deviation(&SVector::from([radius, 0.0, 0.0, 0.0])).unwrap();
    // Large s with a regressor that pushes θ̂ both outward (σ_eq > 0) and tangentially.
    let sample = input([0.6, 2.4], [0.0, 0.0], [300.0, 300.0], [0.5, 2.5], [0.0, 0.0]);
    let output = controller.step(&model, &sample, 5e-4).unwrap();
    assert!(output.leakage > 0.0, "σ should switch on at the boundary");
    assert!(output.projected, "the tangential Euler step leaves the ball by O(T_s²)");
    assert!((output.next_parameter_deviation.norm() - radius).abs() < 1e-15);
}

#[test]
fn dual_mode_known_answer_with_zero_deviation() {
    // λ = 25, K = 2, d̄ = 2.5, α = 0.05; q̃ = (0.01, −0.02), q̃̇ = (0.1, 0.2).
    let model = Par2Simplified::default();
    let mut controller = DualModeController::<2, 4>::new(DualModeConfig::table2()).unwrap();
    let sample = input([0.51, 2.48], [1.0, -1.0], [100.0, -50.0], [0.5, 2.5], [0.9, -1.2]);
    let output = controller.step(&model, &sample, 5e-4).unwrap();
    let s = SVector::from([0.1 + 25.0 * 0.01, 0.2 - 25.0 * 0.02]);
    let dq_r = SVector::from([1.0 + 25.0 * 0.01, -1.0 - 25.0 * 0.02]);
    let ddq_r = SVector::from([100.0 + 25.0 * 0.1, -50.0 + 25.0 * 0.2]);
    let y: SMatrix<f64, 2, 4> =
        model.regressor_matrix(&SVector::from([0.5, 2.5]), &SVector::from([0.9, -1.2]), &dq_r, &ddq_r);
    let a = model.nominal_parameters();
    let alpha_s = s * 0.05;
    let expected: SVector<f64, 2> = y * a + alpha_s / (alpha_s.norm() + 1.0) * 2.5 + s * 2.0;
    assert!((output.torque - expected).norm() < 1e-13, "{} vs {expected}", output.torque);
    assert!((output.sliding_variable - s).norm() < 1e-15);
    // Inside the ball: θ̂⁺ = T_s γ Yᵀ s [erratum 2].
    let update = y.transpose() * s * (5e-4 * 0.3345);
    assert!((output.next_parameter_deviation - update).norm() < 1e-15);
    assert_eq!(output.leakage, 0.0);
    // Y(q, q̇, q̇_r, q̈_r) with the Y of (17): first row (q̈_r1, 0, q̇_r1, L cos q1).
    assert_eq!(y[(0, 0)], ddq_r[0]);
    assert_eq!(y[(0, 2)], dq_r[0]);
    assert_eq!(smooth_saturation(&SVector::<f64, 2>::zeros()), SVector::<f64, 2>::zeros());
}

#[test]
fn pd_known_answer() {
    let mut controller = ProportionalDerivativeController::<2>::new(ProportionalDerivativeConfig::default()).unwrap();
    let sample = input([0.51, 2.48], [1.0, -1.0], [0.0, 0.0], [0.5, 2.5], [0.9, -1.2]);
    let torque = controller.step(&sample).unwrap();
    let expected = SVector::from([94.5 * 0.01 + 2.1 * 0.1, 94.5 * -0.02 + 2.1 * 0.2]);
    assert!((torque - expected).norm() < 1e-13);
}

#[test]
fn invalid_settings_name_the_quantity_and_value() {
    let config = DualModeConfig { reference_gain: f64::NAN, ..DualModeConfig::table2() };
    let Err(Error::Control(ControlError::Parameter(message))) = DualModeController::<2, 4>::new(config) else {
        panic!("NaN λ accepted")
    };
    assert!(message.contains("λ") && message.contains("NaN"), "{message}");
    let config = DualModeConfig { projection: ParameterProjection::Ball { radius: -1.0 }, ..DualModeConfig::table2() };
    let Err(Error::Control(ControlError::Parameter(message))) = DualModeController::<2, 4>::new(config) else {
        panic!("negative M_θ accepted")
    };
    assert!(message.contains("M_θ") && message.contains("-1"), "{message}");
    let config =
        ProportionalDerivativeConfig { proportional_gain: f64::INFINITY, ..ProportionalDerivativeConfig::default() };
    let Err(Error::Control(ControlError::Parameter(message))) = ProportionalDerivativeController::<2>::new(config)
    else {
        panic!("∞ K_p accepted")
    };
    assert!(message.contains("K_p") && message.contains("inf"), "{message}");
}

#[test]
fn a_failed_step_leaves_the_controller_unchanged() {
    let model = Par2Simplified::default();
    let mut controller = DualModeController::<2, 4>::new(DualModeConfig::table2()).unwrap();
    let good = input([0.51, 2.48], [1.0, -1.0], [100.0, -50.0], [0.5, 2.5], [0.9, -1.2]);
    controller.step(&model, &good, 5e-4).unwrap();
    let before = controller;
    let bad = input([0.51, 2.48], [1.0, -1.0], [100.0, -50.0], [0.5, 2.5], [f64::NAN, -1.2]);
    let Err(Error::Control(ControlError::Input(message))) = controller.step(&model, &bad, 5e-4) else {
        panic!("NaN velocity accepted")
    };
    assert!(message.contains("q̂̇[0]"), "{message}");
    assert_eq!(controller, before);
    assert!(controller.step(&model, &good, 0.0).is_err());
    assert_eq!(controller, before);
    let outside = SVector::from([1.0, 0.0, 0.0, 0.0]);
    assert!(controller.set_parameter_deviation(&outside).is_err());
    assert_eq!(controller, before);
}
