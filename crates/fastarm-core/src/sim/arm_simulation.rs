//! Simulated logs of an arm from its URDF (`fastarm simulate robot`,
//! `[docs/rigid_body.md, simulated logs]`): the arm tracks a reference under a built-in
//! controller, sampled at a fixed period, its sensors quantised or noisy and seeded.
//!
//! At every sample `t_k = k T` the sensors read the state, the controller computes the torque
//! from the reference at `t_k` and the true state (the controller exists to make a motion to
//! estimate, not to be studied), and the torque is held over `[t_k, t_{k+1})` while RK4
//! integrates the arm (4 sub-steps per sample for a rigid arm, the elastic arm's own rule
//! [`ElasticArm::max_step`] and at least 4 for an elastic one).
//!
//! Controllers, with `ω = 2π` [`ArmSimulation::bandwidth`] and `m_i = M_ii(0) + B_i` the
//! inertia joint `i` drives:
//! - rigid: computed torque on the arm's own model, `a = q̈_d + ω² (q_d − q) + 2ω (q̇_d − q̇)`,
//!   `τ = M(q) a + C(q, q̇) q̇ + g(q) + B a + friction(q̇)`;
//! - elastic: a motor PD with the static feed-forward (P. Tomei, "A simple PD controller for
//!   robots with elastic joints", IEEE Trans. Automatic Control 36(10), 1991), `θ_d = q_d + K⁻¹ g(q_d)`,
//!   `τ = g(q_d) + m_i ω² (θ_d − θ) + 2 m_i ω (q̇_d − θ̇)`.
//!
//! The arm starts on the reference at rest in its springs' static equilibrium: `q = q_d(0)`,
//! `q̇ = q̇_d(0)`, `θ = θ_d(0)`, `θ̇ = q̇_d(0)`.

use nalgebra::SVector;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use crate::error::{Error, ModelError};
use crate::integrate::ReferenceIntegrator;
use crate::model::{Model, Outputs};
use crate::models::arm::{AnyArm, ElasticArm, RigidArm, arm_dispatch};
use crate::rigid_body::{gravity_torque, inverse_dynamics, mass_matrix};
use crate::sim::quantization::EncoderQuantization;
use crate::trajectory::smooth::{Sine, SmoothReference, SmoothTrajectory};
use crate::trajectory::spline::QuinticSpline;

/// The default sine: every joint [`SINE_AMPLITUDE`] rad at [`SINE_FREQUENCY`] Hz about the
/// middle of its limits (0 where it has none), joint `i` of `N` phase-shifted by `2π i / N`.
pub const SINE_AMPLITUDE: f64 = 0.3;
/// The default sine's frequency (Hz).
pub const SINE_FREQUENCY: f64 = 0.3;
/// Knot spacing (s) of the spline fitted to a reference given as samples.
pub const KNOT_SPACING: f64 = 0.05;
/// The built-in controller's default bandwidth (Hz).
pub const BANDWIDTH: f64 = 5.0;
/// The fewest RK4 sub-steps per sample.
const SUBSTEPS: f64 = 4.0;

/// The joints' reference.
#[derive(Debug, Clone, PartialEq)]
pub enum ArmReference {
    /// The default sine ([`SINE_AMPLITUDE`], [`SINE_FREQUENCY`]).
    Sine,
    /// Joint positions sampled at `times` (row-major, one row of `N` per time), fitted by a
    /// quintic spline ([`QuinticSpline::fit`], knots every [`KNOT_SPACING`] s) and held at
    /// its ends.
    Samples {
        /// Sample times (s), increasing.
        times: Vec<f64>,
        /// Positions (rad or m), `times.len()` rows of `N`.
        positions: Vec<f64>,
    },
}

/// The sensors of a simulated log; a sensor that is off gives no column.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmSensors {
    /// Counts per turn of the link encoders (`None`: no link encoders).
    pub link_counts: Option<f64>,
    /// Counts per turn of the motor encoders, on the link side (elastic arms only).
    pub motor_counts: Option<f64>,
    /// Standard deviation of the link and motor velocity sensors (rad/s; `None`: none).
    pub velocity_std: Option<f64>,
    /// Standard deviation of the joint-torque sensors (N m; elastic arms only; `None`: none).
    pub torque_std: Option<f64>,
    /// Seed of the sensors' noise.
    pub seed: u64,
}

impl Default for ArmSensors {
    /// 16-bit link and motor encoders, no velocity or torque sensors, seed 0.
    fn default() -> Self {
        Self { link_counts: Some(65536.0), motor_counts: Some(65536.0), velocity_std: None, torque_std: None, seed: 0 }
    }
}

