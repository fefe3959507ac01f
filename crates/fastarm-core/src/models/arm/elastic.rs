//! The elastic-joint arm in Spong's reduced model (M. W. Spong, "Modeling and control of
//! elastic joint robots", ASME J. Dyn. Sys. Meas. Control 109(4):310-319, 1987),
//! `[docs/rigid_body.md, arm models]`.

use nalgebra::{DMatrix, SMatrix, SVector, Vector3};
use num_dual::{Dual, Dual64};

use super::{
    ElasticJoint, ElasticityTable, JOINT_TORQUE, LINK_ACCELERATION, LINK_DISTURBANCE, LINK_JERK, LINK_POSITION,
    LINK_VELOCITY, MAX_JOINTS, MOTOR_DISTURBANCE, MOTOR_POSITION, MOTOR_TORQUE, MOTOR_VELOCITY, TORQUE_SENSOR, block,
    concatenate, disturbances, leading_states, names_of,
};
use crate::error::{Error, ModelError};
use crate::integrate;
use crate::model::{Disturbance, Model, Outputs, Quantity};
use crate::rigid_body::urdf::Robot;
use crate::rigid_body::{Chain, forward_dynamics, forward_dynamics_derivatives, forward_kinematics, mass_matrix};
use crate::scalar::Real;

/// RK4 sub-steps per period of the arm's highest frequency ([`ElasticArm::max_step`]).
pub const SUBSTEPS_PER_PERIOD: f64 = 20.0;

/// An arm with `N` elastic joints driven by motor torques `τ` (link side). States
/// `x = (q, θ, q̇, θ̇)` (`NX = 4N`: link positions, motor positions reflected to the link side,
/// both velocities), measurements `z = (q, θ, q̇, θ̇, τ_J)` (`NZ = 5N`: link and motor encoders,
/// velocities, joint-torque sensors; a sensor a robot lacks is a missing, NaN, component),
/// outputs `y = (q, q̇, q̈, q⃛, θ, θ̇, τ_J)` (`NY = 7N`). Spong's reduced model (1987, eq. 2.7-2.8):
///
/// ```text
/// M(q) q̈ + C(q, q̇) q̇ + g(q) = τ_J        τ_J = K (θ − q) + D (θ̇ − q̇)
/// B θ̈ + τ_J = τ − b ∘ θ̇ − f_c ∘ tanh(θ̇ / v_c)
/// ```
///
/// so that `q̈ = FD(q, q̇, τ_J)` by the articulated-body algorithm ([RBDA] Table 7.1). The
/// reduction drops the rotors' gyroscopic coupling to the links (their kinetic energy is taken
/// as `½ θ̇ᵀ B θ̇` alone, Spong's assumption that the rotor's angular velocity is due to its own
/// spin only), so `M` is the links' mass matrix and `B` is diagonal and constant.
#[derive(Debug, Clone, PartialEq)]
pub struct ElasticArm<const N: usize, const NX: usize, const NZ: usize, const NY: usize> {
    chain: Chain<N>,
    joints: [ElasticJoint; N],
    names: Vec<String>,
    max_step: f64,
}

impl<const N: usize, const NX: usize, const NZ: usize, const NY: usize> ElasticArm<N, NX, NZ, NY> {
    /// The arm of `chain` with one [`ElasticJoint`] per joint (`K > 0`, `D ≥ 0`, `B > 0`,
    /// frictions `≥ 0`, checked; the error names the joint).
    pub fn new(chain: Chain<N>, joints: [ElasticJoint; N]) -> Result<Self, Error> {
        const {
            assert!(N >= 1 && N <= MAX_JOINTS, "1 to 7 joints");
            assert!(NX == 4 * N && NZ == 5 * N && NY == 7 * N, "NX = 4N, NZ = 5N, NY = 7N");
        }
        let names = names_of(&chain);
        for (joint, name) in joints.iter().zip(&names) {
            super::check_value(name, "stiffness", joint.stiffness, true)?;
            super::check_value(name, "damping", joint.damping, false)?;
            joint.drive.validate(name, true)?;
        }
        let max_step = max_step(&chain, &joints)?;
        Ok(Self { chain, joints, names, max_step })
    }

