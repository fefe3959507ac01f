//! Identification of model parameters from logs `[docs/identification.md]`.
//!
//! - [`least_squares`]: linear identification (LS, WLS, IV) from blocks of equations, with
//!   covariances and the residuals' whiteness.
//! - [`spectrum`]: the derivative filter's cut-off from the data (and `sampling`: the log's
//!   checks, the filter and the kept samples every form shares).
//! - [`prediction`]: a model's torques against a log's (validation).
//! - [`par2`]: PAR2's identifiable parameter combinations from encoder angles and torques.
//! - [`fivebar`]: the five-bar's joint parameters (d, c, K, J, B) from link and motor encoders
//!   and torques ([`fivebar_link_only`]: from the link encoders and torques alone;
//!   `fivebar_output_error`: either fit refined by simulating the model against the log).

pub mod fivebar;
pub mod fivebar_link_only;
mod fivebar_output_error;
pub mod least_squares;
pub mod par2;
pub mod prediction;
mod sampling;
pub mod spectrum;
