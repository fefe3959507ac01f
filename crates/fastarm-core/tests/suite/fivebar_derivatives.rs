//! The open-loop derivative benchmark on the default sine: the filtered differences lag by the
//! Butterworth filter's group delay, and the EKF's model-based jerk beats every model-free one.

use std::f64::consts::PI;

use fastarm_core::models::fivebar::FiveBar;
use fastarm_core::sim::fivebar_closed_loop::{
    DIFFERENCE_CUTOFF, DIFFERENCE_ORDER, FiveBarLoopSettings, FiveBarStateSourceKind, FiveBarTrajectory,
};
use fastarm_core::sim::fivebar_derivative_benchmark::{DerivativeAccuracy, DerivativeCase, derivative_benchmark};

fn default_case() -> DerivativeCase {
    DerivativeCase::new(FiveBarTrajectory::default_sine().unwrap(), FiveBarLoopSettings::default(), 6.0)
}

/// The low-frequency group delay of an analog Butterworth low-pass of `order` and cut-off
/// `cutoff` (Hz): `Σ −Re(1/p)` over its poles `p = ω_c e^{jθ}` on the left half circle.
fn butterworth_group_delay(order: usize, cutoff: f64) -> f64 {
    let omega = 2.0 * PI * cutoff;
    (0..order)
        .map(|k| {
            let angle = PI / 2.0 + PI * (2 * k + 1) as f64 / (2 * order) as f64;
            -angle.cos() / omega
        })
        .sum()
}

fn move_case() -> DerivativeCase {
    let case =
        DerivativeCase::new(FiveBarTrajectory::rest_to_rest(1.0, 1.0).unwrap(), FiveBarLoopSettings::default(), 3.0);
    assert_eq!((case.measured_after, default_case().measured_after), (0.0, 2.0));
    case
}

#[test]
fn the_delays_are_the_filters_group_delay_and_none_for_the_ekf_and_levant() {
    // The move is broadband, so the correlation peak is sharp (on a slow sine it is flat, and
    // noise moves it by a few samples).
    let case = move_case();
    let period = case.settings.sample_period;
    let sources = [
        FiveBarStateSourceKind::FilteredDifferences,
        FiveBarStateSourceKind::ExtendedKalman,
        FiveBarStateSourceKind::Levant,
    ];
    let results = derivative_benchmark(&FiveBar::default(), &case, &sources).unwrap();
    // The motion (below 2 Hz) is far below the cut-off (20 Hz): the filter delays it by its
    // group delay at DC (the bilinear transform keeps that within a fraction of a sample), and
    // each backward difference adds half a sample.
    let filter = butterworth_group_delay(DIFFERENCE_ORDER, DIFFERENCE_CUTOFF);
    let delays = |result: &DerivativeAccuracy| result.quantities.unwrap().map(|q| q.delay);
    for (i, measured) in delays(&results[0]).iter().take(2).enumerate() {
        let measured = measured.unwrap();
        let expected = filter + 0.5 * (i + 1) as f64 * period;
        assert!((measured - expected).abs() <= period, "quantity {i}: {measured} s against {expected} s");
    }
    // The EKF runs the model forward; Levant's differentiator is exact on a signal within its bound.
    for result in &results[1..] {
        let [velocity, acceleration, _] = delays(result);
        assert!(velocity.unwrap().abs() <= period && acceleration.unwrap().abs() <= period, "{:?}", result.source);
    }
}

#[test]
fn the_ekf_estimates_jerk_far_better_than_the_model_free_sources() {
    let sources = [
        FiveBarStateSourceKind::ExtendedKalman,
        FiveBarStateSourceKind::FilteredDifferences,
        FiveBarStateSourceKind::Levant,
    ];
    let results = derivative_benchmark(&FiveBar::default(), &default_case(), &sources).unwrap();
    let jerk = |i: usize| results[i].quantities.unwrap()[2].rms_error;
    assert!(jerk(0) < 0.01 * jerk(1) && jerk(0) < 0.01 * jerk(2), "{} against {} and {}", jerk(0), jerk(1), jerk(2));
    assert!(results[0].quantities.unwrap()[2].relative_rms_error < 0.05);
    assert!(results.iter().all(|r| r.failure.is_none() && r.us_per_step > 0.0));
}

#[test]
fn a_delay_is_not_reported_where_the_estimate_is_mostly_noise() {
    // 14-bit encoders through three differences: more jerk noise than jerk.
    let result =
        derivative_benchmark(&FiveBar::default(), &default_case(), &[FiveBarStateSourceKind::FilteredDifferences])
            .unwrap()
            .remove(0);
    let [velocity, _, jerk] = result.quantities.unwrap();
    assert!(jerk.relative_rms_error >= 1.0 && jerk.delay.is_none());
    assert!(velocity.relative_rms_error < 1.0 && velocity.delay.is_some());
}

#[test]
fn a_window_too_short_for_the_cross_correlation_is_an_error() {
    let case = DerivativeCase { measured_after: 5.9, ..default_case() };
    let error = derivative_benchmark(&FiveBar::default(), &case, &[FiveBarStateSourceKind::Levant]).unwrap_err();
    assert!(error.to_string().contains("record longer"), "{error}");
}
