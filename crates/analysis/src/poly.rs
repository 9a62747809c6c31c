//! Real polynomials and the numerical tools the analysis needs: a general
//! complex root finder (Aberth–Ehrlich), the closed-form quadratic, Brent's
//! bracketed root finder, and the Routh–Hurwitz (left half-plane) and
//! Schur–Cohn (unit disk) stability tests.

use crate::complex::Complex;
use crate::error::AnalysisError;

/// A real polynomial `c[0] + c[1] x + ... + c[n] x^n`, stored in ascending
/// order with no trailing (highest-power) zero coefficients.
#[derive(Debug, Clone, PartialEq)]
pub struct Poly {
    c: Vec<f64>,
}

impl Poly {
    /// From ascending coefficients; highest-power exact zeros are dropped.
    #[must_use]
    pub fn new(mut coeffs: Vec<f64>) -> Self {
        while coeffs.last() == Some(&0.0) {
            coeffs.pop();
        }
        Self { c: coeffs }
    }

    /// From ascending coefficients, rejecting NaN and infinities.
    ///
    /// # Errors
    /// [`AnalysisError::NonFiniteCoefficient`] for the first bad coefficient.
    pub fn checked(coeffs: Vec<f64>) -> Result<Self, AnalysisError> {
        if let Some((index, &value)) = coeffs.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(AnalysisError::NonFiniteCoefficient { index, value });
        }
        Ok(Self::new(coeffs))
    }

    /// The zero polynomial.
    #[must_use]
    pub fn zero() -> Self {
        Self { c: Vec::new() }
    }

    /// `prod (x - r_i)` for real roots `r_i` (mostly for tests).
    #[must_use]
    pub fn from_real_roots(roots: &[f64]) -> Self {
        roots.iter().fold(Self::new(vec![1.0]), |acc, &r| {
            acc.mul(&Self::new(vec![-r, 1.0]))
        })
    }

    /// Ascending coefficients.
    #[must_use]
    pub fn coeffs(&self) -> &[f64] {
        &self.c
    }

    /// Coefficient of `x^i` (0 beyond the degree).
    #[must_use]
    pub fn coeff(&self, i: usize) -> f64 {
        self.c.get(i).copied().unwrap_or(0.0)
    }

    /// Degree; `None` for the zero polynomial.
    #[must_use]
    pub fn degree(&self) -> Option<usize> {
        self.c.len().checked_sub(1)
    }

    /// Whether this is the zero polynomial.
    #[must_use]
    pub fn is_zero(&self) -> bool {
        self.c.is_empty()
    }

    /// Value at a real point (Horner).
    #[must_use]
    pub fn eval(&self, x: f64) -> f64 {
        self.c.iter().rev().fold(0.0, |acc, &c| acc * x + c)
    }

    /// Value at a complex point (Horner).
    #[must_use]
    pub fn eval_complex(&self, z: Complex) -> Complex {
        self.c
            .iter()
            .rev()
            .fold(Complex::ZERO, |acc, &c| acc * z + Complex::real(c))
    }

    /// Derivative.
    #[must_use]
    pub fn derivative(&self) -> Self {
        Self::new(
            self.c
                .iter()
                .enumerate()
                .skip(1)
                .map(|(i, &c)| c * i as f64)
                .collect(),
        )
    }

    /// Product.
    #[must_use]
    pub fn mul(&self, o: &Self) -> Self {
        if self.is_zero() || o.is_zero() {
            return Self::zero();
        }
        let mut out = vec![0.0; self.c.len() + o.c.len() - 1];
        for (i, &a) in self.c.iter().enumerate() {
            for (j, &b) in o.c.iter().enumerate() {
                out[i + j] += a * b;
            }
        }
        Self::new(out)
    }

    /// Sum.
    #[must_use]
    pub fn add(&self, o: &Self) -> Self {
        let n = self.c.len().max(o.c.len());
        Self::new((0..n).map(|i| self.coeff(i) + o.coeff(i)).collect())
    }

    /// `k * p`.
    #[must_use]
    pub fn scale(&self, k: f64) -> Self {
        Self::new(self.c.iter().map(|&c| c * k).collect())
    }

    /// `p(-x)`.
    #[must_use]
    pub fn reflect(&self) -> Self {
        Self::new(
            self.c
                .iter()
                .enumerate()
                .map(|(i, &c)| if i % 2 == 1 { -c } else { c })
                .collect(),
        )
    }

    /// `p(rho x)`.
    #[must_use]
    pub fn scale_argument(&self, rho: f64) -> Self {
        let mut f = 1.0;
        Self::new(
            self.c
                .iter()
                .map(|&c| {
                    let v = c * f;
                    f *= rho;
                    v
                })
                .collect(),
        )
    }

    /// `(p(x) - p(0)) / x`: drops the constant term and shifts down. Exact
    /// division by `x` when `p(0) = 0`.
    #[must_use]
    pub fn div_x(&self) -> Self {
        Self::new(self.c.iter().skip(1).copied().collect())
    }

    /// All complex roots, with multiplicity. Roots at exactly zero (zero
    /// low-order coefficients) are split off exactly; degree 1 and 2 use the
    /// closed form; higher degrees use [`aberth_roots`].
    ///
    /// # Errors
    /// [`AnalysisError::RootFinding`] if the iteration does not converge.
    pub fn roots(&self) -> Result<Vec<Complex>, AnalysisError> {
        let zeros = self.c.iter().take_while(|&&c| c == 0.0).count();
        let rest = &self.c[zeros..];
        let mut out = vec![Complex::ZERO; zeros];
        match rest.len() {
            0 | 1 => {}
            2 => out.push(Complex::real(-rest[0] / rest[1])),
            3 => out.extend(quadratic_roots(rest[0], rest[1], rest[2])),
            _ => out.extend(aberth_roots(rest)?),
        }
        Ok(out)
    }
}

