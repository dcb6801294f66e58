//! Command-line plumbing the two binaries share: flag parsing with errors that name the flag, the
//! transport choice, and writing a JSON report.

use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::str::FromStr;

use crate::error::{Error, Result};
use crate::transport::{baud, Serial, Transport, Udp};

/// Parsed flags: `--name value` pairs and bare `--name` switches, in order.
pub struct Args {
    items: Vec<(String, Option<String>)>,
}

impl Args {
    /// Splits `argv` (without the program name). `switches` take no value.
    pub fn parse(argv: impl IntoIterator<Item = String>, switches: &[&str]) -> Result<Self> {
        let mut items = Vec::new();
        let mut it = argv.into_iter();
        while let Some(a) = it.next() {
            let Some(name) = a.strip_prefix("--") else {
                return Err(Error::usage(a, "unexpected argument (flags start with --)"));
            };
            let (name, inline) = match name.split_once('=') {
                Some((n, v)) => (n.to_string(), Some(v.to_string())),
                None => (name.to_string(), None),
            };
            if switches.contains(&name.as_str()) {
                if inline.is_some() {
                    return Err(Error::usage(format!("--{name}"), "takes no value"));
                }
                items.push((name, None));
            } else {
                let v = match inline {
                    Some(v) => v,
                    None => it.next().ok_or_else(|| Error::usage(format!("--{name}"), "needs a value"))?,
                };
                items.push((name, Some(v)));
            }
        }
        Ok(Self { items })
    }

    /// Rejects any flag not in `known`.
    pub fn only(&self, known: &[&str]) -> Result<()> {
        match self.items.iter().find(|(n, _)| !known.contains(&n.as_str())) {
            Some((n, _)) => Err(Error::usage(
                format!("--{n}"),
                format!(
                    "unknown flag (known: {})",
                    known.iter().map(|k| format!("--{k}")).collect::<Vec<_>>().join(", ")
                ),
            )),
            None => Ok(()),
        }
    }

    pub fn has(&self, name: &str) -> bool {
        self.items.iter().any(|(n, _)| n == name)
    }

    pub fn str(&self, name: &str) -> Option<&str> {
        self.items.iter().rev().find(|(n, _)| n == name).and_then(|(_, v)| v.as_deref())
    }

    /// The value of `--name` parsed as `T`, or `None` if absent; an error naming the flag if unparsable or outside `ok`.
    pub fn get<T: FromStr>(&self, name: &str, rule: &str, ok: impl Fn(&T) -> bool) -> Result<Option<T>> {
        match self.str(name) {
            None => Ok(None),
            Some(s) => match s.parse::<T>() {
                Ok(v) if ok(&v) => Ok(Some(v)),
                _ => Err(Error::config(format!("--{name}"), s, rule)),
            },
        }
    }
}

/// Opens the transport the flags ask for: `--udp ADDR` (with the peer and local address the caller
/// names) or `--serial PATH [--baud N]`.
/// `--serial pty` (where `allow_pty`) creates a pseudo-terminal and prints `serial-pty: PATH` on stderr.
pub fn open_link(args: &Args, udp_local: &str, udp_peer: &str, allow_pty: bool) -> Result<Box<dyn Transport>> {
    match (args.str("udp"), args.str("serial")) {
        (Some(_), Some(_)) => Err(Error::usage("--serial", "give one of --udp or --serial, not both")),
        (None, None) => Err(Error::usage("--udp", "give --udp ADDR or --serial PATH")),
        (Some(_), None) => {
            let local_s = args.str(udp_local).unwrap_or("127.0.0.1:0");
            let local: SocketAddr = local_s
                .parse()
                .map_err(|_| Error::config(format!("--{udp_local}"), local_s, "not an IP:PORT address"))?;
            let peer_s = args
                .str(udp_peer)
                .ok_or_else(|| Error::usage(format!("--{udp_peer}"), "ADDR is required with --udp"))?;
            let peer: SocketAddr = peer_s
                .parse()
                .map_err(|_| Error::config(format!("--{udp_peer}"), peer_s, "not an IP:PORT address"))?;
            if peer.port() == 0 {
                // Every send to port 0 would fail: refused here, not counted as send errors for a whole run.
                return Err(Error::config(
                    format!("--{udp_peer}"),
                    peer_s,
                    "the peer's port must be in 1..=65535",
                ));
            }
            let u = Udp::bind(local, peer).map_err(|e| Error::io(format!("cannot bind UDP {local}"), e))?;
            Ok(Box::new(u))
        }
        (None, Some("pty")) if allow_pty => {
            let (s, name) = Serial::open_pty().map_err(|e| Error::io("cannot create a pseudo-terminal", e))?;
            // Machine-readable for scripts: the device path a peer must open.
            eprintln!("serial-pty: {}", name.display());
            Ok(Box::new(s))
        }
        (None, Some(path)) => {
            let rate = args
                .get::<u32>("baud", "must be a standard rate such as 115200 or 921600", |r| baud(*r).is_some())?
                .unwrap_or(921_600);
            let b = baud(rate).ok_or_else(|| Error::config("--baud", rate, "not a supported rate"))?;
            let s = Serial::open(Path::new(path), b).map_err(|e| Error::io("serial link", e))?;
            Ok(Box::new(s))
        }
    }
}

