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
    /// A configuration value broke its rule; `option` names it: a real-time option by its
    /// record (shown as its flag here, as its keyword by [`Error::to_keyword_string`]), anything
    /// else (a scenario file's key) as it is spelled.
    #[error("{option}{}: {rule}", shown(value.as_deref()))]
    Config { option: Name, value: Option<String>, rule: String },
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
    pub fn config(option: impl Into<Name>, value: impl std::fmt::Display, rule: impl Into<String>) -> Self {
        Self::Config {
            option: option.into(),
            value: Some(value.to_string()),
            rule: rule.into(),
        }
    }

    /// A rule about `option` that is not about one value (missing, or given twice).
    pub fn usage(option: impl Into<Name>, rule: impl Into<String>) -> Self {
        Self::Config {
            option: option.into(),
            value: None,
            rule: rule.into(),
        }
    }

    /// The message as Python says it: an option named by its keyword (`phase_us 2000: …`), where
    /// [`Display`](std::fmt::Display) names its flag (`--phase-us 2000: …`).
    pub fn to_keyword_string(&self) -> String {
        match self {
            Self::Config { option, value, rule } => format!("{}{}: {rule}", option.keyword(), shown(value.as_deref())),
            other => other.to_string(),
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

/// What a [`Error::Config`] is about.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Name {
    /// An option of the spec (crate::options): its flag (`phase-us`, shown `--phase-us`) and the
    /// keyword Python passes it as (`phase_us`; a caller's own where it spells it otherwise).
    Option {
        flag: &'static str,
        keyword: std::borrow::Cow<'static, str>,
    },
    /// Anything else, as it is shown (a scenario file's key, a flag only one binary has).
    Other(String),
}

impl Name {
    /// As Python says it: the keyword.
    pub fn keyword(&self) -> &str {
        match self {
            Self::Option { keyword, .. } => keyword,
            Self::Other(s) => s,
        }
    }

    /// The option's flag without `--`, if it is an option.
    pub fn flag(&self) -> Option<&'static str> {
        match self {
            Self::Option { flag, .. } => Some(flag),
            Self::Other(_) => None,
        }
    }
}

impl std::fmt::Display for Name {
    /// As the CLIs say it: `--flag`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Option { flag, .. } => write!(f, "--{flag}"),
            Self::Other(s) => f.write_str(s),
        }
    }
}

impl From<&str> for Name {
    fn from(s: &str) -> Self {
        Self::Other(s.to_owned())
    }
}

impl From<String> for Name {
    fn from(s: String) -> Self {
        Self::Other(s)
    }
}

fn shown(value: Option<&str>) -> String {
    value.map(|v| format!(" {v}")).unwrap_or_default()
}

pub type Result<T, E = Error> = std::result::Result<T, E>;
