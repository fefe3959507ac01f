//! Measurements with missing components, and the gain computation every filter shares.
//!
//! A NaN entry of `z` marks a missing component. With fixed sizes the update uses only the
//! available rows exactly: the missing rows of the measurement Jacobian (EKF) or of the
//! measurement deviations (UKF) and of the innovation are zeroed, and the missing rows and
//! columns of R replaced by the identity. The innovation covariance then is block diagonal
//! with an identity block for the missing rows, its inverse too, and the gain's columns for
//! them vanish: the update equals that with the reduced measurement.

use nalgebra::{SMatrix, SVector};

use crate::error::{Error, EstimationError};
use crate::estimate::repair::{Repair, RepairPolicy, factorise};
use crate::estimate::sigma_points::column;

/// Which components of a measurement are available.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MeasurementMask<const NZ: usize> {
    /// `available[i]` is false where `z[i]` is NaN.
    pub available: [bool; NZ],
    /// Number of available components.
    pub rows: usize,
}

impl<const NZ: usize> MeasurementMask<NZ> {
    /// Reads the mask of `z`: NaN is missing, ±∞ is an error.
    pub fn of(z: &SVector<f64, NZ>) -> Result<Self, Error> {
        let mut available = [false; NZ];
        let mut rows = 0;
        for (i, value) in z.iter().enumerate() {
            if value.is_infinite() {
                return Err(EstimationError::Input(format!(
                    "measurement {i} = {value}: must be finite, or NaN for a missing component"
                ))
                .into());
            }
            available[i] = !value.is_nan();
            rows += usize::from(available[i]);
        }
        Ok(Self { available, rows })
    }

    /// The innovation gate: marks as missing every available component whose normalised
    /// innovation `ν_i² / S_ii` exceeds `gate.threshold` (a χ² value with 1 degree of freedom:
    /// 25 rejects beyond 5 standard deviations, a false alarm probability of 5.7e-7 per
    /// component). A component rejected in `gate.reopen_after` consecutive updates is accepted
    /// at the next one: a filter that has lost track (after a stuck sensor, say) would
    /// otherwise reject every good measurement from then on. Updates `memory` and returns the
    /// counts.
    pub fn gate(
        &mut self,
        innovation: &SVector<f64, NZ>,
        variances: &SVector<f64, NZ>,
        gate: &InnovationGate,
        memory: &mut GateMemory<NZ>,
    ) -> GateCounts {
        let mut counts = GateCounts::default();
        for i in 0..NZ {
            if !self.available[i] {
                continue;
            }
            if innovation[i] * innovation[i] <= gate.threshold * variances[i] {
                memory.consecutive[i] = 0;
            } else if memory.consecutive[i] >= gate.reopen_after {
                memory.consecutive[i] = 0;
                counts.reopened += 1;
            } else {
                memory.consecutive[i] += 1;
                self.available[i] = false;
                self.rows -= 1;
                counts.rejected += 1;
            }
        }
        counts
    }

    /// Zeroes the missing entries of a vector.
    pub fn zero_missing(&self, vector: &mut SVector<f64, NZ>) {
        for (i, value) in vector.iter_mut().enumerate() {
            if !self.available[i] {
                *value = 0.0;
            }
        }
    }

    /// Zeroes the missing rows of a matrix.
    pub fn zero_missing_rows<const C: usize>(&self, matrix: &mut SMatrix<f64, NZ, C>) {
        for (i, available) in self.available.iter().enumerate() {
            if !available {
                matrix.row_mut(i).fill(0.0);
            }
        }
    }

    /// `R` with its missing rows and columns replaced by the identity's.
    pub fn masked_noise(&self, measurement_noise: &SMatrix<f64, NZ, NZ>) -> SMatrix<f64, NZ, NZ> {
        let mut masked = *measurement_noise;
        for (i, available) in self.available.iter().enumerate() {
            if !available {
                masked.row_mut(i).fill(0.0);
                masked.column_mut(i).fill(0.0);
                masked[(i, i)] = 1.0;
            }
        }
        masked
    }

