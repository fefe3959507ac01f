//! Zero heap allocation in the real-time steps, after warm-up, on the success path: a counting
//! global allocator sees every `malloc` of the test thread while the steps run.
//!
//! Filters: EKF, additive UKF and augmented UKF (plain and square-root), paper (12 states) and consistent (8 states)
//! formulations; one step is a time update, a measurement update and the output moments, as
//! in a real-time loop that reports acceleration and jerk every sample; and every estimator of
//! the registry through the online engine; the rigid-body algorithms on a 7-joint chain from a
//! URDF and an EKF step on the 28-state elastic arm built on it; every registry estimator on an
//! arm from its URDF, rigid and elastic.

use fastarm_alloc_check::{Allocations, CountingAllocator, count_allocations, is_counting};
use fastarm_core::estimate::registry::FORMULATIONS;
use fastarm_core::estimate::registry::{
    ConsistentAdditiveSquareRootUnscentedKalmanFilter, ConsistentAdditiveUnscentedKalmanFilter,
    ConsistentExtendedKalmanFilter, ConsistentSquareRootUnscentedKalmanFilter, ConsistentUnscentedKalmanFilter,
    PaperAdditiveSquareRootUnscentedKalmanFilter, PaperAdditiveUnscentedKalmanFilter, PaperExtendedKalmanFilter,
    PaperSquareRootUnscentedKalmanFilter, PaperUnscentedKalmanFilter,
};
use fastarm_core::estimate::{EstimationModel, EstimatorSpec, Filter, FilterKind, UnscentedScaling};
use fastarm_core::integrate::ReferenceIntegrator;
use fastarm_core::models::fivebar::{FiveBar, FiveBarConsistent, FiveBarPaper};
use fastarm_core::scenarios::fivebar_paper as paper;
use fastarm_core::scenarios::fivebar_paper::{consistent_settings, paper_settings};
use fastarm_core::sim::sensors::GaussianNoise;
use fastarm_core::sim::simulate::simulate;
use fastarm_core::{Model, Outputs};
use nalgebra::{SMatrix, SVector};

#[global_allocator]
static ALLOCATOR: CountingAllocator = CountingAllocator;

/// Steps before counting: lazily initialised state of the process (none known today) settles.
const WARM_UP: usize = 10;
/// Steps counted.
const STEPS: usize = 1000;

/// Calls `step(k)` for `k` in `0..WARM_UP`, then counts the heap requests of the calls for
/// `k` in `WARM_UP..WARM_UP + STEPS`. Any real-time step (a filter, a controller) is checked
/// with it.
fn allocations_over_steps(mut step: impl FnMut(usize)) -> Allocations {
    assert!(is_counting(), "the counting allocator is not installed: this test would prove nothing");
    for k in 0..WARM_UP {
        step(k);
    }
    let ((), counted) = count_allocations(|| {
        for k in WARM_UP..WARM_UP + STEPS {
            step(k);
        }
    });
    counted
}

fn assert_no_allocation(name: &str, counted: Allocations) {
    println!(
        "{name}: {} heap requests ({} bytes) over {STEPS} steps after {WARM_UP} warm-up steps",
        counted.requests, counted.bytes
    );
    assert_eq!(counted, Allocations::default(), "{name} allocated over {STEPS} steps");
}

/// The paper scenario's noisy measurements, long enough for the warm-up and the counted steps
/// (computed before counting: the simulator returns a `Vec`).
fn measurements() -> Vec<SVector<f64, 4>> {
    let model = FiveBarConsistent::default();
    let inputs = vec![SVector::from(paper::INPUT); WARM_UP + STEPS + 1];
    let x0: SVector<f64, 8> = SVector::from_fn(|i, _| paper::INITIAL_STATE[i]);
    let integrator = ReferenceIntegrator::new(paper::TRUTH_STEP).unwrap();
    let states = simulate(&model, &x0, &inputs, paper::SAMPLE_PERIOD, &integrator).unwrap();
    let r = SMatrix::from_diagonal(&SVector::from(paper::MEASUREMENT_NOISE));
    let mut noise = GaussianNoise::new(&r, 1).unwrap();
    states.iter().map(|x| model.measure(x) + noise.sample()).collect()
}