    /// The arm of a parsed URDF under `gravity` (m/s², base frame) with the elasticity table's
    /// joints ([`ElasticityTable::joints`]).
    pub fn from_robot(robot: &Robot, table: &ElasticityTable, gravity: Vector3<f64>) -> Result<Self, Error> {
        let chain = robot.chain::<N>()?.with_gravity(gravity)?;
        Self::new(chain, table.joints_for::<N>(robot)?)
    }

    /// The chain.
    pub fn chain(&self) -> &Chain<N> {
        &self.chain
    }

    /// The elastic joints, base first.
    pub fn joints(&self) -> &[ElasticJoint; N] {
        &self.joints
    }

    /// The URDF joint names, base first (for [`super::named_columns`]).
    pub fn joint_names(&self) -> &[String] {
        &self.names
    }

    /// The longest RK4 step that resolves the arm's fastest motion: `2π / (20 λ)`, 20 steps
    /// ([`SUBSTEPS_PER_PERIOD`]) per period of the fastest rate `λ`, the largest of the highest
    /// undamped frequency of the springs between links and rotors linearised at `q = 0`
    /// (`ω²` the largest eigenvalue of `K_s v = ω² blockdiag(M(0), B) v`,
    /// `K_s = [K −K; −K K]`), the damping rates `D (1/m + 1/B)` with `m = 1/(M(0)⁻¹)ᵢᵢ` the
    /// inertia a joint drives with the others free, and the rotor friction rates `b / B`.
    pub fn max_step(&self) -> f64 {
        self.max_step
    }

    /// The number of equal RK4 sub-steps that keeps a step of `dt` within [`Self::max_step`]:
    /// `⌈dt / max_step⌉`, at least 1.
    pub fn substeps(&self, dt: f64) -> usize {
        (dt / self.max_step).ceil().max(1.0) as usize
    }

    /// The joint torque `τ_J = K (θ − q) + D (θ̇ − q̇)` of the state.
    pub fn joint_torque<T: Real>(&self, x: &SVector<T, NX>) -> SVector<T, N> {
        SVector::from_fn(|i, _| {
            let joint = &self.joints[i];
            (x[N + i] - x[i]) * joint.stiffness + (x[3 * N + i] - x[2 * N + i]) * joint.damping
        })
    }

    /// `(τ_J, q̈, θ̈)`: the joint torque and the link and motor accelerations.
    pub fn accelerations<T: Real>(
        &self,
        x: &SVector<T, NX>,
        u: &SVector<f64, N>,
    ) -> (SVector<T, N>, SVector<T, N>, SVector<T, N>) {
        let torque = self.joint_torque(x);
        let link = forward_dynamics(&self.chain, &block(x, 0), &block(x, 2 * N), &torque);
        (torque, link, self.motor_accelerations(x, &torque, u))
    }

    /// `θ̈ = B⁻¹ (τ − τ_J − friction(θ̇))`, the rotors' accelerations under the joint torque.
    fn motor_accelerations<T: Real>(
        &self,
        x: &SVector<T, NX>,
        torque: &SVector<T, N>,
        u: &SVector<f64, N>,
    ) -> SVector<T, N> {
        SVector::from_fn(|i, _| {
            let drive = &self.joints[i].drive;
            (-torque[i] - drive.friction(x[3 * N + i]) + u[i]) / drive.rotor_inertia
        })
    }

