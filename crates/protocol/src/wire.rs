//! What the loops need to know about a data sample, whichever hop carries
//! it: its sequence number and stamps, how to validate it, and how a sender
//! or the shim stamps it. One trait, so one receive path and one send path
//! serve both sample types.

use core::fmt::Debug;

use iceoryx2::prelude::ZeroCopySend;

use crate::samples::{CommandSample, FeedbackSample};
use crate::validate::{Limits, Reject, Validator};

/// A data sample of the command or feedback hops.
pub trait Wire: Copy + Default + Debug + ZeroCopySend + 'static {
    fn seq(&self) -> u64;
    /// A copy of the sample as either kind (for recordings).
    fn any(&self) -> AnySample;
    fn t_send_ns(&self) -> u64;
    fn shim_tx_ns(&self) -> u64;
    /// The stamp of the sample's last transmission: the shim's, or the
    /// sender's when it came directly.
    #[inline]
    fn tx_stamp_ns(&self) -> u64 {
        match self.shim_tx_ns() {
            0 => self.t_send_ns(),
            t => t,
        }
    }
    /// Checks the sample against `limits` and the stream's sequence; on
    /// success it becomes the validator's last accepted.
    fn validate(&self, v: &mut Validator, limits: &Limits) -> Result<(), Reject>;
    /// The sender's header: sequence number, send time, flags.
    fn stamp_send(&mut self, seq: u64, t_send_ns: u64, flags: u32);
    fn stamp_shim_rx(&mut self, t_ns: u64);
    fn stamp_shim_tx(&mut self, t_ns: u64, requested_delay_ns: u64);
    /// The peer's newest sample this one answers: its `seq`, its sender's
    /// send stamp, and how long this sender held it (a duration on its own
    /// clock). Only feedback carries it; a command ignores it.
    #[inline]
    fn stamp_echo(&mut self, seq: u64, t_send_ns: u64, hold_ns: u64) {
        let _ = (seq, t_send_ns, hold_ns);
    }
    /// `(seq, t_send_ns, hold_ns)` of the echoed sample, if any.
    #[inline]
    fn echo(&self) -> Option<(u64, u64, u64)> {
        None
    }
}

/// A data sample of either kind, by value: what a recording keeps of each
/// sample a lane sent or received.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AnySample {
    Command(CommandSample),
    Feedback(FeedbackSample),
}

impl Default for AnySample {
    fn default() -> Self {
        AnySample::Command(CommandSample::default())
    }
}

impl AnySample {
    pub fn seq(&self) -> u64 {
        match self {
            AnySample::Command(c) => c.seq,
            AnySample::Feedback(f) => f.seq,
        }
    }
}

macro_rules! impl_wire {
    ($t:ty, $variant:ident, $check:ident, { $($extra:item)* }) => {
        impl Wire for $t {
            #[inline]
            fn any(&self) -> AnySample {
                AnySample::$variant(*self)
            }
            #[inline]
            fn seq(&self) -> u64 {
                self.seq
            }
            #[inline]
            fn t_send_ns(&self) -> u64 {
                self.t_send_ns
            }
            #[inline]
            fn shim_tx_ns(&self) -> u64 {
                self.shim_tx_ns
            }
            #[inline]
            fn validate(&self, v: &mut Validator, limits: &Limits) -> Result<(), Reject> {
                v.$check(self, limits)
            }
            #[inline]
            fn stamp_send(&mut self, seq: u64, t_send_ns: u64, flags: u32) {
                self.seq = seq;
                self.t_send_ns = t_send_ns;
                self.flags = flags;
            }
            #[inline]
            fn stamp_shim_rx(&mut self, t_ns: u64) {
                self.shim_rx_ns = t_ns;
            }
            #[inline]
            fn stamp_shim_tx(&mut self, t_ns: u64, requested_delay_ns: u64) {
                self.shim_tx_ns = t_ns;
                self.requested_delay_ns = requested_delay_ns;
            }
            $($extra)*
        }
    };
}

impl_wire!(CommandSample, Command, check_command, {});
impl_wire!(FeedbackSample, Feedback, check_feedback, {
    #[inline]
    fn stamp_echo(&mut self, seq: u64, t_send_ns: u64, hold_ns: u64) {
        self.cmd_seq = seq;
        self.cmd_t_send_ns = t_send_ns;
        self.cmd_hold_ns = hold_ns;
    }
    #[inline]
    fn echo(&self) -> Option<(u64, u64, u64)> {
        (self.cmd_seq != 0).then_some((self.cmd_seq, self.cmd_t_send_ns, self.cmd_hold_ns))
    }
});

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stamps_and_last_transmission() {
        let mut c = CommandSample::default();
        c.stamp_send(7, 100, 3);
        assert_eq!((c.seq(), c.t_send_ns(), c.flags), (7, 100, 3));
        assert_eq!(c.tx_stamp_ns(), 100);
        c.stamp_shim_rx(150);
        c.stamp_shim_tx(250, 90);
        assert_eq!((c.shim_rx_ns, c.requested_delay_ns), (150, 90));
        assert_eq!(c.tx_stamp_ns(), 250);
        let mut v = Validator::new();
        let mut f = FeedbackSample {
            f_s_lbf: f64::NAN,
            ..Default::default()
        };
        f.stamp_send(1, 5, 0);
        assert!(f.validate(&mut v, &Limits::default()).is_err());
        f.f_s_lbf = 1.0;
        assert!(f.validate(&mut v, &Limits::default()).is_ok());
        // Only feedback echoes the command it answers.
        assert_eq!(f.echo(), None);
        f.stamp_echo(41, 1_000, 30);
        assert_eq!(f.echo(), Some((41, 1_000, 30)));
        c.stamp_echo(41, 1_000, 30);
        assert_eq!(c.echo(), None);
    }
}
