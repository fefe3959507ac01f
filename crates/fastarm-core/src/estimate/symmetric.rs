//! Symmetric matrices of fixed size: symmetrisation, an eigendecomposition that needs no
//! type-level dimension arithmetic, and the checks a covariance given by a user must pass.
//!
//! nalgebra's `SymmetricEigen` needs `Const<N>: DimSub<U1>`, which generic code over
//! `const N: usize` can only state with typenum bounds that would leak into every filter's
//! public signature. A cyclic Jacobi method is short, allocation-free, and for the sizes here
//! (at most a few dozen) accurate to a few ulps of the largest eigenvalue.

use nalgebra::{SMatrix, SVector};

use crate::error::{Error, EstimationError};
use crate::estimate::sigma_points::column;

/// `(M + Mᵀ) / 2`: removes the rounding asymmetry of `A P Aᵀ`-type products, which would
/// otherwise accumulate from step to step.
pub fn symmetrise<const N: usize>(matrix: &SMatrix<f64, N, N>) -> SMatrix<f64, N, N> {
    (matrix + matrix.transpose()) * 0.5
}

/// `A P Aᵀ`, symmetrised, for a transition `A` whose columns from `driving` on are those of
/// the identity: the Jacobian of the RK4 map of a model whose states from
/// [`crate::Model::DRIVING_STATES`] on are integrators that never feed back (each RK4 stage
/// reads only the leading states, so `∂F/∂x_j = e_j` for `j ≥ driving`). With
/// `A = [A_d | E]` (`A_d` the first `driving` columns, `E` the rest of the identity):
///
/// ```text
/// T = A P     = A_d P[..d, :] + E P[d.., :]
/// A P Aᵀ = T Aᵀ, column j = T[:, ..d] A[j, ..d]ᵀ + T[:, j] [j ≥ d]
/// ```
///
/// two products over `d` columns instead of `N` (for the paper's five-bar model, 8 of 12:
/// 2304 multiply-adds instead of 3456). `driving = N` is the plain product.
pub fn propagate_covariance<const N: usize>(
    transition: &SMatrix<f64, N, N>,
    covariance: &SMatrix<f64, N, N>,
    driving: usize,
) -> SMatrix<f64, N, N> {
    let driving = driving.min(N);
    let mut product = SMatrix::<f64, N, N>::zeros();
    for j in 0..N {
        let mut column = SVector::<f64, N>::zeros();
        for k in 0..driving {
            column.axpy(covariance[(k, j)], &transition.column(k), 1.0);
        }
        for i in driving..N {
            column[i] += covariance[(i, j)];
        }
        product.set_column(j, &column);
    }
    let mut propagated = SMatrix::<f64, N, N>::zeros();
    for j in 0..N {
        let mut column = if j >= driving { column(&product, j) } else { SVector::zeros() };
        for k in 0..driving {
            column.axpy(transition[(j, k)], &product.column(k), 1.0);
        }
        propagated.set_column(j, &column);
    }
    // In place: `symmetrise`'s transpose and sum would be two more matrices.
    symmetrise_in_place(&mut propagated);
    propagated
}

/// [`symmetrise`] in place: each off-diagonal pair becomes its mean (the diagonal is unchanged).
fn symmetrise_in_place<const N: usize>(matrix: &mut SMatrix<f64, N, N>) {
    for j in 0..N {
        for i in (j + 1)..N {
            let mean = (matrix[(i, j)] + matrix[(j, i)]) * 0.5;
            matrix[(i, j)] = mean;
            matrix[(j, i)] = mean;
        }
    }
}

