//! tlsmc-urdf: reads a URDF robot description and returns the serial chain between two links as
//! tlsmc-core's [`ChainSpec`], ready for [`Arm`].
//!
//! Only kinematics, mass properties, limits and joint friction are read; meshes, visuals and
//! collisions are ignored. Fixed joints are merged into the body they hang from. Joints off the
//! chosen chain (gripper fingers, say) are locked at a position (default 0) and their bodies
//! lumped into the chain body they hang from, as Pinocchio's reduced models do, so the hand's
//! mass is kept. Floating and planar joints, and mimic joints on the chain, are refused.
//!
//! Input is bounded before it is worked on: a regular file of at most [`MAX_BYTES`] (a FIFO or a
//! device is refused without blocking), at most [`MAX_ELEMENTS`] links and as many joints, and
//! every pass over the tree is iterative and linear in its size, so no file can exhaust the stack
//! or run for minutes.

use std::borrow::Cow;
use std::collections::HashMap;
use std::io::Read;
use std::path::Path;

use nalgebra::{Matrix3, Rotation3, Unit, Vector3};
use tlsmc_core::error::{Num, PARAM_MAX};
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

/// The largest URDF read (bytes). The published UR5, Panda and iiwa files are under 9 kB, and
/// descriptions of whole humanoids with comments a few hundred kB.
pub const MAX_BYTES: usize = 8 << 20;
/// The most `<link>` elements, and the most `<joint>` elements, a URDF may have (the largest
/// published robots have about a hundred of each).
pub const MAX_ELEMENTS: usize = 4096;
/// The most XML nodes (elements, text, comments) the parser builds, so that a file within
/// [`MAX_BYTES`] of empty elements cannot make it allocate gigabytes.
const MAX_NODES: u32 = 1 << 20;
/// The most characters of a name or attribute echoed in an error.
const SHOWN: usize = 64;

/// The most characters of a file's path shown in an error (a path is worth more of them).
const SHOWN_PATH: usize = 1024;

/// `s` as an error shows it: in full when short, else its start and its length.
fn shown(s: &str) -> Cow<'_, str> {
    clip(s, SHOWN)
}

fn clip(s: &str, most: usize) -> Cow<'_, str> {
    match s.char_indices().nth(most) {
        None => Cow::Borrowed(s),
        Some((end, _)) => Cow::Owned(format!("{}… ({} bytes)", &s[..end], s.len())),
    }
}

/// Reads `path` and returns the chain that `options` selects. Only a regular file of at most
/// [`MAX_BYTES`] is read; anything else is refused before it is read, without blocking.
pub fn load(path: impl AsRef<Path>, options: &Options) -> Result<ChainSpec, UrdfError> {
    let path = path.as_ref();
    let file = clip(&path.display().to_string(), SHOWN_PATH).into_owned();
    let io = |source| UrdfError::Io {
        file: file.clone(),
        source,
    };
    let xml = read_bounded(path).map_err(io)?;
    parse_str(&xml, &file, options)
}

/// The text of a regular file of at most [`MAX_BYTES`]. Opened non-blocking, so that a FIFO put
/// in the file's place after the check cannot hang the caller either.
fn read_bounded(path: &Path) -> std::io::Result<String> {
    use std::io::{Error, ErrorKind};
    #[cfg(target_os = "linux")]
    let open = {
        use std::os::unix::fs::OpenOptionsExt;
        // O_NONBLOCK (Linux's value): an open of a FIFO with no writer returns at once.
        std::fs::OpenOptions::new().read(true).custom_flags(0o4000).open(path)
    };
    #[cfg(not(target_os = "linux"))]
    let open = {
        // Elsewhere the check comes first (a FIFO swapped in after it would still block).
        regular(&std::fs::metadata(path)?)?;
        std::fs::File::open(path)
    };
    let f = open?;
    let meta = f.metadata()?;
    regular(&meta)?;
    if meta.len() > MAX_BYTES as u64 {
        return Err(Error::new(
            ErrorKind::InvalidInput,
            format!("is {} bytes: a URDF may have at most {MAX_BYTES}", meta.len()),
        ));
    }
    let mut text = String::new();
    // A file that grows while it is read is cut one byte past the limit and refused below.
    f.take(MAX_BYTES as u64 + 1).read_to_string(&mut text)?;
    if text.len() > MAX_BYTES {
        return Err(Error::new(
            ErrorKind::InvalidInput,
            format!("has more than {MAX_BYTES} bytes: a URDF may have at most {MAX_BYTES}"),
        ));
    }
    Ok(text)
}