/// One filter's allocations: step `k` predicts over one sample period, updates with
/// measurement `k + 1` and computes the 12 output moments and the output mean.
fn filter_allocations<F, M, const NX: usize>(mut filter: F, model: &M) -> Allocations
where
    F: Filter<NX, 2, 4>,
    M: Model<NX, 2, 4> + Outputs<NX, 2, 12>,
{
    let z = measurements();
    let u = SVector::from(paper::INPUT);
    filter.update(model, &z[0]).unwrap();
    let mut checksum = 0.0;
    let counted = allocations_over_steps(|k| {
        filter.predict(model, &u, paper::SAMPLE_PERIOD).unwrap();
        let report = filter.update(model, &z[k + 1]).unwrap();
        let outputs = filter.output_moments(model, &u).unwrap();
        let (mean, _) = filter.output_mean::<M, 12>(model, &u).unwrap();
        checksum += report.normalised_innovation_squared + outputs.mean[10] + mean[11];
    });
    assert!(std::hint::black_box(checksum).is_finite());
    counted
}

fn scaling() -> UnscentedScaling {
    UnscentedScaling::PAPER
}

#[test]
fn extended_kalman_filter_paper_does_not_allocate() {
    let filter = PaperExtendedKalmanFilter::new(paper_settings()).unwrap();
    assert_no_allocation("EKF, paper", filter_allocations(filter, &FiveBarPaper::default()));
}

#[test]
fn extended_kalman_filter_consistent_does_not_allocate() {
    let filter = ConsistentExtendedKalmanFilter::new(consistent_settings()).unwrap();
    assert_no_allocation("EKF, consistent", filter_allocations(filter, &FiveBarConsistent::default()));
}

#[test]
fn additive_unscented_kalman_filter_paper_does_not_allocate() {
    let filter = PaperAdditiveUnscentedKalmanFilter::new(paper_settings(), scaling()).unwrap();
    assert_no_allocation("additive UKF, paper", filter_allocations(filter, &FiveBarPaper::default()));
}

#[test]
fn additive_unscented_kalman_filter_consistent_does_not_allocate() {
    let filter = ConsistentAdditiveUnscentedKalmanFilter::new(consistent_settings(), scaling()).unwrap();
    assert_no_allocation("additive UKF, consistent", filter_allocations(filter, &FiveBarConsistent::default()));
}

#[test]
fn augmented_unscented_kalman_filter_paper_does_not_allocate() {
    let filter = PaperUnscentedKalmanFilter::new(paper_settings(), scaling()).unwrap();
    assert_no_allocation("augmented UKF (L = 28), paper", filter_allocations(filter, &FiveBarPaper::default()));
}

#[test]
fn augmented_unscented_kalman_filter_consistent_does_not_allocate() {
    let filter = ConsistentUnscentedKalmanFilter::new(consistent_settings(), scaling()).unwrap();
    assert_no_allocation(
        "augmented UKF (L = 20), consistent",
        filter_allocations(filter, &FiveBarConsistent::default()),
    );
}

#[test]
fn square_root_unscented_kalman_filters_do_not_allocate() {
    let model = FiveBarPaper::default();
    let filter = PaperAdditiveSquareRootUnscentedKalmanFilter::new(paper_settings(), scaling()).unwrap();
    assert_no_allocation("additive SR-UKF, paper", filter_allocations(filter, &model));
    let filter = PaperSquareRootUnscentedKalmanFilter::new(paper_settings(), scaling()).unwrap();
    assert_no_allocation("augmented SR-UKF (L = 28), paper", filter_allocations(filter, &model));
    let model = FiveBarConsistent::default();
    let filter = ConsistentAdditiveSquareRootUnscentedKalmanFilter::new(consistent_settings(), scaling()).unwrap();
    assert_no_allocation("additive SR-UKF, consistent", filter_allocations(filter, &model));
    let filter = ConsistentSquareRootUnscentedKalmanFilter::new(consistent_settings(), scaling()).unwrap();
    assert_no_allocation("augmented SR-UKF (L = 20), consistent", filter_allocations(filter, &model));
}

