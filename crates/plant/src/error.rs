//! Construction-time validation errors. Step functions never fail: every
//! parameter is checked once here, so the loops only see sane values.

/// A rejected parameter, named as `<model>.<field>` so a config error can be
/// traced back to its key.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlantError {
    #[error("invalid parameter `{param}` = {value}: {reason}")]
    InvalidParam {
        param: &'static str,
        value: f64,
        reason: &'static str,
    },
    #[error("invalid reference trace at sample {index}: {reason}")]
    InvalidTrace { index: usize, reason: &'static str },
}

fn invalid(param: &'static str, value: f64, reason: &'static str) -> PlantError {
    PlantError::InvalidParam {
        param,
        value,
        reason,
    }
}

pub(crate) fn finite(param: &'static str, value: f64) -> Result<f64, PlantError> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(invalid(param, value, "must be finite"))
    }
}

pub(crate) fn non_negative(param: &'static str, value: f64) -> Result<f64, PlantError> {
    if finite(param, value)? >= 0.0 {
        Ok(value)
    } else {
        Err(invalid(param, value, "must be >= 0"))
    }
}

pub(crate) fn positive(param: &'static str, value: f64) -> Result<f64, PlantError> {
    if finite(param, value)? > 0.0 {
        Ok(value)
    } else {
        Err(invalid(param, value, "must be > 0"))
    }
}

/// Non-finite inputs to a step function are faults upstream; the models treat
/// them as zero so a single bad sample can never poison the state with NaN.
pub(crate) fn or_zero(value: f64) -> f64 {
    if value.is_finite() { value } else { 0.0 }
}

/// An actuator's command as it may act: a non-finite one counts as none
/// (0), the rest clamped to ±`limit` (the motor's peak torque, the force
/// limit). The one rule of every motor model and device link.
#[inline]
pub fn limited(value: f64, limit: f64) -> f64 {
    or_zero(value).clamp(-limit, limit)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap (workspace rule)
mod tests {
    use super::*;

    #[test]
    fn validators_name_the_parameter() {
        assert!(positive("a.b", 1.0).is_ok());
        let e = positive("wheel.inertia_kg_m2", 0.0).unwrap_err();
        assert!(e.to_string().contains("wheel.inertia_kg_m2"), "{e}");
        assert!(non_negative("x", 0.0).is_ok());
        assert!(non_negative("x", -1e-9).is_err());
        assert!(finite("x", f64::NAN).is_err());
        assert!(positive("x", f64::INFINITY).is_err());
        assert_eq!(or_zero(f64::NEG_INFINITY), 0.0);
        assert_eq!(or_zero(-2.5), -2.5);
    }
}
