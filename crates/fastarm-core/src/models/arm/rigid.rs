//! The rigid arm: the chain's rigid-body dynamics with armature, friction and, optionally, a
//! torque-disturbance state per joint `[docs/rigid_body.md, arm models]`.

use nalgebra::{SMatrix, SVector, Vector3};

use super::{
    DISTURBANCE_WALK, Drive, JOINT_TORQUE, LINK_ACCELERATION, LINK_DISTURBANCE, LINK_POSITION, LINK_VELOCITY,
    MAX_JOINTS, MOTOR_TORQUE, TORQUE_DISTURBANCE, block, concatenate, disturbances, leading_states, names_of,
    solve_spd,
};
use crate::error::Error;
use crate::integrate;
use crate::model::{Disturbance, Model, Outputs, Quantity};
use crate::rigid_body::urdf::Robot;
use crate::rigid_body::{Chain, forward_dynamics, forward_dynamics_derivatives, inverse_dynamics, mass_matrix};
use crate::scalar::Real;

/// A rigid serial arm with `N` joints driven by motor torques `τ` (link side), states
/// `x = (q, q̇)` (`NX = 2N`) or `x = (q, q̇, d)` (`NX = 3N`, the default of the aliases
/// [`super::RigidArm2`] ..), measurements `z = (q, q̇)` (`NZ = 2N`), outputs
/// `y = (q, q̇, q̈, τ_J[, d])` (`NY = NX + 2N`):
///
/// ```text
/// (M(q) + diag(B)) q̈ = τ + d − C(q, q̇) q̇ − g(q) − b ∘ q̇ − f_c ∘ tanh(q̇ / v_c)      ḋ = 0
/// ```
///
/// `M`, `C q̇ + g` from [RBDA] (Featherstone 2008) on the URDF chain; `B` the rotor inertias
/// reflected to the link side (armature), `b`, `f_c` the drives' friction ([`Drive`]). The
/// disturbance `d` is a random walk (zero in the model; the filter's process noise moves it):
/// it absorbs what rough URDF inertias and unmodelled friction get wrong. Solved by the
/// articulated-body algorithm when every armature is zero, else by `LDLᵀ` of `M + diag(B)`
/// (the CRBA's `M`, the RNEA's bias `ID(q, q̇, 0)`).
#[derive(Debug, Clone, PartialEq)]
pub struct RigidArm<const N: usize, const NX: usize, const NZ: usize, const NY: usize> {
    chain: Chain<N>,
    drives: [Drive; N],
    names: Vec<String>,
    armature: bool,
}

impl<const N: usize, const NX: usize, const NZ: usize, const NY: usize> RigidArm<N, NX, NZ, NY> {
    /// Whether the state carries the torque disturbance `d`.
    pub const DISTURBED: bool = NX == 3 * N;

    /// The arm of `chain` with one [`Drive`] per joint (rotor inertia `≥ 0`, frictions `≥ 0`,
    /// checked; the error names the joint).
    pub fn new(chain: Chain<N>, drives: [Drive; N]) -> Result<Self, Error> {
        const {
            assert!(N >= 1 && N <= MAX_JOINTS, "1 to 7 joints");
            assert!(NX == 2 * N || NX == 3 * N, "NX = 2N (q, dq) or 3N (q, dq, d)");
            assert!(NZ == 2 * N && NY == NX + 2 * N, "NZ = 2N, NY = NX + 2N");
        }
        let names = names_of(&chain);
        for (drive, name) in drives.iter().zip(&names) {
            drive.validate(name, false)?;
        }
        let armature = drives.iter().any(|drive| drive.rotor_inertia > 0.0);
        Ok(Self { chain, drives, names, armature })
    }

    /// The arm of a parsed URDF under `gravity` (m/s², base frame), its drives from the
    /// `<transmission>`s ([`Drive::from_transmission`]: armature `r² J_m`, no friction).
    pub fn from_robot(robot: &Robot, gravity: Vector3<f64>) -> Result<Self, Error> {
        let chain = robot.chain::<N>()?.with_gravity(gravity)?;
        let drives = std::array::from_fn(|i| Drive::from_transmission(robot.transmissions[i].as_ref()));
        Self::new(chain, drives)
    }

