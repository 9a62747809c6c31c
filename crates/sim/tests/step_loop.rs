//! The simulator's step loop allocates nothing and is bit-for-bit
//! deterministic.
//!
//! Allocation is counted by the global `RtAlloc` on this test thread only
//! (`rtalloc::thread_allocs`: other test threads in this binary don't
//! disturb the count). A run allocates during set-up (link trace, delay
//! lines, row buffers); the loop must not, so a 4× longer run must allocate
//! exactly as often.

#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

use config::Experiment;
use ptdpc::PcMode;

// Never reserved: every request goes on to `System`, only counted.
#[global_allocator]
static ALLOC: rtalloc::RtAlloc = rtalloc::RtAlloc::new();

/// Allocation events (alloc, alloc_zeroed, realloc) of this thread in `f`.
fn allocs_of(f: impl FnOnce()) -> u64 {
    let before = rtalloc::thread_allocs();
    f();
    rtalloc::thread_allocs() - before
}

fn preset(duration_s: f64) -> Experiment {
    let mut e = Experiment::embedded_default().unwrap();
    e.duration_s = duration_s;
    e
}

#[test]
fn step_loop_does_not_allocate() {
    for mode in PcMode::ALL {
        for record in [false, true] {
            let (short, long) = (preset(10.0), preset(40.0));
            let a = allocs_of(|| {
                sim::simulate(&short, mode, record).unwrap();
            });
            let b = allocs_of(|| {
                sim::simulate(&long, mode, record).unwrap();
            });
            // Set-up allocates: a zero here would mean the counter is dead.
            assert!(a > 0, "{mode:?} record={record}: no allocation counted");
            assert_eq!(
                a, b,
                "{mode:?} record={record}: 10 s run made {a} allocations, 40 s run {b}"
            );
        }
    }
}

/// The scenario library's devices allocate nothing per step either.
#[test]
fn scenario_step_loops_do_not_allocate() {
    fn check<S: teleop::Scenario>(preset: &str) {
        for mode in PcMode::ALL {
            for record in [false, true] {
                let at = |d: f64| {
                    Experiment::embedded(preset)
                        .unwrap()
                        .with_overrides(&[("experiment.duration_s".into(), format!("{d:?}"))])
                        .unwrap()
                };
                let (short, long) = (at(2.0), at(8.0));
                let a = allocs_of(|| {
                    sim::simulate_as::<S>(&short, mode, record).unwrap();
                });
                let b = allocs_of(|| {
                    sim::simulate_as::<S>(&long, mode, record).unwrap();
                });
                assert!(
                    a > 0,
                    "{preset} {mode:?} record={record}: no allocation counted"
                );
                assert_eq!(
                    a, b,
                    "{preset} {mode:?} record={record}: {a} vs {b} allocations"
                );
            }
        }
    }
    check::<teleop::TwoMassPd>("two_mass_pd");
    check::<teleop::WallContact>("wall_contact");
}

#[test]
fn a_scenario_run_needs_its_own_config() {
    let paper = preset(1.0);
    let e = sim::simulate_as::<teleop::TwoMassPd>(&paper, PcMode::Off, false).unwrap_err();
    assert_eq!(
        e.to_string(),
        "the config describes scenario vehicle, not two_mass_pd"
    );
    let tm = Experiment::embedded("two_mass_pd").unwrap();
    assert!(sim::simulate(&tm, PcMode::Off, false).is_err());
}

#[test]
fn same_seed_same_telemetry_different_seed_differs() {
    let e = preset(20.0);
    let a = sim::simulate(&e, PcMode::Ptdpc, true).unwrap();
    let b = sim::simulate(&e, PcMode::Ptdpc, true).unwrap();
    assert_eq!(a.master, b.master);
    assert_eq!(a.slave, b.slave);
    assert_eq!(a.metrics, b.metrics);
    let mut e2 = e.clone();
    e2.seed += 1;
    let c = sim::simulate(&e2, PcMode::Ptdpc, true).unwrap();
    assert_ne!(
        a.slave, c.slave,
        "the seed must drive the link and the load-cell noise"
    );
}

#[test]
fn rows_cover_the_run_at_both_rates() {
    let e = preset(10.0);
    let r = sim::simulate(&e, PcMode::Off, true).unwrap();
    assert_eq!(r.master.len(), 10_000);
    assert_eq!(r.slave.len(), 50);
    assert_eq!(r.metrics.master_steps, 10_000);
    assert!((r.slave[1].t_s - r.slave[0].t_s - 0.2).abs() < 1e-12);
    // Link accounting balances in both directions.
    assert!(r.forward.is_balanced() && r.backward.is_balanced());
    assert_eq!(r.forward.sent(), 10_000);
    assert_eq!(r.backward.sent(), 50);
}

#[test]
fn off_mode_never_acts_and_controllers_do_on_the_paper_preset() {
    let e = preset(40.0);
    let off = sim::simulate(&e, PcMode::Off, true).unwrap();
    assert!(off.master.iter().all(|r| r.f_pc == 0.0 && r.f_fb == r.f_mc));
    assert!(
        off.slave
            .iter()
            .all(|r| r.v_pc == 0.0 && r.x_sc_rad == r.x_sc_without_pc_rad)
    );
    let on = sim::simulate(&e, PcMode::Ptdpc, true).unwrap();
    assert!(on.metrics.master_pc_active_fraction > 0.0);
    assert!(on.metrics.channel_energy_j.master_pc_dissipated_j > 0.0);
    // Every acting master step cancels its observed power exactly (eq. 11).
    for r in on.master.iter().filter(|r| r.pc_active == 1) {
        let p_ctr = r.f_pc * r.v_m_rad_s;
        assert!(
            (r.po_m + p_ctr).abs() <= 1e-9 * r.po_m.abs().max(1e-12),
            "{r:?}"
        );
    }
}

#[test]
fn a_zero_delay_lossless_link_tracks_better_than_the_paper_link() {
    let paper = preset(40.0);
    let fast = paper
        .with_overrides(&[
            ("link.forward.delay".into(), "constant".into()),
            ("link.forward.delay_s".into(), "0.0".into()),
            ("link.forward.loss".into(), "none".into()),
            ("link.forward.relay_period_s".into(), "none".into()),
            ("link.backward.delay".into(), "constant".into()),
            ("link.backward.delay_s".into(), "0.0".into()),
            ("link.backward.loss".into(), "none".into()),
            ("link.backward.relay_period_s".into(), "none".into()),
        ])
        .unwrap();
    let slow = sim::simulate(&paper, PcMode::Off, false).unwrap().metrics;
    let quick = sim::simulate(&fast, PcMode::Off, false).unwrap().metrics;
    assert!(
        quick.iae_command_rad_s < slow.iae_command_rad_s,
        "{quick:?} vs {slow:?}"
    );
    assert_eq!(quick.iae_command_rad_s, quick.iae_command_without_pc_rad_s);
}
