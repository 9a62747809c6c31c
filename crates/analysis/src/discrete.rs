//! Sampled-loop counterpart: semi-implicit Euler per side, zero-order-held PD
//! force, `N` whole steps of delay each way. See the crate docs for the
//! recurrence, the characteristic polynomial and the discretisation error.

use std::f64::consts::TAU;

use crate::complex::Complex;
use crate::continuous::{Mode, PdParams, critical_delay};
use crate::error::AnalysisError;
use crate::poly::{Poly, is_schur};

/// A sampled mode counts as unstable when its spectral radius (rigid-body
/// root `z = 1` removed) exceeds `1 + SPECTRAL_TOLERANCE`. Far below the
/// smallest excess a genuine crossing produces at these step sizes (`~h^2
/// dRe(s)/dT`, i.e. 1e-7..1e-5 for h = 1 ms) and far above the root
/// finder's accuracy near `|z| = 1` (~1e-13).
pub const SPECTRAL_TOLERANCE: f64 = 1e-10;

/// First sampled instability: the smallest whole-step delay `N` whose
/// spectral radius exceeds `1 + SPECTRAL_TOLERANCE`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DiscreteCrossing {
    /// `N_crit`, steps of one-way delay.
    pub steps: usize,
    /// `N_crit h`, s.
    pub critical_delay_s: f64,
    /// Spectral radius at `N_crit`.
    pub spectral_radius: f64,
}

/// Semi-analytic crossing of the sampled mode when the delay `nu` (in steps)
/// is let vary continuously in `z^nu A(z) + eps B(z)`: where a root pair
/// reaches the unit circle at `z = e^{+-j theta}`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DiscretePrediction {
    /// `theta`, rad per step.
    pub theta_rad: f64,
    /// `theta / h`, rad/s.
    pub rad_s: f64,
    /// `nu_0`, the (real) delay in steps at the crossing.
    pub steps_real: f64,
    /// `nu_0 h`, s.
    pub delay_s: f64,
    /// Whether the roots move outward there (`d|z|/d nu > 0`).
    pub outward: bool,
}

fn validate_step(h: f64) -> Result<(), AnalysisError> {
    if !h.is_finite() {
        return Err(AnalysisError::InvalidParameter {
            name: "step_s",
            value: h,
            reason: "must be finite",
        });
    }
    if h <= 0.0 {
        return Err(AnalysisError::InvalidParameter {
            name: "step_s",
            value: h,
            reason: "must be > 0",
        });
    }
    Ok(())
}

/// `A(z) = m (z-1)^2 + h (b+Kd)(z-1) + h^2 Kp z` (local loop) and
/// `B(z) = h Kd (z-1) + h^2 Kp z` (remote term), ascending coefficients.
fn local_remote(p: &PdParams, h: f64) -> ([f64; 3], [f64; 2]) {
    let (m, b, kp, kd) = (p.mass_kg, p.damping_n_s_m, p.kp_n_m, p.kd_n_s_m);
    let a = [m - h * (b + kd), -2.0 * m + h * (b + kd) + h * h * kp, m];
    let bb = [-h * kd, h * kd + h * h * kp];
    (a, bb)
}

/// `A`, `A'`, `B`, `B'` at `z = e^{j theta}`, evaluated in powers of
/// `z - 1 = -2 sin^2(theta/2) + j sin(theta)` so that the `O(h^2)` values near
/// `z = 1` keep full relative precision.
fn local_remote_on_circle(
    p: &PdParams,
    h: f64,
    theta: f64,
) -> (Complex, Complex, Complex, Complex) {
    let (m, b, kp, kd) = (p.mass_kg, p.damping_n_s_m, p.kp_n_m, p.kd_n_s_m);
    let half = (0.5 * theta).sin();
    let w = Complex::new(-2.0 * half * half, theta.sin());
    let z = Complex::from_polar(1.0, theta);
    let a = w * w.scale(m) + w.scale(h * (b + kd)) + z.scale(h * h * kp);
    let da = w.scale(2.0 * m) + Complex::real(h * (b + kd) + h * h * kp);
    let bb = w.scale(h * kd) + z.scale(h * h * kp);
    let dbb = Complex::real(h * kd + h * h * kp);
    (a, da, bb, dbb)
}

/// Whether the mode has the root `z = 1` for every `N` (sum mode, or `Kp =
/// 0`), the sampled image of the continuous rigid-body root `s = 0`.
fn has_rigid_root(p: &PdParams, mode: Mode) -> bool {
    mode == Mode::Sum || p.kp_n_m == 0.0
}