/// A simulation's settings.
#[derive(Debug, Clone, PartialEq)]
pub struct ArmSimulation {
    /// The reference.
    pub reference: ArmReference,
    /// Duration (s): rows at `0, T, 2T, …` up to it.
    pub duration: f64,
    /// Sample period `T` (s).
    pub period: f64,
    /// The built-in controller's bandwidth (Hz).
    pub bandwidth: f64,
    /// The sensors.
    pub sensors: ArmSensors,
}

impl Default for ArmSimulation {
    /// The sine for 10 s at 1 kHz, [`BANDWIDTH`], the default sensors.
    fn default() -> Self {
        Self {
            reference: ArmReference::Sine,
            duration: 10.0,
            period: 1e-3,
            bandwidth: BANDWIDTH,
            sensors: ArmSensors::default(),
        }
    }
}

/// A simulated log: named columns, row-major values.
#[derive(Debug, Clone, PartialEq)]
pub struct ArmLog {
    /// The column names: `t`, the measurements, `tau_<joint>`, then the truth.
    pub columns: Vec<String>,
    /// `rows × columns.len()` values, row-major.
    pub values: Vec<f64>,
}

impl ArmSimulation {
    fn validate(&self) -> Result<(), Error> {
        let checks = [("duration", self.duration), ("period", self.period), ("bandwidth", self.bandwidth)];
        for (name, value) in checks {
            if !(value.is_finite() && value > 0.0) {
                return Err(
                    ModelError::Input(format!("simulation {name} = {value}: must be a finite number > 0")).into()
                );
            }
        }
        if self.period > self.duration {
            return Err(ModelError::Input(format!(
                "simulation period = {} s is longer than its duration = {} s",
                self.period, self.duration
            ))
            .into());
        }
        let sensors = &self.sensors;
        for (name, value) in [
            ("link encoder counts", sensors.link_counts),
            ("motor encoder counts", sensors.motor_counts),
            ("velocity sensor std", sensors.velocity_std),
            ("torque sensor std", sensors.torque_std),
        ] {
            if let Some(value) = value.filter(|v| !(v.is_finite() && *v > 0.0)) {
                return Err(ModelError::Input(format!("{name} = {value}: must be a finite number > 0")).into());
            }
        }
        Ok(())
    }

    /// The log of `arm` tracking the reference.
    ///
    /// # Errors
    /// Invalid settings (naming the quantity), a reference of the wrong width or with bad
    /// samples, and a state that stops being finite (the arm went unstable).
    pub fn run(&self, arm: &AnyArm) -> Result<ArmLog, Error> {
        self.validate()?;
        arm_dispatch!(arm, model, [N, NX, NZ, NY, S, L, SA] => simulate::<_, N, NX, NZ, NY>(&**model, self))
    }
}

/// What the simulation needs of an arm model beyond [`Model`] and [`Outputs`].
trait SimulatedArm<const N: usize, const NX: usize, const NZ: usize, const NY: usize>:
    Model<NX, N, NZ> + Outputs<NX, N, NY>
{
    /// The longest RK4 sub-step.
    fn max_step(&self, period: f64) -> f64;
    /// The state on the reference, at rest in the springs.
    fn start(&self, reference: &SmoothReference<N>) -> SVector<f64, NX>;
    /// The controller's torque.
    fn control(&self, x: &SVector<f64, NX>, reference: &SmoothReference<N>, gains: &Gains<N>) -> SVector<f64, N>;
    /// The measured families of the log (`q`, `dq`, …, as in [`Model::MEASUREMENTS`]) that
    /// the sensors give, with the state or measurement index of each family's first joint
    /// and how it is read.
    fn readings(&self, sensors: &ArmSensors) -> Vec<Reading>;
    /// The truth columns' families and, for each, the first output index.
    const TRUTH: &'static [(&'static str, usize)];
    /// The chain.
    fn arm_chain(&self) -> &crate::rigid_body::Chain<N>;
    /// Joint `joint`'s rotor inertia `B_i` (link side).
    fn rotor_inertia(&self, joint: usize) -> f64;
    /// The URDF joint names.
    fn names(&self) -> &[String];
}

/// How one family of measurements is read.
#[derive(Debug, Clone, Copy)]
enum Sensor {
    Encoder(f64),
    Noisy(f64),
}

/// A measured family: its measurement index (of joint 1) and its sensor.
#[derive(Debug, Clone, Copy)]
struct Reading {
    measurement: usize,
    sensor: Sensor,
}

/// Stiffness `ω²` and damping `2ω` per unit inertia, and each joint's inertia `m_i`.
struct Gains<const N: usize> {
    stiffness: f64,
    damping: f64,
    inertia: SVector<f64, N>,
}

fn readings(families: &[(usize, Option<Sensor>)]) -> Vec<Reading> {
    families.iter().filter_map(|&(measurement, sensor)| Some(Reading { measurement, sensor: sensor? })).collect()
}

