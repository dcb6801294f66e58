//! The sample log: its columns (one row per controller step), its MCAP layout (one channel per
//! signal family, for PlotJuggler and Foxglove: the one definition both loops write), and the
//! thread that drains the loop's ring to the CSV and MCAP files, so the loop itself never writes.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::Path;
use std::thread::JoinHandle;

use tlsmc_wire::MAX_JOINTS;

use crate::ring::Consumer;

/// Columns of the sample log of a 1-joint run, one row per controller step (a run of `N` joints
/// has [`LogLayout::columns`]: the per-joint ones once per joint, `theta_1` … `theta_N`).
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
/// Columns of a 1-joint run's log.
pub const LOG_WIDTH: usize = log_width(1);
/// Columns of the widest log (7 joints): every [`Row`] has room for them.
pub const ROW_MAX: usize = log_width(MAX_JOINTS);

/// Columns of the log of a run of `joints` joints: 6 for the run, 11 per joint.
pub const fn log_width(joints: usize) -> usize {
    6 + 11 * joints
}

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

/// Where each column of a run of `joints` joints sits: `t, state_seq, cycle`, then `theta`,
/// `theta_dot`, `theta_d`, `e_deg`, `tau_cmd`, `tau_applied` each once per joint, then
/// `status, arrival_vs_deadline_us, rtt_us`, then `s`, `tde`, `gain1`…`gain3` once per joint. With
/// one joint this is [`LOG_COLUMNS`], unsuffixed; with more, joint `j`'s columns end in `_j`
/// (1-based: `theta_1`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LogLayout {
    pub joints: usize,
}

/// The per-joint columns before `status`, in order.
const JOINT_FIRST: [&str; 6] = ["theta", "theta_dot", "theta_d", "e_deg", "tau_cmd", "tau_applied"];
/// The per-joint columns after `rtt_us`, in order.
const JOINT_LAST: [&str; 5] = ["s", "tde", "gain1", "gain2", "gain3"];

impl LogLayout {
    pub fn new(joints: usize) -> Self {
        Self { joints }
    }

    pub fn width(&self) -> usize {
        log_width(self.joints)
    }

    /// Column of per-joint family `name` (a [`LOG_COLUMNS`] name) for joint `j` (0-based); a
    /// run-wide name ignores `j`. `None` for a name that is not a column.
    pub fn index(&self, name: &str, j: usize) -> Option<usize> {
        let n = self.joints;
        match name {
            "t" => Some(0),
            "state_seq" => Some(1),
            "cycle" => Some(2),
            "status" => Some(3 + 6 * n),
            "arrival_vs_deadline_us" => Some(4 + 6 * n),
            "rtt_us" => Some(5 + 6 * n),
            _ => {
                if let Some(f) = JOINT_FIRST.iter().position(|c| *c == name) {
                    Some(3 + f * n + j)
                } else {
                    JOINT_LAST.iter().position(|c| *c == name).map(|f| 6 + 6 * n + f * n + j)
                }
            }
        }
    }

    /// Whether `name` is a per-joint family.
    pub fn per_joint(name: &str) -> bool {
        JOINT_FIRST.contains(&name) || JOINT_LAST.contains(&name)
    }

    /// `name` for joint `j` (0-based) as the log spells it: unsuffixed in a 1-joint run.
    pub fn joint_name(&self, name: &str, j: usize) -> String {
        if self.joints == 1 || !Self::per_joint(name) {
            name.to_string()
        } else {
            format!("{name}_{}", j + 1)
        }
    }

    /// The column names, in order (with one joint, [`LOG_COLUMNS`]).
    pub fn columns(&self) -> Vec<String> {
        let mut out = vec![String::new(); self.width()];
        for base in LOG_COLUMNS {
            let reps = if Self::per_joint(base) { self.joints } else { 1 };
            for j in 0..reps {
                if let Some(i) = self.index(base, j) {
                    out[i] = self.joint_name(base, j);
                }
            }
        }
        out
    }

    /// The unit of each column, in order.
    pub fn units(&self) -> Vec<&'static str> {
        let mut out = vec![""; self.width()];
        for (base, unit) in LOG_COLUMNS.iter().zip(LOG_UNITS) {
            let reps = if Self::per_joint(base) { self.joints } else { 1 };
            for j in 0..reps {
                if let Some(i) = self.index(base, j) {
                    out[i] = unit;
                }
            }
        }
        out
    }

    /// Columns written as integers (sequence number, cycle, status bits).
    pub fn is_integer(&self, i: usize) -> bool {
        i == 1 || i == 2 || Some(i) == self.index("status", 0)
    }
}

