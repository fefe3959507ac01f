//! Analytic derivatives of the dynamics with respect to positions and velocities, in the base
//! frame (J. Carpentier and N. Mansard, "Analytical derivatives of rigid body dynamics
//! algorithms", Robotics: Science and Systems, 2018), for the filters' Jacobians: one pass in
//! `f64` instead of a pass in dual numbers over every state. Generic over the scalar, so that one
//! dual number through it gives the derivatives' rate along a direction (the jerk's Jacobian).

use nalgebra::storage::Storage;
use nalgebra::{Const, Matrix, Matrix3, SMatrix, SVector, Vector3};

use super::Chain;
use super::spatial::{RigidInertia, SpatialVector, Subspace, Transform, cross_matrix};
use crate::scalar::Real;

/// The forward dynamics and its derivatives at one point, [`forward_dynamics_derivatives`]:
/// `q̈` and the pieces of `dq̈ = (M + B)⁻¹ (dτ − ∂ID/∂q dq − ∂ID/∂q̇ dq̇)`, kept apart so that a
/// derivative along many directions ([`DynamicsDerivatives::along`]) multiplies by `(M + B)⁻¹`
/// once.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DynamicsDerivatives<T: Real, const N: usize> {
    /// `q̈ = (M(q) + B)⁻¹ (τ − C(q, q̇) q̇ − g(q))`.
    pub acceleration: SVector<T, N>,
    /// `∂ID/∂q`, the inverse dynamics' derivative by positions at `(q, q̇, q̈)`.
    pub torque_by_position: SMatrix<T, N, N>,
    /// `∂ID/∂q̇`, by velocities.
    pub torque_by_velocity: SMatrix<T, N, N>,
    /// `∂q̈/∂τ = (M + B)⁻¹`.
    pub by_torque: SMatrix<T, N, N>,
}

impl<T: Real, const N: usize> DynamicsDerivatives<T, N> {
    /// `∂q̈/∂q = −(M + B)⁻¹ ∂ID/∂q`.
    pub fn by_position(&self) -> SMatrix<T, N, N> {
        -(self.by_torque * self.torque_by_position)
    }

    /// `∂q̈/∂q̇ = −(M + B)⁻¹ ∂ID/∂q̇`.
    pub fn by_velocity(&self) -> SMatrix<T, N, N> {
        -(self.by_torque * self.torque_by_velocity)
    }
}

impl<const N: usize> DynamicsDerivatives<f64, N> {
    /// `q̈`'s derivative along `C` directions, given as the columns of the rates of the
    /// positions, velocities and torques: `(M + B)⁻¹ (T_τ − ∂ID/∂q T_q − ∂ID/∂q̇ T_q̇)`, three
    /// `N × N × C` products (the product with [`Self::by_position`] and [`Self::by_velocity`]
    /// would cost two more `N × N × N` ones).
    pub fn along<const C: usize, P, V>(
        &self,
        positions: &Matrix<f64, Const<N>, Const<C>, P>,
        velocities: &Matrix<f64, Const<N>, Const<C>, V>,
        torques: &SMatrix<f64, N, C>,
    ) -> SMatrix<f64, N, C>
    where
        P: Storage<f64, Const<N>, Const<C>>,
        V: Storage<f64, Const<N>, Const<C>>,
    {
        let mut rate = *torques;
        rate.gemm(-1.0, &self.torque_by_position, positions, 1.0);
        rate.gemm(-1.0, &self.torque_by_velocity, velocities, 1.0);
        self.by_torque * rate
    }
}

/// The kinematics, inertias and forces of the RNEA in the base frame.
struct BaseFrame<T: Real, const N: usize> {
    subspaces: [SpatialVector<T>; N],
    inertias: [RigidInertia<T>; N],
    velocities: [SpatialVector<T>; N],
    accelerations: [SpatialVector<T>; N],
    /// `Iᵢ vᵢ`.
    momenta: [SpatialVector<T>; N],
    /// `Fᵢ = Σ_{k ≥ i} fᵢ`, the force that joint `i` transmits.
    transmitted: [SpatialVector<T>; N],
}

