//! The joint-space mass matrix by the composite-rigid-body algorithm, [RBDA Table 6.2].

use nalgebra::{SMatrix, SVector};

use super::Chain;
use super::spatial::RigidInertia;
use crate::scalar::Real;

/// The joint-space mass (inertia) matrix `M(q)`, symmetric positive definite, such that the
/// kinetic energy is `½ q̇ᵀ M(q) q̇` (CRBA, [RBDA Table 6.2]).
///
/// From the tip inwards, the composite inertia of body `i` and everything outboard of it is
/// `Iᶜᵢ = Iᵢ + ⁱ⁺¹Xᵢᵀ Iᶜᵢ₊₁ ⁱ⁺¹Xᵢ`; then `F = Iᶜᵢ Sᵢ`, `Mᵢᵢ = Sᵢᵀ F`, and for each ancestor
/// `j < i`, `F ← ʲ⁺¹Xⱼᵀ F` and `Mᵢⱼ = Mⱼᵢ = Sⱼᵀ F`. Composite inertias of rigid bodies are rigid,
/// so they stay in the compact (mass, first moment, rotational inertia) form.
///
/// Parameters: `q` joint positions (rad or m); returns `M` in kg m² (revolute rows and columns),
/// kg (prismatic) or kg m (mixed).
// Never inlined: in dual numbers over many directions (the filters' Jacobians) an inlined
// pass makes one function too large for LLVM to optimise in reasonable time.
#[inline(never)]
pub fn mass_matrix<T: Real, const N: usize>(chain: &Chain<N>, q: &SVector<T, N>) -> SMatrix<T, N, N> {
    let transforms = chain.transforms(q);
    let mut composite: [RigidInertia<T>; N] = std::array::from_fn(|i| chain.inertia(i));
    let mut matrix = SMatrix::zeros();
    for i in (0..N).rev() {
        let mut force = composite[i].apply(&chain.subspace(i).motion(T::one()));
        matrix[(i, i)] = force.project(&chain.subspace(i));
        for j in (0..i).rev() {
            force = transforms[j + 1].inverse_apply_force(&force);
            let entry = force.project(&chain.subspace(j));
            matrix[(i, j)] = entry;
            matrix[(j, i)] = entry;
        }
        if i > 0 {
            let on_parent = composite[i].to_parent(&transforms[i]);
            composite[i - 1] += on_parent;
        }
    }
    matrix
}
