//! Reading a serial chain from a URDF robot description.
//!
//! The XML is parsed by `roxmltree`, which keeps every element's position, so that each error is
//! one line `file:line: <element 'name'>: what is wrong`. What is read: links (`<inertial>` with
//! `<origin>`, `<mass>` and `<inertia>`), joints (`revolute`, `continuous` as revolute,
//! `prismatic`, `fixed`; `<origin>`, `<parent>`, `<child>`, `<axis>`, `<limit>` lower and upper)
//! and `<transmission>`s (`<mechanicalReduction>` or `gear_ratio`, and `rotor_inertia`, e.g.
//! Drake's `<drake:rotor_inertia value=…/>`, of the actuator). Visual and collision geometry,
//! materials, `<dynamics>` (damping, friction), `<mimic>`, `<safety_controller>`, Gazebo tags and
//! unknown tags are ignored.
//!
//! The chain runs from the root link (the one link without a parent) to a tip link: by default
//! the end of the unique chain of movable joints, else the one named in [`Options`]. Fixed joints
//! are merged: a link fixed to a chain body adds its inertia to that body, and fixed joints on the
//! way move the next joint's origin (or the tip frame). Movable joints off the chain (branches,
//! and joints beyond the tip) are locked at the positions given in [`Options::locked`], 0 when
//! not given, and merged likewise. Conventions (URDF): `<origin xyz rpy>` places the child frame
//! in the parent frame, `rpy` being fixed-axis roll-pitch-yaw, `R = Rz(yaw) Ry(pitch) Rx(roll)`;
//! the inertia tensor is expressed in the frame of the inertial `<origin>`, about the centre of
//! mass; the default axis is `1 0 0`, normalised when given.

use std::collections::HashMap;

use nalgebra::{Matrix3, Vector3};
use roxmltree::{Document, Node};

use super::{Body, Chain, DEFAULT_GRAVITY, Joint, JointKind, Limits, Pose};
use crate::error::{Error, ParameterError};

/// How to select the chain in a description.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Options {
    /// The tip link; `None` for the end of the unique chain of movable joints.
    pub tip_link: Option<String>,
    /// Positions of movable joints off the chain (by joint name), which are locked there; any
    /// other movable joint off the chain is locked at 0.
    pub locked: Vec<(String, f64)>,
}

/// The drive of a joint as its `<transmission>` states it (not used by the rigid-body
/// functions, which have no armature).
#[derive(Debug, Clone, PartialEq)]
pub struct Transmission {
    /// The transmission's name.
    pub name: String,
    /// Gear ratio (`<mechanicalReduction>` or `gear_ratio`), if given.
    pub reduction: Option<f64>,
    /// Rotor inertia of the actuator (`rotor_inertia`), motor side, in kg m², if given.
    pub rotor_inertia: Option<f64>,
}

/// The chain read from a URDF: its joints from the base out, at load time (a `Vec`), to be
/// turned into a fixed-size [`Chain`] by [`Robot::chain`].
#[derive(Debug, Clone, PartialEq)]
pub struct Robot {
    /// The robot's name.
    pub name: String,
    /// The root link: the base frame.
    pub root_link: String,
    /// The tip link.
    pub tip_link: String,
    /// The movable joints of the chain, base first, with their merged bodies.
    pub joints: Vec<Joint>,
    /// The transmission of each chain joint, if the file has one.
    pub transmissions: Vec<Option<Transmission>>,
    /// The pose of the tip link in the last chain body's frame.
    pub tip: Pose<f64>,
    /// The movable joints off the chain and the positions they are locked at.
    pub locked: Vec<(String, f64)>,
}

impl Robot {
    /// The number of movable joints of the chain.
    pub fn joint_count(&self) -> usize {
        self.joints.len()
    }

