//! The five-bar parallelogram manipulator with elastic joints `[E (2.1)-(2.5)]`,
//! `[docs/fivebar.md]`.
//!
//! Two formulations share one set of parameters and one set of joint equations:
//! - [`FiveBarPaper`]: the paper's 12-state model (2.5), errata decided (x6' uses K2);
//!   link acceleration and jerk are integrator states x9..x12.
//! - [`FiveBarConsistent`]: the 8 physical states; link acceleration and jerk are outputs,
//!   functions of the state.
//!
//! With the parallelogram condition (2.4) `m3 l2 lc3 = m4 l1 lc4` the inertia matrix is diagonal
//! and constant and the joints decouple: each is one [`Joint`]. Motor angles are reflected to the
//! link side, so the gear ratios of Table 2 (r_m = 50) do not enter the equations and are not
//! parameters here.

use nalgebra::{SMatrix, SVector};

use crate::error::{Error, ParameterError};
use crate::model::{Disturbance, Model, Outputs, Quantity};
use crate::parameters::{ParameterInfo, ParameterSet, Sign, check_each};
use crate::scalar::Real;

/// Parameters of Tables 1 and 2 (SI units). Defaults are the paper's.
#[derive(Debug, Clone, Copy)]
pub struct FiveBarParameters {
    /// Link masses m1..m4 (kg), Table 1.
    pub mass: [f64; 4],
    /// Lengths l1, l2 (m) of links 1 and 2, Table 1 (l3, l4 do not enter the decoupled model).
    pub length: [f64; 2],
    /// Centre-of-gravity distances lc1..lc4 (m), Table 1.
    pub centre_of_gravity: [f64; 4],
    /// Link inertias I1..I4 (kg m^2), Table 2.
    pub inertia: [f64; 4],
    /// Joint stiffnesses K1, K2 (N m/rad), Table 2.
    pub stiffness: [f64; 2],
    /// Rotor viscous friction B1, B2 (N m s/rad), Table 2.
    pub rotor_friction: [f64; 2],
    /// Rotor inertias J1, J2 reflected to the link side (kg m^2), Table 2.
    pub rotor_inertia: [f64; 2],
    /// Gravitational acceleration g (m/s^2), Table 2.
    pub gravity: f64,
    /// `d11, d22, c1, c2` given in place of Table 1's link data they are derived from (an
    /// identification's result, say); NaN where not given, and then derived.
    pub link_constants: [f64; 4],
}

/// The derived link constants that a parameter file may give directly, each with the Table 1
/// and 2 data it stands for `[docs/fivebar.md, parameters]`.
pub const LINK_CONSTANTS: [(&str, &[&str]); 4] = [
    ("d11", &["m1", "m3", "m4", "lc1", "lc3", "l1", "I1", "I3"]),
    ("d22", &["m2", "m3", "m4", "lc2", "l2", "lc4", "I2", "I4"]),
    ("c1", &["m1", "m3", "m4", "lc1", "lc3", "l1"]),
    ("c2", &["m2", "m3", "m4", "lc2", "l2", "lc4"]),
];

impl Default for FiveBarParameters {
    fn default() -> Self {
        Self {
            mass: [0.288, 0.0324, 0.3702, 0.2981],
            length: [0.33, 0.12],
            centre_of_gravity: [0.166, 0.06, 0.166, 0.075],
            inertia: [1.0, 2.0, 1.0, 2.0],
            stiffness: [100.0, 200.0],
            rotor_friction: [0.1, 0.15],
            rotor_inertia: [1.0, 1.5],
            gravity: 9.8,
            link_constants: [f64::NAN; 4],
        }
    }
}

/// Largest relative violation of the parallelogram condition (2.4) accepted. The paper's own
/// numbers violate it by 0.05 %; beyond 1 % the decoupled model (2.5) is no longer the robot.
pub const PARALLELOGRAM_TOLERANCE: f64 = 0.01;

const PARAMETERS: &[ParameterInfo] = &[
    ParameterInfo { name: "m1", unit: "kg", description: "mass of link 1 (Table 1)" },
    ParameterInfo { name: "m2", unit: "kg", description: "mass of link 2 (Table 1)" },
    ParameterInfo { name: "m3", unit: "kg", description: "mass of link 3 (Table 1)" },
    ParameterInfo { name: "m4", unit: "kg", description: "mass of link 4 (Table 1)" },
    ParameterInfo { name: "l1", unit: "m", description: "length of link 1 (Table 1)" },
    ParameterInfo { name: "l2", unit: "m", description: "length of link 2 (Table 1)" },
    ParameterInfo { name: "lc1", unit: "m", description: "centre of gravity of link 1 (Table 1)" },
    ParameterInfo { name: "lc2", unit: "m", description: "centre of gravity of link 2 (Table 1)" },
    ParameterInfo { name: "lc3", unit: "m", description: "centre of gravity of link 3 (Table 1)" },
    ParameterInfo { name: "lc4", unit: "m", description: "centre of gravity of link 4 (Table 1)" },
    ParameterInfo { name: "I1", unit: "kg m^2", description: "inertia of link 1 (Table 2)" },
    ParameterInfo { name: "I2", unit: "kg m^2", description: "inertia of link 2 (Table 2)" },
    ParameterInfo { name: "I3", unit: "kg m^2", description: "inertia of link 3 (Table 2)" },
    ParameterInfo { name: "I4", unit: "kg m^2", description: "inertia of link 4 (Table 2)" },
    ParameterInfo { name: "K1", unit: "N m/rad", description: "stiffness of joint 1 (Table 2)" },
    ParameterInfo { name: "K2", unit: "N m/rad", description: "stiffness of joint 2 (Table 2)" },
    ParameterInfo { name: "B1", unit: "N m s/rad", description: "rotor friction of joint 1 (Table 2)" },
    ParameterInfo { name: "B2", unit: "N m s/rad", description: "rotor friction of joint 2 (Table 2)" },
    ParameterInfo { name: "J1", unit: "kg m^2", description: "rotor inertia of joint 1, link side (Table 2)" },
    ParameterInfo { name: "J2", unit: "kg m^2", description: "rotor inertia of joint 2, link side (Table 2)" },
    ParameterInfo { name: "g", unit: "m/s^2", description: "gravitational acceleration (Table 2)" },
    ParameterInfo { name: "d11", unit: "kg m^2", description: "link inertia of joint 1, in place of its link data" },
    ParameterInfo { name: "d22", unit: "kg m^2", description: "link inertia of joint 2, in place of its link data" },
    ParameterInfo { name: "c1", unit: "kg m", description: "gravity moment of joint 1, in place of its link data" },
    ParameterInfo { name: "c2", unit: "kg m", description: "gravity moment of joint 2, in place of its link data" },
];

