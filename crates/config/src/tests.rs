//! Whole-pipeline tests: presets, error messages, overrides, round trips.

use std::path::{Path, PathBuf};

use link::{DelayModel, LossModel, ReorderPolicy};
use plant::Waveform;
use ptdpc::PcMode;

use super::*;
use crate::ScenarioKind;

fn rt_config_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../rt-config")
}

fn parse(text: &str) -> Result<Experiment, ConfigError> {
    Experiment::parse(text, "x.toml", Path::new("."))
}

fn err(text: &str) -> String {
    let e = parse(text).expect_err(text).to_string();
    assert!(!e.contains('\n'), "multi-line error: {e}");
    e
}

/// A fresh directory for trace-file tests, removed when dropped.
fn temp_dir() -> tempfile::TempDir {
    tempfile::Builder::new()
        .prefix("telepass-config-test-")
        .tempdir()
        .unwrap()
}

fn ov(pairs: &[(&str, &str)]) -> Vec<(String, String)> {
    pairs
        .iter()
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect()
}

#[test]
fn every_preset_loads_from_disk_and_embedded() {
    for name in PRESET_NAMES {
        let path = rt_config_dir().join(format!("{name}.toml"));
        let mut from_disk = Experiment::load(&path).unwrap_or_else(|e| panic!("{e}"));
        let embedded = Experiment::embedded(name).unwrap();
        assert_eq!(embedded.origin, format!("embedded:{name}.toml"));
        assert_eq!(embedded.name, name);
        from_disk.origin = embedded.origin.clone();
        assert_eq!(from_disk, embedded, "{name}");
        assert_eq!(from_disk.resolved_json(), embedded.resolved_json());
        // Embedded presets cannot resolve trace files.
        assert!(
            !embedded_preset(name).unwrap().contains("trace_file ="),
            "{name}"
        );
    }
    assert!(embedded_preset("nope").is_none());
    let e = Experiment::embedded("nope").unwrap_err().to_string();
    assert!(e.contains("unknown preset `nope`"), "{e}");
}

#[test]
fn embedded_default_is_paper_toml() {
    let mut disk = Experiment::load(&rt_config_dir().join("paper.toml")).unwrap();
    let emb = Experiment::embedded_default().unwrap();
    assert_eq!(emb.origin, "embedded:paper.toml");
    disk.origin = emb.origin.clone();
    assert_eq!(disk, emb);
}

#[test]
fn paper_preset_has_the_papers_values() {
    let e = Experiment::embedded_default().unwrap();
    assert_eq!(e.duration_s, 40.0);
    assert_eq!(e.pc_modes, vec![PcMode::Off, PcMode::Ptdpc]);
    assert_eq!((e.master_hz, e.slave_hz), (1000.0, 5.0));
    assert_eq!(e.master_dt_s(), 1e-3);
    assert_eq!(e.slave_dt_s(), 0.2);
    assert_eq!(
        (e.operator.kp, e.operator.ki, e.operator.kd),
        (5.0, 1.0, 0.9)
    );
    assert_eq!(e.reference.waveform, Waveform::Triangle);
    assert_eq!(
        (e.reference.amplitude_rad, e.reference.period_s),
        (0.25, 10.0)
    );
    assert_eq!(e.wheel.inertia_kg_m2, 0.0286);
    assert_eq!(e.steering.speed_m_s, 0.2);
    assert!((e.feedback_gain_nm_per_lbf - 1.0 / 270.0).abs() < 1e-15);
    assert!((e.steering_ratio - 2.0 / 3.0).abs() < 1e-15);
    assert_eq!(e.master_pc.b, 80.0);
    assert_eq!((e.slave_pc.b, e.slave_pc.v_pc_gain), (5.0, 2.0));
    assert_eq!(
        e.units,
        ObserverUnits {
            master_force: MasterForceUnit::LoadCellLbf,
            slave_force: SlaveForceUnit::Lbf,
            slave_velocity: SlaveVelocityUnit::DegPerS,
        }
    );
    for l in [&e.link_forward, &e.link_backward] {
        assert_eq!(
            l.delay,
            DelayModel::Normal {
                mean_s: 0.15,
                std_s: 0.03,
                min_s: 0.05,
                correlation: 0.5
            }
        );
        assert_eq!(l.loss, LossModel::Bernoulli { p: 0.02 });
        assert_eq!(l.relay_period_s, Some(0.1));
        assert_eq!(l.reorder, ReorderPolicy::DropLate);
    }
    assert_eq!(e.realtime.master_core, Some(1));
    assert_eq!(e.runtime.namespace, "telepass");
}

