//! Pure models of everything around the channel: the human operator, the
//! haptic steering wheel (master), the vehicle steering servo and the road
//! force at the tie rod as the load cell reads it (slave).
//!
//! Each model is a plain struct with a `step`/`advance` method that takes time
//! as an argument: no clock reads, no IO, no allocation after construction.
//! Parameter defaults are the paper's values wherever the paper gives one;
//! where it does not, the default is stated and justified beside the field.

mod error;
pub mod operator;
pub mod reference;
pub mod road;
pub mod steering;
pub mod wheel;

pub use error::{PlantError, limited};
pub use operator::{Operator, OperatorParams};
pub use reference::{Reference, ReferenceParams, Waveform};
pub use road::{LoadCell, RoadParams};
pub use steering::{Steering, SteeringParams, SteeringState};
pub use wheel::{Wheel, WheelParams, WheelState};

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap (workspace rule)
mod tests {
    use super::*;

    /// Open loop (no feedback): the default operator on the default wheel
    /// follows the paper's swerve closely, as in the paper's Fig. 4.
    #[test]
    fn default_operator_tracks_default_reference_on_free_wheel() {
        let reference = Reference::new(ReferenceParams::default()).unwrap();
        let mut operator = Operator::new(OperatorParams::default()).unwrap();
        let mut wheel = Wheel::new(WheelParams::default()).unwrap();
        let dt = 1e-3;
        let mut worst_rad: f64 = 0.0;
        for i in 0..20_000 {
            let t = i as f64 * dt;
            let s = wheel.state();
            let f_h = operator.step(reference.at(t), reference.rate(t), s.x_rad, s.v_rad_s, dt);
            wheel.step(f_h, 0.0, dt);
            if t > 1.0 {
                worst_rad = worst_rad.max((reference.at(t + dt) - wheel.state().x_rad).abs());
            }
        }
        assert!(worst_rad < 0.01, "worst tracking error {worst_rad} rad");
    }
}