impl ParameterSet for FiveBarParameters {
    const MODEL: &'static str = "fivebar";
    const PARAMETERS: &'static [ParameterInfo] = PARAMETERS;

    fn slot(&mut self, name: &str) -> Option<&mut f64> {
        Some(match name {
            "m1" => &mut self.mass[0],
            "m2" => &mut self.mass[1],
            "m3" => &mut self.mass[2],
            "m4" => &mut self.mass[3],
            "l1" => &mut self.length[0],
            "l2" => &mut self.length[1],
            "lc1" => &mut self.centre_of_gravity[0],
            "lc2" => &mut self.centre_of_gravity[1],
            "lc3" => &mut self.centre_of_gravity[2],
            "lc4" => &mut self.centre_of_gravity[3],
            "I1" => &mut self.inertia[0],
            "I2" => &mut self.inertia[1],
            "I3" => &mut self.inertia[2],
            "I4" => &mut self.inertia[3],
            "K1" => &mut self.stiffness[0],
            "K2" => &mut self.stiffness[1],
            "B1" => &mut self.rotor_friction[0],
            "B2" => &mut self.rotor_friction[1],
            "J1" => &mut self.rotor_inertia[0],
            "J2" => &mut self.rotor_inertia[1],
            "g" => &mut self.gravity,
            "d11" => &mut self.link_constants[0],
            "d22" => &mut self.link_constants[1],
            "c1" => &mut self.link_constants[2],
            "c2" => &mut self.link_constants[3],
            _ => return None,
        })
    }

    fn validate(&self) -> Result<(), Error> {
        // Friction may vanish (the energy test needs B = 0) and gravity may take any sign, so
        // may a gravity moment; the rest is a mass, a length, an inertia or a stiffness. A link
        // constant not given is NaN.
        check_each(self, |name| match name {
            "g" => Sign::Any,
            "c1" | "c2" => Sign::OptionalAny,
            "d11" | "d22" => Sign::OptionalPositive,
            _ if name.starts_with('B') => Sign::NonNegative,
            _ => Sign::Positive,
        })?;
        self.check_link_constants()?;
        let [_, _, m3, m4] = self.mass;
        let [l1, l2] = self.length;
        let [_, _, lc3, lc4] = self.centre_of_gravity;
        let (left, right) = (m3 * l2 * lc3, m4 * l1 * lc4);
        let violation = (left - right).abs() / left.max(right);
        if violation > PARALLELOGRAM_TOLERANCE {
            return Err(ParameterError::Parameter(format!(
                "fivebar parameters violate the parallelogram condition (2.4) m3 l2 lc3 = m4 l1 lc4: \
                 {left:.6} vs {right:.6} ({:.2} % apart, at most {:.0} % allowed), so the joints \
                 would not decouple",
                100.0 * violation,
                100.0 * PARALLELOGRAM_TOLERANCE
            ))
            .into());
        }
        Ok(())
    }
}

impl PartialEq for FiveBarParameters {
    /// Equal values, a link constant not given (NaN) equal to another not given.
    fn eq(&self, other: &Self) -> bool {
        let same = |a: &[f64], b: &[f64]| a.iter().zip(b).all(|(x, y)| x == y || (x.is_nan() && y.is_nan()));
        self.mass == other.mass
            && self.length == other.length
            && self.centre_of_gravity == other.centre_of_gravity
            && self.inertia == other.inertia
            && self.stiffness == other.stiffness
            && self.rotor_friction == other.rotor_friction
            && self.rotor_inertia == other.rotor_inertia
            && self.gravity == other.gravity
            && same(&self.link_constants, &other.link_constants)
    }
}

impl FiveBarParameters {
    /// A given link constant and the link data it stands for may not both be given (differ
    /// from the defaults): the file would say two things of one quantity.
    fn check_link_constants(&self) -> Result<(), Error> {
        let defaults = Self::default();
        for (k, (constant, data)) in LINK_CONSTANTS.iter().enumerate() {
            if self.link_constants[k].is_nan() {
                continue;
            }
            let given: Vec<&str> = data.iter().copied().filter(|name| self.get(name) != defaults.get(name)).collect();
            if !given.is_empty() {
                return Err(ParameterError::Parameter(format!(
                    "fivebar parameter '{constant}' stands in for the link data {} it is derived from, but {} \
                     also given; give one or the other",
                    data.join(", "),
                    if given.len() == 1 { format!("{} is", given[0]) } else { format!("{} are", given.join(", ")) }
                ))
                .into());
            }
        }
        Ok(())
    }
}