#[test]
fn other_presets_differ_as_documented() {
    let paper = Experiment::embedded("paper").unwrap();
    let si = Experiment::embedded("paper-si").unwrap();
    assert_eq!(
        si.units,
        ObserverUnits {
            master_force: MasterForceUnit::FeedbackNm,
            slave_force: SlaveForceUnit::Newton,
            slave_velocity: SlaveVelocityUnit::RadPerS,
        }
    );
    // Nothing else differs but the name.
    let mut si_as_paper = si.clone();
    si_as_paper.units = paper.units;
    si_as_paper.name = paper.name.clone();
    si_as_paper.origin = paper.origin.clone();
    assert_eq!(si_as_paper, paper);

    let det = Experiment::embedded("deterministic").unwrap();
    assert_eq!(det.duration_s, 10.0);
    assert_eq!(det.road.noise_lbf, 0.0);
    for l in [&det.link_forward, &det.link_backward] {
        assert_eq!(l.delay, DelayModel::Constant { delay_s: 0.1 });
        assert_eq!(l.loss, LossModel::None);
        assert_eq!(l.relay_period_s, None);
        assert_eq!(l.reorder, ReorderPolicy::DeliverAll);
    }

    let soak = Experiment::embedded("soak").unwrap();
    assert_eq!(soak.duration_s, 3600.0);
    assert_eq!(soak.runtime.namespace, "telepass_soak");
    for l in [&soak.link_forward, &soak.link_backward] {
        assert_eq!(
            l.delay,
            DelayModel::Uniform {
                min_s: 0.05,
                max_s: 0.25,
                correlation: 0.3
            }
        );
        assert!(matches!(l.loss, LossModel::GilbertElliott { .. }));
        assert_eq!(l.relay_period_s, None);
        assert_eq!(l.reorder, ReorderPolicy::DeliverAll);
    }
}

#[test]
fn empty_file_takes_the_defaults() {
    let e = parse("").unwrap();
    let paper = Experiment::embedded_default().unwrap();
    assert_eq!(e.master_pc, paper.master_pc);
    assert_eq!(e.units, paper.units);
    assert_eq!(e.link_forward.delay, paper.link_forward.delay);
    // Absent = off for the optional keys.
    assert_eq!(e.link_forward.relay_period_s, None);
    assert_eq!(e.realtime.master_core, None);
    assert_eq!(e.realtime.master_priority, 80);
    assert_eq!(e.runtime.restart, RestartPolicy::OnFailure);
    assert_eq!(e.realtime.overrun_policy, OverrunPolicy::Skip);
    assert_eq!(e.output.dir, PathBuf::from("out"));
    // Integers are fine where a float is expected.
    assert_eq!(
        parse("[experiment]\nduration_s = 12").unwrap().duration_s,
        12.0
    );
}

