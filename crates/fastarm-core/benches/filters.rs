//! Criterion benchmarks of the five-bar estimators on the paper's problem: one filter step
//! (time update and measurement update) of the EKF, the paper's augmented UKF and the additive
//! UKF on the 12-state model (the EKF also with the automatic Jacobian it had before the
//! analytic one, side by side), one RK4 step of each formulation, the EKF's Jacobian of the RK4
//! map (analytic and automatic), the EKF's `A P Aᵀ` over the driving states against the dense
//! product, and whole 714-step runs of the runner (with output moments and stored results), as
//! `fastarm.estimate` makes them.
//!
//! The `arm` group times one filter step of arms from their URDF (`arm_step`) and the elastic
//! Panda's transition Jacobian, analytic against dual numbers (`arm_jacobian`).
//!
//! Run with `cargo bench -p fastarm-core --bench filters` (add `-- --warm-up-time 1
//! --measurement-time 3` for a short run); `make bench` runs it with the side-by-side
//! comparison against FilterPy and dynamax.
//!
//! The clock is the benchmark thread's CPU time ([`ThreadCpuTime`], `CLOCK_THREAD_CPUTIME_ID`),
//! not wall time: on a shared machine other processes then do not inflate the figures. Every
//! benchmark is single-threaded, so on an idle machine the two agree.

use std::hint::black_box;
use std::time::Duration;

use cpu_time::ThreadTime;
use criterion::measurement::{Measurement, ValueFormatter, WallTime};
use criterion::{BatchSize, Criterion, criterion_group, criterion_main};
use fastarm_core::Model;
use fastarm_core::estimate::registry::{
    PaperAdditiveUnscentedKalmanFilter, PaperExtendedKalmanFilter, PaperUnscentedKalmanFilter,
};
use fastarm_core::estimate::run::{Log as FlatLog, run};
use fastarm_core::estimate::symmetric::{propagate_covariance, symmetrise};
use fastarm_core::estimate::{Estimate, EstimationModel, EstimatorSpec, Filter, FilterKind, UnscentedScaling};
use fastarm_core::integrate::{ReferenceIntegrator, discrete_jacobian, discrete_step};
use fastarm_core::models::fivebar::{FiveBarConsistent, FiveBarPaper};
use fastarm_core::scenarios::fivebar_paper as paper;
use fastarm_core::scenarios::fivebar_paper::paper_settings;
use fastarm_core::sim::sensors::GaussianNoise;
use fastarm_core::sim::simulate::simulate;
use nalgebra::{SMatrix, SVector};

/// CPU time of the measuring thread, formatted as durations.
struct ThreadCpuTime;

impl Measurement for ThreadCpuTime {
    type Intermediate = ThreadTime;
    type Value = Duration;

    fn start(&self) -> ThreadTime {
        ThreadTime::now()
    }

    fn end(&self, started: ThreadTime) -> Duration {
        started.elapsed()
    }

    fn add(&self, a: &Duration, b: &Duration) -> Duration {
        *a + *b
    }

    fn zero(&self) -> Duration {
        Duration::ZERO
    }

    fn to_f64(&self, value: &Duration) -> f64 {
        value.as_nanos() as f64
    }

    fn formatter(&self) -> &dyn ValueFormatter {
        static WALL_TIME: WallTime = WallTime;
        WALL_TIME.formatter()
    }
}

type Bench = Criterion<ThreadCpuTime>;

fn configuration() -> Bench {
    Criterion::default().with_measurement(ThreadCpuTime)
}

/// Rows before the state a single-step benchmark starts from: past the initial transient.
const SETTLE: usize = 100;

/// The paper scenario's log: 715 rows of 14 ms (714 filter steps), seed 1.
struct Log {
    times: Vec<f64>,
    measurements: Vec<SVector<f64, 4>>,
    inputs: Vec<SVector<f64, 2>>,
}

fn paper_log() -> Log {
    let model = FiveBarConsistent::default();
    let rows = (paper::DURATION / paper::SAMPLE_PERIOD + 1e-9).floor() as usize + 1;
    let inputs = vec![SVector::from(paper::INPUT); rows];
    let x0: SVector<f64, 8> = SVector::from_fn(|i, _| paper::INITIAL_STATE[i]);
    let integrator = ReferenceIntegrator::new(paper::TRUTH_STEP).expect("the paper's truth step is valid");
    let states =
        simulate(&model, &x0, &inputs, paper::SAMPLE_PERIOD, &integrator).expect("the paper scenario simulates");
    let r = SMatrix::from_diagonal(&SVector::from(paper::MEASUREMENT_NOISE));
    let mut noise = GaussianNoise::new(&r, 1).expect("the paper's R is positive definite");
    let measurements = states.iter().map(|x| model.measure(x) + noise.sample()).collect();
    let times = (0..rows).map(|k| k as f64 * paper::SAMPLE_PERIOD).collect();
    Log { times, measurements, inputs }
}