    /// The chain as a [`Chain<N>`] under [`DEFAULT_GRAVITY`]; fails unless `N` is the number
    /// of movable joints.
    pub fn chain<const N: usize>(&self) -> Result<Chain<N>, Error> {
        let joints: [Joint; N] = self.joints.clone().try_into().map_err(|_| {
            ParameterError::Parameter(format!(
                "robot '{}' has {} movable joints between '{}' and '{}', not {N}",
                self.name,
                self.joints.len(),
                self.root_link,
                self.tip_link
            ))
        })?;
        Chain::new(joints, self.tip, Vector3::from(DEFAULT_GRAVITY))
    }
}

/// Reads the chain of the URDF `text`; `file` names it in errors (e.g. its path).
pub fn parse(text: &str, file: &str, options: &Options) -> Result<Robot, Error> {
    let document = Document::parse(text)
        .map_err(|error| ParameterError::Parameter(format!("{file}:{}: malformed XML: {error}", error.pos().row)))?;
    let reader = Reader { document: &document, file };
    let description = reader.description()?;
    description.chain(&reader, options)
}

/// A link's inertial parameters in the link frame.
#[derive(Debug, Clone, Copy)]
struct Inertial {
    mass: f64,
    center: Vector3<f64>,
    /// About the centre of mass, in link axes.
    inertia: Matrix3<f64>,
}

struct LinkElement<'a, 'input> {
    name: String,
    node: Node<'a, 'input>,
    inertial: Option<Inertial>,
}

struct JointElement<'a, 'input> {
    name: String,
    node: Node<'a, 'input>,
    kind: Option<JointKind>,
    origin: Pose<f64>,
    axis: Vector3<f64>,
    limits: Option<Limits>,
    parent: usize,
    child: usize,
}

/// All links and joints of the file, with the tree they form.
struct Description<'a, 'input> {
    name: String,
    links: Vec<LinkElement<'a, 'input>>,
    joints: Vec<JointElement<'a, 'input>>,
    transmissions: HashMap<String, Transmission>,
    /// The joint whose child each link is, `None` for the root.
    parent_joint: Vec<Option<usize>>,
    /// The joints whose parent each link is.
    child_joints: Vec<Vec<usize>>,
    root: usize,
}

struct Reader<'a, 'input> {
    document: &'a Document<'input>,
    file: &'a str,
}

/// `<tag 'name'>` for errors.
fn element_label(node: Node) -> String {
    match node.attribute("name") {
        Some(name) => format!("<{} '{name}'>", node.tag_name().name()),
        None => format!("<{}>", node.tag_name().name()),
    }
}

fn elements<'a, 'input>(node: Node<'a, 'input>, tag: &'a str) -> impl Iterator<Item = Node<'a, 'input>> {
    node.children().filter(move |child| child.is_element() && child.tag_name().name() == tag)
}

fn first<'a, 'input>(node: Node<'a, 'input>, tag: &str) -> Option<Node<'a, 'input>> {
    node.children().find(|child| child.is_element() && child.tag_name().name() == tag)
}

/// `R = Rz(yaw) Ry(pitch) Rx(roll)`, URDF's fixed-axis roll-pitch-yaw.
fn rotation_from_rpy(rpy: &Vector3<f64>) -> Matrix3<f64> {
    let (sr, cr) = rpy[0].sin_cos();
    let (sp, cp) = rpy[1].sin_cos();
    let (sy, cy) = rpy[2].sin_cos();
    let rz = Matrix3::new(cy, -sy, 0.0, sy, cy, 0.0, 0.0, 0.0, 1.0);
    let ry = Matrix3::new(cp, 0.0, sp, 0.0, 1.0, 0.0, -sp, 0.0, cp);
    let rx = Matrix3::new(1.0, 0.0, 0.0, 0.0, cr, -sr, 0.0, sr, cr);
    rz * ry * rx
}

