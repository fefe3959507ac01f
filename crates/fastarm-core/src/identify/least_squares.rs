//! Linear identification `y = W p + e` from blocks of equations of different kinds, with
//! confidence intervals and a check of the residuals' whiteness `[docs/identification.md,
//! methods]`.
//!
//! # Equations
//! - Ordinary least squares (`ls`): `p̂ = argmin ‖y − W p‖²`, solved by the SVD of W.
//! - Weighted least squares (`wls`, Gautier 1997): each block b of `n_b` equations is divided by
//!   `σ_b = ‖y_b − W_b p̂‖ / sqrt(n_b − p_b)` (`p_b` the parameters the block involves), so that
//!   every equation counts by its own accuracy; then least squares on the weighted system. p̂ is
//!   first the ordinary fit, then the weighted one, for three passes.
//! - Instrumental variables (`iv`, Söderström & Stoica 1989): on the weighted system, the
//!   instruments `Z` are the regressor rows `lag` equations earlier in the same block,
//!   `p̂ = (Zᵀ W)⁻¹ Zᵀ y`: consistent when the equation error is correlated with the regressor of
//!   its own time (closed-loop torque noise moves the measured motion) but not with the
//!   regressor `lag` samples before.
//! - Covariance: `σ² (Wᵀ W)⁻¹` (`σ² (Zᵀ W)⁻¹ Zᵀ Z (Wᵀ Z)⁻¹` for IV) with `σ² = ‖r‖² / (N − p)` of
//!   the (weighted) residuals r; relative standard deviations `100 σ_p / |p|` %.
//! - Whiteness: the Ljung–Box statistic of each block's residuals, `Q = n (n + 2)
//!   Σ_{k=1}^{L} ρ_k² / (n − k)` with `L = min(20, n / 5)`, is χ²(L) for white residuals; its
//!   p-value says whether the intervals' assumption of independent errors holds.

use nalgebra::{DMatrix, DVector};
use statrs::distribution::{ChiSquared, ContinuousCDF};

use crate::error::{Error, EstimationError};

/// A method of linear identification.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    /// Ordinary least squares.
    LeastSquares,
    /// Least squares weighted per block by the ordinary fit's residuals.
    WeightedLeastSquares,
    /// Instrumental variables on the weighted system, instruments some rows earlier.
    InstrumentalVariables,
    /// Not linear: the five-bar's weighted fit refined by simulating the model against the log
    /// ([`crate::identify::fivebar_output_error`]).
    OutputError,
}

impl Method {
    /// The linear methods, which [`identify`] runs.
    pub const LINEAR: [Method; 3] = [Self::LeastSquares, Self::WeightedLeastSquares, Self::InstrumentalVariables];
    /// Every method, in documentation order.
    pub const ALL: [Method; 4] =
        [Self::LeastSquares, Self::WeightedLeastSquares, Self::InstrumentalVariables, Self::OutputError];

    /// The method's name: `ls`, `wls`, `iv` or `output-error`.
    pub fn name(&self) -> &'static str {
        match self {
            Self::LeastSquares => "ls",
            Self::WeightedLeastSquares => "wls",
            Self::InstrumentalVariables => "iv",
            Self::OutputError => "output-error",
        }
    }

    /// The method called `name`.
    ///
    /// # Errors
    /// [`EstimationError::Input`] for another name, listing the known ones.
    pub fn by_name(name: &str) -> Result<Self, Error> {
        Self::ALL.into_iter().find(|m| m.name() == name).ok_or_else(|| {
            let known: Vec<_> = Self::ALL.iter().map(Method::name).collect();
            EstimationError::Input(format!("unknown identification method '{name}'; known: {}", known.join(", ")))
                .into()
        })
    }
}

/// Equations of one kind: `observation = regressor · p + e`, one row each, in time order.
#[derive(Debug, Clone, PartialEq)]
pub struct EquationBlock {
    /// The kind, for reports (e.g. `link` or `motor`).
    pub name: &'static str,
    /// `n × p`, over every parameter (zero columns for those the block does not involve).
    pub regressor: DMatrix<f64>,
    /// `n`.
    pub observation: DVector<f64>,
}

/// The residuals' whiteness (Ljung–Box).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Whiteness {
    /// Lags L summed.
    pub lags: usize,
    /// Q.
    pub statistic: f64,
    /// P(χ²(L) ≥ Q): small (below 0.01, say) means correlated residuals.
    pub p_value: f64,
    /// The lag-1 autocorrelation ρ₁.
    pub lag_one: f64,
}

