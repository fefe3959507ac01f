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
//! `fastarm tune` learns Q and R from a log instead (`crate::estimate::tuning`).

use nalgebra::{SMatrix, SVector};

use crate::estimate::FilterSettings;
use crate::models::arm::{ElasticArm, RigidArm};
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