/// The placement of a child frame after a joint at position `q`: the origin, then the joint's
/// motion (a rotation about, or a translation along, the axis).
fn joint_placement(origin: &Pose<f64>, kind: Option<JointKind>, axis: &Vector3<f64>, q: f64) -> Pose<f64> {
    let motion = match kind {
        None => Pose::identity(),
        Some(JointKind::Revolute) => Pose {
            rotation: nalgebra::Rotation3::from_axis_angle(&nalgebra::Unit::new_unchecked(*axis), q).into_inner(),
            translation: Vector3::zeros(),
        },
        Some(JointKind::Prismatic) => Pose { rotation: Matrix3::identity(), translation: axis * q },
    };
    origin.compose(&motion)
}

impl<'a, 'input> Reader<'a, 'input> {
    fn line(&self, node: Node) -> u32 {
        self.document.text_pos_at(node.range().start).row
    }

    /// `file:line: <element 'name'>: message`, the line being that of `at`.
    fn error(&self, at: Node, element: Node, message: &str) -> Error {
        ParameterError::Parameter(format!("{}:{}: {}: {message}", self.file, self.line(at), element_label(element)))
            .into()
    }

    fn attribute(&self, node: Node<'a, 'input>, owner: Node, name: &str) -> Result<&'a str, Error> {
        node.attribute(name).ok_or_else(|| {
            let tag = node.tag_name().name();
            self.error(node, owner, &format!("<{tag}> has no '{name}' attribute"))
        })
    }

    fn number(&self, node: Node, owner: Node, name: &str, text: &str) -> Result<f64, Error> {
        match text.trim().parse::<f64>() {
            Ok(value) if value.is_finite() => Ok(value),
            _ => Err(self.error(node, owner, &format!("{name} = '{text}': must be a finite number"))),
        }
    }

    fn number_attribute(&self, node: Node<'a, 'input>, owner: Node, name: &str) -> Result<f64, Error> {
        let text = self.attribute(node, owner, name)?;
        self.number(node, owner, name, text)
    }

    /// An optional attribute of three numbers, `default` when absent.
    fn triple(&self, node: Node, owner: Node, name: &str, default: Vector3<f64>) -> Result<Vector3<f64>, Error> {
        let Some(text) = node.attribute(name) else { return Ok(default) };
        let values: Vec<Option<f64>> =
            text.split_whitespace().map(|word| word.parse::<f64>().ok().filter(|v| v.is_finite())).collect();
        match values.as_slice() {
            [Some(x), Some(y), Some(z)] => Ok(Vector3::new(*x, *y, *z)),
            _ => Err(self.error(node, owner, &format!("{name} = '{text}': must be three finite numbers"))),
        }
    }

    /// The pose of an optional `<origin>` child of `node` (identity when absent).
    fn origin(&self, node: Node, owner: Node) -> Result<Pose<f64>, Error> {
        let Some(origin) = first(node, "origin") else { return Ok(Pose::identity()) };
        let translation = self.triple(origin, owner, "xyz", Vector3::zeros())?;
        let rpy = self.triple(origin, owner, "rpy", Vector3::zeros())?;
        Ok(Pose { rotation: rotation_from_rpy(&rpy), translation })
    }

    fn description(&self) -> Result<Description<'a, 'input>, Error> {
        let robot = self.document.root_element();
        if robot.tag_name().name() != "robot" {
            return Err(self.error(robot, robot, "the root element must be <robot>"));
        }
        let name = robot.attribute("name").unwrap_or("").to_owned();
        let mut links = Vec::new();
        let mut link_index = HashMap::new();
        for node in elements(robot, "link") {
            let link = self.link(node)?;
            if link_index.insert(link.name.clone(), links.len()).is_some() {
                return Err(self.error(node, node, "a second link of this name"));
            }
            links.push(link);
        }
        let mut joints = Vec::new();
        let mut joint_names = HashMap::new();
        for node in elements(robot, "joint") {
            let joint = self.joint(node, &link_index)?;
            if joint_names.insert(joint.name.clone(), joints.len()).is_some() {
                return Err(self.error(node, node, "a second joint of this name"));
            }
            joints.push(joint);
        }
        let mut transmissions = HashMap::new();
        for node in elements(robot, "transmission") {
            for (joint, transmission) in self.transmission(node, &joint_names)? {
                transmissions.insert(joint, transmission);
            }
        }
        self.tree(name, links, joints, transmissions)
    }

    fn link(&self, node: Node<'a, 'input>) -> Result<LinkElement<'a, 'input>, Error> {
        let name = self.attribute(node, node, "name")?.to_owned();
        let inertial = match first(node, "inertial") {
            Some(inertial) => Some(self.inertial(inertial, node)?),
            None => None,
        };
        Ok(LinkElement { name, node, inertial })
    }

    fn inertial(&self, inertial: Node, link: Node) -> Result<Inertial, Error> {
        let origin = self.origin(inertial, link)?;
        let Some(mass_node) = first(inertial, "mass") else {
            return Err(self.error(inertial, link, "<inertial> has no <mass>"));
        };
        let mass = self.number_attribute(mass_node, link, "value")?;
        let Some(tensor) = first(inertial, "inertia") else {
            return Err(self.error(inertial, link, "<inertial> has no <inertia>"));
        };
        let mut moments = [0.0; 6];
        for (value, name) in moments.iter_mut().zip(["ixx", "ixy", "ixz", "iyy", "iyz", "izz"]) {
            *value = self.number_attribute(tensor, link, name)?;
        }
        let [ixx, ixy, ixz, iyy, iyz, izz] = moments;
        let local = Matrix3::new(ixx, ixy, ixz, ixy, iyy, iyz, ixz, iyz, izz);
        if mass < 0.0 {
            return Err(self.error(mass_node, link, &format!("mass = {mass}: must be >= 0")));
        }
        // A massless link (a frame, e.g. a tool flange) must say so with a zero tensor; any
        // other tensor must be positive definite, the physical range of a rigid body's inertia.
        let massless = mass == 0.0 && moments.iter().all(|&m| m == 0.0);
        if !massless && (mass == 0.0 || local.cholesky().is_none()) {
            let message = format!(
                "inertia (ixx ixy ixz iyy iyz izz = {ixx} {ixy} {ixz} {iyy} {iyz} {izz}) with mass {mass}: must be \
                 positive definite with a positive mass, or all zero with mass 0"
            );
            return Err(self.error(tensor, link, &message));
        }
        let inertia = origin.rotation * local * origin.rotation.transpose();
        Ok(Inertial { mass, center: origin.translation, inertia })
    }

    fn joint(&self, node: Node<'a, 'input>, links: &HashMap<String, usize>) -> Result<JointElement<'a, 'input>, Error> {
        let name = self.attribute(node, node, "name")?.to_owned();
        let kind = match self.attribute(node, node, "type")? {
            "revolute" | "continuous" => Some(JointKind::Revolute),
            "prismatic" => Some(JointKind::Prismatic),
            "fixed" => None,
            other => return Err(self.error(node, node, &format!("joint type '{other}' is not supported"))),
        };
        let link_of = |tag: &str| -> Result<usize, Error> {
            let Some(element) = first(node, tag) else {
                return Err(self.error(node, node, &format!("joint without <{tag} link=…>")));
            };
            let link = self.attribute(element, node, "link")?;
            links.get(link).copied().ok_or_else(|| self.error(element, node, &format!("unknown {tag} link '{link}'")))
        };
        let (parent, child) = (link_of("parent")?, link_of("child")?);
        let axis = match (kind, first(node, "axis")) {
            (Some(_), Some(axis)) => {
                let value = self.triple(axis, node, "xyz", Vector3::x())?;
                if value.norm() == 0.0 {
                    return Err(self.error(axis, node, "axis xyz = '0 0 0': must not be zero"));
                }
                value.normalize()
            }
            _ => Vector3::x(),
        };
        let limits = match (kind, first(node, "limit")) {
            (Some(_), Some(limit)) => {
                let bound = |name: &str| -> Result<f64, Error> {
                    limit.attribute(name).map_or(Ok(0.0), |text| self.number(limit, node, name, text))
                };
                let is_continuous = node.attribute("type") == Some("continuous");
                if is_continuous { None } else { Some(Limits { lower: bound("lower")?, upper: bound("upper")? }) }
            }
            _ => None,
        };
        let origin = self.origin(node, node)?;
        Ok(JointElement { name, node, kind, origin, axis, limits, parent, child })
    }

    /// The (joint name, transmission) pairs of a `<transmission>`.
    fn transmission(&self, node: Node, joints: &HashMap<String, usize>) -> Result<Vec<(String, Transmission)>, Error> {
        let name = node.attribute("name").unwrap_or("").to_owned();
        let mut reduction = None;
        let mut rotor_inertia = None;
        for element in node.descendants().filter(|n| n.is_element()) {
            let value = || -> Result<f64, Error> {
                let text = element.attribute("value").or_else(|| element.text()).unwrap_or("");
                self.number(element, node, element.tag_name().name(), text)
            };
            match element.tag_name().name() {
                "mechanicalReduction" | "gear_ratio" => reduction = Some(value()?),
                "rotor_inertia" | "rotorInertia" => rotor_inertia = Some(value()?),
                _ => {}
            }
        }
        let mut pairs = Vec::new();
        for joint in elements(node, "joint") {
            let joint_name = self.attribute(joint, node, "name")?;
            if !joints.contains_key(joint_name) {
                return Err(self.error(joint, node, &format!("unknown joint '{joint_name}'")));
            }
            pairs.push((joint_name.to_owned(), Transmission { name: name.clone(), reduction, rotor_inertia }));
        }
        Ok(pairs)
    }

    /// Checks that the joints form one tree: each link has at most one parent joint, one link
    /// has none (the root), and every link hangs from the root.
    fn tree(
        &self,
        name: String,
        links: Vec<LinkElement<'a, 'input>>,
        joints: Vec<JointElement<'a, 'input>>,
        transmissions: HashMap<String, Transmission>,
    ) -> Result<Description<'a, 'input>, Error> {
        let robot = self.document.root_element();
        let mut parent_joint: Vec<Option<usize>> = vec![None; links.len()];
        let mut child_joints = vec![Vec::new(); links.len()];
        for (index, joint) in joints.iter().enumerate() {
            if let Some(other) = parent_joint[joint.child] {
                let message = format!(
                    "link '{}' already has the parent joint '{}' (line {}): a link has one parent",
                    links[joint.child].name,
                    joints[other].name,
                    self.line(joints[other].node)
                );
                return Err(self.error(joint.node, joint.node, &message));
            }
            parent_joint[joint.child] = Some(index);
            child_joints[joint.parent].push(index);
        }
        let roots: Vec<usize> = (0..links.len()).filter(|&link| parent_joint[link].is_none()).collect();
        let root = match roots.as_slice() {
            [root] => *root,
            [] => {
                return Err(self.error(
                    robot,
                    robot,
                    "no root link (every link has a parent): the joints form a cycle",
                ));
            }
            [_, second, ..] => {
                let names: Vec<String> = roots.iter().map(|&l| format!("'{}'", links[l].name)).collect();
                let message = format!("several root links, {}: the links must form one tree", names.join(", "));
                return Err(self.error(links[*second].node, robot, &message));
            }
        };
        let mut reached = vec![false; links.len()];
        let mut stack = vec![root];
        while let Some(link) = stack.pop() {
            reached[link] = true;
            stack.extend(child_joints[link].iter().map(|&joint| joints[joint].child));
        }
        if let Some(link) = reached.iter().position(|&r| !r) {
            let message = format!("not connected to the root link '{}': the joints form a cycle", links[root].name);
            return Err(self.error(links[link].node, links[link].node, &message));
        }
        Ok(Description { name, links, joints, transmissions, parent_joint, child_joints, root })
    }
}

