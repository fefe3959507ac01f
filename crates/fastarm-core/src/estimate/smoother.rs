//! The Rauch–Tung–Striebel smoother: the backward pass that turns a forward filter's estimates
//! over a whole log into estimates given every row, past and future `[docs/estimation.md,
//! smoothing]`.
//!
//! # Equations
//! With the forward pass's filtered `(x̂_k, P_k)`, its predictions `(x̂⁻_{k+1}, P⁻_{k+1})` and
//! the cross-covariance `C_{k+1} = Cov(x_k, x_{k+1} | z_{1..k})` of each time update
//! ([`crate::estimate::Estimate::smoothing_cross_covariance`]), from the last row backwards:
//!
//! ```text
//! G_k   = C_{k+1} (P⁻_{k+1})⁻¹
//! x̂ˢ_k  = x̂_k + G_k (x̂ˢ_{k+1} − x̂⁻_{k+1})
//! Pˢ_k  = P_k + G_k (Pˢ_{k+1} − P⁻_{k+1}) G_kᵀ
//! ```
//!
//! starting from `(x̂ˢ_N, Pˢ_N) = (x̂_N, P_N)`. For the EKF `C = P_k Aᵀ` with the exact
//! Jacobian A of the RK4 map, which makes this the RTS smoother of Rauch, Tung & Striebel
//! (1965); for the unscented filters C is the sigma points' cross-covariance, the unscented RTS
//! smoother of Särkkä (2008). On a linear model all three equal the closed-form smoother. A row
//! whose update the forward pass skipped (missing or gated measurement) has `x̂_k = x̂⁻_k`, so the
//! backward pass handles it as the forward pass did.

use nalgebra::{SMatrix, SVector};

use crate::error::{Error, EstimationError};
use crate::estimate::symmetric::symmetrise;

/// A state estimate and its covariance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gaussian<const NX: usize> {
    /// Mean.
    pub state: SVector<f64, NX>,
    /// Covariance, symmetric.
    pub covariance: SMatrix<f64, NX, NX>,
}

/// What the forward pass leaves at one row: the filtered estimate, and (for every row but the
/// first) the prediction into it with its cross-covariance `C_k`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ForwardRow<const NX: usize> {
    /// `(x̂_k, P_k)`.
    pub filtered: Gaussian<NX>,
    /// `(x̂⁻_k, P⁻_k)` and `C_k`; `None` at the first row.
    pub prediction: Option<(Gaussian<NX>, SMatrix<f64, NX, NX>)>,
}

impl<const NX: usize> Gaussian<NX> {
    /// Values of [`Gaussian::pack`]: the mean, then the covariance's upper triangle row by row.
    pub const PACKED: usize = NX + NX * (NX + 1) / 2;

    /// Writes the estimate into `out` (exactly [`Gaussian::PACKED`] values): the covariance is
    /// symmetric (every filter symmetrises it), so its upper triangle holds it exactly.
    pub fn pack(&self, out: &mut [f64]) {
        out[..NX].copy_from_slice(self.state.as_slice());
        // Row i of the upper triangle is, by symmetry, column i from the diagonal down: one
        // contiguous slice of the column-major storage. Copying slices also keeps LLVM from
        // unrolling a triangular loop of element copies, which took it minutes for 28 states.
        let mut rest = &mut out[NX..];
        for (i, column) in self.covariance.as_slice().chunks_exact(NX).enumerate() {
            let (head, tail) = rest.split_at_mut(NX - i);
            head.copy_from_slice(&column[i..]);
            rest = tail;
        }
    }

    /// The estimate [`Gaussian::pack`] wrote into `values` (exactly [`Gaussian::PACKED`]).
    pub fn unpack(values: &[f64]) -> Self {
        let mut covariance = SMatrix::<f64, NX, NX>::zeros();
        let mut rest = &values[NX..];
        for (i, column) in covariance.as_mut_slice().chunks_exact_mut(NX).enumerate() {
            let (head, tail) = rest.split_at(NX - i);
            column[i..].copy_from_slice(head);
            rest = tail;
        }
        covariance.fill_upper_triangle_with_lower_triangle();
        Self { state: SVector::from_column_slice(&values[..NX]), covariance }
    }
}

impl<const NX: usize> ForwardRow<NX> {
    /// Values of [`ForwardRow::pack`]: a flag (1 if the row has a prediction), the filtered
    /// estimate, the prediction (zeros at the first row) packed as [`Gaussian::pack`], then
    /// `C` row by row: `1 + NX² + 3 NX + NX²` values, 2.6 kB for 12 states, 1.2 kB for 8.
    pub const PACKED: usize = 1 + 2 * Gaussian::<NX>::PACKED + NX * NX;

    /// Writes the row into `out` (exactly [`ForwardRow::PACKED`] values), for a backward pass
    /// over a log kept outside memory.
    pub fn pack(&self, out: &mut [f64]) {
        let g = Gaussian::<NX>::PACKED;
        out.fill(0.0);
        self.filtered.pack(&mut out[1..1 + g]);
        if let Some((predicted, cross)) = &self.prediction {
            out[0] = 1.0;
            predicted.pack(&mut out[1 + g..1 + 2 * g]);
            out[1 + 2 * g..].copy_from_slice(cross.transpose().as_slice());
        }
    }