#[test]
fn value_errors_name_file_line_column_and_key() {
    assert_eq!(
        err("[rates]\nmaster_hz = 1000\n\n[ptdpc.master]\nb = -3\n"),
        "x.toml:5:5: ptdpc.master.b: must be > 0 (got -3)"
    );
    assert_eq!(
        err("[wheel]\ninertia_kg_m2 = 0.0\n"),
        "x.toml:2:17: wheel.inertia_kg_m2: must be > 0 (got 0)"
    );
    // Dotted keys locate just as well.
    assert_eq!(
        err("ptdpc.slave.b = 0\n"),
        "x.toml:1:17: ptdpc.slave.b: must be > 0 (got 0)"
    );
    assert_eq!(
        err("[rates]\nslave_hz = 2000\n"),
        "x.toml:2:12: rates.slave_hz: must be <= rates.master_hz (got 2000 > 1000)"
    );
    assert_eq!(
        err("[link.backward]\nloss_p = 1.5\n"),
        "x.toml:2:10: link.backward.loss_p: must be in [0, 1] (got 1.5)"
    );
    assert_eq!(
        err("[link.forward]\ncorrelation = 1\n"),
        "x.toml:2:15: link.forward.correlation: must be in [0, 1) (got 1)"
    );
    assert_eq!(
        err("[link.forward]\ndelay = \"uniform\"\nmin_s = 0.4\nmax_s = 0.3\n"),
        "x.toml:3:9: link.forward.min_s: must be <= link.forward.max_s (got 0.4 > 0.3)"
    );
    assert_eq!(
        err("[realtime]\nmaster_priority = 100\n"),
        "x.toml:2:19: realtime.master_priority: must be in 1..=99 (got 100)"
    );
    assert!(
        err("[realtime]\nshim_priority = 0\n")
            .contains("realtime.shim_priority: must be in 1..=99")
    );
    assert!(
        err("[experiment]\nseed = -1\n").starts_with("x.toml:2:8: experiment.seed: must be in 0..")
    );
    assert!(
        err("[runtime]\nnamespace = \"a b\"\n").starts_with(
            "x.toml:2:13: runtime.namespace: must be 1..=32 characters of [A-Za-z0-9_-]"
        )
    );
    assert!(
        err(&format!("[runtime]\nnamespace = \"{}\"\n", "a".repeat(33)))
            .contains("runtime.namespace")
    );
    assert!(err("[experiment]\nduration_s = 0\n").contains("experiment.duration_s: must be > 0"));
    assert!(err("[experiment]\npc = []\n").contains("experiment.pc: must list at least one"));
    assert!(err("[experiment]\npc = [\"off\", \"off\"]\n").contains("listed twice"));
    assert!(
        err("[steering]\nphysics_step_s = 0.5\n")
            .contains("steering.physics_step_s: must be <= the slave period")
    );
    assert!(
        err("[coupling]\nfeedback_gain_nm_per_lbf = 0\n").contains(
            "coupling.feedback_gain_nm_per_lbf: must be > 0 when ptdpc.master.force_unit"
        )
    );
    // A zero gain is fine when the master observer does not divide by it.
    assert!(parse("[coupling]\nfeedback_gain_nm_per_lbf = 0\n[ptdpc.master]\nforce_unit = \"feedback_nm\"\n").is_ok());
}

#[test]
fn non_finite_and_huge_numbers_are_rejected() {
    assert_eq!(
        err("[experiment]\nduration_s = nan\n"),
        "x.toml:2:14: experiment.duration_s: must be a finite number (got NaN)"
    );
    assert!(
        err("[rates]\nmaster_hz = inf\n")
            .contains("rates.master_hz: must be a finite number (got inf)")
    );
    assert!(err("[coupling]\nsteering_ratio = -inf\n").contains("coupling.steering_ratio"));
    let e = err("[rates]\nmaster_hz = 1e999\n");
    assert!(e.starts_with("x.toml:2:13: rates.master_hz: "), "{e}");
    let e = err("[experiment]\nseed = 99999999999999999999\n");
    assert!(e.starts_with("x.toml:2:8: experiment.seed: "), "{e}");
    assert!(
        err("[link.forward]\ncapacity = 9223372036854775807\n")
            .contains("link.forward.capacity: must be in 1..=")
    );
}

#[test]
fn unknown_keys_list_the_expected_ones() {
    assert_eq!(
        err("[rates]\nmaster_hz = 1000.0\nfoo = 2\n"),
        "x.toml:3:1: unknown key `foo` in [rates]; expected one of master_hz, slave_hz"
    );
    let e = err("[ratez]\nmaster_hz = 1\n");
    assert!(
        e.starts_with(
            "x.toml:1:2: unknown key `ratez` in the top level; expected one of experiment, scenario, rates,"
        ),
        "{e}"
    );
    assert_eq!(
        err("[link.sideways]\n"),
        "x.toml:1:7: unknown key `sideways` in [link]; expected one of forward, backward"
    );
    // The first unknown key in file order is reported.
    assert!(err("[rates]\nzzz = 1\naaa = 2\n").contains("`zzz`"));
    // A quoted key with a newline stays on one line.
    assert!(err("\"a\\nb\" = 1\n").contains("unknown key `a\\nb`"));
}