/// What a link contributes to its chain body: the body (−1 for the base) and the link's pose in
/// the body's frame.
#[derive(Debug, Clone, Copy)]
struct Placement {
    body: Option<usize>,
    pose: Pose<f64>,
}

/// The inertia of a body under construction: mass, first moment and rotational inertia about the
/// body origin, in body axes, which simply add up.
#[derive(Debug, Clone, Copy)]
struct Accumulated {
    mass: f64,
    first_moment: Vector3<f64>,
    rotational: Matrix3<f64>,
}

impl Accumulated {
    fn add(&mut self, inertial: &Inertial, pose: &Pose<f64>) {
        let center = pose.translation + pose.rotation * inertial.center;
        let about_center = pose.rotation * inertial.inertia * pose.rotation.transpose();
        let c = cross(&center);
        self.mass += inertial.mass;
        self.first_moment += center * inertial.mass;
        self.rotational += about_center - c * c * inertial.mass;
    }

    fn body(&self) -> Body {
        if self.mass <= 0.0 {
            return Body { mass: self.mass, center_of_mass: Vector3::zeros(), inertia: self.rotational };
        }
        let center = self.first_moment / self.mass;
        let c = cross(&center);
        Body { mass: self.mass, center_of_mass: center, inertia: self.rotational + c * c * self.mass }
    }
}

