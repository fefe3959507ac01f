//! Joint references smooth to their fourth derivative, for flexible-joint tracking controllers
//! that need `q_d, q̇_d, q̈_d, q⃛_d, q_d⁽⁴⁾` exactly: a sine per joint, and a rest-to-rest move
//! whose first four derivatives vanish at both ends.
//!
//! # Equations
//! - Sine: `q_d(t) = c + A sin(2π f t)`, so `q_d⁽ᵏ⁾(t) = A ωᵏ sin(ω t + k π/2)` with `ω = 2π f`.
//! - Move from `q₀` by `Δ` in `T`: `q_d(t) = q₀ + Δ s(t/T)` with the degree-9 smooth step
//!   `s(τ) = 126 τ⁵ − 420 τ⁶ + 540 τ⁷ − 315 τ⁸ + 70 τ⁹` (`s(0) = 0`, `s(1) = 1`, derivatives 1 to
//!   4 zero at both ends), held at its ends outside `[0, T]`; `q_d⁽ᵏ⁾ = Δ s⁽ᵏ⁾(τ) / Tᵏ`.

use nalgebra::SVector;

use crate::error::{Error, TrajectoryError};

/// A joint reference at one time with its first four derivatives.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SmoothReference<const N: usize> {
    /// `[q_d, q̇_d, q̈_d, q⃛_d, q_d⁽⁴⁾]` (rad, rad/s, rad/s², rad/s³, rad/s⁴).
    pub derivatives: [SVector<f64, N>; 5],
}

impl<const N: usize> SmoothReference<N> {
    /// Holding still at `position`.
    pub fn hold(position: SVector<f64, N>) -> Self {
        let zero = SVector::zeros();
        Self { derivatives: [position, zero, zero, zero, zero] }
    }

    /// q_d.
    pub fn position(&self) -> &SVector<f64, N> {
        &self.derivatives[0]
    }
}

/// A reference that can be evaluated at any time `t ≥ 0` without allocating.
pub trait SmoothTrajectory<const N: usize> {
    /// The reference at `time` (s).
    ///
    /// # Errors
    /// [`TrajectoryError::Input`] for a time that is not finite.
    fn evaluate(&self, time: f64) -> Result<SmoothReference<N>, Error>;
}

fn require_time(time: f64) -> Result<(), Error> {
    if time.is_finite() {
        Ok(())
    } else {
        Err(TrajectoryError::Input(format!("reference time = {time} s: must be finite")).into())
    }
}

fn require(name: &str, value: f64, bound: &str, holds: bool) -> Result<(), Error> {
    if value.is_finite() && holds {
        Ok(())
    } else {
        Err(TrajectoryError::Input(format!("{name} = {value}: must be a finite number {bound}")).into())
    }
}

/// A sine on each joint about a centre posture.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sine<const N: usize> {
    centre: SVector<f64, N>,
    amplitude: SVector<f64, N>,
    angular_frequency: SVector<f64, N>,
    phase: SVector<f64, N>,
}

impl<const N: usize> Sine<N> {
    /// `q_d = centre + amplitude sin(2π frequency t)` per joint; amplitudes finite, frequencies
    /// (Hz) finite and ≥ 0.
    ///
    /// # Errors
    /// [`TrajectoryError::Input`] naming the joint and the value.
    pub fn new(centre: SVector<f64, N>, amplitude: SVector<f64, N>, frequency: SVector<f64, N>) -> Result<Self, Error> {
        for i in 0..N {
            require(&format!("sine centre [{i}] (rad)"), centre[i], "", true)?;
            require(&format!("sine amplitude [{i}] (rad)"), amplitude[i], "", true)?;
            require(&format!("sine frequency [{i}] (Hz)"), frequency[i], ">= 0", frequency[i] >= 0.0)?;
        }
        Ok(Self { centre, amplitude, angular_frequency: frequency * std::f64::consts::TAU, phase: SVector::zeros() })
    }

    /// The same sines shifted by `phase` (rad) per joint: `q_d = centre + amplitude sin(ωt + φ)`.
    #[must_use]
    pub fn with_phases(self, phase: SVector<f64, N>) -> Self {
        Self { phase, ..self }
    }
}

impl<const N: usize> SmoothTrajectory<N> for Sine<N> {
    fn evaluate(&self, time: f64) -> Result<SmoothReference<N>, Error> {
        require_time(time)?;
        let derivatives = std::array::from_fn(|k| {
            SVector::from_fn(|i, _| {
                let w = self.angular_frequency[i];
                let (sin, cos) = (w * time + self.phase[i]).sin_cos();
                // q_d⁽ᵏ⁾ = A ωᵏ sin(ωt + φ + kπ/2): sin, cos, −sin, −cos, sin.
                let phase = [sin, cos, -sin, -cos, sin][k];
                let centre = if k == 0 { self.centre[i] } else { 0.0 };
                centre + self.amplitude[i] * w.powi(k as i32) * phase
            })
        });
        Ok(SmoothReference { derivatives })
    }
}