/// The full characteristic polynomial of the sampled mode with `N = steps`,
/// `chi_N(z) = z^N A(z) + eps B(z)` (degree `N + 2`).
///
/// # Errors
/// [`AnalysisError::InvalidParameter`].
pub fn characteristic_polynomial(
    p: &PdParams,
    mode: Mode,
    h: f64,
    steps: usize,
) -> Result<Poly, AnalysisError> {
    p.validate()?;
    validate_step(h)?;
    let (a, bb) = local_remote(p, h);
    let e = mode.sign();
    let mut c = vec![0.0; steps + 3];
    for (i, &v) in a.iter().enumerate() {
        c[steps + i] += v;
    }
    for (i, &v) in bb.iter().enumerate() {
        c[i] += e * v;
    }
    Ok(Poly::new(c))
}

/// The characteristic polynomial with the rigid-body root `z = 1` divided
/// out exactly where the mode has it (otherwise the full one). Using
/// `A - B = (z-1)(m(z-1) + h b)`:
/// - sum: `chi_N / (z-1) = z^N (m(z-1) + h b) + (1 + z + ... + z^{N-1}) B(z)`;
/// - difference with `Kp = 0`: `z^N (m(z-1) + h b) + (z^N + 1) h Kd`.
///
/// # Errors
/// [`AnalysisError::InvalidParameter`]; [`AnalysisError::Degenerate`] when
/// `z = 1` is a double root for this `N >= 1` (free undamped mass).
pub fn reduced_characteristic_polynomial(
    p: &PdParams,
    mode: Mode,
    h: f64,
    steps: usize,
) -> Result<Poly, AnalysisError> {
    if !has_rigid_root(p, mode) {
        return characteristic_polynomial(p, mode, h, steps);
    }
    p.validate()?;
    validate_step(h)?;
    let (m, b, kp, kd) = (p.mass_kg, p.damping_n_s_m, p.kp_n_m, p.kd_n_s_m);
    let n = steps;
    let mut c = vec![0.0; n + 2];
    c[n] += h * b - m;
    c[n + 1] += m;
    match mode {
        Mode::Sum => {
            // (sum_{i<N} z^i)(beta1 z + beta0)
            let (beta0, beta1) = (-h * kd, h * kd + h * h * kp);
            for i in 0..n {
                c[i] += beta0;
                c[i + 1] += beta1;
            }
        }
        Mode::Difference => {
            c[0] += h * kd;
            c[n] += h * kd;
        }
    }
    // Value at z = 1, analytically: h b + N h^2 Kp (sum), h b + 2 h Kd
    // (difference, Kp = 0).
    let at_one = match mode {
        Mode::Sum => b == 0.0 && kp == 0.0,
        Mode::Difference => b == 0.0 && kd == 0.0,
    };
    let poly = Poly::new(c);
    if n >= 1 && at_one {
        return Err(AnalysisError::Degenerate(
            "z = 1 is a double root of the sampled mode (free undamped mass)",
        ));
    }
    Ok(poly)
}

fn radius_of(poly: &Poly) -> Result<f64, AnalysisError> {
    Ok(poly.roots()?.iter().map(|z| z.norm()).fold(0.0, f64::max))
}

/// Spectral radius of the sampled mode with `N = steps` (the largest root
/// modulus of [`reduced_characteristic_polynomial`], from Aberth–Ehrlich).
/// The recurrence's state has `2N + 2` components; the other `N` eigenvalues
/// are at `z = 0` (the velocity history is a function of the position
/// history), so this is the spectral radius of the full state map.
///
/// # Errors
/// As [`reduced_characteristic_polynomial`]; [`AnalysisError::RootFinding`].
pub fn spectral_radius(
    p: &PdParams,
    mode: Mode,
    h: f64,
    steps: usize,
) -> Result<f64, AnalysisError> {
    radius_of(&reduced_characteristic_polynomial(p, mode, h, steps)?)
}

/// Whether the sampled mode is stable (modulo the rigid-body root):
/// spectral radius `<= 1 + SPECTRAL_TOLERANCE`.
///
/// # Errors
/// As [`spectral_radius`].
pub fn is_discrete_stable(
    p: &PdParams,
    mode: Mode,
    h: f64,
    steps: usize,
) -> Result<bool, AnalysisError> {
    Ok(spectral_radius(p, mode, h, steps)? <= 1.0 + SPECTRAL_TOLERANCE)
}

/// Schur–Cohn on `chi(rho z)`, `rho = 1 + SPECTRAL_TOLERANCE`: true iff all
/// roots lie in `|z| < rho`, the same predicate as [`is_discrete_stable`]
/// without root finding.
fn screen_stable(poly: &Poly) -> bool {
    is_schur(&poly.scale_argument(1.0 + SPECTRAL_TOLERANCE))
}