#[test]
fn wrong_types_and_syntax_errors() {
    assert_eq!(
        err("[rates]\nmaster_hz = \"fast\"\n"),
        "x.toml:2:13: rates.master_hz: expected a number, got string \"fast\""
    );
    assert_eq!(
        err("[experiment]\nseed = 1.5\n"),
        "x.toml:2:8: experiment.seed: expected an integer, got float 1.5"
    );
    assert_eq!(
        err("[link.forward]\ndelay = \"gaussian\"\n"),
        "x.toml:2:9: link.forward.delay: expected one of constant, uniform, normal, trace (got \"gaussian\")"
    );
    assert!(
        err("[output]\nplots = 1\n")
            .contains("output.plots: expected true or false, got integer 1")
    );
    assert!(err("rates = 5\n").contains("x.toml:1:9: rates: expected a table, got integer 5"));
    assert!(err("[[rates]]\n").contains("rates: expected a table"));
    assert!(err("[experiment]\npc = \"off\"\n").contains("experiment.pc: expected an array of"));
    assert!(
        err("[experiment]\npc = [1]\n").contains("experiment.pc: expected an array of strings")
    );
    let e = err("[rates\nmaster_hz = 1\n");
    assert!(
        e.starts_with("x.toml:1:") && e.contains("TOML syntax error"),
        "{e}"
    );
    let e = err("[rates]\nmaster_hz = \n");
    assert!(
        e.starts_with("x.toml:2:") && e.contains("TOML syntax error"),
        "{e}"
    );
    let e = err("[rates]\nmaster_hz = 1\nmaster_hz = 2\n");
    assert!(
        e.starts_with("x.toml:3:") && e.contains("duplicate key"),
        "{e}"
    );
    assert!(err("\u{0}\u{1}\u{2}garbage\u{7f}").contains("TOML syntax error"));
    let deep = format!("a = {}{}", "[".repeat(100_000), "]".repeat(100_000));
    assert!(err(&deep).contains("x.toml:1:"));
}

#[test]
fn truncated_and_mangled_presets_never_panic() {
    let text = embedded_preset("paper").unwrap();
    for cut in (0..text.len())
        .step_by(5)
        .filter(|&i| text.is_char_boundary(i))
    {
        if let Err(e) = parse(&text[..cut]) {
            assert!(!e.to_string().contains('\n'));
        }
    }
    // Mangle the first occurrence after the header comment.
    let body = text.find("[experiment]").unwrap();
    for (from, to) in [
        ("=", "=="),
        ("\"", ""),
        ("[", ""),
        ("0.", "0.e"),
        ("= true", "= yes"),
    ] {
        let mangled = format!("{}{}", &text[..body], text[body..].replacen(from, to, 1));
        let e = err(&mangled);
        assert!(e.starts_with("x.toml:"), "{e}");
    }
}

#[test]
fn reading_files() {
    let e = Experiment::load(Path::new("/nonexistent/x.toml")).unwrap_err();
    assert_eq!(
        e.to_string(),
        "/nonexistent/x.toml: cannot read config: No such file or directory"
    );
    let tmp = temp_dir();
    let dir = tmp.path().to_path_buf();
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, b"[rates]\nmaster_hz = 1\n\xff\xfe\n").unwrap();
    let e = Experiment::load(&bad).unwrap_err().to_string();
    assert_eq!(
        e,
        format!(
            "{}:3: TOML syntax error: not valid UTF-8 (byte 22)",
            bad.display()
        )
    );
}

