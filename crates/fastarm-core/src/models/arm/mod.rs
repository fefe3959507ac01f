//! Serial arms from their URDF (issue #18, `[docs/rigid_body.md, arm models]`): a rigid arm
//! with armature and an optional torque disturbance per joint ([`RigidArm`]), and an arm with
//! elastic joints in Spong's reduced model ([`ElasticArm`], M. W. Spong, "Modeling and control
//! of elastic joint robots", ASME J. Dyn. Sys. Meas. Control 109(4):310-319, 1987).
//!
//! Both are built on [`crate::rigid_body`] (Featherstone's algorithms, generic over the scalar)
//! and implement [`crate::Model`] and [`crate::Outputs`].
//!
//! Sizes. Stable Rust cannot write `3 * N` in a type, so each model carries its state,
//! measurement and output counts as extra const parameters, checked against `N` at compile time
//! (a `const` assertion evaluated when the type is used, as the additive UKF does for its sigma
//! point count); the aliases [`RigidArm1`] .. [`ElasticArm7`] spell the valid combinations.
//!
//! Names. [`crate::Model::STATES`] and friends are `[Quantity; NX]` with `&'static str` names,
//! fixed per type while the joint names are known only at load time. The models therefore name
//! their entries by family and joint index, `q_1` .. `q_7`, from static tables of up to
//! [`MAX_JOINTS`] joints, and keep the URDF joint names ([`RigidArm::joint_names`]);
//! [`named_columns`] turns `q_2` into `q_<name of joint 2>` for the columns a log writes. The
//! trait is unchanged.

pub mod any_arm;
pub mod elastic;
pub mod elasticity;
pub mod rigid;

use nalgebra::{SMatrix, SVector, Vector3};

use crate::error::{Error, ModelError, ParameterError};
use crate::model::{Disturbance, Quantity};
use crate::rigid_body::urdf::{Robot, Transmission};
use crate::rigid_body::{self, Chain};
use crate::scalar::Real;

pub use any_arm::{AnyArm, ArmKind, ArmQuantities};
pub(crate) use any_arm::{arm_case, arm_dispatch};
pub use elastic::ElasticArm;
pub use elasticity::{ElasticJoint, ElasticityTable};
pub use rigid::RigidArm;

/// The most joints an arm model has: the static name tables and [`AnyChain`] stop here.
pub const MAX_JOINTS: usize = 7;

/// Rigid arms with a torque-disturbance state per joint: `RigidArmN = RigidArm<N, 3N, 2N, 5N>`.
pub type RigidArm1 = RigidArm<1, 3, 2, 5>;
#[allow(missing_docs)]
pub type RigidArm2 = RigidArm<2, 6, 4, 10>;
#[allow(missing_docs)]
pub type RigidArm3 = RigidArm<3, 9, 6, 15>;
#[allow(missing_docs)]
pub type RigidArm4 = RigidArm<4, 12, 8, 20>;
#[allow(missing_docs)]
pub type RigidArm5 = RigidArm<5, 15, 10, 25>;
#[allow(missing_docs)]
pub type RigidArm6 = RigidArm<6, 18, 12, 30>;
#[allow(missing_docs)]
pub type RigidArm7 = RigidArm<7, 21, 14, 35>;
/// Rigid arms without the disturbance states: `RigidArmNominalN = RigidArm<N, 2N, 2N, 4N>`.
pub type RigidArmNominal1 = RigidArm<1, 2, 2, 4>;
#[allow(missing_docs)]
pub type RigidArmNominal2 = RigidArm<2, 4, 4, 8>;
#[allow(missing_docs)]
pub type RigidArmNominal3 = RigidArm<3, 6, 6, 12>;
#[allow(missing_docs)]
pub type RigidArmNominal4 = RigidArm<4, 8, 8, 16>;
#[allow(missing_docs)]
pub type RigidArmNominal5 = RigidArm<5, 10, 10, 20>;
#[allow(missing_docs)]
pub type RigidArmNominal6 = RigidArm<6, 12, 12, 24>;
#[allow(missing_docs)]
pub type RigidArmNominal7 = RigidArm<7, 14, 14, 28>;
/// Elastic arms: `ElasticArmN = ElasticArm<N, 4N, 5N, 7N>`.
pub type ElasticArm1 = ElasticArm<1, 4, 5, 7>;
#[allow(missing_docs)]
pub type ElasticArm2 = ElasticArm<2, 8, 10, 14>;
#[allow(missing_docs)]
pub type ElasticArm3 = ElasticArm<3, 12, 15, 21>;
#[allow(missing_docs)]
pub type ElasticArm4 = ElasticArm<4, 16, 20, 28>;
#[allow(missing_docs)]
pub type ElasticArm5 = ElasticArm<5, 20, 25, 35>;
#[allow(missing_docs)]
pub type ElasticArm6 = ElasticArm<6, 24, 30, 42>;
#[allow(missing_docs)]
pub type ElasticArm7 = ElasticArm<7, 28, 35, 49>;

