//! Forward dynamics by the articulated-body algorithm, [RBDA Table 7.1].

use nalgebra::SVector;

use super::Chain;
use super::spatial::{ArticulatedInertia, SpatialVector};
use crate::scalar::Real;

/// The accelerations `q̈ = M(q)⁻¹ (τ − C(q, q̇) q̇ − g(q))` of the chain under joint forces `τ`
/// (ABA, [RBDA Table 7.1]), in O(N) and without forming `M`.
///
/// Pass 1 (outward): `vᵢ = ⁱXᵢ₋₁ vᵢ₋₁ + Sᵢ q̇ᵢ`, the velocity-product acceleration
/// `cᵢ = vᵢ × Sᵢ q̇ᵢ`, `Iᴬᵢ = Iᵢ` and the bias force `pᴬᵢ = vᵢ ×* Iᵢ vᵢ`.
/// Pass 2 (inward): `Uᵢ = Iᴬᵢ Sᵢ`, `Dᵢ = Sᵢᵀ Uᵢ`, `uᵢ = τᵢ − Sᵢᵀ pᴬᵢ`; the parent receives
/// `Iᵃ = Iᴬᵢ − Uᵢ Uᵢᵀ / Dᵢ` as `ⁱXᵢ₋₁ᵀ Iᵃ ⁱXᵢ₋₁` and `pᵃ = pᴬᵢ + Iᵃ cᵢ + Uᵢ uᵢ / Dᵢ` as
/// `ⁱXᵢ₋₁ᵀ pᵃ`.
/// Pass 3 (outward, from `a₋₁ = −a_g`): `a' = ⁱXᵢ₋₁ aᵢ₋₁ + cᵢ`, `q̈ᵢ = (uᵢ − Uᵢᵀ a') / Dᵢ`,
/// `aᵢ = a' + Sᵢ q̈ᵢ`.
///
/// Parameters: `q` positions (rad or m), `dq` velocities, `tau` joint torques (N m) or forces
/// (N); returns the accelerations. `Dᵢ > 0` holds for every valid chain (each body has a
/// positive definite inertia), so the divisions are safe.
// Never inlined: in dual numbers over many directions (the filters' Jacobians) an inlined
// pass makes one function too large for LLVM to optimise in reasonable time.
#[inline(never)]
pub fn forward_dynamics<T: Real, const N: usize>(
    chain: &Chain<N>,
    q: &SVector<T, N>,
    dq: &SVector<T, N>,
    tau: &SVector<T, N>,
) -> SVector<T, N> {
    let transforms = chain.transforms(q);
    let mut bias_accelerations = [SpatialVector::zero(); N];
    let mut inertias: [ArticulatedInertia<T>; N] = std::array::from_fn(|i| ArticulatedInertia::from(&chain.inertia(i)));
    let mut bias_forces = [SpatialVector::zero(); N];
    let mut velocity = SpatialVector::zero();
    for i in 0..N {
        let joint_velocity = chain.subspace(i).motion(dq[i]);
        velocity = transforms[i].apply_motion(&velocity) + joint_velocity;
        bias_accelerations[i] = velocity.cross_motion(&joint_velocity);
        bias_forces[i] = velocity.cross_force(&chain.inertia(i).apply(&velocity));
    }
    let mut projected = [SpatialVector::zero(); N];
    let mut pivots = [T::one(); N];
    let mut residuals = [T::zero(); N];
    for i in (0..N).rev() {
        let subspace = chain.subspace(i);
        projected[i] = inertias[i].apply(&subspace.motion(T::one()));
        pivots[i] = projected[i].project(&subspace);
        residuals[i] = tau[i] - bias_forces[i].project(&subspace);
        if i > 0 {
            let passed = inertias[i].minus_rank_one(&projected[i], pivots[i]);
            let force =
                bias_forces[i] + passed.apply(&bias_accelerations[i]) + scaled(&projected[i], residuals[i] / pivots[i]);
            let (inertia_on_parent, force_on_parent) =
                (passed.to_parent(&transforms[i]), transforms[i].inverse_apply_force(&force));
            inertias[i - 1] += inertia_on_parent;
            bias_forces[i - 1] += force_on_parent;
        }
    }
    let mut ddq = SVector::zeros();
    let mut acceleration = chain.base_acceleration();
    for i in 0..N {
        let passed_on = transforms[i].apply_motion(&acceleration) + bias_accelerations[i];
        ddq[i] = (residuals[i] - projected[i].dot(&passed_on)) / pivots[i];
        acceleration = passed_on + chain.subspace(i).motion(ddq[i]);
    }
    ddq
}

fn scaled<T: Real>(vector: &SpatialVector<T>, factor: T) -> SpatialVector<T> {
    SpatialVector::new(vector.angular * factor, vector.linear * factor)
}
