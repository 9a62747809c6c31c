//! Continuous-time analysis: the first stability crossing of a retarded
//! quasi-polynomial `P(s) + Q(s) e^{-sT}`, and its application to the two
//! modes of the PD-coupled teleoperator.

use std::f64::consts::TAU;

use crate::complex::Complex;
use crate::error::AnalysisError;
use crate::poly::{Poly, brent, is_hurwitz};

/// Relative tolerance below which `P(0) + Q(0)` (and similar exact
/// cancellations) count as zero.
const ZERO_REL: f64 = 1e-12;

/// Physical parameters of the symmetric two-mass teleoperator: each side is
/// `m x'' + b x' = F`, coupled by PD on the delayed position/velocity
/// difference.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PdParams {
    /// Mass of each side, kg (> 0).
    pub mass_kg: f64,
    /// Viscous damping of each side to ground, N s/m (>= 0).
    pub damping_n_s_m: f64,
    /// Proportional (spring) coupling gain, N/m (>= 0).
    pub kp_n_m: f64,
    /// Derivative (damper) coupling gain, N s/m (>= 0).
    pub kd_n_s_m: f64,
}

impl PdParams {
    /// Checks every field; the error names the first offending one.
    ///
    /// # Errors
    /// [`AnalysisError::InvalidParameter`].
    pub fn validate(&self) -> Result<(), AnalysisError> {
        let fields = [
            ("mass_kg", self.mass_kg, true),
            ("damping_n_s_m", self.damping_n_s_m, false),
            ("kp_n_m", self.kp_n_m, false),
            ("kd_n_s_m", self.kd_n_s_m, false),
        ];
        for (name, value, strictly_positive) in fields {
            if !value.is_finite() {
                return Err(AnalysisError::InvalidParameter {
                    name,
                    value,
                    reason: "must be finite",
                });
            }
            if strictly_positive && value <= 0.0 {
                return Err(AnalysisError::InvalidParameter {
                    name,
                    value,
                    reason: "must be > 0",
                });
            }
            if value < 0.0 {
                return Err(AnalysisError::InvalidParameter {
                    name,
                    value,
                    reason: "must be >= 0",
                });
            }
        }
        Ok(())
    }

    /// The mode's characteristic quasi-polynomial `P(s) + Q(s) e^{-sT}` with
    /// `P = m s^2 + (b + Kd) s + Kp` and `Q = ±(Kd s + Kp)` (`+` difference,
    /// `-` sum).
    ///
    /// # Errors
    /// [`AnalysisError::InvalidParameter`] from [`PdParams::validate`].
    pub fn quasi_polynomial(&self, mode: Mode) -> Result<QuasiPolynomial, AnalysisError> {
        self.validate()?;
        let (m, b, kp, kd) = (self.mass_kg, self.damping_n_s_m, self.kp_n_m, self.kd_n_s_m);
        let e = mode.sign();
        QuasiPolynomial::new(
            Poly::new(vec![kp, b + kd, m]),
            Poly::new(vec![e * kp, e * kd]),
        )
    }

    /// Closed form of the (only) positive crossing frequency of either mode,
    /// `omega*^2 = (2 m Kp - b^2 - 2 b Kd) / m^2`, or `None` when that is
    /// `<= 0` (delay-independent stability). Used as a cross-check of the
    /// general root-finding path.
    #[must_use]
    pub fn crossing_rad_s_closed_form(&self) -> Option<f64> {
        let (m, b, kp, kd) = (self.mass_kg, self.damping_n_s_m, self.kp_n_m, self.kd_n_s_m);
        let u = (2.0 * m * kp - b * b - 2.0 * b * kd) / (m * m);
        (u > 0.0).then(|| u.sqrt())
    }
}

