//! The master side: the master passivity controller, unit coupling and
//! feedback watchdog around a haptic wheel ([`WheelHardware`]; by default
//! the simulated wheel with the operator model's hand on it), one step per
//! master period (1 kHz by default).

use super::rows::MasterRow;
use crate::hardware::{DEVICE_STALE, LINK_STALE, SimWheel, WheelHardware, WheelReading};
use crate::ports::{CommandOut, FeedbackIn};
use crate::units::UnitMap;
use crate::watchdog::Watchdog;
use config::Experiment;
use plant::{PlantError, Reference};
use ptdpc::{MasterPc, MasterPcInput, PcMode};

#[derive(Debug, Clone)]
pub struct MasterSide<W = SimWheel> {
    /// The task x_hd, for the rows (the hardware's human follows it).
    reference: Reference,
    wheel: W,
    pc: MasterPc,
    units: UnitMap,
    watchdog: Watchdog,
    latest: Option<FeedbackIn>,
    /// The last valid reading's angle, held while the wheel gives none.
    held_x_rad: f64,
}

impl MasterSide {
    /// The simulated wheel and operator of `exp`.
    pub fn new(exp: &Experiment, mode: PcMode) -> Result<Self, PlantError> {
        // The side's reference first: a bad config fails as it always did.
        let reference = Reference::new(exp.reference.clone())?;
        Ok(Self::assemble(reference, SimWheel::new(exp)?, exp, mode))
    }
}

impl<W: WheelHardware> MasterSide<W> {
    /// This side on the wheel `wheel`.
    pub fn with_hardware(wheel: W, exp: &Experiment, mode: PcMode) -> Result<Self, PlantError> {
        let reference = Reference::new(exp.reference.clone())?;
        Ok(Self::assemble(reference, wheel, exp, mode))
    }

    fn assemble(reference: Reference, wheel: W, exp: &Experiment, mode: PcMode) -> Self {
        Self {
            reference,
            wheel,
            pc: MasterPc::new(mode, exp.master_pc),
            units: UnitMap::from_experiment(exp),
            watchdog: Watchdog::feedback(&exp.runtime),
            latest: None,
            held_x_rad: 0.0,
        }
    }

    pub fn mode(&self) -> PcMode {
        self.pc.mode()
    }

    /// Reference angle x_hd at `t_s` (for the slave's ideal path as well).
    pub fn reference(&self) -> &Reference {
        &self.reference
    }

    /// The wheel this side drives.
    pub fn hardware(&self) -> &W {
        &self.wheel
    }

    pub fn hardware_mut(&mut self) -> &mut W {
        &mut self.wheel
    }

    /// One master period ending at `t_s`. `feedback` is a sample that arrived
    /// since the previous step (already validated), if any; otherwise the last
    /// one is held (zero-order hold), subject to the watchdog.
    ///
    /// Inlined into the caller's loop: called out of line, the simulator
    /// spent a fifth of its loop copying the returned row (13 fields).
    #[inline(always)]
    pub fn step(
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
        let x_hd = self.reference.at(t_s);
        let reading = self.wheel.read(t_s, dt_s);
        // No valid reading: the wheel is where it was last seen, at rest as
        // far as the observer knows, so nothing flows and the slave holds.
        let state = match reading {
            Some(r) => {
                self.held_x_rad = r.x_rad;
                r
            }
            None => WheelReading {
                x_rad: self.held_x_rad,
                ..WheelReading::default()
            },
        };
        // No rim sensor: the row says 0 (NaN would void the metrics).
        let f_h = state.human_torque_nm.unwrap_or(0.0);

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
        // The safe state: no torque on a wheel whose state is unknown.
        let f_fb_nm = if reading.is_some() { f_fb_nm } else { 0.0 };
        let motor_torque_nm = self.wheel.write(f_fb_nm, dt_s);
        let link_stale = self.watchdog.tripped();
        let watchdog =
            (u8::from(link_stale) * LINK_STALE) | (u8::from(reading.is_none()) * DEVICE_STALE);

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
            watchdog,
            feedback_age_s: self.watchdog.age_s(t_s),
        };
        // The command carries the state the observer used, so the slave's
        // flow variable is exactly the master's.
        let out = CommandOut {
            x_m_rad: state.x_rad,
            v_m_rad_s: state.v_rad_s,
            energy_in_j: pc.energy_in_j * self.units.master_obs_to_channel_j,
            watchdog: watchdog != 0,
            pc_active: pc.active,
        };
        (row, out)
    }

    /// The unit reading this side was built with.
    pub fn units(&self) -> &UnitMap {
        &self.units
    }
}
