//! Each scenario of the library for real: `telepass run` with three
//! processes over iceoryx2, the devices picked from the config's
//! `[scenario] kind`, both sides at 1 kHz, the scenario's own rows and
//! metrics in the report.

#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

use testkit::*;

/// `telepass run` of a preset for `duration` with one mode; its report.
fn run_preset(
    name: &str,
    pc: &str,
    duration: &str,
    extra: &[&str],
) -> (Scratch, serde_json::Value) {
    let dir = scratch(name);
    let config = preset(name).display().to_string();
    let out = dir.join("out");
    let mut args = vec![
        "run",
        "--config",
        &config,
        "--duration",
        duration,
        "--pc",
        pc,
        "--out",
        out.to_str().unwrap(),
        "--namespace",
    ];
    let namespace = ns(name);
    args.push(&namespace);
    args.extend_from_slice(extra);
    let o = telepass(&args);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let r = report(&out);
    (dir, r)
}

fn csv(path: &std::path::Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    (header, rows)
}

fn col(header: &[String], name: &str) -> usize {
    header
        .iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("no column {name} in {header:?}"))
}

/// Both loops ran at 1 kHz for the whole run, nothing was rejected on any
/// hop, nothing failed.
fn check_timing(r: &serde_json::Value, steps: u64) {
    let t = &r["runs"][0]["timing"];
    for side in ["master", "slave"] {
        let cycles = t[side]["cycles"].as_u64().unwrap();
        let missed = t[side]["missed_deadlines"].as_u64().unwrap();
        assert!(
            (steps - 2..=steps).contains(&(cycles + missed)),
            "{side}: {cycles} + {missed}"
        );
    }
    for hop in [
        "master_to_shim",
        "shim_to_slave",
        "slave_to_shim",
        "shim_to_master",
    ] {
        assert_eq!(t["hops"][hop]["rejected"], 0, "{hop}: {}", t["hops"][hop]);
        assert!(t["hops"][hop]["delivered"].as_u64().unwrap() > 0, "{hop}");
    }
    assert_eq!(r["faults"], serde_json::json!([]));
}

#[test]
fn two_mass_pd_runs_for_real() {
    let (dir, r) = run_preset("two_mass_pd", "tdpa", "3s", &[]);
    assert_eq!(r["config"]["scenario"]["kind"], "two_mass_pd");
    check_timing(&r, 3000);
    let m = &r["runs"][0]["metrics"];
    assert!(r["runs"][0].get("human_effort_nms").is_none());
    assert!(m["master_steps"].as_u64().unwrap() > 2900, "{m}");
    // A push of 0.1 m/s against a stable coupling (0.1 s of 0.206): the
    // masses stay within centimetres of each other.
    assert!(m["peak_difference_m"].as_f64().unwrap() < 0.05, "{m}");
    let out = dir.join("out/tdpa");
    let (h, slave) = csv(&out.join("slave.csv"));
    let (x, rx) = (col(&h, "x_slave_m"), col(&h, "x_master_rx_m"));
    let last = slave.last().unwrap();
    // The slave was pulled along, and heard the master's motion.
    assert!(last[x] > 0.005 && last[rx] > 0.005, "{last:?}");
    let (h, master) = csv(&out.join("master.csv"));
    assert!(master.len() > 2900 && h[0] == "t_s");
    assert!(master.iter().any(|row| row[col(&h, "x_slave_rx_m")] > 0.0));
}

#[test]
fn wall_contact_runs_for_real() {
    // Recorded: the scenario's devices replay it bit for bit.
    let scratch_rec = scratch("wall_contact_rec");
    let file = scratch_rec.join("wall.mcap");
    let (dir, r) = run_preset(
        "wall_contact",
        "tdpa",
        "3s",
        &["--record", file.to_str().unwrap()],
    );
    assert_eq!(r["config"]["scenario"]["kind"], "wall_contact");
    check_timing(&r, 3000);
    let m = &r["runs"][0]["metrics"];
    // The slave reached the wall (at ~0.55 s plus the delay).
    let first = m["first_contact_s"].as_f64().unwrap();
    assert!((0.4..1.5).contains(&first), "{m}");
    let out = dir.join("out/tdpa");
    // The contact force crossed the wire (in lbf) and back (in N).
    let (h, master) = csv(&out.join("master.csv"));
    let f = col(&h, "f_contact_rx_n");
    let peak = master.iter().map(|row| row[f]).fold(0.0, f64::max);
    assert!(peak > 1.0, "largest reflected force {peak} N");
    let (h, slave) = csv(&out.join("slave.csv"));
    assert!(slave.iter().any(|row| row[col(&h, "f_contact_n")] > 1.0));
    assert!(
        out.parent()
            .unwrap()
            .join("plots/contact_tdpa.png")
            .exists()
    );
    let replay = telepass(&["replay", file.to_str().unwrap()]);
    let verdict = String::from_utf8_lossy(&replay.stdout);
    assert!(
        replay.status.success() && verdict.starts_with("replay matches: "),
        "{verdict}{}",
        String::from_utf8_lossy(&replay.stderr)
    );
    let figs = scratch_rec.join("figs");
    let plot = telepass(&[
        "plot",
        file.to_str().unwrap(),
        "--out",
        figs.to_str().unwrap(),
    ]);
    assert!(
        plot.status.success(),
        "{}",
        String::from_utf8_lossy(&plot.stderr)
    );
    assert!(figs.join("contact_tdpa.png").exists());
}