#[test]
fn reference_trace_file_resolves_against_the_config_dir() {
    let tmp = temp_dir();
    let dir = tmp.path().to_path_buf();
    std::fs::write(dir.join("ref.csv"), "t_s,x_rad\n0,0\n1,0.1\n2,-0.1\n").unwrap();
    let cfg = dir.join("exp.toml");
    std::fs::write(
        &cfg,
        "[reference]\nwaveform = \"trace\"\ntrace_file = \"ref.csv\"\n",
    )
    .unwrap();
    let e = Experiment::load(&cfg).unwrap();
    assert_eq!(
        e.reference.waveform,
        Waveform::Trace(vec![(0.0, 0.0), (1.0, 0.1), (2.0, -0.1)])
    );
    assert_eq!(e.resolved_json()["reference"]["trace_file"], "ref.csv");

    // A bad row is reported in the CSV's own terms.
    std::fs::write(dir.join("ref.csv"), "t_s,x_rad\n0,0\n1,abc\n").unwrap();
    let msg = Experiment::load(&cfg).unwrap_err().to_string();
    assert_eq!(
        msg,
        format!(
            "{}:3: row 2: x_rad: \"abc\" is not a number",
            dir.join("ref.csv").display()
        )
    );

    // Missing file: the config key and line.
    std::fs::write(
        &cfg,
        "[reference]\nwaveform = \"trace\"\ntrace_file = \"gone.csv\"\n",
    )
    .unwrap();
    let msg = Experiment::load(&cfg).unwrap_err().to_string();
    assert_eq!(
        msg,
        format!(
            "{}:3:14: reference.trace_file: cannot read {:?}: No such file or directory",
            cfg.display(),
            dir.join("gone.csv").display().to_string()
        )
    );

    // trace_file is required iff waveform = "trace".
    assert_eq!(
        err("[reference]\nwaveform = \"trace\"\n"),
        "x.toml:2:12: reference.trace_file: required when waveform = \"trace\""
    );
    assert_eq!(
        err("[reference]\ntrace_file = \"r.csv\"\n"),
        "x.toml:2:14: reference.trace_file: only allowed when waveform = \"trace\""
    );
}

#[test]
fn delay_trace_file() {
    let tmp = temp_dir();
    let dir = tmp.path().to_path_buf();
    std::fs::write(dir.join("d.csv"), "delay_s\n0.1\n0.2\n").unwrap();
    let text = "[link.backward]\ndelay = \"trace\"\ntrace_file = \"d.csv\"\ntrace_repeat = false\n";
    let e = Experiment::parse(text, "t.toml", &dir).unwrap();
    assert_eq!(
        e.link_backward.delay,
        DelayModel::Trace {
            delays_s: vec![0.1, 0.2],
            repeat: false
        }
    );
    std::fs::write(dir.join("d.csv"), "delay_s\n0.1\n-1\n").unwrap();
    let msg = Experiment::parse(text, "t.toml", &dir)
        .unwrap_err()
        .to_string();
    assert!(
        msg.ends_with("d.csv:3: row 2: delay_s: must be >= 0 (got -1)"),
        "{msg}"
    );
    let msg = Experiment::parse(text, "t.toml", &dir.join("nowhere"))
        .unwrap_err()
        .to_string();
    assert!(
        msg.starts_with("t.toml:3:14: link.backward.trace_file: cannot read "),
        "{msg}"
    );
    assert!(msg.ends_with("No such file or directory"), "{msg}");
    assert!(
        err("[link.forward]\ndelay = \"trace\"\n")
            .contains("link.forward.trace_file: required when delay = \"trace\"")
    );
    assert!(
        err("[link.forward]\ntrace_file = \"d.csv\"\n")
            .contains("only allowed when delay = \"trace\"")
    );
}

#[test]
fn overrides_set_values_and_revalidate() {
    let base = Experiment::embedded_default().unwrap();
    let e = base
        .with_overrides(&ov(&[
            ("link.forward.delay", "constant"),
            ("link.forward.delay_s", "0.2"),
            ("coupling.feedback_gain_nm_per_lbf", "0.01"),
            ("experiment.duration_s", "5"),
            ("experiment.pc", "[\"tdpa\"]"),
            ("link.backward.relay_period_s", "none"),
            ("realtime.master_core", "none"),
        ]))
        .unwrap();
    assert_eq!(e.link_forward.delay, DelayModel::Constant { delay_s: 0.2 });
    assert_eq!(e.feedback_gain_nm_per_lbf, 0.01);
    assert_eq!(e.duration_s, 5.0);
    assert_eq!(e.pc_modes, vec![PcMode::Tdpa]);
    assert_eq!(e.link_backward.relay_period_s, None);
    assert_eq!(e.link_forward.relay_period_s, Some(0.1));
    assert_eq!(e.realtime.master_core, None);
    assert_eq!(e.resolved_json()["link"]["forward"]["delay_s"], 0.2);
    assert_eq!(e.origin, base.origin);
    // The base is untouched, and overrides accumulate.
    assert_eq!(
        base.link_forward,
        Experiment::embedded_default().unwrap().link_forward
    );
    let e2 = e.with_overrides(&ov(&[("rates.slave_hz", "10")])).unwrap();
    assert_eq!(e2.slave_hz, 10.0);
    assert_eq!(e2.feedback_gain_nm_per_lbf, 0.01);
    assert_eq!(e2.overrides().len(), 8);
    // A later override of the same key wins.
    let e3 = e2.with_overrides(&ov(&[("rates.slave_hz", "20")])).unwrap();
    assert_eq!(e3.slave_hz, 20.0);
}

