//! Validation of received samples: nothing non-finite, out of range, stale or
//! duplicated reaches a controller or an actuator. Allocation-free.

use crate::samples::{CommandSample, FeedbackSample, WirePcMode};

/// Magnitude limits a received sample must respect.
///
/// The defaults are deliberately loose physical envelopes (reject garbage,
/// not merely unusual values): the runtime should tighten them from config.
/// - `max_abs_angle_rad = π`: half a wheel turn; the vehicle's steering lock
///   is 0.3 rad, so any valid master or slave angle is far inside.
/// - `max_abs_velocity_rad_s = 50`: well above a human flicking a 5 Nm wheel.
/// - `max_abs_force_lbf = 300`: the TS-250 load cell saturates at 250 lbf.
/// - `max_abs_energy_j = 1e6`: cumulative TDPA energy; 100 W sustained for
///   almost 3 h.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    pub max_abs_angle_rad: f64,
    pub max_abs_velocity_rad_s: f64,
    pub max_abs_force_lbf: f64,
    pub max_abs_energy_j: f64,
}

impl Default for Limits {
    fn default() -> Self {
        Self {
            max_abs_angle_rad: core::f64::consts::PI,
            max_abs_velocity_rad_s: 50.0,
            max_abs_force_lbf: 300.0,
            max_abs_energy_j: 1.0e6,
        }
    }
}

/// Why a sample was rejected. `Copy` and allocation-free so a real-time loop
/// can keep it, count it and flag it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum Reject {
    #[error("field {field} is not finite")]
    NonFinite { field: &'static str },
    #[error("field {field} is out of range")]
    OutOfRange { field: &'static str },
    #[error("sequence went backwards: got {got}, last accepted {last}")]
    SeqBackwards { got: u64, last: u64 },
    #[error("duplicate sequence number {seq}")]
    Duplicate { seq: u64 },
    #[error("unknown passivity mode")]
    BadMode,
    /// A device's own clock did not advance (counted with `seq_backwards`:
    /// both say the stream went backwards).
    #[error("device stamp went backwards: got {got} ns, last accepted {last} ns")]
    StampBackwards { got: u64, last: u64 },
}

/// Rejections per reason.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RejectCounts {
    pub non_finite: u64,
    pub out_of_range: u64,
    pub seq_backwards: u64,
    pub duplicate: u64,
    pub bad_mode: u64,
}

impl RejectCounts {
    pub fn record(&mut self, r: &Reject) {
        let c = match r {
            Reject::NonFinite { .. } => &mut self.non_finite,
            Reject::OutOfRange { .. } => &mut self.out_of_range,
            Reject::SeqBackwards { .. } | Reject::StampBackwards { .. } => &mut self.seq_backwards,
            Reject::Duplicate { .. } => &mut self.duplicate,
            Reject::BadMode => &mut self.bad_mode,
        };
        *c = c.saturating_add(1);
    }

    pub fn total(&self) -> u64 {
        self.non_finite
            .saturating_add(self.out_of_range)
            .saturating_add(self.seq_backwards)
            .saturating_add(self.duplicate)
            .saturating_add(self.bad_mode)
    }
}

/// Per-stream validator: one per subscriber, remembering the last accepted seq.
///
/// Gaps are accepted (the link loses samples); a sequence number equal to or
/// below the last accepted one is rejected (duplicate or reordered/stale).
/// The first sample after [`Validator::new`] or [`Validator::reset_sequence`]
/// is accepted whatever its number.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Validator {
    last_seq: Option<u64>,
    accepted: u64,
    counts: RejectCounts,
}

fn finite(v: f64, field: &'static str) -> Result<(), Reject> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(Reject::NonFinite { field })
    }
}

pub(crate) fn within(v: f64, max_abs: f64, field: &'static str) -> Result<(), Reject> {
    finite(v, field)?;
    if v.abs() <= max_abs {
        Ok(())
    } else {
        Err(Reject::OutOfRange { field })
    }
}

fn mode(pc_mode: u32) -> Result<(), Reject> {
    WirePcMode::from_wire(pc_mode)
        .map(|_| ())
        .ok_or(Reject::BadMode)
}