/// A rest-to-rest move, smooth to the fourth derivative.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RestToRest<const N: usize> {
    start: SVector<f64, N>,
    distance: SVector<f64, N>,
    duration: f64,
}

impl<const N: usize> RestToRest<N> {
    /// From `start` by `distance` (rad, finite) in `duration` (s, > 0), then held.
    ///
    /// # Errors
    /// [`TrajectoryError::Input`] naming the value.
    pub fn new(start: SVector<f64, N>, distance: SVector<f64, N>, duration: f64) -> Result<Self, Error> {
        for i in 0..N {
            require(&format!("move start [{i}] (rad)"), start[i], "", true)?;
            require(&format!("move distance [{i}] (rad)"), distance[i], "", true)?;
        }
        require("move duration (s)", duration, "> 0", duration > 0.0)?;
        Ok(Self { start, distance, duration })
    }
}

/// `s(τ)` and its first four derivatives with respect to τ, for τ in [0, 1].
pub(crate) fn smooth_step(tau: f64) -> [f64; 5] {
    let t = tau.clamp(0.0, 1.0);
    let (t2, t3, t4) = (t * t, t * t * t, t * t * t * t);
    let t5 = t4 * t;
    [
        t5 * (126.0 + t * (-420.0 + t * (540.0 + t * (-315.0 + t * 70.0)))),
        t4 * (630.0 + t * (-2520.0 + t * (3780.0 + t * (-2520.0 + t * 630.0)))),
        t3 * (2520.0 + t * (-12600.0 + t * (22680.0 + t * (-17640.0 + t * 5040.0)))),
        t2 * (7560.0 + t * (-50400.0 + t * (113400.0 + t * (-105840.0 + t * 35280.0)))),
        t * (15120.0 + t * (-151200.0 + t * (453600.0 + t * (-529200.0 + t * 211680.0)))),
    ]
}

impl<const N: usize> SmoothTrajectory<N> for RestToRest<N> {
    fn evaluate(&self, time: f64) -> Result<SmoothReference<N>, Error> {
        require_time(time)?;
        let s = smooth_step(time / self.duration);
        let mut derivatives = [SVector::zeros(); 5];
        let mut scale = 1.0;
        for (k, value) in s.into_iter().enumerate() {
            derivatives[k] = self.distance * (value * scale);
            scale /= self.duration;
        }
        derivatives[0] += self.start;
        Ok(SmoothReference { derivatives })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Central differences of `k`-th derivative against the `k+1`-th, everywhere on a grid.
    fn check_derivatives<T: SmoothTrajectory<2>>(trajectory: &T, times: impl Iterator<Item = f64>) {
        let h = 1e-5;
        for t in times {
            let (before, at, after) = (
                trajectory.evaluate(t - h).unwrap(),
                trajectory.evaluate(t).unwrap(),
                trajectory.evaluate(t + h).unwrap(),
            );
            for k in 0..4 {
                let numeric = (after.derivatives[k] - before.derivatives[k]) / (2.0 * h);
                let exact = at.derivatives[k + 1];
                let scale = 1.0 + exact.abs().max();
                assert!(
                    (numeric - exact).abs().max() < 1e-5 * scale,
                    "t = {t}, derivative {}: {numeric} vs {exact}",
                    k + 1
                );
            }
        }
    }

    #[test]
    fn sine_derivatives_are_exact() {
        let sine = Sine::new(SVector::from([1.5, 3.1]), SVector::from([0.5, 0.3]), SVector::from([0.5, 1.0])).unwrap();
        check_derivatives(&sine, (0..40).map(|k| 0.05 * k as f64 + 0.01));
        assert_eq!(sine.evaluate(0.0).unwrap().derivatives[0], SVector::from([1.5, 3.1]));
    }

    #[test]
    fn rest_to_rest_starts_and_ends_at_rest_and_its_derivatives_are_exact() {
        let motion = RestToRest::new(SVector::from([0.2, -0.1]), SVector::from([1.0, -0.5]), 1.0).unwrap();
        check_derivatives(&motion, (1..40).map(|k| 0.025 * k as f64));
        for t in [0.0, 1.0, 2.0, -1.0] {
            let r = motion.evaluate(t).unwrap();
            for k in 1..5 {
                assert!(r.derivatives[k].abs().max() < 1e-9, "derivative {k} at t = {t}");
            }
        }
        let end = motion.evaluate(1.0).unwrap().derivatives[0];
        assert!((end - SVector::from([1.2, -0.6])).abs().max() < 1e-12);
        let half = motion.evaluate(0.5).unwrap().derivatives[0];
        assert!((half - SVector::from([0.7, -0.35])).abs().max() < 1e-12, "symmetric about the middle");
    }

    #[test]
    fn bad_settings_name_the_value() {
        let zero = SVector::<f64, 2>::zeros();
        assert!(Sine::new(zero, zero, SVector::from([-1.0, 0.0])).is_err());
        assert!(RestToRest::new(zero, zero, 0.0).is_err());
        let sine = Sine::new(zero, zero, zero).unwrap();
        assert!(sine.evaluate(f64::NAN).is_err());
    }
}
