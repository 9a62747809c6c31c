//! Safe-state stretches, read from the sides' telemetry: the master's
//! feedback watchdog (feedback ramped to zero) and the slave's command
//! watchdog (steering held, vehicle stopped), per side and per fault.

use protocol::Role;
use serde::Serialize;

/// One stretch of a side's safe state, from its telemetry's `watchdog`
/// column: the master's feedback watchdog (feedback ramped to zero) or the
/// slave's command watchdog (steering held, vehicle stopped).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SafeState {
    /// The master or the slave.
    pub side: Role,
    /// Run time of the first row with the watchdog set, s.
    pub from_s: f64,
    /// Run time of the first row after it with the watchdog clear; `None`:
    /// still set on the side's last row.
    pub to_s: Option<f64>,
    /// `to_s − from_s`, or up to the end of the last row when it never cleared.
    pub duration_s: f64,
    /// In a fault entry: `from_s` − the fault's `at_s` (how long the
    /// survivor took to enter its safe state after the supervisor saw the
    /// death; the watchdog bound limits it).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub after_fault_s: Option<f64>,
}

/// Every safe-state stretch in `rows` (`(t_s, watchdog)` in time order, one
/// row per `dt_s`).
pub fn safe_state_spans(
    side: Role,
    rows: impl Iterator<Item = (f64, u8)>,
    dt_s: f64,
) -> Vec<SafeState> {
    let mut out = Vec::new();
    let mut open: Option<f64> = None;
    let mut last_t = None;
    for (t, wd) in rows {
        last_t = Some(t);
        match (open, wd != 0) {
            (None, true) => open = Some(t),
            (Some(from_s), false) => {
                out.push(SafeState {
                    side,
                    from_s,
                    to_s: Some(t),
                    duration_s: t - from_s,
                    after_fault_s: None,
                });
                open = None;
            }
            _ => {}
        }
    }
    if let (Some(from_s), Some(t1)) = (open, last_t) {
        out.push(SafeState {
            side,
            from_s,
            to_s: None,
            duration_s: t1 + dt_s - from_s,
            after_fault_s: None,
        });
    }
    out
}

/// Seconds the watchdog column stayed at 1 from its first trip at or after
/// `from_s` until it cleared (or the rows ended).
pub fn safe_state_s(rows: impl Iterator<Item = (f64, u8)>, from_s: f64, dt_s: f64) -> f64 {
    let mut tripped_at: Option<f64> = None;
    let mut last_t = None;
    for (t, wd) in rows {
        last_t = Some(t);
        if t + dt_s < from_s {
            continue;
        }
        match (tripped_at, wd != 0) {
            (None, true) => tripped_at = Some(t),
            (Some(t0), false) => return t - t0,
            _ => {}
        }
    }
    match (tripped_at, last_t) {
        (Some(t0), Some(t1)) => t1 + dt_s - t0,
        _ => 0.0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spans_from_the_watchdog_column() {
        let rows = [(0.0, 0), (0.2, 1), (0.4, 1), (0.6, 0), (0.8, 1), (1.0, 1)];
        let s = safe_state_spans(Role::Slave, rows.into_iter(), 0.2);
        assert_eq!(s.len(), 2);
        assert_eq!((s[0].from_s, s[0].to_s), (0.2, Some(0.6)));
        assert!((s[0].duration_s - 0.4).abs() < 1e-12);
        // Still set on the last row: held to the end of that row.
        assert_eq!((s[1].from_s, s[1].to_s), (0.8, None));
        assert!((s[1].duration_s - 0.4).abs() < 1e-12);
        assert!(safe_state_spans(Role::Master, [(0.0, 0)].into_iter(), 1e-3).is_empty());
    }

    #[test]
    fn safe_state_from_the_watchdog_column() {
        let rows = |v: &[(f64, u8)]| v.to_vec();
        // Trips at 1.6, clears at 2.4.
        let r = [(1.0, 0), (1.4, 0), (1.6, 1), (2.0, 1), (2.4, 0), (2.6, 1)];
        assert!((safe_state_s(rows(&r).into_iter(), 1.2, 0.2) - 0.8).abs() < 1e-12);
        // Never clears: until the end of the rows.
        let r = [(1.0, 0), (1.2, 1), (1.4, 1)];
        assert!((safe_state_s(rows(&r).into_iter(), 1.0, 0.2) - 0.4).abs() < 1e-12);
        // Never trips.
        assert_eq!(
            safe_state_s(rows(&[(1.0, 0), (2.0, 0)]).into_iter(), 0.5, 0.2),
            0.0
        );
        // A trip well before the fault does not count.
        let r = [(0.2, 1), (0.4, 0), (3.0, 1), (3.2, 0)];
        assert!((safe_state_s(rows(&r).into_iter(), 2.5, 0.2) - 0.2).abs() < 1e-12);
    }
}
