//! Rigid-body dynamics of serial chains of revolute and prismatic joints, generic over the
//! scalar so that dual numbers flow through, with no heap allocation per call.
//!
//! The algorithms are those of R. Featherstone, *Rigid Body Dynamics Algorithms*, Springer
//! 2008 (tag `[RBDA …]`, cited in full in `docs/rigid_body.md`), specialised to a chain: body `i`'s
//! parent is body `i − 1`, body `−1` is the fixed base.
//!
//! - [`forward_kinematics`]: the pose of every body and of the tip in the base frame, by
//!   composing the joint transforms `ⁱXᵢ₋₁ = X_J(qᵢ) X_T,i`.
//! - [`inverse_dynamics`], the recursive Newton-Euler algorithm (RNEA, [RBDA Table 5.1]):
//!   `τ = ID(q, q̇, q̈) = M(q) q̈ + C(q, q̇) q̇ + g(q)`. Outward: `vᵢ = ⁱXᵢ₋₁ vᵢ₋₁ + Sᵢ q̇ᵢ`,
//!   `aᵢ = ⁱXᵢ₋₁ aᵢ₋₁ + Sᵢ q̈ᵢ + vᵢ × Sᵢ q̇ᵢ`, `fᵢ = Iᵢ aᵢ + vᵢ ×* Iᵢ vᵢ`, with `a₋₁ = −a_g`
//!   (gravity enters as an upward acceleration of the base); inward: `τᵢ = Sᵢᵀ fᵢ`,
//!   `fᵢ₋₁ += ⁱXᵢ₋₁ᵀ fᵢ`. [`gravity_torque`] is `ID(q, 0, 0)`.
//! - [`mass_matrix`], the composite-rigid-body algorithm (CRBA, [RBDA Table 6.2]):
//!   `Iᶜᵢ = Iᵢ + Σ_children ⁱXⱼᵀ Iᶜⱼ ⁱXⱼ`, `Hᵢᵢ = Sᵢᵀ Iᶜᵢ Sᵢ`, and `Hᵢⱼ = Hⱼᵢ = Sⱼᵀ F` with
//!   `F = Iᶜᵢ Sᵢ` carried down to each ancestor `j`.
//! - [`forward_dynamics`], the articulated-body algorithm (ABA, [RBDA Table 7.1]):
//!   `q̈ = FD(q, q̇, τ) = M(q)⁻¹ (τ − C(q, q̇) q̇ − g(q))` in O(N), without forming `M`.
//!
//! Spatial algebra ([RBDA ch. 2]) is in [`spatial`]: vectors `[angular; linear]` in body
//! coordinates, transforms as a rotation and a translation, never as 6x6 matrices.
//!
//! These are rigid-body dynamics only, like Pinocchio's `rnea`, `crba`, `aba` and
//! `computeGeneralizedGravity`: no joint damping, friction or rotor inertia (armature). The URDF
//! reader ([`urdf`]) stores gear ratios and rotor inertias for the models built on top.
//!
//! Sizes: the joint count `N` is a const generic. A robot's joint count is known when its URDF is
//! loaded; [`urdf::Robot::chain`] checks it against `N`, so that a caller holds one chain type
//! per joint count (e.g. behind an enum) and every call works on stack arrays.

mod derivatives;
mod forward_dynamics;
mod inverse_dynamics;
mod kinematics;
mod mass_matrix;
pub mod spatial;
pub mod urdf;

use nalgebra::{Matrix3, SVector, Vector3};

use crate::error::{Error, ParameterError};
use crate::scalar::Real;
use spatial::{RigidInertia, SpatialVector, Subspace, Transform};

pub(crate) use derivatives::inverse_spd;
pub use derivatives::{DynamicsDerivatives, forward_dynamics_derivatives};
pub use forward_dynamics::forward_dynamics;
pub use inverse_dynamics::{gravity_torque, inverse_dynamics};
pub use kinematics::{forward_kinematics, tip_pose};
pub use mass_matrix::mass_matrix;

/// Standard gravity pointing down the base frame's z axis, in m/s² (Pinocchio's default).
pub const DEFAULT_GRAVITY: [f64; 3] = [0.0, 0.0, -9.81];

/// Tolerance of the orthonormality of rotations and the unit length of axes.
const UNIT_TOLERANCE: f64 = 1e-9;

/// The kind of a movable joint.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum JointKind {
    /// Rotation about the axis, `q` in rad (URDF `revolute` and `continuous`).
    Revolute,
    /// Translation along the axis, `q` in m (URDF `prismatic`).
    Prismatic,
}

/// A rigid placement: `x_outer = rotation · x_inner + translation`, i.e. the pose of an inner
/// frame in an outer one (the URDF `<origin>` convention).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose<T: Real> {
    /// Rotation taking inner coordinates to outer ones.
    pub rotation: Matrix3<T>,
    /// The inner frame's origin in outer coordinates.
    pub translation: Vector3<T>,
}

impl<T: Real> Pose<T> {
    /// The identity placement.
    pub fn identity() -> Self {
        Self { rotation: Matrix3::identity(), translation: Vector3::zeros() }
    }

