//! Acceptance tests of the dual-mode controller's signs: on the exact model class
//! (platform and dry friction removed, exact velocity, mismatched a_nom) the Lyapunov function
//! `V = ½ sᵀ D s + ½ γ⁻¹ θ̃ᵀ θ̃` does not increase with the project's signs
//! `[C (3), (7), (10), errata 1, 2]`, and the paper's printed adaptation sign diverges.

use fastarm_core::control::registry::ControllerSettings;
use fastarm_core::control::{AdaptationSign, DualModeConfig, ParameterProjection};
use fastarm_core::error::ControlError;
use fastarm_core::models::par2::{Par2Parameters, Par2Plant, Par2Simplified, parameter_vector};
use fastarm_core::parameters::with_overrides;
use fastarm_core::sim::par2_closed_loop::{ClosedLoopRun, ClosedLoopSettings, VelocitySource, run_closed_loop};
use fastarm_core::trajectory::{CycleSettings, PickAndPlaceCycle};
use nalgebra::SVector;

/// Fraction of the true parameters that the controller's nominal model assumes.
const NOMINAL_FRACTION: f64 = 0.88;

struct ExactClass {
    plant: Par2Plant,
    nominal: Par2Simplified,
    true_deviation: SVector<f64, 4>,
    cycle: PickAndPlaceCycle,
}

/// The plant without platform and dry friction, so that `Y a` is its inverse dynamics exactly,
/// and a nominal model whose parameters are all 12 % low.
fn exact_class() -> ExactClass {
    let parameters = with_overrides(&Par2Parameters::default(), [("f_d", 0.0)]).unwrap();
    let plant = Par2Plant::new(parameters).unwrap().without_platform();
    let truth = parameter_vector(&parameters);
    let nominal = Par2Simplified::from_parameter_vector(&(truth * NOMINAL_FRACTION), parameters.arm_length).unwrap();
    let cycle =
        PickAndPlaceCycle::new(CycleSettings { cycles: 1, ..CycleSettings::default() }, plant.geometry()).unwrap();
    ExactClass { plant, nominal, true_deviation: truth * (1.0 - NOMINAL_FRACTION), cycle }
}

/// Exact velocity, exact angles, controller sampled every 10 µs (close to continuous time).
fn fine_settings() -> ClosedLoopSettings {
    ClosedLoopSettings {
        sample_period: 1e-5,
        plant_step: 1e-5,
        pre_roll: 0.05,
        encoder_counts_per_revolution: None,
        velocity_source: VelocitySource::Exact,
        ..ClosedLoopSettings::default()
    }
}

/// V at every recorded sample; D = I·I₂ here (no platform).
fn lyapunov(class: &ExactClass, config: &DualModeConfig, run: &ClosedLoopRun) -> Vec<f64> {
    let inertia = class.plant.constants().joint_inertia;
    (0..run.len())
        .map(|k| {
            let s = (0..2)
                .map(|j| {
                    let position_error = run.reference_position[k][j] - run.position[k][j];
                    let velocity_error = run.reference_velocity[k][j] - run.velocity[k][j];
                    velocity_error + config.reference_gain * position_error
                })
                .map(|s| s * s)
                .sum::<f64>();
            let theta_error = SVector::from(run.parameter_deviation[k]) - class.true_deviation;
            0.5 * inertia * s + 0.5 * theta_error.norm_squared() / config.adaptation_gain
        })
        .collect()
}

/// Largest increase of V from one sample to the next, relative to V at the start.
fn largest_relative_increase(values: &[f64]) -> f64 {
    values.windows(2).map(|w| w[1] - w[0]).fold(f64::NEG_INFINITY, f64::max) / values[0]
}

fn check_non_increasing(config: DualModeConfig) {
    let class = exact_class();
    let run = run_closed_loop(
        &class.plant,
        &class.nominal,
        &class.cycle,
        &ControllerSettings::DualMode(config),
        &fine_settings(),
    )
    .unwrap();
    let values = lyapunov(&class, &config, &run);
    let increase = largest_relative_increase(&values);
    let (first, last) = (values[0], values[values.len() - 1]);
    println!("{config:?}: V from {first:.6e} to {last:.6e}, largest step increase {increase:.3e} of V(0)");
    // Integration tolerance: the torque is held for 10 µs; the continuous-time V̇ ≤ 0.
    assert!(increase < 1e-6, "V increased by {increase:e} of V(0) in one sample");
    assert!(last < first, "V did not decrease: {first} -> {last}");
}

#[test]
fn lyapunov_function_does_not_increase_under_plain_slotine_li() {
    check_non_increasing(DualModeConfig::slotine_li(25.0, 2.0, 0.02));
}

#[test]
fn lyapunov_function_does_not_increase_under_the_full_dual_mode_law() {
    // The bound contains the true deviation, as (9) assumes; d̄ Sat(αs) only adds dissipation.
    let class = exact_class();
    let config = DualModeConfig {
        adaptation_gain: 0.02,
        projection: ParameterProjection::Ball { radius: 0.05 },
        ..DualModeConfig::table2()
    };
    assert!(class.true_deviation.norm() < 0.05);
    check_non_increasing(config);
}

#[test]
fn lyapunov_function_does_not_increase_with_table_ii_gains() {
    check_non_increasing(DualModeConfig::table2());
}

#[test]
fn the_paper_printed_adaptation_sign_diverges() {
    let class = exact_class();
    let printed =
        DualModeConfig { adaptation_sign: AdaptationSign::PaperPrinted, ..DualModeConfig::slotine_li(25.0, 2.0, 0.02) };
    let correct = DualModeConfig::slotine_li(25.0, 2.0, 0.02);
    let settings = fine_settings();
    let good =
        run_closed_loop(&class.plant, &class.nominal, &class.cycle, &ControllerSettings::DualMode(correct), &settings)
            .unwrap();
    let good_theta = good.parameter_deviation.iter().map(|d| SVector::from(*d).norm()).fold(0.0, f64::max);
    match run_closed_loop(&class.plant, &class.nominal, &class.cycle, &ControllerSettings::DualMode(printed), &settings)
    {
        // The plant leaving its working domain is divergence too.
        Err(error) => {
            println!("printed sign: the run failed: {error}");
            assert!(matches!(error, fastarm_core::Error::Control(ControlError::Numerical(_))), "{error}");
        }
        Ok(run) => {
            let values = lyapunov(&class, &printed, &run);
            let growth = values[values.len() - 1] / values[0];
            let theta = run.parameter_deviation.iter().map(|d| SVector::from(*d).norm()).fold(0.0, f64::max);
            println!("printed sign: V grows by {growth:.3e}, max ‖θ̂‖ {theta:.3e} (project sign: {good_theta:.3e})");
            assert!(growth > 1e3, "V grew only by {growth}");
            assert!(theta > 100.0 * good_theta);
        }
    }
}
