//! The sides through the hardware traits give, bit for bit, what the sides
//! gave before the seam: `Frozen*` below is the pre-seam step code
//! (models owned by the side), kept verbatim as the oracle. Both are
//! driven with the same scripted peer samples, gaps included, so the
//! watchdog's ramp, hold and recovery are compared too.
#![allow(clippy::unwrap_used)] // tests may unwrap (workspace rule)

use config::Experiment;
use plant::{LoadCell, Operator, Reference, Steering, Wheel};
use ptdpc::{MasterPc, MasterPcInput, PcMode, SlavePc, SlavePcInput};
use teleop::watchdog::Watchdog;
use teleop::{
    CommandIn, CommandOut, FeedbackIn, FeedbackOut, MasterRow, MasterSide, SlaveRow, SlaveSide,
    UnitMap,
};

const MODES: [PcMode; 3] = [PcMode::Off, PcMode::Ptdpc, PcMode::Tdpa];

fn master_bits(r: &MasterRow, o: &CommandOut) -> Vec<u64> {
    let f = [
        r.t_s,
        r.x_hd_rad,
        r.x_m_rad,
        r.v_m_rad_s,
        r.f_h_nm,
        r.f_mc,
        r.po_m,
        r.f_pc,
        r.f_fb,
        r.motor_torque_nm,
        r.feedback_age_s,
        o.x_m_rad,
        o.v_m_rad_s,
        o.energy_in_j,
    ];
    let flags = [
        r.pc_active,
        r.watchdog,
        u8::from(o.watchdog),
        u8::from(o.pc_active),
    ];
    f.iter()
        .map(|v| v.to_bits())
        .chain(flags.map(u64::from))
        .collect()
}

fn slave_bits(r: &SlaveRow, o: &FeedbackOut) -> Vec<u64> {
    let f = [
        r.t_s,
        r.x_d_rad,
        r.v_sc_rad_s,
        r.f_s,
        r.po_s,
        r.v_pc,
        r.v_cmd_rad_s,
        r.x_sc_rad,
        r.x_sc_without_pc_rad,
        r.x_a_rad,
        r.wheel_force_lbf,
        r.vehicle_speed_m_s,
        r.command_age_s,
        o.f_s_lbf,
        o.x_a_rad,
        o.v_a_rad_s,
        o.x_sc_rad,
        o.energy_in_j,
    ];
    let flags = [
        r.pc_active,
        r.watchdog,
        u8::from(o.watchdog),
        u8::from(o.pc_active),
    ];
    f.iter()
        .map(|v| v.to_bits())
        .chain(flags.map(u64::from))
        .collect()
}

/// A peer's sample on most steps, a few dropped, and a silence of
/// `silence` steps from step 3000: long enough to trip the watchdog.
fn arrives(k: usize, silence: usize) -> bool {
    !(3000..3000 + silence).contains(&k) && k % 7 != 3
}

#[test]
fn master_through_the_trait_is_bit_identical() {
    let exp = Experiment::embedded("paper").unwrap();
    let dt = exp.master_dt_s();
    for mode in MODES {
        let mut new = MasterSide::new(&exp, mode).unwrap();
        let mut old = FrozenMaster::new(&exp, mode);
        let mut tripped = 0;
        for k in 0..8000 {
            let t = k as f64 * dt;
            let fb = FeedbackIn {
                f_s_lbf: 80.0 * (t * 1.3).sin(),
                x_a_rad: 0.2 * (t * 0.7).sin(),
                v_a_rad_s: 0.14 * (t * 0.7).cos(),
                energy_in_j: 0.01 * t,
            };
            // 1.5 s: past the 0.6 s timeout and the ramp to zero.
            let input = arrives(k, 1500).then_some(&fb);
            let (rn, on) = new.step(t, dt, input);
            let (ro, oo) = old.step(t, dt, input);
            assert_eq!(
                master_bits(&rn, &on),
                master_bits(&ro, &oo),
                "{mode} step {k}"
            );
            tripped += usize::from(rn.watchdog);
        }
        assert!(tripped > 500, "the watchdog held only {tripped} steps");
    }
}

