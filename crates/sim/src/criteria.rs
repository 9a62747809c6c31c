//! When a run of a scenario counts as stable. One definition each, used by
//! the sweep, the boundary search and the tests.

use teleop::two_mass::TwoMassMetrics;
use teleop::wall::WallMetrics;

/// The largest contact-force standard deviation a settled contact keeps in
/// the tail of a `wall_contact` run, relative to the force a rigid wall
/// returns to the human's steady push (`WallMetrics::reference_force_n`).
/// A settled contact leaves a few percent at most; chatter and bouncing
/// leave the order of the push itself, or lose contact.
pub const WALL_OSCILLATION_LIMIT: f64 = 0.10;

/// `two_mass_pd`: the worse of the two modes' envelope growth from the
/// third to the last quarter of the run (mode velocities; > 1 grows).
pub fn two_mass_growth(m: &TwoMassMetrics) -> f64 {
    if m.difference_growth.is_nan() || m.sum_growth.is_nan() {
        f64::NAN
    } else {
        m.difference_growth.max(m.sum_growth)
    }
}

/// `two_mass_pd` is stable when neither mode's oscillation grows from the
/// third to the last quarter of the run (a mode settled to rounding,
/// `teleop::two_mass::SETTLED` of its peak, does not grow) and the coupling
/// force never hit
/// the actuator limit. The limit lies far above any force the excitation
/// produces in a stable run, so reaching it means the loop grew (an
/// unstable linear loop saturates into a limit cycle whose envelope no
/// longer grows, which the growth alone would call stable).
pub fn two_mass_stable(m: &TwoMassMetrics) -> bool {
    two_mass_growth(m) <= 1.0 && m.saturated_steps == 0
}

/// One mode only (the other one may not be excited at all).
pub fn two_mass_mode_stable(growth: f64, m: &TwoMassMetrics) -> bool {
    growth <= 1.0 && m.saturated_steps == 0
}

/// `wall_contact` is stable when the slave reached the wall and stays on
/// it through the settled tail (the last 40 % of the run: no contact lost
/// there) with a contact force steady to [`WALL_OSCILLATION_LIMIT`] of the
/// human's push. How much of the push reaches the human (transparency) is
/// not stability; it is reported beside it (`contact_force_fidelity`).
pub fn wall_stable(m: &WallMetrics) -> bool {
    m.first_contact_s.is_finite()
        && m.contact_losses_tail == 0
        && m.contact_fraction_tail == 1.0
        && m.contact_force_oscillation <= WALL_OSCILLATION_LIMIT
}