/// One decoupled elastic joint: a link of constant inertia `d` under gravity torque
/// `g c cos q_l`, a spring `k`, and a rotor of inertia `j` with viscous friction `b`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Joint {
    /// Link-side inertia d_ii (d11 or d22).
    pub d: f64,
    /// Gravity coefficient c_i times g: the gravity torque is `gc cos q_l`.
    pub gc: f64,
    /// Joint stiffness K_i.
    pub k: f64,
    /// Rotor inertia J_i.
    pub j: f64,
    /// Rotor friction B_i.
    pub b: f64,
}

/// One RK4 step of the 8 physical states ([`FiveBar::physical_transition`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PhysicalTransition {
    /// The state after the step.
    pub state: SVector<f64, 8>,
    /// Its Jacobian with respect to the state before it.
    pub jacobian: SMatrix<f64, 8, 8>,
    /// The RK4 integrals over the step of the link jerk and snap `(jerk₁, jerk₂, snap₁, snap₂)`:
    /// the increments of the paper model's x9..x12.
    pub integrals: SVector<f64, 4>,
    /// Their gradients with respect to the state before the step.
    pub integral_gradients: SMatrix<f64, 4, 8>,
}

/// [`PhysicalTransition`] of one joint, on `(q_l, q_m, q̇_l, q̇_m)`.
struct JointTransition {
    state: SVector<f64, 4>,
    jacobian: SMatrix<f64, 4, 4>,
    integrals: SVector<f64, 2>,
    integral_gradients: SMatrix<f64, 2, 4>,
}

/// A joint's constant ratios in its Jacobian ([`Joint::stage`]), divided once per step rather
/// than in each of the four stages: a division costs several multiplications' time.
#[derive(Clone, Copy)]
struct Ratios {
    inverse_d: f64,
    k_d: f64,
    k_j: f64,
    b_j: f64,
}

impl Ratios {
    fn of(joint: &Joint) -> Self {
        Self { inverse_d: 1.0 / joint.d, k_d: joint.k / joint.d, k_j: joint.k / joint.j, b_j: joint.b / joint.j }
    }
}

/// One RK4 stage of a joint ([`Joint::stage`]).
struct Stage {
    rate: SVector<f64, 4>,
    rate_sensitivity: SMatrix<f64, 4, 4>,
    derivatives: SVector<f64, 2>,
    derivative_sensitivity: SMatrix<f64, 2, 4>,
}

/// A link angle with its sine and cosine, computed once: the joint's terms need them several
/// times, and for dual numbers each evaluation also carries the derivatives.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkAngle<T> {
    /// The angle q_l.
    pub angle: T,
    /// sin q_l.
    pub sin: T,
    /// cos q_l.
    pub cos: T,
}

impl<T: Real> LinkAngle<T> {
    /// The angle `angle` with its sine and cosine.
    pub fn new(angle: T) -> Self {
        let (sin, cos) = angle.sin_cos();
        Self { angle, sin, cos }
    }
}

impl Joint {
    /// Link acceleration `[E (2.5) x5', x6']`.
    pub fn link_acceleration<T: Real>(&self, ql: &LinkAngle<T>, qm: T) -> T {
        (-(ql.cos * self.gc) - (ql.angle - qm) * self.k) / self.d
    }

    /// One RK4 step of the joint's `s = (q_l, q_m, q̇_l, q̇_m)` under the motor torque `u`,
    /// with its Jacobian and the RK4 integrals of the link jerk and snap with their gradients
    /// ([`FiveBar::physical_transition`]).
    fn transition(&self, s: &SVector<f64, 4>, u: f64, dt: f64) -> JointTransition {
        let (half, sixth) = (0.5 * dt, dt / 6.0);
        let identity = SMatrix::<f64, 4, 4>::identity();
        let ratios = Ratios::of(self);
        let first = self.stage(s, &identity, u, &ratios);
        let (s2, m2) = (s + first.rate * half, identity + first.rate_sensitivity * half);
        let second = self.stage(&s2, &m2, u, &ratios);
        let (s3, m3) = (s + second.rate * half, identity + second.rate_sensitivity * half);
        let third = self.stage(&s3, &m3, u, &ratios);
        let (s4, m4) = (s + third.rate * dt, identity + third.rate_sensitivity * dt);
        let fourth = self.stage(&s4, &m4, u, &ratios);
        let sum = |f: fn(&Stage) -> SVector<f64, 2>| (f(&first) + (f(&second) + f(&third)) * 2.0 + f(&fourth)) * sixth;
        JointTransition {
            state: s + (first.rate + (second.rate + third.rate) * 2.0 + fourth.rate) * sixth,
            jacobian: identity
                + (first.rate_sensitivity
                    + (second.rate_sensitivity + third.rate_sensitivity) * 2.0
                    + fourth.rate_sensitivity)
                    * sixth,
            integrals: sum(|stage| stage.derivatives),
            integral_gradients: (first.derivative_sensitivity
                + (second.derivative_sensitivity + third.derivative_sensitivity) * 2.0
                + fourth.derivative_sensitivity)
                * sixth,
        }
    }

