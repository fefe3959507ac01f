//! An arm model whose joint count is known only when its URDF is loaded: one variant per kind
//! (rigid with its torque-disturbance states, or elastic) and joint count, each a fixed-size
//! model, so that the registry dispatches once per call and every filter step stays on the
//! stack `[docs/rigid_body.md, sizes]`.

use nalgebra::Vector3;

use super::{
    ElasticArm1, ElasticArm2, ElasticArm3, ElasticArm4, ElasticArm5, ElasticArm6, ElasticArm7, ElasticJoint,
    MAX_JOINTS, RigidArm1, RigidArm2, RigidArm3, RigidArm4, RigidArm5, RigidArm6, RigidArm7,
};
use crate::error::{Error, ParameterError};
use crate::rigid_body::urdf::Robot;

/// The two kinds of arm model, by the names the command line and Python use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ArmKind {
    /// `rigid`: [`super::RigidArm`] with a torque-disturbance state per joint (3N states).
    Rigid,
    /// `elastic`: [`super::ElasticArm`] (4N states).
    Elastic,
}

impl ArmKind {
    /// Both kinds.
    pub const ALL: [ArmKind; 2] = [ArmKind::Rigid, ArmKind::Elastic];

    /// The kind's name.
    pub fn name(self) -> &'static str {
        match self {
            ArmKind::Rigid => "rigid",
            ArmKind::Elastic => "elastic",
        }
    }

    /// One line on what it is.
    pub fn description(self) -> &'static str {
        match self {
            ArmKind::Rigid => {
                "rigid arm from its URDF: states q, dq and a torque disturbance d per joint (a random walk that \
                 absorbs model error); measurements q, dq"
            }
            ArmKind::Elastic => {
                "arm with elastic joints (Spong's reduced model): states q, q_m (motor), dq, dq_m; measurements q, \
                 q_m, dq, dq_m, tau_sensor"
            }
        }
    }

    /// States per joint.
    pub fn states_per_joint(self) -> usize {
        match self {
            ArmKind::Rigid => 3,
            ArmKind::Elastic => 4,
        }
    }

    /// Measurements per joint.
    pub fn measurements_per_joint(self) -> usize {
        match self {
            ArmKind::Rigid => 2,
            ArmKind::Elastic => 5,
        }
    }
}

/// An arm model of 1 to [`MAX_JOINTS`] joints.
#[derive(Debug, Clone, PartialEq)]
#[allow(missing_docs)]
pub enum AnyArm {
    Rigid1(Box<RigidArm1>),
    Rigid2(Box<RigidArm2>),
    Rigid3(Box<RigidArm3>),
    Rigid4(Box<RigidArm4>),
    Rigid5(Box<RigidArm5>),
    Rigid6(Box<RigidArm6>),
    Rigid7(Box<RigidArm7>),
    Elastic1(Box<ElasticArm1>),
    Elastic2(Box<ElasticArm2>),
    Elastic3(Box<ElasticArm3>),
    Elastic4(Box<ElasticArm4>),
    Elastic5(Box<ElasticArm5>),
    Elastic6(Box<ElasticArm6>),
    Elastic7(Box<ElasticArm7>),
}