/// Every estimator of the registry, through the online engine behind slices (what the Python
/// binding, the C ABI and the Monte Carlo run): a step, the outputs with their standard
/// deviations, the state and the innovation.
#[test]
fn every_registry_estimator_steps_without_allocating() {
    let z = measurements();
    let u = SVector::from(paper::INPUT);
    for formulation in FORMULATIONS {
        let model = EstimationModel::fivebar(formulation.name, FiveBar::default()).unwrap();
        // The encoders formulation also measures the motor angles: here the link angles again.
        let rows: Vec<Vec<f64>> = z
            .iter()
            .map(|r| {
                if formulation.measurements == 6 {
                    vec![r[0], r[1], r[0], r[1], r[2], r[3]]
                } else {
                    r.as_slice().to_vec()
                }
            })
            .collect();
        for filter in FilterKind::ALL {
            let mut estimator = model.build(&EstimatorSpec { filter, ..EstimatorSpec::default() }).unwrap();
            let (n, m) = (formulation.states, formulation.measurements);
            let (mut mean, mut std) = ([0.0; 12], [0.0; 12]);
            let (mut state, mut state_std, mut innovation) = ([0.0; 12], [0.0; 12], [0.0; 6]);
            let counted = allocations_over_steps(|k| {
                estimator.step(k as f64 * paper::SAMPLE_PERIOD, &rows[k], u.as_slice()).unwrap();
                estimator.outputs_to(&mut mean, Some(&mut std)).unwrap();
                estimator.state_to(&mut state[..n], &mut state_std[..n], None).unwrap();
                estimator.innovation_to(&mut innovation[..m]).unwrap();
            });
            assert!(std::hint::black_box(mean[10] + state[0] + innovation[0]).is_finite());
            assert_no_allocation(&format!("{} on {}, engine", filter.name(), formulation.name), counted);
        }
    }
}

/// The counter itself: one `Vec` of the warm-up-free kind is seen, so a zero above is real.
#[test]
fn the_counter_sees_an_allocation() {
    let ((), counted) = count_allocations(|| {
        let v: Vec<f64> = std::hint::black_box(Vec::with_capacity(16));
        drop(v);
    });
    assert_eq!(counted.requests, 1);
    assert_eq!(counted.bytes, 16 * 8);
}

/// The PAR2 control step of a 2 kHz loop: encoder quantization, high-gain observer, controller,
/// saturation, and the plant's RK4 substeps over the sample period (the closed loop's `step`).
fn par2_control_allocations(controller: fastarm_core::control::registry::ControllerSettings) -> Allocations {
    use fastarm_core::models::par2::{Par2Parameters, Par2Plant, Par2Simplified};
    use fastarm_core::sim::par2_closed_loop::{ClosedLoopSettings, Par2ClosedLoop};
    use fastarm_core::trajectory::cycle::{CycleSettings, PickAndPlaceCycle};

    let plant = Par2Plant::default();
    let nominal = Par2Simplified::new(&Par2Parameters::default()).unwrap();
    let cycle = PickAndPlaceCycle::new(CycleSettings::default(), plant.geometry()).unwrap();
    let mut closed_loop =
        Par2ClosedLoop::new(&plant, &nominal, &cycle, &controller, &ClosedLoopSettings::default()).unwrap();
    let mut checksum = 0.0;
    let counted = allocations_over_steps(|_| {
        checksum += closed_loop.step().unwrap().torque[0];
    });
    assert!(std::hint::black_box(checksum).is_finite());
    counted
}

#[test]
fn par2_pd_control_step_does_not_allocate() {
    let controller = fastarm_core::control::registry::ControllerKind::ProportionalDerivative.settings(None, None);
    assert_no_allocation("PAR2 control step, PD + HGO + plant", par2_control_allocations(controller));
}

#[test]
fn par2_dual_mode_control_step_does_not_allocate() {
    let controller = fastarm_core::control::registry::ControllerKind::DualMode.settings(None, None);
    assert_no_allocation("PAR2 control step, DM + HGO + plant", par2_control_allocations(controller));
}

