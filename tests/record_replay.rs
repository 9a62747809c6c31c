//! A recorded `telepass run` replays through the simulator bit for bit; the
//! same recording with one received sample changed diverges at the row
//! that sample fed; a recording cut short is refused in one line; `plot`
//! redraws the figures from it; and the Python `mcap` reader opens it with
//! every channel and schema.

#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

use testkit::*;

use std::path::Path;

use recording::{Recording, read};
use serde_json::Value;

fn stdout(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn stderr(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// The slave's accepted sample that was the input of its row `row` (the
/// newest received after row − 1's wake, up to row's), by message index.
fn input_of_slave_row(rec: &Recording, row: usize) -> usize {
    let wakes: Vec<u64> = rec
        .on_topic("/ptdpc/slave/rows")
        .map(|(_, m)| {
            serde_json::from_slice::<Value>(&m.data).unwrap()["wake_ns"]
                .as_u64()
                .unwrap()
        })
        .collect();
    let (from, to) = (wakes[row - 1], wakes[row]);
    rec.messages
        .iter()
        .enumerate()
        .rev()
        .filter(|(_, m)| rec.channel(m.channel).unwrap().topic == "/ptdpc/shim_to_slave/received")
        .filter_map(|(i, m)| {
            let v: Value = serde_json::from_slice(&m.data).unwrap();
            let rx = v["rx_ns"].as_u64().unwrap();
            (v["accepted"] == true && rx > from && rx <= to).then_some(i)
        })
        .next()
        .expect("the slave received a command before that row")
}

fn replay(file: &Path) -> std::process::Output {
    telepass(&["replay", file.to_str().unwrap()])
}

#[test]
fn a_recorded_run_replays_exactly_and_a_changed_one_does_not() {
    let name = "record_replay";
    let dir = scratch(name);
    let config = det_config(&dir, 4.0, &[]);
    let out = dir.join("out");
    let file = dir.join("run.mcap");
    let namespace = ns(name);
    let o = run_with(
        &config,
        &out,
        &namespace,
        "ptdpc",
        &["--record", file.to_str().unwrap()],
    );
    assert!(o.status.success(), "{}\n{}", stdout(&o), stderr(&o));
    assert!(stdout(&o).contains("recorded"), "{}", stdout(&o));
    // The processes' own recordings were merged away.
    let procs = out.join("ptdpc").join("processes");
    assert!(recording::read(&file).unwrap().damage.is_none());
    assert!(
        std::fs::read_dir(&procs).unwrap().all(|e| e
            .unwrap()
            .path()
            .extension()
            .is_none_or(|x| x != "mcap"))
    );

    // Every row of both sides, exactly.
    let o = replay(&file);
    let verdict = stdout(&o);
    assert!(o.status.success(), "{verdict}{}", stderr(&o));
    let (_, master_rows) = csv_rows(&out.join("ptdpc").join("master.csv"));
    let (_, slave_rows) = csv_rows(&out.join("ptdpc").join("slave.csv"));
    assert_eq!(
        verdict.trim(),
        format!(
            "replay matches: {} master rows, {} slave rows",
            master_rows.len(),
            slave_rows.len()
        )
    );

    // One command the slave used, changed by 0.01 rad: the replay must
    // diverge at the row it fed, and not before.
    let mut rec = read(&file).unwrap();
    let row = 7;
    let i = input_of_slave_row(&rec, row);
    let mut v: Value = serde_json::from_slice(&rec.messages[i].data).unwrap();
    v["x_m_rad"] = (v["x_m_rad"].as_f64().unwrap() + 0.01).into();
    rec.messages[i].data = serde_json::to_vec(&v).unwrap();
    let changed = dir.join("changed.mcap");
    rec.write_to(&changed).unwrap();
    let o = replay(&changed);
    assert_eq!(o.status.code(), Some(1), "{}", stdout(&o));
    let verdict = stdout(&o);
    assert!(
        verdict.starts_with(&format!(
            "replay diverges: slave (ptdpc, incarnation 0) row {row} "
        )),
        "{verdict}"
    );
    assert!(
        verdict.contains("recorded") && verdict.contains("replayed"),
        "{verdict}"
    );

    // Cut short: one line naming the file, what is wrong and what was read.
    let mut bytes = std::fs::read(&file).unwrap();
    bytes.truncate(bytes.len() * 2 / 3);
    let cut = dir.join("cut.mcap");
    std::fs::write(&cut, &bytes).unwrap();
    let o = replay(&cut);
    assert_eq!(o.status.code(), Some(2));
    let err = stderr(&o);
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(
        err.contains("cut.mcap") && err.contains("damaged recording"),
        "{err}"
    );
    assert!(err.contains("could be read"), "{err}");
    std::fs::write(&cut, b"garbage").unwrap();
    let err = stderr(&replay(&cut));
    assert!(
        err.contains("cut.mcap") && err.contains("not an MCAP file"),
        "{err}"
    );

    // The paper's figures, from the recording alone.
    let figs = dir.join("figs");
    let o = telepass(&[
        "plot",
        file.to_str().unwrap(),
        "--out",
        figs.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let n = std::fs::read_dir(&figs).unwrap().count();
    assert!(n >= 6, "{n} files in {}", figs.display());

    python_reads_every_channel(&file);
    assert_eq!(leftovers(&namespace), Vec::<std::path::PathBuf>::new());
}

/// The Python `mcap` package (pip install mcap) reads the recording: every
/// channel has a JSON Schema and messages that decode as JSON objects.
fn python_reads_every_channel(file: &Path) {
    let script = r#"
import json, sys
from mcap.reader import make_reader
with open(sys.argv[1], "rb") as f:
    r = make_reader(f)
    summary = r.get_summary()
    counts = {}
    for schema, channel, message in r.iter_messages():
        assert schema.encoding == "jsonschema", schema.encoding
        assert channel.message_encoding == "json"
        json.loads(schema.data)
        assert isinstance(json.loads(message.data), dict)
        counts[channel.topic] = counts.get(channel.topic, 0) + 1
    names = [a.name for a in r.iter_attachments()]
    print(json.dumps({"channels": sorted(counts), "counts": counts,
                      "schemas": sorted(s.name for s in summary.schemas.values()),
                      "attachments": names}))
"#;
    let o = std::process::Command::new("python3")
        .args(["-c", script, file.to_str().unwrap()])
        .output()
        .expect("python3");
    assert!(o.status.success(), "python mcap: {}", stderr(&o));
    let v: Value = serde_json::from_slice(&o.stdout).unwrap();
    let channels: Vec<&str> = v["channels"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c.as_str().unwrap())
        .collect();
    let mut want = vec![
        "/ptdpc/master/rows",
        "/ptdpc/master/stats",
        "/ptdpc/slave/rows",
        "/ptdpc/slave/stats",
        "/ptdpc/shim/stats",
    ];
    for hop in [
        "master_to_shim",
        "shim_to_slave",
        "slave_to_shim",
        "shim_to_master",
    ] {
        for end in ["sent", "received"] {
            want.push(Box::leak(format!("/ptdpc/{hop}/{end}").into_boxed_str()));
        }
    }
    want.sort();
    assert_eq!(channels, want, "{v}");
    for s in [
        "telepass.CommandSample",
        "telepass.CommandSample.received",
        "telepass.FeedbackSample",
        "telepass.FeedbackSample.received",
        "telepass.StatsSample",
        "telepass.master.row",
        "telepass.slave.row",
    ] {
        assert!(
            v["schemas"].as_array().unwrap().iter().any(|x| x == s),
            "{s}: {v}"
        );
    }
    assert!(
        v["attachments"]
            .as_array()
            .unwrap()
            .iter()
            .any(|a| a == "config.toml"),
        "{v}"
    );
}