fn cross(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v[2], v[1], v[2], 0.0, -v[0], -v[1], v[0], 0.0)
}

impl<'a, 'input> Description<'a, 'input> {
    fn link_named(&self, name: &str) -> Option<usize> {
        self.links.iter().position(|link| link.name == name)
    }

    /// The joints from the root to `link`, root first.
    fn path_to(&self, link: usize) -> Vec<usize> {
        let mut path = Vec::new();
        let mut current = link;
        while let Some(joint) = self.parent_joint[current] {
            path.push(joint);
            current = self.joints[joint].parent;
        }
        path.reverse();
        path
    }

    fn has_movable_below(&self, link: usize) -> bool {
        self.child_joints[link]
            .iter()
            .any(|&j| self.joints[j].kind.is_some() || self.has_movable_below(self.joints[j].child))
    }

    /// The tip link: the option's, or the end of the unique chain of movable joints.
    fn tip(&self, reader: &Reader, options: &Options) -> Result<usize, Error> {
        let robot = reader.document.root_element();
        if let Some(name) = &options.tip_link {
            return self.link_named(name).ok_or_else(|| {
                reader.error(robot, robot, &format!("the tip link '{name}' is not a link of this robot"))
            });
        }
        let ends: Vec<&JointElement> =
            self.joints.iter().filter(|joint| joint.kind.is_some() && !self.has_movable_below(joint.child)).collect();
        match ends.as_slice() {
            [end] => Ok(end.child),
            [] => Err(reader.error(robot, robot, "no movable joint")),
            _ => {
                let names: Vec<String> = ends
                    .iter()
                    .map(|joint| format!("'{}' (line {})", self.links[joint.child].name, reader.line(joint.node)))
                    .collect();
                let message = format!(
                    "the movable joints form several chains, ending at {}: choose the tip link",
                    names.join(", ")
                );
                Err(reader.error(robot, robot, &message))
            }
        }
    }

