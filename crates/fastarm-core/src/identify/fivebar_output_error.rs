//! Output-error refinement of a five-bar joint's parameters: the model simulated against the
//! log `[docs/identification.md, output error]`.
//!
//! # Equations
//! The joint model `[E (2.5)]`, `d q̈ = K (θ − q) − g c cos q`, `J θ̈ = u − B θ̇ − K (θ − q)`, is
//! integrated by RK4 over each sample period with the logged torque held (the log's convention),
//! and `p = (d, c, K, J, B)` minimises the weighted squared difference between the measured
//! angles and the simulated ones (Ljung 1999, § 7.3; Gautier et al. 2013 for robots):
//!
//! `min_p Σ_w Σ_{k ∈ w} ((q_k − q̂_k(p)) / σ_q)² + ((θ_k − θ̂_k(p)) / σ_θ)²`
//!
//! (the two-encoder form only: without the motor encoders, a window's motor state would come from
//! the filtered q̈ and q⃛ through the link equation, and the filter's error biases d, K and J by
//! up to 2 % even on exact data, worse than the link-only form's own fit). Joint 1 of the five-bar stands near q = π/2, where
//! gravity makes it unstable without its controller, so a simulation of the whole log diverges.
//! The log is cut into windows `w` of one period of the joint's resonance
//! `f_r = sqrt(K (1/d + 1/J)) / 2π` (of the start), each simulated from the state the filtered
//! log gives at its first sample (multiple shooting with the initial states taken from the data):
//! q, q̇, θ, θ̇ from the zero-phase filtered angles by central differences.
//!
//! The minimum is found by Gauss–Newton from the weighted least-squares fit, the sensitivities
//! `∂q̂/∂p` by central differences, each step halved until it lowers the cost; `σ_q`, `σ_θ` are
//! the residual RMS at the start, then once more at the first minimum. Within a window the
//! residuals are strongly correlated (the torque noise moves the motion for the rest of it), so
//! `σ² (Gᵀ G)⁻¹` would be far too small: the covariance is the cluster-robust sandwich
//! `(Gᵀ G)⁻¹ (Σ_w G_wᵀ r_w r_wᵀ G_w) (Gᵀ G)⁻¹` over the windows, which need only the windows to be
//! independent of each other (White 1980; Liang & Zeger 1986).

use nalgebra::{DMatrix, DVector, SVector};

use crate::error::{Error, EstimationError};
use crate::identify::fivebar::{Equations, PARAMETERS};
use crate::identify::least_squares::{EquationBlock, LinearFit, Method, identify};
use crate::integrate::rk4_step;
use crate::models::fivebar::{Joint, LinkAngle};

/// The signals of one joint: the raw and filtered angles, the torque, the period.
struct JointLog<'a> {
    link: &'a [f64],
    motor: &'a [f64],
    torque: &'a [f64],
    filtered_link: Vec<f64>,
    filtered_motor: Vec<f64>,
    period: f64,
    gravity: f64,
    windows: Vec<(usize, usize)>,
}