/// Eigenvalues and orthonormal eigenvectors (as columns) of the symmetric part of `matrix`,
/// so that `matrix ≈ V diag(λ) Vᵀ`. Eigenvalues are in no particular order.
///
/// Cyclic Jacobi rotations; stops when the off-diagonal mass is below `(ε ‖M‖_F)²` or after
/// 100 sweeps (a symmetric matrix of this size converges in fewer than 10). Non-finite entries
/// give non-finite eigenvalues; callers check finiteness first.
pub fn symmetric_eigen<const N: usize>(matrix: &SMatrix<f64, N, N>) -> (SVector<f64, N>, SMatrix<f64, N, N>) {
    let mut a = symmetrise(matrix);
    let mut vectors = SMatrix::<f64, N, N>::identity();
    let threshold = (f64::EPSILON * a.norm()).powi(2);
    for _sweep in 0..100 {
        let mut off_diagonal = 0.0;
        for p in 0..N {
            for q in (p + 1)..N {
                off_diagonal += a[(p, q)] * a[(p, q)];
            }
        }
        // NaN entries end the iteration too: the caller checks finiteness.
        if off_diagonal <= threshold || off_diagonal.is_nan() {
            break;
        }
        for p in 0..N {
            for q in (p + 1)..N {
                let apq = a[(p, q)];
                if apq == 0.0 {
                    continue;
                }
                // Rotation angle that zeroes a_pq; the smaller root of t² + 2θt − 1 = 0 keeps
                // the rotation below 45° so that the sweep converges.
                let theta = (a[(q, q)] - a[(p, p)]) / (2.0 * apq);
                let t = if theta.abs() > 1e150 {
                    0.5 / theta
                } else {
                    theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt())
                };
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                for k in 0..N {
                    let (akp, akq) = (a[(k, p)], a[(k, q)]);
                    a[(k, p)] = c * akp - s * akq;
                    a[(k, q)] = s * akp + c * akq;
                }
                for k in 0..N {
                    let (apk, aqk) = (a[(p, k)], a[(q, k)]);
                    a[(p, k)] = c * apk - s * aqk;
                    a[(q, k)] = s * apk + c * aqk;
                }
                for k in 0..N {
                    let (vkp, vkq) = (vectors[(k, p)], vectors[(k, q)]);
                    vectors[(k, p)] = c * vkp - s * vkq;
                    vectors[(k, q)] = s * vkp + c * vkq;
                }
            }
        }
    }
    (a.diagonal(), vectors)
}

/// `V diag(λ) Vᵀ`, symmetrised.
pub fn recompose<const N: usize>(values: &SVector<f64, N>, vectors: &SMatrix<f64, N, N>) -> SMatrix<f64, N, N> {
    let mut scaled = *vectors;
    for (j, value) in values.iter().enumerate() {
        scaled.column_mut(j).scale_mut(*value);
    }
    symmetrise(&(scaled * vectors.transpose()))
}

/// Index and value of the smallest eigenvalue.
pub fn smallest_eigenvalue<const N: usize>(matrix: &SMatrix<f64, N, N>) -> (usize, f64) {
    let (values, _) = symmetric_eigen(matrix);
    values.iter().copied().enumerate().fold((0, f64::INFINITY), |best, (i, v)| if v < best.1 { (i, v) } else { best })
}

/// A square root `F` with `F Fᵀ = M` of a symmetric positive semi-definite matrix: the
/// Cholesky factor when it exists, otherwise `V diag(√max(λ, 0))`, so that a singular process
/// noise (e.g. no noise on some states) still yields sigma points.
pub fn square_root<const N: usize>(matrix: &SMatrix<f64, N, N>) -> SMatrix<f64, N, N> {
    if let Some(cholesky) = matrix.cholesky() {
        let lower = cholesky.unpack();
        if lower.diagonal().iter().all(|d| d.is_finite() && *d > 0.0) {
            return lower;
        }
    }
    let (values, mut vectors) = symmetric_eigen(matrix);
    for (j, value) in values.iter().enumerate() {
        vectors.column_mut(j).scale_mut(value.max(0.0).sqrt());
    }
    vectors
}