/// Roots of `c0 + c1 x + c2 x^2` (`c2 != 0`) by the cancellation-free form of
/// the quadratic formula.
#[must_use]
pub fn quadratic_roots(c0: f64, c1: f64, c2: f64) -> [Complex; 2] {
    let disc = c1 * c1 - 4.0 * c2 * c0;
    if disc >= 0.0 {
        let q = -0.5 * (c1 + disc.sqrt().copysign(c1));
        if q == 0.0 {
            return [Complex::ZERO, Complex::ZERO];
        }
        [Complex::real(q / c2), Complex::real(c0 / q)]
    } else {
        let re = -c1 / (2.0 * c2);
        let im = (-disc).sqrt() / (2.0 * c2);
        [Complex::new(re, im), Complex::new(re, -im)]
    }
}

/// `p'(z) / p(z)` (the inverse Newton step) and whether `|p(z)|` is within its
/// rounding-error bound (then `z` is a root to working precision). For
/// `|z| > 1` the reversed polynomial is evaluated at `1/z` so that large
/// powers never overflow.
fn inverse_newton(c: &[f64], z: Complex) -> (Complex, bool) {
    let n = c.len() - 1;
    let r = z.norm();
    let (y, rev) = if r > 1.0 {
        (z.recip(), true)
    } else {
        (z, false)
    };
    let ry = y.norm();
    let mut p = Complex::ZERO;
    let mut dp = Complex::ZERO;
    let mut bound = 0.0;
    for k in 0..=n {
        let coef = if rev { c[k] } else { c[n - k] };
        dp = dp * y + p;
        p = p * y + Complex::real(coef);
        bound = bound * ry + coef.abs();
    }
    let tiny = 4.0 * (n as f64 + 1.0) * f64::EPSILON * bound;
    if p.norm() <= tiny {
        return (Complex::ZERO, true);
    }
    let ratio = dp / p;
    if rev {
        // p(z) = z^n q(y), y = 1/z:  p'/p = (n - y q'/q) / z.
        ((Complex::real(n as f64) - y * ratio) * y, false)
    } else {
        (ratio, false)
    }
}

/// Initial guesses on circles from the upper convex hull of
/// `(i, ln |c_i|)` (Bini's Newton-polygon start), so roots of very different
/// moduli each get a circle of the right radius.
fn aberth_start(c: &[f64]) -> Vec<Complex> {
    let n = c.len() - 1;
    let pts: Vec<(f64, f64)> = c
        .iter()
        .enumerate()
        .filter(|(_, v)| **v != 0.0)
        .map(|(i, v)| (i as f64, v.abs().ln()))
        .collect();
    let mut hull: Vec<(f64, f64)> = Vec::with_capacity(pts.len());
    for &pt in &pts {
        while hull.len() >= 2 {
            let (ax, ay) = hull[hull.len() - 2];
            let (bx, by) = hull[hull.len() - 1];
            // Pop b unless a -> b -> pt turns clockwise (upper hull).
            if (bx - ax) * (pt.1 - ay) - (by - ay) * (pt.0 - ax) >= 0.0 {
                hull.pop();
            } else {
                break;
            }
        }
        hull.push(pt);
    }
    let mut out = Vec::with_capacity(n);
    for w in hull.windows(2) {
        let (i, li) = w[0];
        let (j, lj) = w[1];
        let count = (j - i).round() as usize;
        let radius = ((li - lj) / (j - i)).exp();
        for k in 0..count {
            let theta = std::f64::consts::TAU * (k as f64 / count as f64 + i / n as f64) + 0.7;
            out.push(Complex::from_polar(radius, theta));
        }
    }
    out
}

