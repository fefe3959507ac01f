//! Integrators: classic RK4, the discrete-time map of every filter `[E 3.2]`; RK4 with
//! substeps as the reference integrator for simulated truth; and the exact Jacobian of the RK4
//! map by forward-mode automatic differentiation `[docs/fivebar.md, erratum 5]`.

use nalgebra::{SMatrix, SVector};
use num_dual::{DualSVec64, jacobian};

use crate::error::{Error, ModelError};
use crate::model::Model;
use crate::scalar::Real;

/// One classic fourth-order Runge-Kutta step of `x' = f(x)` over `h`.
pub fn rk4_step<T: Real, const N: usize>(
    f: impl Fn(&SVector<T, N>) -> SVector<T, N>,
    x: &SVector<T, N>,
    h: f64,
) -> SVector<T, N> {
    x + rk4_increment(f, x, h)
}

/// The increment `δ = h (k₁ + 2 k₂ + 2 k₃ + k₄) / 6` of one RK4 step, so that the step is `x + δ`.
pub fn rk4_increment<T: Real, const N: usize>(
    f: impl Fn(&SVector<T, N>) -> SVector<T, N>,
    x: &SVector<T, N>,
    h: f64,
) -> SVector<T, N> {
    let (half, sixth) = (T::from(0.5 * h), T::from(h / 6.0));
    let k1 = f(x);
    let k2 = f(&(x + k1 * half));
    let k3 = f(&(x + k2 * half));
    let k4 = f(&(x + k3 * T::from(h)));
    (k1 + (k2 + k3) * T::from(2.0) + k4) * sixth
}

/// The discrete-time model `x_k = F(x_{k-1}, u)`: RK4 over `dt` in [`Model::substeps`] equal
/// steps (one for the five-bar and PAR2), the input held constant.
pub fn discrete_step<M, T, const NX: usize, const NU: usize, const NZ: usize>(
    model: &M,
    x: &SVector<T, NX>,
    u: &SVector<f64, NU>,
    dt: f64,
) -> SVector<T, NX>
where
    M: Model<NX, NU, NZ>,
    T: Real,
{
    x + discrete_increment(model, x, u, dt)
}

/// The increment `F(x, u) − x` of the discrete map. It depends on the leading
/// [`Model::DRIVING_STATES`] states of `x` only, since every RK4 stage reads only those. With
/// `n = Model::substeps(dt) > 1` it is the sum of the increments of `n` steps of `dt / n`.
pub fn discrete_increment<M, T, const NX: usize, const NU: usize, const NZ: usize>(
    model: &M,
    x: &SVector<T, NX>,
    u: &SVector<f64, NU>,
    dt: f64,
) -> SVector<T, NX>
where
    M: Model<NX, NU, NZ>,
    T: Real,
{
    let substeps = model.substeps(dt).max(1);
    let h = dt / substeps as f64;
    let mut increment = rk4_increment(|x| model.dynamics(x, u), x, h);
    for _ in 1..substeps {
        increment += rk4_increment(|x| model.dynamics(x, u), &(x + increment), h);
    }
    increment
}

/// The discrete map `F(x, u)` and its exact Jacobian `A = dF/dx` in one forward-mode pass over
/// the `D` leading states, at least the [`Model::DRIVING_STATES`] that the dynamics read
/// (checked): the other columns of `A` are unit columns, since `F(x) − x` does not depend on
/// those states. Any such `D` gives the same Jacobian; the smallest does the least work.
pub fn discrete_jacobian<M, const D: usize, const NX: usize, const NU: usize, const NZ: usize>(
    model: &M,
    x: &SVector<f64, NX>,
    u: &SVector<f64, NU>,
    dt: f64,
) -> (SVector<f64, NX>, SMatrix<f64, NX, NX>)
where
    M: Model<NX, NU, NZ>,
{
    const { assert!(D <= NX, "the dynamics cannot read more states than there are") };
    assert!(D >= M::DRIVING_STATES, "differentiate over all the states the dynamics read");
    let seeded: SVector<DualSVec64<D>, NX> = SVector::from_fn(|i, _| {
        let dual = DualSVec64::from_re(x[i]);
        if i < D { dual.derivative(i) } else { dual }
    });
    let image = discrete_step(model, &seeded, u, dt);
    let mut transition = SMatrix::<f64, NX, NX>::identity();
    for (i, entry) in image.iter().enumerate() {
        if let Some(row) = entry.eps.0 {
            transition.fixed_view_mut::<1, D>(i, 0).copy_from(&row.transpose());
        } else {
            transition.fixed_view_mut::<1, D>(i, 0).fill(0.0);
        }
    }
    (image.map(|entry| entry.re), transition)
}