/// The MCAP channels of a loop's log: topic and the [`LOG_COLUMNS`] each message carries (with
/// `t`). Every column but `t` is on exactly one channel (a per-joint one once per joint). On
/// `/gains` the fields are named by the controller (`K0`, `K1`, `K2` for Proposed; `Kc2` for RLTDE,
/// `M_bar` for MLTDE, `rho` for PPPD).
pub const MCAP_CHANNELS: [(&str, &[&str]); 6] = [
    ("/state", &["theta", "theta_dot"]),
    ("/reference", &["theta_d", "e_deg"]),
    ("/command", &["tau_cmd", "tau_applied"]),
    ("/sliding", &["s", "tde"]),
    ("/gains", &["gain1", "gain2", "gain3"]),
    ("/counters", &["state_seq", "cycle", "status", "arrival_vs_deadline_us", "rtt_us"]),
];

#[allow(clippy::needless_pass_by_value)] // `map_err` hands it over by value
fn mcap_err(e: mcap::McapError) -> io::Error {
    io::Error::other(format!("MCAP: {e}"))
}

/// The log's channels as messages: for each of [`MCAP_CHANNELS`] its fields (a per-joint one once
/// per joint, `theta_1`, …; on `/gains`, `K0_1`, …), its JSON schema, and the JSON message of a
/// row. The one definition of what a channel carries: the MCAP file ([`McapLog`]) and the live
/// views (the Python bridge's `--foxglove`) both write these.
pub struct LogChannels {
    /// Per channel: (field name, column, written as an integer) of each field.
    fields: Vec<Vec<(String, usize, bool)>>,
    /// Per channel: the schema's name (`tlsmc.state`, …) and its JSON schema.
    schemas: Vec<(String, String)>,
}

impl LogChannels {
    /// The channels of a run over `joints` joints whose adapted gains are `gains` (in order).
    pub fn new(gains: &[&str], joints: usize) -> Self {
        let layout = LogLayout::new(joints);
        let units = layout.units();
        let mut fields = Vec::new();
        let mut schemas = Vec::new();
        for (topic, cols) in MCAP_CHANNELS {
            let mut f: Vec<(String, usize, bool)> = Vec::new();
            for (g, c) in cols.iter().enumerate() {
                let reps = if LogLayout::per_joint(c) { joints } else { 1 };
                for j in 0..reps {
                    let Some(i) = layout.index(c, j) else { continue };
                    let name = if topic == "/gains" {
                        match gains.get(g) {
                            Some(gain) => layout.joint_name("gain1", j).replacen("gain1", gain, 1),
                            None => continue,
                        }
                    } else {
                        layout.joint_name(c, j)
                    };
                    f.push((name, i, layout.is_integer(i)));
                }
            }
            let mut props = serde_json::Map::new();
            props.insert(
                "t".into(),
                serde_json::json!({"type": "number", "description": "s, from the run's first state"}),
            );
            for (name, c, integer) in &f {
                let kind = if *integer { "integer" } else { "number" };
                props.insert(name.clone(), serde_json::json!({"type": [kind, "null"], "description": units[*c]}));
            }
            let name = format!("tlsmc{}", topic.replace('/', "."));
            let schema = serde_json::json!({"type": "object", "title": name, "properties": props});
            schemas.push((name, schema.to_string()));
            fields.push(f);
        }
        Self { fields, schemas }
    }

    /// Channel `k`'s topic ([`MCAP_CHANNELS`]' order).
    pub fn topic(k: usize) -> &'static str {
        MCAP_CHANNELS[k].0
    }

    /// Channel `k`'s schema: its name and its JSON schema.
    pub fn schema(&self, k: usize) -> (&str, &str) {
        (&self.schemas[k].0, &self.schemas[k].1)
    }

    /// Channel `k`'s JSON message for `row` (`t` and its fields; an empty value is `null`).
    pub fn message(&self, k: usize, row: &[f64]) -> String {
        let mut msg = serde_json::Map::new();
        msg.insert("t".into(), serde_json::json!(row[0]));
        for (name, c, integer) in &self.fields[k] {
            let v = row[*c];
            let j = if v.is_nan() {
                serde_json::Value::Null
            } else if *integer {
                serde_json::json!(v as u64)
            } else {
                serde_json::json!(v)
            };
            msg.insert(name.clone(), j);
        }
        serde_json::Value::Object(msg).to_string()
    }
}