    /// The link jerk `q⃛ = d q̈ / dt` along `ẋ = f(x, u)` with `u` held: `q̈ = FD(q, q̇, τ_J)`
    /// differentiated in the direction `(q̇, q̈, τ̇_J)`, `τ̇_J = K (θ̇ − q̇) + D (θ̈ − q̈)`, by one
    /// articulated-body pass in dual numbers over `T` (exact, no finite difference).
    pub fn jerk<T: Real>(&self, x: &SVector<T, NX>, u: &SVector<f64, N>) -> SVector<T, N> {
        let (torque, link, motor) = self.accelerations(x, u);
        self.jerk_from(x, &torque, &link, &motor)
    }

    /// [`Self::jerk`] from the state's `(τ_J, q̈, θ̈)`.
    fn jerk_from<T: Real>(
        &self,
        x: &SVector<T, NX>,
        torque: &SVector<T, N>,
        link: &SVector<T, N>,
        motor: &SVector<T, N>,
    ) -> SVector<T, N> {
        let rate = |i: usize| {
            let joint = &self.joints[i];
            (x[3 * N + i] - x[2 * N + i]) * joint.stiffness + (motor[i] - link[i]) * joint.damping
        };
        let q = SVector::<Dual<T>, N>::from_fn(|i, _| Dual::new(x[i], x[2 * N + i]));
        let dq = SVector::<Dual<T>, N>::from_fn(|i, _| Dual::new(x[2 * N + i], link[i]));
        let tau = SVector::<Dual<T>, N>::from_fn(|i, _| Dual::new(torque[i], rate(i)));
        forward_dynamics(&self.chain, &q, &dq, &tau).map(|a| a.eps)
    }

    /// `f(x)`, writing `Df(x) T` to `derivative`: the dynamics and their derivative along the
    /// columns of `tangent`, the
    /// rigid-body part by [`forward_dynamics_derivatives`] and the springs, dampers and rotors
    /// written out: with `∂τ_J = K (T_θ − T_q) + D (T_θ̇ − T_q̇)` (`T_q` the tangent's `q` rows),
    /// `∂q̈ = M⁻¹ (∂τ_J − ∂ID/∂q T_q − ∂ID/∂q̇ T_q̇)` ([`crate::rigid_body::DynamicsDerivatives::along`]) and
    /// `∂θ̈ = −B⁻¹ (∂τ_J + b' T_θ̇)`, `b'` the friction's slope.
    fn derivative_along(
        &self,
        x: &SVector<f64, NX>,
        u: &SVector<f64, N>,
        tangent: &SMatrix<f64, NX, NX>,
        derivative: &mut SMatrix<f64, NX, NX>,
    ) -> SVector<f64, NX> {
        let torque = self.joint_torque(x);
        let links =
            forward_dynamics_derivatives(&self.chain, &block(x, 0), &block(x, 2 * N), &torque, &SVector::zeros());
        let rotors = self.motor_accelerations(x, &torque, u);
        let rows = |family: usize| tangent.fixed_rows::<N>(family * N);
        let torque_rate = SMatrix::<f64, N, NX>::from_fn(|i, j| {
            let joint = &self.joints[i];
            joint.stiffness * (tangent[(N + i, j)] - tangent[(i, j)])
                + joint.damping * (tangent[(3 * N + i, j)] - tangent[(2 * N + i, j)])
        });
        let link = links.along(&rows(0), &rows(2), &torque_rate);
        // One slope and one reciprocal per rotor, not one per tangent column: a `tanh` and a
        // division.
        let slopes: [f64; N] = std::array::from_fn(|i| self.joints[i].drive.friction_slope(x[3 * N + i]));
        let mobilities: [f64; N] = std::array::from_fn(|i| 1.0 / self.joints[i].drive.rotor_inertia);
        let motor = SMatrix::<f64, N, NX>::from_fn(|i, j| {
            -(torque_rate[(i, j)] + slopes[i] * tangent[(3 * N + i, j)]) * mobilities[i]
        });
        derivative.fixed_rows_mut::<N>(0).copy_from(&rows(2));
        derivative.fixed_rows_mut::<N>(N).copy_from(&rows(3));
        derivative.fixed_rows_mut::<N>(2 * N).copy_from(&link);
        derivative.fixed_rows_mut::<N>(3 * N).copy_from(&motor);
        SVector::from_fn(|i, _| match i / N {
            0 | 1 => x[2 * N + i],
            2 => links.acceleration[i - 2 * N],
            _ => rotors[i - 3 * N],
        })
    }