/// A linear map `u ↦ [A ω_u; −2 f × ω_u]` on motions `u = [ω_u; ν_u]`: a body's coupling of
/// [`BaseFrame::coupling`], or a sum of them (linear in `A` and `f`).
#[derive(Clone, Copy)]
struct Coupling<T: Real> {
    angular: Matrix3<T>,
    momentum: Vector3<T>,
}

impl<T: Real> Coupling<T> {
    fn zero() -> Self {
        Self { angular: Matrix3::zeros(), momentum: Vector3::zeros() }
    }

    fn apply(&self, motion: &SpatialVector<T>) -> SpatialVector<T> {
        let spin = &motion.angular;
        SpatialVector::new(self.angular * spin, self.momentum.cross(spin) * T::from(-2.0))
    }

    /// The angular part of `Bᵀ s` (its linear part is zero): `Aᵀ s_ω + 2 f × s_ν`.
    fn transpose_apply(&self, motion: &SpatialVector<T>) -> Vector3<T> {
        self.angular.tr_mul(&motion.angular) + self.momentum.cross(&motion.linear) * T::from(2.0)
    }
}

impl<T: Real> std::ops::AddAssign for Coupling<T> {
    fn add_assign(&mut self, other: Self) {
        self.angular += other.angular;
        self.momentum += other.momentum;
    }
}

/// The base-frame velocities and velocity-product accelerations at `(q, q̇)` with `q̈ = 0`:
/// `vᵢ = vᵢ₋₁ + Sᵢ q̇ᵢ`, `aᵢ = aᵢ₋₁ + vᵢ × Sᵢ q̇ᵢ`, `a₋₁ = −a_g` ([RBDA §5.3], the RNEA in
/// base coordinates, where `Ṡᵢ = vᵢ × Sᵢ`). `Sᵢ` and `Iᵢ` are body `i`'s subspace and inertia
/// moved to the base frame and taken about its origin.
fn base_frame<T: Real, const N: usize>(chain: &Chain<N>, q: &SVector<T, N>, dq: &SVector<T, N>) -> BaseFrame<T, N> {
    let transforms = chain.transforms(q);
    let mut frame = BaseFrame {
        subspaces: [SpatialVector::zero(); N],
        inertias: [RigidInertia::zero(); N],
        velocities: [SpatialVector::zero(); N],
        accelerations: [SpatialVector::zero(); N],
        momenta: [SpatialVector::zero(); N],
        transmitted: [SpatialVector::zero(); N],
    };
    let mut rotation = nalgebra::Matrix3::identity();
    let mut origin = nalgebra::Vector3::zeros();
    let mut velocity = SpatialVector::zero();
    let mut acceleration = chain.base_acceleration();
    for i in 0..N {
        // Body i in the base: R_i = R_{i−1} E_iᵀ, p_i = p_{i−1} + R_{i−1} r_i.
        origin += rotation * transforms[i].translation;
        rotation *= transforms[i].rotation.transpose();
        let subspace = match chain.subspace::<T>(i) {
            Subspace::Angular(axis) => {
                let axis = rotation * axis;
                SpatialVector::new(axis, origin.cross(&axis))
            }
            Subspace::Linear(axis) => SpatialVector::new(nalgebra::Vector3::zeros(), rotation * axis),
        };
        let to_body = Transform { rotation: rotation.transpose(), translation: origin };
        let inertia = chain.inertia::<T>(i).to_parent(&to_body);
        let joint_velocity = scaled(&subspace, dq[i]);
        velocity += joint_velocity;
        acceleration += velocity.cross_motion(&joint_velocity);
        frame.subspaces[i] = subspace;
        frame.inertias[i] = inertia;
        frame.velocities[i] = velocity;
        frame.accelerations[i] = acceleration;
        frame.momenta[i] = inertia.apply(&velocity);
    }
    frame
}

