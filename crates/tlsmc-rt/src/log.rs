//! The sample log: its columns (one row per controller step), its MCAP layout (one channel per
//! signal family, for PlotJuggler and Foxglove: the one definition both loops write), and the
//! thread that drains the loop's ring to the CSV and MCAP files, so the loop itself never writes.

use std::collections::BTreeMap;
use std::fs::File;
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
    "s",
    "tde",
    "gain1",
    "gain2",
    "gain3",
];
pub const LOG_WIDTH: usize = 17;

/// The unit of each of [`LOG_COLUMNS`] (empty: a count or a number without one).
pub const LOG_UNITS: [&str; LOG_WIDTH] = [
    "s",
    "",
    "",
    "rad",
    "rad/s",
    "rad",
    "deg",
    "N·m",
    "N·m",
    "bits: 1 watchdog, 2 torque limited, 4 no command, 8 dropped (docs/protocol.md)",
    "µs",
    "µs",
    "rad/s (PPPD: its transformed error, no unit)",
    "rad/s²",
    "the controller's first adapted gain (named in the MCAP /gains channel; docs/model.md)",
    "the controller's second adapted gain, if it has one",
    "the controller's third adapted gain, if it has one",
];

/// Columns written as integers (sequence number, cycle, status bits).
const INTEGER_COLUMNS: [usize; 3] = [1, 2, 9];

/// The MCAP channels of a loop's log: topic and the [`LOG_COLUMNS`] each message carries (with
/// `t`). Every column but `t` is on exactly one channel. On `/gains` the fields are named by the
/// controller (`K0`, `K1`, `K2` for Proposed; `Kc2` for RLTDE, `M_bar` for MLTDE, `rho` for PPPD).
pub const MCAP_CHANNELS: [(&str, &[&str]); 6] = [
    ("/state", &["theta", "theta_dot"]),
    ("/reference", &["theta_d", "e_deg"]),
    ("/command", &["tau_cmd", "tau_applied"]),
    ("/sliding", &["s", "tde"]),
    ("/gains", &["gain1", "gain2", "gain3"]),
    ("/counters", &["state_seq", "cycle", "status", "arrival_vs_deadline_us", "rtt_us"]),
];

fn column(name: &str) -> usize {
    LOG_COLUMNS.iter().position(|c| *c == name).unwrap_or(0)
}

#[allow(clippy::needless_pass_by_value)] // `map_err` hands it over by value
fn mcap_err(e: mcap::McapError) -> io::Error {
    io::Error::other(format!("MCAP: {e}"))
}

/// An MCAP file of a loop's log: [`MCAP_CHANNELS`] with JSON schemas, one JSON message per row
/// and channel, stamped with the row's sample time; the controller and units as metadata.
pub struct McapLog {
    w: mcap::Writer<BufWriter<File>>,
    ids: [u16; MCAP_CHANNELS.len()],
    /// Per channel: (field name, column) of each field.
    fields: Vec<Vec<(String, usize)>>,
    seq: u32,
}

impl McapLog {
    /// Creates `path` for a run of `controller` whose adapted gains are `gains` (in order) and
    /// whose parameters are `params` (the report's `controller_params`).
    pub fn create(path: &Path, controller: &str, gains: &[&str], params: &serde_json::Value) -> io::Result<Self> {
        let file = File::create(path).map_err(|e| io::Error::new(e.kind(), format!("cannot create {}: {e}", path.display())))?;
        let opts = mcap::WriteOptions::new()
            .compression(None)
            .library(format!("tlsmc-rt {}", env!("CARGO_PKG_VERSION")));
        let mut w = opts.create(BufWriter::new(file)).map_err(mcap_err)?;
        let mut ids = [0u16; MCAP_CHANNELS.len()];
        let mut fields = Vec::new();
        for (k, (topic, cols)) in MCAP_CHANNELS.iter().enumerate() {
            let f: Vec<(String, usize)> = if *topic == "/gains" {
                gains.iter().zip(*cols).map(|(g, c)| ((*g).to_string(), column(c))).collect()
            } else {
                cols.iter().map(|c| ((*c).to_string(), column(c))).collect()
            };
            let mut props = serde_json::Map::new();
            props.insert(
                "t".into(),
                serde_json::json!({"type": "number", "description": "s, from the run's first state"}),
            );
            for (name, c) in &f {
                let kind = if INTEGER_COLUMNS.contains(c) { "integer" } else { "number" };
                props.insert(
                    name.clone(),
                    serde_json::json!({"type": [kind, "null"], "description": LOG_UNITS[*c]}),
                );
            }
            let name = format!("tlsmc{}", topic.replace('/', "."));
            let schema = serde_json::json!({"type": "object", "title": name, "properties": props});
            let sid = w.add_schema(&name, "jsonschema", schema.to_string().as_bytes()).map_err(mcap_err)?;
            ids[k] = w.add_channel(sid, topic, "json", &BTreeMap::new()).map_err(mcap_err)?;
            fields.push(f);
        }
        let units: BTreeMap<&str, &str> = LOG_COLUMNS.iter().copied().zip(LOG_UNITS).collect();
        let mut meta = BTreeMap::new();
        meta.insert("controller".to_string(), controller.to_string());
        meta.insert("controller_params".to_string(), params.to_string());
        meta.insert("gains".to_string(), gains.join(","));
        meta.insert("columns".to_string(), LOG_COLUMNS.join(","));
        meta.insert("units".to_string(), serde_json::json!(units).to_string());
        w.write_metadata(&mcap::records::Metadata {
            name: "tlsmc".into(),
            metadata: meta,
        })
        .map_err(mcap_err)?;
        Ok(Self { w, ids, fields, seq: 0 })
    }

