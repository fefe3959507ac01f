//! The elasticity table of an elastic arm: a TOML file with one table per URDF joint name,
//! `[docs/rigid_body.md, the elasticity table]`:
//!
//! ```toml
//! [joint1]
//! stiffness = 3000.0        # K, N m/rad (required, > 0)
//! damping = 2.0             # D, N m s/rad, across the spring (default 0)
//! rotor_inertia = 0.3       # B, kg m², reflected to the link side; or instead:
//! # gear_ratio = 100.0      #   r, and
//! # motor_inertia = 3e-5    #   J_m, kg m², the motor's own: B = r² J_m
//! viscous_friction = 0.5    # b, N m s/rad, on the rotor, link side (default 0)
//! coulomb_friction = 1.0    # f_c, N m, on the rotor, link side (default 0)
//! coulomb_velocity = 0.01   # v_c, rad/s, of the smoothing tanh(θ̇ / v_c) (default 0.01)
//! ```
//!
//! Without `rotor_inertia` or `gear_ratio` and `motor_inertia`, the joint's URDF
//! `<transmission>` gives `B = r² J_m` if it states a rotor inertia. Every value is finite and
//! `≥ 0`, the stiffness, inertias, gear ratio and smoothing velocity `> 0`. An unknown key, a
//! table for a joint the chain does not have, and a chain joint without a table are errors that
//! name them.

use super::{DEFAULT_COULOMB_VELOCITY, Drive};
use crate::error::{Error, ParameterError};
use crate::rigid_body::urdf::Robot;

/// The keys of a joint's table, each with whether it must be `> 0` (else `≥ 0`).
pub const KEYS: [(&str, bool); 8] = [
    ("stiffness", true),
    ("damping", false),
    ("rotor_inertia", true),
    ("gear_ratio", true),
    ("motor_inertia", true),
    ("viscous_friction", false),
    ("coulomb_friction", false),
    ("coulomb_velocity", true),
];

/// One elastic joint: the spring `τ_J = K (θ − q) + D (θ̇ − q̇)` and the drive on the rotor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ElasticJoint {
    /// Stiffness `K` (N m/rad), `> 0`.
    pub stiffness: f64,
    /// Damping `D` across the spring (N m s/rad), `≥ 0`.
    pub damping: f64,
    /// The rotor: inertia `B > 0` reflected to the link side, and its friction.
    pub drive: Drive,
}

/// One joint's table as written, its keys in [`KEYS`] order (`None` when not given).
#[derive(Debug, Clone, PartialEq)]
struct Entry {
    values: [Option<f64>; KEYS.len()],
}

impl Entry {
    fn get(&self, key: &str) -> Option<f64> {
        KEYS.iter().position(|(name, _)| *name == key).and_then(|k| self.values[k])
    }
}

/// A parsed elasticity table: per joint name, the values given. [`ElasticityTable::joints`]
/// matches it against a robot.
#[derive(Debug, Clone, PartialEq)]
pub struct ElasticityTable {
    source: String,
    entries: Vec<(String, Entry)>,
}

fn error(message: String) -> Error {
    ParameterError::Parameter(message).into()
}

impl ElasticityTable {
    /// Parses the TOML `text`; `source` names it in errors (e.g. its path). Fails on malformed
    /// TOML, a top-level value that is not a table, an unknown key, a value that is not a number
    /// or is out of range, or a table without `stiffness`.
    pub fn parse(text: &str, source: &str) -> Result<Self, Error> {
        let table: toml::Table = text
            .parse()
            .map_err(|e: toml::de::Error| error(format!("{source}: malformed elasticity table: {}", e.message())))?;
        let mut entries = Vec::with_capacity(table.len());
        for (joint, value) in &table {
            let toml::Value::Table(keys) = value else {
                return Err(error(format!(
                    "{source}: '{joint}' must be a table [{joint}] of the joint's elasticity, found {} `{value}`",
                    value.type_str()
                )));
            };
            entries.push((joint.clone(), entry(source, joint, keys)?));
        }
        Ok(Self { source: source.to_owned(), entries })
    }

    /// The joint names the table has entries for, in file order.
    pub fn joint_names(&self) -> impl Iterator<Item = &str> {
        self.entries.iter().map(|(name, _)| name.as_str())
    }

    /// The elastic joints of `robot`'s chain, base first: every chain joint must have a table
    /// and every table must name a chain joint (errors list them); rotor inertias not in the
    /// table come from the URDF transmissions.
    pub fn joints(&self, robot: &Robot) -> Result<Vec<ElasticJoint>, Error> {
        let names: Vec<&str> = robot.joints.iter().map(|joint| joint.name.as_str()).collect();
        let unknown: Vec<String> =
            self.joint_names().filter(|name| !names.contains(name)).map(|name| format!("'{name}'")).collect();
        if !unknown.is_empty() {
            return Err(error(format!(
                "{}: table for {} not a movable joint of the chain of robot '{}' (its joints: {})",
                self.source,
                unknown.join(", "),
                robot.name,
                names.join(", ")
            )));
        }
        let missing: Vec<String> = names
            .iter()
            .filter(|name| !self.joint_names().any(|given| given == **name))
            .map(|name| format!("'{name}'"))
            .collect();
        if !missing.is_empty() {
            return Err(error(format!(
                "{}: no table for joint {} of robot '{}': every chain joint needs its [name] table",
                self.source,
                missing.join(", "),
                robot.name
            )));
        }
        names.iter().enumerate().map(|(i, name)| self.joint(robot, i, name)).collect()
    }