impl<T: Real, const N: usize> BaseFrame<T, N> {
    /// Adds `Sᵢ q̈ᵢ` to every body's acceleration and all inboard joints' (`aᵢ += Σ_{k ≤ i} Sₖ q̈ₖ`).
    fn add_accelerations(&mut self, ddq: &SVector<T, N>) {
        let mut added = SpatialVector::zero();
        for i in 0..N {
            added += scaled(&self.subspaces[i], ddq[i]);
            self.accelerations[i] += added;
        }
    }

    /// The RNEA's inward pass at the accelerations set: the forces `fᵢ = Iᵢ aᵢ + vᵢ ×* Iᵢ vᵢ`,
    /// their sums `Fᵢ` (kept) and the joint forces `τᵢ = Sᵢᵀ Fᵢ`.
    fn joint_forces(&mut self) -> SVector<T, N> {
        let mut transmitted = SpatialVector::zero();
        let mut tau = SVector::zeros();
        for i in (0..N).rev() {
            transmitted +=
                self.inertias[i].apply(&self.accelerations[i]) + self.velocities[i].cross_force(&self.momenta[i]);
            self.transmitted[i] = transmitted;
            tau[i] = transmitted.dot(&self.subspaces[i]);
        }
        tau
    }

    /// `M(q)` by composite inertias in the base frame: `Mᵢⱼ = Sⱼᵀ Iᶜᵢ Sᵢ` for `j ≤ i`, with
    /// `Iᶜᵢ = Σ_{k ≥ i} Iₖ` ([RBDA Table 6.2], no transforms needed in one frame).
    fn mass_matrix(&self) -> SMatrix<T, N, N> {
        let mut matrix = SMatrix::zeros();
        let mut composite = RigidInertia::zero();
        for i in (0..N).rev() {
            composite += self.inertias[i];
            let force = composite.apply(&self.subspaces[i]);
            for j in 0..=i {
                let entry = force.dot(&self.subspaces[j]);
                matrix[(i, j)] = entry;
                matrix[(j, i)] = entry;
            }
        }
        matrix
    }