    /// `self ∘ inner`: the pose of `inner`'s inner frame in `self`'s outer frame.
    pub fn compose(&self, inner: &Pose<T>) -> Pose<T> {
        Pose {
            rotation: self.rotation * inner.rotation,
            translation: self.translation + self.rotation * inner.translation,
        }
    }
}

/// The inertial parameters of a rigid body in its own frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Body {
    /// Mass `m` in kg.
    pub mass: f64,
    /// Centre of mass `c` in the body frame, in m.
    pub center_of_mass: Vector3<f64>,
    /// Rotational inertia about the centre of mass, in body axes, in kg m².
    pub inertia: Matrix3<f64>,
}

/// Position limits of a joint, kept for the models built on the chain (not used here).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    /// Lowest position (rad or m).
    pub lower: f64,
    /// Highest position (rad or m).
    pub upper: f64,
}

/// One movable joint of a chain and the body it moves.
#[derive(Debug, Clone, PartialEq)]
pub struct Joint {
    /// The joint's name (the URDF joint name).
    pub name: String,
    /// Revolute or prismatic.
    pub kind: JointKind,
    /// Unit axis in the joint frame (which is the child body's frame at `q = 0`).
    pub axis: Vector3<f64>,
    /// Pose of the joint frame in the parent body's frame (the parent is the base for joint 0).
    pub origin: Pose<f64>,
    /// The child body, with everything rigidly attached to it merged in.
    pub body: Body,
    /// Position limits, if known.
    pub limits: Option<Limits>,
}

/// What the algorithms read of a joint, precomputed once at construction.
#[derive(Debug, Clone, PartialEq)]
struct Link {
    kind: JointKind,
    axis: Vector3<f64>,
    /// Rotation of the joint origin `R_T` (joint frame to parent frame).
    origin_rotation: Matrix3<f64>,
    origin_translation: Vector3<f64>,
    /// `[a]×` and `[a]×²`, for Rodrigues' formula `R(a, q) = 1 + sin q [a]× + (1 − cos q) [a]×²`.
    axis_cross: Matrix3<f64>,
    axis_cross_squared: Matrix3<f64>,
    /// `R_T a`: the axis in the parent frame, the direction of a prismatic joint's translation.
    axis_in_parent: Vector3<f64>,
    inertia: RigidInertia<f64>,
}

/// A serial chain of `N` movable joints on a fixed base, with a tip frame on the last body and
/// the gravity vector; validated at construction, so that the algorithms cannot fail.
#[derive(Debug, Clone, PartialEq)]
pub struct Chain<const N: usize> {
    joints: [Joint; N],
    links: [Link; N],
    tip: Pose<f64>,
    gravity: Vector3<f64>,
}

impl<const N: usize> Chain<N> {
    /// A chain of `joints` from the base outwards, `tip` the pose of the tip frame in the last
    /// body's frame, `gravity` the gravitational acceleration in the base frame (m/s²; e.g.
    /// [`DEFAULT_GRAVITY`]).
    ///
    /// Fails (a parameter error naming the joint, the quantity and its value) on a non-finite
    /// number, an axis that is not of unit length, an origin rotation that is not a rotation, a
    /// mass that is not > 0, or an inertia about the centre of mass that is not symmetric
    /// positive definite. The triangle inequality of the principal moments is not checked.
    pub fn new(joints: [Joint; N], tip: Pose<f64>, gravity: Vector3<f64>) -> Result<Self, Error> {
        for joint in &joints {
            validate_joint(joint)
                .map_err(|message| ParameterError::Parameter(format!("joint '{}': {message}", joint.name)))?;
        }
        validate_pose(&tip).map_err(|message| ParameterError::Parameter(format!("tip: {message}")))?;
        validate_gravity(&gravity)?;
        let links = std::array::from_fn(|i| link(&joints[i]));
        Ok(Self { joints, links, tip, gravity })
    }

    /// The joints, base first.
    pub fn joints(&self) -> &[Joint; N] {
        &self.joints
    }

    /// The pose of the tip frame in the last body's frame.
    pub fn tip(&self) -> &Pose<f64> {
        &self.tip
    }

    /// The gravitational acceleration in the base frame.
    pub fn gravity(&self) -> Vector3<f64> {
        self.gravity
    }

    /// The same chain under another gravity (finite, checked).
    pub fn with_gravity(mut self, gravity: Vector3<f64>) -> Result<Self, Error> {
        validate_gravity(&gravity)?;
        self.gravity = gravity;
        Ok(self)
    }

    /// The transforms `ⁱXᵢ₋₁ = X_J(qᵢ) X_T,i` from each body's parent to the body, each built
    /// once per call. With `R = R_T R(a, qᵢ)` the joint frame's rotation: revolute
    /// `E = Rᵀ, r = p_T`; prismatic `E = R_Tᵀ, r = p_T + R_T a qᵢ`.
    pub(crate) fn transforms<T: Real>(&self, q: &SVector<T, N>) -> [Transform<T>; N] {
        std::array::from_fn(|i| joint_transform(&self.links[i], q[i]))
    }

