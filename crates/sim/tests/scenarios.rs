//! The scenario library against its known answers: the simulated
//! `two_mass_pd` is the sampled loop of `crates/analysis` step for step, its
//! stability boundary is the sampled prediction exactly and the continuous
//! one within the discretisation bound; energy TDPA keeps it bounded beyond
//! the critical delay with its energy invariant holding on every step; and
//! `wall_contact` settles under each controller at a delay where it
//! chatters without one.
//!
//! Small grids and short runs only: the long sweeps are CLI runs (docs/scenarios.md).

#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

use analysis::{Mode, PdParams};
use config::Experiment;
use ptdpc::PcMode;
use sim::boundary::{PdMode, critical_steps, probe};
use sim::criteria::{two_mass_stable, wall_stable};
use sim::simulate_as;
use teleop::two_mass::{TwoMassMasterRow, TwoMassSlaveRow};
use teleop::{TwoMassPd, WallContact};

const H: f64 = 1e-3;

fn two_mass(m: f64, b: f64, kp: f64, kd: f64, duration_s: f64) -> Experiment {
    let ov = |k: &str, v: f64| (k.to_string(), format!("{v:?}"));
    Experiment::embedded("two_mass_pd")
        .unwrap()
        .with_overrides(&[
            ov("two_mass_pd.mass_kg", m),
            ov("two_mass_pd.damping_n_s_m", b),
            ov("two_mass_pd.kp_n_m", kp),
            ov("two_mass_pd.kd_n_s_m", kd),
            ov("experiment.duration_s", duration_s),
        ])
        .unwrap()
}

fn params(e: &Experiment) -> PdParams {
    let t = &e.two_mass_pd;
    PdParams {
        mass_kg: t.mass_kg,
        damping_n_s_m: t.damping_n_s_m,
        kp_n_m: t.kp_n_m,
        kd_n_s_m: t.kd_n_s_m,
    }
}

fn with_delay(e: &Experiment, delay_s: f64) -> Experiment {
    let d = format!("{delay_s:?}");
    e.with_overrides(&[
        ("link.forward.delay_s".into(), d.clone()),
        ("link.backward.delay_s".into(), d),
    ])
    .unwrap()
}

fn pd_mode(m: Mode) -> PdMode {
    match m {
        Mode::Difference => PdMode::Difference,
        Mode::Sum => PdMode::Sum,
    }
}

/// The engine with the two_mass devices runs exactly the recurrence of
/// `analysis::discrete`: each side uses the other's state of `N` steps
/// before (the initial state before anything arrived), `v += h (F - b v) /
/// m; x += h v`. Checked bit for bit against a direct implementation.
#[test]
fn two_mass_pd_is_the_sampled_loop_step_for_step() {
    let e = with_delay(&two_mass(0.5, 1.0, 50.0, 1.0, 2.0), 0.013);
    let run = simulate_as::<TwoMassPd>(&e, PcMode::Off, true).unwrap();
    let p = params(&e);
    let t = &e.two_mass_pd;
    let n = 13;
    let mut rows: Vec<[f64; 4]> =
        vec![[t.x0_master_m, t.v0_master_m_s, t.x0_slave_m, t.v0_slave_m_s]];
    let h = 1_000_000f64 * 1e-9; // the engine's step, as it computes it
    for k in 0..run.master.len() - 1 {
        let [xm, vm, xs, vs] = rows[k];
        let [dxm, dvm, dxs, dvs] = if k >= n { rows[k - n] } else { rows[0] };
        let fm = -(p.kp_n_m * (xm - dxs) + p.kd_n_s_m * (vm - dvs));
        let fs = -(p.kp_n_m * (xs - dxm) + p.kd_n_s_m * (vs - dvm));
        let vm1 = vm + h * (fm - p.damping_n_s_m * vm) / p.mass_kg;
        let vs1 = vs + h * (fs - p.damping_n_s_m * vs) / p.mass_kg;
        rows.push([xm + h * vm1, vm1, xs + h * vs1, vs1]);
    }
    assert_eq!(run.master.len(), 2000);
    for (k, (m, s)) in run.master.iter().zip(&run.slave).enumerate() {
        assert_eq!(
            [m.x_master_m, m.v_master_m_s, s.x_slave_m, s.v_slave_m_s],
            rows[k],
            "step {k}"
        );
    }
    // Something happened: the push moved both masses.
    assert!(run.slave.last().unwrap().x_slave_m > 1e-3);
}

