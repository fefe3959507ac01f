//! The five-bar tracking loop: feedback linearisation with the true state and exact parameters
//! produces the designed linear error dynamics; the state sources and controllers close the
//! loop on the default sine.

use fastarm_core::models::fivebar::FiveBar;
use fastarm_core::sim::fivebar_closed_loop::{
    FiveBarControllerKind, FiveBarLoopSettings, FiveBarStateSourceKind, FiveBarTrajectory, fivebar_loop, perturbed,
    run_fivebar_loop,
};
use nalgebra::{SMatrix, SVector};

/// The error e(t) of `e⁽⁴⁾ + 4λ e⃛ + 6λ² ë + 4λ³ ė + λ⁴ e = 0` from `initial = (e, ė, ë, e⃛)` at
/// the times `0, step, 2 step, …` (`count` of them), by RK4 at `step / 100`.
fn designed_error(lambda: f64, initial: [f64; 4], step: f64, count: usize) -> Vec<f64> {
    let l = lambda;
    let a = SMatrix::<f64, 4, 4>::from_row_slice(&[
        0.0,
        1.0,
        0.0,
        0.0, //
        0.0,
        0.0,
        1.0,
        0.0, //
        0.0,
        0.0,
        0.0,
        1.0, //
        -l.powi(4),
        -4.0 * l.powi(3),
        -6.0 * l * l,
        -4.0 * l,
    ]);
    let mut x = SVector::from(initial);
    let h = step / 100.0;
    let mut out = Vec::with_capacity(count);
    for _ in 0..count {
        out.push(x[0]);
        for _ in 0..100 {
            let k1 = a * x;
            let k2 = a * (x + k1 * (h / 2.0));
            let k3 = a * (x + k2 * (h / 2.0));
            let k4 = a * (x + k3 * h);
            x += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
        }
    }
    out
}

#[test]
fn feedback_linearization_with_true_states_obeys_the_designed_error_dynamics() {
    let robot = FiveBar::default();
    let (amplitude, frequency) = (0.5, 0.5);
    let trajectory = FiveBarTrajectory::sine(amplitude, frequency).unwrap();
    // Sampled at the plant's step, so that the zero-order hold adds no error of its own.
    let settings =
        FiveBarLoopSettings { sample_period: 1e-4, plant_step: 1e-4, torque_limit: 1e6, ..Default::default() };
    let mut closed_loop = fivebar_loop(
        &robot,
        &robot,
        FiveBarControllerKind::FeedbackLinearization,
        FiveBarStateSourceKind::True,
        trajectory,
        &settings,
        0.0,
    )
    .unwrap();
    // The plant starts at rest on the reference's posture: e = 0, ė = Aω, ë = 0, e⃛ = −Aω³.
    let w = std::f64::consts::TAU * frequency;
    let initial = [0.0, amplitude * w, 0.0, -amplitude * w.powi(3)];
    let count = 20_000;
    let expected = designed_error(settings.bandwidth, initial, settings.sample_period, count);
    let peak = expected.iter().fold(0.0_f64, |m, e| m.max(e.abs()));
    let mut largest = 0.0_f64;
    for (k, e) in expected.iter().enumerate() {
        let sample = closed_loop.step::<6>().unwrap();
        for joint in 0..2 {
            let error = sample.reference.derivatives[0][joint] - sample.state[joint];
            largest = largest.max((error - e).abs());
            assert!((error - e).abs() < 1e-3 * peak, "t = {} s, joint {joint}: {error} vs {e}", k as f64 * 1e-4);
        }
    }
    println!("peak designed error {peak:.3e} rad, largest deviation {largest:.3e} rad");
    assert!(peak > 1e-3, "the test needs a transient to compare");
}

/// Link RMSE (rad, both joints) after 2 s over `seconds` of the default sine, `nominal` the
/// robot the controller believes.
fn link_rmse(
    controller: FiveBarControllerKind,
    source: FiveBarStateSourceKind,
    nominal: &FiveBar,
    seconds: f64,
) -> Option<f64> {
    link_rmse_with(controller, source, nominal, &FiveBarLoopSettings::default(), seconds)
}

/// As [`link_rmse`] with `settings`.
fn link_rmse_with(
    controller: FiveBarControllerKind,
    source: FiveBarStateSourceKind,
    nominal: &FiveBar,
    settings: &FiveBarLoopSettings,
    seconds: f64,
) -> Option<f64> {
    let robot = FiveBar::default();
    let trajectory = FiveBarTrajectory::default_sine().unwrap();
    let closed_loop = fivebar_loop(&robot, nominal, controller, source, trajectory, settings, 0.0).unwrap();
    run_fivebar_loop(closed_loop, &robot, seconds).unwrap().metrics.link_rmse
}

