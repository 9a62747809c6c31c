//! `LinkParams::validate`: every value checked once, at load, so the step
//! functions never meet a NaN or an inverted range.

use crate::error::LinkError;
use crate::model::{DelayModel, LinkParams, LossModel};

/// Upper bound on `capacity`, so construction cannot request an absurd
/// allocation (1 kHz for 1000 s of delay still fits).
pub const MAX_CAPACITY: usize = 1 << 20;

fn out_of_range(field: &'static str, value: f64, requirement: &'static str) -> LinkError {
    LinkError::OutOfRange {
        field,
        value,
        requirement,
    }
}

fn delay_s(field: &'static str, value: f64) -> Result<(), LinkError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(out_of_range(field, value, "finite and >= 0"))
    }
}

fn correlation(value: f64) -> Result<(), LinkError> {
    // `contains` is false for NaN, so this also rejects it.
    if (0.0..1.0).contains(&value) {
        Ok(())
    } else {
        Err(out_of_range("delay.correlation", value, "in [0, 1)"))
    }
}

fn probability(field: &'static str, value: f64) -> Result<(), LinkError> {
    if (0.0..=1.0).contains(&value) {
        Ok(())
    } else {
        Err(out_of_range(field, value, "in [0, 1]"))
    }
}

impl LinkParams {
    /// Checks every field; the error names the first offending one.
    pub fn validate(&self) -> Result<(), LinkError> {
        match &self.delay {
            DelayModel::Constant { delay_s: d } => delay_s("delay.delay_s", *d)?,
            DelayModel::Uniform {
                min_s,
                max_s,
                correlation: rho,
            } => {
                delay_s("delay.min_s", *min_s)?;
                delay_s("delay.max_s", *max_s)?;
                if min_s > max_s {
                    return Err(LinkError::MinAboveMax {
                        min_s: *min_s,
                        max_s: *max_s,
                    });
                }
                correlation(*rho)?;
            }
            DelayModel::Normal {
                mean_s,
                std_s,
                min_s,
                correlation: rho,
            } => {
                delay_s("delay.mean_s", *mean_s)?;
                delay_s("delay.std_s", *std_s)?;
                delay_s("delay.min_s", *min_s)?;
                correlation(*rho)?;
            }
            DelayModel::Trace { delays_s, .. } => {
                if delays_s.is_empty() {
                    return Err(LinkError::EmptyTrace);
                }
                if let Some((index, &value)) = delays_s
                    .iter()
                    .enumerate()
                    .find(|(_, d)| !(d.is_finite() && **d >= 0.0))
                {
                    return Err(LinkError::BadTraceValue { index, value });
                }
            }
        }
        match self.loss {
            LossModel::None => {}
            LossModel::Bernoulli { p } => probability("loss.p", p)?,
            LossModel::GilbertElliott {
                p_good_to_bad,
                p_bad_to_good,
                loss_good,
                loss_bad,
            } => {
                probability("loss.p_good_to_bad", p_good_to_bad)?;
                probability("loss.p_bad_to_good", p_bad_to_good)?;
                probability("loss.loss_good", loss_good)?;
                probability("loss.loss_bad", loss_bad)?;
            }
        }
        if let Some(p_s) = self.relay_period_s {
            // The delay line works in whole ns; a period that rounds to 0 ns
            // would make every instant a tick.
            if !(p_s.is_finite() && crate::secs_to_ns(p_s) >= 1) {
                return Err(out_of_range(
                    "relay_period_s",
                    p_s,
                    "finite and > 0 (at least 1 ns)",
                ));
            }
        }
        if !(1..=MAX_CAPACITY).contains(&self.capacity) {
            return Err(LinkError::Capacity {
                value: self.capacity,
                max: MAX_CAPACITY,
            });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::ReorderPolicy;

    fn base() -> LinkParams {
        LinkParams {
            delay: DelayModel::Uniform {
                min_s: 0.1,
                max_s: 0.2,
                correlation: 0.5,
            },
            loss: LossModel::Bernoulli { p: 0.01 },
            relay_period_s: Some(0.1),
            reorder: ReorderPolicy::DeliverAll,
            capacity: 512,
        }
    }

    fn field_of(p: &LinkParams) -> &'static str {
        match p.validate() {
            Err(e) => e.field(),
            Ok(()) => "<ok>",
        }
    }

    #[test]
    fn valid_params_pass() {
        assert_eq!(base().validate(), Ok(()));
        let mut p = base();
        p.delay = DelayModel::Trace {
            delays_s: vec![0.0, 0.5],
            repeat: false,
        };
        p.loss = LossModel::GilbertElliott {
            p_good_to_bad: 0.0,
            p_bad_to_good: 1.0,
            loss_good: 0.0,
            loss_bad: 1.0,
        };
        p.relay_period_s = None;
        assert_eq!(p.validate(), Ok(()));
    }

    #[test]
    fn delay_errors_name_the_field() {
        let mut p = base();
        p.delay = DelayModel::Uniform {
            min_s: 0.3,
            max_s: 0.2,
            correlation: 0.0,
        };
        assert_eq!(field_of(&p), "delay.max_s");
        p.delay = DelayModel::Uniform {
            min_s: -0.1,
            max_s: 0.2,
            correlation: 0.0,
        };
        assert_eq!(field_of(&p), "delay.min_s");
        p.delay = DelayModel::Uniform {
            min_s: 0.0,
            max_s: f64::INFINITY,
            correlation: 0.0,
        };
        assert_eq!(field_of(&p), "delay.max_s");
        p.delay = DelayModel::Uniform {
            min_s: 0.0,
            max_s: 0.1,
            correlation: 1.0,
        };
        assert_eq!(field_of(&p), "delay.correlation");
        p.delay = DelayModel::Normal {
            mean_s: 0.1,
            std_s: f64::NAN,
            min_s: 0.0,
            correlation: 0.0,
        };
        assert_eq!(field_of(&p), "delay.std_s");
        p.delay = DelayModel::Normal {
            mean_s: 0.1,
            std_s: 0.01,
            min_s: 0.0,
            correlation: -0.1,
        };
        assert_eq!(field_of(&p), "delay.correlation");
        p.delay = DelayModel::Constant { delay_s: f64::NAN };
        assert_eq!(field_of(&p), "delay.delay_s");
        p.delay = DelayModel::Trace {
            delays_s: vec![],
            repeat: true,
        };
        assert_eq!(p.validate(), Err(LinkError::EmptyTrace));
        p.delay = DelayModel::Trace {
            delays_s: vec![0.1, -1.0],
            repeat: true,
        };
        assert_eq!(
            p.validate(),
            Err(LinkError::BadTraceValue {
                index: 1,
                value: -1.0
            })
        );
    }

    #[test]
    fn loss_relay_capacity_errors_name_the_field() {
        let mut p = base();
        p.loss = LossModel::Bernoulli { p: 1.5 };
        assert_eq!(field_of(&p), "loss.p");
        p.loss = LossModel::GilbertElliott {
            p_good_to_bad: 0.1,
            p_bad_to_good: 0.1,
            loss_good: 0.0,
            loss_bad: f64::NAN,
        };
        assert_eq!(field_of(&p), "loss.loss_bad");
        p.loss = LossModel::None;
        p.relay_period_s = Some(0.0);
        assert_eq!(field_of(&p), "relay_period_s");
        p.relay_period_s = Some(1e-12);
        assert_eq!(field_of(&p), "relay_period_s");
        p.relay_period_s = None;
        p.capacity = 0;
        assert_eq!(field_of(&p), "capacity");
        p.capacity = MAX_CAPACITY + 1;
        assert_eq!(field_of(&p), "capacity");
        let msg = LinkError::MinAboveMax {
            min_s: 0.3,
            max_s: 0.2,
        }
        .to_string();
        assert!(msg.contains("delay.max_s"), "{msg}");
    }
}