    /// The row [`ForwardRow::pack`] wrote into the first [`ForwardRow::PACKED`] of `values`.
    pub fn unpack(values: &[f64]) -> Self {
        let g = Gaussian::<NX>::PACKED;
        let filtered = Gaussian::unpack(&values[1..1 + g]);
        let prediction = (values[0] == 1.0).then(|| {
            let cross = SMatrix::<f64, NX, NX>::from_row_slice(&values[1 + 2 * g..Self::PACKED]);
            (Gaussian::unpack(&values[1 + g..1 + 2 * g]), cross)
        });
        Self { filtered, prediction }
    }
}

/// One backward step (module documentation): the smoothed estimate at row k from the forward
/// pass's `row` k, the prediction into row k + 1 with its cross-covariance, and the smoothed
/// estimate at row k + 1. Allocation-free.
///
/// # Errors
/// [`EstimationError::Numerical`] if `P⁻_{k+1}` is not positive definite or the result is not
/// finite.
pub fn backward_step<const NX: usize>(
    filtered: &Gaussian<NX>,
    predicted: &Gaussian<NX>,
    cross: &SMatrix<f64, NX, NX>,
    next: &Gaussian<NX>,
) -> Result<Gaussian<NX>, Error> {
    let cholesky = predicted.covariance.cholesky().ok_or_else(|| {
        Error::from(EstimationError::Numerical("smoother: the predicted covariance P⁻ is not positive definite".into()))
    })?;
    // G = C (P⁻)⁻¹, from Gᵀ = (P⁻)⁻¹ Cᵀ since P⁻ is symmetric.
    let gain = cholesky.solve(&cross.transpose()).transpose();
    let state = filtered.state + gain * (next.state - predicted.state);
    let covariance =
        symmetrise(&(filtered.covariance + gain * (next.covariance - predicted.covariance) * gain.transpose()));
    if state.iter().chain(covariance.iter()).all(|v| v.is_finite()) {
        Ok(Gaussian { state, covariance })
    } else {
        Err(EstimationError::Numerical("smoother: the smoothed estimate is not finite".into()).into())
    }
}

/// The smoothed estimates of every row of a forward pass (module documentation).
///
/// # Errors
/// The errors of [`backward_step`], naming the row.
pub fn smooth<const NX: usize>(rows: &[ForwardRow<NX>]) -> Result<Vec<Gaussian<NX>>, Error> {
    smooth_segment(rows, None, 0)
}

/// The smoothed estimates of the consecutive rows `rows` of a forward pass, the first of them
/// row `first_row` of the log: `next` is `None` when `rows` end the log, else the forward row
/// that follows them and its smoothed estimate, so that a log can be smoothed segment by
/// segment from its end, with the same numbers as in one piece.
///
/// # Errors
/// The errors of [`backward_step`], naming the row; a row after the first without a
/// prediction.
pub fn smooth_segment<const NX: usize>(
    rows: &[ForwardRow<NX>],
    next: Option<(&ForwardRow<NX>, &Gaussian<NX>)>,
    first_row: usize,
) -> Result<Vec<Gaussian<NX>>, Error> {
    let Some(last) = rows.last() else { return Ok(Vec::new()) };
    let mut smoothed = vec![last.filtered; rows.len()];
    let mut later = next.map(|(row, estimate)| (row, *estimate));
    for k in (0..rows.len()).rev() {
        if let Some((row, estimate)) = &later {
            let (predicted, cross) = row.prediction.as_ref().ok_or_else(|| {
                Error::from(EstimationError::Input(format!("smoother: row {} has no prediction", first_row + k + 1)))
            })?;
            smoothed[k] = backward_step(&rows[k].filtered, predicted, cross, estimate)
                .map_err(|e| e.in_context(&format!("row {}", first_row + k)))?;
        }
        later = Some((&rows[k], smoothed[k]));
    }
    Ok(smoothed)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{matrix, vector};

    /// A scalar random walk observed twice: the smoothed estimate of the first row is the
    /// weighted mean of both observations, which the closed form gives by hand.
    #[test]
    fn a_random_walk_observed_twice_smooths_to_the_closed_form() {
        let (p0, q, r) = (1.0, 0.5, 0.25);
        let (z0, z1) = (1.0, 2.0);
        let k0 = p0 / (p0 + r);
        let first = Gaussian { state: vector![k0 * z0], covariance: matrix![(1.0 - k0) * p0] };
        let predicted = Gaussian { state: first.state, covariance: first.covariance + matrix![q] };
        let k1 = predicted.covariance[0] / (predicted.covariance[0] + r);
        let second = Gaussian {
            state: predicted.state + vector![k1 * (z1 - predicted.state[0])],
            covariance: predicted.covariance * (1.0 - k1),
        };
        let rows = [
            ForwardRow { filtered: first, prediction: None },
            ForwardRow { filtered: second, prediction: Some((predicted, first.covariance)) },
        ];
        let smoothed = smooth(&rows).unwrap();
        // The information form: x0 given z0 and z1 has precision 1/p0 + 1/r + 1/(q + r).
        let precision = 1.0 / p0 + 1.0 / r + 1.0 / (q + r);
        assert!((smoothed[0].covariance[0] - 1.0 / precision).abs() < 1e-12);
        assert!((smoothed[0].state[0] - (z0 / r + z1 / (q + r)) / precision).abs() < 1e-12);
        assert_eq!(smoothed[1], second);
    }
}
