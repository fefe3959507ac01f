//! A serial arm from its URDF (`fastarm.robot`): the rigid-body functions of its chain on rows
//! of numpy arrays, and its elasticity table when one is given.

use fastarm_core::Error;
use fastarm_core::error::DataError;
use fastarm_core::models::arm::{AnyArm, AnyChain, ElasticJoint, ElasticityTable};
use fastarm_core::rigid_body::DEFAULT_GRAVITY;
use fastarm_core::rigid_body::urdf::{Options, Robot, parse};
use fastarm_core::sim::arm_simulation::{ArmReference, ArmSensors, ArmSimulation};
use nalgebra::Vector3;
use numpy::{PyArray1, PyArray2, PyArray3, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::errors::IntoPyResult;

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyRobot>()
}

/// A serial chain read from a URDF, with its joint names, its gravity (default
/// `[0, 0, −9.81]` m/s²) and, if given, the elasticity of each joint. The dynamics take and return rows: arrays of shape `(n, dof)`.
#[pyclass(frozen, name = "Robot", module = "fastarm._core")]
pub(crate) struct PyRobot {
    chain: AnyChain,
    robot: Robot,
    elasticity: Option<Vec<ElasticJoint>>,
}

/// The rows of a 2-D array, each of `dof` entries, row-major.
fn rows(py: Python<'_>, name: &str, array: &PyReadonlyArray2<'_, f64>, dof: usize) -> PyResult<Vec<f64>> {
    let view = array.as_array();
    if view.ncols() != dof {
        let message = format!("{name} must have shape (n, {dof}), found {:?}", array.shape());
        return Err(Error::from(DataError::Input(message))).py(py);
    }
    Ok(view.iter().copied().collect())
}

/// Checks that every argument has the same number of rows.
fn same_rows(py: Python<'_>, arrays: &[(&str, &PyReadonlyArray2<'_, f64>)]) -> PyResult<usize> {
    let count = arrays.first().map_or(0, |(_, array)| array.shape()[0]);
    for (name, array) in arrays {
        if array.shape()[0] != count {
            let message = format!("{name} has {} rows, {} has {count}", array.shape()[0], arrays[0].0);
            return Err(Error::from(DataError::Input(message))).py(py);
        }
    }
    Ok(count)
}

impl PyRobot {
    /// The arm model of this robot: elastic with its elasticity table, else rigid.
    pub(crate) fn arm(&self) -> Result<AnyArm, Error> {
        AnyArm::new(&self.robot, self.elasticity.as_deref(), self.chain.gravity())
    }

    /// Applies `call(row inputs, row output)` to each row of the arguments; returns `(n, width)`.
    fn per_row<'py>(
        &self,
        py: Python<'py>,
        arguments: &[(&str, &PyReadonlyArray2<'_, f64>)],
        width: usize,
        call: impl Fn(&AnyChain, &[&[f64]], &mut [f64]) -> Result<(), Error>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let dof = self.chain.joint_count();
        let count = same_rows(py, arguments)?;
        let values: Vec<Vec<f64>> =
            arguments.iter().map(|(name, array)| rows(py, name, array, dof)).collect::<PyResult<_>>()?;
        let mut out = vec![0.0; count * width];
        for (r, row_out) in out.chunks_exact_mut(width).enumerate() {
            let inputs: Vec<&[f64]> = values.iter().map(|v| &v[r * dof..(r + 1) * dof]).collect();
            call(&self.chain, &inputs, row_out).map_err(|e| e.in_context(&format!("row {r}"))).py(py)?;
        }
        PyArray1::from_vec(py, out).reshape([count, width])
    }
}

#[pymethods]
impl PyRobot {
    #[new]
    #[pyo3(signature = (urdf, file, *, tip=None, locked=None, gravity=None, elasticity=None, elasticity_file="elasticity"))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        urdf: &str,
        file: &str,
        tip: Option<String>,
        locked: Option<Vec<(String, f64)>>,
        gravity: Option<(f64, f64, f64)>,
        elasticity: Option<&str>,
        elasticity_file: &str,
    ) -> PyResult<Self> {
        let options = Options { tip_link: tip, locked: locked.unwrap_or_default() };
        let robot = parse(urdf, file, &options).py(py)?;
        let gravity = gravity.map_or(Vector3::from(DEFAULT_GRAVITY), |(x, y, z)| Vector3::new(x, y, z));
        let chain = AnyChain::new(&robot, gravity).py(py)?;
        let elasticity = match elasticity {
            Some(text) => Some(ElasticityTable::parse(text, elasticity_file).and_then(|t| t.joints(&robot)).py(py)?),
            None => None,
        };
        Ok(Self { chain, robot, elasticity })
    }

