//! Errors of the analysis routines.

/// Why an analysis could not give an answer.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AnalysisError {
    /// A parameter is out of its domain (not finite, negative, zero where it
    /// must be positive).
    #[error("parameter `{name}` = {value} is invalid: {reason}")]
    InvalidParameter {
        /// Field name, e.g. `mass_kg`.
        name: &'static str,
        /// The offending value.
        value: f64,
        /// What it must be.
        reason: &'static str,
    },
    /// A polynomial coefficient is NaN or infinite.
    #[error("polynomial coefficient {index} is not finite ({value})")]
    NonFiniteCoefficient {
        /// Position (power of the variable).
        index: usize,
        /// The offending value.
        value: f64,
    },
    /// `P` must have a higher degree than `Q` (retarded, not neutral, type).
    #[error("quasi-polynomial is not of retarded type: deg P = {deg_p:?}, deg Q = {deg_q:?}")]
    NotRetarded {
        /// Degree of `P` (`None` for the zero polynomial).
        deg_p: Option<usize>,
        /// Degree of `Q` (`None` for the zero polynomial).
        deg_q: Option<usize>,
    },
    /// The system is not (asymptotically) stable at zero delay, so there is
    /// no first crossing to speak of.
    #[error("not stable at zero delay: {0}")]
    UnstableAtZeroDelay(&'static str),
    /// More than one root is pinned at `s = 0` (or `z = 1`) for every delay,
    /// e.g. a free undamped mass; the analysis modulo one rigid-body root
    /// does not apply.
    #[error("degenerate system: {0}")]
    Degenerate(&'static str),
    /// The polynomial root finder did not converge.
    #[error(
        "root finder did not converge for a degree-{degree} polynomial in {iterations} iterations"
    )]
    RootFinding {
        /// Degree of the polynomial.
        degree: usize,
        /// Iterations spent.
        iterations: usize,
    },
    /// A bracketed root search was given an interval without a sign change.
    #[error("no sign change on [{lo}, {hi}]")]
    NoBracket {
        /// Lower end.
        lo: f64,
        /// Upper end.
        hi: f64,
    },
    /// Two independent computations of the same quantity disagree; the
    /// message names them.
    #[error("internal consistency check failed: {0}")]
    Inconsistent(&'static str),
    /// The step scan reached its cap without finding the instability the
    /// crossing analysis predicts.
    #[error("no instability found up to {max_steps} steps of delay")]
    ScanLimit {
        /// The cap.
        max_steps: usize,
    },
    /// The mode is delay-independently stable: there is no critical delay to
    /// compare against.
    #[error("mode is delay-independently stable: no critical delay")]
    NoCrossing,
}