/// `filter` after the first `SETTLE + 1` rows of `log` (rows `0..=SETTLE`).
fn settled<F: Filter<12, 2, 4>, M: Model<12, 2, 4>>(mut filter: F, model: &M, log: &Log) -> F {
    filter.update(model, &log.measurements[0]).expect("update");
    for k in 1..=SETTLE {
        filter.predict(model, &log.inputs[k - 1], paper::SAMPLE_PERIOD).expect("predict");
        filter.update(model, &log.measurements[k]).expect("update");
    }
    filter
}

/// The paper's model with the transition Jacobian by automatic differentiation over its 8
/// driving states, as before the analytic one: the before of the before/after.
struct AutomaticJacobian(FiveBarPaper);

impl Model<12, 2, 4> for AutomaticJacobian {
    const NAME: &'static str = "fivebar-paper-automatic-jacobian";
    const STATES: [fastarm_core::Quantity; 12] = FiveBarPaper::STATES;
    const INPUTS: [fastarm_core::Quantity; 2] = FiveBarPaper::INPUTS;
    const MEASUREMENTS: [fastarm_core::Quantity; 4] = FiveBarPaper::MEASUREMENTS;
    const DRIVING_STATES: usize = 8;

    fn dynamics<T: fastarm_core::Real>(&self, x: &SVector<T, 12>, u: &SVector<f64, 2>) -> SVector<T, 12> {
        self.0.dynamics(x, u)
    }

    fn measure<T: fastarm_core::Real>(&self, x: &SVector<T, 12>) -> SVector<T, 4> {
        self.0.measure(x)
    }

    fn transition_jacobian(
        &self,
        x: &SVector<f64, 12>,
        u: &SVector<f64, 2>,
        dt: f64,
    ) -> (SVector<f64, 12>, SMatrix<f64, 12, 12>) {
        discrete_jacobian::<Self, 8, 12, 2, 4>(self, x, u, dt)
    }
}

/// One step (predict + update) of a filter running through the log's rows after `SETTLE`, as
/// in a real-time loop; at the log's end it restarts from the settled state (one clone per 600
/// steps, a negligible share of the time).
fn bench_step<F: Filter<12, 2, 4> + Clone, M: Model<12, 2, 4>>(c: &mut Bench, name: &str, filter: F, model: &M) {
    let log = paper_log();
    let start = settled(filter, model, &log);
    let mut filter = start.clone();
    let mut row = SETTLE + 1;
    c.bench_function(name, |b| {
        b.iter(|| {
            if row == log.measurements.len() {
                filter = start.clone();
                row = SETTLE + 1;
            }
            filter.predict(model, black_box(&log.inputs[row - 1]), paper::SAMPLE_PERIOD).expect("predict");
            let report = filter.update(model, black_box(&log.measurements[row])).expect("update");
            row += 1;
            report
        })
    });
}

/// A whole run of the batch runner over the paper log, from a fresh estimator built by the
/// registry, as `fastarm.estimate` makes it.
fn bench_run(c: &mut Bench, filter: FilterKind) {
    let log = paper_log();
    let measurements: Vec<f64> = log.measurements.iter().flat_map(|z| z.iter().copied()).collect();
    let inputs: Vec<f64> = log.inputs.iter().flat_map(|u| u.iter().copied()).collect();
    let flat = FlatLog { times: &log.times, measurements: &measurements, inputs: &inputs };
    let model = EstimationModel::FiveBarPaper(FiveBarPaper::default());
    let prototype =
        model.build(&EstimatorSpec { filter, ..EstimatorSpec::default() }).expect("paper settings are valid");
    c.bench_function(&format!("whole_run_714/{}_paper", filter.name()), |b| {
        b.iter_batched(|| prototype.clone_box(), |mut e| run(&mut *e, &flat).expect("run"), BatchSize::SmallInput)
    });
}

fn scaling() -> UnscentedScaling {
    UnscentedScaling::PAPER
}

