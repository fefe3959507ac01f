//! The five-bar's analytic transition Jacobian (the variational RK4 of
//! `FiveBar::physical_transition`) against the automatic one (forward-mode dual numbers through
//! the same RK4 step), on seeded random states, inputs, steps and robots, in all three
//! formulations: the Jacobians agree to 1e-12 (relative to their largest entry) and the steps
//! are bit-identical.

use fastarm_core::Model;
use fastarm_core::integrate::{discrete_jacobian, discrete_step};
use fastarm_core::models::fivebar::{FiveBar, FiveBarConsistent, FiveBarEncoders, FiveBarPaper};
use nalgebra::{SMatrix, SVector};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

const CASES: usize = 200;

fn relative<const N: usize>(a: &SMatrix<f64, N, N>, b: &SMatrix<f64, N, N>) -> f64 {
    (a - b).abs().max() / b.abs().max()
}

fn robot(rng: &mut ChaCha8Rng) -> FiveBar {
    let factor = |rng: &mut ChaCha8Rng| [rng.random_range(0.5..2.0), rng.random_range(0.5..2.0)];
    FiveBar::default().scaled(factor(rng), factor(rng), factor(rng)).unwrap()
}

#[test]
fn the_analytic_jacobian_equals_automatic_differentiation() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut worst: f64 = 0.0;
    for _ in 0..CASES {
        let robot = robot(&mut rng);
        let x = SVector::<f64, 12>::from_fn(|i, _| match i {
            0..4 => rng.random_range(-3.5..3.5),
            4..8 => rng.random_range(-20.0..20.0),
            _ => rng.random_range(-100.0..100.0),
        });
        let u = SVector::from([rng.random_range(-10.0..10.0), rng.random_range(-10.0..10.0)]);
        let dt = rng.random_range(1e-4..0.03);
        let physical = x.fixed_rows::<8>(0).into_owned();

        let paper = FiveBarPaper(robot);
        let (state, jacobian) = paper.transition_jacobian(&x, &u, dt);
        let (_, automatic) = discrete_jacobian::<_, 12, 12, 2, 4>(&paper, &x, &u, dt);
        assert_eq!(state, discrete_step::<_, f64, 12, 2, 4>(&paper, &x, &u, dt), "paper step");
        worst = worst.max(relative(&jacobian, &automatic));

        let consistent = FiveBarConsistent(robot);
        let (state, jacobian) = consistent.transition_jacobian(&physical, &u, dt);
        let (_, automatic) = discrete_jacobian::<_, 8, 8, 2, 4>(&consistent, &physical, &u, dt);
        assert_eq!(state, discrete_step::<_, f64, 8, 2, 4>(&consistent, &physical, &u, dt), "consistent step");
        worst = worst.max(relative(&jacobian, &automatic));

        let encoders = FiveBarEncoders(robot);
        let (_, jacobian_encoders) = encoders.transition_jacobian(&physical, &u, dt);
        assert_eq!(jacobian_encoders, jacobian, "the encoders' model has the consistent dynamics");
    }
    println!("largest relative difference {worst:e}");
    assert!(worst < 1e-12, "largest relative difference {worst:e}");
}
