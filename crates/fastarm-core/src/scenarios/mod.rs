//! The papers' experimental set-ups as data: initial states, covariances, inputs, timing.

pub mod fivebar_paper;
