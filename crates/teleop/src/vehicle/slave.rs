//! The slave side: the slave passivity controller, unit coupling and
//! command watchdog around a vehicle ([`VehicleHardware`]; by default the
//! simulated steering servo, road and load cell), one step per slave period
//! (5 Hz by default).
//!
//! Each step reads the vehicle (the simulated one first moves from the
//! previous step to this one under the setpoints held since), takes the
//! newest command, runs the observer/controller and writes the next
//! setpoints.

use super::rows::SlaveRow;
use crate::hardware::{DEVICE_STALE, LINK_STALE, SimVehicle, VehicleHardware, VehicleReading};
use crate::ports::{CommandIn, FeedbackOut};
use crate::units::UnitMap;
use crate::watchdog::Watchdog;
use config::Experiment;
use plant::{PlantError, Reference};
use ptdpc::{PcMode, SlavePc, SlavePcInput};

#[derive(Debug, Clone)]
pub struct SlaveSide<V = SimVehicle> {
    reference: Reference,
    vehicle: V,
    pc: SlavePc,
    units: UnitMap,
    ratio: f64,
    limit_rad: f64,
    cruise_speed_m_s: f64,
    watchdog: Watchdog,
    latest: Option<CommandIn>,
    /// The controller's contribution to this step's command (rad, vehicle).
    pc_offset_rad: f64,
    x_sc_rad: f64,
    /// The last valid reading's angle, held while the vehicle gives none.
    held_x_a_rad: f64,
}

impl SlaveSide {
    /// The simulated vehicle of `exp`.
    pub fn new(exp: &Experiment, mode: PcMode) -> Result<Self, PlantError> {
        // The side's reference first: a bad config fails as it always did.
        let reference = Reference::new(exp.reference.clone())?;
        Ok(Self::assemble(reference, SimVehicle::new(exp)?, exp, mode))
    }
}

impl<V: VehicleHardware> SlaveSide<V> {
    /// This side on the vehicle `vehicle`.
    pub fn with_hardware(vehicle: V, exp: &Experiment, mode: PcMode) -> Result<Self, PlantError> {
        let reference = Reference::new(exp.reference.clone())?;
        Ok(Self::assemble(reference, vehicle, exp, mode))
    }

    fn assemble(reference: Reference, vehicle: V, exp: &Experiment, mode: PcMode) -> Self {
        Self {
            reference,
            vehicle,
            pc: SlavePc::new(mode, exp.slave_pc),
            units: UnitMap::from_experiment(exp),
            ratio: exp.steering_ratio,
            limit_rad: exp.steering.limit_rad,
            cruise_speed_m_s: exp.steering.speed_m_s,
            // The slave's watchdog holds the steering at once (no ramp).
            watchdog: Watchdog::commands(&exp.runtime),
            latest: None,
            pc_offset_rad: 0.0,
            x_sc_rad: 0.0,
            held_x_a_rad: 0.0,
        }
    }

    pub fn mode(&self) -> PcMode {
        self.pc.mode()
    }

    /// The vehicle this side drives.
    pub fn hardware(&self) -> &V {
        &self.vehicle
    }

    pub fn hardware_mut(&mut self) -> &mut V {
        &mut self.vehicle
    }

    /// One slave step at `t_s`. `command` is a sample that arrived since the
    /// previous step (already validated), if any.
    pub fn step(
        &mut self,
        t_s: f64,
        dt_s: f64,
        command: Option<&CommandIn>,
    ) -> (SlaveRow, FeedbackOut) {
        let reading = self.vehicle.read(t_s);
        // No valid reading: the steering is where it was last seen, nothing
        // moves and no force is known (the master feels none).
        let state = match reading {
            Some(r) => {
                self.held_x_a_rad = r.x_a_rad;
                r
            }
            None => VehicleReading {
                x_a_rad: self.held_x_a_rad,
                ..VehicleReading::default()
            },
        };
        let f_s_lbf = state.load_cell_lbf;

        if let Some(c) = command {
            self.latest = Some(*c);
            self.watchdog.heard(t_s);
        }
        let link_stale = self.watchdog.factor(t_s, dt_s) < 1.0;
        let stale = link_stale || reading.is_none();
        let cmd = self.latest.unwrap_or_default();
        // Safe state: hold the last commanded angle, stop the vehicle, and
        // treat the flow as zero so the controller cannot act on stale data.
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
        // Exactly v_sc when the controller did not act, so an idle controller
        // shows zero contribution rather than unit-conversion rounding.
        let v_cmd_rad_s = if pc.active {
            pc.v_cmd / self.units.slave_velocity_per_rad_s
        } else {
            v_sc_rad_s
        };
        if !stale {
            // The vehicle is position-commanded. Eq. 12 corrects this step's
            // velocity, so its share of the command is that correction over
            // one slave period. It is deliberately not accumulated: an
            // integrated correction lets x_sc drift from the master without
            // bound (measured on paper.toml: 6.6x the command error).
            self.pc_offset_rad = (v_cmd_rad_s - v_sc_rad_s) * dt_s;
            self.x_sc_rad =
                (x_sc_without_pc + self.pc_offset_rad).clamp(-self.limit_rad, self.limit_rad);
        }
        // The setpoints are validated here (clamped, finite), not by the
        // vehicle: see `crate::hardware`.
        let speed_cmd_m_s = if stale { 0.0 } else { self.cruise_speed_m_s };
        self.vehicle.write(self.x_sc_rad, speed_cmd_m_s);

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
            watchdog: (u8::from(link_stale) * LINK_STALE)
                | (u8::from(reading.is_none()) * DEVICE_STALE),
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

    pub fn units(&self) -> &UnitMap {
        &self.units
    }
}
