//! The scenario library: which two devices, rows and metrics an experiment
//! uses, chosen by `[scenario] kind`.
//!
//! A [`Scenario`] is a type-level bundle (a master device, a slave device,
//! their rows, a metrics accumulator). The drivers (simulator, sweep,
//! real-time processes, supervisor, reports) are generic over it; the one
//! place that turns the config's [`ScenarioKind`] into a type is
//! [`with_scenario!`](crate::with_scenario). Adding a scenario: its devices
//! and rows (speaking `FeedbackIn`/`CommandOut` and `CommandIn`/`FeedbackOut`),
//! its accumulator, a marker type implementing [`Scenario`], a
//! [`ScenarioKind`] variant and an arm in `with_scenario!`; the compiler then
//! lists every driver trait (plots, sweep) it still needs.

use config::{Experiment, ScenarioKind};
use plant::PlantError;
use ptdpc::PcMode;
use serde::Serialize;

use crate::device::Device;
use crate::ports::{CommandIn, CommandOut, FeedbackIn, FeedbackOut};
use crate::row::Probes;
use crate::row::{Accumulate, Row};
use crate::two_mass::{
    TwoMassAccumulator, TwoMassMaster, TwoMassMasterRow, TwoMassMetrics, TwoMassSlave,
    TwoMassSlaveRow,
};
use crate::units::UnitMap;
use crate::vehicle::master::MasterSide;
use crate::vehicle::metrics::{Metrics, MetricsAccumulator};
use crate::vehicle::rows::{MasterRow, SlaveRow};
use crate::vehicle::slave::SlaveSide;
use crate::wall::{
    WallAccumulator, WallMaster, WallMasterRow, WallMetrics, WallSlave, WallSlaveRow,
};

/// One scenario's devices, rows and metrics.
pub trait Scenario: 'static {
    const KIND: ScenarioKind;
    type MasterRow: Row + Probes;
    type SlaveRow: Row + Probes;
    type Master: Device<In = FeedbackIn, Out = CommandOut, Row = Self::MasterRow>;
    type Slave: Device<In = CommandIn, Out = FeedbackOut, Row = Self::SlaveRow>;
    type Metrics: Copy + PartialEq + std::fmt::Debug + Serialize + Send + Sync;
    type Acc: Accumulate<Self::MasterRow, Self::SlaveRow, Metrics = Self::Metrics>;

    fn master(exp: &Experiment, mode: PcMode) -> Result<Self::Master, PlantError>;
    fn slave(exp: &Experiment, mode: PcMode) -> Result<Self::Slave, PlantError>;
    fn accumulator(exp: &Experiment) -> Self::Acc;
    /// The metrics a table shows, `(label with unit, value)`, in order.
    fn headline(m: &Self::Metrics) -> Vec<(&'static str, f64)>;
}

/// Runs `$body` with `$S` naming the scenario type of `$kind` (a
/// [`ScenarioKind`]), e.g. `with_scenario!(exp.scenario, S => run::<S>(&exp))`.
///
/// A macro rather than a generic callback so that the body's bounds
/// (`S: report::ScenarioPlots`, `S: sim::ScenarioSweep`, ...) are checked in
/// the caller's crate on each concrete type: crates below those traits can
/// still hold the one list of scenarios. `?` and `return` in the body act
/// on the caller's function.
#[macro_export]
macro_rules! with_scenario {
    ($kind:expr, $S:ident => $body:expr) => {
        match $kind {
            $crate::ScenarioKind::Vehicle => {
                type $S = $crate::Vehicle;
                $body
            }
            $crate::ScenarioKind::TwoMassPd => {
                type $S = $crate::TwoMassPd;
                $body
            }
            $crate::ScenarioKind::WallContact => {
                type $S = $crate::WallContact;
                $body
            }
        }
    };
}

/// The paper's haptic wheel and vehicle steering.
#[derive(Debug, Clone, Copy)]
pub struct Vehicle;

/// Two masses under delayed PD coupling (`crate::two_mass`).
#[derive(Debug, Clone, Copy)]
pub struct TwoMassPd;

/// Position-force contact with a stiff wall (`crate::wall`).
#[derive(Debug, Clone, Copy)]
pub struct WallContact;

impl Scenario for Vehicle {
    const KIND: ScenarioKind = ScenarioKind::Vehicle;
    type MasterRow = MasterRow;
    type SlaveRow = SlaveRow;
    type Master = MasterSide;
    type Slave = SlaveSide;
    type Metrics = Metrics;
    type Acc = MetricsAccumulator;