/// All roots of the polynomial with ascending real coefficients `c`
/// (`c[0] != 0`, `c[last] != 0`, degree >= 1) by the Aberth–Ehrlich
/// simultaneous iteration (cubically convergent for simple roots), each root
/// stopped once its residual is within the rounding-error bound of the
/// evaluation or its correction is below machine precision.
///
/// # Errors
/// [`AnalysisError::RootFinding`] if some root has not converged after the
/// iteration cap.
pub fn aberth_roots(c: &[f64]) -> Result<Vec<Complex>, AnalysisError> {
    const MAX_ITER: usize = 1000;
    let n = c.len().saturating_sub(1);
    if n == 0 {
        return Ok(Vec::new());
    }
    let mut z = aberth_start(c);
    let mut done = vec![false; n];
    for _ in 0..MAX_ITER {
        let mut active = false;
        for i in 0..n {
            if done[i] {
                continue;
            }
            active = true;
            let (inv, at_root) = inverse_newton(c, z[i]);
            if at_root {
                done[i] = true;
                continue;
            }
            let mut sum = Complex::ZERO;
            for (j, &zj) in z.iter().enumerate() {
                if j != i {
                    sum += (z[i] - zj).recip();
                }
            }
            let w = (inv - sum).recip();
            if !w.is_finite() {
                // Degenerate step (coincident guesses): nudge and retry.
                z[i] *= Complex::from_polar(1.0 + 1e-7, 1e-3);
                continue;
            }
            z[i] -= w;
            if w.norm() <= 2.0 * f64::EPSILON * z[i].norm() {
                done[i] = true;
            }
        }
        if !active {
            return Ok(z);
        }
    }
    if done.iter().all(|&d| d) {
        Ok(z)
    } else {
        Err(AnalysisError::RootFinding {
            degree: n,
            iterations: MAX_ITER,
        })
    }
}

/// Brent's bracketed root finder (zeroin) for a real function with
/// `f(a) f(b) <= 0`; returns a point within `xtol` (plus a few ulps) of a
/// sign change.
///
/// # Errors
/// [`AnalysisError::NoBracket`] if `f(a)` and `f(b)` have the same strict sign
/// or are not finite.
pub fn brent<F: FnMut(f64) -> f64>(
    mut f: F,
    a0: f64,
    b0: f64,
    xtol: f64,
) -> Result<f64, AnalysisError> {
    let (mut a, mut b) = (a0, b0);
    let mut fa = f(a);
    let mut fb = f(b);
    if !(fa.is_finite() && fb.is_finite()) || (fa > 0.0) == (fb > 0.0) && fa != 0.0 && fb != 0.0 {
        return Err(AnalysisError::NoBracket { lo: a0, hi: b0 });
    }
    if fa == 0.0 {
        return Ok(a);
    }
    if fb == 0.0 {
        return Ok(b);
    }
    let (mut c, mut fc) = (a, fa);
    let mut d = b - a;
    let mut e = d;
    for _ in 0..500 {
        if (fb > 0.0) == (fc > 0.0) {
            c = a;
            fc = fa;
            d = b - a;
            e = d;
        }
        if fc.abs() < fb.abs() {
            a = b;
            b = c;
            c = a;
            fa = fb;
            fb = fc;
            fc = fa;
        }
        let tol1 = 2.0 * f64::EPSILON * b.abs() + 0.5 * xtol;
        let xm = 0.5 * (c - b);
        if xm.abs() <= tol1 || fb == 0.0 {
            return Ok(b);
        }
        if e.abs() >= tol1 && fa.abs() > fb.abs() {
            let s = fb / fa;
            let (mut p, mut q);
            if a == c {
                p = 2.0 * xm * s;
                q = 1.0 - s;
            } else {
                let qq = fa / fc;
                let r = fb / fc;
                p = s * (2.0 * xm * qq * (qq - r) - (b - a) * (r - 1.0));
                q = (qq - 1.0) * (r - 1.0) * (s - 1.0);
            }
            if p > 0.0 {
                q = -q;
            } else {
                p = -p;
            }
            if 2.0 * p < (3.0 * xm * q - (tol1 * q).abs()).min((e * q).abs()) {
                e = d;
                d = p / q;
            } else {
                d = xm;
                e = d;
            }
        } else {
            d = xm;
            e = d;
        }
        a = b;
        fa = fb;
        b += if d.abs() > tol1 { d } else { tol1.copysign(xm) };
        fb = f(b);
    }
    Ok(b)
}