/// The two decoupled modes of the symmetric teleoperator.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Mode {
    /// `d = x_m - x_s`: `m s^2 + (b+Kd) s + Kp + (Kp + Kd s) e^{-sT}`.
    Difference,
    /// `sigma = x_m + x_s`: `m s^2 + (b+Kd) s + Kp - (Kp + Kd s) e^{-sT}`,
    /// with the rigid-body root `s = 0` for every `T`.
    Sum,
}

// Both modes, difference first.
names::names!(Mode { Difference => "difference", Sum => "sum" });

impl Mode {
    /// Sign `epsilon` of the delayed term: `+1` difference, `-1` sum.
    #[must_use]
    pub fn sign(self) -> f64 {
        match self {
            Mode::Difference => 1.0,
            Mode::Sum => -1.0,
        }
    }
}

/// The first destabilising crossing: at `critical_delay_s` a pair of roots
/// reaches `s = ± j crossing_rad_s` and moves into the right half-plane.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Crossing {
    /// Smallest one-way delay `T*` at which the system is no longer stable, s.
    pub critical_delay_s: f64,
    /// Frequency `omega*` of the root pair on the imaginary axis at `T*`,
    /// rad/s (0 for a real root passing through `s = 0`).
    pub crossing_rad_s: f64,
}

/// A retarded quasi-polynomial `P(s) + Q(s) e^{-sT}` with real coefficients
/// and `deg Q < deg P`.
#[derive(Debug, Clone, PartialEq)]
pub struct QuasiPolynomial {
    p: Poly,
    q: Poly,
}

/// One imaginary-axis crossing at the smallest delay of its branch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CrossingEvent {
    /// Delay at which the root is on the imaginary axis, s.
    pub delay_s: f64,
    /// `omega` of the root `j omega` (0 for a real root through `s = 0`).
    pub rad_s: f64,
    /// `Re(ds/dT)` at the crossing: `> 0` left to right (destabilising).
    pub re_ds_dt: f64,
}

impl QuasiPolynomial {
    /// Validates finiteness and the retarded structure (`deg Q < deg P`;
    /// `Q = 0` is allowed and means no delay dependence).
    ///
    /// # Errors
    /// [`AnalysisError::NonFiniteCoefficient`], [`AnalysisError::NotRetarded`].
    pub fn new(p: Poly, q: Poly) -> Result<Self, AnalysisError> {
        let p = Poly::checked(p.coeffs().to_vec())?;
        let q = Poly::checked(q.coeffs().to_vec())?;
        let ok = match (p.degree(), q.degree()) {
            (Some(dp), Some(dq)) => dq < dp,
            (Some(dp), None) => dp >= 1,
            _ => false,
        };
        if !ok {
            return Err(AnalysisError::NotRetarded {
                deg_p: p.degree(),
                deg_q: q.degree(),
            });
        }
        Ok(Self { p, q })
    }

    /// `P`.
    #[must_use]
    pub fn p(&self) -> &Poly {
        &self.p
    }

    /// `Q`.
    #[must_use]
    pub fn q(&self) -> &Poly {
        &self.q
    }

    /// `P(s) + Q(s) e^{-sT}`.
    #[must_use]
    pub fn eval(&self, s: Complex, delay_s: f64) -> Complex {
        self.p.eval_complex(s) + self.q.eval_complex(s) * (-s.scale(delay_s)).exp()
    }

    /// The crossing polynomial `G(u) = |P(j w)|^2 - |Q(j w)|^2` in
    /// `u = w^2`, from `P(s)P(-s) - Q(s)Q(-s)` (even in `s`, `s^2 = -u`).
    #[must_use]
    pub fn crossing_polynomial(&self) -> Poly {
        let pp = self.p.mul(&self.p.reflect());
        let qq = self.q.mul(&self.q.reflect()).scale(-1.0);
        let e = pp.add(&qq);
        let n = e.coeffs().len().div_ceil(2);
        Poly::new(
            (0..n)
                .map(|k| {
                    let c = e.coeff(2 * k);
                    if k % 2 == 1 { -c } else { c }
                })
                .collect(),
        )
    }

