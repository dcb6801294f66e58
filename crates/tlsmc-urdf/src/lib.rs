//! tlsmc-urdf: reads a URDF robot description and returns the serial chain between two links as
//! tlsmc-core's [`ChainSpec`], ready for [`Arm`].
//!
//! Only kinematics, mass properties, limits and joint friction are read; meshes, visuals and
//! collisions are ignored. Fixed joints are merged into the body they hang from. Joints off the
//! chosen chain (gripper fingers, say) are locked at a position (default 0) and their bodies
//! lumped into the chain body they hang from, as Pinocchio's reduced models do, so the hand's
//! mass is kept. Floating and planar joints, and mimic joints on the chain, are refused.

use std::collections::HashMap;
use std::path::Path;

use nalgebra::{Matrix3, Rotation3, Unit, Vector3};
use tlsmc_core::rbd::{ChainSpec, Inertia, JointKind, JointSpec, Placement};
use tlsmc_core::{Arm, ArmOptions};

/// Which chain of the description to take, and how to hold the joints off it.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Options {
    /// The fixed base link. Default: the root of the tree.
    pub base: Option<String>,
    /// The last link of the chain. Default: the child of the last moving joint, when the moving
    /// joints below `base` form a single path (a tree with a gripper needs `tip`).
    pub tip: Option<String>,
    /// Joints held at a position (rad or m). Off-chain joints not named here are held at 0 (a
    /// mimic joint at `multiplier·q + offset` of the joint it follows); chain joints named here
    /// become fixed.
    pub locked: Vec<(String, f64)>,
    /// Refuse chains with more moving joints than this (the build's largest arm).
    pub max_joints: Option<usize>,
}

/// What went wrong, naming the file, the element and the rule.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum UrdfError {
    #[error("{file}: cannot read: {source}")]
    Io { file: String, source: std::io::Error },
    #[error("{file}: not well-formed XML: {message}")]
    Xml { file: String, message: String },
    /// A rule of URDF or of the chain broken by one element (`element` names it, with its line).
    #[error("{file}: {element}: {rule}")]
    Invalid { file: String, element: String, rule: String },
}

/// Reads `path` and returns the chain that `options` selects.
pub fn load(path: impl AsRef<Path>, options: &Options) -> Result<ChainSpec, UrdfError> {
    let path = path.as_ref();
    let file = path.display().to_string();
    let xml = std::fs::read_to_string(path).map_err(|source| UrdfError::Io {
        file: file.clone(),
        source,
    })?;
    parse_str(&xml, &file, options)
}

/// Parses URDF text; `source_name` (a file name) is used in errors only.
pub fn parse_str(xml: &str, source_name: &str, options: &Options) -> Result<ChainSpec, UrdfError> {
    let doc = roxmltree::Document::parse(xml).map_err(|e| UrdfError::Xml {
        file: source_name.to_owned(),
        message: e.to_string(),
    })?;
    let cx = Cx {
        file: source_name,
        doc: &doc,
    };
    let robot = read_robot(&cx)?;
    robot.chain(&cx, options)
}

/// Builds an [`Arm`] from a chain, with core errors re-worded to name the joint rather than
/// its index.
pub fn arm<const N: usize>(spec: &ChainSpec, source_name: &str, options: ArmOptions) -> Result<Arm<N>, UrdfError> {
    Arm::new(spec, options).map_err(|e| {
        let (element, rule) = match e {
            tlsmc_core::Error::InvalidModel { joint, name, value, rule } => (
                spec.joints
                    .get(joint)
                    .map_or_else(|| format!("joint {joint}"), |j| format!("joint `{}`", j.name)),
                format!("`{name}` = {value}: {rule}"),
            ),
            tlsmc_core::Error::JointCount { expected, got } => (
                "chain".to_owned(),
                format!(
                    "has {got} moving joints ({}); this arm is built for {expected}",
                    spec.joint_names().join(", ")
                ),
            ),
            other => ("options".to_owned(), other.to_string()),
        };
        UrdfError::Invalid {
            file: source_name.to_owned(),
            element,
            rule,
        }
    })
}

/// The document and its name, for errors.
struct Cx<'a, 'i> {
    file: &'a str,
    doc: &'a roxmltree::Document<'i>,
}

