//! Which experiment runs (`[scenario] kind`) and the parameters of the
//! scenarios other than the paper's vehicle.
//!
//! The two classic delayed-teleoperation benchmarks are translational and
//! SI throughout: positions in metres, velocities in m/s, forces in N. On
//! the wire they travel in the fields named after the vehicle's units
//! (`x_m_rad`, `v_m_rad_s`, `x_a_rad`, `v_a_rad_s`: metres and m/s carried
//! as they are), while a force crossing the wire in `f_s_lbf` is converted
//! to lbf and back, so that field keeps meaning lbf.

/// `[scenario] kind`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum ScenarioKind {
    /// The paper's haptic wheel and remote vehicle steering (the default).
    #[default]
    Vehicle,
    /// Two masses coupled by PD on the delayed difference; known critical delay.
    TwoMassPd,
    /// A human model pushes the master; the slave meets a stiff wall.
    WallContact,
}

// The names as written in the config.
names::names!(ScenarioKind {
    Vehicle => "vehicle",
    TwoMassPd => "two_mass_pd",
    WallContact => "wall_contact",
}, serde);

/// `[two_mass_pd]`: master and slave, each `m x'' + b x' = F`, with
/// `F = Kp (x_remote(t-T) - x) + Kd (v_remote(t-T) - v)` (saturated at the
/// force limit), excited by initial positions and velocities.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TwoMassPdParams {
    pub mass_kg: f64,
    pub damping_n_s_m: f64,
    pub kp_n_m: f64,
    pub kd_n_s_m: f64,
    pub x0_master_m: f64,
    pub x0_slave_m: f64,
    pub v0_master_m_s: f64,
    pub v0_slave_m_s: f64,
    /// Actuator saturation of the coupling force, each side (N).
    pub force_limit_n: f64,
}

/// `[wall_contact]`: position-force teleoperation against a stiff wall.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WallContactParams {
    /// The human: `F_h = k_h (x_ref(t) - x_m) - b_h v_m`, the reference
    /// moving from 0 at `approach_speed_m_s` until it reaches `target_m`.
    pub human_stiffness_n_m: f64,
    pub human_damping_n_s_m: f64,
    pub human_target_m: f64,
    pub human_approach_speed_m_s: f64,
    pub master_mass_kg: f64,
    pub master_damping_n_s_m: f64,
    pub slave_mass_kg: f64,
    pub slave_damping_n_s_m: f64,
    /// The slave's PD position controller on the (delayed) master position.
    pub slave_kp_n_m: f64,
    pub slave_kd_n_s_m: f64,
    /// The wall: a unilateral spring-damper beyond `wall_position_m`.
    pub wall_position_m: f64,
    pub wall_stiffness_n_m: f64,
    pub wall_damping_n_s_m: f64,
    /// Each side's actuator force limit (N).
    pub force_limit_n: f64,
}