/// Default [`Drive::coulomb_velocity`] in rad/s (or m/s): well below the speeds of a motion,
/// well above the resolution of a velocity estimate.
pub const DEFAULT_COULOMB_VELOCITY: f64 = 0.01;

/// The actuator of one joint, every value reflected to the link side (`θ` is the motor
/// position divided by the gear ratio): the rotor inertia `B` and the friction on the rotor,
/// viscous `b θ̇` plus smoothed Coulomb `f_c tanh(θ̇ / v_c)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Drive {
    /// Rotor inertia `B` reflected to the link side, `r² J_m` (kg m²; kg for a prismatic joint).
    pub rotor_inertia: f64,
    /// Viscous friction `b` on the rotor (N m s/rad).
    pub viscous_friction: f64,
    /// Coulomb friction level `f_c` on the rotor (N m).
    pub coulomb_friction: f64,
    /// Velocity `v_c` of the smoothing `tanh(θ̇ / v_c)` of the Coulomb friction's sign (rad/s).
    pub coulomb_velocity: f64,
}

impl Default for Drive {
    /// No armature and no friction: the chain's rigid-body dynamics alone.
    fn default() -> Self {
        Self {
            rotor_inertia: 0.0,
            viscous_friction: 0.0,
            coulomb_friction: 0.0,
            coulomb_velocity: DEFAULT_COULOMB_VELOCITY,
        }
    }
}

impl Drive {
    /// The drive a URDF `<transmission>` states: armature `r² J_m` from its gear ratio `r`
    /// (1 when not given) and rotor inertia `J_m` (0 when not given), no friction.
    pub fn from_transmission(transmission: Option<&Transmission>) -> Self {
        let rotor_inertia = transmission
            .and_then(|t| t.rotor_inertia.map(|inertia| t.reduction.unwrap_or(1.0).powi(2) * inertia))
            .unwrap_or(0.0);
        Self { rotor_inertia, ..Self::default() }
    }

    /// The friction torque `b v + f_c tanh(v / v_c)` at the rotor velocity `v`. The `tanh`
    /// keeps the model smooth, so that RK4 and the dual-number Jacobians see no jump at `v = 0`.
    pub fn friction<T: Real>(&self, velocity: T) -> T {
        velocity * self.viscous_friction + smooth_sign(velocity / self.coulomb_velocity) * self.coulomb_friction
    }

    /// `d friction / d v = b + f_c sech²(v / v_c) / v_c` (zero Coulomb part beyond
    /// `|v / v_c| = 20`, as [`Drive::friction`]'s sign is constant there).
    pub fn friction_slope(&self, velocity: f64) -> f64 {
        let s = velocity / self.coulomb_velocity;
        let coulomb = if s.abs() > 20.0 { 0.0 } else { 1.0 - s.tanh().powi(2) };
        self.viscous_friction + coulomb * self.coulomb_friction / self.coulomb_velocity
    }