    /// The identity on the missing rows, zero elsewhere: what the augmented UKF, which carries R
    /// in its sigma points, adds to its innovation covariance.
    pub fn missing_identity(&self) -> SMatrix<f64, NZ, NZ> {
        self.masked_noise(&SMatrix::zeros())
    }

    /// NaN in the missing entries, for reporting.
    pub fn report_vector(&self, vector: &SVector<f64, NZ>) -> SVector<f64, NZ> {
        SVector::from_fn(|i, _| if self.available[i] { vector[i] } else { f64::NAN })
    }

    /// NaN in the missing rows and columns, for reporting.
    pub fn report_matrix(&self, matrix: &SMatrix<f64, NZ, NZ>) -> SMatrix<f64, NZ, NZ> {
        SMatrix::from_fn(|i, j| if self.available[i] && self.available[j] { matrix[(i, j)] } else { f64::NAN })
    }
}

/// The innovation gate's settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InnovationGate {
    /// χ² threshold (1 degree of freedom) on `ν_i² / S_ii`; > 0.
    pub threshold: f64,
    /// Consecutive rejections of one component after which the next one is accepted.
    pub reopen_after: u32,
}

impl InnovationGate {
    /// Consecutive rejections before the gate re-opens by default: 10 updates (0.14 s at the
    /// five-bar's 14 ms), far more than outliers come in a row, and short enough to re-acquire.
    pub const REOPEN_AFTER: u32 = 10;

    /// A gate at `threshold` that re-opens after [`Self::REOPEN_AFTER`] rejections.
    pub fn new(threshold: f64) -> Self {
        Self { threshold, reopen_after: Self::REOPEN_AFTER }
    }
}

/// Per component, the number of consecutive updates in which the gate rejected it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GateMemory<const NZ: usize> {
    consecutive: [u32; NZ],
}

impl<const NZ: usize> Default for GateMemory<NZ> {
    fn default() -> Self {
        Self { consecutive: [0; NZ] }
    }
}

/// What the gate did in one update.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct GateCounts {
    /// Components rejected as outliers.
    pub rejected: usize,
    /// Components accepted because they had been rejected too often in a row.
    pub reopened: usize,
}

/// What one measurement update did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UpdateReport<const NZ: usize> {
    /// Innovation `z − ẑ⁻`; NaN for missing components (all NaN if the update was skipped).
    pub innovation: SVector<f64, NZ>,
    /// Innovation covariance `S` as used for the gain (after any repair); NaN in the rows and
    /// columns of missing components.
    pub innovation_covariance: SMatrix<f64, NZ, NZ>,
    /// Normalised innovation squared `νᵀ S⁻¹ ν` over the available components; NaN if the
    /// update was skipped.
    pub normalised_innovation_squared: f64,
    /// `ln det S` over the available components (the identity block of the missing ones adds
    /// nothing); NaN if the update was skipped. With the NIS it gives the innovation's Gaussian
    /// log-likelihood `−½ (NIS + ln det S + m ln 2π)`.
    pub log_determinant: f64,
    /// Number of measurement components used; 0 if the update was skipped.
    pub rows_used: usize,
    /// Number of components the innovation gate rejected as outliers (reported as missing).
    pub rejected: usize,
}

impl<const NZ: usize> UpdateReport<NZ> {
    /// The report of an update skipped because every component was missing or rejected.
    pub fn skipped(rejected: usize) -> Self {
        Self {
            innovation: SVector::repeat(f64::NAN),
            innovation_covariance: SMatrix::repeat(f64::NAN),
            normalised_innovation_squared: f64::NAN,
            log_determinant: f64::NAN,
            rows_used: 0,
            rejected,
        }
    }

