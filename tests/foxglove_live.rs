//! A live `telepass run --foxglove` seen through a client nobody here wrote:
//! the official `@foxglove/ws-protocol` client (npm, 0.8) in
//! `tests/foxglove/check_live.mjs`, with ajv validating every message
//! against its channel's JSON Schema, while four bad clients misbehave
//! beside it (never reads, garbage, cut mid-frame, no handshake). The same
//! run is recorded, and every topic and field the layout
//! `docs/foxglove-layout.json` names must be in the recording too.
//!
//! Full rate, judged by steps, not by a clock: the client collects the
//! master's rows until they span 1,500 steps (and every topic gave a few
//! messages), and every step of that span in the run's own `master.csv`
//! must have reached it, once, with the value the run wrote. A failure
//! names the cause: the writer's account (`viewer_frames.shed` in its
//! result), the viewer's seq gaps (`viewer: lost N telemetry frames from
//! the master`), or the SDK's outbox for this client (`outbox for client …
//! full`: its per-client queue drops the oldest and counts nothing).
//!
//! Needs node and `npm ci --prefix tests/foxglove` (`.ci/run` does both).

#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

use std::collections::BTreeMap;
use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Command, Stdio};

use testkit::*;

const LAYOUT: &str = "docs/foxglove-layout.json";

/// Every `/mode/x/y.field` path of the layout's panels, and each user
/// script's input topics (as `topic.t_s`).
fn layout_paths(layout: &serde_json::Value) -> Vec<(String, String)> {
    fn walk(v: &serde_json::Value, out: &mut Vec<String>) {
        match v {
            serde_json::Value::Array(a) => a.iter().for_each(|x| walk(x, out)),
            serde_json::Value::Object(o) => o.values().for_each(|x| walk(x, out)),
            serde_json::Value::String(s)
                if s.starts_with('/') && !s.starts_with("/studio_script/") && s.contains('.') =>
            {
                out.push(s.clone())
            }
            _ => {}
        }
    }
    let mut paths = Vec::new();
    walk(&layout["configById"], &mut paths);
    for node in layout["userNodes"]
        .as_object()
        .into_iter()
        .flat_map(|o| o.values())
    {
        let src = node["sourceCode"].as_str().unwrap_or_default();
        let inputs = src
            .split("inputs = [")
            .nth(1)
            .and_then(|s| s.split(']').next());
        for t in inputs.into_iter().flat_map(|s| s.split(',')) {
            paths.push(format!("{}.t_s", t.trim().trim_matches('"')));
        }
    }
    paths
        .into_iter()
        .map(|p| {
            let (topic, field) = p.split_once('.').unwrap();
            (topic.to_string(), field.to_string())
        })
        .collect()
}

/// The run's master rows in a mode: step (t_s × 1 kHz) → t_s.
fn csv_steps(csv: &Path) -> BTreeMap<u64, f64> {
    let mut r = csv::Reader::from_path(csv).unwrap();
    let col = r
        .headers()
        .unwrap()
        .iter()
        .position(|h| h == "t_s")
        .unwrap();
    r.records()
        .map(|rec| {
            let t_s: f64 = rec.unwrap()[col].parse().unwrap();
            ((t_s * 1000.0).round() as u64, t_s)
        })
        .collect()
}

/// Frames the viewer said it lost from `role` (`viewer: lost N telemetry
/// frames from the ROLE`).
fn said_lost(said: &str, role: &str) -> u64 {
    said.lines()
        .filter_map(|l| l.strip_prefix("viewer: lost "))
        .filter(|l| l.contains(&format!("frames from the {role} ")))
        .filter_map(|l| l.split(' ').next()?.parse::<u64>().ok())
        .sum()
}

/// The layout's paths that the recording lacks (topic, or field in its schema).
fn missing_in_recording(mcap: &Path, layout: &serde_json::Value) -> Vec<String> {
    let rec = recording::read(mcap).unwrap();
    let mut missing = Vec::new();
    for (topic, field) in layout_paths(layout) {
        let found = rec.channels.values().any(|c| {
            c.topic == topic
                && serde_json::from_slice::<serde_json::Value>(&c.schema)
                    .is_ok_and(|v| v["properties"].get(&field).is_some())
        });
        if !found {
            missing.push(format!("{topic}.{field}"));
        }
    }
    missing
}

