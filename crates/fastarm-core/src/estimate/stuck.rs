//! Stuck sensors: a channel whose reading repeats exactly while the filter's own motion says
//! the quantity has moved away from it is stuck, and is not fused until its reading changes.
//!
//! An exact repeat is what a quantized sensor gives while the quantity stays within one count
//! (a resting joint, or a slow one between two counts); Gaussian noise never repeats a value.
//! So while channel `i` repeats, the engine adds up how far each time update moves its
//! predicted reading, `D_i = Σ (h_i(x̂⁻_k) − h_i(x̂_{k−1}))`, the motion the filter's velocity
//! implies (the measurement update then pulls the estimate back towards the stuck value, so
//! the estimate itself cannot show it). A resolution of `q` allows a motion of at most `q`
//! without a new count, and `q ≤ √12 σ_i` when R holds the quantization (`R_ii ≥ q²/12`). The
//! rule, with `T` = [`StuckDetection::after`] and `k` = [`StuckDetection::threshold`] (> √12):
//! the reading has been bit-identical for at least `T` seconds and `|D_i| > k σ_i`,
//! `σ_i = √R_ii`. From that row on the channel is treated as missing, until its reading
//! differs from the stuck value; each episode is counted, with the rows it spans.
//!
//! The motion counts from `T` after the first row on: before, the filter's velocity is still
//! its prior's (measured: on a joint starting at rest with 16-bit encoders and `k = 5`, 8 false
//! episodes in 20 seeded runs in the first 0.15 s without this warm-up, 2 with it; none with
//! the default `k` ([`StuckDetection::DEFAULT`])).
//!
//! A stuck reading is only seen if something else tells the filter that the joint moves (a
//! velocity sensor, the other encoder of an elastic joint, the torque through the model): with
//! no redundant signal the stuck value drags the velocity estimate to zero with it.

use nalgebra::{SMatrix, SVector};

use crate::error::{Error, EstimationError};

/// When a repeating reading counts as stuck.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StuckDetection {
    /// How long (s) a reading must have repeated exactly.
    pub after: f64,
    /// How many measurement noise standard deviations the filter's motion since the reading
    /// froze must exceed (more than √12 ≈ 3.46, the widest count R allows).
    pub threshold: f64,
}

impl StuckDetection {
    /// 0.1 s (7 rows at the paper's 14 ms, 100 at 1 kHz) and 8 standard deviations: more than
    /// √12 by the velocity error of a filter that has just started. Chosen on the five-bar
    /// starting from rest under PD with 10- to 16-bit encoders (60 seeds each, EKF and additive
    /// UKF): no false episode at 8, one at 7, two at 5; a frozen link encoder of the paper
    /// scenario is then found 0.196 s after it froze (median of 80 runs; 0.112 s at 5).
    pub const DEFAULT: StuckDetection = StuckDetection { after: 0.1, threshold: 8.0 };

    /// Checks the settings.
    ///
    /// # Errors
    /// [`EstimationError::Input`] naming the setting.
    pub fn validate(&self) -> Result<(), Error> {
        for (name, value) in [("stuck detection time", self.after), ("stuck detection threshold", self.threshold)] {
            if !(value.is_finite() && value > 0.0) {
                return Err(EstimationError::Input(format!("{name} = {value}: must be a positive number")).into());
            }
        }
        Ok(())
    }
}

/// The per-channel state of the detection (fixed size, no allocation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StuckMonitor<const NZ: usize> {
    settings: StuckDetection,
    /// Per channel, the motion beyond which a repeating reading is stuck: `k √R_ii`.
    limit: [f64; NZ],
    /// The last reading of each channel (NaN before any).
    value: [f64; NZ],
    /// When each channel's reading took its present value.
    since: [f64; NZ],
    /// The filter's motion of each channel's predicted reading since then.
    drift: [f64; NZ],
    /// Whether each channel is stuck now.
    stuck: [bool; NZ],
    /// Episodes started, per channel.
    episodes: [u64; NZ],
    /// The time of the first row (NaN before it): the motion counts from `after` later on.
    first: f64,
}