/// The five-bar tracking loop's step (sensors, the filter online, the controller, saturation,
/// the actuators' noise and the plant's RK4 substeps) for every controller and state source.
#[test]
fn the_fivebar_control_loop_does_not_allocate() {
    use fastarm_core::sim::fivebar_closed_loop::{
        FiveBarControllerKind, FiveBarLoopSettings, FiveBarStateSourceKind, FiveBarTrajectory, fivebar_loop,
    };
    let robot = FiveBar::default();
    let settings = FiveBarLoopSettings::default();
    for controller in FiveBarControllerKind::ALL {
        for source in FiveBarStateSourceKind::ALL {
            let trajectory = FiveBarTrajectory::default_sine().unwrap();
            let mut closed_loop = fivebar_loop(&robot, &robot, controller, source, trajectory, &settings, 0.1).unwrap();
            let mut checksum = 0.0;
            let counted = allocations_over_steps(|_| {
                checksum += closed_loop.step::<6>().unwrap().control.torque[0];
            });
            assert!(std::hint::black_box(checksum).is_finite());
            assert_no_allocation(&format!("five-bar loop, {} with {}", controller.name(), source.name()), counted);
        }
    }
}

/// The smoother's backward step on the paper model's 12 states, from an EKF's forward pass:
/// fixed-size all through (the batch keeps the rows; each step allocates nothing).
#[test]
fn smoother_backward_step_does_not_allocate() {
    use fastarm_core::estimate::Estimate;
    use fastarm_core::estimate::smoother::{Gaussian, backward_step};
    let model = FiveBarPaper::default();
    let mut filter = PaperExtendedKalmanFilter::new(paper_settings()).unwrap();
    filter.keep_smoothing_cross_covariance(true);
    let filtered = Gaussian { state: *filter.state(), covariance: *filter.covariance() };
    filter.predict(&model, &SVector::from(paper::INPUT), paper::SAMPLE_PERIOD).unwrap();
    let predicted = Gaussian { state: *filter.state(), covariance: *filter.covariance() };
    let cross = *filter.smoothing_cross_covariance();
    let mut next = predicted;
    let allocations = allocations_over_steps(|_| {
        next = backward_step(&filtered, &predicted, &cross, &next).unwrap();
    });
    assert_no_allocation("RTS backward step, 12 states", allocations);
}

/// The Panda's arm chain (7 joints) read from the URDF the fixtures use, with elastic joints.
fn elastic_panda() -> fastarm_core::models::arm::ElasticArm7 {
    use fastarm_core::models::arm::{ElasticArm7, ElasticityTable};
    use fastarm_core::rigid_body::urdf::{Options, parse};
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../tests/fixtures/rigid_body/urdf/panda.urdf");
    let text = std::fs::read_to_string(path).unwrap();
    let locked = [("panda_finger_joint1", 0.015), ("panda_finger_joint2", 0.025)];
    let options = Options {
        tip_link: Some("panda_hand_tcp".to_owned()),
        locked: locked.iter().map(|(name, q)| ((*name).to_owned(), *q)).collect(),
    };
    let robot = parse(&text, path, &options).unwrap();
    let table: String =
        robot.joints.iter().map(|j| format!("[{}]\nstiffness = 3000.0\nrotor_inertia = 0.1\n", j.name)).collect();
    let table = ElasticityTable::parse(&table, "panda.toml").unwrap();
    ElasticArm7::from_robot(&robot, &table, nalgebra::Vector3::new(0.0, 0.0, -9.81)).unwrap()
}