    /// One RK4 stage at `s`, whose sensitivity to the step's start is `m`: the rate `f(s)` and
    /// `J(s) m`, the link jerk and snap and their gradients times `m`. The rates are the
    /// dynamics' own functions; the gradients take the joint's `ratios`.
    fn stage(&self, s: &SVector<f64, 4>, m: &SMatrix<f64, 4, 4>, u: f64, ratios: &Ratios) -> Stage {
        let Joint { gc, k, .. } = *self;
        let Ratios { inverse_d, k_d, k_j, b_j } = *ratios;
        let ql = LinkAngle::new(s[0]);
        let (a, am) = (self.link_acceleration(&ql, s[1]), self.motor_acceleration(u, s[0], s[1], s[3]));
        let (a_ql, a_qm) = ((ql.sin * gc - k) * inverse_d, k_d);
        let jacobian = SMatrix::<f64, 4, 4>::from_rows(&[
            m.row(2).into_owned(),
            m.row(3).into_owned(),
            m.row(0) * a_ql + m.row(1) * a_qm,
            (m.row(0) - m.row(1)) * k_j - m.row(3) * b_j,
        ]);
        let jerk = [s[2] * ql.cos * gc * inverse_d, 0.0, a_ql, a_qm];
        let snap = [
            (a_ql * ql.sin * gc + a * ql.cos * gc - s[2] * s[2] * ql.sin * gc - (a_ql - k_j) * k) * inverse_d,
            (a_qm * ql.sin * gc - (a_qm + k_j) * k) * inverse_d,
            2.0 * s[2] * ql.cos * gc * inverse_d,
            -b_j * k_d,
        ];
        Stage {
            rate: SVector::from([s[2], s[3], a, am]),
            rate_sensitivity: jacobian,
            derivatives: SVector::from([self.link_jerk(&ql, s[2], s[3]), self.link_snap(&ql, s[2], a, am)]),
            derivative_sensitivity: SMatrix::<f64, 2, 4>::from_rows(&[
                SMatrix::<f64, 1, 4>::from(jerk) * m,
                SMatrix::<f64, 1, 4>::from(snap) * m,
            ]),
        }
    }

    /// Motor acceleration `[E (2.5) x7', x8']`.
    pub fn motor_acceleration<T: Real>(&self, u: f64, ql: T, qm: T, dqm: T) -> T {
        (-(dqm * self.b) - (qm - ql) * self.k + u) / self.j
    }

    /// Link jerk, the time derivative of the link acceleration `[E (2.5) x9', x10']`.
    pub fn link_jerk<T: Real>(&self, ql: &LinkAngle<T>, dql: T, dqm: T) -> T {
        (dql * ql.sin * self.gc - (dql - dqm) * self.k) / self.d
    }

    /// Link snap, the time derivative of the jerk `[E (2.5) x11', x12']`, with the link and motor
    /// accelerations `ddql`, `ddqm` given.
    pub fn link_snap<T: Real>(&self, ql: &LinkAngle<T>, dql: T, ddql: T, ddqm: T) -> T {
        (ddql * ql.sin * self.gc + dql * dql * ql.cos * self.gc - (ddql - ddqm) * self.k) / self.d
    }

    /// Total energy of the joint: kinetic, spring and gravity (potential `gc sin q_l`).
    pub fn energy(&self, ql: f64, qm: f64, dql: f64, dqm: f64) -> f64 {
        0.5 * self.d * dql * dql + 0.5 * self.j * dqm * dqm + 0.5 * self.k * (ql - qm).powi(2) + self.gc * ql.sin()
    }
}

/// The two joints of the five-bar, built from validated parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FiveBar {
    /// Joint 1 and joint 2.
    pub joints: [Joint; 2],
    parameters: FiveBarParameters,
}

impl FiveBar {
    /// Validates the parameters and derives d11, d22, c1, c2 `[docs/fivebar.md]`.
    pub fn new(parameters: FiveBarParameters) -> Result<Self, Error> {
        parameters.validate()?;
        Ok(Self::derive(parameters))
    }

    fn derive(parameters: FiveBarParameters) -> Self {
        let p = &parameters;
        let [m1, m2, m3, m4] = p.mass;
        let [l1, l2] = p.length;
        let [lc1, lc2, lc3, lc4] = p.centre_of_gravity;
        let [i1, i2, i3, i4] = p.inertia;
        let given = |k: usize, derived: f64| if p.link_constants[k].is_nan() { derived } else { p.link_constants[k] };
        let d = [
            given(0, m1 * lc1 * lc1 + m3 * lc3 * lc3 + m4 * l1 * l1 + i1 + i3),
            given(1, m2 * lc2 * lc2 + m3 * l2 * l2 + m4 * lc4 * lc4 + i2 + i4),
        ];
        let c = [given(2, m1 * lc1 + m3 * lc3 + m4 * l1), given(3, m2 * lc2 + m3 * l2 - m4 * lc4)];
        let joint = |i: usize| Joint {
            d: d[i],
            gc: p.gravity * c[i],
            k: p.stiffness[i],
            j: p.rotor_inertia[i],
            b: p.rotor_friction[i],
        };
        Self { joints: [joint(0), joint(1)], parameters }
    }

    /// The same robot with each joint's stiffness K, link inertia d and motor inertia J
    /// multiplied by the given factors (each finite and > 0): a robot that differs from its
    /// parameter table, for model-error studies. [`FiveBar::parameters`] still reports the
    /// table.
    ///
    /// # Errors
    /// [`ParameterError::Parameter`] for a factor that is not a positive number.
    pub fn scaled(&self, stiffness: [f64; 2], link_inertia: [f64; 2], motor_inertia: [f64; 2]) -> Result<Self, Error> {
        let mut scaled = *self;
        for (i, joint) in scaled.joints.iter_mut().enumerate() {
            for (name, factor) in [("K", stiffness[i]), ("d", link_inertia[i]), ("J", motor_inertia[i])] {
                if !(factor.is_finite() && factor > 0.0) {
                    return Err(ParameterError::Parameter(format!(
                        "fivebar scale of {name}{} = {factor}: must be a positive number",
                        i + 1
                    ))
                    .into());
                }
            }
            joint.k *= stiffness[i];
            joint.d *= link_inertia[i];
            joint.j *= motor_inertia[i];
        }
        Ok(scaled)
    }

