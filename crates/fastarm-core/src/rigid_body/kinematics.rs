//! Forward kinematics: body poses in the base frame.

use nalgebra::SVector;

use super::{Chain, Pose};
use crate::scalar::Real;

/// The pose of every body's frame in the base frame at positions `q`: body `i` has
/// `Rᵢ = Rᵢ₋₁ Eᵢᵀ` and `pᵢ = pᵢ₋₁ + Rᵢ₋₁ rᵢ`, from the transforms `ⁱXᵢ₋₁ = (Eᵢ, rᵢ)` that the
/// dynamics use ([RBDA ch. 2], "Coordinate transforms"), so that kinematics and dynamics
/// cannot disagree about frames.
pub fn forward_kinematics<T: Real, const N: usize>(chain: &Chain<N>, q: &SVector<T, N>) -> [Pose<T>; N] {
    let transforms = chain.transforms(q);
    let mut poses = [Pose::identity(); N];
    let mut parent = Pose::identity();
    for (pose, transform) in poses.iter_mut().zip(&transforms) {
        *pose = Pose {
            rotation: parent.rotation * transform.rotation.transpose(),
            translation: parent.translation + parent.rotation * transform.translation,
        };
        parent = *pose;
    }
    poses
}

/// The pose of the chain's tip frame in the base frame at positions `q` (the base itself when
/// the chain has no joint).
pub fn tip_pose<T: Real, const N: usize>(chain: &Chain<N>, q: &SVector<T, N>) -> Pose<T> {
    let last = forward_kinematics(chain, q).last().copied().unwrap_or_else(Pose::identity);
    let tip = chain.tip();
    last.compose(&Pose { rotation: tip.rotation.map(T::from), translation: tip.translation.map(T::from) })
}
