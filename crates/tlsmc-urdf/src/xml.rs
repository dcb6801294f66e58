//! Reading the XML: a URDF's links (mass properties) and joints (kind, frame, axis, limits,
//! dynamics, mimic) as a [`Robot`], every element checked, errors naming it and its line.

use nalgebra::{Matrix3, Vector3};
use tlsmc_core::error::Num;
use tlsmc_core::rbd::{Inertia, Placement};

use crate::{shown, UrdfError, MAX_ELEMENTS};

/// The document and its name, for errors.
pub(crate) struct Cx<'a, 'i> {
    pub(crate) file: &'a str,
    pub(crate) doc: &'a roxmltree::Document<'i>,
    /// The byte offset where each line after the first starts, so that a line number costs a
    /// binary search (roxmltree's `text_pos_at` scans from the start: quadratic over a file).
    pub(crate) lines: Vec<usize>,
}

pub(crate) fn line_starts(xml: &str) -> Vec<usize> {
    xml.bytes().enumerate().filter(|&(_, b)| b == b'\n').map(|(i, _)| i + 1).collect()
}

impl Cx<'_, '_> {
    pub(crate) fn err(&self, element: impl Into<String>, rule: impl Into<String>) -> UrdfError {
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
pub(crate) enum Kind {
    Revolute,
    Continuous,
    Prismatic,
    Fixed,
}

pub(crate) struct Mimic {
    pub(crate) joint: String,
    pub(crate) multiplier: f64,
    pub(crate) offset: f64,
}

pub(crate) struct UJoint {
    pub(crate) name: String,
    pub(crate) what: String,
    pub(crate) kind: Kind,
    pub(crate) parent: String,
    pub(crate) child: String,
    pub(crate) origin: Placement,
    pub(crate) axis: Vector3<f64>,
    pub(crate) lower: f64,
    pub(crate) upper: f64,
    pub(crate) effort: f64,
    pub(crate) velocity: f64,
    pub(crate) damping: f64,
    pub(crate) friction: f64,
    pub(crate) mimic: Option<Mimic>,
}

pub(crate) struct Robot {
    /// Link name → its mass properties (massless without `<inertial>`), in document order.
    pub(crate) links: Vec<(String, Inertia)>,
    pub(crate) joints: Vec<UJoint>,
}

pub(crate) fn child<'a, 'i>(node: roxmltree::Node<'a, 'i>, tag: &str) -> Option<roxmltree::Node<'a, 'i>> {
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

pub(crate) fn origin(cx: &Cx, parent: roxmltree::Node) -> Result<Placement, UrdfError> {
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

pub(crate) fn read_robot(cx: &Cx) -> Result<Robot, UrdfError> {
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
