//! The output files of both binaries (`--report`, `--log`, `--mcap`, `--json`), checked before any
//! work starts, and the exit code of a run whose log could not be written. The Python side keeps
//! the same rules in python/tlsmc/outputs.py.

use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// Exit code of a run that finished but whose sample log (`--log`, `--mcap`) could not be written
/// (a full disk, `/dev/full`): the report on stdout is complete, the samples are not.
pub const EXIT_OUTPUT_FAILED: u8 = 7;

/// Checks an output file given by `flag` before any work starts: not a folder, not a FIFO or
/// socket (opening one would block until a reader came), in a folder that exists, and open-able
/// for writing (an existing file is kept until the run replaces it).
pub fn check_output(flag: &str, path: &Path) -> Result<()> {
    use std::os::unix::fs::FileTypeExt;
    let shown = path.display();
    if path.is_dir() {
        return Err(Error::config(flag, shown, "is a directory: must be a file name"));
    }
    if let Ok(meta) = std::fs::metadata(path) {
        let t = meta.file_type();
        if t.is_fifo() || t.is_socket() {
            return Err(Error::config(
                flag,
                shown,
                "is a FIFO or socket: must be a file (an open would block)",
            ));
        }
    }
    let parent = folder_of(path);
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

fn folder_of(path: &Path) -> &Path {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    }
}

/// Where `path` really is: its folder resolved (links, `..`), then its name.
fn resolved(path: &Path) -> PathBuf {
    let folder = std::fs::canonicalize(folder_of(path)).unwrap_or_else(|_| folder_of(path).to_owned());
    match path.file_name() {
        Some(name) => std::fs::canonicalize(path).unwrap_or_else(|_| folder.join(name)),
        None => folder,
    }
}

/// Refuses two flags naming the same file (`--mcap X --log X`, `--report X --log X`): one
/// output would overwrite the other and be lost without a word. Character devices such as
/// /dev/null may be named twice.
pub fn check_distinct(files: &[(&str, &Path)]) -> Result<()> {
    use std::os::unix::fs::FileTypeExt;
    for (i, (flag, path)) in files.iter().enumerate() {
        if std::fs::metadata(path).is_ok_and(|m| m.file_type().is_char_device()) {
            continue;
        }
        let here = resolved(path);
        if let Some((other, _)) = files[..i].iter().find(|(_, p)| resolved(p) == here) {
            return Err(Error::config(
                *flag,
                path.display(),
                format!("the same file as {other}: each output needs its own file"),
            ));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_flags_naming_one_file_are_refused() {
        let dir = std::env::temp_dir().join(format!("tlsmc-outputs-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let a = dir.join("x.csv");
        let same = dir.join("..").join(dir.file_name().unwrap()).join("x.csv");
        let e = check_distinct(&[("--mcap", &a), ("--log", &same)]).unwrap_err().to_string();
        assert!(e.contains("--log") && e.contains("the same file as --mcap"), "{e}");
        check_distinct(&[("--mcap", &a), ("--log", &dir.join("y.csv"))]).unwrap();
        check_distinct(&[("--report", Path::new("/dev/null")), ("--log", Path::new("/dev/null"))]).unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_fifo_is_refused_without_blocking() {
        let dir = std::env::temp_dir().join(format!("tlsmc-outputs-fifo-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let fifo = dir.join("log.mcap");
        assert!(std::process::Command::new("mkfifo").arg(&fifo).status().unwrap().success());
        let e = check_output("--mcap", &fifo).unwrap_err().to_string();
        assert!(e.contains("is a FIFO or socket"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
