//! Per-direction delay and loss model.

/// One-way delay of each sample.
#[derive(Debug, Clone, PartialEq)]
pub enum DelayModel {
    Constant {
        delay_s: f64,
    },
    /// Uniform in [min_s, max_s]; `correlation` in [0, 1) blends each draw with
    /// the previous delay (AR(1)), so 0 is white jitter.
    Uniform {
        min_s: f64,
        max_s: f64,
        correlation: f64,
    },
    /// Normal(mean_s, std_s) truncated below at `min_s`, AR(1) `correlation`.
    Normal {
        mean_s: f64,
        std_s: f64,
        min_s: f64,
        correlation: f64,
    },
    /// Per-packet delays replayed in order (from a CSV trace), wrapping at the
    /// end when `repeat`, else holding the last value.
    Trace {
        delays_s: Vec<f64>,
        repeat: bool,
    },
}

/// Which samples never arrive.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LossModel {
    None,
    Bernoulli {
        p: f64,
    },
    /// Two-state Markov chain: in Good lose with `loss_good`, in Bad with
    /// `loss_bad`; transition probabilities per sample.
    GilbertElliott {
        p_good_to_bad: f64,
        p_bad_to_good: f64,
        loss_good: f64,
        loss_bad: f64,
    },
}

/// What to do with a sample that arrives after a newer one was released.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ReorderPolicy {
    /// Release every sample when due, even out of order.
    DeliverAll,
    /// Drop a sample older (by sequence) than one already released.
    DropLate,
    /// Keep FIFO order: a sample is never released before an older one
    /// (a slow sample holds the ones behind it).
    Fifo,
}

// The config and JSON names.
names::names!(ReorderPolicy { DeliverAll => "deliver_all", DropLate => "drop_late", Fifo => "fifo" }, serde);

#[derive(Debug, Clone, PartialEq)]
pub struct LinkParams {
    pub delay: DelayModel,
    pub loss: LossModel,
    /// When set, the relay forwards only the newest arrived sample at each
    /// multiple of this period (the paper's serial service runs every 100 ms);
    /// older samples waiting in the same period are superseded.
    pub relay_period_s: Option<f64>,
    pub reorder: ReorderPolicy,
    /// Samples in flight the delay line can hold (pre-allocated).
    pub capacity: usize,
}

/// The model's decision for one sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// Arrives at this CLOCK_MONOTONIC-like time (ns on the caller's clock).
    Deliver { at_ns: u64, requested_delay_ns: u64 },
    /// Lost by the loss model.
    Lost,
}
