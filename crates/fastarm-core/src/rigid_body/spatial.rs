//! Spatial (6D) algebra in the compact forms of Featherstone (2008), ch. 2: motion and force
//! vectors as two 3-vectors, Plücker transforms as a rotation and a translation, rigid-body
//! inertias as mass, first moment and rotational inertia, articulated inertias as three 3x3
//! blocks. Nothing here builds a 6x6 matrix: every operation works on the 3D parts, which is
//! what keeps a dual-number evaluation of the dynamics cheap.
//!
//! Ordering and frames: a spatial vector is `[angular; linear]` (Featherstone's convention;
//! Pinocchio orders its 6-vectors `[linear; angular]`), both parts expressed in one body frame
//! and taken about that frame's origin.

use nalgebra::{Matrix3, SVector, Vector3};

use crate::scalar::Real;

/// `[v]×`, the 3x3 matrix of the cross product `v × ·`.
pub(super) fn cross_matrix<T: Real>(v: &Vector3<T>) -> Matrix3<T> {
    let zero = T::zero();
    Matrix3::new(zero, -v[2], v[1], v[2], zero, -v[0], -v[1], v[0], zero)
}

/// A spatial vector, motion `[ω; v]` or force `[n; f]`, about the origin of its frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpatialVector<T: Real> {
    /// Angular part: the angular velocity ω (motion) or the moment n about the origin (force).
    pub angular: Vector3<T>,
    /// Linear part: the velocity v of the body point at the origin (motion) or the force f.
    pub linear: Vector3<T>,
}

impl<T: Real> SpatialVector<T> {
    /// The spatial vector `[angular; linear]`.
    pub fn new(angular: Vector3<T>, linear: Vector3<T>) -> Self {
        Self { angular, linear }
    }

    /// The zero vector.
    pub fn zero() -> Self {
        Self::new(Vector3::zeros(), Vector3::zeros())
    }

    /// The six coordinates `[angular; linear]`.
    pub fn to_vector(&self) -> SVector<T, 6> {
        let (a, l) = (&self.angular, &self.linear);
        SVector::from([a[0], a[1], a[2], l[0], l[1], l[2]])
    }

    /// `self · other`: the power of a force on a motion (or the reverse).
    pub fn dot(&self, other: &Self) -> T {
        self.angular.dot(&other.angular) + self.linear.dot(&other.linear)
    }

    /// The motion cross product `m₁ × m₂ = [ω₁ × ω₂; ω₁ × v₂ + v₁ × ω₂]` (Featherstone ch. 2,
    /// "Spatial cross products"), the rate of change of a motion vector `m₂` fixed in a body
    /// moving with `m₁`.
    pub fn cross_motion(&self, motion: &Self) -> Self {
        Self::new(
            self.angular.cross(&motion.angular),
            self.angular.cross(&motion.linear) + self.linear.cross(&motion.angular),
        )
    }

    /// The force cross product `m × f = [ω × n + v × f; ω × f]` (Featherstone ch. 2), the dual
    /// of [`SpatialVector::cross_motion`].
    pub fn cross_force(&self, force: &Self) -> Self {
        Self::new(
            self.angular.cross(&force.angular) + self.linear.cross(&force.linear),
            self.angular.cross(&force.linear),
        )
    }

    /// `self · s` for a joint's motion subspace `s` (one unit axis, angular or linear).
    pub fn project(&self, subspace: &Subspace<T>) -> T {
        match subspace {
            Subspace::Angular(axis) => self.angular.dot(axis),
            Subspace::Linear(axis) => self.linear.dot(axis),
        }
    }
}

impl<T: Real> std::ops::Add for SpatialVector<T> {
    type Output = Self;
    fn add(self, other: Self) -> Self {
        Self::new(self.angular + other.angular, self.linear + other.linear)
    }
}

impl<T: Real> std::ops::AddAssign for SpatialVector<T> {
    fn add_assign(&mut self, other: Self) {
        self.angular += other.angular;
        self.linear += other.linear;
    }
}

impl<T: Real> std::ops::Sub for SpatialVector<T> {
    type Output = Self;
    fn sub(self, other: Self) -> Self {
        Self::new(self.angular - other.angular, self.linear - other.linear)
    }
}

