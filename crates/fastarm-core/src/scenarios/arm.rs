//! Default filter settings of an arm from its URDF `[docs/rigid_body.md, default settings]`:
//! a rule in the robot's own units, since no paper states them.
//!
//! - R: a 16-bit encoder's quantisation, `(2π / 2¹⁶)² / 12`, for link and motor encoders;
//!   [`VELOCITY_STD`] for velocity sensors, [`TORQUE_SENSOR_STD`] for joint-torque sensors.
//! - Q, a density per second ([`PROCESS_NOISE_PERIOD`] = 1 s, so a step of Δt adds `Q Δt`):
//!   white accelerations of density [`ACCELERATION_DENSITY`] on every link and rotor velocity;
//!   on the rigid arm's torque disturbance `d_i` a random walk of density
//!   `(M_ii(0) + B_i)² ·` [`DISTURBANCE_JERK_DENSITY`], the torque of a random walk in
//!   acceleration through the joint's own inertia.
//! - P0: [`POSITION_STD`] on positions, [`VELOCITY_PRIOR_STD`] on velocities, and on `d_i`
//!   the torque `(M_ii(0) + B_i) ·` [`DISTURBANCE_PRIOR_ACCELERATION`].
//!
//! R from the log itself ([`reading_variance`], [`AnyArm::measurement_noise`]): where a log is
//! at hand, each measured channel's reading variance comes from its own data (the rounding of
//! its quantisation step, or the noise in its third differences), so that a 12-bit encoder is
//! not filtered as a 16-bit one; the constants above remain for the channels the rule cannot
//! read. `fastarm tune` learns Q and R from a log instead (`crate::estimate::tuning`).

use nalgebra::{SMatrix, SVector};

use crate::error::{DataError, Error};
use crate::estimate::FilterSettings;
use crate::models::arm::{AnyArm, ElasticArm, RigidArm, arm_dispatch};
use crate::rigid_body::mass_matrix;

/// The period (s) the default Q is the noise of: Q is a density per second.
pub const PROCESS_NOISE_PERIOD: f64 = 1.0;
/// Standard deviation of one encoder reading: a 16-bit count over a turn, uniform rounding.
pub const ENCODER_STD: f64 = std::f64::consts::TAU / 65536.0 / 3.464_101_615_137_754_5;
/// Standard deviation of a velocity sensor's reading (rad/s).
pub const VELOCITY_STD: f64 = 0.01;
/// Standard deviation of a joint-torque sensor's reading (N m).
pub const TORQUE_SENSOR_STD: f64 = 0.1;
/// Density of the unmodelled acceleration on each link and rotor ((rad/s²)² per Hz): a
/// velocity random walk of 1 mrad/s per √s, the model taken as right (a simulated log, or a
/// URDF and table identified from data). The accuracy on simulated logs falls monotonically as
/// Q grows (docs/rigid_body.md, default settings); a real arm's rough model wants Q learned.
pub const ACCELERATION_DENSITY: f64 = 1e-6;
/// Density of the random walk in acceleration behind a rigid arm's torque disturbance
/// ((rad/s³)² per Hz, 0.1 rad/s² per √s), scaled to torque by the joint's inertia.
pub const DISTURBANCE_JERK_DENSITY: f64 = 1e-2;
/// P0's standard deviation of a position (rad).
pub const POSITION_STD: f64 = 0.01;
/// P0's standard deviation of a velocity (rad/s).
pub const VELOCITY_PRIOR_STD: f64 = 0.1;
/// P0's standard deviation of a torque disturbance, as an acceleration of its joint (rad/s²).
pub const DISTURBANCE_PRIOR_ACCELERATION: f64 = 1.0;

/// An arm model's default settings (the rule of this module).
pub trait ArmDefaults<const NX: usize, const NZ: usize> {
    /// x̂₀ = 0 (the estimator replaces the measured states by the first row's), P0, Q, R.
    fn default_settings(&self) -> FilterSettings<NX, NZ>;
}

fn settings<const NX: usize, const NZ: usize>(
    initial: SVector<f64, NX>,
    process: SVector<f64, NX>,
    measurement: SVector<f64, NZ>,
) -> FilterSettings<NX, NZ> {
    FilterSettings::new(
        SVector::zeros(),
        SMatrix::from_diagonal(&initial),
        SMatrix::from_diagonal(&process),
        SMatrix::from_diagonal(&measurement),
    )
    .with_process_noise_period(Some(PROCESS_NOISE_PERIOD))
}

impl<const N: usize, const NX: usize, const NZ: usize, const NY: usize> ArmDefaults<NX, NZ>
    for RigidArm<N, NX, NZ, NY>
{
    fn default_settings(&self) -> FilterSettings<NX, NZ> {
        let links = mass_matrix(self.chain(), &SVector::<f64, N>::zeros());
        let inertia = |i: usize| links[(i, i)] + self.drives()[i].rotor_inertia;
        let initial = SVector::from_fn(|i, _| match i / N {
            0 => POSITION_STD.powi(2),
            1 => VELOCITY_PRIOR_STD.powi(2),
            _ => (inertia(i - 2 * N) * DISTURBANCE_PRIOR_ACCELERATION).powi(2),
        });
        let process = SVector::from_fn(|i, _| match i / N {
            0 => 0.0,
            1 => ACCELERATION_DENSITY,
            _ => inertia(i - 2 * N).powi(2) * DISTURBANCE_JERK_DENSITY,
        });
        let measurement = SVector::from_fn(|i, _| if i < N { ENCODER_STD.powi(2) } else { VELOCITY_STD.powi(2) });
        settings(initial, process, measurement)
    }
}