#[test]
fn every_controller_and_source_tracks_the_default_sine() {
    let robot = FiveBar::default();
    for controller in FiveBarControllerKind::ALL {
        for source in FiveBarStateSourceKind::ALL {
            let rmse = link_rmse(controller, source, &robot, 6.0);
            println!("{:>34} {:>20}: link RMSE {rmse:?} rad", controller.name(), source.name());
            // The model-free differentiators are baselines: not every controller holds on them.
            let model_free = [FiveBarStateSourceKind::FilteredDifferences, FiveBarStateSourceKind::Levant];
            if !model_free.contains(&source) {
                assert!(rmse.is_some_and(|r| r < 0.5), "{} with {}: {rmse:?}", controller.name(), source.name());
            }
        }
    }
}

#[test]
fn the_disturbance_variant_holds_the_error_under_model_error() {
    // Five draws of ±10 % on K, d and J: the disturbance estimate keeps the error below 2 mrad
    // where plain feedback linearisation is above 4 mrad (measured: 1.1 and 6.4 mrad medians
    // over 20 draws).
    let robot = FiveBar::default();
    for draw in 0..5 {
        let nominal = perturbed(&robot, 0.1, 1000 + draw).unwrap();
        let ekf = FiveBarStateSourceKind::ExtendedKalman;
        let robust = link_rmse(FiveBarControllerKind::FeedbackLinearizationDisturbance, ekf, &nominal, 6.0).unwrap();
        let plain = link_rmse(FiveBarControllerKind::FeedbackLinearization, ekf, &nominal, 6.0).unwrap();
        println!("draw {draw}: disturbance variant {robust:.3e} rad, plain {plain:.3e} rad");
        assert!(robust < 2e-3 && robust < 0.5 * plain, "draw {draw}: {robust} vs {plain}");
    }
}

#[test]
fn an_unstable_run_is_reported_not_raised() {
    // A torque limit far below what the sine needs: the loop loses the reference.
    let robot = FiveBar::default();
    let settings = FiveBarLoopSettings { torque_limit: 0.5, ..FiveBarLoopSettings::default() };
    let closed_loop = fivebar_loop(
        &robot,
        &robot,
        FiveBarControllerKind::FeedbackLinearization,
        FiveBarStateSourceKind::True,
        FiveBarTrajectory::default_sine().unwrap(),
        &settings,
        0.0,
    )
    .unwrap();
    let run = run_fivebar_loop(closed_loop, &robot, 10.0).unwrap();
    assert!(!run.metrics.stable && run.metrics.link_rmse.is_none(), "{:?}", run.metrics);
    assert!(run.metrics.failure.as_deref().unwrap_or("").contains("lost the reference"));
    assert!(run.metrics.saturations > 0);
}

#[test]
fn the_filtered_differences_defaults_are_the_grid_search_best() {
    use fastarm_core::sim::fivebar_closed_loop::{DIFFERENCE_CUTOFF, DIFFERENCE_ORDER};
    let robot = FiveBar::default();
    let mut best = (f64::INFINITY, 0, 0.0);
    for order in 1..=6 {
        for cutoff in [2.0, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0, 12.0, 15.0, 20.0, 25.0, 30.0, 40.0] {
            let settings = FiveBarLoopSettings {
                difference_order: order,
                difference_cutoff: cutoff,
                ..FiveBarLoopSettings::default()
            };
            let rmse = link_rmse_with(
                FiveBarControllerKind::FeedbackLinearization,
                FiveBarStateSourceKind::FilteredDifferences,
                &robot,
                &settings,
                10.0,
            )
            .unwrap_or(f64::INFINITY);
            println!("order {order} cut-off {cutoff:>4} Hz: link RMSE {rmse:.4e} rad");
            if rmse < best.0 {
                best = (rmse, order, cutoff);
            }
        }
    }
    println!("best: order {} at {} Hz, {:.4e} rad", best.1, best.2, best.0);
    assert_eq!((best.1, best.2), (DIFFERENCE_ORDER, DIFFERENCE_CUTOFF), "best {best:?}");
}

#[test]
fn the_high_gain_epsilon_is_the_grid_search_best() {
    use fastarm_core::sim::fivebar_closed_loop::HIGH_GAIN_EPSILON;
    let robot = FiveBar::default();
    let mut best = (f64::INFINITY, 0.0);
    for epsilon in [0.002, 0.003, 0.004, 0.005, 0.006, 0.007, 0.008, 0.009, 0.01, 0.015, 0.02, 0.05] {
        let settings = FiveBarLoopSettings { high_gain_epsilon: epsilon, ..FiveBarLoopSettings::default() };
        let rmse = link_rmse_with(
            FiveBarControllerKind::FeedbackLinearization,
            FiveBarStateSourceKind::HighGainObserver,
            &robot,
            &settings,
            10.0,
        )
        .unwrap_or(f64::INFINITY);
        println!("ε {epsilon:>6} s: link RMSE {rmse:.4e} rad");
        if rmse < best.0 {
            best = (rmse, epsilon);
        }
    }
    println!("best: ε = {} s, {:.4e} rad", best.1, best.0);
    assert_eq!(best.1, HIGH_GAIN_EPSILON, "best {best:?}");
}
