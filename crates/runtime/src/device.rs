//! The seam between a process loop and what it drives. The simulated
//! plants (`teleop::MasterSide`, `teleop::SlaveSide`) implement these; a
//! real wheel or vehicle driver implements the same one-step contract (read
//! sensors, run the side's controller on the newest sample, drive the
//! actuator, return the telemetry row and the sample to publish), with no
//! allocation and no blocking.

use teleop::{
    CommandIn, CommandOut, FeedbackIn, FeedbackOut, MasterRow, MasterSide, SlaveRow, SlaveSide,
};

/// The master side of one 1 kHz cycle.
pub trait MasterDevice {
    fn step(
        &mut self,
        t_s: f64,
        dt_s: f64,
        feedback: Option<&FeedbackIn>,
    ) -> (MasterRow, CommandOut);
}

/// The slave side of one 5 Hz cycle.
pub trait SlaveDevice {
    fn step(&mut self, t_s: f64, dt_s: f64, command: Option<&CommandIn>)
    -> (SlaveRow, FeedbackOut);
}

impl MasterDevice for MasterSide {
    #[inline]
    fn step(
        &mut self,
        t_s: f64,
        dt_s: f64,
        feedback: Option<&FeedbackIn>,
    ) -> (MasterRow, CommandOut) {
        MasterSide::step(self, t_s, dt_s, feedback)
    }
}

impl SlaveDevice for SlaveSide {
    #[inline]
    fn step(
        &mut self,
        t_s: f64,
        dt_s: f64,
        command: Option<&CommandIn>,
    ) -> (SlaveRow, FeedbackOut) {
        SlaveSide::step(self, t_s, dt_s, command)
    }
}

/// `ptdpc::PcMode` as carried in the samples' `pc_mode` field.
pub fn wire_mode(mode: ptdpc::PcMode) -> u32 {
    let w = match mode {
        ptdpc::PcMode::Off => protocol::WirePcMode::Off,
        ptdpc::PcMode::Ptdpc => protocol::WirePcMode::Ptdpc,
        ptdpc::PcMode::Tdpa => protocol::WirePcMode::Tdpa,
    };
    w.to_wire()
}