impl<const N: usize, const NX: usize, const NZ: usize, const NY: usize> SimulatedArm<N, NX, NZ, NY>
    for RigidArm<N, NX, NZ, NY>
{
    const TRUTH: &'static [(&'static str, usize)] = &[("q", 0), ("dq", N), ("ddq", 2 * N)];

    fn max_step(&self, period: f64) -> f64 {
        period / SUBSTEPS
    }

    fn start(&self, reference: &SmoothReference<N>) -> SVector<f64, NX> {
        SVector::from_fn(|i, _| if i < 2 * N { reference.derivatives[i / N][i % N] } else { 0.0 })
    }

    fn control(&self, x: &SVector<f64, NX>, reference: &SmoothReference<N>, gains: &Gains<N>) -> SVector<f64, N> {
        let [q_d, dq_d, ddq_d, ..] = &reference.derivatives;
        let (q, dq) = (SVector::<f64, N>::from_fn(|i, _| x[i]), SVector::<f64, N>::from_fn(|i, _| x[N + i]));
        let command = ddq_d + (q_d - q) * gains.stiffness + (dq_d - dq) * gains.damping;
        let drives = self.drives();
        inverse_dynamics(self.chain(), &q, &dq, &command)
            + SVector::from_fn(|i, _| drives[i].rotor_inertia * command[i] + drives[i].friction(dq[i]))
    }

    fn readings(&self, sensors: &ArmSensors) -> Vec<Reading> {
        readings(&[(0, sensors.link_counts.map(Sensor::Encoder)), (N, sensors.velocity_std.map(Sensor::Noisy))])
    }

    fn arm_chain(&self) -> &crate::rigid_body::Chain<N> {
        self.chain()
    }

    fn rotor_inertia(&self, joint: usize) -> f64 {
        self.drives()[joint].rotor_inertia
    }

    fn names(&self) -> &[String] {
        self.joint_names()
    }
}

impl<const N: usize, const NX: usize, const NZ: usize, const NY: usize> SimulatedArm<N, NX, NZ, NY>
    for ElasticArm<N, NX, NZ, NY>
{
    const TRUTH: &'static [(&'static str, usize)] =
        &[("q", 0), ("dq", N), ("ddq", 2 * N), ("dddq", 3 * N), ("q_m", 4 * N), ("dq_m", 5 * N)];

    fn max_step(&self, period: f64) -> f64 {
        ElasticArm::max_step(self).min(period / SUBSTEPS)
    }

    fn start(&self, reference: &SmoothReference<N>) -> SVector<f64, NX> {
        let motor = self.motor_reference(&reference.derivatives[0]);
        SVector::from_fn(|i, _| match i / N {
            0 => reference.derivatives[0][i],
            1 => motor[i - N],
            _ => reference.derivatives[1][i % N],
        })
    }

    fn control(&self, x: &SVector<f64, NX>, reference: &SmoothReference<N>, gains: &Gains<N>) -> SVector<f64, N> {
        let [q_d, dq_d, ..] = &reference.derivatives;
        let motor = self.motor_reference(q_d);
        let gravity = gravity_torque(self.chain(), q_d);
        SVector::from_fn(|i, _| {
            gravity[i]
                + gains.inertia[i]
                    * (gains.stiffness * (motor[i] - x[N + i]) + gains.damping * (dq_d[i] - x[3 * N + i]))
        })
    }

    fn readings(&self, sensors: &ArmSensors) -> Vec<Reading> {
        let velocity = sensors.velocity_std.map(Sensor::Noisy);
        readings(&[
            (0, sensors.link_counts.map(Sensor::Encoder)),
            (N, sensors.motor_counts.map(Sensor::Encoder)),
            (2 * N, velocity),
            (3 * N, velocity),
            (4 * N, sensors.torque_std.map(Sensor::Noisy)),
        ])
    }

    fn arm_chain(&self) -> &crate::rigid_body::Chain<N> {
        self.chain()
    }

    fn rotor_inertia(&self, joint: usize) -> f64 {
        self.joints()[joint].drive.rotor_inertia
    }

    fn names(&self) -> &[String] {
        self.joint_names()
    }
}

impl<const N: usize, const NX: usize, const NZ: usize, const NY: usize> ElasticArm<N, NX, NZ, NY> {
    /// `θ_d = q_d + K⁻¹ g(q_d)`: the motor position that holds `q_d` against gravity.
    fn motor_reference(&self, q_d: &SVector<f64, N>) -> SVector<f64, N> {
        let gravity = gravity_torque(self.chain(), q_d);
        SVector::from_fn(|i, _| q_d[i] + gravity[i] / self.joints()[i].stiffness)
    }
}