/// Checks an output file given by `flag` before any work starts: not a folder, in a folder that
/// exists, and open-able for writing (an existing file is kept until the run replaces it).
pub fn check_output(flag: &str, path: &Path) -> Result<()> {
    let shown = path.display();
    if path.is_dir() {
        return Err(Error::config(flag, shown, "is a directory: must be a file name"));
    }
    let parent = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    if !parent.is_dir() {
        return Err(Error::config(
            flag,
            shown,
            format!("the folder {} does not exist", parent.display()),
        ));
    }
    std::fs::OpenOptions::new()
        .append(true)
        .create(true)
        .open(path)
        .map(drop)
        .map_err(|e| Error::config(flag, shown, format!("cannot write there ({e})")))
}

/// Writes `text` and a newline on stdout. A reader that went away (`| head -c1`: EPIPE) is not an
/// error: it read what it wanted, and files were written before.
pub fn print_stdout(text: &str) -> Result<()> {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    match writeln!(out, "{text}").and_then(|()| out.flush()) {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => Err(Error::io("cannot write to stdout", e)),
        _ => Ok(()),
    }
}

/// Writes `v` to `path` if asked — first, so nothing on stdout's side can lose it — then prints
/// it on stdout.
pub fn emit_json(v: &serde_json::Value, path: Option<&PathBuf>) -> Result<()> {
    let text = serde_json::to_string_pretty(v).map_err(|e| Error::io("cannot format the report", e.into()))?;
    if let Some(p) = path {
        std::fs::write(p, format!("{text}\n")).map_err(|e| Error::io(format!("cannot write {}", p.display()), e))?;
    }
    print_stdout(&text)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn args(s: &[&str]) -> Result<Args> {
        Args::parse(s.iter().map(|x| (*x).to_string()), &["no-rt"])
    }

    fn msg<T>(r: Result<T>) -> String {
        r.err().unwrap().to_string()
    }

    #[test]
    fn flags_values_and_errors() {
        let a = args(&["--udp", "127.0.0.1:5", "--duration=2.5", "--no-rt"]).unwrap();
        assert!(a.has("no-rt"));
        assert_eq!(a.str("udp"), Some("127.0.0.1:5"));
        assert_eq!(a.get::<f64>("duration", "must be > 0", |d| *d > 0.0).unwrap(), Some(2.5));
        assert!(a.only(&["udp", "duration", "no-rt"]).is_ok());
        assert!(msg(a.only(&["udp"])).starts_with("--duration: unknown flag"));
        let a = args(&["--duration", "-1"]).unwrap();
        assert_eq!(
            msg(a.get::<f64>("duration", "must be > 0", |d| *d > 0.0)),
            "--duration -1: must be > 0"
        );
        assert_eq!(msg(args(&["--duration"])), "--duration: needs a value");
        assert!(msg(args(&["stray"])).starts_with("stray: unexpected argument"));
        let a = args(&["--udp", "127.0.0.1:5"]).unwrap();
        assert_eq!(msg(open_link(&a, "bind", "peer", false)), "--peer: ADDR is required with --udp");
        let a = args(&["--udp", "x", "--peer", "nonsense"]).unwrap();
        assert!(msg(open_link(&a, "bind", "peer", false)).contains("--peer nonsense: not an IP:PORT"));
        let a = args(&["--udp", "127.0.0.1:0", "--peer", "127.0.0.1:0"]).unwrap();
        assert_eq!(
            msg(open_link(&a, "udp", "peer", false)),
            "--peer 127.0.0.1:0: the peer's port must be in 1..=65535"
        );
        let a = args(&["--serial", "/nonexistent/tty"]).unwrap();
        let e = open_link(&a, "bind", "peer", false).err().unwrap();
        assert_eq!(e.io_kind(), Some(std::io::ErrorKind::NotFound));
        assert!(e.to_string().contains("cannot open serial device /nonexistent/tty"));
    }
}