    /// The parameters this model was built from.
    pub fn parameters(&self) -> &FiveBarParameters {
        &self.parameters
    }

    /// Link inertias (d11, d22).
    pub fn link_inertias(&self) -> [f64; 2] {
        [self.joints[0].d, self.joints[1].d]
    }

    /// Gravity coefficients (c1, c2), without g.
    pub fn gravity_coefficients(&self) -> [f64; 2] {
        let g = self.parameters.gravity;
        self.joints.map(|j| if g == 0.0 { 0.0 } else { j.gc / g })
    }

    /// Derivative of the 8 physical states `(q_l, q_m, dq_l, dq_m)` and, from it, the link
    /// jerk and snap: `[x1'..x8', jerk1, jerk2, snap1, snap2]`, all from the physical state.
    fn physical<T: Real>(&self, x: &[T; 8], u: &SVector<f64, 2>) -> [T; 12] {
        let [j1, j2] = &self.joints;
        let [ql1, ql2, qm1, qm2, dql1, dql2, dqm1, dqm2] = *x;
        let (l1, l2) = (LinkAngle::new(ql1), LinkAngle::new(ql2));
        let (a1, a2) = (j1.link_acceleration(&l1, qm1), j2.link_acceleration(&l2, qm2));
        let (am1, am2) = (j1.motor_acceleration(u[0], ql1, qm1, dqm1), j2.motor_acceleration(u[1], ql2, qm2, dqm2));
        [
            dql1,
            dql2,
            dqm1,
            dqm2,
            a1,
            a2,
            am1,
            am2,
            j1.link_jerk(&l1, dql1, dqm1),
            j2.link_jerk(&l2, dql2, dqm2),
            j1.link_snap(&l1, dql1, a1, am1),
            j2.link_snap(&l2, dql2, a2, am2),
        ]
    }

    /// One RK4 step of the 8 physical states and its exact Jacobian, analytically: the RK4
    /// recursion differentiated stage by stage (the variational RK4),
    ///
    /// ```text
    /// S₁ = I,  S₂ = I + (h/2) D₁,  S₃ = I + (h/2) D₂,  S₄ = I + h D₃,   Dᵢ = J(xᵢ) Sᵢ,
    /// A  = I + (h/6)(D₁ + 2 D₂ + 2 D₃ + D₄)
    /// ```
    ///
    /// with `J = ∂f/∂x` of (2.5) at each stage point `xᵢ`. Each joint's four states
    /// `(q_l, q_m, q̇_l, q̇_m)` are coupled only to each other, so the recursion runs per joint on
    /// 4 × 4 blocks. The step is that of [`crate::integrate::discrete_step`] operation for
    /// operation; the Jacobian equals the automatic one to rounding. Also returns, per joint, the
    /// RK4 integrals of the link jerk and snap over the same stages and their gradients, the
    /// paper model's x9..x12.
    pub fn physical_transition(&self, x: &SVector<f64, 8>, u: &SVector<f64, 2>, dt: f64) -> PhysicalTransition {
        let mut step = PhysicalTransition {
            state: *x,
            jacobian: SMatrix::zeros(),
            integrals: SVector::zeros(),
            integral_gradients: SMatrix::zeros(),
        };
        for (i, joint) in self.joints.iter().enumerate() {
            let rows = [i, 2 + i, 4 + i, 6 + i];
            let block = joint.transition(&SVector::from(rows.map(|r| x[r])), u[i], dt);
            for (a, &r) in rows.iter().enumerate() {
                step.state[r] = block.state[a];
                for (b, &c) in rows.iter().enumerate() {
                    step.jacobian[(r, c)] = block.jacobian[(a, b)];
                }
                for (g, integral_row) in [i, 2 + i].into_iter().enumerate() {
                    step.integral_gradients[(integral_row, r)] = block.integral_gradients[(g, a)];
                }
            }
            step.integrals[i] = block.integrals[0];
            step.integrals[2 + i] = block.integrals[1];
        }
        step
    }

    /// Total energy (kinetic + spring + gravity) of the physical state.
    pub fn energy(&self, x: &[f64; 8]) -> f64 {
        let [ql1, ql2, qm1, qm2, dql1, dql2, dqm1, dqm2] = *x;
        self.joints[0].energy(ql1, qm1, dql1, dqm1) + self.joints[1].energy(ql2, qm2, dql2, dqm2)
    }

    /// Link acceleration, jerk and snap of both joints from the physical state:
    /// `[ddq_l1, ddq_l2, dddq_l1, dddq_l2, ddddq_l1, ddddq_l2]`. This is how the simulator
    /// computes the truth, never from the 12-state integrators.
    pub fn link_derivatives(&self, x: &[f64; 8], u: &SVector<f64, 2>) -> [f64; 6] {
        let d = self.physical(x, u);
        [d[4], d[5], d[8], d[9], d[10], d[11]]
    }
}

impl Default for FiveBar {
    /// The paper's robot (Tables 1 and 2), whose parameters are valid by construction.
    fn default() -> Self {
        Self::derive(FiveBarParameters::default())
    }
}