/// The motion subspace `S` of a one-degree-of-freedom joint, in the child body's frame: a unit
/// axis of rotation (revolute, `S = [a; 0]`) or of translation (prismatic, `S = [0; a]`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Subspace<T: Real> {
    /// Revolute joint: `S = [a; 0]`.
    Angular(Vector3<T>),
    /// Prismatic joint: `S = [0; a]`.
    Linear(Vector3<T>),
}

impl<T: Real> Subspace<T> {
    /// The motion `S q̇` of the joint at rate `rate`.
    pub fn motion(&self, rate: T) -> SpatialVector<T> {
        match self {
            Subspace::Angular(axis) => SpatialVector::new(axis * rate, Vector3::zeros()),
            Subspace::Linear(axis) => SpatialVector::new(Vector3::zeros(), axis * rate),
        }
    }
}

/// A Plücker transform `ᴮXᴬ` from frame A to frame B (Featherstone ch. 2, "Coordinate
/// transforms"): `E` rotates A coordinates into B coordinates and `r` is B's origin relative to
/// A's, in A coordinates, so that `ᴮXᴬ = [E 0; −E r× E]` and `ᴮXᴬ* = [E −E r×; 0 E]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transform<T: Real> {
    /// `E`, A coordinates to B coordinates.
    pub rotation: Matrix3<T>,
    /// `r`, B's origin from A's, in A coordinates.
    pub translation: Vector3<T>,
}

impl<T: Real> Transform<T> {
    /// A motion vector in A coordinates to B: `[E ω; E (v − r × ω)]`.
    pub fn apply_motion(&self, motion: &SpatialVector<T>) -> SpatialVector<T> {
        let linear = motion.linear - self.translation.cross(&motion.angular);
        SpatialVector::new(self.rotation * motion.angular, self.rotation * linear)
    }

    /// A force vector in B coordinates back to A (`ᴬXᴮ* = (ᴮXᴬ)ᵀ`): `[Eᵀn + r × Eᵀf; Eᵀf]`.
    pub fn inverse_apply_force(&self, force: &SpatialVector<T>) -> SpatialVector<T> {
        let linear = self.rotation.tr_mul(&force.linear);
        let angular = self.rotation.tr_mul(&force.angular) + self.translation.cross(&linear);
        SpatialVector::new(angular, linear)
    }
}

/// The spatial inertia of a rigid body about the origin of its frame, in the form
/// `I = [Ī  h×; h×ᵀ  m 1]` (Featherstone ch. 2, "Spatial inertia"): mass `m`, first moment
/// `h = m c` (`c` the centre of mass) and rotational inertia `Ī = I_c − m c× c×` about the origin.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidInertia<T: Real> {
    /// Mass `m`.
    pub mass: T,
    /// First moment of mass `h = m c` about the origin.
    pub first_moment: Vector3<T>,
    /// Rotational inertia `Ī` about the origin (not about the centre of mass).
    pub rotational: Matrix3<T>,
}

impl RigidInertia<f64> {
    /// The inertia of a body of mass `mass` whose centre of mass is at `center` and whose
    /// rotational inertia about the centre of mass is `about_center`, all in the body frame.
    pub fn from_center_of_mass(mass: f64, center: &Vector3<f64>, about_center: &Matrix3<f64>) -> Self {
        let first_moment = center * mass;
        let c = cross_matrix(center);
        Self { mass, first_moment, rotational: about_center - c * c * mass }
    }

    /// The same inertia in scalar `T` (exact: `T::from(f64)` carries no derivative).
    pub fn cast<T: Real>(&self) -> RigidInertia<T> {
        RigidInertia {
            mass: T::from(self.mass),
            first_moment: self.first_moment.map(T::from),
            rotational: self.rotational.map(T::from),
        }
    }
}

impl<T: Real> RigidInertia<T> {
    /// The zero inertia (a massless frame).
    pub fn zero() -> Self {
        Self { mass: T::zero(), first_moment: Vector3::zeros(), rotational: Matrix3::zeros() }
    }

    /// The momentum `I m = [Ī ω + h × v; m v − h × ω]` of the body moving with `motion`.
    pub fn apply(&self, motion: &SpatialVector<T>) -> SpatialVector<T> {
        let h = &self.first_moment;
        SpatialVector::new(
            self.rotational * motion.angular + h.cross(&motion.linear),
            motion.linear * self.mass - h.cross(&motion.angular),
        )
    }

