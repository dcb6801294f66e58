//! The one error type of tlsmc-rt: what stopped a loop or a target from starting or running.

use std::io;

/// Everything tlsmc-rt can refuse or fail at. Frames that are dropped are not errors: they are
/// counted ([`crate::counters::DropCounters`]); an error is what ends (or prevents) a run.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// An operating-system call failed; `what` says which (opening a device, binding a socket,
    /// writing a file), `source.kind()` how.
    #[error("{what}: {source}")]
    Io {
        what: String,
        #[source]
        source: io::Error,
    },
    /// A configuration value broke its rule; `option` is its name as the caller spelled it
    /// (`duration` in Python, `--duration` on the command line).
    #[error("{option}{}: {rule}", shown(value.as_deref()))]
    Config {
        option: String,
        value: Option<String>,
        rule: String,
    },
    /// The peer broke the protocol in a way that ends the run: no valid state within the
    /// start-up timeout.
    #[error("no valid state from the target ({link}) within {waited_s} s{refused}")]
    NoState { link: String, waited_s: f64, refused: String },
    /// The core refused to build the controller or sensor.
    #[error(transparent)]
    Core(#[from] tlsmc_core::Error),
}

impl Error {
    /// An I/O failure while doing `what`.
    pub fn io(what: impl Into<String>, source: io::Error) -> Self {
        Self::Io { what: what.into(), source }
    }

    /// A bad value of `option` (shown as `value`) and the rule it broke.
    pub fn config(option: impl Into<String>, value: impl std::fmt::Display, rule: impl Into<String>) -> Self {
        Self::Config {
            option: option.into(),
            value: Some(value.to_string()),
            rule: rule.into(),
        }
    }

    /// A rule about `option` that is not about one value (missing, or given twice).
    pub fn usage(option: impl Into<String>, rule: impl Into<String>) -> Self {
        Self::Config {
            option: option.into(),
            value: None,
            rule: rule.into(),
        }
    }

    /// The kind of an I/O error; `None` for every other variant.
    pub fn io_kind(&self) -> Option<io::ErrorKind> {
        match self {
            Self::Io { source, .. } => Some(source.kind()),
            _ => None,
        }
    }
}

fn shown(value: Option<&str>) -> String {
    value.map(|v| format!(" {v}")).unwrap_or_default()
}

pub type Result<T, E = Error> = std::result::Result<T, E>;
