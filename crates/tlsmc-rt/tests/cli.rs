//! The binaries' command line as a user meets it: `--help` from the one option table, a clean run
//! that counts no real watchdog trip, the window warning, and an MCAP log that holds every CSV row.

mod common;

use std::collections::BTreeMap;
use std::time::Duration;

use common::{free_addr, json, read_log, s, serial_guard, spawn, tmp, wait, LOOP, TARGET};
use tlsmc_rt::log::{LOG_COLUMNS, MCAP_CHANNELS};
use tlsmc_rt::options::{LOOP as LOOP_SPEC, TARGET as TARGET_SPEC};

#[test]
fn help_lists_every_option_with_its_default() {
    for (bin, spec) in [(LOOP, &LOOP_SPEC), (TARGET, &TARGET_SPEC)] {
        let out = std::process::Command::new(bin).arg("--help").output().unwrap();
        assert!(out.status.success());
        let help = String::from_utf8(out.stdout).unwrap();
        for o in spec.options {
            let line = help
                .lines()
                .find(|l| l.trim_start().starts_with(&format!("--{} ", o.flag)) || l.trim() == format!("--{}", o.flag))
                .unwrap_or_else(|| panic!("{bin}: no line for --{}", o.flag));
            assert!(line.contains(&o.help()), "{line}");
            if o.default != tlsmc_rt::options::Value::None {
                assert!(line.ends_with(&format!("(default: {})", o.default)), "{line}");
            }
        }
        for d in spec.deprecated {
            assert!(help.contains(&format!("--{}", d.flag)) && help.contains(d.instead), "{help}");
        }
    }
}

/// A clean run: no real watchdog trip on either side (the target's one trip after the loop left
/// is counted apart), the window warning said, and the MCAP log row for row the CSV log.
#[test]
fn a_clean_run_counts_no_real_trip_warns_of_its_window_and_logs_mcap() {
    let _g = serial_guard();
    let (t_addr, l_addr) = (free_addr(), free_addr());
    let target = spawn(TARGET, &[s("--udp"), s(t_addr), s("--peer"), s(l_addr), s("--duration"), s(30)]);
    let (csv, mcap) = (tmp("cli-clean.csv"), tmp("cli-clean.mcap"));
    let lp = spawn(
        LOOP,
        &[
            s("--udp"),
            s(t_addr),
            s("--bind"),
            s(l_addr),
            s("--duration"),
            s(3),
            // Generous, so that a stall of this shared VM is not a trip: a clean run is the point.
            s("--watchdog-us"),
            s(200_000),
            s("--stale-periods"),
            s(1000),
            s("--log"),
            csv.display().to_string(),
            s("--mcap"),
            mcap.display().to_string(),
        ],
    );
    let out = wait(lp, Duration::from_secs(30));
    // Past the target's idle time, so its one trip is settled as the loop leaving.
    std::thread::sleep(Duration::from_millis(1200));
    common::sigterm(&target);
    let tgt = json(&wait(target, Duration::from_secs(10)));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    let rep = json(&out);
    assert_eq!(rep["exit_reason"], "duration", "{rep:#}");
    assert_eq!(
        (&rep["watchdog_trips"], &rep["watchdog_trips_startup"]),
        (&0.into(), &0.into()),
        "{rep:#}"
    );
    assert_eq!(tgt["watchdog_trips"], 0, "{tgt:#}");
    assert_eq!(tgt["watchdog_trips_controller_left"], 1, "{tgt:#}");
    assert_eq!(tgt["spin"]["spin_us"], 50);
    // What real time was asked for and what was granted are in both reports.
    for r in [&rep, &tgt] {
        assert_eq!(r["realtime"]["requested"], "auto", "{r:#}");
        assert!(r["realtime"]["sched_fifo"].is_string(), "{r:#}");
    }
    // A 3 s run ends before the 5–8 s window: said on stderr and in the report.
    assert!(
        err.contains("warning: the run (3 s) ends before the tracking window (5–8 s)"),
        "{err}"
    );
    assert!(rep["tracking"]["ma_deg"].is_null());
    assert!(rep["tracking"]["warning"].as_str().unwrap().contains("no MA/RMS"));

    let (header, rows) = read_log(&csv);
    assert_eq!(header, LOG_COLUMNS);
    assert_eq!(rows.len(), 3000);
    let gains: Vec<String> = rep["log"]["gains"]
        .as_array()
        .unwrap()
        .iter()
        .map(|g| g.as_str().unwrap().to_string())
        .collect();
    assert_eq!(gains, ["K0", "K1", "K2"]);
    let bytes = std::fs::read(&mcap).unwrap();
    // The metadata carry the parameters the report lists.
    let meta = mcap::read::LinearReader::new(&bytes)
        .unwrap()
        .find_map(|r| match r.unwrap() {
            mcap::records::Record::Metadata(m) => Some(m),
            _ => None,
        })
        .unwrap();
    let params: serde_json::Value = serde_json::from_str(&meta.metadata["controller_params"]).unwrap();
    assert_eq!(params, rep["controller_params"]);
    let mut by_topic: BTreeMap<String, Vec<serde_json::Value>> = BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        by_topic
            .entry(m.channel.topic.clone())
            .or_default()
            .push(serde_json::from_slice(&m.data).unwrap());
    }
    let col = |name: &str| LOG_COLUMNS.iter().position(|c| *c == name).unwrap();
    for (topic, cols) in MCAP_CHANNELS {
        let msgs = &by_topic[topic];
        assert_eq!(msgs.len(), rows.len(), "{topic}");
        for (row, m) in rows.iter().zip(msgs) {
            assert_eq!(m["t"].as_f64().unwrap(), row[0].parse::<f64>().unwrap());
            for (k, c) in cols.iter().enumerate() {
                let field = if topic == "/gains" { gains[k].as_str() } else { c };
                let cell = &row[col(c)];
                match m[field].as_f64() {
                    Some(v) => assert_eq!(v, cell.parse::<f64>().unwrap(), "{topic} {field}"),
                    None => assert!(cell.is_empty(), "{topic} {field}: null for {cell:?}"),
                }
            }
        }
    }
}