/// A row's sample time `t` (s) as ns from the run's first state (0 for a time that is not one).
pub fn stamp_ns(t: f64) -> u64 {
    if t.is_finite() && t >= 0.0 {
        (t * 1e9).round() as u64
    } else {
        0
    }
}

/// An MCAP file of a loop's log: [`LogChannels`] with JSON schemas, one JSON message per row
/// and channel, stamped with the row's sample time; the controller and units as metadata. A run
/// of several joints has each per-joint field once per joint (`theta_1`, …; on `/gains`, `K0_1`, …).
pub struct McapLog {
    w: mcap::Writer<BufWriter<File>>,
    ids: [u16; MCAP_CHANNELS.len()],
    channels: LogChannels,
    seq: u32,
}

impl McapLog {
    /// Creates `path` for a run of `controller` over `joints` joints whose adapted gains are
    /// `gains` (in order) and whose parameters are `params` (the report's `controller_params`).
    pub fn create(path: &Path, controller: &str, gains: &[&str], params: &serde_json::Value, joints: usize) -> io::Result<Self> {
        let layout = LogLayout::new(joints);
        let file = File::create(path).map_err(|e| io::Error::new(e.kind(), format!("cannot create {}: {e}", path.display())))?;
        let opts = mcap::WriteOptions::new()
            .compression(None)
            .library(format!("tlsmc-rt {}", env!("CARGO_PKG_VERSION")));
        let mut w = opts.create(BufWriter::new(file)).map_err(mcap_err)?;
        let mut ids = [0u16; MCAP_CHANNELS.len()];
        let channels = LogChannels::new(gains, joints);
        let units = layout.units();
        for (k, id) in ids.iter_mut().enumerate() {
            let (name, schema) = channels.schema(k);
            let sid = w.add_schema(name, "jsonschema", schema.as_bytes()).map_err(mcap_err)?;
            *id = w
                .add_channel(sid, LogChannels::topic(k), "json", &BTreeMap::new())
                .map_err(mcap_err)?;
        }
        let columns = layout.columns();
        let unit_map: BTreeMap<&str, &str> = columns.iter().map(String::as_str).zip(units.iter().copied()).collect();
        let mut meta = BTreeMap::new();
        meta.insert("controller".to_string(), controller.to_string());
        meta.insert("controller_params".to_string(), params.to_string());
        meta.insert("gains".to_string(), gains.join(","));
        meta.insert("joints".to_string(), joints.to_string());
        meta.insert("columns".to_string(), columns.join(","));
        meta.insert("units".to_string(), serde_json::json!(unit_map).to_string());
        w.write_metadata(&mcap::records::Metadata {
            name: "tlsmc".into(),
            metadata: meta,
        })
        .map_err(mcap_err)?;
        Ok(Self { w, ids, channels, seq: 0 })
    }

