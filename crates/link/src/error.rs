//! Parameter validation errors. Each names the offending field (relative to the
//! link direction's table, e.g. `delay.max_s`) so `config` can map it to a key.

/// Why a [`crate::LinkParams`] was rejected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LinkError {
    /// A scalar is outside its allowed range (or not finite).
    #[error("link parameter `{field}` = {value} is invalid: must be {requirement}")]
    OutOfRange {
        field: &'static str,
        value: f64,
        requirement: &'static str,
    },
    /// Uniform delay bounds are inverted.
    #[error("link parameter `delay.max_s` = {max_s} must be >= `delay.min_s` = {min_s}")]
    MinAboveMax { min_s: f64, max_s: f64 },
    /// A delay trace needs at least one value.
    #[error("link parameter `delay.delays_s` must not be empty")]
    EmptyTrace,
    /// One trace entry is negative or not finite.
    #[error(
        "link parameter `delay.delays_s[{index}]` = {value} is invalid: must be finite and >= 0"
    )]
    BadTraceValue { index: usize, value: f64 },
    /// The delay line must hold at least one sample, and a bounded number.
    #[error("link parameter `capacity` = {value} is invalid: must be in 1..={max}")]
    Capacity { value: usize, max: usize },
}

impl LinkError {
    /// The parameter path this error is about, e.g. `"delay.max_s"`.
    pub fn field(&self) -> &'static str {
        match self {
            Self::OutOfRange { field, .. } => field,
            Self::MinAboveMax { .. } => "delay.max_s",
            Self::EmptyTrace | Self::BadTraceValue { .. } => "delay.delays_s",
            Self::Capacity { .. } => "capacity",
        }
    }
}