/// The discrete map `F(x)` (RK4 over `dt` in `substeps` equal steps, as [`discrete_step`]) and
/// its exact Jacobian from a model's own directional derivatives: the tangent `T = ∂x/∂x₀`
/// rides along every stage, `kₛ = f(xₛ)` returned and `Kₛ = Df(xₛ) Tₛ` written by
/// `derivative(xₛ, Tₛ, Kₛ)`,
/// `xₛ₊₁ = x + cₛ h kₛ`, `Tₛ₊₁ = T + cₛ h Kₛ`, so that `A = T` after the last step. For a model
/// that knows `Df` analytically ([`Model::transition_jacobian`]); equal to
/// [`discrete_jacobian`] to rounding.
pub fn tangent_jacobian<const NX: usize>(
    substeps: usize,
    x: &SVector<f64, NX>,
    dt: f64,
    derivative: impl Fn(&SVector<f64, NX>, &SMatrix<f64, NX, NX>, &mut SMatrix<f64, NX, NX>) -> SVector<f64, NX>,
) -> (SVector<f64, NX>, SMatrix<f64, NX, NX>) {
    let substeps = substeps.max(1);
    let h = dt / substeps as f64;
    let (mut state, mut tangent) = (*x, SMatrix::<f64, NX, NX>::identity());
    // In place: the tangents are NX² numbers, and copies of them would cost more than the sums.
    let (mut stage, mut slope, mut sum) = (tangent, SMatrix::zeros(), SMatrix::<f64, NX, NX>::zeros());
    for _ in 0..substeps {
        let k1 = derivative(&state, &tangent, &mut slope);
        sum.copy_from(&slope);
        stage.copy_from(&tangent);
        add_scaled(&mut stage, 0.5 * h, &slope);
        let k2 = derivative(&(state + k1 * (0.5 * h)), &stage, &mut slope);
        add_scaled(&mut sum, 2.0, &slope);
        stage.copy_from(&tangent);
        add_scaled(&mut stage, 0.5 * h, &slope);
        let k3 = derivative(&(state + k2 * (0.5 * h)), &stage, &mut slope);
        add_scaled(&mut sum, 2.0, &slope);
        stage.copy_from(&tangent);
        add_scaled(&mut stage, h, &slope);
        let k4 = derivative(&(state + k3 * h), &stage, &mut slope);
        sum += &slope;
        state += (k1 + (k2 + k3) * 2.0 + k4) * (h / 6.0);
        add_scaled(&mut tangent, h / 6.0, &sum);
    }
    (state, tangent)
}

/// `target += factor · matrix`, in place.
fn add_scaled<const NX: usize>(target: &mut SMatrix<f64, NX, NX>, factor: f64, matrix: &SMatrix<f64, NX, NX>) {
    target.zip_apply(matrix, |entry, value| *entry += factor * value);
}

/// The measurement `h(x)` and its exact Jacobian `H = dh/dx`.
pub fn measurement_jacobian<M, const NX: usize, const NU: usize, const NZ: usize>(
    model: &M,
    x: &SVector<f64, NX>,
) -> (SVector<f64, NZ>, SMatrix<f64, NZ, NX>)
where
    M: Model<NX, NU, NZ>,
{
    jacobian(|x: SVector<DualSVec64<NX>, NX>| model.measure(&x), x)
}

/// Reference integrator for simulated truth: RK4 with equal substeps no longer than
/// `max_step`. At the five-bar's time scales (fastest mode about 15 rad/s) a 1 ms step keeps
/// the relative energy error near 1e-10 over 10 s, far below what the filters resolve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReferenceIntegrator {
    max_step: f64,
}

impl ReferenceIntegrator {
    /// An integrator whose substeps are at most `max_step` seconds long.
    pub fn new(max_step: f64) -> Result<Self, Error> {
        if max_step.is_finite() && max_step > 0.0 {
            Ok(Self { max_step })
        } else {
            Err(ModelError::Input(format!("reference integrator step = {max_step}: must be a positive number")).into())
        }
    }

    /// The longest substep.
    pub fn max_step(&self) -> f64 {
        self.max_step
    }

    /// Advances `x` over `dt` with the input held constant.
    pub fn advance<M, const NX: usize, const NU: usize, const NZ: usize>(
        &self,
        model: &M,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
        dt: f64,
    ) -> SVector<f64, NX>
    where
        M: Model<NX, NU, NZ>,
    {
        let substeps = (dt / self.max_step).ceil().max(1.0) as usize;
        let h = dt / substeps as f64;
        (0..substeps).fold(*x, |x, _| discrete_step(model, &x, u, h))
    }
}