fn ekf_step(c: &mut Bench) {
    let filter = PaperExtendedKalmanFilter::new(paper_settings()).expect("paper settings are valid");
    bench_step(c, "ekf_step/paper", filter.clone(), &FiveBarPaper::default());
    bench_step(c, "ekf_step/paper_automatic_jacobian", filter, &AutomaticJacobian(FiveBarPaper::default()));
}

fn ukf_additive_step(c: &mut Bench) {
    let filter =
        PaperAdditiveUnscentedKalmanFilter::new(paper_settings(), scaling()).expect("paper settings are valid");
    bench_step(c, "ukf_additive_step/paper", filter, &FiveBarPaper::default());
}

fn ukf_step(c: &mut Bench) {
    let filter = PaperUnscentedKalmanFilter::new(paper_settings(), scaling()).expect("paper settings are valid");
    bench_step(c, "ukf_step/paper_l28", filter, &FiveBarPaper::default());
}

fn rk4_step(c: &mut Bench) {
    let u = SVector::from(paper::INPUT);
    let x12 = SVector::from(paper::INITIAL_STATE);
    let x8: SVector<f64, 8> = x12.fixed_rows::<8>(0).into_owned();
    let paper_model = FiveBarPaper::default();
    let consistent_model = FiveBarConsistent::default();
    c.bench_function("rk4_step/paper", |b| {
        b.iter(|| discrete_step::<_, f64, 12, 2, 4>(&paper_model, black_box(&x12), &u, paper::SAMPLE_PERIOD))
    });
    c.bench_function("rk4_step/consistent", |b| {
        b.iter(|| discrete_step::<_, f64, 8, 2, 4>(&consistent_model, black_box(&x8), &u, paper::SAMPLE_PERIOD))
    });
}

fn ekf_jacobian(c: &mut Bench) {
    let u = SVector::from(paper::INPUT);
    let x12 = SVector::from(paper::INITIAL_STATE);
    let model = FiveBarPaper::default();
    c.bench_function("ekf_jacobian/paper", |b| {
        b.iter(|| model.transition_jacobian(black_box(&x12), &u, paper::SAMPLE_PERIOD))
    });
    let automatic = AutomaticJacobian(model);
    c.bench_function("ekf_jacobian/paper_automatic", |b| {
        b.iter(|| automatic.transition_jacobian(black_box(&x12), &u, paper::SAMPLE_PERIOD))
    });
}

/// The EKF's `A P Aᵀ` on the paper model: over its 8 driving states
/// ([`propagate_covariance`]) against the dense product it replaced, at a settled estimate.
fn covariance_propagation(c: &mut Bench) {
    let model = FiveBarPaper::default();
    let log = paper_log();
    let filter =
        settled(PaperExtendedKalmanFilter::new(paper_settings()).expect("paper settings are valid"), &model, &log);
    let (_, a) = model.transition_jacobian(filter.state(), &log.inputs[SETTLE], paper::SAMPLE_PERIOD);
    let p = *filter.covariance();
    c.bench_function("covariance_propagation/paper_driving_states", |b| {
        b.iter(|| propagate_covariance(black_box(&a), black_box(&p), FiveBarPaper::DRIVING_STATES))
    });
    c.bench_function("covariance_propagation/paper_dense", |b| {
        b.iter(|| symmetrise(&(black_box(&a) * black_box(&p) * a.transpose())))
    });
}

fn whole_run(c: &mut Bench) {
    for filter in FilterKind::ALL {
        bench_run(c, filter);
    }
}

/// One 0.5 ms PAR2 control period: quantization, high-gain observer, controller, saturation and
/// the plant's five RK4 substeps of 0.1 ms (what a simulation needs per sample; on the real
/// robot the plant step is the robot itself).
fn par2_control_step(c: &mut Bench) {
    use fastarm_core::control::registry::ControllerKind;
    use fastarm_core::models::par2::{Par2Parameters, Par2Plant, Par2Simplified};
    use fastarm_core::sim::par2_closed_loop::{ClosedLoopSettings, Par2ClosedLoop};
    use fastarm_core::trajectory::cycle::{CycleSettings, PickAndPlaceCycle};

    let plant = Par2Plant::default();
    let nominal = Par2Simplified::new(&Par2Parameters::default()).expect("default parameters are valid");
    let cycle = PickAndPlaceCycle::new(CycleSettings::default(), plant.geometry()).expect("Table I is valid");
    for (name, controller) in [
        ("pd", ControllerKind::ProportionalDerivative.settings(None, None)),
        ("dm", ControllerKind::DualMode.settings(None, None)),
    ] {
        let settings = ClosedLoopSettings::default();
        let mut closed_loop =
            Par2ClosedLoop::new(&plant, &nominal, &cycle, &controller, &settings).expect("default loop is valid");
        // Three cycles and the pre-roll are 2800 samples; restart before running off the end.
        let mut steps = 0;
        c.bench_function(&format!("par2_control_step/{name}_hgo_plant"), |b| {
            b.iter(|| {
                if steps == 2800 {
                    closed_loop = Par2ClosedLoop::new(&plant, &nominal, &cycle, &controller, &settings).expect("valid");
                    steps = 0;
                }
                steps += 1;
                black_box(closed_loop.step().expect("the default loop runs"))
            })
        });
    }
}

