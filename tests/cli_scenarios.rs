//! The scenario library through the real binary: `analyze` against its
//! analytic answer, `sim` and `sweep` writing each scenario's own columns,
//! figures and metrics, and clear one-line errors for what does not apply.

#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

use std::process::Output;

use testkit::{csv_header, preset, scratch, telepass};

fn stderr_line(o: &Output) -> String {
    let e = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(e.trim_end().lines().count(), 1, "not one line: {e}");
    e
}

#[test]
fn analyze_json_gives_each_mode_and_the_simulated_boundary() {
    let config = preset("two_mass_pd_stiff");
    let o = telepass(&[
        "analyze",
        "--config",
        config.to_str().unwrap(),
        "--json",
        "--max-delay",
        "0.5",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let modes = v["modes"].as_array().unwrap();
    let names: Vec<&str> = modes.iter().map(|m| m["name"].as_str().unwrap()).collect();
    assert_eq!(names, ["difference", "sum"]);
    for m in modes {
        let t = m["critical_delay_s"].as_f64().unwrap();
        let w = m["crossing_rad_s"].as_f64().unwrap();
        let sim = m["simulated_critical_delay_s"].as_f64().unwrap();
        let disc = m["discrete_critical_delay_s"].as_f64().unwrap();
        let bound = m["discretisation_bound_s"].as_f64().unwrap();
        assert!(t > 0.0 && w > 0.0, "{m}");
        assert_eq!(m["simulated_steps"], m["discrete_steps"], "{m}");
        assert!((sim - disc).abs() < 1e-12, "{m}");
        assert!((sim - t).abs() <= bound, "{m}");
    }
    // m = 0.5, b = 1, Kp = 50, Kd = 1: w*^2 = (2 m Kp - b^2 - 2 b Kd) / m^2 = 188.
    let w = v["crossing_rad_s"].as_f64().unwrap();
    assert!((w * w - 188.0).abs() < 1e-9, "{w}");
    let sys = v["simulated_critical_delay_s"].as_f64().unwrap();
    assert_eq!(
        sys,
        modes[0]["simulated_critical_delay_s"].as_f64().unwrap()
    );
    assert_eq!(v["agree"], true);
    assert!(v["tolerance_s"].as_f64().unwrap() > 0.0);
}

#[test]
fn analyze_refuses_a_scenario_without_a_characteristic_equation() {
    for name in ["paper", "wall_contact"] {
        let o = telepass(&["analyze", "--config", preset(name).to_str().unwrap()]);
        assert_eq!(o.status.code(), Some(2));
        let e = stderr_line(&o);
        assert!(
            e.contains(&format!("{name}.toml")) && e.contains("analyze supports two_mass_pd"),
            "{e}"
        );
    }
}

#[test]
fn sim_two_mass_pd_writes_its_own_columns_metrics_and_figures() {
    let tmp = scratch("sim-two-mass");
    let out = tmp.path().join("out");
    let config = preset("two_mass_pd");
    let o = telepass(&[
        "sim",
        "--config",
        config.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let table = String::from_utf8_lossy(&o.stdout);
    assert!(
        table.contains("difference growth q4/q3") && table.contains("tdpa/off"),
        "{table}"
    );

    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(report["config"]["scenario"]["kind"], "two_mass_pd");
    for r in report["runs"].as_array().unwrap() {
        // The vehicle's figures are the vehicle's: none here.
        assert!(r.get("human_effort_nms").is_none(), "{r}");
        let m = &r["metrics"];
        // The preset's delay (0.1 s) is about half the critical one: every mode settles.
        assert!(m["difference_growth"].as_f64().unwrap() <= 1.0, "{r}");
        assert!(m["energy_final_j"].as_f64().unwrap() < m["energy_initial_j"].as_f64().unwrap());
    }
    let master = csv_header(&out.join("off/master.csv"));
    for c in [
        "t_s",
        "x_master_m",
        "v_master_m_s",
        "x_slave_rx_m",
        "f_port_n",
        "e_remote_in_j",
    ] {
        assert!(
            master.iter().any(|h| h == c),
            "master.csv lacks {c}: {master:?}"
        );
    }
    let slave = csv_header(&out.join("tdpa/slave.csv"));
    assert!(slave.iter().any(|h| h == "x_slave_m"), "{slave:?}");
    let rows = std::fs::read_to_string(out.join("tdpa/slave.csv")).unwrap();
    assert_eq!(rows.lines().count(), 1 + 30_000);
    for f in [
        "motion_off.png",
        "energy_tdpa.svg",
        "compare_difference.png",
    ] {
        assert!(out.join("plots").join(f).exists(), "{f}");
    }
}

#[test]
fn sim_wall_contact_and_a_two_mass_sweep() {
    let tmp = scratch("wall-sweep");
    let out = tmp.path().join("wall");
    let o = telepass(&[
        "sim",
        "--config",
        preset("wall_contact").to_str().unwrap(),
        "--pc",
        "tdpa",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stdout).contains("contact losses"));
    let slave = csv_header(&out.join("tdpa/slave.csv"));
    for c in ["f_contact_n", "penetration_m", "x_cmd_m", "v_pc_m_s"] {
        assert!(slave.iter().any(|h| h == c), "slave.csv lacks {c}");
    }
    assert!(out.join("plots/contact_tdpa.png").exists());

    // Kp = 20 (the preset's): T* = 0.206 s, so 0.05 s is stable and 0.3 s is not.
    let sweep = tmp.path().join("sweep");
    let o = telepass(&[
        "sweep",
        "--config",
        preset("two_mass_pd").to_str().unwrap(),
        "--delays",
        "0.05,0.3",
        "--gains",
        "20",
        "--pc",
        "off",
        "--duration",
        "12",
        "--out",
        sweep.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(sweep.join("sweep.csv")).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert!(
        lines[0]
            .starts_with("pc,delay_s,two_mass_pd.kp_n_m,stable,residual_ratio,difference_growth"),
        "{}",
        lines[0]
    );
    assert!(lines[1].starts_with("off,0.05,20,true,"), "{}", lines[1]);
    assert!(lines[2].starts_with("off,0.3,20,false,"), "{}", lines[2]);
    assert!(sweep.join("heatmap_off.png").exists());

    // The robustness study draws the vehicle's parameters only.
    let o = telepass(&[
        "sweep",
        "--perturb",
        "--config",
        preset("two_mass_pd").to_str().unwrap(),
        "--out",
        tmp.path().join("p").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr_line(&o).contains("--perturb draws the vehicle's plant parameters"));
}

/// `--gain-key` makes the grid's second axis (and the heat maps) any config
/// key, here the passivity controller's impedance b; its values reach the
/// controller (b = 1 and b = 100 give different runs at one delay).
#[test]
fn sweep_gain_axis_over_any_config_key() {
    let tmp = scratch("gain-key");
    let sweep = tmp.path().join("sweep");
    let o = telepass(&[
        "sweep",
        "--config",
        preset("two_mass_pd").to_str().unwrap(),
        "--gain-key",
        "ptdpc.master.b",
        "--gains",
        "1,100",
        "--delays",
        "0.3",
        "--pc",
        "ptdpc",
        "--duration",
        "12",
        "--out",
        sweep.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stdout).contains("highest stable ptdpc.master.b per delay"));
    let text = std::fs::read_to_string(sweep.join("sweep.csv")).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert!(
        lines[0].starts_with("pc,delay_s,ptdpc.master.b,stable,"),
        "{}",
        lines[0]
    );
    assert_eq!(lines.len(), 3, "{text}");
    assert!(lines[1].starts_with("ptdpc,0.3,1,"), "{}", lines[1]);
    assert!(lines[2].starts_with("ptdpc,0.3,100,"), "{}", lines[2]);
    let rest = |l: &str| l.splitn(4, ',').nth(3).unwrap().to_string();
    assert_ne!(
        rest(lines[1]),
        rest(lines[2]),
        "b did not reach the controller"
    );
    assert!(sweep.join("heatmap_ptdpc.png").exists());

    // Without values, or with a key the config does not have: one line, exit 2.
    let config = preset("two_mass_pd");
    let base = [
        "sweep",
        "--config",
        config.to_str().unwrap(),
        "--delays",
        "0.3",
        "--out",
    ];
    let out = tmp.path().join("x");
    let mut args = base.to_vec();
    args.extend([out.to_str().unwrap(), "--gain-key", "ptdpc.master.b"]);
    let o = telepass(&args);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr_line(&o).contains("give its values with --gains"));
    let mut args = base.to_vec();
    args.extend([
        out.to_str().unwrap(),
        "--gain-key",
        "ptdpc.master.nope",
        "--gains",
        "1",
    ]);
    let o = telepass(&args);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr_line(&o).contains("nope"));
    assert!(!out.exists());
}