    /// [`ElasticityTable::joints`] as an array of `N` (fails unless the chain has `N` joints).
    pub fn joints_for<const N: usize>(&self, robot: &Robot) -> Result<[ElasticJoint; N], Error> {
        let joints = self.joints(robot)?;
        let count = joints.len();
        joints.try_into().map_err(|_| error(format!("robot '{}' has {count} joints, not {N}", robot.name)))
    }

    fn joint(&self, robot: &Robot, index: usize, name: &str) -> Result<ElasticJoint, Error> {
        let entry = self.entries.iter().find(|(given, _)| given == name).map(|(_, entry)| entry);
        let Some(entry) = entry else {
            return Err(error(format!("{}: no table for joint '{name}'", self.source)));
        };
        let rotor_inertia = self.rotor_inertia(robot, index, name, entry)?;
        Ok(ElasticJoint {
            stiffness: entry.get("stiffness").unwrap_or(f64::NAN),
            damping: entry.get("damping").unwrap_or(0.0),
            drive: Drive {
                rotor_inertia,
                viscous_friction: entry.get("viscous_friction").unwrap_or(0.0),
                coulomb_friction: entry.get("coulomb_friction").unwrap_or(0.0),
                coulomb_velocity: entry.get("coulomb_velocity").unwrap_or(DEFAULT_COULOMB_VELOCITY),
            },
        })
    }

    /// `B` from `rotor_inertia`, or `r² J_m` from `gear_ratio` and `motor_inertia`, or from the
    /// URDF transmission; exactly one of the two table forms.
    fn rotor_inertia(&self, robot: &Robot, index: usize, name: &str, entry: &Entry) -> Result<f64, Error> {
        let (given, ratio, motor) = (entry.get("rotor_inertia"), entry.get("gear_ratio"), entry.get("motor_inertia"));
        let from_urdf = robot
            .transmissions
            .get(index)
            .and_then(Option::as_ref)
            .and_then(|t| t.rotor_inertia.map(|inertia| t.reduction.unwrap_or(1.0).powi(2) * inertia))
            .filter(|inertia| *inertia > 0.0);
        match (given, ratio, motor) {
            (Some(inertia), None, None) => Ok(inertia),
            (None, Some(r), Some(j)) => Ok(r * r * j),
            (None, None, None) => from_urdf.ok_or_else(|| {
                error(format!(
                    "{}: [{name}]: no rotor inertia: give rotor_inertia (link side), or gear_ratio and \
                     motor_inertia, or a <transmission> with a rotor inertia in the URDF",
                    self.source
                ))
            }),
            (Some(_), _, _) => Err(error(format!(
                "{}: [{name}]: rotor_inertia and gear_ratio/motor_inertia both given; give one or the other",
                self.source
            ))),
            _ => Err(error(format!(
                "{}: [{name}]: gear_ratio and motor_inertia go together (B = gear_ratio² × motor_inertia)",
                self.source
            ))),
        }
    }
}

/// One joint's keys: known, numeric, finite and in range; `stiffness` present.
fn entry(source: &str, joint: &str, keys: &toml::Table) -> Result<Entry, Error> {
    let mut values = [None; KEYS.len()];
    for (key, value) in keys {
        let Some(k) = KEYS.iter().position(|(name, _)| name == key) else {
            let known: Vec<&str> = KEYS.iter().map(|(name, _)| *name).collect();
            return Err(error(format!("{source}: [{joint}]: unknown key '{key}'; known keys: {}", known.join(", "))));
        };
        let number = match value {
            toml::Value::Float(v) => *v,
            toml::Value::Integer(v) => *v as f64,
            other => {
                return Err(error(format!(
                    "{source}: [{joint}]: {key} must be a number, found {} `{other}`",
                    other.type_str()
                )));
            }
        };
        let positive = KEYS[k].1;
        if !(number.is_finite() && if positive { number > 0.0 } else { number >= 0.0 }) {
            let bound = if positive { "> 0" } else { ">= 0" };
            return Err(error(format!("{source}: [{joint}]: {key} = {number}: must be a finite number {bound}")));
        }
        values[k] = Some(number);
    }
    if values[0].is_none() {
        return Err(error(format!("{source}: [{joint}]: no stiffness (N m/rad, > 0)")));
    }
    Ok(Entry { values })
}
