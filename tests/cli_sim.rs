//! `telepass sim` end to end through the real binary: outputs and their
//! schema, and bad input rejected with one clear message and no output.

#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

use testkit::{csv_header, scratch, telepass};

#[test]
fn sim_writes_report_csvs_and_plots() {
    let tmp = scratch("sim");
    let dir = tmp.path();
    let out = dir.join("out");
    let o = telepass(&["sim", "--pc", "all", "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let table = String::from_utf8_lossy(&o.stdout);
    // The paper's reference columns (constants of crates/report); what the
    // simulated figures must be is crates/sim/tests/paper_reproduction.rs.
    assert!(table.contains("3.45") && table.contains("2.96") && table.contains("0.04975"));

    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(report["config"]["ptdpc"]["master"]["b"], 80.0);
    let runs = report["runs"].as_array().unwrap();
    let pcs: Vec<&str> = runs.iter().map(|r| r["pc"].as_str().unwrap()).collect();
    assert_eq!(pcs, ["off", "ptdpc", "tdpa"]);
    // The table's ratio columns are this run's figures, as in report.json.
    let effort = |i: usize| runs[i]["human_effort_nms"].as_f64().unwrap();
    let effort_row = table
        .lines()
        .find(|l| l.starts_with("human effort"))
        .unwrap();
    for (i, pc) in [(1, "ptdpc"), (2, "tdpa")] {
        let ratio = format!("{:.3}", effort(i) / effort(0));
        assert!(
            effort_row.split_whitespace().any(|c| c == ratio),
            "{pc}/off effort ratio {ratio} not in {effort_row:?}"
        );
    }
    for r in runs {
        for key in [
            "human_effort_nms",
            "iae_command_rad_s",
            "iae_command_without_pc_rad_s",
            "iae_actual_rad_s",
            "simulated_s",
            "wall_s",
        ] {
            assert!(r[key].as_f64().unwrap().is_finite(), "{key} in {r}");
        }
        assert!(r["channel_energy_j"].is_object());
        assert_eq!(r["simulated_s"], 40.0);
    }
    let master = csv_header(&out.join("ptdpc/master.csv"));
    for c in [
        "t_s",
        "x_hd_rad",
        "x_m_rad",
        "v_m_rad_s",
        "f_h_nm",
        "f_mc",
        "po_m",
        "f_pc",
        "f_fb",
    ] {
        assert!(master.iter().any(|h| h == c), "master.csv lacks {c}");
    }
    let slave = csv_header(&out.join("off/slave.csv"));
    for c in [
        "t_s",
        "x_d_rad",
        "v_sc_rad_s",
        "f_s",
        "po_s",
        "v_pc",
        "x_sc_rad",
        "x_sc_without_pc_rad",
        "x_a_rad",
        "wheel_force_lbf",
        "vehicle_speed_m_s",
    ] {
        assert!(slave.iter().any(|h| h == c), "slave.csv lacks {c}");
    }
    let rows = std::fs::read_to_string(out.join("off/master.csv"))
        .unwrap()
        .lines()
        .count();
    assert_eq!(rows, 40_001, "header + one row per 1 kHz step");
    for f in [
        "master_ptdpc.png",
        "slave_off.svg",
        "error_tdpa.png",
        "passivity_ptdpc.png",
        "compare_error.png",
    ] {
        let p = out.join("plots").join(f);
        assert!(
            std::fs::metadata(&p).map(|m| m.len() > 0).unwrap_or(false),
            "missing {}",
            p.display()
        );
    }
}

#[test]
fn same_seed_gives_identical_reports() {
    let tmp = scratch("seed");
    let dir = tmp.path();
    let run = |name: &str, seed: &str| {
        let out = dir.join(name);
        let o = telepass(&[
            "sim",
            "--pc",
            "ptdpc",
            "--seed",
            seed,
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        std::fs::read_to_string(out.join("ptdpc/slave.csv")).unwrap()
    };
    assert_eq!(run("a", "7"), run("b", "7"));
    assert_ne!(run("a", "7"), run("c", "8"));
}

fn assert_rejected(config_text: &str, expect: &[&str]) {
    let tmp = scratch(&format!("bad{}", expect[0].len() + config_text.len()));
    let dir = tmp.path();
    let cfg = dir.join("bad.toml");
    std::fs::write(&cfg, config_text).unwrap();
    let out = dir.join("out");
    let o = telepass(&[
        "sim",
        "--config",
        cfg.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "accepted bad config {config_text:?}");
    for e in expect {
        assert!(err.contains(e), "error {err:?} lacks {e:?}");
    }
    assert!(
        err.contains("bad.toml"),
        "error {err:?} does not name the file"
    );
    assert_eq!(err.trim().lines().count(), 1, "one clear line, got {err:?}");
    assert!(!err.contains("panicked"));
    assert!(
        !out.exists(),
        "a rejected config must leave no output folder"
    );
}

#[test]
fn bad_configs_are_rejected_with_file_line_and_key() {
    assert_rejected(
        "[rates]\nmaster_hz = 1000.0\nbogus = 1\n",
        &["bad.toml:3", "bogus"],
    );
    assert_rejected(
        "[ptdpc.master]\nb = -3.0\n",
        &["bad.toml:2", "ptdpc.master.b"],
    );
    assert_rejected(
        "[wheel]\ninertia_kg_m2 = 0.0\n",
        &["bad.toml:2", "wheel.inertia_kg_m2"],
    );
    assert_rejected("[rates]\nslave_hz = 0\n", &["bad.toml:2", "rates.slave_hz"]);
    assert_rejected(
        "[rates]\nmaster_hz = \"fast\"\n",
        &["bad.toml:2", "master_hz"],
    );
    assert_rejected(
        "[link.forward]\ndelay = \"trace\"\ntrace_file = \"missing.csv\"\n",
        &["bad.toml:3", "link.forward.trace_file", "missing.csv"],
    );
}

#[test]
fn bad_trace_rows_name_the_row_and_line() {
    let tmp = scratch("trace");
    let dir = tmp.path();
    std::fs::write(dir.join("ref.csv"), "t_s,x_rad\n0,0\n1,0.1\n2,abc\n").unwrap();
    std::fs::write(
        dir.join("cfg.toml"),
        "[reference]\nwaveform = \"trace\"\ntrace_file = \"ref.csv\"\n",
    )
    .unwrap();
    let o = telepass(&[
        "sim",
        "--config",
        dir.join("cfg.toml").to_str().unwrap(),
        "--out",
        dir.join("out").to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(err.contains("ref.csv:4"), "{err}");
    assert!(err.contains("x_rad"), "{err}");
    assert!(!dir.join("out").exists());
}

#[test]
fn bad_mode_is_rejected() {
    let o = telepass(&["sim", "--pc", "bogus", "--out", "/nonexistent/never"]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("--pc"));
}