    /// The positive frequencies `w` at which `|P(jw)| = |Q(jw)|` with a sign
    /// change of `G` (a genuine crossing; tangencies, where the roots touch
    /// the axis and return, are left out), ascending.
    ///
    /// Root finding, not a table: the roots of `G(u)` come from the closed
    /// form (degree <= 2) or Aberth–Ehrlich (higher), and each real positive
    /// one is bracketed and re-solved by Brent on the real function `G`; the
    /// two must agree.
    ///
    /// # Errors
    /// [`AnalysisError::RootFinding`], [`AnalysisError::Inconsistent`].
    pub fn crossing_frequencies(&self) -> Result<Vec<f64>, AnalysisError> {
        let g = self.crossing_polynomial();
        // u = 0 (w = 0) is never an imaginary-axis crossing of interest.
        let zeros = g.coeffs().iter().take_while(|&&c| c == 0.0).count();
        let gr = Poly::new(g.coeffs()[zeros..].to_vec());
        let roots = gr.roots()?;
        let scale = roots
            .iter()
            .map(|z| z.norm())
            .fold(0.0_f64, f64::max)
            .max(f64::MIN_POSITIVE);
        let mut out: Vec<f64> = Vec::new();
        for r in roots {
            if r.re <= 1e-12 * scale || r.im.abs() > 1e-7 * r.re {
                continue;
            }
            let u0 = r.re;
            let Some(u) = refine_sign_change(&gr, u0)? else {
                continue; // even multiplicity: tangency, not a crossing
            };
            if (u - u0).abs() > 1e-8 * u0 {
                return Err(AnalysisError::Inconsistent(
                    "Brent and the polynomial root finder disagree on a crossing frequency",
                ));
            }
            let w = u.sqrt();
            if !out.iter().any(|&o| (o - w).abs() <= 1e-10 * w) {
                out.push(w);
            }
        }
        out.sort_by(f64::total_cmp);
        Ok(out)
    }

    /// `Re(ds/dT)` at the root `s = j w` of `P + Q e^{-sT}`, from implicit
    /// differentiation: `ds/dT = s Q e^{-sT} / (P' + (Q' - T Q) e^{-sT})`.
    #[must_use]
    pub fn re_ds_dt(&self, omega: f64, delay_s: f64) -> f64 {
        let s = Complex::new(0.0, omega);
        let e = (-s.scale(delay_s)).exp();
        let q = self.q.eval_complex(s);
        let num = s * q * e;
        let den = self.p.derivative().eval_complex(s)
            + (self.q.derivative().eval_complex(s) - q.scale(delay_s)) * e;
        (num / den).re
    }

    /// Each crossing frequency's first crossing delay
    /// `T_0 = theta / w`, `theta = arg(-Q(jw)/P(jw))` in `[0, 2 pi)` (from
    /// `e^{-j w T} = -P/Q` and `|P| = |Q|`); the later ones are
    /// `T_k = T_0 + 2 pi k / w` and cross in the same direction.
    ///
    /// # Errors
    /// As [`QuasiPolynomial::crossing_frequencies`]; also
    /// [`AnalysisError::Inconsistent`] if the direction from `ds/dT`
    /// contradicts the sign of `G'(w^2)` (Cooke–van den Driessche).
    pub fn crossing_events(&self) -> Result<Vec<CrossingEvent>, AnalysisError> {
        let g = self.crossing_polynomial();
        let dg = g.derivative();
        let mut out = Vec::new();
        for w in self.crossing_frequencies()? {
            let s = Complex::new(0.0, w);
            let (pv, qv) = (self.p.eval_complex(s), self.q.eval_complex(s));
            if qv.norm() == 0.0 || pv.norm() == 0.0 {
                return Err(AnalysisError::Inconsistent(
                    "P and Q vanish together on the imaginary axis",
                ));
            }
            let theta = (-(qv / pv)).arg().rem_euclid(TAU);
            let mut t = theta / w;
            if t <= 0.0 {
                t = TAU / w;
            }
            let re = self.re_ds_dt(w, t);
            let cvd = dg.eval(w * w);
            if re * cvd < 0.0 && re.abs() > 1e-9 * (w + 1.0) {
                return Err(AnalysisError::Inconsistent(
                    "crossing direction from ds/dT contradicts sgn G'(w^2)",
                ));
            }
            out.push(CrossingEvent {
                delay_s: t,
                rad_s: w,
                re_ds_dt: re,
            });
        }
        Ok(out)
    }