    /// One message per channel for `row` (an empty value is `null`).
    pub fn write(&mut self, row: &[f64]) -> io::Result<()> {
        let stamp = stamp_ns(row[0]);
        for (k, id) in self.ids.iter().enumerate() {
            let header = mcap::records::MessageHeader {
                channel_id: *id,
                sequence: self.seq,
                log_time: stamp,
                publish_time: stamp,
            };
            let data = self.channels.message(k, row);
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

/// Writes `rows` (each at least [`LogLayout::width`] long) of a run over `joints` joints to
/// `path` as MCAP (what [`spawn_logger`] writes during a run).
pub fn write_mcap<'a>(
    path: &Path,
    rows: impl IntoIterator<Item = &'a [f64]>,
    controller: &str,
    gains: &[&str],
    params: &serde_json::Value,
    joints: usize,
) -> io::Result<()> {
    let mut m = McapLog::create(path, controller, gains, params, joints)?;
    for row in rows {
        m.write(row)?;
    }
    m.finish()
}

/// One row of the sample log, with room for 7 joints; a run of `N` joints fills the first
/// [`log_width`]`(N)` values ([`LogLayout`]).
pub type Row = [f64; ROW_MAX];

/// One CSV line of the first `layout.width()` values of `row` (an empty field: no value).
pub fn write_csv_row(w: &mut impl Write, row: &[f64], layout: LogLayout) -> io::Result<()> {
    for (i, v) in row.iter().take(layout.width()).enumerate() {
        if i > 0 {
            w.write_all(b",")?;
        }
        if v.is_nan() {
            // An empty field: no value this row (e.g. no new round trip).
        } else if layout.is_integer(i) {
            write!(w, "{}", *v as u64)?;
        } else {
            write!(w, "{v}")?;
        }
    }
    w.write_all(b"\n")
}

/// Starts the thread that drains the ring to a CSV file (header [`LogLayout::columns`]) and an
/// MCAP file, each if given; it returns the rows it took.
pub fn spawn_logger(
    mut rx: Consumer<ROW_MAX>,
    path: Option<&Path>,
    mut mcap: Option<McapLog>,
    layout: LogLayout,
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
            writeln!(w, "{}", layout.columns().join(","))?;
        }
        let mut rows = 0u64;
        loop {
            let gone = rx.producer_gone();
            let mut any = false;
            while let Some(row) = rx.pop() {
                any = true;
                rows += 1;
                if let Some(w) = out.as_mut() {
                    write_csv_row(w, &row, layout)?;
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
/// it returns the first `width` values of every row, in order, one after the other.
pub fn spawn_collector(mut rx: Consumer<ROW_MAX>, capacity: usize, width: usize) -> io::Result<JoinHandle<Vec<f64>>> {
    std::thread::Builder::new().name("tlsmc-log".into()).spawn(move || {
        let mut rows = Vec::with_capacity(capacity * width);
        loop {
            let gone = rx.producer_gone();
            let mut any = false;
            while let Some(row) = rx.pop() {
                any = true;
                rows.extend_from_slice(&row[..width]);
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
    fn one_joint_is_the_unsuffixed_columns_and_more_name_each_joint() {
        assert_eq!(LogLayout::new(1).columns(), LOG_COLUMNS.map(String::from).to_vec());
        for n in 1..=MAX_JOINTS {
            let l = LogLayout::new(n);
            let cols = l.columns();
            assert_eq!(cols.len(), log_width(n));
            assert!(cols.iter().all(|c| !c.is_empty()), "{cols:?}");
            let mut unique = cols.clone();
            unique.sort();
            unique.dedup();
            assert_eq!(unique.len(), cols.len(), "each column once");
            if n > 1 {
                assert_eq!(l.index("theta", 1).map(|i| cols[i].as_str()), Some("theta_2"));
                assert_eq!(cols[l.index("gain3", n - 1).unwrap()], format!("gain3_{n}"));
                assert_eq!(cols[l.index("status", 0).unwrap()], "status");
            }
        }
        assert_eq!(LogLayout::new(7).width(), ROW_MAX);
    }

    fn rows(width: usize) -> Vec<Row> {
        (0..300u32)
            .map(|k| {
                let mut r: Row = core::array::from_fn(|i| f64::from(k) * 0.5 + i as f64 / 7.0);
                r[0] = f64::from(k) * 1e-3;
                r[width - 1] = f64::NAN; // RLTDE-like: unused gain channels stay empty
                if k % 3 == 0 {
                    r[width / 2] = f64::NAN;
                }
                r
            })
            .collect()
    }

    #[test]
    fn an_mcap_log_reads_back_row_for_row() {
        for joints in [1, 2, 7] {
            let layout = LogLayout::new(joints);
            let path = std::env::temp_dir().join(format!("tlsmc-log-test-{}-{joints}.mcap", std::process::id()));
            let rows = rows(layout.width());
            let params = serde_json::json!({"m_bar": 0.02, "k0_var_max": null});
            write_mcap(&path, rows.iter().map(|r| &r[..]), "Proposed", &["K0", "K1"], &params, joints).unwrap();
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
                // (field, column) pairs as a reader would name them.
                let mut named: Vec<(String, usize)> = Vec::new();
                for (g, col) in cols.iter().enumerate() {
                    if topic == "/gains" && g >= 2 {
                        continue;
                    }
                    let reps = if LogLayout::per_joint(col) { joints } else { 1 };
                    for j in 0..reps {
                        let base = if topic == "/gains" { ["K0", "K1"][g] } else { col };
                        let name = if reps == 1 || joints == 1 {
                            base.to_string()
                        } else {
                            format!("{base}_{}", j + 1)
                        };
                        named.push((name, layout.index(col, j).unwrap()));
                    }
                }
                for (row, m) in rows.iter().zip(msgs) {
                    assert_eq!(m["t"].as_f64(), Some(row[0]));
                    assert_eq!(m.as_object().unwrap().len(), named.len() + 1, "{topic}");
                    for (name, c) in &named {
                        let want = row[*c];
                        match m[name].as_f64() {
                            Some(v) if layout.is_integer(*c) => assert_eq!(v, want.trunc()),
                            Some(v) => assert_eq!(v, want, "{topic} {name}"),
                            None => assert!(want.is_nan(), "{joints} joints: {topic} {name}"),
                        }
                    }
                }
            }
        }
    }
}