    /// The motion subspace `Sᵢ` of joint `i` in body `i`'s frame.
    pub(crate) fn subspace<T: Real>(&self, i: usize) -> Subspace<T> {
        let link = &self.links[i];
        let axis = link.axis.map(T::from);
        match link.kind {
            JointKind::Revolute => Subspace::Angular(axis),
            JointKind::Prismatic => Subspace::Linear(axis),
        }
    }

    /// The spatial inertia of body `i` about its frame's origin, in scalar `T`.
    pub(crate) fn inertia<T: Real>(&self, i: usize) -> RigidInertia<T> {
        self.links[i].inertia.cast()
    }

    /// The base's fictitious acceleration `a₋₁ = −a_g = [0; −g]` (the device of
    /// [RBDA Table 5.1] that puts gravity on every body at no cost).
    pub(crate) fn base_acceleration<T: Real>(&self) -> SpatialVector<T> {
        SpatialVector::new(Vector3::zeros(), self.gravity.map(|g| T::from(-g)))
    }
}

fn joint_transform<T: Real>(link: &Link, q: T) -> Transform<T> {
    let translation = link.origin_translation.map(T::from);
    match link.kind {
        JointKind::Revolute => {
            let (sin, cos) = q.sin_cos();
            let versine = T::one() - cos;
            let (k, k2) = (&link.axis_cross, &link.axis_cross_squared);
            let turn = Matrix3::from_fn(|i, j| T::from(k2[(i, j)]) * versine + sin * k[(i, j)]) + Matrix3::identity();
            // E = (R_T R(a, q))ᵀ, computed transposed directly: Eᵢⱼ = Σₖ R_T,jk R(a, q)ₖᵢ.
            let r = &link.origin_rotation;
            let rotation =
                Matrix3::from_fn(|i, j| turn[(0, i)] * r[(j, 0)] + turn[(1, i)] * r[(j, 1)] + turn[(2, i)] * r[(j, 2)]);
            Transform { rotation, translation }
        }
        JointKind::Prismatic => Transform {
            rotation: link.origin_rotation.transpose().map(T::from),
            translation: translation + link.axis_in_parent.map(|c| q * c),
        },
    }
}

fn link(joint: &Joint) -> Link {
    let a = joint.axis;
    let axis_cross = Matrix3::new(0.0, -a[2], a[1], a[2], 0.0, -a[0], -a[1], a[0], 0.0);
    Link {
        kind: joint.kind,
        axis: a,
        origin_rotation: joint.origin.rotation,
        origin_translation: joint.origin.translation,
        axis_cross,
        axis_cross_squared: axis_cross * axis_cross,
        axis_in_parent: joint.origin.rotation * a,
        inertia: RigidInertia::from_center_of_mass(joint.body.mass, &joint.body.center_of_mass, &joint.body.inertia),
    }
}

fn finite_entries(name: &str, values: &[f64]) -> Result<(), String> {
    match values.iter().enumerate().find(|(_, value)| !value.is_finite()) {
        Some((index, value)) => Err(format!("{name}[{index}] = {value}: must be finite")),
        None => Ok(()),
    }
}

fn validate_pose(pose: &Pose<f64>) -> Result<(), String> {
    finite_entries("origin rotation", pose.rotation.as_slice())?;
    finite_entries("origin translation", pose.translation.as_slice())?;
    let deviation = (pose.rotation.transpose() * pose.rotation - Matrix3::identity()).abs().max();
    if deviation > UNIT_TOLERANCE || pose.rotation.determinant() <= 0.0 {
        return Err(format!("origin rotation {:?}: must be a rotation matrix", pose.rotation.as_slice()));
    }
    Ok(())
}

fn validate_joint(joint: &Joint) -> Result<(), String> {
    finite_entries("axis", joint.axis.as_slice())?;
    if (joint.axis.norm() - 1.0).abs() > UNIT_TOLERANCE {
        return Err(format!(
            "axis {:?} has length {}: must be a unit vector",
            joint.axis.as_slice(),
            joint.axis.norm()
        ));
    }
    validate_pose(&joint.origin)?;
    validate_body(&joint.body)
}

/// A body's mass is finite and > 0, its centre of mass finite and its inertia about the centre
/// of mass symmetric positive definite.
pub(crate) fn validate_body(body: &Body) -> Result<(), String> {
    if !(body.mass.is_finite() && body.mass > 0.0) {
        return Err(format!("mass = {}: must be a finite number > 0", body.mass));
    }
    finite_entries("centre of mass", body.center_of_mass.as_slice())?;
    finite_entries("inertia", body.inertia.as_slice())?;
    let scale = body.inertia.abs().max();
    if (body.inertia - body.inertia.transpose()).abs().max() > 1e-12 * scale {
        return Err(format!("inertia {:?}: must be symmetric", body.inertia.as_slice()));
    }
    if body.inertia.cholesky().is_none() {
        return Err(format!("inertia {:?}: must be positive definite", body.inertia.as_slice()));
    }
    Ok(())
}

fn validate_gravity(gravity: &Vector3<f64>) -> Result<(), Error> {
    finite_entries("gravity", gravity.as_slice()).map_err(|message| ParameterError::Parameter(message).into())
}