/// For each parameter set and mode: the simulator is stable one step below
/// the sampled critical delay and unstable at it (the bisection's answer,
/// given that stability changes once), and the sampled critical delay lies
/// within the stated bound of the continuous one.
#[test]
fn simulated_boundary_is_the_sampled_prediction() {
    let sets = [
        (1.0, 0.5, 20.0, 2.0),
        (0.5, 1.0, 50.0, 1.0),
        (1.0, 2.0, 100.0, 0.0),
        (2.0, 0.1, 10.0, 5.0),
    ];
    for (m, b, kp, kd) in sets {
        let e = two_mass(m, b, kp, kd, 20.0);
        let p = params(&e);
        for mode in Mode::ALL {
            // The slowest set's sum mode (T* = 1.66 s) is covered by the CLI
            // (`telepass analyze`, docs/scenarios.md): 1600 samples in flight make it
            // slow in a debug build.
            if m == 2.0 && mode == Mode::Sum {
                continue;
            }
            let cont = analysis::critical_delay(&p, mode).unwrap().unwrap();
            let disc = analysis::discrete_critical_delay(&p, mode, H)
                .unwrap()
                .unwrap();
            let bound = analysis::discretisation_bound_s(&p, mode, H).unwrap();
            let n = disc.steps as u64;
            let what = format!("m={m} b={b} Kp={kp} Kd={kd} {mode}: N_crit = {n}");
            assert!(
                probe(&e, pd_mode(mode), n - 1, H).unwrap(),
                "{what}: unstable at N - 1"
            );
            assert!(
                !probe(&e, pd_mode(mode), n, H).unwrap(),
                "{what}: stable at N"
            );
            let err = (disc.critical_delay_s - cont.critical_delay_s).abs();
            assert!(err <= bound, "{what}: |{err}| > bound {bound}");
        }
    }
}

/// The whole search, on the set with the shortest delays.
#[test]
fn bisection_finds_the_sampled_boundary_and_a_delay_independent_set_none() {
    let e = two_mass(1.0, 2.0, 100.0, 0.0, 20.0);
    let p = params(&e);
    for mode in Mode::ALL {
        let want = analysis::discrete_critical_delay(&p, mode, H)
            .unwrap()
            .unwrap()
            .steps as u64;
        let got = critical_steps(&e, pd_mode(mode), 1000).unwrap();
        assert_eq!(got.critical_steps, Some(want), "{mode}");
        assert!(got.runs >= 3, "{got:?}");
    }
    // b (b + 2 Kd) >= 2 m Kp: stable at any delay; searched to 0.3 s.
    let indep = two_mass(1.0, 10.0, 20.0, 2.0, 20.0);
    assert_eq!(
        analysis::discrete_critical_delay(&params(&indep), Mode::Difference, H).unwrap(),
        None
    );
    let got = critical_steps(&indep, PdMode::Difference, 300).unwrap();
    assert_eq!(got.critical_steps, None, "{got:?}");
}

/// One port's TDPA invariant, step by step: the energy the port let out,
/// net of what its controller dissipated, never exceeds the remote input
/// energy it has heard of. The one exception is the controller's velocity
/// guard (`|v| <= min_velocity`: it cannot act), and then only by what the
/// guard could have let pass, `|f| min_velocity dt` per guarded step, until
/// the next step it can act.
struct Invariant {
    side: &'static str,
    guard: f64,
    dt: f64,
    allowance_j: f64,
}

impl Invariant {
    /// `(v, f_port, out, dissipated, remote_in)` after step `k`.
    fn check(&mut self, k: usize, v: f64, f: f64, out_j: f64, dissipated_j: f64, remote_in_j: f64) {
        let observer = remote_in_j - out_j + dissipated_j;
        let rounding = 1e-12 * (out_j + remote_in_j).max(1e-9);
        if v.abs() <= self.guard {
            self.allowance_j += f.abs() * self.guard * self.dt;
        }
        if observer >= -rounding {
            self.allowance_j = 0.0;
            return;
        }
        assert!(
            v.abs() <= self.guard && -observer <= self.allowance_j + rounding,
            "{} step {k}: released {:e} J more than heard (v = {v}, guard allowance {:e} J)",
            self.side,
            -observer,
            self.allowance_j
        );
    }
}