    /// Whether the update was skipped.
    pub fn is_skipped(&self) -> bool {
        self.rows_used == 0
    }
}

/// `P Hᵀ`, skipping the zeros of `H`: a measurement (or an output) that picks states out (the
/// encoders and velocity sensors of every model here, the paper model's acceleration and jerk)
/// has one non-zero per row, so this is a column copy per row instead of `NX²` multiply-adds. Column `i` is `Σ_k H_ik P[:, k]` summed in the
/// order of the dense product, and a zero term adds nothing, so the numbers are the same.
pub(crate) fn covariance_times_transpose<const NX: usize, const NZ: usize>(
    covariance: &SMatrix<f64, NX, NX>,
    sensitivity: &SMatrix<f64, NZ, NX>,
) -> SMatrix<f64, NX, NZ> {
    let mut product = SMatrix::<f64, NX, NZ>::zeros();
    for i in 0..NZ {
        let mut column = SVector::<f64, NX>::zeros();
        for k in 0..NX {
            let weight = sensitivity[(i, k)];
            if weight != 0.0 {
                column.axpy(weight, &covariance.column(k), 1.0);
            }
        }
        product.set_column(i, &column);
    }
    product
}

/// `H C` for the `C = P Hᵀ` of [`covariance_times_transpose`]: `H P Hᵀ`, symmetric to the last
/// bit. The lower triangle is computed and mirrored, and the zeros of `H` are skipped: each row
/// gathers its non-zeros once (none for a missing row, one for a picked-out state), summed in
/// the order of the dense product, and a row or column of `H` without non-zeros gives zeros.
pub(crate) fn sensitivity_times<const NX: usize, const NZ: usize>(
    sensitivity: &SMatrix<f64, NZ, NX>,
    cross: &SMatrix<f64, NX, NZ>,
) -> SMatrix<f64, NZ, NZ> {
    let active: [bool; NZ] = std::array::from_fn(|i| sensitivity.row(i).iter().any(|&h| h != 0.0));
    let mut product = SMatrix::<f64, NZ, NZ>::zeros();
    for i in (0..NZ).filter(|&i| active[i]) {
        let (terms, count) = non_zeros(sensitivity, i);
        for j in (0..=i).filter(|&j| active[j]) {
            let entry = weighted_sum(&terms[..count], cross, j);
            product[(i, j)] = entry;
            product[(j, i)] = entry;
        }
    }
    product
}

/// The diagonal of [`sensitivity_times`], entry for entry the same numbers, at `NZ` sums
/// instead of `NZ (NZ + 1) / 2`: the variances `G P Gᵀ` gives to the outputs one at a time.
pub(crate) fn sensitivity_times_diagonal<const NX: usize, const NZ: usize>(
    sensitivity: &SMatrix<f64, NZ, NX>,
    cross: &SMatrix<f64, NX, NZ>,
) -> SVector<f64, NZ> {
    SVector::from_fn(|i, _| {
        let (terms, count) = non_zeros(sensitivity, i);
        weighted_sum(&terms[..count], cross, i)
    })
}

/// The non-zero entries `(k, H_ik)` of row `i`, in column order, and their count.
fn non_zeros<const NX: usize, const NZ: usize>(
    sensitivity: &SMatrix<f64, NZ, NX>,
    i: usize,
) -> ([(usize, f64); NX], usize) {
    let mut terms = [(0, 0.0); NX];
    let mut count = 0;
    for (k, &weight) in sensitivity.row(i).iter().enumerate() {
        if weight != 0.0 {
            terms[count] = (k, weight);
            count += 1;
        }
    }
    (terms, count)
}

/// `Σ H_ik C_kj` over a row's non-zeros, in their order.
fn weighted_sum<const NX: usize, const NZ: usize>(
    terms: &[(usize, f64)],
    cross: &SMatrix<f64, NX, NZ>,
    j: usize,
) -> f64 {
    terms.iter().fold(0.0, |sum, &(k, weight)| sum + weight * cross[(k, j)])
}

