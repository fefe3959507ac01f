//! The model trait: what an estimator, a controller or a simulator needs from a robot.
//!
//! Dimensions are const generics: `NX` states, `NU` inputs, `NZ` measurements. A model owns
//! its (validated) parameters; algorithms take the model by reference per call and never own it.

use nalgebra::{SMatrix, SVector};
use num_dual::{DualSVec64, jacobian};

use crate::integrate;
use crate::scalar::Real;

/// Name, unit and meaning of one entry of a state, input, measurement or output vector.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Quantity {
    /// Short machine name, used as a CSV column (e.g. `q_l1`).
    pub name: &'static str,
    /// SI unit (e.g. `rad/s^2`).
    pub unit: &'static str,
    /// One-line human description.
    pub description: &'static str,
}

/// An unmodelled generalised force: it enters the time derivative of one state (a velocity,
/// as an acceleration) and is what the `physical` noise structure of
/// [`crate::estimate::tuning`] puts process noise on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Disturbance {
    /// Name, unit (of the acceleration it causes, held over a filter step) and meaning.
    pub quantity: Quantity,
    /// The state whose time derivative it disturbs.
    pub state: usize,
}

/// A continuous-time model `x' = f(x, u)`, `z = h(x)`, with additive noise in discrete time.
///
/// `f` and `h` are generic over the scalar so that dual numbers flow through them; they must
/// not allocate.
pub trait Model<const NX: usize, const NU: usize, const NZ: usize>: Sync {
    /// Short name of the model, e.g. `fivebar-paper`.
    const NAME: &'static str;
    /// The state vector's entries.
    const STATES: [Quantity; NX];
    /// The input vector's entries.
    const INPUTS: [Quantity; NU];
    /// The measurement vector's entries.
    const MEASUREMENTS: [Quantity; NZ];
    /// How many leading states the dynamics read: `f(x, u)` depends on `x[..DRIVING_STATES]`
    /// only, and the other states are integrators that never feed back. Estimators use it to
    /// skip work: the EKF differentiates over these states only
    /// ([`Model::transition_jacobian`]), and the UKF integrates a sigma point only if it differs
    /// from the centre point in these states. `NX` unless a model says otherwise.
    const DRIVING_STATES: usize = NX;
    /// For each measurement, the state it measures directly (`h` picks that state out), if
    /// any: what [`crate::estimate::engine::Initialisation::FirstMeasurement`] replaces in x̂₀.
    const MEASURED_STATES: [Option<usize>; NZ] = [None; NZ];
    /// Where unmodelled forces act (e.g. a torque on each body): the `physical` process noise
    /// structure. None unless a model says so.
    const DISTURBANCES: &'static [Disturbance] = &[];

    /// How many equal RK4 sub-steps the discrete map `F` takes over a step of `dt`
    /// ([`integrate::discrete_increment`]): 1 unless a model with fast modes (a stiff elastic
    /// joint) says otherwise, since one RK4 step over a tenth of a period or more is unstable.
    fn substeps(&self, _dt: f64) -> usize {
        1
    }

    /// Continuous dynamics `f(x, u)`: the time derivative of the state.
    fn dynamics<T: Real>(&self, x: &SVector<T, NX>, u: &SVector<f64, NU>) -> SVector<T, NX>;

    /// Noise-free measurement `h(x)`.
    fn measure<T: Real>(&self, x: &SVector<T, NX>) -> SVector<T, NZ>;

    /// The discrete map `F(x, u)` (RK4 over `dt`, [`Model::substeps`]) and its exact Jacobian `dF/dx`, by
    /// [`integrate::discrete_jacobian`] over all `NX` states. A model with
    /// `DRIVING_STATES < NX` overrides it to differentiate over those only.
    fn transition_jacobian(
        &self,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
        dt: f64,
    ) -> (SVector<f64, NX>, SMatrix<f64, NX, NX>)
    where
        Self: Sized,
    {
        integrate::discrete_jacobian::<Self, NX, NX, NU, NZ>(self, x, u, dt)
    }
}

/// Physical quantities reported for a state: the estimates users want, whether or not they are
/// states (for the consistent five-bar model, acceleration and jerk are functions of the state).
pub trait Outputs<const NX: usize, const NU: usize, const NY: usize> {
    /// The output vector's entries.
    const OUTPUTS: [Quantity; NY];

    /// The outputs `y = g(x, u)` for a state and the input acting at that time.
    fn outputs<T: Real>(&self, x: &SVector<T, NX>, u: &SVector<f64, NU>) -> SVector<T, NY>;

    /// The outputs and their exact Jacobian `G = ∂g/∂x` (the EKF's output moments): by
    /// forward-mode automatic differentiation over all `NX` states, unless a model knows better.
    fn output_jacobian(&self, x: &SVector<f64, NX>, u: &SVector<f64, NU>) -> (SVector<f64, NY>, SMatrix<f64, NY, NX>)
    where
        Self: Sized,
    {
        jacobian(|x: SVector<DualSVec64<NX>, NX>| self.outputs(&x, u), x)
    }
}