/// Runs `$body` with `$model` bound to the variant's model and, as consts, its joint count
/// `N`, states `NX`, measurements `NZ`, outputs `NY`, the additive UKF's sigma points
/// `S = 2NX + 1`, the augmented UKF's dimension `L = 2NX + NZ` and sigma points `SA = 2L + 1`.
macro_rules! arm_dispatch {
    ($arm:expr, $model:ident, [$n:ident, $nx:ident, $nz:ident, $ny:ident, $s:ident, $l:ident, $sa:ident] => $body:expr) => {{
        use $crate::models::arm::AnyArm;
        match $arm {
            AnyArm::Rigid1($model) => $crate::models::arm::arm_case!(1, 3, 2, 5, [$n, $nx, $nz, $ny, $s, $l, $sa] => $body),
            AnyArm::Rigid2($model) => $crate::models::arm::arm_case!(2, 6, 4, 10, [$n, $nx, $nz, $ny, $s, $l, $sa] => $body),
            AnyArm::Rigid3($model) => $crate::models::arm::arm_case!(3, 9, 6, 15, [$n, $nx, $nz, $ny, $s, $l, $sa] => $body),
            AnyArm::Rigid4($model) => $crate::models::arm::arm_case!(4, 12, 8, 20, [$n, $nx, $nz, $ny, $s, $l, $sa] => $body),
            AnyArm::Rigid5($model) => $crate::models::arm::arm_case!(5, 15, 10, 25, [$n, $nx, $nz, $ny, $s, $l, $sa] => $body),
            AnyArm::Rigid6($model) => $crate::models::arm::arm_case!(6, 18, 12, 30, [$n, $nx, $nz, $ny, $s, $l, $sa] => $body),
            AnyArm::Rigid7($model) => $crate::models::arm::arm_case!(7, 21, 14, 35, [$n, $nx, $nz, $ny, $s, $l, $sa] => $body),
            AnyArm::Elastic1($model) => $crate::models::arm::arm_case!(1, 4, 5, 7, [$n, $nx, $nz, $ny, $s, $l, $sa] => $body),
            AnyArm::Elastic2($model) => $crate::models::arm::arm_case!(2, 8, 10, 14, [$n, $nx, $nz, $ny, $s, $l, $sa] => $body),
            AnyArm::Elastic3($model) => $crate::models::arm::arm_case!(3, 12, 15, 21, [$n, $nx, $nz, $ny, $s, $l, $sa] => $body),
            AnyArm::Elastic4($model) => $crate::models::arm::arm_case!(4, 16, 20, 28, [$n, $nx, $nz, $ny, $s, $l, $sa] => $body),
            AnyArm::Elastic5($model) => $crate::models::arm::arm_case!(5, 20, 25, 35, [$n, $nx, $nz, $ny, $s, $l, $sa] => $body),
            AnyArm::Elastic6($model) => $crate::models::arm::arm_case!(6, 24, 30, 42, [$n, $nx, $nz, $ny, $s, $l, $sa] => $body),
            AnyArm::Elastic7($model) => $crate::models::arm::arm_case!(7, 28, 35, 49, [$n, $nx, $nz, $ny, $s, $l, $sa] => $body),
        }
    }};
}

/// One arm of [`arm_dispatch`]: the consts of one size, then `$body`.
macro_rules! arm_case {
    ($count:literal, $states:literal, $measurements:literal, $outputs:literal,
     [$n:ident, $nx:ident, $nz:ident, $ny:ident, $s:ident, $l:ident, $sa:ident] => $body:expr) => {{
        #[allow(dead_code)]
        const $n: usize = $count;
        #[allow(dead_code)]
        const $nx: usize = $states;
        #[allow(dead_code)]
        const $nz: usize = $measurements;
        #[allow(dead_code)]
        const $ny: usize = $outputs;
        #[allow(dead_code)]
        const $s: usize = 2 * $states + 1;
        #[allow(dead_code)]
        const $l: usize = 2 * $states + $measurements;
        #[allow(dead_code)]
        const $sa: usize = 2 * (2 * $states + $measurements) + 1;
        $body
    }};
}
pub(crate) use arm_case;
pub(crate) use arm_dispatch;