/// `K S Kᵀ` over the used columns of `K` (those of missing or rejected measurements are zero),
/// symmetric to the last bit: `W = K S` on the `m` used columns, then the lower triangle of
/// `W Kᵀ`, mirrored (`NX m² + NX² m / 2` multiply-adds).
pub(crate) fn gain_sandwich<const NX: usize, const NZ: usize>(
    gain: &SMatrix<f64, NX, NZ>,
    innovation_covariance: &SMatrix<f64, NZ, NZ>,
    available: &[bool; NZ],
) -> SMatrix<f64, NX, NX> {
    let mut sandwich = SMatrix::<f64, NX, NX>::zeros();
    each_gain_column(gain, innovation_covariance, available, |a, spread| {
        for j in 0..NX {
            let weight = gain[(j, a)];
            let lower = &mut sandwich.as_mut_slice()[j * NX + j..(j + 1) * NX];
            lower.iter_mut().zip(&spread.as_slice()[j..]).for_each(|(entry, w)| *entry += w * weight);
        }
    });
    sandwich.fill_upper_triangle_with_lower_triangle();
    sandwich
}

/// Calls `visit(a, (K S)[:, a])` for each used column `a` of `K`, ascending, with
/// `(K S)[:, a] = Σ_b S[b, a] K[:, b]` summed over the used columns `b` alone (those of missing
/// or rejected measurements are zero): what the EKF's Joseph form and the UKFs' `K S Kᵀ` are
/// built from.
pub(crate) fn each_gain_column<const NX: usize, const NZ: usize>(
    gain: &SMatrix<f64, NX, NZ>,
    innovation_covariance: &SMatrix<f64, NZ, NZ>,
    available: &[bool; NZ],
    mut visit: impl FnMut(usize, SVector<f64, NX>),
) {
    let (rows, count) = used_indices(available);
    let used = &rows[..count];
    for &a in used {
        let mut column = SVector::<f64, NX>::zeros();
        for &b in used {
            column.axpy(innovation_covariance[(b, a)], &gain.column(b), 1.0);
        }
        visit(a, column);
    }
}

/// The indices `i` with `available[i]`, ascending, in the leading entries, and their count.
pub(crate) fn used_indices<const NZ: usize>(available: &[bool; NZ]) -> ([usize; NZ], usize) {
    let mut rows = [0; NZ];
    let mut count = 0;
    // Branch-free (every index is written, and kept if used): the same loop with a filter
    // made LLVM's full unrolling take minutes per instantiation (470 s at NZ = 25).
    for (i, &used) in available.iter().enumerate() {
        rows[count] = i;
        count += usize::from(used);
    }
    (rows, count)
}

/// The Kalman gain and what is reported with it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Correction<const NX: usize, const NZ: usize> {
    /// `K = C S⁻¹`.
    pub gain: SMatrix<f64, NX, NZ>,
    /// `S` as used (repaired if needed).
    pub innovation_covariance: SMatrix<f64, NZ, NZ>,
    /// `νᵀ S⁻¹ ν`.
    pub normalised_innovation_squared: f64,
    /// `ln det S`.
    pub log_determinant: f64,
    /// The repair of `S`, if any.
    pub repair: Option<Repair>,
}