    /// The inertia in the parent frame A, given the transform `ᴮXᴬ` from A to this body's frame
    /// B: `ᴮXᴬᵀ I ᴮXᴬ`, which for a rigid body keeps the rigid form: `h_A = Eᵀh + m r` and
    /// `Ī_A = EᵀĪE − (r h'ᵀ + h' rᵀ) + 2 (h'·r) 1 − m (r rᵀ − |r|² 1)` with `h' = Eᵀh`, the
    /// parallel-axis theorem for a shift of the reference point by `r`.
    pub fn to_parent(&self, transform: &Transform<T>) -> Self {
        let e = &transform.rotation;
        let r = &transform.translation;
        let h = e.tr_mul(&self.first_moment);
        let rotated = e.tr_mul(&(self.rotational * e));
        let outer = r * h.transpose() + h * r.transpose();
        let diagonal = h.dot(r) * T::from(2.0) + r.dot(r) * self.mass;
        let shifted = rotated - outer - r * r.transpose() * self.mass + Matrix3::from_diagonal_element(diagonal);
        Self { mass: self.mass, first_moment: h + r * self.mass, rotational: shifted }
    }
}

impl<T: Real> std::ops::AddAssign for RigidInertia<T> {
    fn add_assign(&mut self, other: Self) {
        self.mass += other.mass;
        self.first_moment += other.first_moment;
        self.rotational += other.rotational;
    }
}

/// A symmetric 6x6 spatial inertia `[A B; Bᵀ C]` in three 3x3 blocks: the articulated-body
/// inertias of the ABA (Featherstone ch. 7), which lose the rigid-body form.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArticulatedInertia<T: Real> {
    /// `A`, the angular-angular block (symmetric).
    pub angular: Matrix3<T>,
    /// `B`, the angular-linear block.
    pub coupling: Matrix3<T>,
    /// `C`, the linear-linear block (symmetric).
    pub linear: Matrix3<T>,
}

impl<T: Real> From<&RigidInertia<T>> for ArticulatedInertia<T> {
    fn from(rigid: &RigidInertia<T>) -> Self {
        Self {
            angular: rigid.rotational,
            coupling: cross_matrix(&rigid.first_moment),
            linear: Matrix3::from_diagonal_element(rigid.mass),
        }
    }
}

impl<T: Real> ArticulatedInertia<T> {
    /// The force `[A ω + B v; Bᵀ ω + C v]` of `motion`.
    pub fn apply(&self, motion: &SpatialVector<T>) -> SpatialVector<T> {
        SpatialVector::new(
            self.angular * motion.angular + self.coupling * motion.linear,
            self.coupling.tr_mul(&motion.angular) + self.linear * motion.linear,
        )
    }

    /// `I − U Uᵀ / D`: the inertia that a body passes on to its parent through a joint with
    /// `U = I S` and `D = Sᵀ U` (Featherstone Table 7.1, the `Iᵃ` of the second pass).
    pub fn minus_rank_one(&self, u: &SpatialVector<T>, d: T) -> Self {
        let (ua, ul) = (&u.angular, &u.linear);
        let inverse = T::one() / d;
        Self {
            angular: self.angular - ua * ua.transpose() * inverse,
            coupling: self.coupling - ua * ul.transpose() * inverse,
            linear: self.linear - ul * ul.transpose() * inverse,
        }
    }

    /// `ᴮXᴬᵀ I ᴮXᴬ` in the parent frame A. With `A' = EᵀAE`, `B' = EᵀBE`, `C' = EᵀCE` and
    /// `R = r×` (`Rᵀ = −R`): `A_A = A' − Z − Zᵀ − R C' R` with `Z = B'R`, `B_A = B' + R C'`,
    /// `C_A = C'`. The products with `R` are cross products column by column, `R M = [r × mⱼ]`,
    /// with `Zᵀ = −R B'ᵀ` and `R C' R = −R (R C')ᵀ` (`C'` symmetric).
    pub fn to_parent(&self, transform: &Transform<T>) -> Self {
        let e = &transform.rotation;
        let r = &transform.translation;
        let rotate = |m: &Matrix3<T>| e.tr_mul(&(m * e));
        let turn = |m: &Matrix3<T>| {
            Matrix3::from_columns(&[r.cross(&m.column(0)), r.cross(&m.column(1)), r.cross(&m.column(2))])
        };
        let (a, b, c) = (rotate(&self.angular), rotate(&self.coupling), rotate(&self.linear));
        let rc = turn(&c);
        let z_transposed = -turn(&b.transpose());
        let rcr = -turn(&rc.transpose());
        Self { angular: a - z_transposed.transpose() - z_transposed - rcr, coupling: b + rc, linear: c }
    }
}

