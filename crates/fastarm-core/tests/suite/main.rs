//! The integration tests of fastarm-core, one module per file, in one test binary: linked once
//! against the core instead of once per file, and the generic filters instantiated once for
//! all of them, which keeps the build of `make test` short.

mod arm_estimation;
mod arm_models;
mod control_closed_loop;
mod control_lyapunov;
mod control_observer;
mod control_projection;
mod estimate_consistency;
mod estimate_driving_states;
mod estimate_fivebar;
mod estimate_iterated;
mod estimate_linear;
mod estimate_noise_period;
mod estimate_repair;
mod estimate_sigma_points;
mod estimate_square_root;
mod estimate_tuning;
mod fivebar_control;
mod fivebar_derivatives;
mod fivebar_jacobian;
mod fivebar_model;
mod identify_fivebar;
mod identify_par2;
mod monte_carlo;
mod par2_dynamics;
mod par2_geometry;
mod par2_regressor;
mod par2_trajectory;
mod property_filters;
mod rigid_body_pinocchio;
mod rigid_body_properties;
mod trajectory_spline;