/// `K = C S⁻¹` `[E (3.4)]`, `[E (4.8)]`, by a Cholesky solve instead of an inverse, for the
/// cross-covariance `C` (`P Hᵀ` in the EKF, `P_xz` in the UKF), the innovation covariance
/// `S` and the innovation `ν`, all masked ([`MeasurementMask`]: the missing rows and columns
/// of `S` are the identity's, those of `C` and `ν` zero). `available` marks the used rows.
///
/// A positive definite `S` is factorised on its used rows alone ([`UsedRows`]), which are
/// decoupled from the identity block of the missing ones: the same gain to rounding, at
/// `m³/6 + m² NX` instead of `NZ³/6 + NZ² NX` operations for `m` used rows. Any other `S` goes
/// to [`factorise`] whole, which repairs it under `repair` or names the failure.
pub(crate) fn correction<const NX: usize, const NZ: usize>(
    cross_covariance: &SMatrix<f64, NX, NZ>,
    innovation_covariance: &SMatrix<f64, NZ, NZ>,
    innovation: &SVector<f64, NZ>,
    available: &[bool; NZ],
    repair: &RepairPolicy,
) -> Result<Correction<NX, NZ>, Error> {
    if let Some(used) = UsedRows::factorise(innovation_covariance, available) {
        return Ok(Correction {
            gain: used.gain(cross_covariance),
            innovation_covariance: *innovation_covariance,
            normalised_innovation_squared: used.whitened(innovation).norm_squared(),
            log_determinant: used.log_determinant(),
            repair: None,
        });
    }
    let factorisation = factorise(innovation_covariance, repair, "innovation covariance S")?;
    // S is symmetric, so Kᵀ = S⁻¹ Cᵀ.
    let gain = factorisation.cholesky.solve(&cross_covariance.transpose()).transpose();
    let normalised_innovation_squared = innovation.dot(&factorisation.cholesky.solve(innovation));
    // S = L Lᵀ: ln det S = 2 Σ ln L_ii (the diagonal of the factor is valid in l_dirty).
    let log_determinant = 2.0 * factorisation.cholesky.l_dirty().diagonal().iter().map(|d| d.ln()).sum::<f64>();
    Ok(Correction {
        gain,
        innovation_covariance: factorisation.matrix,
        normalised_innovation_squared,
        log_determinant,
        repair: factorisation.repair,
    })
}

/// `S_u = L Lᵀ` on the used rows `u` of a masked innovation covariance, in a fixed-size
/// workspace: nalgebra's Cholesky factorises all `NZ` rows, and an arm's default sensors use
/// 14 of its 35 (`m = 14`: 8 % of the factorisation's work, 16 % of the solves').
struct UsedRows<const NZ: usize> {
    /// `Lᵀ` in the leading `m × m` block (upper triangular), so that the inner sums of the
    /// factorisation run down a column.
    upper: SMatrix<f64, NZ, NZ>,
    /// The used rows of `S`, ascending.
    rows: [usize; NZ],
    /// `m`.
    count: usize,
}

impl<const NZ: usize> UsedRows<NZ> {
    /// The factor, or `None` if a pivot is not a positive finite number (the whole matrix then
    /// goes to [`factorise`]).
    fn factorise(matrix: &SMatrix<f64, NZ, NZ>, available: &[bool; NZ]) -> Option<Self> {
        let (rows, count) = used_indices(available);
        let mut used = Self { upper: SMatrix::zeros(), rows, count };
        let m = used.count;
        for j in 0..m {
            for i in 0..=j {
                let partial = used.upper.column(i).rows(0, i).dot(&used.upper.column(j).rows(0, i));
                let entry = matrix[(used.rows[i], used.rows[j])] - partial;
                if i < j {
                    used.upper[(i, j)] = entry / used.upper[(i, i)];
                } else if entry > 0.0 && entry.is_finite() {
                    used.upper[(j, j)] = entry.sqrt();
                } else {
                    return None;
                }
            }
        }
        Some(used)
    }