criterion_group! {
    name = fivebar;
    config = configuration();
    targets = ekf_step, ukf_step, ukf_additive_step, rk4_step, ekf_jacobian, covariance_propagation, whole_run
}
/// One 1 ms five-bar control period of the station alone: the EKF (or the disturbance EKF) on
/// the loop's six readings, then feedback linearisation, saturation and hold; the readings and
/// references are recorded from a run of the loop beforehand.
fn fivebar_control_step(c: &mut Bench) {
    use fastarm_core::models::fivebar::FiveBar;
    use fastarm_core::sim::fivebar_closed_loop::{
        FiveBarControllerKind, FiveBarLoopSettings, FiveBarStateSourceKind, FiveBarTrajectory, fivebar_controller,
        fivebar_loop,
    };

    let robot = FiveBar::default();
    let settings = FiveBarLoopSettings::default();
    let trajectory = FiveBarTrajectory::default_sine().expect("the default sine is valid");
    for (name, controller) in [
        ("fl_ekf", FiveBarControllerKind::FeedbackLinearization),
        ("fl_disturbance_ekf", FiveBarControllerKind::FeedbackLinearizationDisturbance),
    ] {
        let source = FiveBarStateSourceKind::ExtendedKalman;
        let mut closed_loop = fivebar_loop(&robot, &robot, controller, source, trajectory.clone(), &settings, 0.0)
            .expect("the default loop is valid");
        let samples: Vec<_> = (0..3000).map(|_| closed_loop.step::<6>().expect("the default loop runs")).collect();
        let start = *samples[0].reference.position();
        let fresh = || fivebar_controller(controller, source, &robot, &settings, &start).expect("valid");
        let mut station = fresh();
        let mut k = 0;
        c.bench_function(&format!("fivebar_control_step/{name}"), |b| {
            b.iter(|| {
                if k == samples.len() {
                    station = fresh();
                    k = 0;
                }
                let sample = &samples[k];
                k += 1;
                black_box(
                    station
                        .step::<8, 6>(sample.time, &sample.measurement, None, &sample.reference)
                        .expect("the recorded run replays"),
                )
            })
        });
    }
}