    /// The robot's name (the URDF `<robot name>`).
    #[getter]
    fn name(&self) -> &str {
        &self.robot.name
    }

    /// The chain's movable joints, base first.
    #[getter]
    fn joint_names(&self) -> Vec<String> {
        self.chain.joint_names()
    }

    /// The number of movable joints.
    #[getter]
    fn dof(&self) -> usize {
        self.chain.joint_count()
    }

    /// The root link (the base frame) and the tip link.
    #[getter]
    fn links(&self) -> (String, String) {
        (self.robot.root_link.clone(), self.robot.tip_link.clone())
    }

    /// The movable joints off the chain and the positions they are locked at.
    #[getter]
    fn locked(&self) -> Vec<(String, f64)> {
        self.robot.locked.clone()
    }

    /// Gravity in the base frame (m/s²).
    #[getter]
    fn gravity(&self) -> (f64, f64, f64) {
        let g = self.chain.gravity();
        (g[0], g[1], g[2])
    }

    /// Whether an elasticity table was given.
    #[getter]
    fn elastic(&self) -> bool {
        self.elasticity.is_some()
    }

    /// Per joint name, the resolved elasticity (`stiffness`, `damping`, `rotor_inertia`,
    /// `viscous_friction`, `coulomb_friction`, `coulomb_velocity`), or `None`.
    fn elasticity<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Some(joints) = &self.elasticity else { return Ok(None) };
        let table = PyDict::new(py);
        for (joint, name) in joints.iter().zip(self.chain.joint_names()) {
            let entry = PyDict::new(py);
            entry.set_item("stiffness", joint.stiffness)?;
            entry.set_item("damping", joint.damping)?;
            entry.set_item("rotor_inertia", joint.drive.rotor_inertia)?;
            entry.set_item("viscous_friction", joint.drive.viscous_friction)?;
            entry.set_item("coulomb_friction", joint.drive.coulomb_friction)?;
            entry.set_item("coulomb_velocity", joint.drive.coulomb_velocity)?;
            table.set_item(name, entry)?;
        }
        Ok(Some(table))
    }

    /// `"elastic"` with an elasticity table, else `"rigid"`: the arm model's kind.
    #[getter]
    fn kind(&self) -> &'static str {
        if self.elastic() { "elastic" } else { "rigid" }
    }

    /// The RK4 sub-steps the filters' discrete map takes over a step of `dt` seconds.
    fn substeps(&self, py: Python<'_>, dt: f64) -> PyResult<usize> {
        if !(dt.is_finite() && dt > 0.0) {
            let message = format!("dt = {dt}: must be a positive number of seconds");
            return Err(Error::from(DataError::Input(message))).py(py);
        }
        Ok(self.arm().py(py)?.substeps(dt))
    }

    /// The default R with each measured channel's reading variance read from the log
    /// `measurements` (rows of the model's measurements, NaN = missing;
    /// `fastarm_core::scenarios::arm::reading_variance`): `(NZ, NZ)`.
    fn measurement_noise<'py>(
        &self,
        py: Python<'py>,
        measurements: PyReadonlyArray2<'_, f64>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let rows = measurements.as_array();
        let flat: Vec<f64> = rows.iter().copied().collect();
        let noise = self.arm().and_then(|arm| arm.measurement_noise(&flat)).py(py)?;
        let width = rows.ncols();
        PyArray1::from_vec(py, noise).reshape([width, width])
    }

    /// The names, by joint, of the arm model's `states`, `inputs`, `measurements` and
    /// `outputs`.
    fn quantities<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let quantities = self.arm().py(py)?.quantities();
        let result = PyDict::new(py);
        result.set_item("states", quantities.states)?;
        result.set_item("inputs", quantities.inputs)?;
        result.set_item("measurements", quantities.measurements)?;
        result.set_item("outputs", quantities.outputs)?;
        Ok(result)
    }

    /// A simulated log of the arm tracking a reference under its built-in controller
    /// (`fastarm.sim.arm_simulation`): `(columns, table)`, table `(rows, len(columns))`. The
    /// reference is the default sine, or `reference = (times, positions)` with positions
    /// `(len(times), dof)`.
    #[pyo3(signature = (
        *, duration, period, bandwidth, seed, link_counts, motor_counts, velocity_std=None, torque_std=None,
        reference=None
    ))]
    #[allow(clippy::too_many_arguments)]
    fn simulate<'py>(
        &self,
        py: Python<'py>,
        duration: f64,
        period: f64,
        bandwidth: f64,
        seed: u64,
        link_counts: Option<f64>,
        motor_counts: Option<f64>,
        velocity_std: Option<f64>,
        torque_std: Option<f64>,
        reference: Option<(PyReadonlyArray1<'py, f64>, PyReadonlyArray2<'py, f64>)>,
    ) -> PyResult<(Vec<String>, Bound<'py, PyArray2<f64>>)> {
        let reference = match reference {
            None => ArmReference::Sine,
            Some((times, positions)) => {
                let positions = rows(py, "reference positions", &positions, self.dof())?;
                ArmReference::Samples { times: times.as_array().to_vec(), positions }
            }
        };
        let sensors = ArmSensors { link_counts, motor_counts, velocity_std, torque_std, seed };
        let settings = ArmSimulation { reference, duration, period, bandwidth, sensors };
        let arm = self.arm().py(py)?;
        let log = py.detach(|| settings.run(&arm)).py(py)?;
        let width = log.columns.len();
        let count = log.values.len() / width;
        Ok((log.columns, PyArray1::from_vec(py, log.values).reshape([count, width])?))
    }

    /// `τ = M(q) q̈ + C(q, q̇) q̇ + g(q)` per row, shape `(n, dof)`.
    fn inverse_dynamics<'py>(
        &self,
        py: Python<'py>,
        q: PyReadonlyArray2<'py, f64>,
        dq: PyReadonlyArray2<'py, f64>,
        ddq: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        self.per_row(py, &[("q", &q), ("dq", &dq), ("ddq", &ddq)], self.dof(), |chain, x, out| {
            chain.inverse_dynamics(x[0], x[1], x[2], out)
        })
    }

    /// `q̈ = M(q)⁻¹ (τ − C(q, q̇) q̇ − g(q))` per row, shape `(n, dof)`.
    fn forward_dynamics<'py>(
        &self,
        py: Python<'py>,
        q: PyReadonlyArray2<'py, f64>,
        dq: PyReadonlyArray2<'py, f64>,
        tau: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        self.per_row(py, &[("q", &q), ("dq", &dq), ("tau", &tau)], self.dof(), |chain, x, out| {
            chain.forward_dynamics(x[0], x[1], x[2], out)
        })
    }

    /// `g(q)` per row, shape `(n, dof)`.
    fn gravity_torque<'py>(
        &self,
        py: Python<'py>,
        q: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        self.per_row(py, &[("q", &q)], self.dof(), |chain, x, out| chain.gravity_torque(x[0], out))
    }

    /// `M(q)` per row, shape `(n, dof, dof)`.
    fn mass_matrix<'py>(&self, py: Python<'py>, q: PyReadonlyArray2<'py, f64>) -> PyResult<Bound<'py, PyArray3<f64>>> {
        let dof = self.dof();
        let flat = self.per_row(py, &[("q", &q)], dof * dof, |chain, x, out| chain.mass_matrix(x[0], out))?;
        let count = flat.shape()[0];
        flat.reshape([count, dof, dof])
    }

    fn __repr__(&self) -> String {
        format!(
            "Robot('{}', {} joints from '{}' to '{}'{})",
            self.robot.name,
            self.dof(),
            self.robot.root_link,
            self.robot.tip_link,
            if self.elastic() { ", elastic" } else { "" }
        )
    }
}