impl<const NZ: usize> StuckMonitor<NZ> {
    /// A monitor before any row, for sensors of noise covariance `measurement_noise` (R).
    pub fn new(settings: StuckDetection, measurement_noise: &SMatrix<f64, NZ, NZ>) -> Self {
        Self {
            settings,
            limit: std::array::from_fn(|i| settings.threshold * measurement_noise[(i, i)].sqrt()),
            value: [f64::NAN; NZ],
            since: [0.0; NZ],
            drift: [0.0; NZ],
            stuck: [false; NZ],
            episodes: [0; NZ],
            first: f64::NAN,
        }
    }

    /// The measurement of the row at `time` with every stuck channel made missing (NaN),
    /// updating the channels' state: `motion` is how far the time update into this row moved
    /// each predicted reading.
    pub fn screen(&mut self, time: f64, measurement: &SVector<f64, NZ>, motion: &SVector<f64, NZ>) -> SVector<f64, NZ> {
        let mut screened = *measurement;
        if self.first.is_nan() {
            self.first = time;
        }
        let settled = time - self.first >= self.settings.after;
        for i in 0..NZ {
            let reading = measurement[i];
            if reading.is_nan() {
                continue;
            }
            if reading.to_bits() != self.value[i].to_bits() {
                (self.value[i], self.since[i], self.drift[i], self.stuck[i]) = (reading, time, 0.0, false);
                continue;
            }
            if settled {
                self.drift[i] += motion[i];
            }
            let long = time - self.since[i] >= self.settings.after;
            if !self.stuck[i] && long && self.drift[i].abs() > self.limit[i] {
                self.stuck[i] = true;
                self.episodes[i] += 1;
            }
            if self.stuck[i] {
                screened[i] = f64::NAN;
            }
        }
        screened
    }

    /// Whether each channel is stuck now, as bits (channel `i` is bit `i`).
    pub fn stuck_mask(&self) -> u64 {
        self.stuck.iter().enumerate().fold(0, |mask, (i, &s)| mask | (u64::from(s) << i))
    }

    /// Episodes started so far, per channel.
    pub fn episodes(&self) -> [u64; NZ] {
        self.episodes
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{matrix, vector};

    /// Rows 1/64 s apart (exact times), one channel of noise 0.01 (limit 8 × 0.01 = 0.08),
    /// reading frozen from row `from` on while the filter's motion is `speed` per row; returns
    /// the rows found stuck.
    fn stuck_rows(speed: f64, from: usize, rows: usize) -> Vec<usize> {
        let mut monitor = StuckMonitor::<1>::new(StuckDetection::DEFAULT, &matrix![1e-4]);
        (0..rows)
            .filter(|&k| {
                let reading = if k < from { k as f64 } else { 1.0e3 };
                monitor.screen(k as f64 / 64.0, &vector![reading], &vector![speed])[0].is_nan()
            })
            .collect()
    }

    #[test]
    fn a_frozen_reading_is_stuck_once_it_lasted_and_the_motion_exceeds_the_limit() {
        // Frozen at row 50: 0.1 s have passed at row 57, when the drift is 7 × 0.02 > 0.08.
        let found = stuck_rows(0.02, 50, 80);
        assert_eq!(found.first(), Some(&57));
        assert_eq!(found.len(), 23, "stuck to the end");
        // At 0.01 per row the drift passes 0.08 at row 59.
        assert_eq!(stuck_rows(0.01, 50, 80).first(), Some(&59));
        assert!(stuck_rows(0.0005, 50, 200).is_empty(), "a motion within the limit is a resting joint");
    }

    #[test]
    fn motion_counts_only_after_the_warm_up() {
        // Frozen from the first row: motion counts from row 7 (0.109 s) on, so the drift passes
        // 0.08 at row 15, not at row 9.
        assert_eq!(stuck_rows(0.01, 0, 30).first(), Some(&15));
        let mut monitor = StuckMonitor::<1>::new(StuckDetection::DEFAULT, &matrix![1e-4]);
        for k in 0..12 {
            let motion = if k < 7 { 1.0 } else { 0.0 };
            monitor.screen(f64::from(k) / 64.0, &vector![1.0], &vector![motion]);
        }
        assert_eq!(monitor.stuck_mask(), 0, "a large motion within the warm-up is ignored");
    }
}