impl Validator {
    pub const fn new() -> Self {
        Self {
            last_seq: None,
            accepted: 0,
            counts: RejectCounts {
                non_finite: 0,
                out_of_range: 0,
                seq_backwards: 0,
                duplicate: 0,
                bad_mode: 0,
            },
        }
    }

    /// Forget the last accepted sequence number (counters are kept).
    ///
    /// A restarted peer starts again at seq 0, which would otherwise be
    /// rejected as backwards forever. The runtime calls this when it sees the
    /// peer's new `run_id` or `pid` in the peer's `StatusSample`; it must not
    /// be called on a data sample's say-so, or a replayed stream could reset it.
    pub fn reset_sequence(&mut self) {
        self.last_seq = None;
    }

    pub fn last_seq(&self) -> Option<u64> {
        self.last_seq
    }

    pub fn accepted(&self) -> u64 {
        self.accepted
    }

    pub fn counts(&self) -> &RejectCounts {
        &self.counts
    }

    /// Validates a command for the slave; on success it becomes the last accepted.
    pub fn check_command(&mut self, s: &CommandSample, l: &Limits) -> Result<(), Reject> {
        let r = self.sequence(s.seq).and_then(|()| {
            within(s.x_m_rad, l.max_abs_angle_rad, "x_m_rad")?;
            within(s.v_m_rad_s, l.max_abs_velocity_rad_s, "v_m_rad_s")?;
            within(s.energy_in_j, l.max_abs_energy_j, "energy_in_j")?;
            mode(s.pc_mode)
        });
        self.conclude(s.seq, r)
    }

    /// Validates feedback for the master; on success it becomes the last accepted.
    pub fn check_feedback(&mut self, s: &FeedbackSample, l: &Limits) -> Result<(), Reject> {
        let r = self.sequence(s.seq).and_then(|()| {
            within(s.f_s_lbf, l.max_abs_force_lbf, "f_s_lbf")?;
            within(s.x_a_rad, l.max_abs_angle_rad, "x_a_rad")?;
            within(s.v_a_rad_s, l.max_abs_velocity_rad_s, "v_a_rad_s")?;
            within(s.x_sc_rad, l.max_abs_angle_rad, "x_sc_rad")?;
            within(s.energy_in_j, l.max_abs_energy_j, "energy_in_j")?;
            mode(s.pc_mode)
        });
        self.conclude(s.seq, r)
    }

    pub(crate) fn sequence(&self, seq: u64) -> Result<(), Reject> {
        match self.last_seq {
            Some(last) if seq == last => Err(Reject::Duplicate { seq }),
            Some(last) if seq < last => Err(Reject::SeqBackwards { got: seq, last }),
            _ => Ok(()),
        }
    }