    /// Total energy: link kinetic `½ q̇ᵀ M(q) q̇`, rotor kinetic `½ θ̇ᵀ B θ̇`, spring
    /// `½ (θ − q)ᵀ K (θ − q)` and gravity potential `−Σ mᵢ gᵀ pᵢ` (`pᵢ` body `i`'s centre of
    /// mass in the base frame). Conserved without damping, friction and input.
    pub fn energy(&self, x: &SVector<f64, NX>) -> f64 {
        let (q, dq): (SVector<f64, N>, SVector<f64, N>) = (block(x, 0), block(x, 2 * N));
        let links = 0.5 * dq.dot(&(mass_matrix(&self.chain, &q) * dq));
        let poses = forward_kinematics(&self.chain, &q);
        let gravity = self.chain.gravity();
        let potential: f64 = poses
            .iter()
            .zip(self.chain.joints())
            .map(|(pose, joint)| {
                let centre = pose.rotation * joint.body.center_of_mass + pose.translation;
                -joint.body.mass * gravity.dot(&centre)
            })
            .sum();
        let joints: f64 = (0..N)
            .map(|i| {
                let joint = &self.joints[i];
                let stretch = x[N + i] - x[i];
                0.5 * joint.drive.rotor_inertia * x[3 * N + i].powi(2) + 0.5 * joint.stiffness * stretch * stretch
            })
            .sum();
        links + potential + joints
    }

    /// The disturbances of [`Model::DISTURBANCES`]: a torque on each link, then on each rotor.
    const DISTURBANCE_TABLE: [Disturbance; 2 * MAX_JOINTS] = {
        let links: [Disturbance; MAX_JOINTS] = disturbances(N, &LINK_DISTURBANCE, 2 * N);
        let motors: [Disturbance; MAX_JOINTS] = disturbances(N, &MOTOR_DISTURBANCE, 3 * N);
        let mut out = [links[0]; 2 * MAX_JOINTS];
        let mut i = 0;
        while i < N {
            out[i] = links[i];
            out[N + i] = motors[i];
            i += 1;
        }
        out
    };
}

/// [`ElasticArm::max_step`] of a chain and its joints.
fn max_step<const N: usize>(chain: &Chain<N>, joints: &[ElasticJoint; N]) -> Result<f64, Error> {
    let links = mass_matrix(chain, &SVector::<f64, N>::zeros());
    let singular = || Error::from(ModelError::Numerical("the mass matrix at q = 0 is not positive definite".into()));
    let inverse = links.cholesky().ok_or_else(singular)?.inverse();
    let mut inertia = DMatrix::<f64>::zeros(2 * N, 2 * N);
    let mut stiffness = DMatrix::<f64>::zeros(2 * N, 2 * N);
    let mut rate: f64 = 0.0;
    for i in 0..N {
        for j in 0..N {
            inertia[(i, j)] = links[(i, j)];
        }
        let joint = &joints[i];
        let b = joint.drive.rotor_inertia;
        inertia[(N + i, N + i)] = b;
        let k = joint.stiffness;
        stiffness[(i, i)] = k;
        stiffness[(N + i, N + i)] = k;
        stiffness[(i, N + i)] = -k;
        stiffness[(N + i, i)] = -k;
        rate = rate.max(joint.damping * (inverse[(i, i)] + 1.0 / b)).max(joint.drive.viscous_friction / b);
    }
    // ω² are the eigenvalues of L⁻¹ K_s L⁻ᵀ, inertia = L Lᵀ.
    let factor = inertia.cholesky().ok_or_else(singular)?.l();
    let scaled = factor.solve_lower_triangular(&stiffness).ok_or_else(singular)?;
    let symmetric = factor.solve_lower_triangular(&scaled.transpose()).ok_or_else(singular)?;
    let highest = symmetric.symmetric_eigenvalues().max().max(0.0).sqrt();
    let fastest = rate.max(highest);
    Ok(2.0 * std::f64::consts::PI / (SUBSTEPS_PER_PERIOD * fastest))
}

