//! The seam between a loop and what it drives, for the simulator and the
//! real-time processes alike: one step per period, from the newest sample
//! received since the previous step (if any) to the telemetry row and the
//! sample to send. The simulated plants implement it; a real wheel or
//! vehicle driver implements the same contract (read sensors, run the
//! side's controller, drive the actuator), with no allocation and no
//! blocking.
//!
//! Every master-side device takes [`FeedbackIn`] and gives [`CommandOut`],
//! every slave-side device the reverse, so the loops and the wire carry any
//! device without code of their own for it; only the row type is the
//! device's.

use crate::master::{CommandOut, FeedbackIn, MasterSide};
use crate::slave::{CommandIn, FeedbackOut, SlaveSide};
use crate::telemetry::{MasterRow, SlaveRow};

/// One side's step.
pub trait Device {
    /// The newest sample from the peer, as received.
    type In: Copy;
    /// What this side sends after the step.
    type Out: Copy;
    /// One telemetry row per step (the CSV's columns are its fields).
    type Row: Copy + Default;
    fn step(&mut self, t_s: f64, dt_s: f64, input: Option<&Self::In>) -> (Self::Row, Self::Out);
}

impl Device for MasterSide {
    type In = FeedbackIn;
    type Out = CommandOut;
    type Row = MasterRow;
    #[inline]
    fn step(&mut self, t_s: f64, dt_s: f64, input: Option<&FeedbackIn>) -> (MasterRow, CommandOut) {
        MasterSide::step(self, t_s, dt_s, input)
    }
}

impl Device for SlaveSide {
    type In = CommandIn;
    type Out = FeedbackOut;
    type Row = SlaveRow;
    #[inline]
    fn step(&mut self, t_s: f64, dt_s: f64, input: Option<&CommandIn>) -> (SlaveRow, FeedbackOut) {
        SlaveSide::step(self, t_s, dt_s, input)
    }
}