    pub(crate) fn conclude(&mut self, seq: u64, r: Result<(), Reject>) -> Result<(), Reject> {
        match &r {
            Ok(()) => {
                self.last_seq = Some(seq);
                self.accepted = self.accepted.saturating_add(1);
            }
            Err(e) => self.counts.record(e),
        }
        r
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cmd(seq: u64) -> CommandSample {
        CommandSample {
            seq,
            x_m_rad: 0.1,
            v_m_rad_s: -0.5,
            pc_mode: 1,
            ..Default::default()
        }
    }

    fn fb(seq: u64) -> FeedbackSample {
        FeedbackSample {
            seq,
            f_s_lbf: 75.0,
            x_a_rad: 0.2,
            x_sc_rad: 0.25,
            pc_mode: 2,
            ..Default::default()
        }
    }

    #[test]
    fn accepts_good_and_allows_gaps() {
        let (mut v, l) = (Validator::new(), Limits::default());
        assert_eq!(v.check_command(&cmd(5), &l), Ok(()));
        assert_eq!(v.check_command(&cmd(6), &l), Ok(()));
        assert_eq!(v.check_command(&cmd(100), &l), Ok(()));
        assert_eq!(v.last_seq(), Some(100));
        assert_eq!(v.accepted(), 3);
        assert_eq!(v.counts().total(), 0);
    }

    #[test]
    fn rejects_nan_and_inf_per_field() {
        let (mut v, l) = (Validator::new(), Limits::default());
        let mut s = cmd(1);
        s.x_m_rad = f64::NAN;
        assert_eq!(
            v.check_command(&s, &l),
            Err(Reject::NonFinite { field: "x_m_rad" })
        );
        let mut s = cmd(2);
        s.v_m_rad_s = f64::NEG_INFINITY;
        assert_eq!(
            v.check_command(&s, &l),
            Err(Reject::NonFinite { field: "v_m_rad_s" })
        );
        let mut f = fb(1);
        f.f_s_lbf = f64::INFINITY;
        assert_eq!(
            v.check_feedback(&f, &l),
            Err(Reject::NonFinite { field: "f_s_lbf" })
        );
        let mut f = fb(2);
        f.energy_in_j = f64::NAN;
        assert_eq!(
            v.check_feedback(&f, &l),
            Err(Reject::NonFinite {
                field: "energy_in_j"
            })
        );
        assert_eq!(v.counts().non_finite, 4);
        // Nothing was accepted, so the first good sample still passes.
        assert_eq!(v.last_seq(), None);
    }

    #[test]
    fn rejects_out_of_range() {
        let (mut v, l) = (Validator::new(), Limits::default());
        let mut s = cmd(1);
        s.x_m_rad = -4.0;
        assert_eq!(
            v.check_command(&s, &l),
            Err(Reject::OutOfRange { field: "x_m_rad" })
        );
        let mut f = fb(1);
        f.f_s_lbf = -300.5;
        assert_eq!(
            v.check_feedback(&f, &l),
            Err(Reject::OutOfRange { field: "f_s_lbf" })
        );
        let mut f = fb(2);
        f.x_sc_rad = 3.2;
        assert_eq!(
            v.check_feedback(&f, &l),
            Err(Reject::OutOfRange { field: "x_sc_rad" })
        );
        // Exactly at the limit is allowed.
        let mut f = fb(3);
        f.f_s_lbf = l.max_abs_force_lbf;
        assert_eq!(v.check_feedback(&f, &l), Ok(()));
        assert_eq!(v.counts().out_of_range, 3);
    }

    #[test]
    fn rejects_bad_mode() {
        let (mut v, l) = (Validator::new(), Limits::default());
        let mut s = cmd(1);
        s.pc_mode = 7;
        assert_eq!(v.check_command(&s, &l), Err(Reject::BadMode));
        assert_eq!(v.counts().bad_mode, 1);
    }

    #[test]
    fn rejects_backwards_and_duplicate() {
        let (mut v, l) = (Validator::new(), Limits::default());
        assert_eq!(v.check_feedback(&fb(10), &l), Ok(()));
        assert_eq!(
            v.check_feedback(&fb(10), &l),
            Err(Reject::Duplicate { seq: 10 })
        );
        assert_eq!(
            v.check_feedback(&fb(9), &l),
            Err(Reject::SeqBackwards { got: 9, last: 10 })
        );
        assert_eq!(v.check_feedback(&fb(12), &l), Ok(()));
        let c = v.counts();
        assert_eq!((c.duplicate, c.seq_backwards, c.total()), (1, 1, 2));
    }

    #[test]
    fn rejected_sample_does_not_advance_sequence() {
        let (mut v, l) = (Validator::new(), Limits::default());
        assert_eq!(v.check_command(&cmd(1), &l), Ok(()));
        let mut bad = cmd(5);
        bad.x_m_rad = f64::NAN;
        assert!(v.check_command(&bad, &l).is_err());
        assert_eq!(v.last_seq(), Some(1));
        assert_eq!(v.check_command(&cmd(3), &l), Ok(()));
    }

    #[test]
    fn reset_accepts_restarted_peer() {
        let (mut v, l) = (Validator::new(), Limits::default());
        assert_eq!(v.check_command(&cmd(500), &l), Ok(()));
        assert!(v.check_command(&cmd(0), &l).is_err());
        v.reset_sequence();
        assert_eq!(v.check_command(&cmd(0), &l), Ok(()));
        // Counters survive the reset.
        assert_eq!(v.counts().seq_backwards, 1);
    }

    #[test]
    fn reject_is_small_and_displays() {
        assert!(core::mem::size_of::<Reject>() <= 24);
        let e = Reject::SeqBackwards { got: 1, last: 2 };
        assert_eq!(
            e.to_string(),
            "sequence went backwards: got 1, last accepted 2"
        );
    }
}