    /// `(∂τ/∂q, ∂τ/∂q̇)` of the RNEA at the accelerations already set, in `O(N)` spatial
    /// products and `O(N²)` dot products (Carpentier & Mansard 2018, in the base frame of
    /// Featherstone's notation). Turning joint `j` (screw `w = Sⱼ`) turns everything outboard
    /// of it, so for `i ≥ j` each `fᵢ` turns as a force (`w ×* fᵢ`) but for the inboard motion
    /// that does not turn: `v_p, a_p` of body `j − 1` (the base: `0`, `−a_g`). With
    /// `uⱼ = w × v_p`, `cⱼ = w × a_p − uⱼ × v_p`, `dⱼ = 2 vⱼ × w` and the body's coupling
    /// `Bᵢ(u) = Iᵢ (u × vᵢ) + u ×* hᵢ + vᵢ ×* Iᵢ u` (`hᵢ = Iᵢ vᵢ`, [`BaseFrame::coupling`]):
    ///
    /// ```text
    /// ∂fᵢ/∂qⱼ = w ×* fᵢ − Iᵢ cⱼ − Bᵢ uⱼ          ∂fᵢ/∂q̇ⱼ = Bᵢ w + Iᵢ dⱼ          (i ≥ j)
    /// ```
    ///
    /// Summed outboard into composites `Iᶜₖ = Σ_{i ≥ k} Iᵢ`, `Bᶜₖ = Σ_{i ≥ k} Bᵢ`, with
    /// `∂τₖ/∂qⱼ = (∂Sₖ/∂qⱼ)ᵀ Fₖ + Sₖᵀ Σ_{i ≥ max(j, k)} ∂fᵢ/∂qⱼ` and `∂Sₖ/∂qⱼ = w × Sₖ` for
    /// `k ≥ j`, whose term cancels `Sₖᵀ (w ×* Fₖ)`:
    ///
    /// ```text
    /// k ≥ j:  ∂τₖ/∂qⱼ = −(Iᶜₖ Sₖ)ᵀ cⱼ − (Bᶜₖᵀ Sₖ)ᵀ uⱼ       ∂τₖ/∂q̇ⱼ = (Bᶜₖᵀ Sₖ)ᵀ w + (Iᶜₖ Sₖ)ᵀ dⱼ
    /// k < j:  ∂τₖ/∂qⱼ = Sₖᵀ (w ×* Fⱼ − Iᶜⱼ cⱼ − Bᶜⱼ uⱼ)      ∂τₖ/∂q̇ⱼ = Sₖᵀ (Bᶜⱼ w + Iᶜⱼ dⱼ)
    /// ```
    fn inverse_dynamics_derivatives(&self, base: &SpatialVector<T>) -> (SMatrix<T, N, N>, SMatrix<T, N, N>) {
        let mut composites = [(RigidInertia::zero(), Coupling::zero()); N];
        let mut composite = (RigidInertia::zero(), Coupling::zero());
        for k in (0..N).rev() {
            composite.0 += self.inertias[k];
            composite.1 += self.coupling(k);
            composites[k] = composite;
        }
        let inertial: [SpatialVector<T>; N] = std::array::from_fn(|k| composites[k].0.apply(&self.subspaces[k]));
        let coupled: [Vector3<T>; N] = std::array::from_fn(|k| composites[k].1.transpose_apply(&self.subspaces[k]));
        let mut by_position = SMatrix::zeros();
        let mut by_velocity = SMatrix::zeros();
        for j in 0..N {
            let w = self.subspaces[j];
            let (parent_velocity, parent_acceleration) = if j == 0 {
                (SpatialVector::zero(), *base)
            } else {
                (self.velocities[j - 1], self.accelerations[j - 1])
            };
            let turned = w.cross_motion(&parent_velocity);
            let carried = w.cross_motion(&parent_acceleration) - turned.cross_motion(&parent_velocity);
            let own = scaled(&self.velocities[j].cross_motion(&w), T::from(2.0));
            for k in j..N {
                by_position[(k, j)] = -(inertial[k].dot(&carried) + coupled[k].dot(&turned.angular));
                by_velocity[(k, j)] = coupled[k].dot(&w.angular) + inertial[k].dot(&own);
            }
            if j == 0 {
                continue;
            }
            let (inertia, coupling) = &composites[j];
            let position = w.cross_force(&self.transmitted[j]) - inertia.apply(&carried) - coupling.apply(&turned);
            let velocity = coupling.apply(&w) + inertia.apply(&own);
            for k in 0..j {
                by_position[(k, j)] = position.dot(&self.subspaces[k]);
                by_velocity[(k, j)] = velocity.dot(&self.subspaces[k]);
            }
        }
        (by_position, by_velocity)
    }

    /// Body `i`'s coupling `Bᵢ(u) = Iᵢ (u × vᵢ) + u ×* hᵢ + vᵢ ×* Iᵢ u` ([`Coupling`]). With
    /// `vᵢ = [ω; ν]`, `Iᵢ` of mass `m`, first moment `c` and rotational inertia `Ī`, and
    /// `hᵢ = [n; f]`, the `u = [0; ν_u]` part cancels (`f = m ν − c × ω`) and what is left is
    /// `Bᵢ(u) = [A ω_u; −2 f × ω_u]`, `A = [ω]× Ī − Ī [ω]× − (c νᵀ + ν cᵀ) + 2 (c · ν) 1 − [n]×`
    /// (from `[a]× [b]× = b aᵀ − (a · b) 1`).
    fn coupling(&self, i: usize) -> Coupling<T> {
        let (inertia, velocity, momentum) = (&self.inertias[i], &self.velocities[i], &self.momenta[i]);
        let (c, nu) = (&inertia.first_moment, &velocity.linear);
        let spin = cross_matrix(&velocity.angular);
        let shift = c * nu.transpose() + nu * c.transpose() - Matrix3::from_diagonal_element(c.dot(nu) * T::from(2.0));
        Coupling {
            angular: spin * inertia.rotational - inertia.rotational * spin - shift - cross_matrix(&momentum.angular),
            momentum: momentum.linear,
        }
    }
}