const fn q(name: &'static str, unit: &'static str, description: &'static str) -> Quantity {
    Quantity { name, unit, description }
}

/// The 12 quantities every five-bar estimate reports, in the paper's state order.
pub const FIVEBAR_QUANTITIES: [Quantity; 12] = [
    q("q_l1", "rad", "link angle, joint 1"),
    q("q_l2", "rad", "link angle, joint 2"),
    q("q_m1", "rad", "motor angle reflected to the link side, joint 1"),
    q("q_m2", "rad", "motor angle reflected to the link side, joint 2"),
    q("dq_l1", "rad/s", "link velocity, joint 1"),
    q("dq_l2", "rad/s", "link velocity, joint 2"),
    q("dq_m1", "rad/s", "motor velocity, joint 1"),
    q("dq_m2", "rad/s", "motor velocity, joint 2"),
    q("ddq_l1", "rad/s^2", "link acceleration, joint 1"),
    q("ddq_l2", "rad/s^2", "link acceleration, joint 2"),
    q("dddq_l1", "rad/s^3", "link jerk, joint 1"),
    q("dddq_l2", "rad/s^3", "link jerk, joint 2"),
];

const INPUTS: [Quantity; 2] = [q("u1", "N m", "motor torque, joint 1"), q("u2", "N m", "motor torque, joint 2")];

const MEASUREMENTS: [Quantity; 4] =
    [FIVEBAR_QUANTITIES[0], FIVEBAR_QUANTITIES[1], FIVEBAR_QUANTITIES[4], FIVEBAR_QUANTITIES[5]];

/// The states [`measure_links`] picks out: q_l1, q_l2, q̇_l1, q̇_l2 are states 1, 2, 5, 6 of both
/// formulations.
const MEASURED_STATES: [Option<usize>; 4] = [Some(0), Some(1), Some(4), Some(5)];

const fn disturbance(state: usize, name: &'static str, unit: &'static str, description: &'static str) -> Disturbance {
    Disturbance { quantity: q(name, unit, description), state }
}

/// An unmodelled torque on each link and each motor, as the acceleration it causes: what a
/// parameter error or a torque disturbance does to the physical states.
const TORQUE_DISTURBANCES: [Disturbance; 4] = [
    disturbance(4, "w_l1", "rad/s^2", "unmodelled torque on link 1, per unit inertia"),
    disturbance(5, "w_l2", "rad/s^2", "unmodelled torque on link 2, per unit inertia"),
    disturbance(6, "w_m1", "rad/s^2", "unmodelled torque on motor 1, per unit inertia"),
    disturbance(7, "w_m2", "rad/s^2", "unmodelled torque on motor 2, per unit inertia"),
];

/// The paper's model adds random walks on its acceleration and jerk integrators (x9..x12), the
/// only process noise that reaches them apart from what x1..x8 carry.
const PAPER_DISTURBANCES: [Disturbance; 8] = [
    TORQUE_DISTURBANCES[0],
    TORQUE_DISTURBANCES[1],
    TORQUE_DISTURBANCES[2],
    TORQUE_DISTURBANCES[3],
    disturbance(8, "w_ddq_l1", "rad/s^3", "random walk of the link 1 acceleration state"),
    disturbance(9, "w_ddq_l2", "rad/s^3", "random walk of the link 2 acceleration state"),
    disturbance(10, "w_dddq_l1", "rad/s^4", "random walk of the link 1 jerk state"),
    disturbance(11, "w_dddq_l2", "rad/s^4", "random walk of the link 2 jerk state"),
];

/// Measurement `[E (3.5)]`: link angles and link velocities.
fn measure_links<T: Real, const N: usize>(x: &SVector<T, N>) -> SVector<T, 4> {
    SVector::from([x[0], x[1], x[4], x[5]])
}

fn physical_part<T: Real, const N: usize>(x: &SVector<T, N>) -> [T; 8] {
    [x[0], x[1], x[2], x[3], x[4], x[5], x[6], x[7]]
}

/// The paper's 12-state model `[E (2.5)]`, errata 2 and 3 of `[docs/fivebar.md]` applied.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FiveBarPaper(pub FiveBar);

impl Model<12, 2, 4> for FiveBarPaper {
    const NAME: &'static str = "fivebar-paper";
    const STATES: [Quantity; 12] = FIVEBAR_QUANTITIES;
    const INPUTS: [Quantity; 2] = INPUTS;
    const MEASUREMENTS: [Quantity; 4] = MEASUREMENTS;
    /// `x9..x12` are driven by `x1..x8` and never feed back `[E (2.5)]`.
    const DRIVING_STATES: usize = 8;
    const MEASURED_STATES: [Option<usize>; 4] = MEASURED_STATES;
    const DISTURBANCES: &'static [Disturbance] = &PAPER_DISTURBANCES;

    /// `x9..x12` are driven by `x1..x8` and never feed back: exactly (2.5) as printed.
    fn dynamics<T: Real>(&self, x: &SVector<T, 12>, u: &SVector<f64, 2>) -> SVector<T, 12> {
        SVector::from(self.0.physical(&physical_part(x), u))
    }

    fn measure<T: Real>(&self, x: &SVector<T, 12>) -> SVector<T, 4> {
        measure_links(x)
    }