impl<const N: usize, const NX: usize, const NZ: usize, const NY: usize> Model<NX, N, NZ> for ElasticArm<N, NX, NZ, NY> {
    const NAME: &'static str = "elastic-arm";
    const STATES: [Quantity; NX] = concatenate(N, &[&LINK_POSITION, &MOTOR_POSITION, &LINK_VELOCITY, &MOTOR_VELOCITY]);
    const INPUTS: [Quantity; N] = concatenate(N, &[&MOTOR_TORQUE]);
    const MEASUREMENTS: [Quantity; NZ] =
        concatenate(N, &[&LINK_POSITION, &MOTOR_POSITION, &LINK_VELOCITY, &MOTOR_VELOCITY, &TORQUE_SENSOR]);
    const MEASURED_STATES: [Option<usize>; NZ] = leading_states(4 * N);
    const DISTURBANCES: &'static [Disturbance] = Self::DISTURBANCE_TABLE.split_at(2 * N).0;

    /// [`ElasticArm::substeps`]: at least 20 RK4 steps per period of the fastest mode.
    fn substeps(&self, dt: f64) -> usize {
        ElasticArm::substeps(self, dt)
    }

    /// The RK4 map's exact Jacobian with the rigid-body derivatives analytic
    /// ([`ElasticArm::derivative_along`], [`integrate::tangent_jacobian`]), not in dual numbers
    /// over all `4N` states.
    fn transition_jacobian(
        &self,
        x: &SVector<f64, NX>,
        u: &SVector<f64, N>,
        dt: f64,
    ) -> (SVector<f64, NX>, SMatrix<f64, NX, NX>) {
        integrate::tangent_jacobian(self.substeps(dt), x, dt, |x, tangent, derivative| {
            self.derivative_along(x, u, tangent, derivative)
        })
    }

    fn dynamics<T: Real>(&self, x: &SVector<T, NX>, u: &SVector<f64, N>) -> SVector<T, NX> {
        let (_, link, motor) = self.accelerations(x, u);
        SVector::from_fn(|i, _| match i / N {
            0 | 1 => x[2 * N + i],
            2 => link[i - 2 * N],
            _ => motor[i - 3 * N],
        })
    }

    fn measure<T: Real>(&self, x: &SVector<T, NX>) -> SVector<T, NZ> {
        let torque = self.joint_torque(x);
        SVector::from_fn(|i, _| if i < 4 * N { x[i] } else { torque[i - 4 * N] })
    }
}