impl<T: Real> std::ops::AddAssign for ArticulatedInertia<T> {
    fn add_assign(&mut self, other: Self) {
        self.angular += other.angular;
        self.coupling += other.coupling;
        self.linear += other.linear;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn transform() -> Transform<f64> {
        let rotation = nalgebra::Rotation3::from_euler_angles(0.3, -0.7, 1.1).into_inner();
        Transform { rotation, translation: Vector3::new(0.2, -0.5, 0.9) }
    }

    /// The 6x6 matrix `ᴮXᴬ` of a transform, for checking the compact forms.
    fn matrix(x: &Transform<f64>) -> nalgebra::SMatrix<f64, 6, 6> {
        let mut m = nalgebra::SMatrix::<f64, 6, 6>::zeros();
        let e = x.rotation;
        m.fixed_view_mut::<3, 3>(0, 0).copy_from(&e);
        m.fixed_view_mut::<3, 3>(3, 3).copy_from(&e);
        m.fixed_view_mut::<3, 3>(3, 0).copy_from(&(-e * cross_matrix(&x.translation)));
        m
    }

    fn inertia_matrix(i: &ArticulatedInertia<f64>) -> nalgebra::SMatrix<f64, 6, 6> {
        let mut m = nalgebra::SMatrix::<f64, 6, 6>::zeros();
        m.fixed_view_mut::<3, 3>(0, 0).copy_from(&i.angular);
        m.fixed_view_mut::<3, 3>(0, 3).copy_from(&i.coupling);
        m.fixed_view_mut::<3, 3>(3, 0).copy_from(&i.coupling.transpose());
        m.fixed_view_mut::<3, 3>(3, 3).copy_from(&i.linear);
        m
    }

    fn body() -> RigidInertia<f64> {
        let about_center = Matrix3::new(0.3, 0.01, -0.02, 0.01, 0.25, 0.03, -0.02, 0.03, 0.2);
        RigidInertia::from_center_of_mass(2.5, &Vector3::new(0.1, -0.3, 0.2), &about_center)
    }

    #[test]
    fn transforms_match_the_six_by_six_forms() {
        let x = transform();
        let m = SpatialVector::new(Vector3::new(0.4, -1.0, 2.0), Vector3::new(-0.3, 0.8, 0.5));
        let moved = matrix(&x) * m.to_vector();
        assert!((x.apply_motion(&m).to_vector() - moved).norm() < 1e-14);
        let back = matrix(&x).transpose() * m.to_vector();
        assert!((x.inverse_apply_force(&m).to_vector() - back).norm() < 1e-14);
    }

    #[test]
    fn inertia_transforms_match_the_six_by_six_forms() {
        let x = transform();
        let rigid = body();
        let articulated = ArticulatedInertia::from(&rigid);
        let expected = matrix(&x).transpose() * inertia_matrix(&articulated) * matrix(&x);
        let general = inertia_matrix(&articulated.to_parent(&x));
        let from_rigid = inertia_matrix(&ArticulatedInertia::from(&rigid.to_parent(&x)));
        assert!((general - expected).norm() < 1e-13, "{}", general - expected);
        assert!((from_rigid - expected).norm() < 1e-13, "{}", from_rigid - expected);
        let m = SpatialVector::new(Vector3::new(0.4, -1.0, 2.0), Vector3::new(-0.3, 0.8, 0.5));
        assert!((rigid.apply(&m).to_vector() - inertia_matrix(&articulated) * m.to_vector()).norm() < 1e-14);
    }

    #[test]
    fn cross_products_are_dual() {
        let a: SpatialVector<f64> = SpatialVector::new(Vector3::new(0.4, -1.0, 2.0), Vector3::new(-0.3, 0.8, 0.5));
        let b = SpatialVector::new(Vector3::new(1.4, 0.2, -0.6), Vector3::new(0.7, -0.1, 0.9));
        let f = SpatialVector::new(Vector3::new(-0.2, 0.3, 1.5), Vector3::new(0.6, 0.4, -1.2));
        // (a × b) · f = −b · (a ×* f), the defining property of ×*.
        assert!((a.cross_motion(&b).dot(&f) + b.dot(&a.cross_force(&f))).abs() < 1e-14);
    }
}
