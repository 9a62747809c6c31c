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

use crate::hardware::{VehicleHardware, WheelHardware};
use crate::ports::{CommandIn, CommandOut, FeedbackIn, FeedbackOut};
use crate::vehicle::master::MasterSide;
use crate::vehicle::rows::{MasterRow, SlaveRow};
use crate::vehicle::slave::SlaveSide;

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

/// The scenario devices forward to their inherent `step`, like the vehicle's.
macro_rules! device {
    ($ty:ty, $in:ty, $out:ty, $row:ty) => {
        impl Device for $ty {
            type In = $in;
            type Out = $out;
            type Row = $row;
            #[inline]
            fn step(&mut self, t_s: f64, dt_s: f64, input: Option<&$in>) -> ($row, $out) {
                <$ty>::step(self, t_s, dt_s, input)
            }
        }
    };
}

device!(
    crate::two_mass::TwoMassMaster,
    FeedbackIn,
    CommandOut,
    crate::two_mass::TwoMassMasterRow
);
device!(
    crate::two_mass::TwoMassSlave,
    CommandIn,
    FeedbackOut,
    crate::two_mass::TwoMassSlaveRow
);
device!(
    crate::wall::WallMaster,
    FeedbackIn,
    CommandOut,
    crate::wall::WallMasterRow
);
device!(
    crate::wall::WallSlave,
    CommandIn,
    FeedbackOut,
    crate::wall::WallSlaveRow
);
