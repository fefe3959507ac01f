//! Inverse dynamics by the recursive Newton-Euler algorithm, [RBDA Table 5.1].

use nalgebra::SVector;

use super::Chain;
use super::spatial::{SpatialVector, Transform};
use crate::scalar::Real;

/// The joint forces `τ = M(q) q̈ + C(q, q̇) q̇ + g(q)` that give the chain the accelerations `q̈`
/// at positions `q` and velocities `q̇` (RNEA, [RBDA Table 5.1]).
///
/// Outward pass, body by body: `vᵢ = ⁱXᵢ₋₁ vᵢ₋₁ + Sᵢ q̇ᵢ`,
/// `aᵢ = ⁱXᵢ₋₁ aᵢ₋₁ + Sᵢ q̈ᵢ + vᵢ × Sᵢ q̇ᵢ` (with `a₋₁ = −a_g`, gravity as a base acceleration)
/// and the net force `fᵢ = Iᵢ aᵢ + vᵢ ×* Iᵢ vᵢ`; inward pass: `τᵢ = Sᵢᵀ fᵢ` and
/// `fᵢ₋₁ += ⁱXᵢ₋₁ᵀ fᵢ`.
///
/// Parameters: `q` joint positions (rad or m), `dq` velocities, `ddq` accelerations; returns
/// joint torques (N m) or forces (N). Rigid-body terms only: no damping, friction or armature.
pub fn inverse_dynamics<T: Real, const N: usize>(
    chain: &Chain<N>,
    q: &SVector<T, N>,
    dq: &SVector<T, N>,
    ddq: &SVector<T, N>,
) -> SVector<T, N> {
    let transforms = chain.transforms(q);
    let mut forces = [SpatialVector::zero(); N];
    let mut velocity = SpatialVector::zero();
    let mut acceleration = chain.base_acceleration();
    for i in 0..N {
        let subspace = chain.subspace(i);
        let joint_velocity = subspace.motion(dq[i]);
        velocity = transforms[i].apply_motion(&velocity) + joint_velocity;
        acceleration = transforms[i].apply_motion(&acceleration)
            + subspace.motion(ddq[i])
            + velocity.cross_motion(&joint_velocity);
        let inertia = chain.inertia(i);
        forces[i] = inertia.apply(&acceleration) + velocity.cross_force(&inertia.apply(&velocity));
    }
    joint_forces(chain, &transforms, forces)
}

/// The generalised gravity `g(q) = ID(q, 0, 0)`: the joint forces that hold the chain still at
/// `q` (Pinocchio's `computeGeneralizedGravity`). The velocity terms of the RNEA vanish, so the
/// outward pass carries the base acceleration `−a_g` only.
pub fn gravity_torque<T: Real, const N: usize>(chain: &Chain<N>, q: &SVector<T, N>) -> SVector<T, N> {
    let transforms = chain.transforms(q);
    let mut forces = [SpatialVector::zero(); N];
    let mut acceleration = chain.base_acceleration();
    for i in 0..N {
        acceleration = transforms[i].apply_motion(&acceleration);
        forces[i] = chain.inertia(i).apply(&acceleration);
    }
    joint_forces(chain, &transforms, forces)
}

/// The inward pass of the RNEA ([RBDA Table 5.1]): `τᵢ = Sᵢᵀ fᵢ`, `fᵢ₋₁ += ⁱXᵢ₋₁ᵀ fᵢ`, from
/// the bodies' net forces `forces`.
// Never inlined: in dual numbers over many directions (the filters' Jacobians) an inlined
// pass makes one function too large for LLVM to optimise in reasonable time.
#[inline(never)]
fn joint_forces<T: Real, const N: usize>(
    chain: &Chain<N>,
    transforms: &[Transform<T>; N],
    mut forces: [SpatialVector<T>; N],
) -> SVector<T, N> {
    let mut tau = SVector::zeros();
    for i in (0..N).rev() {
        tau[i] = forces[i].project(&chain.subspace(i));
        if i > 0 {
            let on_parent = transforms[i].inverse_apply_force(&forces[i]);
            forces[i - 1] += on_parent;
        }
    }
    tau
}
