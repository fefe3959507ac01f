//! The sampled-data closed loop, its metrics, the calibration and the γ / M_θ study:
//! PD reproduces Table III's PD spreads, DM improves on PD by at least the paper's margins, the
//! project's DM default is the study's selection, and the loop's numerics are converged.

use std::time::Instant;

use fastarm_core::Error;
use fastarm_core::control::registry::ControllerSettings;
use fastarm_core::control::{DualModeConfig, ProportionalDerivativeConfig};
use fastarm_core::error::{ControlError, ModelError};
use fastarm_core::models::par2::{Par2Parameters, Par2Plant, Par2Simplified};
use fastarm_core::parameters::from_toml;
use fastarm_core::sim::calibration::{
    CalibrationSettings, STUDY_BOUNDS, STUDY_GAINS, TABLE_III_PD_PEAK_TO_PEAK, TABLE_III_PD_STOP_PEAK_TO_PEAK,
    adaptation_study, calibrate, scaled_parameters, select_adaptation_default,
};
use fastarm_core::sim::closed_loop_metrics::{
    StopWindows, TorqueSpeedEnvelope, TrackingMetrics, improvement, tracking_metrics,
};
use fastarm_core::sim::par2_closed_loop::{ClosedLoopRun, ClosedLoopSettings, VelocitySource, run_closed_loop};
use fastarm_core::sim::quantization::EncoderQuantization;
use fastarm_core::trajectory::{CycleSettings, PickAndPlaceCycle};

struct Setup {
    plant: Par2Plant,
    nominal: Par2Simplified,
    cycle: PickAndPlaceCycle,
}

fn setup(parameters: Par2Parameters) -> Setup {
    let plant = Par2Plant::new(parameters).unwrap();
    let nominal = Par2Simplified::new(&parameters).unwrap();
    let cycle = PickAndPlaceCycle::new(CycleSettings::default(), plant.geometry()).unwrap();
    Setup { plant, nominal, cycle }
}

fn run(
    setup: &Setup,
    controller: ControllerSettings,
    settings: &ClosedLoopSettings,
) -> (ClosedLoopRun, TrackingMetrics) {
    let run = run_closed_loop(&setup.plant, &setup.nominal, &setup.cycle, &controller, settings).unwrap();
    let metrics = tracking_metrics(&run, &setup.cycle, &TorqueSpeedEnvelope::default()).unwrap();
    (run, metrics)
}

fn pd() -> ControllerSettings {
    ControllerSettings::ProportionalDerivative(ProportionalDerivativeConfig::default())
}

fn describe(name: &str, m: &TrackingMetrics) {
    println!(
        "{name:>10}: peaks [{:+.3}, {:+.3}]° (pp {:.3}), stop [{:+.3}, {:+.3}]° (pp {:.3}; literal pp {:.3}), \
         max|τ| {:.2} N m, max|q̇| {:.2} rad/s, max‖θ̂‖ {:.4}, admissible {}, mean |Δτ| {:.4} N m, saturated {}",
        m.error_peaks_deg[0],
        m.error_peaks_deg[1],
        m.peak_to_peak_deg(),
        m.stop_errors_deg[0],
        m.stop_errors_deg[1],
        m.stop_peak_to_peak_deg(),
        m.stop_literal_peak_to_peak_deg(),
        m.max_abs_torque,
        m.max_abs_velocity,
        m.max_theta_norm,
        m.admissible,
        m.mean_torque_increment,
        m.saturation_events
    );
}

fn within(value: f64, target: f64, fraction: f64) -> bool {
    (value / target - 1.0).abs() <= fraction
}

#[test]
fn pd_reproduces_table_iii_spreads_on_the_shipped_defaults() {
    let (_, m) = run(&setup(Par2Parameters::default()), pd(), &ClosedLoopSettings::default());
    describe("pd", &m);
    assert!(within(m.peak_to_peak_deg(), TABLE_III_PD_PEAK_TO_PEAK, 0.10), "{}", m.peak_to_peak_deg());
    assert!(within(m.stop_peak_to_peak_deg(), TABLE_III_PD_STOP_PEAK_TO_PEAK, 0.10), "{}", m.stop_peak_to_peak_deg());
    assert!(m.admissible && m.saturation_events == 0);
}

#[test]
fn calibration_fits_both_targets_and_writes_a_parameter_file() {
    let clock = Instant::now();
    let result = calibrate(&CalibrationSettings::default()).unwrap();
    println!(
        "calibration: {} runs in {:.2} s, mass scale {:.6}, f_d {:.6} N m -> pp {:.4}°, stop pp {:.4}°",
        result.evaluations,
        clock.elapsed().as_secs_f64(),
        result.mass_scale,
        result.dry_friction,
        result.peak_to_peak_deg,
        result.stop_peak_to_peak_deg
    );
    assert!(within(result.peak_to_peak_deg, TABLE_III_PD_PEAK_TO_PEAK, 0.01));
    assert!(within(result.stop_peak_to_peak_deg, TABLE_III_PD_STOP_PEAK_TO_PEAK, 0.01));
    let text = result.parameter_toml();
    println!("{text}");
    let read = from_toml(&Par2Parameters::default(), &text).unwrap();
    assert_eq!(read, result.parameters);
    // The shipped defaults are this calibration's result, started from the reference of docs/par2.md.
    let shipped = Par2Parameters::default();
    for (fitted, default) in [
        (result.parameters.arm_mass, shipped.arm_mass),
        (result.parameters.forearm_mass, shipped.forearm_mass),
        (result.parameters.platform_mass, shipped.platform_mass),
        (result.parameters.rotor_inertia, shipped.rotor_inertia),
        (result.parameters.dry_friction, shipped.dry_friction),
    ] {
        assert!(within(fitted, default, 1e-4), "calibrated {fitted} vs shipped default {default}");
    }
}

