//! Tests of the high-gain observer `[C (4)]`, `[docs/par2.md, observer]`: the exact
//! discretisation against a fine RK4 integration of the same ODE, the model term, validation,
//! failed steps, and peaking with the observer started off the true state.

use fastarm_core::Error;
use fastarm_core::control::registry::ControllerSettings;
use fastarm_core::control::{DualModeConfig, ProportionalDerivativeConfig};
use fastarm_core::error::EstimationError;
use fastarm_core::estimate::high_gain_observer::{
    HighGainObserver, HighGainObserverConfig, NominalDynamics, ObserverDiscretisation, ObserverVariant,
};
use fastarm_core::integrate::rk4_step;
use fastarm_core::models::par2::{Par2Parameters, Par2Plant, Par2Simplified};
use fastarm_core::parameters::with_overrides;
use fastarm_core::sim::par2_closed_loop::{ClosedLoopRun, ClosedLoopSettings, VelocitySource, run_closed_loop};
use fastarm_core::trajectory::{CycleSettings, PickAndPlaceCycle};
use nalgebra::SVector;
use proptest::prelude::*;

/// A one-joint model whose acceleration is a fixed number: isolates the ZOH input column.
struct ConstantAcceleration(f64);

impl NominalDynamics<1> for ConstantAcceleration {
    fn joint_acceleration(&self, _: &SVector<f64, 1>, _: &SVector<f64, 1>, _: &SVector<f64, 1>) -> SVector<f64, 1> {
        SVector::from([self.0])
    }
}

/// The continuous observer ODE of one joint, integrated by RK4 with 2000 steps per sample.
fn reference_step(
    config: &HighGainObserverConfig,
    state: SVector<f64, 2>,
    measured: f64,
    acceleration: f64,
) -> SVector<f64, 2> {
    let (system, input) = config.continuous_matrices();
    let held = SVector::from([measured, acceleration]);
    let steps = 2000;
    let h = config.sample_period / steps as f64;
    (0..steps).fold(state, |x, _| rk4_step(|x| system * x + input * held, &x, h))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn exact_discretisation_matches_a_fine_rk4_integration(
        measurements in proptest::collection::vec(-1.0f64..1.0, 10),
        acceleration in -500.0f64..500.0,
        start in proptest::array::uniform2(-1.0f64..1.0),
        linear in proptest::bool::ANY,
    ) {
        let variant = if linear { ObserverVariant::Linear } else { ObserverVariant::ModelBased };
        let config = HighGainObserverConfig { variant, ..HighGainObserverConfig::default() };
        let held_acceleration = if linear { 0.0 } else { acceleration };
        let mut observer = HighGainObserver::<1>::new(config, &SVector::from([start[0]]), &SVector::from([start[1]])).unwrap();
        let mut reference = SVector::from(start);
        for &q in &measurements {
            let estimate = observer.step(&ConstantAcceleration(acceleration), &SVector::from([q]), &SVector::zeros()).unwrap();
            reference = reference_step(&config, reference, q, held_acceleration);
            let scale = 1.0 + reference.norm();
            prop_assert!((estimate.position[0] - reference[0]).abs() < 1e-9 * scale, "{estimate:?} vs {reference:?}");
            prop_assert!((estimate.velocity[0] - reference[1]).abs() < 1e-9 * scale, "{estimate:?} vs {reference:?}");
        }
    }
}

#[test]
fn discretisation_is_stable_and_far_from_euler_at_the_paper_gains() {
    let config = HighGainObserverConfig::default();
    let exact = ObserverDiscretisation::exact(&config).unwrap();
    let (system, _) = config.continuous_matrices();
    // Poles at 500 rad/s (modulus), sampled at 2 kHz: e^{A T_s} has spectral radius e^{−0.125}.
    let eigenvalues = exact.transition.complex_eigenvalues();
    for eigenvalue in eigenvalues.iter() {
        assert!((eigenvalue.norm() - (-0.125f64).exp()).abs() < 1e-12, "{eigenvalue}");
    }
    let euler = nalgebra::Matrix2::identity() + system * config.sample_period;
    assert!((euler - exact.transition).norm() > 0.1 * exact.transition.norm());
}