impl<const N: usize, const NX: usize, const NZ: usize, const NY: usize> Outputs<NX, N, NY>
    for ElasticArm<N, NX, NZ, NY>
{
    const OUTPUTS: [Quantity; NY] = concatenate(
        N,
        &[
            &LINK_POSITION,
            &LINK_VELOCITY,
            &LINK_ACCELERATION,
            &LINK_JERK,
            &MOTOR_POSITION,
            &MOTOR_VELOCITY,
            &JOINT_TORQUE,
        ],
    );

    /// `(q, q̇, q̈, q⃛, θ, θ̇, τ_J)`, acceleration and jerk exact functions of the state (as the
    /// five-bar's consistent formulation has them), the input held.
    fn outputs<T: Real>(&self, x: &SVector<T, NX>, u: &SVector<f64, N>) -> SVector<T, NY> {
        let (torque, link, motor) = self.accelerations(x, u);
        let jerk = self.jerk_from(x, &torque, &link, &motor);
        SVector::from_fn(|i, _| match i / N {
            0 => x[i],
            1 => x[N + i],
            2 => link[i - 2 * N],
            3 => jerk[i - 3 * N],
            4 => x[i - 3 * N],
            5 => x[i - 2 * N],
            _ => torque[i - 6 * N],
        })
    }

    /// The outputs and their exact Jacobian without nested dual numbers. With `f(x)` the
    /// dynamics and `g = ∂q̈/∂x` (the link rows of `Df`), the jerk is `q⃛ = g f`, so
    /// `∂q⃛/∂x = ġ + g Df` by the symmetry of second derivatives, where `ġ` is the rate of `g`
    /// along the flow: one pass of [`forward_dynamics_derivatives`] in a dual number seeded with
    /// `(q̇, q̈, τ̇_J)` gives `ġ` and `q⃛` together.
    fn output_jacobian(&self, x: &SVector<f64, NX>, u: &SVector<f64, N>) -> (SVector<f64, NY>, SMatrix<f64, NY, NX>) {
        let mut flow = SMatrix::<f64, NX, NX>::zeros();
        let rate = self.derivative_along(x, u, &SMatrix::identity(), &mut flow);
        let torque = self.joint_torque(x);
        let torque_rate = self.joint_torque(&rate);
        let seeded = |value: &SVector<f64, N>, direction: &SVector<f64, N>| {
            SVector::<Dual64, N>::from_fn(|i, _| Dual64::new(value[i], direction[i]))
        };
        let (q, dq, ddq): (SVector<f64, N>, SVector<f64, N>, SVector<f64, N>) =
            (block(x, 0), block(x, 2 * N), block(&rate, 2 * N));
        let links = forward_dynamics_derivatives(
            &self.chain,
            &seeded(&q, &dq),
            &seeded(&dq, &ddq),
            &seeded(&torque, &torque_rate),
            &SVector::zeros(),
        );
        let (by_position, by_velocity) = (links.by_position(), links.by_velocity());
        let moving = SMatrix::<f64, N, NX>::from_fn(|i, j| {
            let (block, k) = (j / N, j % N);
            let joint = &self.joints[k];
            let inverse = links.by_torque[(i, k)].eps;
            match block {
                0 => by_position[(i, k)].eps - inverse * joint.stiffness,
                1 => inverse * joint.stiffness,
                2 => by_velocity[(i, k)].eps - inverse * joint.damping,
                _ => inverse * joint.damping,
            }
        });
        let jerk_rows = moving + flow.fixed_rows::<N>(2 * N) * flow;
        let mut sensitivity = SMatrix::<f64, NY, NX>::zeros();
        for i in 0..N {
            let joint = &self.joints[i];
            sensitivity[(i, i)] = 1.0;
            sensitivity[(N + i, 2 * N + i)] = 1.0;
            sensitivity[(4 * N + i, N + i)] = 1.0;
            sensitivity[(5 * N + i, 3 * N + i)] = 1.0;
            for (column, value) in [(i, -joint.stiffness), (N + i, joint.stiffness)] {
                sensitivity[(6 * N + i, column)] = value;
            }
            for (column, value) in [(2 * N + i, -joint.damping), (3 * N + i, joint.damping)] {
                sensitivity[(6 * N + i, column)] = value;
            }
        }
        sensitivity.fixed_rows_mut::<N>(2 * N).copy_from(&flow.fixed_rows::<N>(2 * N));
        sensitivity.fixed_rows_mut::<N>(3 * N).copy_from(&jerk_rows);
        let jerk = links.acceleration.map(|a| a.eps);
        let outputs = SVector::from_fn(|i, _| match i / N {
            0 => x[i],
            1 => x[N + i],
            2 => rate[i],
            3 => jerk[i - 3 * N],
            4 => x[i - 3 * N],
            5 => x[i - 2 * N],
            _ => torque[i - 6 * N],
        });
        (outputs, sensitivity)
    }
}