    /// `K = C S⁻¹` on the used columns, zero on the others: `Y Lᵀ = C_u` forward, then
    /// `K_u L = Y` backward, a column of `NX` at a time, in place in the gain's used columns.
    fn gain<const NX: usize>(&self, cross: &SMatrix<f64, NX, NZ>) -> SMatrix<f64, NX, NZ> {
        let (rows, u) = (&self.rows[..self.count], &self.upper);
        let mut gain = SMatrix::<f64, NX, NZ>::zeros();
        for (a, &row) in rows.iter().enumerate() {
            let mut solved = column(cross, row);
            for (b, &earlier) in rows[..a].iter().enumerate() {
                solved.axpy(-u[(b, a)], &gain.column(earlier), 1.0);
            }
            gain.set_column(row, &(solved / u[(a, a)]));
        }
        for (a, &row) in rows.iter().enumerate().rev() {
            let mut solved = column(&gain, row);
            for (b, &later) in rows.iter().enumerate().skip(a + 1) {
                solved.axpy(-u[(a, b)], &gain.column(later), 1.0);
            }
            gain.set_column(row, &(solved / u[(a, a)]));
        }
        gain
    }

    /// `L⁻¹ ν_u`, whose squared norm is the NIS `νᵀ S⁻¹ ν`.
    fn whitened(&self, innovation: &SVector<f64, NZ>) -> SVector<f64, NZ> {
        let mut whitened = SVector::<f64, NZ>::zeros();
        for a in 0..self.count {
            let partial = self.upper.column(a).rows(0, a).dot(&whitened.rows(0, a));
            whitened[a] = (innovation[self.rows[a]] - partial) / self.upper[(a, a)];
        }
        whitened
    }

    /// `ln det S = 2 Σ ln L_aa` (the identity block adds nothing).
    fn log_determinant(&self) -> f64 {
        2.0 * (0..self.count).map(|a| self.upper[(a, a)].ln()).sum::<f64>()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// A masked innovation covariance, cross-covariance and innovation from seeded entries.
    fn masked(entries: &[f64], available: &[bool; 6]) -> (SMatrix<f64, 4, 6>, SMatrix<f64, 6, 6>, SVector<f64, 6>) {
        let root = SMatrix::<f64, 6, 6>::from_iterator(entries[..36].iter().copied());
        let mask = MeasurementMask { available: *available, rows: available.iter().filter(|&&a| a).count() };
        let spread = root * root.transpose() + SMatrix::identity() * 0.1;
        let mut cross = SMatrix::<f64, 6, 4>::from_iterator(entries[36..60].iter().copied());
        mask.zero_missing_rows(&mut cross);
        let mut innovation = SVector::<f64, 6>::from_iterator(entries[60..66].iter().copied());
        mask.zero_missing(&mut innovation);
        (cross.transpose(), mask.masked_noise(&spread), innovation)
    }

    proptest! {
        /// The used-rows factorisation gives nalgebra's Cholesky solve of the whole masked
        /// matrix: the gain (zero in the missing columns), the NIS and `ln det S`.
        #[test]
        fn the_used_rows_alone_give_the_whole_solve(
            entries in proptest::collection::vec(-1.0..1.0f64, 66),
            available in proptest::array::uniform6(proptest::bool::ANY),
        ) {
            prop_assume!(available.iter().any(|&a| a));
            let (cross, covariance, innovation) = masked(&entries, &available);
            let fast = correction(&cross, &covariance, &innovation, &available, &RepairPolicy::Error).unwrap();
            let whole = covariance.cholesky().unwrap();
            let gain = whole.solve(&cross.transpose()).transpose();
            let scale = 1.0 + gain.amax();
            prop_assert!((fast.gain - gain).amax() <= 1e-12 * scale, "gain {} against {}", fast.gain, gain);
            for (column, used) in available.iter().enumerate() {
                if !used {
                    prop_assert!(fast.gain.column(column).iter().all(|&k| k == 0.0));
                }
            }
            let nis = innovation.dot(&whole.solve(&innovation));
            prop_assert!((fast.normalised_innovation_squared - nis).abs() <= 1e-12 * (1.0 + nis));
            let log_determinant = whole.determinant().ln();
            prop_assert!((fast.log_determinant - log_determinant).abs() <= 1e-12 * (1.0 + log_determinant.abs()));
            prop_assert!(fast.repair.is_none());
        }
    }
}