    /// The smallest delay `T* > 0` at which the system, stable at `T = 0`
    /// (checked by Routh–Hurwitz on `P + Q`), first has a root in the closed
    /// right half-plane other than a rigid-body root; `None` if it is stable
    /// for every delay.
    ///
    /// Rigid-body roots: a factor `s` common to `P` and `Q` is split off (a
    /// free coordinate), and if `P(0) + Q(0) = 0` the root `s = 0`, present
    /// for every `T`, is deflated (stability at `T = 0` is then judged on
    /// `(P + Q)/s`). At most one such root is allowed. If the deflated
    /// polynomial still vanishes at `s = 0` for `T = 0` (a free undamped mass
    /// at zero delay), the system counts as stable when that second zero root
    /// moves left for `T > 0` (`ds/dT = Q(0) / c_2 < 0`) and the rest is
    /// Hurwitz. A real root can also pass through `s = 0` at
    /// `T = (P'(0) + Q'(0)) / Q(0)`; that is an event too.
    ///
    /// Roots move into the right half-plane only at crossing delays; starting
    /// from none there, the first crossing must be destabilising (a
    /// right-to-left one first is reported as an inconsistency).
    ///
    /// # Errors
    /// [`AnalysisError::UnstableAtZeroDelay`], [`AnalysisError::Degenerate`],
    /// and the root-finding and consistency errors.
    pub fn first_instability(&self) -> Result<Option<Crossing>, AnalysisError> {
        // Split off common factors s.
        let (mut p, mut q) = (self.p.clone(), self.q.clone());
        let mut free = 0;
        while p.coeff(0) == 0.0 && q.coeff(0) == 0.0 && !p.is_zero() {
            p = p.div_x();
            q = q.div_x();
            free += 1;
        }
        if free >= 2 {
            return Err(AnalysisError::Degenerate(
                "two or more roots at s = 0 for every delay",
            ));
        }
        let reduced = Self { p, q };
        let (p0, q0) = (reduced.p.coeff(0), reduced.q.coeff(0));
        let (p1, q1) = (reduced.p.coeff(1), reduced.q.coeff(1));
        let (p2, q2) = (reduced.p.coeff(2), reduced.q.coeff(2));
        let rigid = (p0 + q0).abs() <= ZERO_REL * p0.abs().max(q0.abs());
        if rigid && free >= 1 {
            return Err(AnalysisError::Degenerate(
                "two or more roots at s = 0 for every delay",
            ));
        }
        let at_zero = reduced.p.add(&reduced.q);
        let at_zero = if rigid { at_zero.div_x() } else { at_zero };
        let mut marginal_start = false;
        if !is_hurwitz(&at_zero) {
            let c1_zero = (p1 + q1).abs() <= ZERO_REL * (p1.abs() + q1.abs());
            let rest = at_zero.div_x();
            let c2 = p2 + q2;
            if rigid && c1_zero && !rest.is_zero() && is_hurwitz(&rest) && q0 / c2 < 0.0 {
                marginal_start = true;
            } else {
                return Err(AnalysisError::UnstableAtZeroDelay(
                    "P + Q (modulo one rigid-body root) is not Hurwitz",
                ));
            }
        }

        // (delay, omega, weight): +2/-2 for a complex pair, +1/-1 for a real
        // root through s = 0.
        let mut events: Vec<(f64, f64, i32)> = Vec::new();
        for e in reduced.crossing_events()? {
            let weight = if e.re_ds_dt > 0.0 {
                2
            } else if e.re_ds_dt < 0.0 {
                -2
            } else {
                0
            };
            events.push((e.delay_s, e.rad_s, weight));
        }
        if rigid && !marginal_start && q0 != 0.0 {
            let t0 = (p1 + q1) / q0;
            if t0 > 0.0 && t0.is_finite() {
                let c2 = p2 + q2 - t0 * q1 + 0.5 * t0 * t0 * q0;
                if c2 == 0.0 {
                    return Err(AnalysisError::Degenerate(
                        "triple root at s = 0 at a finite delay",
                    ));
                }
                events.push((t0, 0.0, if q0 / c2 > 0.0 { 1 } else { -1 }));
            }
        }
        events.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut unstable = 0;
        for (t, w, weight) in events {
            unstable += weight;
            if unstable > 0 {
                return Ok(Some(Crossing {
                    critical_delay_s: t,
                    crossing_rad_s: w,
                }));
            }
            if unstable < 0 {
                return Err(AnalysisError::Inconsistent(
                    "a root crossed right-to-left while none was in the right half-plane",
                ));
            }
        }
        Ok(None)
    }
}