/// The forward dynamics `q̈ = (M(q) + B)⁻¹ (τ − C(q, q̇) q̇ − g(q))` of the chain with the
/// armature `B = diag(armature)` (`≥ 0`), and its exact derivatives by positions, velocities
/// and torques, from `M(q) q̈ + B q̈ = τ − c(q, q̇)`:
///
/// ```text
/// ∂q̈/∂q = −(M + B)⁻¹ ∂ID/∂q (q, q̇, q̈),   ∂q̈/∂q̇ = −(M + B)⁻¹ ∂ID/∂q̇,   ∂q̈/∂τ = (M + B)⁻¹
/// ```
///
/// One RNEA in the base frame gives the bias `c = ID(q, q̇, 0)`, the composite inertias give
/// `M`, and the analytic derivatives of `ID` ([`BaseFrame::inverse_dynamics_derivatives`],
/// Carpentier & Mansard 2018) cost `O(N²)` spatial products, where a dual-number pass over
/// `2N` directions costs `2N` RNEAs in wide numbers. Every entry is NaN if `M + B` is not
/// positive definite (not for a valid chain; [`inverse_spd`]), for the caller's finiteness check
/// to report. The result keeps `∂ID/∂q`, `∂ID/∂q̇` and `(M + B)⁻¹` apart: the products are
/// [`DynamicsDerivatives::by_position`] and [`DynamicsDerivatives::by_velocity`].
pub fn forward_dynamics_derivatives<T: Real, const N: usize>(
    chain: &Chain<N>,
    q: &SVector<T, N>,
    dq: &SVector<T, N>,
    tau: &SVector<T, N>,
    armature: &SVector<f64, N>,
) -> DynamicsDerivatives<T, N> {
    let mut frame = base_frame(chain, q, dq);
    let inertia = frame.mass_matrix() + SMatrix::from_diagonal(&armature.map(T::from));
    // c = ID(q, q̇, 0): the frame's accelerations are the velocity products alone.
    let bias = frame.joint_forces();
    let by_torque = inverse_spd(&inertia);
    let acceleration = by_torque * (tau - bias);
    frame.add_accelerations(&acceleration);
    frame.joint_forces();
    let (position, velocity) = frame.inverse_dynamics_derivatives(&chain.base_acceleration());
    DynamicsDerivatives { acceleration, torque_by_position: position, torque_by_velocity: velocity, by_torque }
}

/// The inverse of a symmetric positive definite matrix by `LDLᵀ` (no square root, so that dual
/// numbers pass through cheaply), or NaN everywhere if a pivot is not positive: never for the
/// mass matrix of a valid chain plus a non-negative armature, and the caller's finiteness check
/// reports it.
pub(crate) fn inverse_spd<T: Real, const N: usize>(a: &SMatrix<T, N, N>) -> SMatrix<T, N, N> {
    let mut l = SMatrix::<T, N, N>::identity();
    let mut d = SVector::<T, N>::zeros();
    for j in 0..N {
        let mut pivot = a[(j, j)];
        for k in 0..j {
            pivot -= l[(j, k)] * l[(j, k)] * d[k];
        }
        if pivot.re() <= 0.0 || !pivot.re().is_finite() {
            return SMatrix::repeat(T::from(f64::NAN));
        }
        d[j] = pivot;
        for i in j + 1..N {
            let mut entry = a[(i, j)];
            for k in 0..j {
                entry -= l[(i, k)] * l[(j, k)] * d[k];
            }
            l[(i, j)] = entry / pivot;
        }
    }
    let mut inverse = SMatrix::<T, N, N>::identity();
    for mut column in inverse.column_iter_mut() {
        for i in 0..N {
            for k in 0..i {
                let step = l[(i, k)] * column[k];
                column[i] -= step;
            }
        }
        for i in 0..N {
            column[i] /= d[i];
        }
        for i in (0..N).rev() {
            for k in i + 1..N {
                let step = l[(k, i)] * column[k];
                column[i] -= step;
            }
        }
    }
    inverse
}

fn scaled<T: Real>(vector: &SpatialVector<T>, factor: T) -> SpatialVector<T> {
    SpatialVector::new(vector.angular * factor, vector.linear * factor)
}
