//! Properties of the unscented transform and of the symmetric-matrix helpers.

use fastarm_core::estimate::RepairPolicy;
use fastarm_core::estimate::sigma_points::{UnscentedScaling, unscented_transform};
use fastarm_core::estimate::symmetric::{recompose, symmetric_eigen};
use nalgebra::{SMatrix, SVector, matrix, vector};
use proptest::prelude::*;

fn lower_triangular(entries: [f64; 6], diagonal: [f64; 3]) -> SMatrix<f64, 3, 3> {
    matrix![
        diagonal[0], 0.0, 0.0;
        entries[0], diagonal[1], 0.0;
        entries[1], entries[2], diagonal[2]
    ]
}

proptest! {
    #[test]
    fn unscented_transform_of_a_linear_map_is_exact(
        mean in proptest::array::uniform3(-5.0f64..5.0),
        entries in proptest::array::uniform6(-1.0f64..1.0),
        diagonal in proptest::array::uniform3(0.05f64..2.0),
        map in proptest::array::uniform6(-3.0f64..3.0),
        shift in proptest::array::uniform2(-10.0f64..10.0),
        alpha in 0.001f64..1.0,
        beta in 0.0f64..3.0,
        kappa in 0.0f64..3.0,
    ) {
        let l = lower_triangular(entries, diagonal);
        let covariance = l * l.transpose();
        let a = SMatrix::<f64, 2, 3>::from_row_slice(&map);
        let b = SVector::from(shift);
        let mean = SVector::from(mean);
        let scaling = UnscentedScaling { alpha, beta, kappa };
        let moments = unscented_transform::<3, 2, 7>(&mean, &covariance, &scaling, &RepairPolicy::Error, |x| a * x + b).unwrap();
        let expected_mean = a * mean + b;
        let expected_covariance = a * covariance * a.transpose();
        let scale = 1.0 + expected_mean.abs().max() + expected_covariance.abs().max();
        // Points sit α·√(L+κ)·σ from the mean, so their differences carry ε·|y|/(α σ) of
        // rounding: 1e-9 relative at α = 0.001.
        let mean_error = (moments.mean - expected_mean).abs().max();
        let covariance_error = (moments.covariance - expected_covariance).abs().max();
        prop_assert!(mean_error <= 1e-9 * scale, "mean error {mean_error:e} at alpha {alpha}");
        prop_assert!(covariance_error <= 1e-9 * scale, "covariance error {covariance_error:e} at alpha {alpha}");
        prop_assert!(moments.repair.is_none());
    }

    #[test]
    fn jacobi_eigendecomposition_reconstructs_the_matrix(
        entries in proptest::array::uniform6(-3.0f64..3.0),
        diagonal in proptest::array::uniform3(-3.0f64..3.0),
    ) {
        let m = matrix![
            diagonal[0], entries[0], entries[1];
            entries[0], diagonal[1], entries[2];
            entries[1], entries[2], diagonal[2]
        ];
        let (values, vectors) = symmetric_eigen(&m);
        prop_assert!((recompose(&values, &vectors) - m).abs().max() <= 1e-12 * (1.0 + m.abs().max()));
        prop_assert!((vectors.transpose() * vectors - SMatrix::<f64, 3, 3>::identity()).abs().max() <= 1e-13);
        prop_assert!((values.sum() - m.trace()).abs() <= 1e-12 * (1.0 + m.abs().max()));
    }
}

#[test]
fn weights_sum_to_one_and_match_the_paper_numbers() {
    // [docs/fivebar.md]: L = 28, α = 0.001 gives λ ≈ −28, W0 = 1 − 1/α² ≈ −10⁶, Wi ≈ 1.8·10⁴.
    let w = UnscentedScaling::PAPER.weights(28).unwrap();
    assert!((w.lambda + 28.0).abs() < 1e-4);
    assert!((w.mean_centre - (1.0 - 1e6)).abs() / 1e6 < 1e-12, "W0 = {}", w.mean_centre);
    assert!((w.outer - 1.0 / (2.0 * 28.0e-6)).abs() < 1e-6, "Wi = {}", w.outer);
    assert!((w.mean_centre + 56.0 * w.outer - 1.0).abs() < 1e-9);
    assert!((w.covariance_centre - w.mean_centre - 3.0 + 1e-6).abs() < 1e-9);
}

#[test]
fn unscented_mean_of_a_quadratic_is_exact() {
    // E[x²] = m² + σ² for any Gaussian, and the transform's mean is exact to second order.
    let (m, s2) = (1.3, 0.2);
    let moments = unscented_transform::<1, 1, 3>(
        &vector![m],
        &matrix![s2],
        &UnscentedScaling::PAPER,
        &RepairPolicy::Error,
        |x| vector![x[0] * x[0]],
    )
    .unwrap();
    assert!((moments.mean[0] - (m * m + s2)).abs() < 1e-9, "{}", moments.mean[0]);
    // With β = 2 the transform's variance of x² is exact for a Gaussian as well:
    // Var[x²] = 4 m² σ² + 2 σ⁴.
    let expected = 4.0 * m * m * s2 + 2.0 * s2 * s2;
    assert!((moments.covariance[(0, 0)] - expected).abs() < 1e-6, "{} vs {expected}", moments.covariance[(0, 0)]);
}