    /// Finite values, `B ≥ 0` (`> 0` when `rotor_required`), frictions `≥ 0`, `v_c > 0`.
    pub(crate) fn validate(&self, joint: &str, rotor_required: bool) -> Result<(), Error> {
        let checks = [
            ("rotor_inertia", self.rotor_inertia, rotor_required),
            ("viscous_friction", self.viscous_friction, false),
            ("coulomb_friction", self.coulomb_friction, false),
            ("coulomb_velocity", self.coulomb_velocity, true),
        ];
        for (name, value, positive) in checks {
            check_value(joint, name, value, positive)?;
        }
        Ok(())
    }
}

/// A joint parameter is finite and `≥ 0`, or `> 0` when `positive`; the error names both.
pub(crate) fn check_value(joint: &str, name: &str, value: f64, positive: bool) -> Result<(), Error> {
    let ok = value.is_finite() && if positive { value > 0.0 } else { value >= 0.0 };
    if ok {
        return Ok(());
    }
    let bound = if positive { "> 0" } else { ">= 0" };
    Err(ParameterError::Parameter(format!("joint '{joint}': {name} = {value}: must be a finite number {bound}")).into())
}

/// `q_2` → `q_<name of joint 2>`: a quantity's column name with the joint index (the suffix
/// after the last `_`, 1-based) replaced by the joint's name; other names are kept.
pub fn named_columns(quantities: &[Quantity], joint_names: &[String]) -> Vec<String> {
    quantities
        .iter()
        .map(|quantity| {
            let named = quantity.name.rsplit_once('_').and_then(|(family, index)| {
                let joint = joint_names.get(index.parse::<usize>().ok()?.checked_sub(1)?)?;
                Some(format!("{family}_{joint}"))
            });
            named.unwrap_or_else(|| quantity.name.to_owned())
        })
        .collect()
}

const fn quantity(name: &'static str, unit: &'static str, description: &'static str) -> Quantity {
    Quantity { name, unit, description }
}

/// A family of quantities for joints 1..7: `$prefix_1` .. `$prefix_7`.
macro_rules! family {
    ($prefix:literal, $unit:literal, $description:literal) => {
        [
            quantity(concat!($prefix, "_1"), $unit, concat!($description, ", joint 1")),
            quantity(concat!($prefix, "_2"), $unit, concat!($description, ", joint 2")),
            quantity(concat!($prefix, "_3"), $unit, concat!($description, ", joint 3")),
            quantity(concat!($prefix, "_4"), $unit, concat!($description, ", joint 4")),
            quantity(concat!($prefix, "_5"), $unit, concat!($description, ", joint 5")),
            quantity(concat!($prefix, "_6"), $unit, concat!($description, ", joint 6")),
            quantity(concat!($prefix, "_7"), $unit, concat!($description, ", joint 7")),
        ]
    };
}

type Family = [Quantity; MAX_JOINTS];

// Units are those of a revolute joint; a prismatic joint's are the linear ones (m for rad).
const LINK_POSITION: Family = family!("q", "rad", "link position");
const LINK_VELOCITY: Family = family!("dq", "rad/s", "link velocity");
const LINK_ACCELERATION: Family = family!("ddq", "rad/s^2", "link acceleration");
const LINK_JERK: Family = family!("dddq", "rad/s^3", "link jerk");
const MOTOR_POSITION: Family = family!("q_m", "rad", "motor position reflected to the link side");
const MOTOR_VELOCITY: Family = family!("dq_m", "rad/s", "motor velocity reflected to the link side");
const JOINT_TORQUE: Family = family!("tau_j", "N m", "joint torque on the link (spring and damper, or drive)");
const TORQUE_SENSOR: Family = family!("tau_sensor", "N m", "joint-torque sensor reading (spring and damper)");
const TORQUE_DISTURBANCE: Family = family!("d", "N m", "torque disturbance on the link (random walk)");
const MOTOR_TORQUE: Family = family!("tau", "N m", "motor torque reflected to the link side");
const LINK_DISTURBANCE: Family = family!("w_l", "rad/s^2", "unmodelled torque on the link, per unit inertia");
const MOTOR_DISTURBANCE: Family = family!("w_m", "rad/s^2", "unmodelled torque on the rotor, per unit inertia");
const DISTURBANCE_WALK: Family = family!("w_d", "N m/s", "random walk of the torque disturbance");