#[test]
fn calibration_converges_from_a_heavier_start() {
    let base = scaled_parameters(&Par2Parameters::reference_values(), 1.4, 0.3).unwrap();
    let result = calibrate(&CalibrationSettings { base, ..CalibrationSettings::default() }).unwrap();
    assert!(within(result.peak_to_peak_deg, TABLE_III_PD_PEAK_TO_PEAK, 0.02), "{result:?}");
    assert!(within(result.stop_peak_to_peak_deg, TABLE_III_PD_STOP_PEAK_TO_PEAK, 0.02), "{result:?}");
}

#[test]
fn dual_mode_improves_on_pd_by_at_least_the_paper_margins() {
    let setup = setup(Par2Parameters::default());
    let settings = ClosedLoopSettings::default();
    let (_, pd_metrics) = run(&setup, pd(), &settings);
    let (dm_run, dm) = run(&setup, ControllerSettings::DualMode(DualModeConfig::project_default()), &settings);
    let (table2_run, table2) = run(&setup, ControllerSettings::DualMode(DualModeConfig::table2()), &settings);
    describe("pd", &pd_metrics);
    describe("dm", &dm);
    describe("dm_table2", &table2);
    let (gain, table2_gain) = (improvement(&pd_metrics, &dm), improvement(&pd_metrics, &table2));
    println!("dm over pd: {gain:?}\ndm_table2 over pd: {table2_gain:?}");
    assert!(gain.peak_to_peak_pct >= 37.0 && gain.stop_peak_to_peak_pct >= 70.0, "{gain:?}");
    assert!(dm.admissible && dm.saturation_events == 0 && dm.max_theta_norm <= 0.05);
    // Table II's γ and M_θ, as printed with the enforced projection: θ̂ on the bound and a
    // chattering torque [docs/par2.md, erratum 5].
    assert!(table2.max_theta_norm <= 0.25 * (1.0 + 1e-12) && table2_run.projection_events > 0);
    assert!(table2.mean_torque_increment > 10.0 * pd_metrics.mean_torque_increment);
    assert!(dm_run.parameter_deviation.len() == dm_run.len());
}

#[test]
fn observer_comparison() {
    let setup = setup(Par2Parameters::default());
    for (name, controller) in [("pd", pd()), ("dm", ControllerSettings::DualMode(DualModeConfig::project_default()))] {
        for (source, velocity_source) in [
            ("model HGO", VelocitySource::ModelBasedObserver),
            ("linear HGO", VelocitySource::LinearObserver),
            ("exact", VelocitySource::Exact),
        ] {
            let settings = ClosedLoopSettings { velocity_source, ..ClosedLoopSettings::default() };
            let (run, m) = run(&setup, controller, &settings);
            let velocity_error = (0..run.len())
                .flat_map(|k| (0..2).map(move |j| (k, j)))
                .map(|(k, j)| (run.estimated_velocity[k][j] - run.velocity[k][j]).abs())
                .fold(0.0, f64::max);
            describe(&format!("{name} {source}"), &m);
            println!("{:>10}  largest |q̂̇ − q̇| {velocity_error:.3} rad/s", "");
            assert!(m.admissible);
        }
    }
}

#[test]
fn project_dual_mode_default_is_the_study_selection() {
    let setup = setup(Par2Parameters::default());
    let clock = Instant::now();
    let study = adaptation_study(
        &setup.plant,
        &setup.nominal,
        &setup.cycle,
        &ClosedLoopSettings::default(),
        &DualModeConfig::table2(),
        &ProportionalDerivativeConfig::default(),
        &STUDY_GAINS,
        &STUDY_BOUNDS,
    )
    .unwrap();
    println!("study of {} points in {:.2} s", study.points.len(), clock.elapsed().as_secs_f64());
    assert_eq!(study.points.len(), STUDY_GAINS.len() * STUDY_BOUNDS.len());
    let selected = select_adaptation_default(&study).unwrap();
    let default = DualModeConfig::project_default();
    assert_eq!(selected.adaptation_gain, default.adaptation_gain);
    assert_eq!(selected.parameter_bound, default.projection.radius());
    let paper = study.points.iter().find(|p| p.adaptation_gain == 0.3345 && p.parameter_bound == 0.25).unwrap();
    describe("selected", &selected.metrics);
    describe("table II", &paper.metrics);
}