/// Brent-refines a candidate root `u0` of `g` on a bracket around it grown
/// until `g` changes sign; `None` if it never does (even multiplicity).
fn refine_sign_change(g: &Poly, u0: f64) -> Result<Option<f64>, AnalysisError> {
    let mut delta = 1e-9;
    while delta <= 0.25 {
        let (lo, hi) = (u0 * (1.0 - delta), u0 * (1.0 + delta));
        let (glo, ghi) = (g.eval(lo), g.eval(hi));
        if glo == 0.0 {
            return Ok(Some(lo));
        }
        if ghi == 0.0 {
            return Ok(Some(hi));
        }
        if (glo > 0.0) != (ghi > 0.0) {
            return brent(|u| g.eval(u), lo, hi, 1e-15 * u0).map(Some);
        }
        delta *= 10.0;
    }
    Ok(None)
}

/// The first destabilising crossing of one mode of the teleoperator; `None`
/// when the mode is stable for every delay. The sum mode's rigid-body root
/// `s = 0` (the pair drifting together) is not counted as an instability.
///
/// # Errors
/// [`AnalysisError::InvalidParameter`] for bad inputs,
/// [`AnalysisError::UnstableAtZeroDelay`] (e.g. `b = Kd = 0` in the
/// difference mode) or [`AnalysisError::Degenerate`] (`b = Kp = 0`, a free
/// undamped sum mode), and root-finding errors.
pub fn critical_delay(p: &PdParams, mode: Mode) -> Result<Option<Crossing>, AnalysisError> {
    p.quasi_polynomial(mode)?.first_instability()
}

/// [`critical_delay`] for both modes, `[difference, sum]`; see
/// [`Mode::name`] for their names.
///
/// # Errors
/// The first error of either mode.
pub fn modes(p: &PdParams) -> Result<Vec<(Mode, Option<Crossing>)>, AnalysisError> {
    Mode::ALL
        .iter()
        .map(|&m| Ok((m, critical_delay(p, m)?)))
        .collect()
}

/// The smallest critical delay over both modes (the teleoperator's own
/// stability boundary), with its mode; `None` if both are delay-independent.
///
/// # Errors
/// As [`modes`].
pub fn system_critical_delay(p: &PdParams) -> Result<Option<(Mode, Crossing)>, AnalysisError> {
    Ok(modes(p)?
        .into_iter()
        .filter_map(|(m, c)| c.map(|c| (m, c)))
        .min_by(|a, b| a.1.critical_delay_s.total_cmp(&b.1.critical_delay_s)))
}