impl Cx<'_, '_> {
    fn err(&self, element: impl Into<String>, rule: impl Into<String>) -> UrdfError {
        UrdfError::Invalid {
            file: self.file.to_owned(),
            element: element.into(),
            rule: rule.into(),
        }
    }

    /// `<tag name="…">` (line n).
    fn describe(&self, node: roxmltree::Node<'_, '_>) -> String {
        let line = self.doc.text_pos_at(node.range().start).row;
        match node.attribute("name") {
            Some(name) => format!("{} `{name}` (line {line})", node.tag_name().name()),
            None => format!("<{}> (line {line})", node.tag_name().name()),
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Kind {
    Revolute,
    Continuous,
    Prismatic,
    Fixed,
}

struct Mimic {
    joint: String,
    multiplier: f64,
    offset: f64,
}

struct UJoint {
    name: String,
    what: String,
    kind: Kind,
    parent: String,
    child: String,
    origin: Placement,
    axis: Vector3<f64>,
    lower: f64,
    upper: f64,
    effort: f64,
    velocity: f64,
    damping: f64,
    friction: f64,
    mimic: Option<Mimic>,
}

struct Robot {
    /// Link name → its mass properties (massless without `<inertial>`), in document order.
    links: Vec<(String, Inertia)>,
    joints: Vec<UJoint>,
}

fn child<'a, 'i>(node: roxmltree::Node<'a, 'i>, tag: &str) -> Option<roxmltree::Node<'a, 'i>> {
    node.children().find(|c| c.is_element() && c.has_tag_name(tag))
}

fn numbers<const K: usize>(cx: &Cx, node: roxmltree::Node, attr: &str, default: [f64; K]) -> Result<[f64; K], UrdfError> {
    let Some(text) = node.attribute(attr) else {
        return Ok(default);
    };
    let values: Vec<f64> = text
        .split_whitespace()
        .map(str::parse::<f64>)
        .collect::<Result<_, _>>()
        .map_err(|_| cx.err(cx.describe(node), format!("`{attr}` = \"{text}\": must be {K} numbers")))?;
    let arr: [f64; K] = values
        .try_into()
        .map_err(|_| cx.err(cx.describe(node), format!("`{attr}` = \"{text}\": must be {K} numbers")))?;
    if arr.iter().any(|v| !v.is_finite()) {
        return Err(cx.err(cx.describe(node), format!("`{attr}` = \"{text}\": must be finite")));
    }
    Ok(arr)
}

fn number(cx: &Cx, node: roxmltree::Node, attr: &str, default: Option<f64>) -> Result<f64, UrdfError> {
    match node.attribute(attr) {
        None => default.ok_or_else(|| cx.err(cx.describe(node), format!("`{attr}` is required"))),
        Some(text) => text
            .trim()
            .parse::<f64>()
            .ok()
            .filter(|v| !v.is_nan())
            .ok_or_else(|| cx.err(cx.describe(node), format!("`{attr}` = \"{text}\": must be a number"))),
    }
}

fn origin(cx: &Cx, parent: roxmltree::Node) -> Result<Placement, UrdfError> {
    match child(parent, "origin") {
        None => Ok(Placement::IDENTITY),
        Some(o) => Ok(Placement::from_xyz_rpy(
            numbers(cx, o, "xyz", [0.0; 3])?,
            numbers(cx, o, "rpy", [0.0; 3])?,
        )),
    }
}

fn read_inertial(cx: &Cx, link: roxmltree::Node) -> Result<Inertia, UrdfError> {
    let Some(inertial) = child(link, "inertial") else {
        return Ok(Inertia::ZERO);
    };
    let what = cx.describe(link);
    let frame = origin(cx, inertial)?;
    let mass_node = child(inertial, "mass").ok_or_else(|| cx.err(&what, "<inertial> needs <mass>"))?;
    let mass = number(cx, mass_node, "value", None)?;
    // Zero is allowed: the published UR5, Panda and iiwa files give massless links that way.
    if !(mass.is_finite() && mass >= 0.0) {
        return Err(cx.err(&what, format!("mass = {mass}: must be finite and ≥ 0")));
    }
    let i = child(inertial, "inertia").ok_or_else(|| cx.err(&what, "<inertial> needs <inertia>"))?;
    let get = |a: &str| number(cx, i, a, None);
    let (ixx, ixy, ixz, iyy, iyz, izz) = (get("ixx")?, get("ixy")?, get("ixz")?, get("iyy")?, get("iyz")?, get("izz")?);
    let tensor = Matrix3::new(ixx, ixy, ixz, ixy, iyy, iyz, ixz, iyz, izz);
    if tensor.iter().any(|v| !v.is_finite()) {
        return Err(cx.err(&what, "inertia: every entry must be finite"));
    }
    let min_eig = tensor.symmetric_eigenvalues().min();
    if min_eig < -1e-12 * tensor.amax() {
        return Err(cx.err(
            &what,
            format!("inertia is not positive semi-definite (smallest eigenvalue {min_eig:e}); zero is allowed for a point mass"),
        ));
    }
    // The inertial frame's axes may be turned: I_link = R I Rᵀ, com at the frame's origin.
    Ok(Inertia {
        mass,
        com: Vector3::zeros(),
        inertia: tensor,
    }
    .placed(&frame))
}

fn read_joint(cx: &Cx, j: roxmltree::Node) -> Result<UJoint, UrdfError> {
    let what = cx.describe(j);
    let name = j
        .attribute("name")
        .ok_or_else(|| cx.err(&what, "a joint needs a `name`"))?
        .to_owned();
    let ty = j.attribute("type").unwrap_or("");
    let kind = match ty {
        "revolute" => Kind::Revolute,
        "continuous" => Kind::Continuous,
        "prismatic" => Kind::Prismatic,
        "fixed" => Kind::Fixed,
        "floating" | "planar" => {
            return Err(cx.err(
                &what,
                format!("type \"{ty}\" is not supported: only a fixed-base serial chain (revolute, continuous, prismatic, fixed)"),
            ));
        }
        _ => {
            return Err(cx.err(
                &what,
                format!("unknown joint type \"{ty}\" (revolute, continuous, prismatic or fixed)"),
            ))
        }
    };
    let link_of = |tag: &str| -> Result<String, UrdfError> {
        child(j, tag)
            .and_then(|n| n.attribute("link"))
            .map(str::to_owned)
            .ok_or_else(|| cx.err(&what, format!("needs <{tag} link=\"…\"/>")))
    };
    let (parent, child_link) = (link_of("parent")?, link_of("child")?);
    let axis = match child(j, "axis") {
        None => Vector3::x(),
        Some(a) => Vector3::from(numbers(cx, a, "xyz", [1.0, 0.0, 0.0])?),
    };
    if kind != Kind::Fixed && axis.norm() < 1e-12 {
        return Err(cx.err(&what, "axis must not be zero"));
    }
    let (mut lower, mut upper, mut effort, mut velocity) = (f64::NEG_INFINITY, f64::INFINITY, f64::INFINITY, f64::INFINITY);
    match (child(j, "limit"), kind) {
        (None, Kind::Revolute | Kind::Prismatic) => return Err(cx.err(&what, format!("a {ty} joint needs <limit>"))),
        (Some(l), Kind::Revolute | Kind::Prismatic | Kind::Continuous) => {
            effort = number(cx, l, "effort", None)?;
            velocity = number(cx, l, "velocity", None)?;
            if kind != Kind::Continuous {
                lower = number(cx, l, "lower", Some(0.0))?;
                upper = number(cx, l, "upper", Some(0.0))?;
                if lower > upper {
                    return Err(cx.err(&what, format!("limit lower = {lower} > upper = {upper}")));
                }
            }
        }
        _ => {}
    }
    let (mut damping, mut friction) = (0.0, 0.0);
    if let Some(d) = child(j, "dynamics") {
        damping = number(cx, d, "damping", Some(0.0))?;
        friction = number(cx, d, "friction", Some(0.0))?;
    }
    let mimic = match child(j, "mimic") {
        None => None,
        Some(m) => Some(Mimic {
            joint: m
                .attribute("joint")
                .ok_or_else(|| cx.err(&what, "<mimic> needs `joint`"))?
                .to_owned(),
            multiplier: number(cx, m, "multiplier", Some(1.0))?,
            offset: number(cx, m, "offset", Some(0.0))?,
        }),
    };
    Ok(UJoint {
        name,
        what,
        kind,
        parent,
        child: child_link,
        origin: origin(cx, j)?,
        axis,
        lower,
        upper,
        effort,
        velocity,
        damping,
        friction,
        mimic,
    })
}

fn read_robot(cx: &Cx) -> Result<Robot, UrdfError> {
    let root = cx.doc.root_element();
    if !root.has_tag_name("robot") {
        return Err(cx.err(cx.describe(root), "the root element must be <robot>"));
    }
    let mut links = Vec::new();
    let mut joints = Vec::new();
    for node in root.children().filter(roxmltree::Node::is_element) {
        match node.tag_name().name() {
            "link" => {
                let name = node
                    .attribute("name")
                    .ok_or_else(|| cx.err(cx.describe(node), "a link needs a `name`"))?;
                links.push((name.to_owned(), read_inertial(cx, node)?));
            }
            "joint" => joints.push(read_joint(cx, node)?),
            _ => {}
        }
    }
    Ok(Robot { links, joints })
}

/// The frame change of a joint held at `q`: origin, then the motion.
fn held(j: &UJoint, q: f64) -> Placement {
    let axis = Unit::new_normalize(j.axis);
    let motion = match j.kind {
        Kind::Fixed => Placement::IDENTITY,
        Kind::Revolute | Kind::Continuous => Placement::new(*Rotation3::from_axis_angle(&axis, q).matrix(), Vector3::zeros()),
        Kind::Prismatic => Placement::new(Matrix3::identity(), axis.into_inner() * q),
    };
    j.origin.then(&motion)
}

/// The robot seen from one choice of locked joints and chain.
struct Walk<'r, 'c, 'a, 'i> {
    robot: &'r Robot,
    cx: &'c Cx<'a, 'i>,
    locked: HashMap<&'r str, f64>,
    joint_index: HashMap<&'r str, usize>,
    children: HashMap<&'r str, Vec<usize>>,
    /// Joints from base to tip (empty until the chain is chosen).
    path: Vec<usize>,
}

impl Walk<'_, '_, '_, '_> {
    /// A joint that is neither fixed nor locked.
    fn moving(&self, k: usize) -> bool {
        let j = &self.robot.joints[k];
        j.kind != Kind::Fixed && !self.locked.contains_key(j.name.as_str())
    }

    fn children(&self, link: &str) -> &[usize] {
        self.children.get(link).map_or(&[], Vec::as_slice)
    }

    /// Does the subtree below `link` hold a moving joint?
    fn has_moving_below(&self, link: &str) -> bool {
        self.children(link)
            .iter()
            .any(|&k| self.moving(k) || self.has_moving_below(&self.robot.joints[k].child))
    }

    /// The child of the last moving joint below `base`, when the moving joints form one path.
    fn default_tip(&self, base: &str) -> Result<String, UrdfError> {
        let mut at = base.to_owned();
        let mut tip = None;
        loop {
            let branches: Vec<usize> = self
                .children(&at)
                .iter()
                .copied()
                .filter(|&k| self.moving(k) || self.has_moving_below(&self.robot.joints[k].child))
                .collect();
            match branches.as_slice() {
                [] => break,
                [k] => {
                    let j = &self.robot.joints[*k];
                    if self.moving(*k) {
                        tip = Some(j.child.clone());
                    }
                    at.clone_from(&j.child);
                }
                many => {
                    let names: Vec<&str> = many.iter().map(|&k| self.robot.joints[k].name.as_str()).collect();
                    return Err(self.cx.err(
                        format!("link `{at}`"),
                        format!(
                            "the tree branches here (joints {}): give `tip` to choose the chain",
                            names.join(", ")
                        ),
                    ));
                }
            }
        }
        tip.ok_or_else(|| self.cx.err(format!("base link `{base}`"), "has no moving joint below it"))
    }

    /// Where a fixed, locked or off-chain joint is held: its locked position, else a mimic
    /// joint follows the (held) joint it mimics, else 0.
    fn hold(&self, k: usize) -> Result<f64, UrdfError> {
        let j = &self.robot.joints[k];
        if j.kind == Kind::Fixed {
            return Ok(0.0);
        }
        if let Some(q) = self.locked.get(j.name.as_str()) {
            return Ok(*q);
        }
        let Some(m) = &j.mimic else { return Ok(0.0) };
        let Some(&master) = self.joint_index.get(m.joint.as_str()) else {
            return Err(self
                .cx
                .err(&j.what, format!("mimics `{}`, which is not a joint of this robot", m.joint)));
        };
        if self.path.contains(&master) && self.moving(master) {
            return Err(self.cx.err(
                &j.what,
                format!("mimics chain joint `{}`: mimic joints are not supported (lock it)", m.joint),
            ));
        }
        let q = self.locked.get(m.joint.as_str()).copied().unwrap_or(0.0);
        Ok(m.multiplier * q + m.offset)
    }

    /// The mass of `link` and of everything held to it, in `link`'s frame; the chain's next
    /// moving joint and what it carries are left out.
    fn lump(&self, link: &str) -> Result<Inertia, UrdfError> {
        let mut total = self.robot.links.iter().find(|(n, _)| n == link).map_or(Inertia::ZERO, |(_, i)| *i);
        for &k in self.children(link) {
            if self.path.contains(&k) && self.moving(k) {
                continue;
            }
            let j = &self.robot.joints[k];
            let sub = self.lump(&j.child)?;
            total = total.join(&sub.placed(&held(j, self.hold(k)?)));
        }
        Ok(total)
    }
}

impl Walk<'_, '_, '_, '_> {
    /// The chain's joint specs, base to tip, from the chosen path.
    fn build(&self) -> Result<ChainSpec, UrdfError> {
        let mut joints = Vec::with_capacity(self.path.len());
        // The current body's frame (the base, then each moving joint's child) to where we are.
        let mut placement = Placement::IDENTITY;
        for &k in &self.path {
            let j = &self.robot.joints[k];
            if self.moving(k) {
                joints.push(JointSpec {
                    name: j.name.clone(),
                    kind: if j.kind == Kind::Prismatic {
                        JointKind::Prismatic
                    } else {
                        JointKind::Revolute
                    },
                    axis: j.axis,
                    placement: placement.then(&j.origin),
                    body: self.lump(&j.child)?,
                    damping: j.damping,
                    friction: j.friction,
                    effort: j.effort,
                    lower: j.lower,
                    upper: j.upper,
                    velocity: j.velocity,
                });
                placement = Placement::IDENTITY;
            } else {
                placement = placement.then(&held(j, self.hold(k)?));
            }
        }
        Ok(ChainSpec { joints, tip: placement })
    }
}

/// The rules a moving chain joint must keep beyond URDF's own.
fn check_chain_joint(cx: &Cx, j: &UJoint) -> Result<(), UrdfError> {
    if let Some(m) = &j.mimic {
        return Err(cx.err(
            &j.what,
            format!(
                "mimics `{}`: mimic joints on the chain are not supported (lock it or choose another tip)",
                m.joint
            ),
        ));
    }
    let bad = |what: &str, v: f64| cx.err(&j.what, format!("{what} = {v}: must be finite and ≥ 0"));
    if !(j.damping.is_finite() && j.damping >= 0.0) {
        return Err(bad("dynamics damping", j.damping));
    }
    if !(j.friction.is_finite() && j.friction >= 0.0) {
        return Err(bad("dynamics friction", j.friction));
    }
    if j.effort.is_nan() || j.effort <= 0.0 {
        return Err(cx.err(&j.what, format!("limit effort = {}: must be > 0", j.effort)));
    }
    if j.velocity.is_nan() || j.velocity <= 0.0 {
        return Err(cx.err(&j.what, format!("limit velocity = {}: must be > 0", j.velocity)));
    }
    Ok(())
}

impl Robot {
    /// Every link hangs from the root (a cycle of joints would leave some unreached).
    fn check_reachable(
        &self,
        cx: &Cx,
        root: &str,
        parent_joint: &HashMap<&str, usize>,
        children: &HashMap<&str, Vec<usize>>,
    ) -> Result<(), UrdfError> {
        let mut reached = 0;
        let mut stack = vec![root];
        while let Some(l) = stack.pop() {
            reached += 1;
            stack.extend(children.get(l).into_iter().flatten().map(|&k| self.joints[k].child.as_str()));
        }
        if reached != self.links.len() {
            let lost = self.links.iter().map(|(n, _)| n.as_str()).find(|n| {
                let mut at = *n;
                let mut steps = 0;
                while let Some(&k) = parent_joint.get(at) {
                    at = self.joints[k].parent.as_str();
                    steps += 1;
                    if steps > self.joints.len() {
                        return true;
                    }
                }
                false
            });
            return Err(cx.err(format!("link `{}`", lost.unwrap_or("?")), "is on a cycle of joints: not a tree"));
        }
        Ok(())
    }

    /// The joints `options` locks, by name, checked.
    fn locked(&self, cx: &Cx, options: &Options, joint_index: &HashMap<&str, usize>) -> Result<HashMap<&str, f64>, UrdfError> {
        let mut locked: HashMap<&str, f64> = HashMap::new();
        for (name, q) in &options.locked {
            let Some(&k) = joint_index.get(name.as_str()) else {
                return Err(cx.err(format!("locked joint `{name}`"), "is not a joint of this robot"));
            };
            if !q.is_finite() {
                return Err(cx.err(&self.joints[k].what, format!("locked at {q}: must be finite")));
            }
            locked.insert(self.joints[k].name.as_str(), *q);
        }
        Ok(locked)
    }

    fn chain(&self, cx: &Cx, options: &Options) -> Result<ChainSpec, UrdfError> {
        let link_index: HashMap<&str, usize> = self.links.iter().enumerate().map(|(i, (n, _))| (n.as_str(), i)).collect();
        if link_index.len() != self.links.len() {
            let dup = self
                .links
                .iter()
                .find(|(n, _)| self.links.iter().filter(|(m, _)| m == n).count() > 1)
                .unwrap();
            return Err(cx.err(format!("link `{}`", dup.0), "is defined twice"));
        }
        let mut parent_joint: HashMap<&str, usize> = HashMap::new();
        let mut joint_index: HashMap<&str, usize> = HashMap::new();
        let mut children: HashMap<&str, Vec<usize>> = HashMap::new();
        for (k, j) in self.joints.iter().enumerate() {
            if joint_index.insert(j.name.as_str(), k).is_some() {
                return Err(cx.err(&j.what, "is defined twice"));
            }
            for l in [&j.parent, &j.child] {
                if !link_index.contains_key(l.as_str()) {
                    return Err(cx.err(&j.what, format!("names link `{l}`, which is not defined")));
                }
            }
            if let Some(prev) = parent_joint.insert(j.child.as_str(), k) {
                return Err(cx.err(
                    &j.what,
                    format!(
                        "link `{}` already has parent joint `{}`: not a tree",
                        j.child, self.joints[prev].name
                    ),
                ));
            }
            children.entry(j.parent.as_str()).or_default().push(k);
        }
        let roots: Vec<&str> = self
            .links
            .iter()
            .map(|(n, _)| n.as_str())
            .filter(|n| !parent_joint.contains_key(n))
            .collect();
        if roots.len() != 1 {
            return Err(cx.err(
                "robot",
                format!(
                    "must have exactly one root link (one without a parent joint), found: {}",
                    roots.join(", ")
                ),
            ));
        }
        self.check_reachable(cx, roots[0], &parent_joint, &children)?;
        let locked = self.locked(cx, options, &joint_index)?;
        let mut walk = Walk {
            robot: self,
            cx,
            locked,
            joint_index,
            children,
            path: Vec::new(),
        };

        let base = options.base.as_deref().unwrap_or(roots[0]);
        if !link_index.contains_key(base) {
            return Err(cx.err(format!("base link `{base}`"), "is not a link of this robot"));
        }
        let tip = match options.tip.as_deref() {
            Some(t) if !link_index.contains_key(t) => return Err(cx.err(format!("tip link `{t}`"), "is not a link of this robot")),
            Some(t) => t.to_owned(),
            None => walk.default_tip(base)?,
        };
        // The path tip → base by parent joints.
        let mut at = tip.as_str();
        while at != base {
            let Some(&k) = parent_joint.get(at) else {
                return Err(cx.err(format!("tip link `{tip}`"), format!("is not below base link `{base}`")));
            };
            walk.path.push(k);
            at = self.joints[k].parent.as_str();
        }
        walk.path.reverse();
        let on_path: Vec<usize> = walk.path.iter().copied().filter(|&k| walk.moving(k)).collect();
        if on_path.is_empty() {
            return Err(cx.err("chain", format!("no moving joint between base `{base}` and tip `{tip}`")));
        }
        if let Some(max) = options.max_joints {
            if on_path.len() > max {
                let names: Vec<&str> = on_path.iter().map(|&k| self.joints[k].name.as_str()).collect();
                return Err(cx.err(
                    "chain",
                    format!(
                        "{} moving joints ({}) are more than this build supports ({max})",
                        on_path.len(),
                        names.join(", ")
                    ),
                ));
            }
        }
        for &k in &on_path {
            check_chain_joint(cx, &self.joints[k])?;
        }

        walk.build()
    }
}
