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
use std::io::Read;
use std::path::Path;

use tlsmc_core::error::Num;
use tlsmc_core::rbd::ChainSpec;
use tlsmc_core::{Arm, ArmOptions};

mod chain;
mod xml;

use crate::xml::{line_starts, read_robot, Cx};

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
pub(crate) fn shown(s: &str) -> Cow<'_, str> {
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