    /// Analytic: the physical block and the rows of x9..x12 (the RK4 integrals of the jerk and
    /// snap over the same stages) by [`FiveBar::physical_transition`]; the columns of x9..x12
    /// are unit columns (they feed nothing back).
    fn transition_jacobian(
        &self,
        x: &SVector<f64, 12>,
        u: &SVector<f64, 2>,
        dt: f64,
    ) -> (SVector<f64, 12>, SMatrix<f64, 12, 12>) {
        let step = self.0.physical_transition(&x.fixed_rows::<8>(0).into_owned(), u, dt);
        let mut state = *x;
        state.fixed_rows_mut::<8>(0).copy_from(&step.state);
        state.fixed_rows_mut::<4>(8).copy_from(&(x.fixed_rows::<4>(8) + step.integrals));
        let mut jacobian = SMatrix::<f64, 12, 12>::identity();
        jacobian.fixed_view_mut::<8, 8>(0, 0).copy_from(&step.jacobian);
        jacobian.fixed_view_mut::<4, 8>(8, 0).copy_from(&step.integral_gradients);
        (state, jacobian)
    }
}

impl Outputs<12, 2, 12> for FiveBarPaper {
    const OUTPUTS: [Quantity; 12] = FIVEBAR_QUANTITIES;

    /// The paper's estimates are its states: acceleration and jerk are x9..x12.
    fn outputs<T: Real>(&self, x: &SVector<T, 12>, _u: &SVector<f64, 2>) -> SVector<T, 12> {
        *x
    }
}

/// The consistent 8-state model `[docs/fivebar.md, consistent formulation]`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FiveBarConsistent(pub FiveBar);

impl Model<8, 2, 4> for FiveBarConsistent {
    const NAME: &'static str = "fivebar-consistent";
    const STATES: [Quantity; 8] = [
        FIVEBAR_QUANTITIES[0],
        FIVEBAR_QUANTITIES[1],
        FIVEBAR_QUANTITIES[2],
        FIVEBAR_QUANTITIES[3],
        FIVEBAR_QUANTITIES[4],
        FIVEBAR_QUANTITIES[5],
        FIVEBAR_QUANTITIES[6],
        FIVEBAR_QUANTITIES[7],
    ];
    const MEASURED_STATES: [Option<usize>; 4] = MEASURED_STATES;
    const DISTURBANCES: &'static [Disturbance] = &TORQUE_DISTURBANCES;
    const INPUTS: [Quantity; 2] = INPUTS;
    const MEASUREMENTS: [Quantity; 4] = MEASUREMENTS;

    fn dynamics<T: Real>(&self, x: &SVector<T, 8>, u: &SVector<f64, 2>) -> SVector<T, 8> {
        let d = self.0.physical(&physical_part(x), u);
        SVector::from([d[0], d[1], d[2], d[3], d[4], d[5], d[6], d[7]])
    }

    fn measure<T: Real>(&self, x: &SVector<T, 8>) -> SVector<T, 4> {
        measure_links(x)
    }

    /// Analytic, [`FiveBar::physical_transition`].
    fn transition_jacobian(
        &self,
        x: &SVector<f64, 8>,
        u: &SVector<f64, 2>,
        dt: f64,
    ) -> (SVector<f64, 8>, SMatrix<f64, 8, 8>) {
        let step = self.0.physical_transition(x, u, dt);
        (step.state, step.jacobian)
    }
}

impl Outputs<8, 2, 12> for FiveBarConsistent {
    const OUTPUTS: [Quantity; 12] = FIVEBAR_QUANTITIES;

    /// The 8 states, then link acceleration `[E (2.5) x5', x6']` and jerk `[E (2.5) x9', x10']`
    /// as functions of the state.
    fn outputs<T: Real>(&self, x: &SVector<T, 8>, u: &SVector<f64, 2>) -> SVector<T, 12> {
        let d = self.0.physical(&physical_part(x), u);
        SVector::from([x[0], x[1], x[2], x[3], x[4], x[5], x[6], x[7], d[4], d[5], d[8], d[9]])
    }
}

/// The consistent 8-state model seen through the sensors of a tracking loop: link encoders,
/// motor encoders and link velocity sensors, `z = (q_l1, q_l2, q_m1, q_m2, dq_l1, dq_l2)`
/// (states 1 to 6); a sensor a robot lacks is a missing (NaN) component of every row.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FiveBarEncoders(pub FiveBar);

impl Model<8, 2, 6> for FiveBarEncoders {
    const NAME: &'static str = "fivebar-encoders";
    const STATES: [Quantity; 8] = <FiveBarConsistent as Model<8, 2, 4>>::STATES;
    const MEASURED_STATES: [Option<usize>; 6] = [Some(0), Some(1), Some(2), Some(3), Some(4), Some(5)];
    const DISTURBANCES: &'static [Disturbance] = &TORQUE_DISTURBANCES;
    const INPUTS: [Quantity; 2] = INPUTS;
    const MEASUREMENTS: [Quantity; 6] = [
        FIVEBAR_QUANTITIES[0],
        FIVEBAR_QUANTITIES[1],
        FIVEBAR_QUANTITIES[2],
        FIVEBAR_QUANTITIES[3],
        FIVEBAR_QUANTITIES[4],
        FIVEBAR_QUANTITIES[5],
    ];

    fn dynamics<T: Real>(&self, x: &SVector<T, 8>, u: &SVector<f64, 2>) -> SVector<T, 8> {
        FiveBarConsistent(self.0).dynamics(x, u)
    }

    fn measure<T: Real>(&self, x: &SVector<T, 8>) -> SVector<T, 6> {
        SVector::from([x[0], x[1], x[2], x[3], x[4], x[5]])
    }