/// One block's share of the fit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BlockReport {
    /// The block's name.
    pub name: &'static str,
    /// Its equations.
    pub rows: usize,
    /// RMS of its residuals, in its own unit (unweighted).
    pub residual_rms: f64,
    /// RMS of its observations, for scale.
    pub observation_rms: f64,
    /// σ_b it was divided by (1 without weighting).
    pub scale: f64,
    /// Whiteness of its residuals.
    pub whiteness: Whiteness,
}

/// The result of [`identify`].
#[derive(Debug, Clone, PartialEq)]
pub struct LinearFit {
    /// p̂.
    pub values: DVector<f64>,
    /// Its covariance.
    pub covariance: DMatrix<f64>,
    /// Condition number of the (weighted) regressor with its columns scaled to unit norm.
    pub condition_number: f64,
    /// Per block.
    pub blocks: Vec<BlockReport>,
}

impl LinearFit {
    /// The standard deviation of parameter `i`.
    pub fn std(&self, i: usize) -> f64 {
        self.covariance[(i, i)].max(0.0).sqrt()
    }
}

/// Identifies the parameters named `columns` from `blocks` by `method`; the instruments of
/// [`Method::InstrumentalVariables`] are the rows `instrument_lag` (≥ 1) earlier.
///
/// # Errors
/// [`EstimationError::Input`] for blocks whose sizes disagree, fewer equations than
/// parameters, or [`Method::OutputError`], which is not linear; [`EstimationError::Numerical`] naming the parameter the data cannot tell from the
/// others (a regressor of condition number above 1e10) or a non-finite value.
pub fn identify(
    blocks: &[EquationBlock],
    columns: &[&str],
    method: Method,
    instrument_lag: usize,
) -> Result<LinearFit, Error> {
    let p = columns.len();
    for b in blocks {
        if b.regressor.ncols() != p || b.regressor.nrows() != b.observation.len() {
            return Err(EstimationError::Input(format!(
                "identification block {}: regressor {}×{} for {} observations and {p} parameters",
                b.name,
                b.regressor.nrows(),
                b.regressor.ncols(),
                b.observation.len()
            ))
            .into());
        }
    }
    let ones = vec![1.0; blocks.len()];
    let mut fit = solve(blocks, &ones, columns, None)?;
    let lag = match method {
        Method::LeastSquares => return Ok(fit),
        Method::WeightedLeastSquares => None,
        Method::InstrumentalVariables => Some(instrument_lag.max(1)),
        Method::OutputError => {
            return Err(EstimationError::Input(
                "output-error is not a linear method: it refines the five-bar's weighted fit by simulation \
                 (fastarm identify fivebar --method output-error)"
                    .into(),
            )
            .into());
        }
    };
    for _ in 0..REWEIGHTING_PASSES {
        fit = solve(blocks, &block_scales(blocks, &fit.values), columns, None)?;
    }
    match lag {
        None => Ok(fit),
        Some(lag) => solve(blocks, &block_scales(blocks, &fit.values), columns, Some(lag)),
    }
}

/// Passes of reweighting: the ordinary fit's residuals include its own parameter error, which
/// inflates the scale of the most accurate block; two more passes settle the scales.
const REWEIGHTING_PASSES: usize = 3;

/// σ_b of each block from the ordinary fit (module documentation).
fn block_scales(blocks: &[EquationBlock], values: &DVector<f64>) -> Vec<f64> {
    blocks
        .iter()
        .map(|b| {
            let involved = (0..b.regressor.ncols()).filter(|&j| b.regressor.column(j).amax() > 0.0).count();
            let residual = &b.observation - &b.regressor * values;
            let dof = b.observation.len().saturating_sub(involved).max(1);
            let sigma = residual.norm() / (dof as f64).sqrt();
            if sigma > 0.0 { sigma } else { 1.0 }
        })
        .collect()
}