#[test]
fn plant_integration_and_sampling_are_converged() {
    let setup = setup(Par2Parameters::default());
    let coarse = ClosedLoopSettings::default();
    let fine = ClosedLoopSettings { plant_step: 0.5 * coarse.plant_step, ..coarse };
    for controller in [pd(), ControllerSettings::DualMode(DualModeConfig::project_default())] {
        let (_, a) = run(&setup, controller, &coarse);
        let (_, b) = run(&setup, controller, &fine);
        for (x, y) in [(a.error_peaks_deg, b.error_peaks_deg), (a.stop_errors_deg, b.stop_errors_deg)] {
            assert!((x[0] - y[0]).abs() < 1e-4 && (x[1] - y[1]).abs() < 1e-4, "{x:?} vs {y:?}");
        }
    }
}

#[test]
fn a_run_records_the_cycle_after_the_pre_roll() {
    let setup = setup(Par2Parameters::default());
    let settings = ClosedLoopSettings::default();
    let clock = Instant::now();
    let (run, _) = run(&setup, pd(), &settings);
    println!("one PD run of 3 cycles + 0.2 s pre-roll: {:.1} ms", clock.elapsed().as_secs_f64() * 1e3);
    assert_eq!(run.len(), 2401);
    assert_eq!(run.pre_roll_samples, 400);
    assert_eq!(run.time[0], 0.0);
    assert!((run.time[run.len() - 1] - 1.2).abs() < 1e-12);
    assert!(run.parameter_deviation.is_empty());
    // The pre-roll brought the loop to its own equilibrium at the start point: at t = 0 the
    // plant is nearly at rest (the smoothed dry friction and the observer leave a few mrad/s)
    // within PD's steady-state error under gravity and dry friction.
    let start = setup.cycle.evaluate(0.0).unwrap().joint_position;
    for j in 0..2 {
        assert!(run.velocity[0][j].abs() < 1e-2, "{:?}", run.velocity[0]);
        assert!((run.position[0][j] - start[j]).abs() < 0.02);
    }
    // Encoder readings are whole counts of 2π / (2¹⁷ · 21).
    let resolution = std::f64::consts::TAU / (131_072.0 * 21.0);
    for reading in run.measured_position.iter().flatten() {
        let counts = reading / resolution;
        assert!((counts - counts.round()).abs() < 1e-6);
    }
}

#[test]
fn encoder_quantization() {
    let encoder = EncoderQuantization::with_default_counts(21.0).unwrap();
    assert!((encoder.resolution() - 2.0 * std::f64::consts::PI / (131_072.0 * 21.0)).abs() < 1e-20);
    for angle in [-2.3, 0.0, 0.123_456_789, 1.9] {
        assert!((encoder.quantize(angle) - angle).abs() <= 0.5 * encoder.resolution() * (1.0 + 1e-9));
    }
    let Err(Error::Model(ModelError::Input(message))) = EncoderQuantization::new(0.0, 21.0) else {
        panic!("0 counts accepted")
    };
    assert!(message.contains("counts") && message.contains('0'), "{message}");
}

#[test]
fn envelope_and_stop_windows() {
    let envelope = TorqueSpeedEnvelope::default();
    assert!((envelope.max_speed - 6000.0 / 21.0 * std::f64::consts::TAU / 60.0).abs() < 1e-12);
    assert_eq!(envelope.torque_limit(0.0), 483.0);
    assert_eq!(envelope.torque_limit(envelope.corner_speed), 483.0);
    assert!((envelope.torque_limit(0.5 * (envelope.corner_speed + envelope.max_speed)) - 241.5).abs() < 1e-9);
    assert!(!envelope.admits(envelope.max_speed * 1.01, 0.0));
    assert!(envelope.admits(10.0, 400.0) && !envelope.admits(10.0, 500.0));
    let literal = StopWindows::paper_literal(3);
    assert_eq!(literal.windows.len(), 6);
    assert!((literal.windows[5][0] - 1.125).abs() < 1e-12 && (literal.windows[5][1] - 1.175).abs() < 1e-12);
    let bad = TorqueSpeedEnvelope { corner_speed: 100.0, ..envelope };
    assert!(bad.validate().is_err());
}

#[test]
fn invalid_loop_settings_name_the_quantity() {
    let setup = setup(Par2Parameters::default());
    let settings = ClosedLoopSettings { plant_step: 1e-3, ..ClosedLoopSettings::default() };
    let Err(Error::Control(ControlError::Input(message))) =
        run_closed_loop(&setup.plant, &setup.nominal, &setup.cycle, &pd(), &settings)
    else {
        panic!("a plant step longer than the sample period was accepted");
    };
    assert!(message.contains("plant step") && message.contains("0.001"), "{message}");
    let settings = ClosedLoopSettings { pre_roll: f64::NAN, ..ClosedLoopSettings::default() };
    assert!(run_closed_loop(&setup.plant, &setup.nominal, &setup.cycle, &pd(), &settings).is_err());
}
