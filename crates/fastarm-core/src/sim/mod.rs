//! Simulation of truth trajectories and of sensors.

pub mod sensors;
pub mod simulate;