    /// The chain.
    pub fn chain(&self) -> &Chain<N> {
        &self.chain
    }

    /// The drives, base first.
    pub fn drives(&self) -> &[Drive; N] {
        &self.drives
    }

    /// The URDF joint names, base first (for [`super::named_columns`]).
    pub fn joint_names(&self) -> &[String] {
        &self.names
    }

    /// The torque disturbance of the state, zero without one.
    fn disturbance<T: Real>(x: &SVector<T, NX>) -> SVector<T, N> {
        if Self::DISTURBED { block(x, 2 * N) } else { SVector::zeros() }
    }

    /// The drive torque on the links, `τ + d − friction(q̇)`.
    fn drive_torque<T: Real>(&self, x: &SVector<T, NX>, u: &SVector<f64, N>) -> SVector<T, N> {
        let d = Self::disturbance(x);
        SVector::from_fn(|i, _| d[i] + u[i] - self.drives[i].friction(x[N + i]))
    }

    /// The drive torque on the links `τ + d − friction(q̇)` and the link acceleration `q̈`.
    pub fn acceleration<T: Real>(&self, x: &SVector<T, NX>, u: &SVector<f64, N>) -> (SVector<T, N>, SVector<T, N>) {
        let (q, dq): (SVector<T, N>, SVector<T, N>) = (block(x, 0), block(x, N));
        let drive = self.drive_torque(x, u);
        if !self.armature {
            return (drive, forward_dynamics(&self.chain, &q, &dq, &drive));
        }
        let bias = inverse_dynamics(&self.chain, &q, &dq, &SVector::zeros());
        let mut inertia = mass_matrix(&self.chain, &q);
        for (i, drive) in self.drives.iter().enumerate() {
            inertia[(i, i)] += drive.rotor_inertia;
        }
        (drive, solve_spd(&inertia, &(drive - bias)))
    }

    /// `f(x)`, writing `Df(x) T` to `derivative`: the dynamics and their derivative along the
    /// columns of `tangent`, by
    /// [`forward_dynamics_derivatives`] with the armature:
    /// `∂q̈ = (M + B)⁻¹ (T_d − b' T_q̇ − ∂ID/∂q T_q − ∂ID/∂q̇ T_q̇)` (`T_q` the tangent's `q`
    /// rows, `b'` the friction's slope; [`crate::rigid_body::DynamicsDerivatives::along`]).
    fn derivative_along(
        &self,
        x: &SVector<f64, NX>,
        u: &SVector<f64, N>,
        tangent: &SMatrix<f64, NX, NX>,
        derivative: &mut SMatrix<f64, NX, NX>,
    ) -> SVector<f64, NX> {
        let (q, dq): (SVector<f64, N>, SVector<f64, N>) = (block(x, 0), block(x, N));
        let drive = self.drive_torque(x, u);
        let armature = SVector::from_fn(|i, _| self.drives[i].rotor_inertia);
        let links = forward_dynamics_derivatives(&self.chain, &q, &dq, &drive, &armature);
        // One slope per joint, not one per tangent column: each costs a `tanh`.
        let slopes: [f64; N] = std::array::from_fn(|i| self.drives[i].friction_slope(dq[i]));
        let drive_rate = SMatrix::<f64, N, NX>::from_fn(|i, j| {
            let disturbance = if Self::DISTURBED { tangent[(2 * N + i, j)] } else { 0.0 };
            disturbance - slopes[i] * tangent[(N + i, j)]
        });
        let (positions, velocities) = (tangent.fixed_rows::<N>(0), tangent.fixed_rows::<N>(N));
        let link = links.along(&positions, &velocities, &drive_rate);
        derivative.fixed_rows_mut::<N>(0).copy_from(&velocities);
        derivative.fixed_rows_mut::<N>(N).copy_from(&link);
        if Self::DISTURBED {
            derivative.fixed_rows_mut::<N>(2 * N).fill(0.0);
        }
        SVector::from_fn(|i, _| match i / N {
            0 => dq[i],
            1 => links.acceleration[i - N],
            _ => 0.0,
        })
    }