/// The first `n` entries of each family, one family after another: a model's state,
/// measurement or output list. `M` must be `n` times the number of families (checked when the
/// constant is evaluated, at compile time).
const fn concatenate<const M: usize>(n: usize, families: &[&Family]) -> [Quantity; M] {
    assert!(n <= MAX_JOINTS && M == n * families.len(), "M = n × number of families, n ≤ 7");
    let mut out = [LINK_POSITION[0]; M];
    let mut f = 0;
    while f < families.len() {
        let mut i = 0;
        while i < n {
            out[f * n + i] = families[f][i];
            i += 1;
        }
        f += 1;
    }
    out
}

/// One disturbance per joint of a family for the first `n` joints, on the states
/// `first_state + i` (the rest of the table repeats the first entry and is not used).
const fn disturbances(n: usize, family: &Family, first_state: usize) -> [Disturbance; MAX_JOINTS] {
    let mut out = [Disturbance { quantity: family[0], state: first_state }; MAX_JOINTS];
    let mut i = 0;
    while i < n && i < MAX_JOINTS {
        out[i] = Disturbance { quantity: family[i], state: first_state + i };
        i += 1;
    }
    out
}

/// `Some(i)` for the first `n` entries: measurements that pick out the states `0..n`.
const fn leading_states<const M: usize>(n: usize) -> [Option<usize>; M] {
    let mut out = [None; M];
    let mut i = 0;
    while i < n && i < M {
        out[i] = Some(i);
        i += 1;
    }
    out
}

/// `x[offset..offset + N]` as a vector.
fn block<T: Real, const N: usize, const NX: usize>(x: &SVector<T, NX>, offset: usize) -> SVector<T, N> {
    SVector::from_fn(|i, _| x[offset + i])
}

/// Solves `A y = b` for a symmetric positive definite `A` (`LDLᵀ`, [`rigid_body::inverse_spd`];
/// NaN if `A` is not positive definite).
fn solve_spd<T: Real, const N: usize>(a: &SMatrix<T, N, N>, b: &SVector<T, N>) -> SVector<T, N> {
    rigid_body::inverse_spd(a) * b
}

/// The chain's joint names.
fn names_of<const N: usize>(chain: &Chain<N>) -> Vec<String> {
    chain.joints().iter().map(|joint| joint.name.clone()).collect()
}

/// A chain of 1 to [`MAX_JOINTS`] joints, its count known at load time: one variant per count,
/// so that each call dispatches once and then works on stack arrays (the chain is boxed, as
/// the variants' sizes differ sevenfold). Slice-based, for the bindings and the registry.
#[derive(Debug, Clone, PartialEq)]
#[allow(missing_docs)]
pub enum AnyChain {
    One(Box<Chain<1>>),
    Two(Box<Chain<2>>),
    Three(Box<Chain<3>>),
    Four(Box<Chain<4>>),
    Five(Box<Chain<5>>),
    Six(Box<Chain<6>>),
    Seven(Box<Chain<7>>),
}