/// Refuses what is not a regular file: a folder, a FIFO (it would block), a device (`/dev/zero`
/// never ends).
fn regular(meta: &std::fs::Metadata) -> std::io::Result<()> {
    if meta.is_file() {
        return Ok(());
    }
    let what = if meta.is_dir() {
        "a directory"
    } else {
        "not a regular file (a FIFO, socket or device)"
    };
    Err(std::io::Error::new(
        std::io::ErrorKind::InvalidInput,
        format!("is {what}: a URDF must be a regular file"),
    ))
}

/// Parses URDF text; `source_name` (a file name) is used in errors only.
pub fn parse_str(xml: &str, source_name: &str, options: &Options) -> Result<ChainSpec, UrdfError> {
    let xml_err = |message: String| UrdfError::Xml {
        file: source_name.to_owned(),
        message,
    };
    if xml.len() > MAX_BYTES {
        return Err(xml_err(format!("{} bytes: a URDF may have at most {MAX_BYTES}", xml.len())));
    }
    let parsing = roxmltree::ParsingOptions {
        nodes_limit: MAX_NODES,
        ..roxmltree::ParsingOptions::default()
    };
    let doc = roxmltree::Document::parse_with_options(xml, parsing).map_err(|e| match e {
        roxmltree::Error::NodesLimitReached => xml_err(format!("more than {MAX_NODES} XML nodes: a URDF may have at most that many")),
        e => xml_err(e.to_string()),
    })?;
    let cx = Cx {
        file: source_name,
        doc: &doc,
        lines: line_starts(xml),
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
                format!("`{name}` = {}: {rule}", Num(value)),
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
    /// The byte offset where each line after the first starts, so that a line number costs a
    /// binary search (roxmltree's `text_pos_at` scans from the start: quadratic over a file).
    lines: Vec<usize>,
}

fn line_starts(xml: &str) -> Vec<usize> {
    xml.bytes().enumerate().filter(|&(_, b)| b == b'\n').map(|(i, _)| i + 1).collect()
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
        let line = self.lines.partition_point(|&start| start <= node.range().start) + 1;
        let tag = shown(node.tag_name().name());
        match node.attribute("name") {
            Some(name) => format!("{tag} `{}` (line {line})", shown(name)),
            None => format!("<{tag}> (line {line})"),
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
        .map_err(|_| cx.err(cx.describe(node), format!("`{attr}` = \"{}\": must be {K} numbers", shown(text))))?;
    let arr: [f64; K] = values
        .try_into()
        .map_err(|_| cx.err(cx.describe(node), format!("`{attr}` = \"{}\": must be {K} numbers", shown(text))))?;
    if arr.iter().any(|v| !v.is_finite()) {
        return Err(cx.err(cx.describe(node), format!("`{attr}` = \"{}\": must be finite", shown(text))));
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
            .ok_or_else(|| cx.err(cx.describe(node), format!("`{attr}` = \"{}\": must be a number", shown(text)))),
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
    let body = Inertia {
        mass,
        com: Vector3::from(frame.translation),
        inertia: tensor,
    };
    // The core's rules of a physical body (its envelope, the triangle inequality), named here by
    // the link rather than later by the chain joint its mass is lumped into.
    tlsmc_core::rbd::model::check_inertia(0, &body).map_err(|e| match e {
        tlsmc_core::Error::InvalidModel { name, value, rule, .. } => {
            let name = name.trim_start_matches("body.");
            let name = if name == "com" { "inertial origin xyz" } else { name };
            cx.err(&what, format!("{name} = {}: {rule}", Num(value)))
        }
        other => cx.err(&what, other.to_string()),
    })?;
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
    let too_many = |node, what| cx.err(cx.describe(node), format!("a URDF may have at most {MAX_ELEMENTS} {what}s"));
    for node in root.children().filter(roxmltree::Node::is_element) {
        match node.tag_name().name() {
            "link" => {
                if links.len() == MAX_ELEMENTS {
                    return Err(too_many(node, "link"));
                }
                let name = node
                    .attribute("name")
                    .ok_or_else(|| cx.err(cx.describe(node), "a link needs a `name`"))?;
                links.push((name.to_owned(), read_inertial(cx, node)?));
            }
            "joint" => {
                if joints.len() == MAX_ELEMENTS {
                    return Err(too_many(node, "joint"));
                }
                joints.push(read_joint(cx, node)?);
            }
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

/// The robot seen from one choice of locked joints and chain, with links and joints by index.
struct Walk<'r, 'c, 'a, 'i> {
    robot: &'r Robot,
    cx: &'c Cx<'a, 'i>,
    locked: HashMap<&'r str, f64>,
    joint_index: HashMap<&'r str, usize>,
    /// Link → the joints it is the parent of, in document order.
    children: Vec<Vec<usize>>,
    /// Joint → its child link.
    child_of: Vec<usize>,
    /// Link → does the tree below it hold a moving joint?
    moving_below: Vec<bool>,
    /// Joints from base to tip (empty until the chain is chosen), and whether a joint is on it.
    path: Vec<usize>,
    on_path: Vec<bool>,
}

impl Walk<'_, '_, '_, '_> {
    /// A joint that is neither fixed nor locked.
    fn moving(&self, k: usize) -> bool {
        let j = &self.robot.joints[k];
        j.kind != Kind::Fixed && !self.locked.contains_key(j.name.as_str())
    }

    fn link_name(&self, l: usize) -> &str {
        &self.robot.links[l].0
    }

    /// Fills `moving_below` from the leaves up (`preorder` lists every link after its parent).
    fn mark_moving_below(&mut self, preorder: &[usize]) {
        for &l in preorder.iter().rev() {
            self.moving_below[l] = self.children[l]
                .iter()
                .any(|&k| self.moving(k) || self.moving_below[self.child_of[k]]);
        }
    }

    /// The child of the last moving joint below `base`, when the moving joints form one path.
    fn default_tip(&self, base: usize) -> Result<usize, UrdfError> {
        let mut at = base;
        let mut tip = None;
        loop {
            let branches: Vec<usize> = self.children[at]
                .iter()
                .copied()
                .filter(|&k| self.moving(k) || self.moving_below[self.child_of[k]])
                .collect();
            match branches.as_slice() {
                [] => break,
                [k] => {
                    if self.moving(*k) {
                        tip = Some(self.child_of[*k]);
                    }
                    at = self.child_of[*k];
                }
                many => {
                    let names: Vec<Cow<'_, str>> = many.iter().map(|&k| shown(&self.robot.joints[k].name)).collect();
                    return Err(self.cx.err(
                        format!("link `{}`", shown(self.link_name(at))),
                        format!(
                            "the tree branches here (joints {}): give `tip` to choose the chain",
                            names.join(", ")
                        ),
                    ));
                }
            }
        }
        tip.ok_or_else(|| {
            self.cx.err(
                format!("base link `{}`", shown(self.link_name(base))),
                "has no moving joint below it",
            )
        })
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
                .err(&j.what, format!("mimics `{}`, which is not a joint of this robot", shown(&m.joint))));
        };
        if self.on_path[master] && self.moving(master) {
            return Err(self.cx.err(
                &j.what,
                format!("mimics chain joint `{}`: mimic joints are not supported (lock it)", shown(&m.joint)),
            ));
        }
        let q = self.locked.get(m.joint.as_str()).copied().unwrap_or(0.0);
        Ok(m.multiplier * q + m.offset)
    }

    /// The mass of `link` and of everything held to it, in `link`'s frame; the chain's next
    /// moving joint and what it carries are left out. Iterative (a file may hang thousands of
    /// fixed joints in a row), in the order a recursion would join them.
    fn lump(&self, link: usize) -> Result<Inertia, UrdfError> {
        // Breadth first: each entry is (link, the joint holding it, where its children start);
        // the children of an entry are pushed together, so they are `start[i]..start[i + 1]`.
        let mut order: Vec<(usize, Option<usize>)> = vec![(link, None)];
        let mut start = Vec::new();
        let mut i = 0;
        while i < order.len() {
            start.push(order.len());
            for &k in &self.children[order[i].0] {
                if !(self.on_path[k] && self.moving(k)) {
                    order.push((self.child_of[k], Some(k)));
                }
            }
            i += 1;
        }
        start.push(order.len());
        let mut total: Vec<Inertia> = order.iter().map(|&(l, _)| self.robot.links[l].1).collect();
        // Children come after their parent, so from the back every child is complete.
        for i in (0..order.len()).rev() {
            let mut sum = total[i];
            for c in start[i]..start[i + 1] {
                let k = order[c].1.expect("a child entry has its joint");
                sum = sum.join(&total[c].placed(&held(&self.robot.joints[k], self.hold(k)?)));
            }
            total[i] = sum;
        }
        Ok(total[0])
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
                    body: self.lump(self.child_of[k])?,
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
                shown(&m.joint)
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
    for (what, v) in [("dynamics damping", j.damping), ("dynamics friction", j.friction)] {
        if v > PARAM_MAX {
            return Err(cx.err(
                &j.what,
                format!("{what} = {}: must be at most {PARAM_MAX:e}: beyond it the states overflow", Num(v)),
            ));
        }
    }
    if j.effort.is_nan() || j.effort <= 0.0 {
        return Err(cx.err(&j.what, format!("limit effort = {}: must be > 0", j.effort)));
    }
    if j.velocity.is_nan() || j.velocity <= 0.0 {
        return Err(cx.err(&j.what, format!("limit velocity = {}: must be > 0", j.velocity)));
    }
    Ok(())
}

/// The links and joints of a [`Robot`] by index.
struct Tree<'r> {
    link_index: HashMap<&'r str, usize>,
    /// Link → the joint it is the child of (`None` for the root).
    parent_joint: Vec<Option<usize>>,
    joint_index: HashMap<&'r str, usize>,
    /// Link → the joints it is the parent of, in document order.
    children: Vec<Vec<usize>>,
    /// Joint → its child link.
    child_of: Vec<usize>,
    root: usize,
}

impl Robot {
    /// Every link hangs from the root (a cycle of joints would leave some unreached); returns
    /// the links from the root down, each after its parent.
    fn preorder(
        &self,
        cx: &Cx,
        root: usize,
        parent_joint: &[Option<usize>],
        link_index: &HashMap<&str, usize>,
        w: &Walk,
    ) -> Result<Vec<usize>, UrdfError> {
        let mut order = Vec::with_capacity(self.links.len());
        let mut reached = vec![false; self.links.len()];
        let mut stack = vec![root];
        while let Some(l) = stack.pop() {
            reached[l] = true;
            order.push(l);
            stack.extend(w.children[l].iter().map(|&k| w.child_of[k]));
        }
        if let Some(lost) = reached.iter().position(|r| !r) {
            // Above an unreached link there is no root, so its parents lead round a cycle: the
            // first link met twice is on it.
            let mut seen = vec![false; self.links.len()];
            let mut at = lost;
            while !seen[at] {
                seen[at] = true;
                let k = parent_joint[at].expect("only the root has no parent joint, and it is reached");
                at = link_index[self.joints[k].parent.as_str()];
            }
            return Err(cx.err(
                format!("link `{}`", shown(&self.links[at].0)),
                "is on a cycle of joints: not a tree",
            ));
        }
        Ok(order)
    }

    /// The joints `options` locks, by name, checked.
    fn locked(&self, cx: &Cx, options: &Options, joint_index: &HashMap<&str, usize>) -> Result<HashMap<&str, f64>, UrdfError> {
        let mut locked: HashMap<&str, f64> = HashMap::new();
        for (name, q) in &options.locked {
            let Some(&k) = joint_index.get(name.as_str()) else {
                return Err(cx.err(format!("locked joint `{}`", shown(name)), "is not a joint of this robot"));
            };
            if !q.is_finite() {
                return Err(cx.err(&self.joints[k].what, format!("locked at {q}: must be finite")));
            }
            locked.insert(self.joints[k].name.as_str(), *q);
        }
        Ok(locked)
    }

    /// The links and joints by index, checked to be a tree with one root.
    fn tree<'r>(&'r self, cx: &Cx) -> Result<Tree<'r>, UrdfError> {
        let mut link_index: HashMap<&str, usize> = HashMap::with_capacity(self.links.len());
        for (i, (n, _)) in self.links.iter().enumerate() {
            if link_index.insert(n.as_str(), i).is_some() {
                return Err(cx.err(format!("link `{}`", shown(n)), "is defined twice"));
            }
        }
        let mut parent_joint: Vec<Option<usize>> = vec![None; self.links.len()];
        let mut joint_index: HashMap<&str, usize> = HashMap::with_capacity(self.joints.len());
        let mut children: Vec<Vec<usize>> = vec![Vec::new(); self.links.len()];
        let mut child_of = Vec::with_capacity(self.joints.len());
        for (k, j) in self.joints.iter().enumerate() {
            if joint_index.insert(j.name.as_str(), k).is_some() {
                return Err(cx.err(&j.what, "is defined twice"));
            }
            let [parent, child] = [&j.parent, &j.child].map(|l| link_index.get(l.as_str()).copied());
            let (Some(parent), Some(child)) = (parent, child) else {
                let l = if parent.is_none() { &j.parent } else { &j.child };
                return Err(cx.err(&j.what, format!("names link `{}`, which is not defined", shown(l))));
            };
            if let Some(prev) = parent_joint[child].replace(k) {
                return Err(cx.err(
                    &j.what,
                    format!(
                        "link `{}` already has parent joint `{}`: not a tree",
                        shown(&j.child),
                        shown(&self.joints[prev].name)
                    ),
                ));
            }
            children[parent].push(k);
            child_of.push(child);
        }
        let roots: Vec<usize> = (0..self.links.len()).filter(|&l| parent_joint[l].is_none()).collect();
        if roots.len() != 1 {
            let names: Vec<Cow<'_, str>> = roots.iter().take(8).map(|&l| shown(&self.links[l].0)).collect();
            let more = if roots.len() > 8 {
                format!(" and {} more", roots.len() - 8)
            } else {
                String::new()
            };
            return Err(cx.err(
                "robot",
                format!(
                    "must have exactly one root link (one without a parent joint), found: {}{more}",
                    names.join(", ")
                ),
            ));
        }
        Ok(Tree {
            link_index,
            parent_joint,
            joint_index,
            children,
            child_of,
            root: roots[0],
        })
    }

    fn chain(&self, cx: &Cx, options: &Options) -> Result<ChainSpec, UrdfError> {
        let Tree {
            link_index,
            parent_joint,
            joint_index,
            children,
            child_of,
            root,
        } = self.tree(cx)?;
        let locked = self.locked(cx, options, &joint_index)?;
        let mut walk = Walk {
            robot: self,
            cx,
            locked,
            joint_index,
            children,
            child_of,
            moving_below: vec![false; self.links.len()],
            path: Vec::new(),
            on_path: vec![false; self.joints.len()],
        };
        let preorder = self.preorder(cx, root, &parent_joint, &link_index, &walk)?;
        walk.mark_moving_below(&preorder);

        let base = match options.base.as_deref() {
            None => root,
            Some(b) => *link_index
                .get(b)
                .ok_or_else(|| cx.err(format!("base link `{}`", shown(b)), "is not a link of this robot"))?,
        };
        let tip = match options.tip.as_deref() {
            Some(t) => *link_index
                .get(t)
                .ok_or_else(|| cx.err(format!("tip link `{}`", shown(t)), "is not a link of this robot"))?,
            None => walk.default_tip(base)?,
        };
        // The path tip → base by parent joints (the tree has no cycle, so this ends).
        let mut at = tip;
        while at != base {
            let Some(k) = parent_joint[at] else {
                return Err(cx.err(
                    format!("tip link `{}`", shown(walk.link_name(tip))),
                    format!("is not below base link `{}`", shown(walk.link_name(base))),
                ));
            };
            walk.path.push(k);
            walk.on_path[k] = true;
            at = link_index[self.joints[k].parent.as_str()];
        }
        walk.path.reverse();
        let on_path: Vec<usize> = walk.path.iter().copied().filter(|&k| walk.moving(k)).collect();
        if on_path.is_empty() {
            return Err(cx.err(
                "chain",
                format!(
                    "no moving joint between base `{}` and tip `{}`",
                    shown(walk.link_name(base)),
                    shown(walk.link_name(tip))
                ),
            ));
        }
        if let Some(max) = options.max_joints {
            if on_path.len() > max {
                let names: Vec<Cow<'_, str>> = on_path.iter().take(16).map(|&k| shown(&self.joints[k].name)).collect();
                let more = if on_path.len() > 16 { ", …" } else { "" };
                return Err(cx.err(
                    "chain",
                    format!(
                        "{} moving joints ({}{more}) are more than this build supports ({max})",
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