/// Checks that every entry of a vector given by the user is finite.
pub(crate) fn require_finite_vector<const N: usize>(quantity: &str, vector: &SVector<f64, N>) -> Result<(), Error> {
    match vector.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        Some((i, v)) => Err(EstimationError::Input(format!("{quantity}: entry {i} = {v} is not finite")).into()),
        None => Ok(()),
    }
}

/// How definite a covariance given by the user must be.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Definiteness {
    /// Positive definite: it is inverted or factorised as given (P0, R).
    Positive,
    /// Positive semi-definite: zero variance is meaningful (Q with noise-free states).
    SemiPositive,
}

/// Relative asymmetry accepted in a user's covariance: products such as `A Aᵀ` built in
/// floating point differ from their transpose by a few ulps, never by more.
const SYMMETRY_TOLERANCE: f64 = 1e-10;

/// Relative negative eigenvalue accepted in a semi-definite covariance, for the same reason.
const SEMIDEFINITE_TOLERANCE: f64 = 1e-12;

/// Checks a covariance given by the user (finite, symmetric, definite as required) and returns
/// its symmetrised copy. Messages name the quantity, the index and the value.
pub(crate) fn validate_covariance<const N: usize>(
    quantity: &str,
    matrix: &SMatrix<f64, N, N>,
    definiteness: Definiteness,
) -> Result<SMatrix<f64, N, N>, Error> {
    require_finite_and_symmetric(quantity, matrix)?;
    let symmetric = symmetrise(matrix);
    let (index, smallest) = smallest_eigenvalue(&symmetric);
    let largest = symmetric_eigen(&symmetric).0.abs().max();
    let acceptable = match definiteness {
        Definiteness::Positive => smallest > 0.0 && symmetric.cholesky().is_some(),
        Definiteness::SemiPositive => smallest >= -SEMIDEFINITE_TOLERANCE * largest,
    };
    if acceptable {
        Ok(symmetric)
    } else {
        let kind = match definiteness {
            Definiteness::Positive => "positive definite",
            Definiteness::SemiPositive => "positive semi-definite",
        };
        Err(EstimationError::Input(format!("{quantity} is not {kind}: eigenvalue {index} = {smallest:e}")).into())
    }
}

/// Checks finiteness and symmetry only: for a covariance restored from elsewhere, whose
/// definiteness the repair policy deals with at the next step.
pub(crate) fn require_finite_and_symmetric<const N: usize>(
    quantity: &str,
    matrix: &SMatrix<f64, N, N>,
) -> Result<(), Error> {
    for j in 0..N {
        for i in 0..N {
            let value = matrix[(i, j)];
            if !value.is_finite() {
                return Err(
                    EstimationError::Input(format!("{quantity}: entry ({i}, {j}) = {value} is not finite")).into()
                );
            }
        }
    }
    let scale = matrix.abs().max();
    for j in 0..N {
        for i in (j + 1)..N {
            let (lower, upper) = (matrix[(i, j)], matrix[(j, i)]);
            if (lower - upper).abs() > SYMMETRY_TOLERANCE * scale {
                return Err(EstimationError::Input(format!(
                    "{quantity} is not symmetric: entry ({i}, {j}) = {lower} but entry ({j}, {i}) = {upper}"
                ))
                .into());
            }
        }
    }
    Ok(())
}

/// The first non-finite entry of a matrix, if any, as `(row, column, value)`.
pub(crate) fn first_non_finite<const R: usize, const C: usize>(
    matrix: &SMatrix<f64, R, C>,
) -> Option<(usize, usize, f64)> {
    // A branch-free pass over the contiguous storage first: it vectorises, and filters check
    // every step's result.
    if matrix.as_slice().iter().fold(true, |finite, v| finite & v.is_finite()) {
        return None;
    }
    matrix.iter().enumerate().find(|(_, v)| !v.is_finite()).map(|(k, v)| (k % R, k / R, *v))
}