    /// Analytic, [`FiveBar::physical_transition`].
    fn transition_jacobian(
        &self,
        x: &SVector<f64, 8>,
        u: &SVector<f64, 2>,
        dt: f64,
    ) -> (SVector<f64, 8>, SMatrix<f64, 8, 8>) {
        let step = self.0.physical_transition(x, u, dt);
        (step.state, step.jacobian)
    }
}

impl Outputs<8, 2, 12> for FiveBarEncoders {
    const OUTPUTS: [Quantity; 12] = FIVEBAR_QUANTITIES;

    fn outputs<T: Real>(&self, x: &SVector<T, 8>, u: &SVector<f64, 2>) -> SVector<T, 12> {
        FiveBarConsistent(self.0).outputs(x, u)
    }
}

/// The torque disturbances of [`FiveBarDisturbed`]: on each link, then on each motor.
pub const DISTURBANCES: [Quantity; 4] = [
    q("w_l1", "N m", "torque disturbance on link 1 (model error, unmodelled load)"),
    q("w_l2", "N m", "torque disturbance on link 2"),
    q("w_m1", "N m", "torque disturbance on motor 1 (model error, friction, torque error)"),
    q("w_m2", "N m", "torque disturbance on motor 2"),
];

/// The consistent model with a torque disturbance on every link and motor, each a random walk
/// (its derivative zero in `f`; the filter's process noise moves it), seen through the sensors of
/// [`FiveBarEncoders`]. States: the 8 physical ones, then `w_l1, w_l2, w_m1, w_m2`:
///
/// ```text
/// d q̈ = −g c cos q − K (q − θ) + w_l        J θ̈ = −B θ̇ − K (θ − q) + u + w_m
/// ```
///
/// A filter on it estimates what the nominal model gets wrong as the torque that would explain
/// it, and a controller can cancel it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FiveBarDisturbed(pub FiveBar);

impl FiveBarDisturbed {
    /// The physical state's derivative with the disturbances of `x[8..12]` acting.
    fn physical_derivative<T: Real>(&self, x: &SVector<T, 12>, u: &SVector<f64, 2>) -> [T; 8] {
        let d = self.0.physical(&physical_part(x), u);
        let [j1, j2] = &self.0.joints;
        [d[0], d[1], d[2], d[3], d[4] + x[8] / j1.d, d[5] + x[9] / j2.d, d[6] + x[10] / j1.j, d[7] + x[11] / j2.j]
    }
}

impl Model<12, 2, 6> for FiveBarDisturbed {
    const NAME: &'static str = "fivebar-disturbed";
    const STATES: [Quantity; 12] = [
        FIVEBAR_QUANTITIES[0],
        FIVEBAR_QUANTITIES[1],
        FIVEBAR_QUANTITIES[2],
        FIVEBAR_QUANTITIES[3],
        FIVEBAR_QUANTITIES[4],
        FIVEBAR_QUANTITIES[5],
        FIVEBAR_QUANTITIES[6],
        FIVEBAR_QUANTITIES[7],
        DISTURBANCES[0],
        DISTURBANCES[1],
        DISTURBANCES[2],
        DISTURBANCES[3],
    ];
    const MEASURED_STATES: [Option<usize>; 6] = [Some(0), Some(1), Some(2), Some(3), Some(4), Some(5)];
    const INPUTS: [Quantity; 2] = INPUTS;
    const MEASUREMENTS: [Quantity; 6] = <FiveBarEncoders as Model<8, 2, 6>>::MEASUREMENTS;

    fn dynamics<T: Real>(&self, x: &SVector<T, 12>, u: &SVector<f64, 2>) -> SVector<T, 12> {
        let d = self.physical_derivative(x, u);
        let zero = T::from(0.0);
        SVector::from([d[0], d[1], d[2], d[3], d[4], d[5], d[6], d[7], zero, zero, zero, zero])
    }

    fn measure<T: Real>(&self, x: &SVector<T, 12>) -> SVector<T, 6> {
        SVector::from([x[0], x[1], x[2], x[3], x[4], x[5]])
    }
}

impl Outputs<12, 2, 16> for FiveBarDisturbed {
    const OUTPUTS: [Quantity; 16] = [
        FIVEBAR_QUANTITIES[0],
        FIVEBAR_QUANTITIES[1],
        FIVEBAR_QUANTITIES[2],
        FIVEBAR_QUANTITIES[3],
        FIVEBAR_QUANTITIES[4],
        FIVEBAR_QUANTITIES[5],
        FIVEBAR_QUANTITIES[6],
        FIVEBAR_QUANTITIES[7],
        FIVEBAR_QUANTITIES[8],
        FIVEBAR_QUANTITIES[9],
        FIVEBAR_QUANTITIES[10],
        FIVEBAR_QUANTITIES[11],
        DISTURBANCES[0],
        DISTURBANCES[1],
        DISTURBANCES[2],
        DISTURBANCES[3],
    ];

    /// The 8 states, link acceleration (with the link disturbance) and jerk (the disturbance
    /// held: its derivative is zero in the model), then the four disturbances.
    fn outputs<T: Real>(&self, x: &SVector<T, 12>, u: &SVector<f64, 2>) -> SVector<T, 16> {
        let d = self.physical_derivative(x, u);
        let [j1, j2] = &self.0.joints;
        let (l1, l2) = (LinkAngle::new(x[0]), LinkAngle::new(x[1]));
        let jerk = [j1.link_jerk(&l1, x[4], x[6]), j2.link_jerk(&l2, x[5], x[7])];
        SVector::from([
            x[0], x[1], x[2], x[3], x[4], x[5], x[6], x[7], d[4], d[5], jerk[0], jerk[1], x[8], x[9], x[10], x[11],
        ])
    }
}