#[test]
fn override_errors_name_the_override() {
    let base = Experiment::embedded_default().unwrap();
    let e = base
        .with_overrides(&ov(&[("link.forward.delay_z", "0.2")]))
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with("override link.forward.delay_z=0.2: unknown key `delay_z` in [link.forward]; expected one of delay, delay_s,"),
        "{e}"
    );
    let e = base
        .with_overrides(&ov(&[("ptdpc.master.b", "-1")]))
        .unwrap_err()
        .to_string();
    assert_eq!(
        e,
        "override ptdpc.master.b=-1: ptdpc.master.b: must be > 0 (got -1)"
    );
    let e = base
        .with_overrides(&ov(&[("rates.master_hz", "fast")]))
        .unwrap_err()
        .to_string();
    assert_eq!(
        e,
        "override rates.master_hz=fast: rates.master_hz: expected a number, got string \"fast\""
    );
    // Cross-key checks blame the override that broke them.
    let e = base
        .with_overrides(&ov(&[("rates.master_hz", "2")]))
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with("override rates.master_hz=2: rates.slave_hz: must be <="),
        "{e}"
    );
    let e = base
        .with_overrides(&ov(&[("realtime.master_priority", "none")]))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("expected an integer, got string \"none\""),
        "{e}"
    );
    let e = base
        .with_overrides(&ov(&[("x\ny", "1")]))
        .unwrap_err()
        .to_string();
    assert!(!e.contains('\n'), "{e}");
}

#[test]
fn resolved_json_round_trips() {
    let tmp = temp_dir();
    let dir = tmp.path().to_path_buf();
    std::fs::write(dir.join("ref.csv"), "t_s,x_rad\n0,0\n1,1\n").unwrap();
    let traced = Experiment::parse(
        "[reference]\nwaveform = \"trace\"\ntrace_file = \"ref.csv\"\n[link.forward]\nrelay_period_s = 0.05\n",
        "t.toml",
        &dir,
    )
    .unwrap();
    let mut all: Vec<Experiment> = PRESET_NAMES
        .iter()
        .map(|n| Experiment::embedded(n).unwrap())
        .collect();
    all.push(traced);
    all.push(parse("").unwrap());
    for original in all {
        let json = original.resolved_json();
        // Every table is present in full, defaults included.
        assert_eq!(json["runtime"]["heartbeat_hz"], 10.0);
        assert!(json["link"]["backward"]["capacity"].is_u64());
        let text = toml::to_string(&json).unwrap();
        let back = Experiment::parse(&text, &original.origin, &dir)
            .unwrap_or_else(|e| panic!("{e}\n{text}"));
        assert_eq!(back, original);
        assert_eq!(back.resolved_json(), json);
    }
}

#[test]
fn deploy_and_bridge_sections() {
    let e = parse("").unwrap();
    assert_eq!(e.deploy.shim, ShimPlacement::WithMaster);
    assert!(!e.deploy.bridged && e.bridge.tls.is_none());
    let e = parse("[deploy]\nshim = \"none\"\nbridged = true\n").unwrap();
    assert!(!e.deploy.shim.has_shim() && e.deploy.bridged);
    let x = err("[deploy]\nshim = \"far\"\n");
    assert!(x.contains("x.toml:2") && x.contains("deploy.shim"), "{x}");
    let x = err("[deploy]\nbinary = \"telepass\"\n");
    assert!(x.contains("deploy.binary") && x.contains("absolute"), "{x}");

    // TLS: all three files or none; each readable, relative to the config.
    let tmp = temp_dir();
    let dir = tmp.path();
    for f in ["ca.pem", "a.pem", "a.key"] {
        std::fs::write(dir.join(f), "x").unwrap();
    }
    let at = |text: &str| Experiment::parse(text, "t.toml", dir);
    let e = at("[bridge]\ntls_root_ca = \"ca.pem\"\ntls_cert = \"a.pem\"\ntls_key = \"a.key\"\n")
        .unwrap();
    let tls = e.bridge.tls.unwrap();
    assert_eq!(tls.root_ca, dir.join("ca.pem"));
    let x = at("[bridge]\ntls_root_ca = \"ca.pem\"\n")
        .unwrap_err()
        .to_string();
    assert!(
        x.contains("bridge.tls_cert") && x.contains("together"),
        "{x}"
    );
    let x =
        at("[bridge]\ntls_root_ca = \"ca.pem\"\ntls_cert = \"a.pem\"\ntls_key = \"gone.key\"\n")
            .unwrap_err()
            .to_string();
    assert!(
        x.contains("t.toml:4") && x.contains("bridge.tls_key"),
        "{x}"
    );
    assert!(x.contains("gone.key"), "{x}");
    let x = err("[bridge]\npoll_us = 1\n");
    assert!(x.contains("bridge.poll_us"), "{x}");
}

