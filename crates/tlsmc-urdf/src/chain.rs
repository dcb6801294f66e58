//! The chain walk: from a [`Robot`] to the serial chain between two links, off-chain joints
//! locked and their bodies lumped into the chain body they hang from. Every pass is iterative
//! and linear in the tree's size.

use std::borrow::Cow;
use std::collections::HashMap;

use nalgebra::{Matrix3, Rotation3, Unit, Vector3};
use tlsmc_core::error::{Num, PARAM_MAX};
use tlsmc_core::rbd::{ChainSpec, Inertia, JointKind, JointSpec, Placement};

use crate::xml::{Cx, Kind, Robot, UJoint};
use crate::{shown, Options, UrdfError};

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
                    // A URDF has no rotor inertia; a scenario sets it (`plant.armature`).
                    armature: 0.0,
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

    pub(crate) fn chain(&self, cx: &Cx, options: &Options) -> Result<ChainSpec, UrdfError> {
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
