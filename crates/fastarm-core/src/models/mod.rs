//! Robot models. Adding a robot means adding one file here that implements
//! [`crate::Model`], [`crate::Outputs`] and [`crate::parameters::ParameterSet`].

pub mod arm;
pub mod fivebar;
pub mod par2;