/// Runs `$body` with `$chain` bound to the variant's `Chain<N>` and `N` as the const `$n`.
macro_rules! dispatch {
    ($self:expr, $chain:ident, $n:ident => $body:expr) => {
        match $self {
            AnyChain::One($chain) => {
                #[allow(dead_code)]
                const $n: usize = 1;
                $body
            }
            AnyChain::Two($chain) => {
                #[allow(dead_code)]
                const $n: usize = 2;
                $body
            }
            AnyChain::Three($chain) => {
                #[allow(dead_code)]
                const $n: usize = 3;
                $body
            }
            AnyChain::Four($chain) => {
                #[allow(dead_code)]
                const $n: usize = 4;
                $body
            }
            AnyChain::Five($chain) => {
                #[allow(dead_code)]
                const $n: usize = 5;
                $body
            }
            AnyChain::Six($chain) => {
                #[allow(dead_code)]
                const $n: usize = 6;
                $body
            }
            AnyChain::Seven($chain) => {
                #[allow(dead_code)]
                const $n: usize = 7;
                $body
            }
        }
    };
}

/// `values` as a vector of `N`, or an input error naming the argument and both lengths.
fn vector_of<const N: usize>(name: &str, values: &[f64]) -> Result<SVector<f64, N>, Error> {
    if values.len() != N {
        return Err(ModelError::Input(format!("{name} has {} entries, the chain has {N} joints", values.len())).into());
    }
    Ok(SVector::from_column_slice(values))
}

/// Checks that `out` holds `len` entries.
fn check_out(name: &str, out: &[f64], len: usize) -> Result<(), Error> {
    if out.len() == len {
        Ok(())
    } else {
        Err(ModelError::Input(format!("{name} has room for {} entries, {len} needed", out.len())).into())
    }
}

impl AnyChain {
    /// The chain of a parsed URDF under `gravity` (m/s², base frame); fails, naming the count,
    /// unless the robot has 1 to [`MAX_JOINTS`] movable joints.
    pub fn new(robot: &Robot, gravity: Vector3<f64>) -> Result<Self, Error> {
        let chain = match robot.joint_count() {
            1 => Self::One(Box::new(robot.chain()?)),
            2 => Self::Two(Box::new(robot.chain()?)),
            3 => Self::Three(Box::new(robot.chain()?)),
            4 => Self::Four(Box::new(robot.chain()?)),
            5 => Self::Five(Box::new(robot.chain()?)),
            6 => Self::Six(Box::new(robot.chain()?)),
            7 => Self::Seven(Box::new(robot.chain()?)),
            count => {
                return Err(ParameterError::Parameter(format!(
                    "robot '{}' has {count} movable joints between '{}' and '{}': arm models take 1 to {MAX_JOINTS}",
                    robot.name, robot.root_link, robot.tip_link
                ))
                .into());
            }
        };
        chain.with_gravity(gravity)
    }

    fn with_gravity(self, gravity: Vector3<f64>) -> Result<Self, Error> {
        Ok(match self {
            Self::One(c) => Self::One(Box::new(c.with_gravity(gravity)?)),
            Self::Two(c) => Self::Two(Box::new(c.with_gravity(gravity)?)),
            Self::Three(c) => Self::Three(Box::new(c.with_gravity(gravity)?)),
            Self::Four(c) => Self::Four(Box::new(c.with_gravity(gravity)?)),
            Self::Five(c) => Self::Five(Box::new(c.with_gravity(gravity)?)),
            Self::Six(c) => Self::Six(Box::new(c.with_gravity(gravity)?)),
            Self::Seven(c) => Self::Seven(Box::new(c.with_gravity(gravity)?)),
        })
    }

    /// The number of joints `N`.
    pub fn joint_count(&self) -> usize {
        dispatch!(self, _chain, N => N)
    }

    /// The joint names, base first.
    pub fn joint_names(&self) -> Vec<String> {
        dispatch!(self, chain, N => names_of::<N>(chain))
    }

    /// The gravitational acceleration in the base frame.
    pub fn gravity(&self) -> Vector3<f64> {
        dispatch!(self, chain, N => chain.gravity())
    }