    /// One message per channel for `row` (an empty value is `null`).
    pub fn write(&mut self, row: &Row) -> io::Result<()> {
        let t = row[0];
        let stamp = if t.is_finite() && t >= 0.0 { (t * 1e9).round() as u64 } else { 0 };
        for (id, fields) in self.ids.iter().zip(&self.fields) {
            let mut msg = serde_json::Map::new();
            msg.insert("t".into(), serde_json::json!(t));
            for (name, c) in fields {
                let v = row[*c];
                let j = if v.is_nan() {
                    serde_json::Value::Null
                } else if INTEGER_COLUMNS.contains(c) {
                    serde_json::json!(v as u64)
                } else {
                    serde_json::json!(v)
                };
                msg.insert(name.clone(), j);
            }
            let header = mcap::records::MessageHeader {
                channel_id: *id,
                sequence: self.seq,
                log_time: stamp,
                publish_time: stamp,
            };
            let data = serde_json::Value::Object(msg).to_string();
            self.w.write_to_known_channel(&header, data.as_bytes()).map_err(mcap_err)?;
        }
        self.seq = self.seq.wrapping_add(1);
        Ok(())
    }

    /// Writes the summary and closes the file.
    pub fn finish(mut self) -> io::Result<()> {
        self.w.finish().map_err(mcap_err)?;
        self.w.into_inner().flush()
    }
}

/// Writes `rows` to `path` as MCAP (what [`spawn_logger`] writes during a run).
pub fn write_mcap<'a>(
    path: &Path,
    rows: impl IntoIterator<Item = &'a Row>,
    controller: &str,
    gains: &[&str],
    params: &serde_json::Value,
) -> io::Result<()> {
    let mut m = McapLog::create(path, controller, gains, params)?;
    for row in rows {
        m.write(row)?;
    }
    m.finish()
}
/// One row of the sample log.
pub type Row = [f64; LOG_WIDTH];

/// Starts the thread that drains the ring to a CSV file (header [`LOG_COLUMNS`]) and an MCAP
/// file, each if given; it returns the rows it took.
pub fn spawn_logger(
    mut rx: Consumer<LOG_WIDTH>,
    path: Option<&Path>,
    mut mcap: Option<McapLog>,
) -> io::Result<JoinHandle<io::Result<u64>>> {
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
                        } else if INTEGER_COLUMNS.contains(&i) {
                            write!(w, "{}", *v as u64)?;
                        } else {
                            write!(w, "{v}")?;
                        }
                    }
                    w.write_all(b"\n")?;
                }
                if let Some(m) = mcap.as_mut() {
                    m.write(&row)?;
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
        if let Some(m) = mcap {
            m.finish()?;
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_column_but_t_is_on_one_channel() {
        let mut on: Vec<&str> = MCAP_CHANNELS.iter().flat_map(|(_, c)| c.iter().copied()).collect();
        on.sort_unstable();
        let mut all: Vec<&str> = LOG_COLUMNS[1..].to_vec();
        all.sort_unstable();
        assert_eq!(on, all);
    }

    #[test]
    fn an_mcap_log_reads_back_row_for_row() {
        let path = std::env::temp_dir().join(format!("tlsmc-log-test-{}.mcap", std::process::id()));
        let mut rows = Vec::new();
        for k in 0..300u32 {
            let mut r: Row = core::array::from_fn(|i| f64::from(k) * 0.5 + i as f64 / 7.0);
            r[0] = f64::from(k) * 1e-3;
            r[11] = if k % 3 == 0 { f64::NAN } else { r[11] };
            r[16] = f64::NAN; // RLTDE-like: unused gain channels stay empty
            rows.push(r);
        }
        let params = serde_json::json!({"m_bar": 0.02, "k0_var_max": null});
        write_mcap(&path, &rows, "Proposed", &["K0", "K1"], &params).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        std::fs::remove_file(&path).unwrap();
        let mut got: BTreeMap<String, Vec<serde_json::Value>> = BTreeMap::new();
        for m in mcap::MessageStream::new(&bytes).unwrap() {
            let m = m.unwrap();
            assert_eq!(m.channel.message_encoding, "json");
            assert_eq!(m.channel.schema.as_ref().unwrap().encoding, "jsonschema");
            let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
            assert_eq!(m.log_time, (v["t"].as_f64().unwrap() * 1e9).round() as u64);
            got.entry(m.channel.topic.clone()).or_default().push(v);
        }
        assert_eq!(got.len(), MCAP_CHANNELS.len());
        for (topic, cols) in MCAP_CHANNELS {
            let msgs = &got[topic];
            assert_eq!(msgs.len(), rows.len(), "{topic}");
            let names: Vec<&str> = if topic == "/gains" { vec!["K0", "K1"] } else { cols.to_vec() };
            for (row, m) in rows.iter().zip(msgs) {
                assert_eq!(m["t"].as_f64(), Some(row[0]));
                assert_eq!(m.as_object().unwrap().len(), names.len() + 1, "{topic}");
                for (name, col) in names.iter().zip(cols.iter()) {
                    let want = row[column(col)];
                    match m[name].as_f64() {
                        Some(v) if INTEGER_COLUMNS.contains(&column(col)) => assert_eq!(v, want.trunc()),
                        Some(v) => assert_eq!(v, want, "{topic} {name}"),
                        None => assert!(want.is_nan(), "{topic} {name}"),
                    }
                }
            }
        }
    }
}