/// Routh–Hurwitz: whether every root of `p` has a strictly negative real
/// part. A zero (or sign change) in the first column of the Routh array means
/// a root on or right of the imaginary axis, reported as `false`. A nonzero
/// constant has no roots and is stable; the zero polynomial is not.
#[must_use]
pub fn is_hurwitz(p: &Poly) -> bool {
    let Some(n) = p.degree() else {
        return false;
    };
    let c = p.coeffs();
    let sign = c[n].signum();
    let width = n / 2 + 1;
    let mut r0 = vec![0.0; width];
    let mut r1 = vec![0.0; width];
    for k in 0..width {
        if n >= 2 * k {
            r0[k] = sign * c[n - 2 * k];
        }
        if n > 2 * k {
            r1[k] = sign * c[n - 2 * k - 1];
        }
    }
    for _ in 0..n {
        if r1[0] <= 0.0 || r1[0].is_nan() {
            return false;
        }
        let mut next = vec![0.0; width];
        for k in 0..width - 1 {
            next[k] = (r1[0] * r0[k + 1] - r0[0] * r1[k + 1]) / r1[0];
        }
        r0 = r1;
        r1 = next;
    }
    true
}

/// Schur–Cohn: whether every root of `p` lies strictly inside the unit disk.
/// Uses the degree-reducing recursion `p_{k-1}(z) = (a_k p_k(z) - a_0
/// p_k^*(z)) / z` (with `p^*` the reversed polynomial), which keeps the
/// number of roots inside the disk iff `|a_0| < |a_k|` at every stage. Each
/// stage is renormalised to a unit leading coefficient. `O(n^2)`, no root
/// finding, so it serves as the fast screen of the step scan; the verdict at
/// the boundary is confirmed by the spectral radius from the roots.
#[must_use]
pub fn is_schur(p: &Poly) -> bool {
    if p.degree().is_none() {
        return false;
    }
    let mut a: Vec<f64> = p.coeffs().to_vec();
    while a.len() > 1 {
        let n = a.len() - 1;
        let lead = a[n];
        let k = a[0] / lead;
        if k.abs() >= 1.0 || k.is_nan() {
            return false;
        }
        // Divide by the leading coefficient: b_{i-1} = a_i/a_n - k a_{n-i}/a_n.
        let mut b: Vec<f64> = (1..=n).map(|i| (a[i] - k * a[n - i]) / lead).collect();
        let new_lead = b[n - 1];
        for v in &mut b {
            *v /= new_lead;
        }
        a = b;
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sorted_re(mut r: Vec<Complex>) -> Vec<Complex> {
        r.sort_by(|a, b| a.re.total_cmp(&b.re).then(a.im.total_cmp(&b.im)));
        r
    }

    #[test]
    fn quadratic_closed_form_is_accurate_without_cancellation() {
        // (x - 1e8)(x - 1e-8): naive formula loses the small root.
        let [a, b] = quadratic_roots(1.0, -(1e8 + 1e-8), 1.0);
        let (small, big) = if a.re < b.re { (a, b) } else { (b, a) };
        assert!((small.re - 1e-8).abs() < 1e-22);
        assert!((big.re - 1e8).abs() < 1e-6);
        let [c, d] = quadratic_roots(5.0, 2.0, 1.0);
        assert!((c - Complex::new(-1.0, 2.0)).norm() < 1e-15);
        assert!((d - Complex::new(-1.0, -2.0)).norm() < 1e-15);
    }

    #[test]
    fn aberth_finds_known_real_roots() {
        let want = [-3.0, -1.5, 0.25, 1.0, 2.0, 4.0, 7.5];
        let p = Poly::from_real_roots(&want);
        let got = sorted_re(p.roots().expect("converges"));
        assert_eq!(got.len(), want.len());
        for (g, w) in got.iter().zip(want) {
            assert!((g.re - w).abs() < 1e-10, "{g:?} vs {w}");
            assert!(g.im.abs() < 1e-10);
        }
    }

    #[test]
    fn aberth_finds_roots_of_z_n_minus_a_at_high_degree() {
        // z^400 - 0.5: 400 roots on |z| = 0.5^(1/400), the shape of the
        // sampled delay loop's spectrum.
        let n = 400;
        let mut c = vec![0.0; n + 1];
        c[0] = -0.5;
        c[n] = 1.0;
        let roots = Poly::new(c).roots().expect("converges");
        assert_eq!(roots.len(), n);
        let r = 0.5_f64.powf(1.0 / n as f64);
        for z in &roots {
            assert!((z.norm() - r).abs() < 1e-12, "{z:?}");
        }
        // Distinct: the sum of the roots is zero and no two coincide.
        let s = roots.iter().fold(Complex::ZERO, |a, &b| a + b);
        assert!(s.norm() < 1e-9);
        let mut args: Vec<f64> = roots.iter().map(|z| z.arg()).collect();
        args.sort_by(f64::total_cmp);
        for w in args.windows(2) {
            assert!(w[1] - w[0] > 0.5 * std::f64::consts::TAU / n as f64);
        }
    }

    #[test]
    fn aberth_handles_multiple_and_zero_roots() {
        // x^2 (x-1)^3 (x+2)
        let p = Poly::from_real_roots(&[0.0, 0.0, 1.0, 1.0, 1.0, -2.0]);
        let roots = p.roots().expect("converges");
        assert_eq!(roots.len(), 6);
        let near = |w: f64, tol: f64| {
            roots
                .iter()
                .filter(|z| (z.re - w).abs() < tol && z.im.abs() < tol)
                .count()
        };
        assert_eq!(near(0.0, 1e-12), 2);
        assert_eq!(near(1.0, 1e-4), 3); // a triple root is only ~eps^(1/3) accurate
        assert_eq!(near(-2.0, 1e-10), 1);
    }

    #[test]
    fn brent_finds_sign_change_and_rejects_non_bracket() {
        let r = brent(|x| x * x - 2.0, 0.0, 2.0, 1e-15).expect("bracketed");
        assert!((r - 2f64.sqrt()).abs() < 1e-14);
        let r = brent(|x: f64| x.cos() - x, 0.0, 1.0, 1e-15).expect("bracketed");
        assert!((r.cos() - r).abs() < 1e-15);
        assert!(matches!(
            brent(|x| x * x + 1.0, -1.0, 1.0, 1e-12),
            Err(AnalysisError::NoBracket { .. })
        ));
    }

    #[test]
    fn routh_hurwitz_agrees_with_roots() {
        let cases: &[(&[f64], bool)] = &[
            (&[1.0, 1.0, 1.0], true),
            (&[1.0, -1.0, 1.0], false),
            (&[1.0, 0.0, 1.0], false), // +-j: marginal
            (&[0.0, 1.0, 1.0], false), // root at 0
            (&[6.0, 11.0, 6.0, 1.0], true),
            (&[1.0, 1.0, 1.0, 1.0], false), // roots -1, +-j
            (&[1.0, 2.0, 3.0, 4.0, 5.0], false),
            (&[24.0, 50.0, 35.0, 10.0, 1.0], true),
            (&[3.0], true),
            (&[-2.0, -1.0], true),
        ];
        for (c, want) in cases {
            let p = Poly::new(c.to_vec());
            assert_eq!(is_hurwitz(&p), *want, "{c:?}");
            let by_roots = p.roots().expect("roots").iter().all(|z| z.re < -1e-9);
            assert_eq!(by_roots, *want, "roots of {c:?}");
        }
    }

    #[test]
    fn schur_cohn_agrees_with_roots() {
        let cases: &[&[f64]] = &[
            &[0.5, 1.0],
            &[1.5, 1.0],
            &[0.25, -0.5, 1.0],
            &[1.0, 0.0, 1.0],
            &[0.0, 0.0, 0.9, 1.0],
            &[-0.9, 0.5, 0.3, 1.0],
            &[0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 2.0],
            &[2.0, 0.2, 0.3, 0.4, 0.5, 0.6, 1.0],
        ];
        for c in cases {
            let p = Poly::new(c.to_vec());
            let rho = p
                .roots()
                .expect("roots")
                .iter()
                .map(|z| z.norm())
                .fold(0.0, f64::max);
            assert_eq!(is_schur(&p), rho < 1.0 - 1e-12, "{c:?} rho={rho}");
        }
    }
}
