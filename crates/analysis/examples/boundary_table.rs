//! Prints the continuous and sampled critical delays for the test parameter
//! sets: `cargo run -p analysis --example boundary_table --release`.

use analysis::{
    AnalysisError, Mode, PdParams, critical_delay, discrete_critical_delay,
    discrete_crossing_prediction, discretisation_bound_s, discretisation_coefficient,
};

fn main() -> Result<(), AnalysisError> {
    let sets = [
        (1.0, 0.5, 20.0, 2.0),
        (0.5, 1.0, 50.0, 1.0),
        (2.0, 0.1, 10.0, 5.0),
        (1.0, 2.0, 100.0, 0.0),
        (1.0, 10.0, 20.0, 2.0),
    ];
    for (m, b, kp, kd) in sets {
        let p = PdParams {
            mass_kg: m,
            damping_n_s_m: b,
            kp_n_m: kp,
            kd_n_s_m: kd,
        };
        for mode in Mode::ALL {
            let head = format!("m={m} b={b} Kp={kp} Kd={kd} {mode:<10}");
            let Some(c) = critical_delay(&p, mode)? else {
                let d = discrete_critical_delay(&p, mode, 1e-3)?;
                println!("{head}: delay-independent (sampled, h = 1 ms: {d:?})");
                continue;
            };
            let coef = discretisation_coefficient(&p, mode)?.unwrap_or(f64::NAN);
            println!(
                "{head}: T* = {:.6} s  w* = {:.5} rad/s  c = {coef:.4}",
                c.critical_delay_s, c.crossing_rad_s
            );
            for h in [5e-3, 2e-3, 1e-3] {
                let d = discrete_critical_delay(&p, mode, h)?;
                let pred = discrete_crossing_prediction(&p, mode, h)?;
                let bound = discretisation_bound_s(&p, mode, h)?;
                let nu = pred.map_or(f64::NAN, |x| x.steps_real);
                if let Some(d) = d {
                    println!(
                        "    h = {:.0} ms: N_crit = {:4}  T*_h = {:.3} s  T*_h - T* = {:+.6} s  bound = {:.6} s  nu_0 = {nu:.3}  rho(N_crit) = {:.8}",
                        h * 1e3,
                        d.steps,
                        d.critical_delay_s,
                        d.critical_delay_s - c.critical_delay_s,
                        bound,
                        d.spectral_radius
                    );
                }
            }
        }
    }
    Ok(())
}