/// Whether the local loop `A(z)` (no remote term) is Schur-stable (Jury's
/// conditions for a quadratic).
fn local_loop_stable(p: &PdParams, h: f64) -> bool {
    let (a, _) = local_remote(p, h);
    let (a0, a1, a2) = (a[0], a[1], a[2]);
    a0.abs() < a2 && a2 + a1 + a0 > 0.0 && a2 - a1 + a0 > 0.0
}

/// The unit-circle crossing of the sampled mode with a continuously varying
/// delay `nu`: on `z = e^{j theta}`, `|A|^2 - |B|^2 = 2 y E(y)` with
/// `y = 1 - cos theta` and
/// `E(y) = 2 m (m - h(b+Kd)) y + h^2 (b^2 + 2 b Kd - 2 m Kp) + h^3 b Kp`,
/// so `theta_c = acos(1 - y*)`, `y* = -E(0)/E'`, and
/// `nu_0 = arg(-eps B/A)/theta_c` with the angle in `[0, 2 pi)`. `None` when
/// `E` has no root in `(0, 2]` (then `|B| < |A|` on the circle but at `z = 1`).
///
/// # Errors
/// [`AnalysisError::InvalidParameter`].
pub fn discrete_crossing_prediction(
    p: &PdParams,
    mode: Mode,
    h: f64,
) -> Result<Option<DiscretePrediction>, AnalysisError> {
    p.validate()?;
    validate_step(h)?;
    let (m, b, kp, kd) = (p.mass_kg, p.damping_n_s_m, p.kp_n_m, p.kd_n_s_m);
    let slope = 2.0 * m * (m - h * (b + kd));
    let e0 = h * h * (b * b + 2.0 * b * kd - 2.0 * m * kp) + h * h * h * b * kp;
    if slope == 0.0 {
        return Ok(None);
    }
    let y = -e0 / slope;
    if !(y > 0.0 && y <= 2.0) {
        return Ok(None);
    }
    // 1 - cos theta = 2 sin^2(theta/2): no cancellation for small steps.
    let theta = 2.0 * (0.5 * y).sqrt().asin();
    let (av, dav, bv, dbv) = local_remote_on_circle(p, h, theta);
    let z = Complex::from_polar(1.0, theta);
    let eps = mode.sign();
    let w = -(bv.scale(eps) / av); // z^nu at the crossing
    let mut phi = w.arg().rem_euclid(TAU);
    if phi <= 0.0 {
        phi = TAU;
    }
    let nu = phi / theta;
    // d z / d nu = -(z^nu ln z A) / (nu z^{nu-1} A + z^nu A' + eps B').
    let num = w * Complex::new(0.0, theta) * av;
    let den = w * av * z.recip().scale(nu) + w * dav + dbv.scale(eps);
    let dz = -(num / den);
    Ok(Some(DiscretePrediction {
        theta_rad: theta,
        rad_s: theta / h,
        steps_real: nu,
        delay_s: nu * h,
        outward: (z.conj() * dz).re > 0.0,
    }))
}

/// `Kp = 0`: `A` and `B` share the factor `z - 1` and both modes reduce to
/// `z^N A~ + eps B~`, `A~ = m (z-1) + h (b+Kd)`, `B~ = h Kd`. On the unit
/// circle `|A~|^2 = 2 m (1 - cos theta)(m - h(b+Kd)) + h^2 (b+Kd)^2`, whose
/// minimum exceeds `(h Kd)^2` when `2 m > h (b + 2 Kd)` and `b > 0` (with
/// equality only at `z = 1` for `b = 0`, where the difference mode's
/// `A~ + B~ = 2 h Kd != 0`); Rouché then gives stability for every `N`.
/// Returns whether that applies (after the degenerate cases have raised
/// their errors and `N = 0` has been confirmed stable by its roots).
fn no_position_coupling_is_stable(p: &PdParams, mode: Mode, h: f64) -> Result<bool, AnalysisError> {
    let (m, b, kd) = (p.mass_kg, p.damping_n_s_m, p.kd_n_s_m);
    reduced_characteristic_polynomial(p, mode, h, 1)?;
    let applies =
        2.0 * m > h * (b + 2.0 * kd) && (b > 0.0 || (mode == Mode::Difference && kd > 0.0));
    Ok(applies && is_discrete_stable(p, mode, h, 0)?)
}

