//! One error type for the core, grouped by kind so that the Python and C layers map it once.

/// Why a core call failed. The message names the quantity, its index and its value.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A model parameter is unknown, malformed or physically invalid.
    #[error("{0}")]
    Parameter(String),
    /// An argument to an algorithm is invalid: a wrong size, NaN or Inf, a non-increasing time.
    #[error("{0}")]
    Input(String),
    /// A calculation could not be completed (e.g. a covariance that is not positive definite
    /// under the `error` repair policy).
    #[error("{0}")]
    Numerical(String),
    /// A point or configuration of a robot's geometry is unreachable, outside its working mode,
    /// or within the margin of a singularity.
    #[error("{0}")]
    Geometry(String),
}

impl Error {
    /// Stable integer code of the error kind, shared by the C ABI and the Python exceptions.
    pub fn code(&self) -> i32 {
        match self {
            Error::Parameter(_) => 1,
            Error::Input(_) => 2,
            Error::Numerical(_) => 3,
            Error::Geometry(_) => 4,
        }
    }

    /// The same error with its message prefixed by `context` (e.g. `row 5 (t = 0.07 s)`).
    pub fn in_context(self, context: &str) -> Self {
        let prefix = |message: String| format!("{context}: {message}");
        match self {
            Error::Parameter(message) => Error::Parameter(prefix(message)),
            Error::Input(message) => Error::Input(prefix(message)),
            Error::Numerical(message) => Error::Numerical(prefix(message)),
            Error::Geometry(message) => Error::Geometry(prefix(message)),
        }
    }
}

/// Checks that a value is finite, naming it in the error.
pub fn require_finite(quantity: &str, value: f64) -> Result<f64, Error> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(Error::Input(format!("{quantity} = {value}: must be a finite number")))
    }
}