#[test]
fn resolved_toml_parses_back_to_the_same_experiment() {
    for name in crate::PRESET_NAMES {
        let e = Experiment::embedded(name).unwrap();
        let text = e.resolved_toml();
        assert!(!text.is_empty(), "{name}");
        let origin = e.origin.clone();
        let back = Experiment::parse(&text, &origin, std::path::Path::new(""))
            .unwrap_or_else(|err| panic!("{name}: {err}\n{text}"));
        assert_eq!(back, e, "{name}");
        assert_eq!(back.resolved_json(), e.resolved_json(), "{name}");
    }
}

#[test]
fn scenario_presets_and_their_keys() {
    let paper = Experiment::embedded_default().unwrap();
    assert_eq!(paper.scenario, ScenarioKind::Vehicle);
    // The vehicle's resolved config has no scenario sections at all.
    let json = paper.resolved_json();
    for key in ["scenario", "two_mass_pd", "wall_contact"] {
        assert!(json.get(key).is_none(), "{key} in the vehicle's config");
    }

    let tm = Experiment::embedded("two_mass_pd").unwrap();
    assert_eq!(tm.scenario, ScenarioKind::TwoMassPd);
    assert_eq!((tm.master_hz, tm.slave_hz), (1000.0, 1000.0));
    let p = tm.two_mass_pd;
    assert_eq!(
        (p.mass_kg, p.damping_n_s_m, p.kp_n_m, p.kd_n_s_m),
        (1.0, 0.5, 20.0, 2.0)
    );
    assert_eq!((p.x0_master_m, p.v0_master_m_s), (0.0, 0.1));
    for l in [&tm.link_forward, &tm.link_backward] {
        assert_eq!(l.delay, DelayModel::Constant { delay_s: 0.1 });
        assert_eq!(l.loss, LossModel::None);
        assert_eq!(l.relay_period_s, None);
    }
    assert_eq!(tm.resolved_json()["scenario"]["kind"], "two_mass_pd");
    let stiff = Experiment::embedded("two_mass_pd_stiff").unwrap();
    assert_eq!(
        (stiff.two_mass_pd.mass_kg, stiff.two_mass_pd.kp_n_m),
        (0.5, 50.0)
    );

    let wall = Experiment::embedded("wall_contact").unwrap();
    assert_eq!(wall.scenario, ScenarioKind::WallContact);
    let w = wall.wall_contact;
    assert_eq!(
        (w.wall_position_m, w.wall_stiffness_n_m, w.human_target_m),
        (0.05, 10_000.0, 0.1)
    );
    assert_eq!(
        wall.resolved_json()["wall_contact"]["wall"]["stiffness_n_m"],
        10_000.0
    );

    // Overrides reach the new keys like any other.
    let softer = wall
        .with_overrides(&ov(&[("wall_contact.wall.stiffness_n_m", "2000")]))
        .unwrap();
    assert_eq!(softer.wall_contact.wall_stiffness_n_m, 2000.0);
    // A vehicle config that sets a scenario key lists it (nothing is lost).
    let set = parse("[two_mass_pd]\nkp_n_m = 7\n").unwrap();
    assert_eq!(set.scenario, ScenarioKind::Vehicle);
    assert_eq!(set.resolved_json()["two_mass_pd"]["kp_n_m"], 7.0);
}