#[test]
fn the_npm_client_sees_a_live_run_at_full_rate_beside_bad_clients() {
    let node_dir = root().join("tests/foxglove");
    assert!(
        node_dir.join("node_modules/@foxglove/ws-protocol").exists(),
        "the npm client is missing: npm ci --prefix tests/foxglove (.ci/run does it)"
    );
    let dir = scratch("foxglove_live");
    let namespace = ns("foxglove_live");
    let config = det_config(&dir, 8.0, &[]);
    let out = dir.join("out");
    let mcap = dir.join("run.mcap");
    let mut child = Command::new(bin())
        .args(["run", "--config"])
        .arg(&config)
        // The preset's modes: off, then ptdpc (the layout's two tabs).
        .args(["--namespace", &namespace, "--foxglove", "127.0.0.1:0"])
        .arg("--out")
        .arg(&out)
        .arg("--record")
        .arg(&mcap)
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(child.stdout.take().unwrap()).lines();
    let run = KillOnDrop(Some(child));
    // The readiness signal: the server says where it listens.
    let url = lines
        .by_ref()
        .map_while(Result::ok)
        .find_map(|l| {
            l.split_once("on ws://")
                .map(|(_, rest)| format!("ws://{}", rest.split(' ').next().unwrap_or("")))
        })
        .expect("the server's address line");
    let rest = std::thread::spawn(move || lines.map_while(Result::ok).collect::<Vec<_>>());
    let topics = [
        "/ptdpc/master/rows",
        "/ptdpc/slave/rows",
        "/ptdpc/master_to_shim/sent",
        "/ptdpc/master_to_shim/received",
        "/ptdpc/shim_to_slave/received",
        "/ptdpc/slave_to_shim/sent",
        "/ptdpc/master/stats",
        "/ptdpc/shim/stats",
        "/status/master",
        "/config",
    ];
    let client = Command::new("node")
        .current_dir(&node_dir)
        .arg("check_live.mjs")
        .arg(&url)
        .args([
            "--topics",
            &topics.join(","),
            "--rows",
            "/ptdpc/master/rows",
        ])
        // Until the rows span 1,500 steps and each topic gave a message
        // (stats come 4 a second, from writers that a loaded machine may
        // hold up for seconds), at most 20 s: never a rate.
        .args(["--steps", "1500", "--each", "1", "--timeout-s", "20"])
        .args(["--bad", "--layout"])
        .arg(root().join(LAYOUT))
        .output()
        .expect("node (apt install nodejs npm)");
    let report = String::from_utf8_lossy(&client.stdout).to_string();
    let out_run = run.wait();
    let said = rest.join().unwrap().join("\n");
    assert!(
        client.status.success(),
        "the npm client failed: {report}\n{}\nthe run said:\n{said}",
        String::from_utf8_lossy(&client.stderr)
    );
    let v: serde_json::Value = serde_json::from_str(report.trim()).unwrap();
    assert_eq!(v["negotiated"], "foxglove.sdk.v1");
    // The steps the client got, against the run's own rows.
    let run_rows = csv_steps(&out.join("ptdpc/master.csv"));
    let got: Vec<(u64, f64)> = v["rows"]["steps"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| (p[0].as_u64().unwrap(), p[1].as_f64().unwrap()))
        .collect();
    let (first, last) = (got[0].0, got[got.len() - 1].0);
    let mut seen = BTreeMap::new();
    for (step, t_s) in &got {
        // Each once, and the row the run wrote for that step.
        assert!(seen.insert(*step, *t_s).is_none(), "step {step} came twice");
        let want = run_rows.get(step);
        assert!(
            want.is_some_and(|w| (w - t_s).abs() < 1e-9),
            "step {step} (t_s {t_s}): the run wrote {want:?}"
        );
    }
    let missing: Vec<u64> = run_rows
        .range(first..=last)
        .map(|(s, _)| *s)
        .filter(|s| !seen.contains_key(s))
        .collect();
    let skipped = (last - first + 1) - run_rows.range(first..=last).count() as u64;
    let lost = said_lost(&said, "master");
    // The writer's own account of what it published and shed.
    let master: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(out.join("ptdpc/processes/master-0.json")).unwrap(),
    )
    .unwrap();
    let vf = &master["viewer_frames"];
    eprintln!("master writer, live frames: {vf}");
    // The SDK names the client whose outbox overflowed (the never-reading
    // bad client's does, always): only this client's counts here.
    let me = v["client"].as_str().unwrap();
    let sdk_dropped = said.contains(&format!("outbox for client {me} full"));
    eprintln!(
        "client: steps {first}..={last}: {} rows, {} missing, {skipped} skipped by the loop; \
         viewer said {lost} master frames lost; SDK said outbox full: {sdk_dropped}",
        got.len(),
        missing.len()
    );
    // Full rate: every step the run wrote in the span the client watched
    // reached it. What went missing is named by its cause: the writer's
    // own account (rows shed past its encoding budget), the viewer's seq
    // gaps, or the SDK's outbox for this client.
    assert!(
        missing.is_empty(),
        "{} rows the run wrote never reached the client (master writer {vf}; viewer lost \
         {lost} master frames; SDK outbox full for this client: {sdk_dropped}): first missing \
         {:?}\n{said}",
        missing.len(),
        &missing[..missing.len().min(10)]
    );
    assert!(vf["messages"].as_u64().unwrap() > 0, "{vf}");
    assert!(v["layout_paths"].as_u64().unwrap() > 10, "{report}");
    // The run was not disturbed, and the server said what it did with the
    // bad clients.
    assert!(out_run.status.success(), "run failed:\n{said}");
    for what in [
        "Invalid message from",
        "handshake failed",
        "Connection closed by client",
    ] {
        assert!(said.contains(what), "no line saying {what:?}:\n{said}");
    }
    // Every row of the run reached its CSV and recording as without a viewer.
    let missing = missing_in_recording(
        &mcap,
        &serde_json::from_str(&std::fs::read_to_string(root().join(LAYOUT)).unwrap()).unwrap(),
    );
    assert!(
        missing.is_empty(),
        "the layout names what the recording lacks: {missing:?}"
    );
    assert_eq!(
        protocol::namespace_leftovers(&namespace)
            .unwrap_or_default()
            .len(),
        0
    );
}