/// Refines `start` (`(d, c, K, J, B)` of joint i, from weighted least squares) by output error
/// (module documentation).
///
/// # Errors
/// [`EstimationError::Input`] for a log without motor angles or too short for five windows;
/// [`EstimationError::Numerical`] when Gauss–Newton does not converge in 50 steps or the
/// simulation leaves finite numbers (naming the joint's parameters at that point); the errors
/// of [`identify`]. A point where no step lowers the cost any more is the minimum.
pub(crate) fn refine(equations: &Equations<'_>, i: usize, start: &LinearFit, gravity: f64) -> Result<LinearFit, Error> {
    let log = equations.log;
    let motor = log.motor.ok_or_else(|| {
        Error::from(EstimationError::Input(
            "output-error identification needs the motor encoders (the two-encoder form): without them a \
             window's motor state comes from filtered derivatives, which bias it by percents; use wls"
                .into(),
        ))
    })?;
    let first = *equations.sampling.kept.first().unwrap_or(&0);
    let last = *equations.sampling.kept.last().unwrap_or(&0);
    let mut p = SVector::<f64, 5>::from_iterator(start.values.iter().copied());
    let length = (1.0 / (resonance(&p) * equations.sampling.period)).round().max(4.0) as usize;
    let joint = JointLog {
        link: log.link[i],
        motor: motor[i],
        torque: log.torque[i],
        filtered_link: equations.sampling.filter.zero_phase(log.link[i]),
        filtered_motor: equations.sampling.filter.zero_phase(motor[i]),
        period: equations.sampling.period,
        gravity,
        windows: (first..last.saturating_sub(length)).step_by(length).map(|s| (s, s + length)).collect(),
    };
    if joint.windows.len() < 5 {
        return Err(EstimationError::Input(format!(
            "output-error identification: the log holds {} windows of {length} samples (one resonance period); \
             record a longer log",
            joint.windows.len()
        ))
        .into());
    }
    let mut scales = joint.scales(&p)?;
    for pass in 0..2 {
        p = gauss_newton(&joint, p, &scales)?;
        if pass == 0 {
            scales = joint.scales(&p)?;
        }
    }
    joint.fit(&p, &scales)
}

/// The resonance `sqrt(K (1/d + 1/J)) / 2π` (Hz) of `p = (d, c, K, J, B)`.
fn resonance(p: &SVector<f64, 5>) -> f64 {
    (p[2] * (1.0 / p[0] + 1.0 / p[3])).sqrt() / std::f64::consts::TAU
}

const MAX_ITERATIONS: usize = 50;
/// The signals compared: the link and the motor angle.
const SIGNALS: usize = 2;

/// Gauss–Newton from `p` with fixed `scales` (module documentation).
fn gauss_newton(joint: &JointLog<'_>, mut p: SVector<f64, 5>, scales: &[f64]) -> Result<SVector<f64, 5>, Error> {
    let physical = |p: &SVector<f64, 5>| p[0] > 0.0 && p[2] > 0.0 && p[3] > 0.0 && p[4] >= 0.0;
    let cost = |p: &SVector<f64, 5>| joint.residuals(p, scales).map_or(f64::INFINITY, |r| r.norm_squared());
    for _ in 0..MAX_ITERATIONS {
        let before = cost(&p);
        let step = identify(&joint.linearised(&p, scales)?, &PARAMETERS, Method::LeastSquares, 1)?;
        let mut delta = SVector::<f64, 5>::from_iterator(step.values.iter().copied());
        let mut halvings = 0;
        while !(physical(&(p + delta)) && cost(&(p + delta)) <= before) {
            delta *= 0.5;
            halvings += 1;
            if halvings == 30 {
                // No step lowers the cost: p is the minimum to the precision the log allows.
                return Ok(p);
            }
        }
        p += delta;
        if delta.component_div(&p).amax() < 1e-10 || before - cost(&p) <= 1e-12 * before {
            return Ok(p);
        }
    }
    Err(EstimationError::Numerical(format!(
        "output-error identification: Gauss–Newton did not converge in {MAX_ITERATIONS} steps (at d, c, K, J, B = \
         {:?})",
        p.as_slice()
    ))
    .into())
}