fn check_tdpa_invariant(master: &[TwoMassMasterRow], slave: &[TwoMassSlaveRow], guard: f64) {
    let new = |side| Invariant {
        side,
        guard,
        dt: H,
        allowance_j: 0.0,
    };
    let (mut m, mut s) = (new("master"), new("slave"));
    for (k, r) in master.iter().enumerate() {
        m.check(
            k,
            r.v_master_m_s,
            r.f_port_n,
            r.e_out_j,
            r.e_dissipated_j,
            r.e_remote_in_j,
        );
    }
    for (k, r) in slave.iter().enumerate() {
        s.check(
            k,
            r.v_slave_m_s,
            r.f_port_n,
            r.e_out_j,
            r.e_dissipated_j,
            r.e_remote_in_j,
        );
    }
}

/// Beyond the critical delay the uncontrolled pair diverges; energy TDPA
/// keeps it bounded and decaying, and its invariant holds on every step of
/// both ports. The force never saturates (so the energy bookkeeping is the
/// force actually applied).
#[test]
fn tdpa_keeps_two_mass_pd_bounded_beyond_the_critical_delay() {
    let base = Experiment::embedded("two_mass_pd").unwrap();
    let t_crit = analysis::critical_delay(&params(&base), Mode::Difference)
        .unwrap()
        .unwrap()
        .critical_delay_s;
    for factor in [1.2, 2.4] {
        let e = with_delay(&base, factor * t_crit);
        let off = simulate_as::<TwoMassPd>(&e, PcMode::Off, false)
            .unwrap()
            .metrics;
        assert!(
            !two_mass_stable(&off),
            "{factor}: off did not diverge: {off:?}"
        );
        assert!(
            off.energy_max_j > 1e3 * off.energy_initial_j,
            "{factor}: {off:?}"
        );

        let run = simulate_as::<TwoMassPd>(&e, PcMode::Tdpa, true).unwrap();
        let m = run.metrics;
        assert!(two_mass_stable(&m), "{factor}: tdpa: {m:?}");
        assert_eq!(m.saturated_steps, 0);
        assert!(
            m.energy_max_j <= 2.0 * m.energy_initial_j,
            "{factor}: {m:?}"
        );
        assert!(
            m.energy_final_j < 1e-3 * m.energy_initial_j,
            "{factor}: {m:?}"
        );
        assert!(m.master_pc_active_fraction > 0.0 && m.slave_pc_active_fraction > 0.0);
        check_tdpa_invariant(&run.master, &run.slave, e.master_pc.min_velocity);
        // The check has teeth: the uncontrolled run breaks it at once.
        let off_rows = simulate_as::<TwoMassPd>(&e, PcMode::Off, true).unwrap();
        let broke = std::panic::catch_unwind(|| {
            check_tdpa_invariant(&off_rows.master, &off_rows.slave, e.master_pc.min_velocity)
        });
        assert!(
            broke.is_err(),
            "{factor}: the invariant check passed an uncontrolled run"
        );
    }
}

/// Stiff contact with 5 ms each way: without passivity control the slave
/// bounces off the wall; each controller keeps it on the wall with a steady
/// force. (How much of the push the human feels differs: see docs/scenarios.md.)
#[test]
fn wall_contact_settles_under_each_controller_where_off_chatters() {
    let e = with_delay(&Experiment::embedded("wall_contact").unwrap(), 0.005);
    let off = simulate_as::<WallContact>(&e, PcMode::Off, false)
        .unwrap()
        .metrics;
    assert!(!wall_stable(&off), "off: {off:?}");
    assert!(off.contact_losses_tail > 0, "off: {off:?}");
    for mode in [PcMode::Ptdpc, PcMode::Tdpa] {
        let m = simulate_as::<WallContact>(&e, mode, false).unwrap().metrics;
        assert!(wall_stable(&m), "{}: {m:?}", mode.name());
        assert!(
            m.contact_force_max_n < off.contact_force_max_n,
            "{}: {m:?}",
            mode.name()
        );
    }
}