    /// `out = ID(q, q̇, q̈) = M(q) q̈ + C(q, q̇) q̇ + g(q)` ([`rigid_body::inverse_dynamics`]).
    pub fn inverse_dynamics(&self, q: &[f64], dq: &[f64], ddq: &[f64], out: &mut [f64]) -> Result<(), Error> {
        dispatch!(self, chain, N => {
            let (q, dq, ddq) = (vector_of::<N>("q", q)?, vector_of::<N>("dq", dq)?, vector_of::<N>("ddq", ddq)?);
            check_out("the torque output", out, N)?;
            out.copy_from_slice(rigid_body::inverse_dynamics(chain, &q, &dq, &ddq).as_slice());
            Ok(())
        })
    }

    /// `out = M(q)`, row-major ([`rigid_body::mass_matrix`]).
    pub fn mass_matrix(&self, q: &[f64], out: &mut [f64]) -> Result<(), Error> {
        dispatch!(self, chain, N => {
            let q = vector_of::<N>("q", q)?;
            check_out("the mass-matrix output", out, N * N)?;
            // M is symmetric, so its column-major storage is also its row-major one.
            out.copy_from_slice(rigid_body::mass_matrix(chain, &q).as_slice());
            Ok(())
        })
    }

    /// `out = FD(q, q̇, τ) = M(q)⁻¹ (τ − C(q, q̇) q̇ − g(q))` ([`rigid_body::forward_dynamics`]).
    pub fn forward_dynamics(&self, q: &[f64], dq: &[f64], tau: &[f64], out: &mut [f64]) -> Result<(), Error> {
        dispatch!(self, chain, N => {
            let (q, dq, tau) = (vector_of::<N>("q", q)?, vector_of::<N>("dq", dq)?, vector_of::<N>("tau", tau)?);
            check_out("the acceleration output", out, N)?;
            out.copy_from_slice(rigid_body::forward_dynamics(chain, &q, &dq, &tau).as_slice());
            Ok(())
        })
    }

    /// `out = g(q) = ID(q, 0, 0)` ([`rigid_body::gravity_torque`]).
    pub fn gravity_torque(&self, q: &[f64], out: &mut [f64]) -> Result<(), Error> {
        dispatch!(self, chain, N => {
            let q = vector_of::<N>("q", q)?;
            check_out("the torque output", out, N)?;
            out.copy_from_slice(rigid_body::gravity_torque(chain, &q).as_slice());
            Ok(())
        })
    }
}

/// `tanh(s)`, exactly ±1 beyond |s| = 20 (where tanh is ±1 to 4e-18 and its derivative below
/// 2e-17): num-dual computes a dual number's tanh as sinh / cosh, which overflows to NaN
/// beyond |s| ≈ 710, reached by a rotor at 7 rad/s with the default v_c = 0.01 rad/s.
fn smooth_sign<T: Real>(s: T) -> T {
    if s.re().abs() > 20.0 { T::from(s.re().signum()) } else { s.tanh() }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ldl_solves_a_symmetric_positive_definite_system() {
        let a = SMatrix::<f64, 3, 3>::new(4.0, 1.0, 0.5, 1.0, 3.0, 0.2, 0.5, 0.2, 2.0);
        let b = SVector::<f64, 3>::new(1.0, -2.0, 0.5);
        let y = solve_spd(&a, &b);
        assert!((a * y - b).abs().max() < 1e-14);
        let indefinite = SMatrix::<f64, 2, 2>::new(1.0, 2.0, 2.0, 1.0);
        assert!(solve_spd(&indefinite, &SVector::from([1.0, 1.0])).iter().all(|y| y.is_nan()));
    }

    #[test]
    fn columns_take_the_joint_names() {
        let names = vec!["shoulder".to_owned(), "elbow".to_owned()];
        let columns = named_columns(&concatenate::<4>(2, &[&LINK_POSITION, &MOTOR_TORQUE]), &names);
        assert_eq!(columns, ["q_shoulder", "q_elbow", "tau_shoulder", "tau_elbow"]);
    }
}