    /// The disturbances of [`Model::DISTURBANCES`]: a torque on each link, then the random walk
    /// of each disturbance state.
    const DISTURBANCE_TABLE: [Disturbance; 2 * MAX_JOINTS] = {
        let links: [Disturbance; MAX_JOINTS] = disturbances(N, &LINK_DISTURBANCE, N);
        let walks: [Disturbance; MAX_JOINTS] = disturbances(N, &DISTURBANCE_WALK, 2 * N);
        let mut out = [links[0]; 2 * MAX_JOINTS];
        let mut i = 0;
        while i < N {
            out[i] = links[i];
            out[N + i] = walks[i];
            i += 1;
        }
        out
    };
}

impl<const N: usize, const NX: usize, const NZ: usize, const NY: usize> Model<NX, N, NZ> for RigidArm<N, NX, NZ, NY> {
    const NAME: &'static str = if Self::DISTURBED { "rigid-arm" } else { "rigid-arm-nominal" };
    const STATES: [Quantity; NX] = if Self::DISTURBED {
        concatenate(N, &[&LINK_POSITION, &LINK_VELOCITY, &TORQUE_DISTURBANCE])
    } else {
        concatenate(N, &[&LINK_POSITION, &LINK_VELOCITY])
    };
    const INPUTS: [Quantity; N] = concatenate(N, &[&MOTOR_TORQUE]);
    const MEASUREMENTS: [Quantity; NZ] = concatenate(N, &[&LINK_POSITION, &LINK_VELOCITY]);
    const MEASURED_STATES: [Option<usize>; NZ] = leading_states(2 * N);
    const DISTURBANCES: &'static [Disturbance] =
        Self::DISTURBANCE_TABLE.split_at(if Self::DISTURBED { 2 * N } else { N }).0;

    /// The RK4 map's exact Jacobian with the rigid-body derivatives analytic
    /// ([`RigidArm::derivative_along`], [`integrate::tangent_jacobian`]).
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
        let (_, ddq) = self.acceleration(x, u);
        // ḋ = 0: the disturbance rows stay zero.
        SVector::from_fn(|i, _| {
            if i < N {
                x[N + i]
            } else if i < 2 * N {
                ddq[i - N]
            } else {
                T::zero()
            }
        })
    }

    fn measure<T: Real>(&self, x: &SVector<T, NX>) -> SVector<T, NZ> {
        block(x, 0)
    }
}

impl<const N: usize, const NX: usize, const NZ: usize, const NY: usize> Outputs<NX, N, NY> for RigidArm<N, NX, NZ, NY> {
    const OUTPUTS: [Quantity; NY] = if Self::DISTURBED {
        concatenate(N, &[&LINK_POSITION, &LINK_VELOCITY, &LINK_ACCELERATION, &JOINT_TORQUE, &TORQUE_DISTURBANCE])
    } else {
        concatenate(N, &[&LINK_POSITION, &LINK_VELOCITY, &LINK_ACCELERATION, &JOINT_TORQUE])
    };

    /// `(q, q̇, q̈, τ_J[, d])` with `τ_J = τ + d − friction − B q̈ = M q̈ + C q̇ + g`, the torque the
    /// drive puts on the link.
    fn outputs<T: Real>(&self, x: &SVector<T, NX>, u: &SVector<f64, N>) -> SVector<T, NY> {
        let (drive, ddq) = self.acceleration(x, u);
        SVector::from_fn(|i, _| match i / N {
            0 | 1 => x[i],
            2 => ddq[i - 2 * N],
            3 => drive[i - 3 * N] - ddq[i - 3 * N] * self.drives[i - 3 * N].rotor_inertia,
            _ => x[i - 2 * N],
        })
    }
}
