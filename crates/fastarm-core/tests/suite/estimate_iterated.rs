//! The iterated EKF against what it must be: the EKF when it linearises once or when the
//! measurement is linear, and the maximum a posteriori estimate of the update when the
//! measurement is not (the gradient of the update's cost vanishes at its estimate, where the
//! EKF's does not).

use fastarm_core::estimate::ekf::Iteration;
use fastarm_core::estimate::{Estimate, ExtendedKalmanFilter, Filter, FilterSettings};
use fastarm_core::{Model, Quantity, Real};
use nalgebra::{SMatrix, SVector, matrix, vector};

const fn quantity(name: &'static str) -> Quantity {
    Quantity { name, unit: "1", description: "test quantity" }
}

/// A point drifting in the plane, seen by its range and bearing from the origin: a strongly
/// nonlinear measurement of a linear motion.
#[derive(Debug, Clone, Copy)]
struct RangeBearing;

impl Model<2, 1, 2> for RangeBearing {
    const NAME: &'static str = "range-bearing-test";
    const STATES: [Quantity; 2] = [quantity("x"), quantity("y")];
    const INPUTS: [Quantity; 1] = [quantity("u")];
    const MEASUREMENTS: [Quantity; 2] = [quantity("range"), quantity("bearing")];

    fn dynamics<T: Real>(&self, _x: &SVector<T, 2>, u: &SVector<f64, 1>) -> SVector<T, 2> {
        SVector::from([T::from(u[0]), T::from(0.0)])
    }

    fn measure<T: Real>(&self, x: &SVector<T, 2>) -> SVector<T, 2> {
        SVector::from([(x[0] * x[0] + x[1] * x[1]).sqrt(), x[1].atan2(x[0])])
    }
}

fn settings() -> FilterSettings<2, 2> {
    FilterSettings::new(
        vector![1.0, 0.5],
        matrix![0.5, 0.1; 0.1, 0.4],
        matrix![0.01, 0.0; 0.0, 0.01],
        matrix![
            0.01, 0.0;
            0.0, 0.001
        ],
    )
}

/// `∇J` of the update's cost `J(x) = ½ (x − x̂⁻)ᵀ P⁻⁻¹ (x − x̂⁻) + ½ (z − h(x))ᵀ R⁻¹ (z − h(x))`,
/// by central differences of J itself.
fn cost_gradient(x: &SVector<f64, 2>, prior: &SVector<f64, 2>, p: &SMatrix<f64, 2, 2>, z: &SVector<f64, 2>) -> f64 {
    let (p_inverse, r_inverse) = (p.try_inverse().unwrap(), settings().measurement_noise.try_inverse().unwrap());
    let cost = |x: &SVector<f64, 2>| {
        let (dx, dz) = (x - prior, z - RangeBearing.measure(x));
        0.5 * (dx.transpose() * p_inverse * dx)[0] + 0.5 * (dz.transpose() * r_inverse * dz)[0]
    };
    let h = 1e-6;
    (0..2)
        .map(|j| {
            let step = SVector::<f64, 2>::from_fn(|i, _| if i == j { h } else { 0.0 });
            ((cost(&(x + step)) - cost(&(x - step))) / (2.0 * h)).abs()
        })
        .fold(0.0, f64::max)
}

#[test]
fn the_iterated_update_is_the_maximum_a_posteriori_estimate_and_the_ekf_update_is_not() {
    let z = vector![2.4, 0.9];
    let mut ekf = ExtendedKalmanFilter::new(settings()).unwrap();
    let mut iekf = ExtendedKalmanFilter::iterated(settings(), Iteration::DEFAULT).unwrap();
    for filter in [&mut ekf, &mut iekf] {
        Filter::<2, 1, 2>::predict(filter, &RangeBearing, &vector![0.5], 0.1).unwrap();
    }
    let (prior, p) = (*iekf.state(), *iekf.covariance());
    ekf.update(&RangeBearing, &z).unwrap();
    let report = iekf.update(&RangeBearing, &z).unwrap();
    let (at_ekf, at_iekf) = (cost_gradient(ekf.state(), &prior, &p, &z), cost_gradient(iekf.state(), &prior, &p, &z));
    println!("|∇J| at the EKF's estimate {at_ekf:e}, at the iterated EKF's {at_iekf:e}");
    assert!(at_iekf < 1e-6, "{at_iekf}");
    assert!(at_ekf > 1e3 * at_iekf, "the EKF's estimate should be off the MAP here: {at_ekf}");
    assert!(iekf.covariance().iter().zip(p.iter()).all(|(a, b)| a.is_finite() && b.is_finite()));
    assert_eq!(report.rows_used, 2);
}

#[test]
fn one_iteration_is_the_ekf_bit_for_bit_and_bad_iterations_are_refused() {
    let once = Iteration { max_iterations: 1, tolerance: 1e-8 };
    let mut ekf = ExtendedKalmanFilter::new(settings()).unwrap();
    let mut iekf = ExtendedKalmanFilter::iterated(settings(), once).unwrap();
    for filter in [&mut ekf, &mut iekf] {
        Filter::<2, 1, 2>::predict(filter, &RangeBearing, &vector![0.5], 0.1).unwrap();
        filter.update(&RangeBearing, &vector![2.4, f64::NAN]).unwrap();
    }
    assert_eq!(ekf.state(), iekf.state());
    assert_eq!(ekf.covariance(), iekf.covariance());
    for bad in [Iteration { max_iterations: 0, tolerance: 1e-8 }, Iteration { max_iterations: 5, tolerance: 0.0 }] {
        let error = ExtendedKalmanFilter::iterated(settings(), bad).unwrap_err().to_string();
        assert!(error.contains("iterated EKF"), "{error}");
    }
}
