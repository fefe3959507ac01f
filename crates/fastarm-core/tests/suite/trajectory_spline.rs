//! The quintic spline against closed forms: interpolating or fitted, it reproduces every
//! polynomial of degree ≤ 5 with its four derivatives; it interpolates its samples, converges on a
//! sine at the rate of its degree, and the fit keeps the fourth derivative of rounded samples.

use fastarm_core::trajectory::smooth::SmoothTrajectory;
use fastarm_core::trajectory::spline::QuinticSpline;
use nalgebra::SVector;
use proptest::prelude::*;

/// `p(t) = Σ a_k t^k` and its derivatives 0 to 4 at `t`.
fn polynomial(a: &[f64; 6], t: f64) -> [f64; 5] {
    std::array::from_fn(|r| {
        (r..6)
            .map(|k| {
                let falling: f64 = (k + 1 - r..=k).map(|m| m as f64).product();
                a[k] * falling * t.powi((k - r) as i32)
            })
            .sum()
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn a_quintic_polynomial_is_reproduced_with_its_derivatives(
        a in proptest::array::uniform6(-2.0..2.0_f64),
        steps in proptest::collection::vec(0.05..0.4_f64, 5..60),
        spacing in 0.3..2.0_f64,
    ) {
        let times: Vec<f64> = std::iter::once(0.0)
            .chain(steps.iter().scan(0.0, |t, h| { *t += h; Some(*t) }))
            .collect();
        let positions: Vec<SVector<f64, 2>> =
            times.iter().map(|&t| SVector::from([polynomial(&a, t)[0], -polynomial(&a, t)[0]])).collect();
        let interpolated = QuinticSpline::interpolate(&times, &positions).unwrap();
        let fitted = QuinticSpline::fit(&times, &positions, spacing).unwrap();
        let end = *times.last().unwrap();
        for (i, spline) in (0..=40).flat_map(|i| [(i, &interpolated), (i, &fitted)]) {
            let t = (end * i as f64 / 40.0).min(end);
            let reference = spline.evaluate(t).unwrap();
            let exact = polynomial(&a, t);
            for (r, (exact, got)) in exact.iter().zip(&reference.derivatives).enumerate() {
                let tolerance = (1.0 + exact.abs()) * 10f64.powi(r as i32);
                prop_assert!((got[0] - exact).abs() <= 1e-7 * tolerance,
                    "derivative {} at t = {}: {} against {}", r, t, got[0], exact);
                prop_assert!((got[1] + got[0]).abs() <= 1e-12 * tolerance);
            }
        }
    }
}

fn sine_samples(step: f64, decimals: i32) -> (Vec<f64>, Vec<SVector<f64, 1>>) {
    let n = (4.0 / step).round() as usize + 1;
    let times: Vec<f64> = (0..n).map(|i| i as f64 * step).collect();
    let rounding = 10f64.powi(decimals);
    let positions = times.iter().map(|&t| SVector::from([((3.0 * t).sin() * rounding).round() / rounding])).collect();
    (times, positions)
}

/// The largest error of each derivative of a spline of `sin 3t` on the middle of the span.
fn sine_errors(spline: &QuinticSpline<1>) -> [f64; 5] {
    let mut errors = [0.0_f64; 5];
    for i in 0..=400 {
        let t = 1.0 + 2.0 * i as f64 / 400.0;
        let reference = spline.evaluate(t).unwrap();
        let (sin, cos) = (3.0 * t).sin_cos();
        let exact = [sin, 3.0 * cos, -9.0 * sin, -27.0 * cos, 81.0 * sin];
        for (error, (exact, got)) in errors.iter_mut().zip(exact.iter().zip(&reference.derivatives)) {
            *error = error.max((got[0] - exact).abs());
        }
    }
    errors
}

#[test]
fn on_a_sine_the_error_of_derivative_r_falls_as_the_step_to_the_6_minus_r() {
    let spline = |step: f64| {
        let (times, positions) = sine_samples(step, 15);
        QuinticSpline::interpolate(&times, &positions).unwrap()
    };
    let coarse = sine_errors(&spline(0.04));
    let fine = sine_errors(&spline(0.02));
    for r in 0..5 {
        let order = (coarse[r] / fine[r]).log2();
        assert!(order > (6 - r) as f64 - 0.7, "derivative {r}: order {order} ({} to {})", coarse[r], fine[r]);
    }
    // The same rate with the knot spacing of a fit to samples every millisecond.
    let fitted = |spacing: f64| {
        let (times, positions) = sine_samples(0.001, 15);
        sine_errors(&QuinticSpline::fit(&times, &positions, spacing).unwrap())
    };
    let (coarse, fine) = (fitted(0.08), fitted(0.04));
    for r in 0..5 {
        assert!((coarse[r] / fine[r]).log2() > (6 - r) as f64 - 0.7, "fit, derivative {r}");
    }
}

#[test]
fn the_fit_keeps_the_fourth_derivative_of_samples_rounded_to_a_microradian() {
    // Samples every millisecond written with 6 decimals: interpolation puts much of the rounding
    // into the fourth derivative (its error amplifies by up to 1 / h⁴); the fit with knots every
    // 50 ms (the default rule) keeps it within 2 % of the sine's 81 rad/s⁴.
    let (times, positions) = sine_samples(0.001, 6);
    let interpolated = sine_errors(&QuinticSpline::interpolate(&times, &positions).unwrap());
    let fitted = sine_errors(&QuinticSpline::fit(&times, &positions, 0.05).unwrap());
    assert!(interpolated[4] > 0.3 * 81.0, "{interpolated:?}");
    assert!(fitted[4] < 0.02 * 81.0 && fitted[0] < 1e-6, "{fitted:?}");
}

#[test]
fn a_fit_to_samples_no_denser_than_its_knots_interpolates_them() {
    let (times, positions) = sine_samples(0.05, 15);
    let fitted = QuinticSpline::fit(&times, &positions, 0.05).unwrap();
    assert_eq!(fitted, QuinticSpline::interpolate(&times, &positions).unwrap());
    assert!(QuinticSpline::fit(&times, &positions, 0.0).is_err());
}

#[test]
fn the_spline_interpolates_and_holds_its_ends_at_rest() {
    let times: [f64; 7] = [0.0, 0.3, 0.5, 1.1, 1.2, 2.0, 2.4];
    let positions: Vec<SVector<f64, 1>> =
        times.iter().map(|&t| SVector::from([t * t - 1.0 + (5.0 * t).cos()])).collect();
    let spline = QuinticSpline::interpolate(&times, &positions).unwrap();
    for (t, q) in times.iter().zip(&positions) {
        assert!((spline.evaluate(*t).unwrap().derivatives[0] - q).abs().max() < 1e-12);
    }
    for (t, q) in [(-1.0, positions[0]), (3.0, positions[6])] {
        let held = spline.evaluate(t).unwrap();
        assert_eq!(held.derivatives[0], q);
        assert!(held.derivatives[1..].iter().all(|d| d[0] == 0.0));
    }
}

#[test]
fn bad_samples_are_errors_that_name_them() {
    let q = |v: f64| SVector::from([v]);
    let few = QuinticSpline::interpolate(&[0.0, 1.0, 2.0], &[q(0.0), q(1.0), q(2.0)]).unwrap_err();
    assert!(few.to_string().contains("at least 6"), "{few}");
    let times = [0.0, 1.0, 2.0, 2.0, 3.0, 4.0];
    let positions = [q(0.0); 6];
    let repeated = QuinticSpline::interpolate(&times, &positions).unwrap_err();
    assert!(repeated.to_string().contains("sample 3: time 2 s is not greater"), "{repeated}");
    let mut nan = [q(0.0); 6];
    nan[4] = q(f64::NAN);
    let error = QuinticSpline::interpolate(&[0.0, 1.0, 2.0, 3.0, 4.0, 5.0], &nan).unwrap_err();
    assert!(error.to_string().contains("reference sample 4"), "{error}");
    let spline = QuinticSpline::interpolate(&[0.0, 1.0, 2.0, 3.0, 4.0, 5.0], &[q(1.0); 6]).unwrap();
    assert!(spline.evaluate(f64::NAN).is_err());
}