impl JointLog<'_> {
    /// The residuals `(measured − simulated) / scale` of every window, signal by signal (all
    /// the link angle's, then all the motor angle's).
    fn residuals(&self, p: &SVector<f64, 5>, scales: &[f64]) -> Result<DVector<f64>, Error> {
        let rows: usize = self.windows.iter().map(|(s, e)| e - s).sum();
        let mut r = DVector::zeros(rows * SIGNALS);
        let mut row = 0;
        for &(start, end) in &self.windows {
            let mut x = self.initial_state(start);
            let joint = Joint { d: p[0], gc: self.gravity * p[1], k: p[2], j: p[3], b: p[4] };
            for k in start..end {
                let u = self.torque[k];
                x = rk4_step(
                    |x: &SVector<f64, 4>| {
                        let ql = LinkAngle::new(x[0]);
                        SVector::from([
                            x[1],
                            joint.link_acceleration(&ql, x[2]),
                            x[3],
                            joint.motor_acceleration(u, x[0], x[2], x[3]),
                        ])
                    },
                    &x,
                    self.period,
                );
                r[row] = (self.link[k + 1] - x[0]) / scales[0];
                r[rows + row] = (self.motor[k + 1] - x[2]) / scales[1];
                row += 1;
            }
        }
        if r.iter().all(|v| v.is_finite()) {
            Ok(r)
        } else {
            Err(EstimationError::Numerical(format!(
                "output-error identification: the simulation diverges at d, c, K, J, B = {:?}",
                p.as_slice()
            ))
            .into())
        }
    }

    /// `(q, q̇, θ, θ̇)` at sample k from the filtered angles (module documentation).
    fn initial_state(&self, k: usize) -> SVector<f64, 4> {
        let (q, theta) = (&self.filtered_link, &self.filtered_motor);
        let t2 = 2.0 * self.period;
        SVector::from([q[k], (q[k + 1] - q[k - 1]) / t2, theta[k], (theta[k + 1] - theta[k - 1]) / t2])
    }

    /// Each signal's residual RMS at `p`.
    fn scales(&self, p: &SVector<f64, 5>) -> Result<Vec<f64>, Error> {
        let r = self.residuals(p, &[1.0, 1.0])?;
        let rows = r.len() / SIGNALS;
        Ok((0..SIGNALS)
            .map(|s| {
                let rms = r.rows(s * rows, rows).norm() / (rows as f64).sqrt();
                if rms > 0.0 { rms } else { 1.0 }
            })
            .collect())
    }

    /// The residuals' linearisation at `p`: per signal, `r ≈ G δ` with `G = −∂r/∂p` by central
    /// differences.
    fn linearised(&self, p: &SVector<f64, 5>, scales: &[f64]) -> Result<Vec<EquationBlock>, Error> {
        let residual = self.residuals(p, scales)?;
        let mut sensitivity = DMatrix::zeros(residual.len(), 5);
        for j in 0..5 {
            let h = 1e-6 * p[j].abs().max(1e-6);
            let (mut plus, mut minus) = (*p, *p);
            plus[j] += h;
            minus[j] -= h;
            let column = (self.residuals(&minus, scales)? - self.residuals(&plus, scales)?) / (2.0 * h);
            sensitivity.set_column(j, &column);
        }
        let rows = residual.len() / SIGNALS;
        let names = ["link angle", "motor angle"];
        Ok((0..SIGNALS)
            .map(|s| EquationBlock {
                name: names[s],
                regressor: sensitivity.rows(s * rows, rows).into_owned(),
                observation: residual.rows(s * rows, rows).into_owned(),
            })
            .collect())
    }

    /// The fit at the minimum `p`: the last linearisation's report, its values p, and the
    /// windows' cluster-robust covariance (module documentation).
    fn fit(&self, p: &SVector<f64, 5>, scales: &[f64]) -> Result<LinearFit, Error> {
        let blocks = self.linearised(p, scales)?;
        let mut fit = identify(&blocks, &PARAMETERS, Method::LeastSquares, 1)?;
        let normal: DMatrix<f64> = blocks.iter().map(|b| b.regressor.transpose() * &b.regressor).sum();
        let information = normal.try_inverse().ok_or_else(|| {
            Error::from(EstimationError::Numerical("output-error identification: GᵀG is singular".into()))
        })?;
        let mut scores = Vec::with_capacity(self.windows.len());
        let mut offset = 0;
        for &(start, end) in &self.windows {
            let score: DVector<f64> = blocks
                .iter()
                .map(|b| b.regressor.rows(offset, end - start).transpose() * b.observation.rows(offset, end - start))
                .sum();
            scores.push(score);
            offset += end - start;
        }
        let meat: DMatrix<f64> = scores.iter().map(|s| s * s.transpose()).sum();
        fit.covariance = &information * meat * &information;
        fit.values = DVector::from_iterator(5, p.iter().copied());
        Ok(fit)
    }
}
