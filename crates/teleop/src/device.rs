//! The seam between a loop and what it drives, for the simulator and the
//! real-time processes alike: one step per period, from the newest sample
//! received since the previous step (if any) to the telemetry row and the
//! sample to send, with no allocation and no blocking. The vehicle's sides
//! implement it over any [`crate::hardware`]: a real wheel or vehicle
//! implements a hardware trait, not this one.
//!
//! Every master-side device takes [`FeedbackIn`] and gives [`CommandOut`],
//! every slave-side device the reverse, so the loops and the wire carry any
//! device without code of their own for it; only the row type is the
//! device's.

use crate::hardware::{MassHardware, VehicleHardware, WheelHardware};
use crate::ports::{CommandIn, CommandOut, FeedbackIn, FeedbackOut};
use crate::two_mass::{TwoMassMaster, TwoMassMasterRow, TwoMassSlave, TwoMassSlaveRow};
use crate::vehicle::master::MasterSide;
use crate::vehicle::rows::{MasterRow, SlaveRow};
use crate::vehicle::slave::SlaveSide;
use crate::wall::{WallMaster, WallMasterRow, WallSlave, WallSlaveRow};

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

impl<W: WheelHardware> Device for MasterSide<W> {
    type In = FeedbackIn;
    type Out = CommandOut;
    type Row = MasterRow;
    #[inline]
    fn step(&mut self, t_s: f64, dt_s: f64, input: Option<&FeedbackIn>) -> (MasterRow, CommandOut) {
        MasterSide::step(self, t_s, dt_s, input)
    }
}

impl<V: VehicleHardware> Device for SlaveSide<V> {
    type In = CommandIn;
    type Out = FeedbackOut;
    type Row = SlaveRow;
    #[inline]
    fn step(&mut self, t_s: f64, dt_s: f64, input: Option<&CommandIn>) -> (SlaveRow, FeedbackOut) {
        SlaveSide::step(self, t_s, dt_s, input)
    }
}

/// The translational scenarios' sides, over any mass.
impl<M: MassHardware> Device for TwoMassMaster<M> {
    type In = FeedbackIn;
    type Out = CommandOut;
    type Row = TwoMassMasterRow;
    #[inline]
    fn step(&mut self, t_s: f64, dt_s: f64, input: Option<&FeedbackIn>) -> (Self::Row, CommandOut) {
        TwoMassMaster::step(self, t_s, dt_s, input)
    }
}

impl<M: MassHardware> Device for TwoMassSlave<M> {
    type In = CommandIn;
    type Out = FeedbackOut;
    type Row = TwoMassSlaveRow;
    #[inline]
    fn step(&mut self, t_s: f64, dt_s: f64, input: Option<&CommandIn>) -> (Self::Row, FeedbackOut) {
        TwoMassSlave::step(self, t_s, dt_s, input)
    }
}
impl<M: MassHardware> Device for WallMaster<M> {
    type In = FeedbackIn;
    type Out = CommandOut;
    type Row = WallMasterRow;
    #[inline]
    fn step(&mut self, t_s: f64, dt_s: f64, input: Option<&FeedbackIn>) -> (Self::Row, CommandOut) {
        WallMaster::step(self, t_s, dt_s, input)
    }
}

impl<M: MassHardware> Device for WallSlave<M> {
    type In = CommandIn;
    type Out = FeedbackOut;
    type Row = WallSlaveRow;
    #[inline]
    fn step(&mut self, t_s: f64, dt_s: f64, input: Option<&CommandIn>) -> (Self::Row, FeedbackOut) {
        WallSlave::step(self, t_s, dt_s, input)
    }
}