#[test]
fn rigid_body_algorithms_and_an_elastic_arm_ekf_step_do_not_allocate() {
    use fastarm_core::estimate::ExtendedKalmanFilter;
    use fastarm_core::rigid_body::{forward_dynamics, gravity_torque, inverse_dynamics, mass_matrix};
    let arm = elastic_panda();
    let chain = arm.chain().clone();
    let q = SVector::<f64, 7>::from_fn(|i, _| 0.1 * i as f64);
    let mut checksum = 0.0;
    let counted = allocations_over_steps(|k| {
        let dq = q * (k as f64 * 1e-3);
        let tau = inverse_dynamics(&chain, &q, &dq, &q);
        let ddq = forward_dynamics(&chain, &q, &dq, &tau);
        checksum += ddq[0] + mass_matrix(&chain, &q)[(1, 1)] + gravity_torque(&chain, &q)[2];
    });
    assert_no_allocation("RNEA, ABA, CRBA and gravity on the 7-joint Panda", counted);
    // One EKF step on the 28-state elastic Panda: time update (Jacobian by AD over 28 states),
    // update with the 35 sensors (joint-torque sensors missing), output moments.
    let x0 = SVector::<f64, 28>::zeros();
    let settings = fastarm_core::estimate::FilterSettings::new(
        x0,
        SMatrix::identity() * 1e-4,
        SMatrix::identity() * 1e-6,
        SMatrix::identity() * 1e-6,
    );
    let mut filter = ExtendedKalmanFilter::<28, 35>::new(settings).unwrap();
    let u = gravity_torque(&chain, &SVector::zeros());
    let z = SVector::<f64, 35>::from_fn(|i, _| if i >= 28 { f64::NAN } else { 0.0 });
    let counted = allocations_over_steps(|_| {
        filter.predict(&arm, &u, 1e-3).unwrap();
        let report = filter.update(&arm, &z).unwrap();
        let outputs = filter.output_moments::<_, 49>(&arm, &u).unwrap();
        checksum += report.normalised_innovation_squared + outputs.mean[0];
    });
    assert!(std::hint::black_box(checksum).is_finite());
    assert_no_allocation("EKF step on the 28-state elastic Panda", counted);
}

/// Every estimator of the registry on an arm from its URDF (the shipped three-joint arm, rigid
/// and elastic), through the online engine behind slices as the C ABI and Python run it, on its
/// simulated log.
#[test]
fn every_registry_estimator_steps_on_an_arm_without_allocating() {
    use fastarm_core::models::arm::{AnyArm, ElasticityTable};
    use fastarm_core::rigid_body::DEFAULT_GRAVITY;
    use fastarm_core::rigid_body::urdf::{Options, parse};
    use fastarm_core::sim::arm_simulation::ArmSimulation;

    let root = format!("{}/../../examples/robots", env!("CARGO_MANIFEST_DIR"));
    let read = |file: &str| std::fs::read_to_string(format!("{root}/{file}")).unwrap();
    let robot = parse(&read("arm3.urdf"), "arm3.urdf", &Options::default()).unwrap();
    let joints = ElasticityTable::parse(&read("arm3_elasticity.toml"), "arm3_elasticity.toml")
        .and_then(|table| table.joints(&robot))
        .unwrap();
    for elasticity in [None, Some(joints.as_slice())] {
        let arm = AnyArm::new(&robot, elasticity, nalgebra::Vector3::from(DEFAULT_GRAVITY)).unwrap();
        let log = ArmSimulation { duration: 1.1, ..ArmSimulation::default() }.run(&arm).unwrap();
        let quantities = arm.quantities();
        let width = log.columns.len();
        let column = |name: &str| log.columns.iter().position(|c| c == name);
        let rows: Vec<(f64, Vec<f64>, Vec<f64>)> = log
            .values
            .chunks_exact(width)
            .map(|row| {
                let z = quantities.measurements.iter().map(|m| column(m).map_or(f64::NAN, |j| row[j])).collect();
                (row[0], z, quantities.inputs.iter().map(|i| row[column(i).unwrap()]).collect())
            })
            .collect();
        let model = EstimationModel::Arm(arm);
        let (n, m, q) = (quantities.states.len(), quantities.measurements.len(), quantities.outputs.len());
        let (mut mean, mut std, mut state, mut state_std, mut innovation) =
            (vec![0.0; q], vec![0.0; q], vec![0.0; n], vec![0.0; n], vec![0.0; m]);
        for filter in FilterKind::ALL {
            let spec = EstimatorSpec {
                filter,
                initialisation: fastarm_core::estimate::Initialisation::FirstMeasurement,
                ..EstimatorSpec::default()
            };
            let mut estimator = model.build(&spec).unwrap();
            let counted = allocations_over_steps(|k| {
                let (t, z, u) = &rows[k];
                estimator.step(*t, z, u).unwrap();
                estimator.outputs_to(&mut mean, Some(&mut std)).unwrap();
                estimator.state_to(&mut state, &mut state_std, None).unwrap();
                estimator.innovation_to(&mut innovation).unwrap();
            });
            assert!(std::hint::black_box(mean[0] + state[0]).is_finite());
            let kind = model.formulation().name;
            assert_no_allocation(&format!("{} on arm3 ({kind}), engine", filter.name()), counted);
        }
    }
}