impl<const N: usize, const NX: usize, const NZ: usize, const NY: usize> ArmDefaults<NX, NZ>
    for ElasticArm<N, NX, NZ, NY>
{
    fn default_settings(&self) -> FilterSettings<NX, NZ> {
        let initial =
            SVector::from_fn(|i, _| if i < 2 * N { POSITION_STD.powi(2) } else { VELOCITY_PRIOR_STD.powi(2) });
        let process = SVector::from_fn(|i, _| if i < 2 * N { 0.0 } else { ACCELERATION_DENSITY });
        let measurement = SVector::from_fn(|i, _| match i / N {
            0 | 1 => ENCODER_STD.powi(2),
            2 | 3 => VELOCITY_STD.powi(2),
            _ => TORQUE_SENSOR_STD.powi(2),
        });
        settings(initial, process, measurement)
    }
}

/// The fewest readings [`reading_variance`] reads a channel from.
pub const MINIMUM_READINGS: usize = 20;

/// The variance of one reading of a channel, from its own samples (NaN = missing, skipped), or
/// `None` when the channel has fewer than [`MINIMUM_READINGS`] or does not move:
///
/// - quantised: when the smallest non-zero step `δ` between consecutive readings divides at
///   least 99 % of the steps (to 1e-3 of `δ`), the readings are counts of `δ`, and a count's
///   rounding has variance `δ² / 12`;
/// - otherwise, white noise of variance `σ²` gives third differences
///   `z_{k+3} − 3 z_{k+2} + 3 z_{k+1} − z_k` of variance `20 σ²`, while a smooth motion's are
///   `q⃛ Δt³`, far smaller at an encoder's rates: `σ² = (1.4826 MAD)² / 20` of the third
///   differences (the median absolute deviation, robust to a few jumps).
pub fn reading_variance(values: &[f64]) -> Option<f64> {
    let steps: Vec<f64> = values.windows(2).map(|w| w[1] - w[0]).filter(|d| d.is_finite()).collect();
    if steps.len() + 1 < MINIMUM_READINGS {
        return None;
    }
    let scale = values.iter().filter(|v| v.is_finite()).fold(0.0_f64, |m, v| m.max(v.abs())).max(1e-300);
    let moving: Vec<f64> = steps.iter().map(|d| d.abs()).filter(|d| *d > 1e-12 * scale).collect();
    let smallest = moving.iter().copied().fold(f64::INFINITY, f64::min);
    if moving.len() < MINIMUM_READINGS {
        return None;
    }
    let counted = moving.iter().filter(|d| ((*d / smallest) - (*d / smallest).round()).abs() < 1e-3).count();
    if counted as f64 >= 0.99 * moving.len() as f64 {
        return Some(smallest * smallest / 12.0);
    }
    let mut third: Vec<f64> =
        values.windows(4).map(|w| w[3] - 3.0 * w[2] + 3.0 * w[1] - w[0]).filter(|e| e.is_finite()).collect();
    let centre = median(&mut third)?;
    let mut deviations: Vec<f64> = third.iter().map(|e| (e - centre).abs()).collect();
    let spread = 1.4826 * median(&mut deviations)?;
    (spread > 0.0).then(|| spread * spread / 20.0)
}

fn median(values: &mut [f64]) -> Option<f64> {
    if values.is_empty() {
        return None;
    }
    let middle = values.len() / 2;
    let (_, value, _) = values.select_nth_unstable_by(middle, f64::total_cmp);
    Some(*value)
}

impl AnyArm {
    /// The default R with each channel's variance read from a log where [`reading_variance`]
    /// can (`measurements`: rows of the model's measurement vector, row-major, NaN = missing),
    /// row-major `NZ × NZ`, diagonal.
    ///
    /// # Errors
    /// [`DataError::Input`] if `measurements` is not a whole number of rows.
    pub fn measurement_noise(&self, measurements: &[f64]) -> Result<Vec<f64>, Error> {
        arm_dispatch!(self, model, [N, NX, NZ, NY, S, L, SA] => {
            if measurements.len() % NZ != 0 {
                return Err(DataError::Input(format!(
                    "{} measurement values are not rows of {NZ} (the arm's measurements)",
                    measurements.len()
                ))
                .into());
            }
            let mut noise = model.default_settings().measurement_noise;
            for channel in 0..NZ {
                let column: Vec<f64> = measurements.iter().skip(channel).step_by(NZ).copied().collect();
                if let Some(variance) = reading_variance(&column) {
                    noise[(channel, channel)] = variance;
                }
            }
            Ok(noise.as_slice().to_vec())
        })
    }
}

#[cfg(test)]
mod tests {
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, StandardNormal};

    use super::*;

    #[test]
    fn a_quantised_channel_gives_its_rounding_and_a_noisy_one_its_noise() {
        let count = std::f64::consts::TAU / 4096.0;
        let motion = |k: usize| 0.3 * (k as f64 * 1e-3 * std::f64::consts::TAU * 0.3).sin();
        let quantised: Vec<f64> = (0..3000).map(|k| (motion(k) / count).round() * count).collect();
        let variance = reading_variance(&quantised).unwrap();
        assert!((variance / (count * count / 12.0) - 1.0).abs() < 1e-9, "{variance:e}");
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let sigma = 1e-3;
        let noisy = (0..3000)
            .map(|k| {
                let draw: f64 = StandardNormal.sample(&mut rng);
                motion(k) + sigma * draw
            })
            .collect::<Vec<f64>>();
        let variance = reading_variance(&noisy).unwrap();
        assert!((variance.sqrt() / sigma - 1.0).abs() < 0.2, "σ = {:e}", variance.sqrt());
        assert_eq!(reading_variance(&[0.5; 100]), None);
        assert_eq!(reading_variance(&quantised[..10]), None);
    }
}