#[test]
fn linear_variant_ignores_the_model() {
    let config = HighGainObserverConfig { variant: ObserverVariant::Linear, ..HighGainObserverConfig::default() };
    let mut first = HighGainObserver::<1>::new(config, &SVector::zeros(), &SVector::zeros()).unwrap();
    let mut second = first;
    let q = SVector::from([0.1]);
    let a = first.step(&ConstantAcceleration(1e3), &q, &SVector::zeros()).unwrap();
    let b = second.step(&ConstantAcceleration(-1e3), &q, &SVector::zeros()).unwrap();
    assert_eq!(a, b);
}

#[test]
fn invalid_settings_name_the_quantity_and_value() {
    let bad = HighGainObserverConfig { epsilon: -0.5, ..HighGainObserverConfig::default() };
    let Err(Error::Estimation(EstimationError::Parameter(message))) =
        HighGainObserver::<2>::new(bad, &SVector::zeros(), &SVector::zeros())
    else {
        panic!("a negative ε must be refused");
    };
    assert!(message.contains("ε") && message.contains("-0.5"), "{message}");
    let nan = HighGainObserverConfig { velocity_gain: f64::NAN, ..HighGainObserverConfig::default() };
    let Err(Error::Estimation(EstimationError::Parameter(message))) =
        HighGainObserver::<2>::new(nan, &SVector::zeros(), &SVector::zeros())
    else {
        panic!("a NaN η2 must be refused");
    };
    assert!(message.contains("η2") && message.contains("NaN"), "{message}");
}

#[test]
fn a_failed_step_leaves_the_observer_unchanged() {
    let model = Par2Simplified::default();
    let mut observer = HighGainObserver::<2>::new(
        HighGainObserverConfig::default(),
        &SVector::from([0.1, 0.2]),
        &SVector::from([1.0, -1.0]),
    )
    .unwrap();
    let before = observer;
    let Err(Error::Estimation(EstimationError::Input(message))) =
        observer.step(&model, &SVector::from([f64::NAN, 0.0]), &SVector::zeros())
    else {
        panic!("a NaN measurement must be refused");
    };
    assert!(message.contains("q[0]") && message.contains("NaN"), "{message}");
    assert_eq!(observer, before);
}

fn cycle_for(plant: &Par2Plant, cycles: usize) -> PickAndPlaceCycle {
    PickAndPlaceCycle::new(CycleSettings { cycles, ..CycleSettings::default() }, plant.geometry()).unwrap()
}

fn largest_velocity_error(run: &ClosedLoopRun) -> f64 {
    (0..run.len())
        .flat_map(|k| (0..2).map(move |j| (run.estimated_velocity[k][j] - run.velocity[k][j]).abs()))
        .fold(0.0, f64::max)
}

#[test]
fn model_based_observer_beats_the_linear_one_on_the_exact_model_class() {
    let parameters = with_overrides(&Par2Parameters::default(), [("f_d", 0.0)]).unwrap();
    let plant = Par2Plant::new(parameters).unwrap().without_platform();
    let nominal = Par2Simplified::new(&parameters).unwrap();
    let cycle = cycle_for(&plant, 1);
    let controller = ControllerSettings::ProportionalDerivative(ProportionalDerivativeConfig::default());
    let error_with = |velocity_source| {
        let settings = ClosedLoopSettings { velocity_source, ..ClosedLoopSettings::default() };
        largest_velocity_error(&run_closed_loop(&plant, &nominal, &cycle, &controller, &settings).unwrap())
    };
    let (model_based, linear) =
        (error_with(VelocitySource::ModelBasedObserver), error_with(VelocitySource::LinearObserver));
    println!("largest |q̂̇ − q̇| on the exact model class: model-based {model_based:.4} rad/s, linear {linear:.4} rad/s");
    // The linear observer lags by about ε η1/η2 q̈ (0.002 s × several hundred rad/s²).
    assert!(model_based < 0.2 * linear, "{model_based} vs {linear}");
}