    fn master(exp: &Experiment, mode: PcMode) -> Result<MasterSide, PlantError> {
        MasterSide::new(exp, mode)
    }
    fn slave(exp: &Experiment, mode: PcMode) -> Result<SlaveSide, PlantError> {
        SlaveSide::new(exp, mode)
    }
    fn accumulator(exp: &Experiment) -> MetricsAccumulator {
        MetricsAccumulator::new(
            &UnitMap::from_experiment(exp),
            exp.feedback_gain_nm_per_lbf,
            exp.steering_ratio,
        )
    }
    fn headline(m: &Metrics) -> Vec<(&'static str, f64)> {
        let e = &m.channel_energy_j;
        vec![
            ("human effort (Nms)", m.human_effort_nms),
            ("IAE command |x_sc-x_d| (rad s)", m.iae_command_rad_s),
            (
                "IAE command without PC (rad s)",
                m.iae_command_without_pc_rad_s,
            ),
            ("IAE actual |x_a-x_d| (rad s)", m.iae_actual_rad_s),
            ("energy master port in (J)", e.master_port_in_j),
            ("energy slave port out (J)", e.slave_port_out_j),
            ("energy master PC dissipated (J)", e.master_pc_dissipated_j),
            ("energy slave PC dissipated (J)", e.slave_pc_dissipated_j),
            ("energy net channel (J)", e.net_channel_j),
        ]
    }
}

impl Scenario for TwoMassPd {
    const KIND: ScenarioKind = ScenarioKind::TwoMassPd;
    type MasterRow = TwoMassMasterRow;
    type SlaveRow = TwoMassSlaveRow;
    type Master = TwoMassMaster;
    type Slave = TwoMassSlave;
    type Metrics = TwoMassMetrics;
    type Acc = TwoMassAccumulator;

    fn master(exp: &Experiment, mode: PcMode) -> Result<TwoMassMaster, PlantError> {
        Ok(TwoMassMaster::new(exp, mode))
    }
    fn slave(exp: &Experiment, mode: PcMode) -> Result<TwoMassSlave, PlantError> {
        Ok(TwoMassSlave::new(exp, mode))
    }
    fn accumulator(exp: &Experiment) -> TwoMassAccumulator {
        TwoMassAccumulator::new(exp)
    }
    fn headline(m: &TwoMassMetrics) -> Vec<(&'static str, f64)> {
        vec![
            ("peak |x_m - x_s| (m)", m.peak_difference_m),
            (
                "difference envelope, 3rd quarter (m/s)",
                m.difference_envelope_q3_m_s,
            ),
            (
                "difference envelope, 4th quarter (m/s)",
                m.difference_envelope_q4_m_s,
            ),
            ("difference growth q4/q3", m.difference_growth),
            ("sum envelope, 4th quarter (m/s)", m.sum_envelope_q4_m_s),
            ("sum growth q4/q3", m.sum_growth),
            ("energy initial (J)", m.energy_initial_j),
            ("energy max (J)", m.energy_max_j),
            ("energy final (J)", m.energy_final_j),
            ("energy channel absorbed (J)", m.channel_absorbed_j),
            ("energy master PC dissipated (J)", m.master_pc_dissipated_j),
            ("energy slave PC dissipated (J)", m.slave_pc_dissipated_j),
            ("saturated steps", m.saturated_steps as f64),
        ]
    }
}

impl Scenario for WallContact {
    const KIND: ScenarioKind = ScenarioKind::WallContact;
    type MasterRow = WallMasterRow;
    type SlaveRow = WallSlaveRow;
    type Master = WallMaster;
    type Slave = WallSlave;
    type Metrics = WallMetrics;
    type Acc = WallAccumulator;

    fn master(exp: &Experiment, mode: PcMode) -> Result<WallMaster, PlantError> {
        Ok(WallMaster::new(exp, mode))
    }
    fn slave(exp: &Experiment, mode: PcMode) -> Result<WallSlave, PlantError> {
        Ok(WallSlave::new(exp, mode))
    }
    fn accumulator(exp: &Experiment) -> WallAccumulator {
        WallAccumulator::new(exp)
    }
    fn headline(m: &WallMetrics) -> Vec<(&'static str, f64)> {
        vec![
            ("first contact (s)", m.first_contact_s),
            ("contact losses", m.contact_losses as f64),
            ("contact losses, tail", m.contact_losses_tail as f64),
            ("contact fraction, tail", m.contact_fraction_tail),
            ("penetration max (m)", m.penetration_max_m),
            (
                "reference force k_h (target - x_w) (N)",
                m.reference_force_n,
            ),
            ("contact force tail mean (N)", m.contact_force_tail_mean_n),
            ("contact force tail std (N)", m.contact_force_tail_std_n),
            (
                "chatter: tail std / reference force",
                m.contact_force_oscillation,
            ),
            (
                "fidelity: tail mean / reference force",
                m.contact_force_fidelity,
            ),
            ("contact force max (N)", m.contact_force_max_n),
            ("human effort (N s)", m.human_effort_ns),
            ("reference drift max (m)", m.drift_max_m),
            ("energy net channel (J)", m.net_channel_j),
            ("energy master PC dissipated (J)", m.master_pc_dissipated_j),
            ("energy slave PC dissipated (J)", m.slave_pc_dissipated_j),
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn with_scenario_names_the_type_of_each_kind() {
        for kind in ScenarioKind::ALL {
            assert_eq!(crate::with_scenario!(kind, S => S::KIND), kind);
        }
    }
}