#[test]
fn scenario_errors_name_the_key() {
    assert_eq!(
        err("[scenario]\nkind = \"three_body\"\n"),
        "x.toml:2:8: scenario.kind: expected one of vehicle, two_mass_pd, wall_contact (got \"three_body\")"
    );
    // The PD coupling needs both sides on one period.
    assert_eq!(
        err("[scenario]\nkind = \"two_mass_pd\"\n[rates]\nslave_hz = 500\n"),
        "x.toml:4:12: rates.slave_hz: must equal rates.master_hz for scenario.kind = \"two_mass_pd\" (got 500 != 1000)"
    );
    assert!(err("[scenario]\nkind = \"wall_contact\"\n").contains(
        "rates.slave_hz: must equal rates.master_hz for scenario.kind = \"wall_contact\""
    ));
    assert_eq!(
        err("[two_mass_pd]\nmass_kg = 0\n"),
        "x.toml:2:11: two_mass_pd.mass_kg: must be > 0 (got 0)"
    );
    assert!(err("[two_mass_pd]\nkd_n_s_m = -1\n").contains("two_mass_pd.kd_n_s_m: must be >= 0"));
    assert_eq!(
        err("[wall_contact.wall]\nstiffness_n_m = -5\n"),
        "x.toml:2:17: wall_contact.wall.stiffness_n_m: must be >= 0 (got -5)"
    );
    assert!(
        err("[wall_contact.human]\napproach_speed_m_s = 0\n")
            .contains("wall_contact.human.approach_speed_m_s: must be > 0")
    );
    assert!(
        err("[wall_contact.slave]\nkp = 1\n").contains(
            "unknown key `kp` in [wall_contact.slave]; expected one of mass_kg, damping_n_s_m, kp_n_m, kd_n_s_m"
        )
    );
    let e = err("[two_mass_pd]\nx0_master_m = nan\n");
    assert!(
        e.contains("two_mass_pd.x0_master_m: must be a finite number"),
        "{e}"
    );
}

#[test]
fn monitor_foxglove_is_an_address_or_an_error_at_its_line() {
    let e = parse("[monitor]\nfoxglove = \"127.0.0.1:9000\"\n").unwrap();
    assert_eq!(e.monitor.foxglove.as_deref(), Some("127.0.0.1:9000"));
    for ok in ["8765", "localhost:8765", "0.0.0.0:1", "[::1]:8765"] {
        let e = parse(&format!("[monitor]\nfoxglove = \"{ok}\"\n")).unwrap();
        assert_eq!(e.monitor.foxglove.as_deref(), Some(ok));
    }
    assert_eq!(parse("").unwrap().monitor.foxglove, None);
    for bad in ["", "localhost", "host:99999", ":8765", "a b:1"] {
        let msg = err(&format!("[monitor]\nfoxglove = \"{bad}\"\n"));
        assert!(
            msg.starts_with("x.toml:2:") && msg.contains("monitor.foxglove:"),
            "{bad:?}: {msg}"
        );
    }
    let msg = err("[monitor]\nfoxglove = 8765\n");
    assert!(msg.contains("monitor.foxglove"), "{msg}");
    let msg = err("[monitor]\nfoxglve = \"1\"\n");
    assert!(msg.contains("foxglve"), "{msg}");
}

#[test]
fn model_late_is_the_vehicle_scenarios_wheels_only() {
    let late = parse("[hardware]\nwheel = \"model_late\"\n").unwrap();
    assert_eq!(late.hardware.wheel, crate::HardwareSource::ModelLate);
    assert!(
        !late.hardware.uses_devices(),
        "a model in the side's process"
    );
    let e = err("[hardware]\nvehicle = \"model_late\"\n");
    assert!(
        e.contains("x.toml") && e.contains("hardware.vehicle"),
        "{e}"
    );
    assert!(e.contains("the wheel's only"), "{e}");
    let e = err(
        "[scenario]\nkind = \"two_mass_pd\"\n[rates]\nslave_hz = 1000.0\n[hardware]\nwheel = \"model_late\"\n",
    );
    assert!(
        e.contains("hardware.wheel") && e.contains("needs [scenario]"),
        "{e}"
    );
}