criterion_group! {
    name = fivebar_control;
    config = configuration();
    targets = fivebar_control_step
}
criterion_group! {
    name = par2;
    config = configuration();
    targets = par2_control_step
}
/// One filter step of an arm from its URDF through the registry (`EstimatorSpec` defaults,
/// the engine's `step`): the shipped three-joint elastic arm (`examples/robots/arm3`), the
/// double pendulum and the Panda of the Pinocchio fixtures with one elasticity for every joint
/// (K = 3000 N m/rad, D = 2 N m s/rad, B = 0.1 kg m²), on 2 s of their simulated logs at 1 kHz
/// (replayed from the start, estimator reset, when they run out).
fn arm_step(c: &mut Bench) {
    use fastarm_core::estimate::Initialisation;
    use fastarm_core::models::arm::{AnyArm, ElasticityTable};
    use fastarm_core::rigid_body::urdf::{Options, parse};
    use fastarm_core::sim::arm_simulation::ArmSimulation;

    let root = format!("{}/../..", env!("CARGO_MANIFEST_DIR"));
    let read = |path: &str| std::fs::read_to_string(format!("{root}/{path}")).expect("a committed file");
    // Springs to the scale of each arm: the double pendulum's 0.27 kg links on 5 N m/rad ring
    // near 20 Hz (one RK4 step per millisecond), the Panda's on 3000 N m/rad near 150 Hz (three).
    let pendulum = "stiffness = 5.0\ndamping = 0.005\nrotor_inertia = 0.001\n";
    let panda = "stiffness = 3000.0\ndamping = 2.0\nrotor_inertia = 0.1\n";
    let arms = [
        ("arm3", "examples/robots/arm3.urdf", None, None),
        ("pendulum", "tests/fixtures/rigid_body/urdf/double_pendulum.urdf", Some("link2"), Some(pendulum)),
        ("panda", "tests/fixtures/rigid_body/urdf/panda.urdf", Some("panda_hand_tcp"), Some(panda)),
    ];
    for (name, urdf, tip, table) in arms {
        let options = Options { tip_link: tip.map(str::to_owned), locked: Vec::new() };
        let robot = parse(&read(urdf), urdf, &options).expect("a committed URDF");
        let text = match table {
            Some(table) => robot.joints.iter().map(|joint| format!("[{}]\n{table}", joint.name)).collect::<String>(),
            None => read("examples/robots/arm3_elasticity.toml"),
        };
        let joints = ElasticityTable::parse(&text, "bench").and_then(|t| t.joints(&robot)).expect("a valid table");
        let arm = AnyArm::new(&robot, Some(&joints), nalgebra::Vector3::new(0.0, 0.0, -9.81)).expect("a valid arm");
        let log = ArmSimulation { duration: 2.0, ..ArmSimulation::default() }.run(&arm).expect("it simulates");
        let quantities = arm.quantities();
        let width = log.columns.len();
        let column = |name: &str| log.columns.iter().position(|c| c == name);
        let rows: Vec<(f64, Vec<f64>, Vec<f64>)> = log
            .values
            .chunks_exact(width)
            .map(|row| {
                let z = quantities.measurements.iter().map(|m| column(m).map_or(f64::NAN, |j| row[j])).collect();
                let u = quantities.inputs.iter().map(|i| row[column(i).expect("an input column")]).collect();
                (row[0], z, u)
            })
            .collect();
        let model = EstimationModel::Arm(arm);
        for filter in [FilterKind::ExtendedKalman, FilterKind::AdditiveUnscented] {
            let spec = EstimatorSpec { filter, initialisation: Initialisation::FirstMeasurement, ..Default::default() };
            let mut estimator = model.build(&spec).expect("the defaults are valid");
            let mut k = 0;
            c.bench_function(&format!("arm_step/{}_{name}_elastic", filter.name()), |b| {
                b.iter(|| {
                    if k == rows.len() {
                        estimator.reset();
                        k = 0;
                    }
                    let (t, z, u) = &rows[k];
                    k += 1;
                    black_box(estimator.step(*t, z, u).expect("the simulated log runs"))
                })
            });
        }
    }
}

/// The elastic Panda's transition Jacobian (28 states, 3 RK4 sub-steps over 1 ms): the model's
/// own, with the rigid-body derivatives analytic, against dual numbers over every state.
fn arm_jacobian(c: &mut Bench) {
    use fastarm_core::models::arm::{ElasticArm7, ElasticityTable};
    use fastarm_core::rigid_body::urdf::{Options, parse};

    let path = format!("{}/../../tests/fixtures/rigid_body/urdf/panda.urdf", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).expect("a committed file");
    let options = Options { tip_link: Some("panda_hand_tcp".to_owned()), locked: Vec::new() };
    let robot = parse(&text, &path, &options).expect("a committed URDF");
    let table: String = robot
        .joints
        .iter()
        .map(|joint| format!("[{}]\nstiffness = 3000.0\ndamping = 2.0\nrotor_inertia = 0.1\n", joint.name))
        .collect();
    let table = ElasticityTable::parse(&table, "bench").expect("a valid table");
    let arm = ElasticArm7::from_robot(&robot, &table, nalgebra::Vector3::new(0.0, 0.0, -9.81)).expect("a valid arm");
    let x = SVector::<f64, 28>::from_fn(|i, _| 0.05 * (i as f64 + 1.0).sin());
    let u = SVector::<f64, 7>::from_fn(|i, _| (i as f64).cos());
    c.bench_function("arm_jacobian/panda_elastic", |b| {
        b.iter(|| black_box(arm.transition_jacobian(black_box(&x), &u, 1e-3)))
    });
    c.bench_function("arm_jacobian/panda_elastic_automatic", |b| {
        b.iter(|| black_box(discrete_jacobian::<_, 28, 28, 7, 35>(&arm, black_box(&x), &u, 1e-3)))
    });
}

criterion_group! {
    name = arm;
    config = configuration();
    targets = arm_step, arm_jacobian
}
criterion_main!(fivebar, par2, fivebar_control, arm);
