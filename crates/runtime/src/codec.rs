//! The mapping between the devices' step inputs and outputs (`teleop`'s
//! plain structs) and the wire samples. Every master-side device speaks
//! `FeedbackIn`/`CommandOut` and every slave-side one `CommandIn`/
//! `FeedbackOut`, so this is the only mapping there is.

use protocol::{CommandSample, FeedbackSample, Wire, sample_flags};
use teleop::{CommandIn, CommandOut, FeedbackIn, FeedbackOut};

/// A step input decoded from its wire sample.
pub trait FromWire: Copy {
    type Wire: Wire;
    fn from_wire(w: &Self::Wire) -> Self;
}

/// A step output encoded into its wire sample (header left to the sender).
pub trait ToWire: Copy {
    type Wire: Wire;
    fn to_wire(&self, pc_mode: u32) -> Self::Wire;
    /// The sender's watchdog holds its safe state.
    fn watchdog(&self) -> bool;
    fn pc_active(&self) -> bool;
    /// `sample_flags` bits of this output.
    fn flags(&self) -> u32 {
        let mut f = 0;
        if self.watchdog() {
            f |= sample_flags::WATCHDOG | sample_flags::SAFE_STATE;
        }
        if self.pc_active() {
            f |= sample_flags::PC_ACTIVE;
        }
        f
    }
}

impl FromWire for FeedbackIn {
    type Wire = FeedbackSample;
    #[inline]
    fn from_wire(w: &FeedbackSample) -> Self {
        FeedbackIn {
            f_s_lbf: w.f_s_lbf,
            x_a_rad: w.x_a_rad,
            v_a_rad_s: w.v_a_rad_s,
            energy_in_j: w.energy_in_j,
        }
    }
}

impl FromWire for CommandIn {
    type Wire = CommandSample;
    #[inline]
    fn from_wire(w: &CommandSample) -> Self {
        CommandIn {
            x_m_rad: w.x_m_rad,
            v_m_rad_s: w.v_m_rad_s,
            energy_in_j: w.energy_in_j,
        }
    }
}

impl ToWire for CommandOut {
    type Wire = CommandSample;
    #[inline]
    fn to_wire(&self, pc_mode: u32) -> CommandSample {
        CommandSample {
            x_m_rad: self.x_m_rad,
            v_m_rad_s: self.v_m_rad_s,
            energy_in_j: self.energy_in_j,
            pc_mode,
            ..CommandSample::default()
        }
    }
    fn watchdog(&self) -> bool {
        self.watchdog
    }
    fn pc_active(&self) -> bool {
        self.pc_active
    }
}

impl ToWire for FeedbackOut {
    type Wire = FeedbackSample;
    #[inline]
    fn to_wire(&self, pc_mode: u32) -> FeedbackSample {
        FeedbackSample {
            f_s_lbf: self.f_s_lbf,
            x_a_rad: self.x_a_rad,
            v_a_rad_s: self.v_a_rad_s,
            x_sc_rad: self.x_sc_rad,
            energy_in_j: self.energy_in_j,
            pc_mode,
            ..FeedbackSample::default()
        }
    }
    fn watchdog(&self) -> bool {
        self.watchdog
    }
    fn pc_active(&self) -> bool {
        self.pc_active
    }
}

/// `ptdpc::PcMode` as carried in the samples' `pc_mode` field.
pub fn wire_mode(mode: ptdpc::PcMode) -> u32 {
    protocol::WirePcMode::from(mode).to_wire()
}