/// Upper limit of the brute-force scan used when the crossing theory does
/// not apply (local loop `A` not Schur-stable).
const SCAN_CAP: usize = 512;

/// The smallest whole-step delay `N` at which the sampled mode's spectral
/// radius exceeds `1 + SPECTRAL_TOLERANCE`; `None` if it never does.
///
/// Found from the unit-circle crossing theory and confirmed by root finding:
/// with the local loop `A` Schur-stable, the number of roots outside the unit
/// circle of `z^N A + eps B` is, by the argument principle applied to
/// `1 + eps B / (z^N A)`, constant for integer `N` between consecutive
/// crossing values `nu_k = nu_0 + 2 pi k / theta_c` of
/// [`discrete_crossing_prediction`] (the winding can change only where the
/// Nyquist curve passes through the origin, and `|B/A| < 1` near `z = -1`
/// keeps the curve's ends in the right half-plane). So, if `N = 0` is stable
/// and the crossing is outward, `N_crit = floor(nu_0) + 1`; this is then
/// checked by the spectral radius (roots, Aberth–Ehrlich) at `N_crit` and
/// `N_crit - 1` (stepping on by up to three steps if `nu_0` lies within the
/// tolerance of an integer). Without a crossing, `|eps B| < |A|` on the circle
/// but at `z = 1`, and by Rouché's theorem (homotopy `z^N A + lambda eps B`,
/// `lambda` in `[0, 1]`) no `N` is unstable: `None`. In the sum mode the root
/// `z = 1` is the rigid-body root and is divided out before any radius is
/// taken. When `A` is not Schur-stable (step far too large) the theory does
/// not apply and [`discrete_critical_delay_scan`] is used up to 512 steps.
///
/// # Errors
/// [`AnalysisError::InvalidParameter`], [`AnalysisError::Degenerate`],
/// [`AnalysisError::RootFinding`]; [`AnalysisError::Inconsistent`] if the
/// roots contradict the crossing theory; [`AnalysisError::ScanLimit`] from
/// the fallback scan.
pub fn discrete_critical_delay(
    p: &PdParams,
    mode: Mode,
    h: f64,
) -> Result<Option<DiscreteCrossing>, AnalysisError> {
    let prediction = discrete_crossing_prediction(p, mode, h)?;
    if p.kp_n_m == 0.0 && no_position_coupling_is_stable(p, mode, h)? {
        return Ok(None);
    }
    if !local_loop_stable(p, h) {
        return discrete_critical_delay_scan(p, mode, h, SCAN_CAP)?
            .map(Some)
            .ok_or(AnalysisError::ScanLimit {
                max_steps: SCAN_CAP,
            });
    }
    let rho0 = spectral_radius(p, mode, h, 0)?;
    if rho0 > 1.0 + SPECTRAL_TOLERANCE {
        return Ok(Some(DiscreteCrossing {
            steps: 0,
            critical_delay_s: 0.0,
            spectral_radius: rho0,
        }));
    }
    let Some(pr) = prediction else {
        return Ok(None);
    };
    if !pr.outward {
        return Err(AnalysisError::Inconsistent(
            "first unit-circle crossing of a stable sampled mode is inward",
        ));
    }
    let first = pr.steps_real.floor() as usize + 1;
    if !is_discrete_stable(p, mode, h, first - 1)? {
        return Err(AnalysisError::Inconsistent(
            "sampled mode unstable below the predicted critical step delay",
        ));
    }
    for n in first..first + 4 {
        let rho = spectral_radius(p, mode, h, n)?;
        if rho > 1.0 + SPECTRAL_TOLERANCE {
            return Ok(Some(DiscreteCrossing {
                steps: n,
                critical_delay_s: n as f64 * h,
                spectral_radius: rho,
            }));
        }
    }
    Err(AnalysisError::Inconsistent(
        "sampled mode still stable past the predicted critical step delay",
    ))
}

