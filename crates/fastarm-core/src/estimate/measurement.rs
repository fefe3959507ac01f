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

/// `H C` for the `C` of [`covariance_times_transpose`], skipping the zeros of `H` likewise:
/// each row of `H` gathers its non-zeros once (none for a missing row, one for a picked-out
/// state), summed in the order of the dense product.
pub(crate) fn sensitivity_times<const NX: usize, const NZ: usize>(
    sensitivity: &SMatrix<f64, NZ, NX>,
    cross: &SMatrix<f64, NX, NZ>,
) -> SMatrix<f64, NZ, NZ> {
    let mut product = SMatrix::<f64, NZ, NZ>::zeros();
    for i in 0..NZ {
        let mut terms = [(0, 0.0); NX];
        let mut count = 0;
        for (k, &weight) in sensitivity.row(i).iter().enumerate() {
            if weight != 0.0 {
                terms[count] = (k, weight);
                count += 1;
            }
        }
        for j in 0..NZ {
            product[(i, j)] = terms[..count].iter().fold(0.0, |sum, &(k, weight)| sum + weight * cross[(k, j)]);
        }
    }
    product
}

/// `A B = Σ_l A[:, l] B[l, :]` over the `l` where `used(l)`: the products with a gain whose
/// columns for missing (or rejected) measurements are zero, which the sum skips.
pub(crate) fn product_over<const R: usize, const L: usize, const C: usize>(
    a: &SMatrix<f64, R, L>,
    b: &SMatrix<f64, L, C>,
    used: &[bool; L],
) -> SMatrix<f64, R, C> {
    let mut product = SMatrix::<f64, R, C>::zeros();
    for j in 0..C {
        let mut column = SVector::<f64, R>::zeros();
        for l in (0..L).filter(|&l| used[l]) {
            column.axpy(b[(l, j)], &a.column(l), 1.0);
        }
        product.set_column(j, &column);
    }
    product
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
/// `S` and the masked innovation `ν`.
pub(crate) fn correction<const NX: usize, const NZ: usize>(
    cross_covariance: &SMatrix<f64, NX, NZ>,
    innovation_covariance: &SMatrix<f64, NZ, NZ>,
    innovation: &SVector<f64, NZ>,
    repair: &RepairPolicy,
) -> Result<Correction<NX, NZ>, Error> {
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
