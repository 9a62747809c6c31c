//! The delay/loss channel between master and slave, as a seeded, deterministic
//! model. The simulator and the shim process run exactly this code, so a shim
//! run can be held against its simulated twin.
//!
//! Two parts:
//! - [`LinkModel`] decides, per sent sample, whether it is lost and when it
//!   arrives (delay distribution, loss model).
//! - [`DelayLine`] holds samples in flight in pre-allocated storage and releases
//!   them when due, applying relay quantisation and the reorder policy for late
//!   or overtaken samples.
//!
//! Neither allocates after construction, so both can run inside a real-time loop.

pub mod delay_line;
pub mod error;
pub mod link_model;
pub mod model;
mod validate;

pub use delay_line::{DelayLine, Delivery, LinkStats};
pub use error::LinkError;
/// Seed stream ids of the two directions' random draws. The simulator and
/// the shim both use these, so a real-time run replays the simulator's
/// delays and losses draw for draw.
pub const FORWARD_STREAM: u64 = 1;
pub const BACKWARD_STREAM: u64 = 2;

pub use link_model::LinkModel;
pub use model::{DelayModel, LinkParams, LossModel, ReorderPolicy, Verdict};

/// Seconds to nanoseconds, rounded to the nearest ns. Callers pass validated,
/// finite, non-negative values; the `as` cast saturates on absurdly large ones.
pub(crate) fn secs_to_ns(t_s: f64) -> u64 {
    let ns = t_s * 1e9;
    // Round half away from zero, as f64::round, without its libm call (one
    // per sample): the fraction ns - trunc(ns) is exact below 2^53.
    // Signed conversions: one instruction each way on x86-64 (the unsigned
    // ones are sequences), and the same values in this range.
    if (0.0..9.0e15).contains(&ns) {
        let int = ns as i64;
        (if ns - int as f64 >= 0.5 { int + 1 } else { int }) as u64
    } else {
        ns.round() as u64
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn secs_to_ns_rounds_as_f64_round() {
        let mut r = seeded::Rng::new(11);
        let halfway = [0.0, 0.5e-9, 1.5e-9, 2.5e-9, 0.1234567895, 0.15, 1e-3, 7.0];
        let draws = (0..100_000).map(|_| r.uniform() * 2.0);
        for t in halfway.into_iter().chain(draws) {
            assert_eq!(super::secs_to_ns(t), (t * 1e9).round() as u64, "{t}");
        }
        assert_eq!(super::secs_to_ns(1e300), u64::MAX);
    }
}