#[test]
fn slave_through_the_trait_is_bit_identical() {
    let exp = Experiment::embedded("paper").unwrap();
    let dt = exp.slave_dt_s();
    for mode in MODES {
        let mut new = SlaveSide::new(&exp, mode).unwrap();
        let mut old = FrozenSlave::new(&exp, mode);
        let mut stale = 0;
        for k in 0..8000 {
            let t = k as f64 * dt;
            let c = CommandIn {
                x_m_rad: 0.02 * (t * 0.6).sin(),
                v_m_rad_s: 0.012 * (t * 0.6).cos(),
                energy_in_j: 0.02 * t,
            };
            // 20 steps of 0.2 s: past the 1 s timeout.
            let input = arrives(k, 20).then_some(&c);
            let (rn, on) = new.step(t, dt, input);
            let (ro, oo) = old.step(t, dt, input);
            assert_eq!(
                slave_bits(&rn, &on),
                slave_bits(&ro, &oo),
                "{mode} step {k}"
            );
            stale += usize::from(rn.watchdog);
        }
        assert!(stale >= 10, "the watchdog held only {stale} steps");
    }
}

/// The master's step before the seam, verbatim.
struct FrozenMaster {
    reference: Reference,
    operator: Operator,
    wheel: Wheel,
    pc: MasterPc,
    units: UnitMap,
    watchdog: Watchdog,
    latest: Option<FeedbackIn>,
}

impl FrozenMaster {
    fn new(exp: &Experiment, mode: PcMode) -> Self {
        Self {
            reference: Reference::new(exp.reference.clone()).unwrap(),
            operator: Operator::new(exp.operator).unwrap(),
            wheel: Wheel::new(exp.wheel).unwrap(),
            pc: MasterPc::new(mode, exp.master_pc),
            units: UnitMap::from_experiment(exp),
            watchdog: Watchdog::feedback(&exp.runtime),
            latest: None,
        }
    }

    fn step(
        &mut self,
        t_s: f64,
        dt_s: f64,
        feedback: Option<&FeedbackIn>,
    ) -> (MasterRow, CommandOut) {
        if let Some(fb) = feedback {
            self.latest = Some(*fb);
            self.watchdog.heard(t_s);
        }
        let hold = self.watchdog.factor(t_s, dt_s);
        let (x_hd, x_hd_rate) = self.reference.at_and_rate(t_s);
        let state = self.wheel.state();
        let f_h = self
            .operator
            .step(x_hd, x_hd_rate, state.x_rad, state.v_rad_s, dt_s);
        let fb = self.latest.unwrap_or_default();
        let f_mc = fb.f_s_lbf * hold * self.units.master_force_per_lbf;
        let remote_energy = fb.energy_in_j / self.units.master_obs_to_channel_j;
        let pc = self.pc.step(&MasterPcInput {
            v_m: state.v_rad_s,
            f_mc,
            dt_s,
            remote_energy_in_j: remote_energy,
        });
        let f_fb_nm = pc.f_fb * self.units.master_nm_per_obs;
        let (_, motor_torque_nm) = self.wheel.step(f_h, f_fb_nm, dt_s);
        let row = MasterRow {
            t_s,
            x_hd_rad: x_hd,
            x_m_rad: state.x_rad,
            v_m_rad_s: state.v_rad_s,
            f_h_nm: f_h,
            f_mc,
            po_m: pc.po,
            f_pc: pc.f_pc,
            f_fb: pc.f_fb,
            motor_torque_nm,
            pc_active: u8::from(pc.active),
            watchdog: u8::from(self.watchdog.tripped()),
            feedback_age_s: self.watchdog.age_s(t_s),
        };
        let out = CommandOut {
            x_m_rad: state.x_rad,
            v_m_rad_s: state.v_rad_s,
            energy_in_j: pc.energy_in_j * self.units.master_obs_to_channel_j,
            watchdog: self.watchdog.tripped(),
            pc_active: pc.active,
        };
        (row, out)
    }
}

