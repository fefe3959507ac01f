//! The scalar every model is generic over.

use nalgebra::Scalar;
use num_dual::DualNum;

/// A real number type that models compute with: `f64` for propagation, or a forward-mode
/// dual number of `num-dual` (e.g. `DualSVec64<N>`) so that one evaluation of a model also
/// yields its exact Jacobian. Constants enter as `f64` through `From<f64>` and the mixed
/// operators of [`DualNum`].
pub trait Real: DualNum<Primitive = f64> + Scalar + Copy {}

impl<T: DualNum<Primitive = f64> + Scalar + Copy> Real for T {}