/// The fit of the blocks divided by `scales`, by least squares or, with `lag`, instruments.
fn solve(blocks: &[EquationBlock], scales: &[f64], columns: &[&str], lag: Option<usize>) -> Result<LinearFit, Error> {
    let skip = lag.unwrap_or(0);
    let (w, y) = stack(blocks, scales, skip, 0);
    let (n, p) = w.shape();
    if n <= p {
        return Err(EstimationError::Input(format!(
            "identification: {n} equations for {p} parameters; the log is too short"
        ))
        .into());
    }
    let condition_number = condition(&w, columns)?;
    // The estimate and its covariance over σ²: (Wᵀ W)⁻¹ for least squares, by the SVD of W;
    // (Zᵀ W)⁻¹ Zᵀ Z (Wᵀ Z)⁻¹ for instruments Z.
    let (values, unscaled) = match lag {
        None => {
            let svd = w.clone().svd(true, true);
            let values = svd.solve(&y, 0.0).map_err(numerical)?;
            let v_t = svd.v_t.as_ref().ok_or_else(|| numerical("no SVD"))?;
            let inverse_squares = DMatrix::from_diagonal(&svd.singular_values.map(|s| 1.0 / (s * s)));
            (values, v_t.transpose() * inverse_squares * v_t)
        }
        Some(lag) => {
            let (z, _) = stack(blocks, scales, lag, lag);
            let inverse =
                (z.transpose() * &w).try_inverse().ok_or_else(|| numerical("the instruments are singular"))?;
            let values = &inverse * (z.transpose() * &y);
            (values, &inverse * (z.transpose() * &z) * inverse.transpose())
        }
    };
    let residual = &y - &w * &values;
    if !(residual.iter().all(|r| r.is_finite()) && values.iter().all(|v| v.is_finite())) {
        return Err(numerical("the estimate is not finite"));
    }
    let covariance = unscaled * (residual.norm_squared() / (n - p) as f64);
    let reports = blocks.iter().zip(scales).map(|(b, &scale)| report(b, scale, &values, skip)).collect();
    Ok(LinearFit { values, covariance, condition_number, blocks: reports })
}

/// The weighted rows of every block from row `skip`, each block shifted back by `shift`.
fn stack(blocks: &[EquationBlock], scales: &[f64], skip: usize, shift: usize) -> (DMatrix<f64>, DVector<f64>) {
    let n: usize = blocks.iter().map(|b| b.observation.len().saturating_sub(skip)).sum();
    let p = blocks.first().map_or(0, |b| b.regressor.ncols());
    let mut w = DMatrix::zeros(n, p);
    let mut y = DVector::zeros(n);
    let mut row = 0;
    for (b, scale) in blocks.iter().zip(scales) {
        for k in skip..b.observation.len() {
            w.row_mut(row).copy_from(&(b.regressor.row(k - shift) / *scale));
            y[row] = b.observation[k - shift] / scale;
            row += 1;
        }
    }
    (w, y)
}

fn numerical(what: &str) -> Error {
    EstimationError::Numerical(format!("identification: {what}")).into()
}

/// The condition number of `w` with unit-norm columns; an error naming the worst-determined
/// parameter above 1e10.
fn condition(w: &DMatrix<f64>, columns: &[&str]) -> Result<f64, Error> {
    let mut scaled = w.clone();
    for (j, name) in columns.iter().enumerate() {
        let norm = scaled.column(j).norm();
        if !(norm > 0.0 && norm.is_finite()) {
            return Err(EstimationError::Numerical(format!(
                "identification: the data carry no information on {name} (its regressor column is {norm})"
            ))
            .into());
        }
        scaled.column_mut(j).unscale_mut(norm);
    }
    let svd = scaled.svd(false, true);
    let (largest, smallest) = (svd.singular_values.max(), svd.singular_values.min());
    let number = largest / smallest;
    if !(number.is_finite() && number < 1e10) {
        let v_t = svd.v_t.as_ref().ok_or_else(|| numerical("no SVD"))?;
        let weakest = svd.singular_values.imin();
        let worst = v_t.row(weakest).transpose().iamax();
        return Err(EstimationError::Numerical(format!(
            "identification: the data cannot tell {} from the other parameters (condition number {number:.3e}); \
             excite the robot more richly",
            columns[worst]
        ))
        .into());
    }
    Ok(number)
}

fn report(block: &EquationBlock, scale: f64, values: &DVector<f64>, skip: usize) -> BlockReport {
    let residual: Vec<f64> =
        (skip..block.observation.len()).map(|k| block.observation[k] - (block.regressor.row(k) * values)[0]).collect();
    let rms = |v: &mut dyn Iterator<Item = f64>, n: usize| (v.map(|x| x * x).sum::<f64>() / n.max(1) as f64).sqrt();
    BlockReport {
        name: block.name,
        rows: residual.len(),
        residual_rms: rms(&mut residual.iter().copied(), residual.len()),
        observation_rms: rms(&mut block.observation.iter().copied(), block.observation.len()),
        scale,
        whiteness: ljung_box(&residual),
    }
}

