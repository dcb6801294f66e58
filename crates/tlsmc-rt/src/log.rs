//! The sample log: its columns (one row per controller step) and the thread that drains the
//! loop's ring to a CSV file, so the loop itself never writes.

use std::io::{self, BufWriter, Write};
use std::path::Path;
use std::thread::JoinHandle;

use crate::ring::Consumer;

/// Columns of the sample log, one row per controller step.
pub const LOG_COLUMNS: [&str; LOG_WIDTH] = [
    "t",
    "state_seq",
    "cycle",
    "theta",
    "theta_dot",
    "theta_d",
    "e_deg",
    "tau_cmd",
    "tau_applied",
    "status",
    "arrival_vs_deadline_us",
    "rtt_us",
];
pub const LOG_WIDTH: usize = 12;
/// One row of the sample log.
pub type Row = [f64; LOG_WIDTH];

/// Starts the thread that drains the ring to a CSV file (header [`LOG_COLUMNS`]); it returns the rows written.
pub fn spawn_logger(mut rx: Consumer<LOG_WIDTH>, path: Option<&Path>) -> io::Result<JoinHandle<io::Result<u64>>> {
    let mut out: Option<BufWriter<std::fs::File>> = match path {
        Some(p) => {
            Some(BufWriter::new(std::fs::File::create(p).map_err(|e| {
                io::Error::new(e.kind(), format!("cannot create log {}: {e}", p.display()))
            })?))
        }
        None => None,
    };
    std::thread::Builder::new().name("tlsmc-log".into()).spawn(move || {
        if let Some(w) = out.as_mut() {
            writeln!(w, "{}", LOG_COLUMNS.join(","))?;
        }
        let mut rows = 0u64;
        loop {
            let gone = rx.producer_gone();
            let mut any = false;
            while let Some(row) = rx.pop() {
                any = true;
                rows += 1;
                if let Some(w) = out.as_mut() {
                    for (i, v) in row.iter().enumerate() {
                        if i > 0 {
                            w.write_all(b",")?;
                        }
                        if v.is_nan() {
                            // An empty field: no value this row (e.g. no new round trip).
                        } else if matches!(i, 1 | 2 | 9) {
                            write!(w, "{}", *v as u64)?;
                        } else {
                            write!(w, "{v}")?;
                        }
                    }
                    w.write_all(b"\n")?;
                }
            }
            if gone {
                break;
            }
            if !any {
                std::thread::sleep(std::time::Duration::from_millis(5));
            }
        }
        if let Some(w) = out.as_mut() {
            w.flush()?;
        }
        Ok(rows)
    })
}

/// Starts the thread that drains the ring into memory (for a caller that writes the file itself);
/// it returns every row, in order.
pub fn spawn_collector(mut rx: Consumer<LOG_WIDTH>, capacity: usize) -> io::Result<JoinHandle<Vec<Row>>> {
    std::thread::Builder::new().name("tlsmc-log".into()).spawn(move || {
        let mut rows = Vec::with_capacity(capacity);
        loop {
            let gone = rx.producer_gone();
            let mut any = false;
            while let Some(row) = rx.pop() {
                any = true;
                rows.push(row);
            }
            if gone {
                return rows;
            }
            if !any {
                std::thread::sleep(std::time::Duration::from_millis(5));
            }
        }
    })
}