/// Brute force: scans `N = 0, 1, ..., max_steps` and returns the first `N`
/// whose spectral radius exceeds `1 + SPECTRAL_TOLERANCE`, `Ok(None)` if none
/// does. Each `N` is screened with the `O(N^2)` Schur–Cohn test of the same
/// predicate (all roots in `|z| < 1 + SPECTRAL_TOLERANCE`); where the screen
/// reports an instability the spectral radius from the roots decides, and
/// `N - 1` is re-checked by its roots. `O(max_steps^3)`: meant for
/// cross-checking [`discrete_critical_delay`] and for the fallback.
///
/// # Errors
/// [`AnalysisError::InvalidParameter`], [`AnalysisError::Degenerate`],
/// [`AnalysisError::RootFinding`]; [`AnalysisError::Inconsistent`] if the
/// screen passed an `N - 1` that its roots call unstable.
pub fn discrete_critical_delay_scan(
    p: &PdParams,
    mode: Mode,
    h: f64,
    max_steps: usize,
) -> Result<Option<DiscreteCrossing>, AnalysisError> {
    for n in 0..=max_steps {
        let poly = reduced_characteristic_polynomial(p, mode, h, n)?;
        if screen_stable(&poly) {
            continue;
        }
        let rho = radius_of(&poly)?;
        if rho <= 1.0 + SPECTRAL_TOLERANCE {
            continue; // screen false alarm; the roots decide
        }
        if n > 0 && !is_discrete_stable(p, mode, h, n - 1)? {
            return Err(AnalysisError::Inconsistent(
                "Schur-Cohn screen passed a step delay whose roots are unstable",
            ));
        }
        return Ok(Some(DiscreteCrossing {
            steps: n,
            critical_delay_s: n as f64 * h,
            spectral_radius: rho,
        }));
    }
    Ok(None)
}

/// The first-order discretisation coefficient `c` of `T*_h ≈ T* - c h` (before
/// quantisation to whole steps); `None` for a delay-independent mode. See the
/// crate docs: the sampled loop is, on the unit circle, the continuous mode
/// with every velocity `s` replaced by `s e^{-s h/2} sinc(wh/2)` and `s^2` by
/// `s^2 sinc^2(wh/2)`; to first order only the half-step velocity lag
/// remains, and `c = -(w/2) Re(conj(F_s) V) / Im(conj(F_s) P)` at
/// `s = j w*`, `T = T*`, with `V = (b + Kd) + eps Kd e^{-sT}` and
/// `F_s = P' + (Q' - T Q) e^{-sT}`.
///
/// # Errors
/// As [`critical_delay`]; [`AnalysisError::Inconsistent`] for a crossing at
/// `w = 0`, which this structure never has.
pub fn discretisation_coefficient(p: &PdParams, mode: Mode) -> Result<Option<f64>, AnalysisError> {
    let Some(cr) = critical_delay(p, mode)? else {
        return Ok(None);
    };
    if cr.crossing_rad_s <= 0.0 {
        return Err(AnalysisError::Inconsistent(
            "crossing at w = 0 has no first-order velocity-lag correction",
        ));
    }
    let qp = p.quasi_polynomial(mode)?;
    let (w, t) = (cr.crossing_rad_s, cr.critical_delay_s);
    let s = Complex::new(0.0, w);
    let e = (-s.scale(t)).exp();
    let eps = mode.sign();
    let (b, kd) = (p.damping_n_s_m, p.kd_n_s_m);
    let v = Complex::real(b + kd) + e.scale(eps * kd);
    let pv = qp.p().eval_complex(s);
    let qv = qp.q().eval_complex(s);
    let fs = qp.p().derivative().eval_complex(s)
        + (qp.q().derivative().eval_complex(s) - qv.scale(t)) * e;
    let den = (fs.conj() * pv).im;
    if den == 0.0 {
        return Err(AnalysisError::Inconsistent(
            "crossing delay is not locally a function of the step (degenerate Jacobian)",
        ));
    }
    Ok(Some(-0.5 * w * (fs.conj() * v).re / den))
}

/// Tolerance for comparing a sampled-loop critical delay (step `h`, whole-step
/// delays) with the continuous `T*`:
/// `|T*_h - T*| <= (|c| + 1) h + (w* h)^2 (T* + 1/w*) / 2`, with `c` from
/// [`discretisation_coefficient`] (first-order velocity-lag shift), `h` for
/// the quantisation of the delay to whole steps (`N_crit h - nu_0 h` is in
/// `(0, h]`) and the last term covering the neglected second-order terms (see
/// the crate docs for why and how it was checked).
///
/// # Errors
/// As [`discretisation_coefficient`]; [`AnalysisError::NoCrossing`] for a
/// delay-independent mode; [`AnalysisError::InvalidParameter`] for a bad `h`.
pub fn discretisation_bound_s(p: &PdParams, mode: Mode, h: f64) -> Result<f64, AnalysisError> {
    validate_step(h)?;
    let c = discretisation_coefficient(p, mode)?.ok_or(AnalysisError::NoCrossing)?;
    let cr = critical_delay(p, mode)?.ok_or(AnalysisError::NoCrossing)?;
    let w = cr.crossing_rad_s;
    Ok((c.abs() + 1.0) * h + 0.5 * (w * h).powi(2) * (cr.critical_delay_s + 1.0 / w))
}
