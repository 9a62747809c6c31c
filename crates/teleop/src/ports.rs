//! What crosses the link, as each side's step sees it: the newest sample a
//! side received and what it publishes after a step. Every scenario's sides
//! speak these (the wire samples carry them), so they belong to no one
//! scenario.

/// The newest feedback sample as the master received it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FeedbackIn {
    /// Load-cell reading at the slave (lbf, positive resists positive steering).
    pub f_s_lbf: f64,
    /// The slave's actual position and velocity (vehicle: steering angle
    /// and rate), for devices that couple on them.
    pub x_a_rad: f64,
    pub v_a_rad_s: f64,
    /// TDPA: the slave's cumulative input energy, master-side joules.
    pub energy_in_j: f64,
}

/// What the master publishes after a step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CommandOut {
    pub x_m_rad: f64,
    pub v_m_rad_s: f64,
    /// TDPA: the master's cumulative input energy, master-side joules.
    pub energy_in_j: f64,
    /// The feedback watchdog is holding the feedback at (or ramping to) zero.
    pub watchdog: bool,
    /// The master passivity controller acted on this step.
    pub pc_active: bool,
}

/// The newest command sample as the slave received it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CommandIn {
    pub x_m_rad: f64,
    pub v_m_rad_s: f64,
    /// TDPA: the master's cumulative input energy, master-side joules.
    pub energy_in_j: f64,
}

/// What the slave publishes after a step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FeedbackOut {
    pub f_s_lbf: f64,
    pub x_a_rad: f64,
    pub v_a_rad_s: f64,
    pub x_sc_rad: f64,
    /// TDPA: the slave's cumulative input energy, master-side joules.
    pub energy_in_j: f64,
    /// The command watchdog holds the steering and stops the vehicle.
    pub watchdog: bool,
    /// The slave passivity controller acted on this step.
    pub pc_active: bool,
}