/// The slave's step before the seam, verbatim.
struct FrozenSlave {
    reference: Reference,
    steering: Steering,
    load_cell: LoadCell,
    pc: SlavePc,
    units: UnitMap,
    ratio: f64,
    limit_rad: f64,
    cruise_speed_m_s: f64,
    watchdog: Watchdog,
    latest: Option<CommandIn>,
    pc_offset_rad: f64,
    x_sc_rad: f64,
    speed_cmd_m_s: f64,
    last_t_s: Option<f64>,
}

impl FrozenSlave {
    fn new(exp: &Experiment, mode: PcMode) -> Self {
        Self {
            reference: Reference::new(exp.reference.clone()).unwrap(),
            steering: Steering::new(exp.steering).unwrap(),
            load_cell: LoadCell::new(exp.road, exp.seed).unwrap(),
            pc: SlavePc::new(mode, exp.slave_pc),
            units: UnitMap::from_experiment(exp),
            ratio: exp.steering_ratio,
            limit_rad: exp.steering.limit_rad,
            cruise_speed_m_s: exp.steering.speed_m_s,
            watchdog: Watchdog::commands(&exp.runtime),
            latest: None,
            pc_offset_rad: 0.0,
            x_sc_rad: 0.0,
            speed_cmd_m_s: exp.steering.speed_m_s,
            last_t_s: None,
        }
    }

    fn step(
        &mut self,
        t_s: f64,
        dt_s: f64,
        command: Option<&CommandIn>,
    ) -> (SlaveRow, FeedbackOut) {
        let elapsed = self.last_t_s.map_or(0.0, |last| (t_s - last).max(0.0));
        self.last_t_s = Some(t_s);
        let state = self
            .steering
            .advance(self.x_sc_rad, self.speed_cmd_m_s, elapsed);
        let f_s_lbf = self.load_cell.read(&state);
        if let Some(c) = command {
            self.latest = Some(*c);
            self.watchdog.heard(t_s);
        }
        let stale = self.watchdog.factor(t_s, dt_s) < 1.0;
        let cmd = self.latest.unwrap_or_default();
        let v_sc_rad_s = if stale {
            0.0
        } else {
            cmd.v_m_rad_s * self.ratio
        };
        let x_sc_without_pc = cmd.x_m_rad * self.ratio;
        let v_obs = v_sc_rad_s * self.units.slave_velocity_per_rad_s;
        let f_obs = f_s_lbf * self.units.slave_force_per_lbf;
        let pc = self.pc.step(&SlavePcInput {
            v_sc: v_obs,
            f_s: f_obs,
            dt_s,
            remote_energy_in_j: cmd.energy_in_j / self.units.slave_obs_to_channel_j,
        });
        let v_cmd_rad_s = if pc.active {
            pc.v_cmd / self.units.slave_velocity_per_rad_s
        } else {
            v_sc_rad_s
        };
        if !stale {
            self.pc_offset_rad = (v_cmd_rad_s - v_sc_rad_s) * dt_s;
            self.x_sc_rad =
                (x_sc_without_pc + self.pc_offset_rad).clamp(-self.limit_rad, self.limit_rad);
        }
        self.speed_cmd_m_s = if stale { 0.0 } else { self.cruise_speed_m_s };
        let row = SlaveRow {
            t_s,
            x_d_rad: self.reference.at(t_s) * self.ratio,
            v_sc_rad_s,
            f_s: f_obs,
            po_s: pc.po,
            v_pc: pc.v_pc,
            v_cmd_rad_s,
            x_sc_rad: self.x_sc_rad,
            x_sc_without_pc_rad: x_sc_without_pc,
            x_a_rad: state.x_a_rad,
            wheel_force_lbf: f_s_lbf,
            vehicle_speed_m_s: state.speed_m_s,
            pc_active: u8::from(pc.active),
            watchdog: u8::from(stale),
            command_age_s: self.watchdog.age_s(t_s),
        };
        let out = FeedbackOut {
            f_s_lbf,
            x_a_rad: state.x_a_rad,
            v_a_rad_s: state.v_a_rad_s,
            x_sc_rad: self.x_sc_rad,
            energy_in_j: pc.energy_in_j * self.units.slave_obs_to_channel_j,
            watchdog: stale,
            pc_active: pc.active,
        };
        (row, out)
    }
}