impl AnyArm {
    /// The arm of a parsed URDF under `gravity` (m/s², base frame): elastic with one joint
    /// per chain joint when `elasticity` is given ([`super::ElasticityTable::joints`]),
    /// otherwise rigid with its drives from the URDF's `<transmission>`s.
    ///
    /// # Errors
    /// A joint count outside 1 to [`MAX_JOINTS`], an elasticity list of another length, and
    /// the models' parameter errors, each naming the joint.
    pub fn new(robot: &Robot, elasticity: Option<&[ElasticJoint]>, gravity: Vector3<f64>) -> Result<Self, Error> {
        let count = robot.joint_count();
        if let Some(joints) = elasticity.filter(|joints| joints.len() != count) {
            return Err(ParameterError::Parameter(format!(
                "the elasticity table gives {} joints, the chain of '{}' has {count}",
                joints.len(),
                robot.name
            ))
            .into());
        }
        macro_rules! build {
            ($rigid:ident, $elastic:ident, $n:literal) => {
                match elasticity {
                    None => Self::$rigid(Box::new(super::RigidArm::from_robot(robot, gravity)?)),
                    Some(joints) => {
                        let joints: [ElasticJoint; $n] = std::array::from_fn(|i| joints[i]);
                        let chain = robot.chain::<$n>()?.with_gravity(gravity)?;
                        Self::$elastic(Box::new(super::ElasticArm::new(chain, joints)?))
                    }
                }
            };
        }
        Ok(match count {
            1 => build!(Rigid1, Elastic1, 1),
            2 => build!(Rigid2, Elastic2, 2),
            3 => build!(Rigid3, Elastic3, 3),
            4 => build!(Rigid4, Elastic4, 4),
            5 => build!(Rigid5, Elastic5, 5),
            6 => build!(Rigid6, Elastic6, 6),
            7 => build!(Rigid7, Elastic7, 7),
            count => {
                return Err(ParameterError::Parameter(format!(
                    "robot '{}' has {count} movable joints between '{}' and '{}': arm models take 1 to {MAX_JOINTS}",
                    robot.name, robot.root_link, robot.tip_link
                ))
                .into());
            }
        })
    }

    /// Rigid or elastic.
    pub fn kind(&self) -> ArmKind {
        match self {
            Self::Rigid1(_)
            | Self::Rigid2(_)
            | Self::Rigid3(_)
            | Self::Rigid4(_)
            | Self::Rigid5(_)
            | Self::Rigid6(_)
            | Self::Rigid7(_) => ArmKind::Rigid,
            _ => ArmKind::Elastic,
        }
    }

    /// The number of joints.
    pub fn joint_count(&self) -> usize {
        arm_dispatch!(self, _model, [N, NX, NZ, NY, S, L, SA] => N)
    }

    /// The RK4 sub-steps every filter's discrete map takes over a step of `dt` seconds
    /// ([`crate::Model::substeps`]: 1 for a rigid arm, enough for the springs of an elastic one).
    pub fn substeps(&self, dt: f64) -> usize {
        arm_dispatch!(self, model, [N, NX, NZ, NY, S, L, SA] => crate::Model::substeps(&**model, dt))
    }

    /// The URDF joint names, base first.
    pub fn joint_names(&self) -> &[String] {
        arm_dispatch!(self, model, [N, NX, NZ, NY, S, L, SA] => model.joint_names())
    }
}

/// The names of a model's vectors with the joint names in them ([`super::named_columns`]):
/// the columns a log or an estimate has.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ArmQuantities {
    /// The states, e.g. `q_shoulder`.
    pub states: Vec<String>,
    /// The inputs, `tau_<joint>`.
    pub inputs: Vec<String>,
    /// The measurements, e.g. `q_m_shoulder`.
    pub measurements: Vec<String>,
    /// The outputs, e.g. `ddq_shoulder`.
    pub outputs: Vec<String>,
}

fn quantities_of<M, const NX: usize, const NU: usize, const NZ: usize, const NY: usize>(
    _: &M,
    names: &[String],
) -> ArmQuantities
where
    M: crate::model::Model<NX, NU, NZ> + crate::model::Outputs<NX, NU, NY>,
{
    ArmQuantities {
        states: super::named_columns(&M::STATES, names),
        inputs: super::named_columns(&M::INPUTS, names),
        measurements: super::named_columns(&M::MEASUREMENTS, names),
        outputs: super::named_columns(&<M as crate::model::Outputs<NX, NU, NY>>::OUTPUTS, names),
    }
}

impl AnyArm {
    /// The names of the model's states, inputs, measurements and outputs, by joint name.
    pub fn quantities(&self) -> ArmQuantities {
        arm_dispatch!(self, model, [N, NX, NZ, NY, S, L, SA] => {
            quantities_of::<_, NX, N, NZ, NY>(&**model, model.joint_names())
        })
    }
}