/// The reference of `settings` for `N` joints of `arm`.
fn reference<const N: usize>(
    settings: &ArmSimulation,
    limits: impl Fn(usize) -> f64,
) -> Result<Box<dyn SmoothTrajectory<N>>, Error> {
    match &settings.reference {
        ArmReference::Sine => {
            let sine = Sine::new(
                SVector::from_fn(|i, _| limits(i)),
                SVector::repeat(SINE_AMPLITUDE),
                SVector::repeat(SINE_FREQUENCY),
            )?
            .with_phases(SVector::from_fn(|i, _| std::f64::consts::TAU * i as f64 / N as f64));
            Ok(Box::new(sine))
        }
        ArmReference::Samples { times, positions } => {
            if positions.len() != times.len() * N {
                return Err(ModelError::Input(format!(
                    "the reference has {} positions for {} times: {N} joints need {}",
                    positions.len(),
                    times.len(),
                    times.len() * N
                ))
                .into());
            }
            let rows: Vec<SVector<f64, N>> = positions.chunks_exact(N).map(SVector::from_column_slice).collect();
            Ok(Box::new(QuinticSpline::fit(times, &rows, KNOT_SPACING)?))
        }
    }
}

fn simulate<A, const N: usize, const NX: usize, const NZ: usize, const NY: usize>(
    arm: &A,
    settings: &ArmSimulation,
) -> Result<ArmLog, Error>
where
    A: SimulatedArm<N, NX, NZ, NY>,
{
    let chain = arm.arm_chain();
    let middle = |i: usize| chain.joints()[i].limits.map_or(0.0, |l| 0.5 * (l.lower + l.upper));
    let trajectory = reference::<N>(settings, middle)?;
    let links = mass_matrix(chain, &SVector::<f64, N>::zeros());
    let omega = std::f64::consts::TAU * settings.bandwidth;
    let gains = Gains {
        stiffness: omega * omega,
        damping: 2.0 * omega,
        inertia: SVector::from_fn(|i, _| links[(i, i)] + arm.rotor_inertia(i)),
    };
    let integrator = ReferenceIntegrator::new(arm.max_step(settings.period))?;
    let readings = arm.readings(&settings.sensors);
    let columns = columns::<A, N, NX, NZ, NY>(arm.names(), &readings);
    let rows =
        crate::sim::check_sample_count("the simulation", (settings.duration / settings.period + 1e-9).floor() + 1.0)?;
    let mut values = Vec::with_capacity(rows * columns.len());
    let mut rng = ChaCha8Rng::seed_from_u64(settings.sensors.seed);
    let mut x = arm.start(&trajectory.evaluate(0.0)?);
    for k in 0..rows {
        let t = k as f64 * settings.period;
        let reference = trajectory.evaluate(t)?;
        let u = arm.control(&x, &reference, &gains);
        if !(x.iter().chain(u.iter()).all(|v| v.is_finite())) {
            return Err(ModelError::Numerical(format!(
                "the simulated arm's state is not finite at t = {t} s: lower the controller bandwidth"
            ))
            .into());
        }
        values.push(t);
        let z = arm.measure(&x);
        for reading in &readings {
            for i in 0..N {
                let value = z[reading.measurement + i];
                values.push(match reading.sensor {
                    Sensor::Encoder(counts) => EncoderQuantization::new(counts, 1.0)?.quantize(value),
                    Sensor::Noisy(std) => value + Normal::new(0.0, std).map_err(noise_error)?.sample(&mut rng),
                });
            }
        }
        values.extend(u.iter());
        let y = arm.outputs(&x, &u);
        for &(_, first) in A::TRUTH {
            values.extend((0..N).map(|i| y[first + i]));
        }
        x = integrator.advance(arm, &x, &u, settings.period);
    }
    Ok(ArmLog { columns, values })
}

fn noise_error(error: rand_distr::NormalError) -> Error {
    ModelError::Input(format!("sensor noise: {error}")).into()
}

/// `t`, the measured columns (the model's measurement names), `tau_<joint>`, `true_<…>`.
fn columns<A, const N: usize, const NX: usize, const NZ: usize, const NY: usize>(
    names: &[String],
    readings: &[Reading],
) -> Vec<String>
where
    A: SimulatedArm<N, NX, NZ, NY>,
{
    let measured = readings.iter().flat_map(|reading| {
        (0..N).map(move |i| {
            let family = A::MEASUREMENTS[reading.measurement + i].name.rsplit_once('_').map_or("", |(f, _)| f);
            format!("{family}_{}", names[i])
        })
    });
    let inputs = names.iter().map(|name| format!("tau_{name}"));
    let truth = A::TRUTH.iter().flat_map(|(family, _)| names.iter().map(move |name| format!("true_{family}_{name}")));
    std::iter::once("t".to_owned()).chain(measured).chain(inputs).chain(truth).collect()
}
