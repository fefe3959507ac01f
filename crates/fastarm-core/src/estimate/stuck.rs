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
    /// 0.1 s (7 rows at the paper's 14 ms, 100 at 1 kHz) and 5 standard deviations.
    pub const DEFAULT: StuckDetection = StuckDetection { after: 0.1, threshold: 5.0 };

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
        }
    }

    /// The measurement of the row at `time` with every stuck channel made missing (NaN),
    /// updating the channels' state: `motion` is how far the time update into this row moved
    /// each predicted reading.
    pub fn screen(&mut self, time: f64, measurement: &SVector<f64, NZ>, motion: &SVector<f64, NZ>) -> SVector<f64, NZ> {
        let mut screened = *measurement;
        for i in 0..NZ {
            let reading = measurement[i];
            if reading.is_nan() {
                continue;
            }
            if reading.to_bits() != self.value[i].to_bits() {
                (self.value[i], self.since[i], self.drift[i], self.stuck[i]) = (reading, time, 0.0, false);
                continue;
            }
            self.drift[i] += motion[i];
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
    pub fn stuck_mask(&self) -> u32 {
        self.stuck.iter().enumerate().fold(0, |mask, (i, &s)| mask | (u32::from(s) << i))
    }

    /// Episodes started so far, per channel.
    pub fn episodes(&self) -> [u64; NZ] {
        self.episodes
    }
}
