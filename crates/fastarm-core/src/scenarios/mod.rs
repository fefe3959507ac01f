//! The papers' experimental set-ups as data (initial states, covariances, inputs, timing), and
//! the default settings of an arm from its URDF.

pub mod arm;
pub mod fivebar_paper;