/// Runs `controller` with the observer started off the true state by `initial_error`, no
/// pre-roll, on a plant whose torque limit is `torque_limit`.
fn peaking_run(controller: &ControllerSettings, torque_limit: f64, initial_error: [f64; 4]) -> ClosedLoopRun {
    let parameters = with_overrides(&Par2Parameters::default(), [("torque_limit", torque_limit)]).unwrap();
    let plant = Par2Plant::new(parameters).unwrap();
    let nominal = Par2Simplified::new(&parameters).unwrap();
    let settings =
        ClosedLoopSettings { pre_roll: 0.0, observer_initial_error: initial_error, ..ClosedLoopSettings::default() };
    run_closed_loop(&plant, &nominal, &cycle_for(&plant, 1), controller, &settings).unwrap()
}

fn check_peaking(controller: ControllerSettings) {
    // 1.1° and 30 rad/s off: the observer's transient would ask for far more than the limit.
    let torque_limit = 15.0;
    let off = peaking_run(&controller, torque_limit, [0.02, -0.02, 30.0, -30.0]);
    let on = peaking_run(&controller, torque_limit, [0.0; 4]);
    let largest_torque = off.torque.iter().flatten().fold(0.0f64, |m, t| m.max(t.abs()));
    let largest_command = off.commanded_torque.iter().flatten().fold(0.0f64, |m, t| m.max(t.abs()));
    assert!(largest_torque <= torque_limit, "applied torque {largest_torque} above the limit");
    assert!(off.saturation_events > 0, "the peaking transient should have hit the limit");
    // Recovery: the observer's own error has decayed within 30 ms (the error dynamics decay as
    // e^{−t/(2ε)}, time constant 4 ms) to that of the run started on the state, and from the second
    // move on the tracking is that of the run started on the state (a DM transient also leaves
    // θ̂ slightly off, which the slow adaptation carries along).
    let observer_error =
        largest_difference_after(&off, &on, 0.03, |run, k, j| run.estimated_velocity[k][j] - run.velocity[k][j]);
    let tracking_difference = largest_difference_after(&off, &on, 0.2, |run, k, j| run.position[k][j].to_degrees());
    println!(
        "{controller:?}: commanded up to {largest_command:.1} N m, applied up to {largest_torque:.1} N m, \
         {} saturated samples; after 30 ms the observer error differs by ≤ {observer_error:.3} rad/s; from 0.2 s on |Δq| ≤ {tracking_difference:.2e}°",
        off.saturation_events
    );
    // Against 30 rad/s at the start; what remains comes from the two plants no longer moving alike.
    assert!(observer_error < 0.1, "observer did not recover: {observer_error} rad/s");
    assert!(tracking_difference < 0.05, "tracking did not recover: {tracking_difference}°");
}

/// Largest |f(a) − f(b)| over both joints from time `from` on (f(b) taken as 0 when a = b).
fn largest_difference_after(
    a: &ClosedLoopRun,
    b: &ClosedLoopRun,
    from: f64,
    f: impl Fn(&ClosedLoopRun, usize, usize) -> f64,
) -> f64 {
    let same = std::ptr::eq(a, b);
    (0..a.len())
        .filter(|&k| a.time[k] >= from)
        .flat_map(|k| (0..2).map(move |j| (k, j)))
        .map(|(k, j)| if same { f(a, k, j).abs() } else { (f(a, k, j) - f(b, k, j)).abs() })
        .fold(0.0, f64::max)
}

#[test]
fn peaking_is_clipped_and_the_pd_loop_recovers() {
    check_peaking(ControllerSettings::ProportionalDerivative(ProportionalDerivativeConfig::default()));
}

#[test]
fn peaking_is_clipped_and_the_dual_mode_loop_recovers() {
    check_peaking(ControllerSettings::DualMode(DualModeConfig::project_default()));
}
