//! Energy bookkeeping of one channel port (classic TDPA, Ryu/Artigas style).

use crate::num;

/// Cumulative energies at one port of the delayed two-port, all ≥ 0 (J in the
/// caller's units).
///
/// Power is counted on the channel side of the controller, positive when it
/// flows *into* the channel from the local device. Positive parts integrate
/// into [`in_j`](Self::in_j) (sent to the other side with the samples),
/// negative parts into [`out_j`](Self::out_j). The controller between channel
/// and device absorbs [`dissipated_j`](Self::dissipated_j), so the energy the
/// channel actually delivered to the device is `out_j − dissipated_j`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EnergyLedger {
    /// ∫ max(P, 0) dt: energy the local device put into the channel.
    pub in_j: f64,
    /// ∫ max(−P, 0) dt: energy the channel released towards the local device.
    pub out_j: f64,
    /// ∫ controller power dt: energy the local controller absorbed (≥ 0).
    pub dissipated_j: f64,
}

impl EnergyLedger {
    /// Integrate one step of channel-side power `p_into_channel_w` over `dt_s`.
    /// Inputs are already bounded by the caller, so the products are finite.
    pub(crate) fn integrate(&mut self, p_into_channel_w: f64, dt_s: f64) {
        if p_into_channel_w > 0.0 {
            self.in_j = num::add_j(self.in_j, p_into_channel_w * dt_s);
        } else {
            self.out_j = num::add_j(self.out_j, -p_into_channel_w * dt_s);
        }
    }

    /// Add controller dissipation; negative amounts are ignored so the total
    /// never decreases.
    pub(crate) fn dissipate(&mut self, e_j: f64) {
        self.dissipated_j = num::add_j(self.dissipated_j, e_j.max(0.0));
    }

    /// TDPA observer (J): energy the other side has put in, as far as we have
    /// heard, minus the net energy this port has released.
    ///
    /// `remote_in_j − (out_j − dissipated_j)`. It is negative when this port has
    /// released more than ever entered the channel, i.e. the channel is active.
    pub fn observer_j(&self, remote_in_j: f64) -> f64 {
        remote_in_j - self.out_j + self.dissipated_j
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn splits_power_into_in_and_out() {
        let mut l = EnergyLedger::default();
        l.integrate(2.0, 0.5); // 1 J in
        l.integrate(-4.0, 0.25); // 1 J out
        l.integrate(-2.0, 1.0); // 2 J out
        assert_eq!(l.in_j, 1.0);
        assert_eq!(l.out_j, 3.0);
        // heard 2.5 J from the other side, released 3 J: deficit 0.5 J
        assert_eq!(l.observer_j(2.5), -0.5);
        l.dissipate(0.5);
        assert_eq!(l.observer_j(2.5), 0.0);
        l.dissipate(-7.0);
        assert_eq!(l.dissipated_j, 0.5);
    }
}
