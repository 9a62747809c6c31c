//! The README's headline reproduction ("What reproduces, under which
//! reading"), pinned by direction and ratio: PTDPC against no PC on
//! `rt-config/paper.toml` (also with the literal sawtooth) and on
//! `rt-config/paper-si.toml`, run in-process as `telepass sim --pc all`
//! runs them.
//!
//! Tolerance: a ratio must lie within ±5 % of the README's figure, and on
//! the README's side of 1 whatever the tolerance. The runs are
//! deterministic, so the band is not for noise: it is what the README's own
//! perturbation study says is still the same finding. Over 100 draws with
//! the plant ±25 % and the mean delay 0.1–0.3 s, the medians sit ×0.873 /
//! ×1.686 against the nominal ×0.868 / ×1.78 (0.6 % and 5.3 % away) and the
//! direction holds in every draw. A change of the model that moves a nominal
//! ratio further than the whole perturbation moves its median is a change
//! of the finding, and the README must be redone with it.

#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

use config::Experiment;
use ptdpc::PcMode;
use sim::simulate;
use std::path::Path;
use teleop::Metrics;

/// Relative half-width of the band around each README ratio.
const TOLERANCE: f64 = 0.05;

fn preset(name: &str) -> Experiment {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../rt-config")
        .join(format!("{name}.toml"));
    Experiment::load(&path).unwrap()
}

/// The metrics without and with PTDPC.
fn off_and_ptdpc(e: &Experiment) -> (Metrics, Metrics) {
    let run = |mode| simulate(e, mode, false).unwrap().metrics;
    (run(PcMode::Off), run(PcMode::Ptdpc))
}

/// `got` is on the side of 1 that `readme` is, and within TOLERANCE of it.
fn assert_ratio(what: &str, got: f64, readme: f64) {
    assert!(
        (got < 1.0) == (readme < 1.0),
        "{what}: ×{got:.4} is on the other side of 1 from the README's ×{readme}"
    );
    assert!(
        (got / readme - 1.0).abs() <= TOLERANCE,
        "{what}: ×{got:.4}, README ×{readme} (±{:.0} %)",
        TOLERANCE * 100.0
    );
}

#[test]
fn paper_toml_reproduces_the_effort_drop_and_not_the_error_drop() {
    let (off, on) = off_and_ptdpc(&preset("paper"));
    let effort = on.human_effort_nms / off.human_effort_nms;
    assert_ratio("paper.toml effort ptdpc/off", effort, 0.868);
    // The paper's own figures: 2.96 / 3.45 Nms.
    assert_ratio("paper.toml effort against the paper", effort, 2.96 / 3.45);
    assert_ratio(
        "paper.toml command error ptdpc/off",
        on.iae_command_rad_s / off.iae_command_rad_s,
        1.78,
    );
    // With the slave controller's share subtracted, the error falls, as
    // the paper's 0.04655 < 0.04975 does.
    assert_ratio(
        "paper.toml command error without the PC / off",
        on.iae_command_without_pc_rad_s / off.iae_command_rad_s,
        0.911,
    );
}

#[test]
fn literal_sawtooth_gives_the_same_picture() {
    let e = preset("paper")
        .with_overrides(&[("reference.waveform".into(), "\"sawtooth\"".into())])
        .unwrap();
    let (off, on) = off_and_ptdpc(&e);
    assert_ratio(
        "sawtooth effort ptdpc/off",
        on.human_effort_nms / off.human_effort_nms,
        0.803,
    );
    assert_ratio(
        "sawtooth command error ptdpc/off",
        on.iae_command_rad_s / off.iae_command_rad_s,
        1.43,
    );
}

#[test]
fn paper_si_toml_is_destructive() {
    let (off, on) = off_and_ptdpc(&preset("paper-si"));
    assert_ratio(
        "paper-si.toml effort ptdpc/off",
        on.human_effort_nms / off.human_effort_nms,
        8.25,
    );
    assert_ratio(
        "paper-si.toml command error ptdpc/off",
        on.iae_command_rad_s / off.iae_command_rad_s,
        26.6,
    );
    // The two presets differ only in the observers' units, which a run
    // without PC never applies: its metrics are the same to the bit (the
    // README's table shows one "off" column for both).
    let (paper_off, _) = off_and_ptdpc(&preset("paper"));
    assert_eq!(off, paper_off);
}