/// The Ljung–Box whiteness statistic of `residual` (module documentation).
pub fn ljung_box(residual: &[f64]) -> Whiteness {
    let n = residual.len();
    let lags = (n / 5).clamp(1, 20);
    let mean = residual.iter().sum::<f64>() / n.max(1) as f64;
    let variance: f64 = residual.iter().map(|r| (r - mean).powi(2)).sum();
    let rho = |k: usize| {
        if variance > 0.0 && k < n {
            (k..n).map(|i| (residual[i] - mean) * (residual[i - k] - mean)).sum::<f64>() / variance
        } else {
            0.0
        }
    };
    let nf = n as f64;
    let statistic = nf * (nf + 2.0) * (1..=lags).map(|k| rho(k).powi(2) / (nf - k as f64).max(1.0)).sum::<f64>();
    let p_value = ChiSquared::new(lags as f64).map_or(f64::NAN, |d| 1.0 - d.cdf(statistic));
    Whiteness { lags, statistic, p_value, lag_one: rho(1) }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, StandardNormal};

    /// Two blocks of y = W p + e, the second 10 times noisier, with p = (2, −1, 0.5); the
    /// regressor's columns are AR(1) series (ρ = 0.9), so that a row predicts the next one, as
    /// a robot's motion does.
    fn blocks(seed: u64, n: usize) -> Vec<EquationBlock> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let truth = DVector::from_vec(vec![2.0, -1.0, 0.5]);
        let mut normal = move || -> f64 { StandardNormal.sample(&mut rng) };
        [("quiet", 0.1), ("noisy", 1.0)]
            .into_iter()
            .map(|(name, sigma)| {
                let mut regressor = DMatrix::zeros(n, 3);
                for k in 0..n {
                    for j in 0..3 {
                        let previous = if k > 0 { regressor[(k - 1, j)] } else { 0.0 };
                        regressor[(k, j)] = 0.9 * previous + normal();
                    }
                }
                let noise = DVector::from_fn(n, |_, _| sigma * normal());
                let observation = &regressor * &truth + noise;
                EquationBlock { name, regressor, observation }
            })
            .collect()
    }

    #[test]
    fn least_squares_matches_the_normal_equations() {
        let b = blocks(1, 200);
        let fit = identify(&b, &["a", "b", "c"], Method::LeastSquares, 1).unwrap();
        let (w, y) = stack(&b, &[1.0, 1.0], 0, 0);
        let normal = (w.transpose() * &w).try_inverse().unwrap() * w.transpose() * y;
        assert!((fit.values - normal).amax() < 1e-12);
    }

    /// 95 % intervals over 400 seeded problems: the coverage of each method's intervals is
    /// within the binomial spread of 95 %, and weighting narrows them.
    #[test]
    fn intervals_cover_the_truth_at_their_level() {
        let truth = [2.0, -1.0, 0.5];
        for method in Method::LINEAR {
            let mut covered = 0;
            let mut width = 0.0;
            for seed in 0..400 {
                let fit = identify(&blocks(seed, 200), &["a", "b", "c"], method, 1).unwrap();
                covered += (0..3).filter(|&i| (fit.values[i] - truth[i]).abs() <= 1.96 * fit.std(i)).count();
                width += fit.std(0);
            }
            let coverage = covered as f64 / 1200.0;
            // ±3 binomial standard deviations of 1200 draws at 0.95.
            assert!((coverage - 0.95).abs() < 0.019, "{}: coverage {coverage}", method.name());
            if method == Method::WeightedLeastSquares {
                let ordinary: f64 = (0..400)
                    .map(|seed| identify(&blocks(seed, 200), &["a", "b", "c"], Method::LeastSquares, 1).unwrap().std(0))
                    .sum();
                assert!(width < 0.5 * ordinary, "weighted {width} vs ordinary {ordinary}");
            }
        }
    }

    #[test]
    fn a_parameter_the_data_cannot_separate_is_named() {
        let mut b = blocks(2, 50);
        for block in &mut b {
            let copy = block.regressor.column(0).into_owned();
            block.regressor.set_column(2, &(copy * 2.0));
        }
        let error = identify(&b, &["a", "b", "c"], Method::LeastSquares, 1).unwrap_err().to_string();
        assert!(error.contains("cannot tell") && (error.contains(" a ") || error.contains(" c ")), "{error}");
        let zero = {
            let mut b = blocks(3, 50);
            b.iter_mut().for_each(|block| block.regressor.set_column(1, &DVector::zeros(50)));
            identify(&b, &["a", "b", "c"], Method::LeastSquares, 1).unwrap_err().to_string()
        };
        assert!(zero.contains("no information on b"), "{zero}");
    }

    #[test]
    fn ljung_box_tells_white_from_correlated_residuals() {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let white: Vec<f64> = (0..2000).map(|_| StandardNormal.sample(&mut rng)).collect();
        let correlated: Vec<f64> = white.windows(5).map(|w| w.iter().sum()).collect();
        assert!(ljung_box(&white).p_value > 0.01);
        let c = ljung_box(&correlated);
        assert!(c.p_value < 1e-6 && (c.lag_one - 0.8).abs() < 0.05, "{c:?}");
    }
}
