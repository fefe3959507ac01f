//! Simulation of truth trajectories and of sensors, and the sampled-data closed loop.

pub mod calibration;
pub mod closed_loop;
pub mod quantization;
pub mod sensors;
pub mod simulate;
