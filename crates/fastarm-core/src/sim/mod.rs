//! Simulation of truth trajectories and of sensors.

pub mod calibration;
pub mod closed_loop;
pub mod monte_carlo;
pub mod quantization;
pub mod sensors;
pub mod simulate;