    /// The positions of the joints off the chain, checking the option's names.
    fn locked_positions(&self, reader: &Reader, options: &Options, on_chain: &[bool]) -> Result<Vec<f64>, Error> {
        let robot = reader.document.root_element();
        let mut positions = vec![0.0; self.joints.len()];
        for (name, position) in &options.locked {
            let Some(index) = self.joints.iter().position(|joint| &joint.name == name) else {
                return Err(reader.error(
                    robot,
                    robot,
                    &format!("the locked joint '{name}' is not a joint of this robot"),
                ));
            };
            let node = self.joints[index].node;
            if self.joints[index].kind.is_none() {
                return Err(reader.error(node, node, "a fixed joint cannot be locked"));
            }
            if on_chain[index] {
                return Err(reader.error(node, node, "on the chain to the tip: it cannot be locked"));
            }
            if !position.is_finite() {
                return Err(reader.error(node, node, &format!("locked at {position}: must be finite")));
            }
            positions[index] = *position;
        }
        Ok(positions)
    }

    fn chain(&self, reader: &Reader, options: &Options) -> Result<Robot, Error> {
        let robot = reader.document.root_element();
        let tip = self.tip(reader, options)?;
        let path = self.path_to(tip);
        let mut on_chain = vec![false; self.joints.len()];
        for &joint in &path {
            on_chain[joint] = self.joints[joint].kind.is_some();
        }
        let movable: Vec<usize> = path.iter().copied().filter(|&joint| on_chain[joint]).collect();
        if movable.is_empty() {
            let message =
                format!("no movable joint between '{}' and '{}'", self.links[self.root].name, self.links[tip].name);
            return Err(reader.error(robot, robot, &message));
        }
        let positions = self.locked_positions(reader, options, &on_chain)?;
        let body_of_joint: HashMap<usize, usize> =
            movable.iter().enumerate().map(|(body, &joint)| (joint, body)).collect();
        // Walk the tree from the root: a chain joint starts a new body; any other joint keeps
        // the parent's body and moves the child frame by its (fixed or locked) placement.
        let mut placements = vec![Placement { body: None, pose: Pose::identity() }; self.links.len()];
        let mut origins = vec![Pose::identity(); movable.len()];
        let mut stack = vec![self.root];
        while let Some(link) = stack.pop() {
            let here = placements[link];
            for &index in &self.child_joints[link] {
                let joint = &self.joints[index];
                placements[joint.child] = match body_of_joint.get(&index) {
                    Some(&body) => {
                        origins[body] = here.pose.compose(&joint.origin);
                        Placement { body: Some(body), pose: Pose::identity() }
                    }
                    None => {
                        let placement = joint_placement(&joint.origin, joint.kind, &joint.axis, positions[index]);
                        Placement { body: here.body, pose: here.pose.compose(&placement) }
                    }
                };
                stack.push(joint.child);
            }
        }
        let zero = Accumulated { mass: 0.0, first_moment: Vector3::zeros(), rotational: Matrix3::zeros() };
        let mut bodies = vec![zero; movable.len()];
        for (link, placement) in self.links.iter().zip(&placements) {
            if let (Some(body), Some(inertial)) = (placement.body, &link.inertial) {
                bodies[body].add(inertial, &placement.pose);
            }
        }
        let mut joints = Vec::with_capacity(movable.len());
        for (body, &index) in movable.iter().enumerate() {
            let element = &self.joints[index];
            let merged = bodies[body].body();
            super::validate_body(&merged).map_err(|message| {
                let link = &self.links[element.child].name;
                reader.error(
                    element.node,
                    element.node,
                    &format!("the body it moves (link '{link}' and the links fixed to it): {message}"),
                )
            })?;
            let kind = element.kind.unwrap_or(JointKind::Revolute);
            joints.push(Joint {
                name: element.name.clone(),
                kind,
                axis: element.axis,
                origin: origins[body],
                body: merged,
                limits: element.limits,
            });
        }
        let locked = (0..self.joints.len())
            .filter(|&j| self.joints[j].kind.is_some() && !on_chain[j])
            .map(|j| (self.joints[j].name.clone(), positions[j]))
            .collect();
        Ok(Robot {
            name: self.name.clone(),
            root_link: self.links[self.root].name.clone(),
            tip_link: self.links[tip].name.clone(),
            transmissions: movable.iter().map(|&j| self.transmissions.get(&self.joints[j].name).cloned()).collect(),
            joints,
            tip: placements[tip].pose,
            locked,
        })
    }
}
