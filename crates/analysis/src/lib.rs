//! Stability boundary of the delayed PD-coupled two-mass teleoperator, in
//! continuous time and for the sampled (semi-implicit Euler) loop, to hold a
//! simulator's observed critical delay against.
//!
//! # The system and its modes
//! Master and slave, each `m x'' + b x' = F`, coupled by PD on the delayed
//! difference, delay `T` each way:
//! `F_m = Kp (x_s(t-T) - x_m) + Kd (x_s'(t-T) - x_m')`, and symmetrically.
//! The difference `d = x_m - x_s` and sum `sigma = x_m + x_s` decouple
//! ([`Mode`], `eps = +1` / `-1`):
//!
//! `P(s) + Q(s) e^{-sT} = 0`, `P = m s^2 + (b+Kd) s + Kp`, `Q = eps (Kd s + Kp)`.
//!
//! The sum mode has `P(0) + Q(0) = 0`: a root `s = 0` for every `T`, the pair
//! drifting together (rigid-body mode). It is not an instability; it is
//! deflated (`(P+Q)/s` for the `T = 0` check) and the other roots analysed.
//!
//! # First crossing ([`QuasiPolynomial::first_instability`])
//! On `s = j w`: `|P(jw)|^2 = |Q(jw)|^2`, a polynomial `G(u)` in `u = w^2`,
//! solved by root finding (closed form / Aberth–Ehrlich, each positive root
//! re-solved by Brent on the real `G`). Then `e^{-jwT} = -P/Q`, so
//! `T_k = (theta + 2 pi k)/w`, `theta = arg(-Q(jw)/P(jw))` in `[0, 2 pi)`.
//! (Note the order: `arg(-Q/P)`, i.e. `-arg(-P/Q)`; `arg(-P/Q)` gives the
//! mirror delay `(2 pi - theta)/w`, not a root.) Direction:
//! `sgn Re(ds/dT) = sgn G'(w^2)` (Cooke–van den Driessche), both computed
//! and required to agree. Stability at `T = 0` is Routh–Hurwitz on `P + Q`.
//!
//! For this structure `G(u) = u (m^2 u - (2 m Kp - b^2 - 2 b Kd))`, so both
//! modes share the one crossing frequency
//!
//! `w*^2 = (2 m Kp - b^2 - 2 b Kd) / m^2`,
//!
//! always destabilising (`G' > 0`). `|Q|^2 = Kp^2 + Kd^2 w^2` grows like
//! `w^2` but `|P|^2` like `m^2 w^4`, so `|Q| > |P|` only at low frequency:
//! the modes are **delay-independently stable iff `b (b + 2 Kd) >= 2 m Kp`**
//! (then [`critical_delay`] returns `None`). Damping to ground is essential:
//! with `b = 0` no `Kd` helps; with `b > 0` a large enough
//! `Kd >= (2 m Kp - b^2) / (2 b)` does. Since
//! `Im(-Q conj P)(jw) = w (m Kd w^2 + b Kp) > 0`, the difference mode's
//! `theta_d = atan2(w (m Kd w^2 + b Kp), m Kp w^2 - Kp^2 - Kd (b+Kd) w^2)` lies
//! in `(0, pi)`: the difference mode is always the critical one, and the sum
//! mode's phase is `theta_d + pi`: `T*_sum = T*_diff + pi / w*`.
//!
//! # Sampled loop ([`discrete_critical_delay`])
//! Step `h`, delay `N` whole steps; each side every step computes
//! `F[k] = Kp (x_r[k-N] - x[k]) + Kd (v_r[k-N] - v[k])` (held over the step)
//! and integrates `v[k+1] = v[k] + h (F[k] - b v[k]) / m`,
//! `x[k+1] = x[k] + h v[k+1]`. Per mode (`y`, `u` the mode position and
//! velocity):
//!
//! `u[k+1] = u[k] + (h/m) (-b u[k] - Kp (y[k] + eps y[k-N]) - Kd (u[k] + eps u[k-N]))`,
//! `y[k+1] = y[k] + h u[k+1]`,
//!
//! with characteristic polynomial (degree `N + 2`; the other `N` eigenvalues of
//! the `2N + 2`-dimensional state map are 0)
//!
//! `chi_N(z) = z^N A(z) + eps B(z)`,
//! `A = m (z-1)^2 + h (b+Kd)(z-1) + h^2 Kp z`, `B = h Kd (z-1) + h^2 Kp z`.
//!
//! The sum mode has `chi_N(1) = 0` for all `N` (rigid body), divided out
//! exactly ([`reduced_characteristic_polynomial`]). Stability is the spectral
//! radius `<= 1 + SPECTRAL_TOLERANCE` ([`is_discrete_stable`], roots by
//! Aberth–Ehrlich). On `z = e^{j theta}`, `|A|^2 - |B|^2 = 2 y E(y)` with
//! `y = 1 - cos theta` and
//!
//! `E(y) = 2 m (m - h(b+Kd)) y + h^2 (b^2 + 2 b Kd - 2 m Kp) + h^3 b Kp`,
//!
//! linear in `y`, so there is one crossing `theta_c` (for `m > h (b+Kd)`,
//! none, i.e. sampled delay-independence, iff
//! `b (b + 2 Kd) + h b Kp >= 2 m Kp`), and
//! `N_crit = floor(nu_0) + 1` with `nu_0 = arg(-eps B/A)/theta_c`, confirmed
//! by the roots at `N_crit - 1` and `N_crit`; [`discrete_critical_delay_scan`]
//! is the brute-force check.
//!
//! # Discretisation error ([`discretisation_bound_s`])
//! Dividing `chi_N` by `h^2 z^{N+1}`:
//! `m D2 + (b+Kd) D1 + Kp + eps (Kd D1 + Kp) z^{-N} = 0`, with
//! `D1 = (z-1)/(h z)` (velocity = backward difference of position, exact) and
//! `D2 = (z-1)^2/(h^2 z)`. On `z = e^{j w h}`:
//!
//! `D1 = j w sinc(wh/2) e^{-j w h/2}`, `D2 = -w^2 sinc^2(wh/2)`.
//!
//! So the sampled loop is exactly the continuous mode with `s^2 -> D2`,
//! `s -> D1`, `T = N h`. `D2` is real: the force's zero-order hold (`h/2`
//! lag) and the semi-implicit position update (`h/2` lead) cancel on the
//! stiffness/inertia path. Only the velocities lag, by `h/2` (`sinc = 1 +
//! O(h^2)`). To first order the sampled mode is
//! `F(s,T,h) = m s^2 + (b+Kd) s e^{-sh/2} + Kp + eps (Kp + Kd s e^{-sh/2}) e^{-sT}`.
//! Keeping `F = 0` with real `(w, T)` (`F_w dw + F_T dT + F_h dh = 0`, project
//! on `conj F_w`) gives, with the delay let vary continuously (`nu h`),
//!
//! `nu_0 h = T* - c h + O(h^2)`,
//! `c = -(w*/2) Re(conj(F_s) V) / Im(conj(F_s) P)`,
//!
//! at `s = j w*`, `T = T*`, `V = (b+Kd) + eps Kd e^{-sT}` (the velocity-path
//! gain), `F_s = P' + (Q' - T Q) e^{-sT}` ([`discretisation_coefficient`]).
//! `c` depends on the parameters; it is not a universal `1/2`. On the test
//! sets it runs from -0.0003 (difference mode, `Kd = 0`: the lagged damping
//! only reshapes the inertia there) to 2.45 (sum mode, `Kd = 5`), and
//! `(nu_0 h - T*)/h -> -c` is checked numerically. The whole-step delay adds
//! `N_crit h - nu_0 h` in `(0, h]`. Hence
//!
//! `|T*_h - T*| <= (|c| + 1) h + (w* h)^2 (T* + 1/w*) / 2`.
//!
//! The last term bounds the `O(h^2)` remainder: the neglected loop terms are
//! of relative size `(w h)^2/8` (second order of `e^{-jwh/2}`) plus
//! `(w h)^2/12` (`sinc^2`), about `(w h)^2/5`; a relative change `delta` of
//! the loop moves the crossing phase by `<~ delta` and its frequency by
//! `<~ delta w*`, so `T = phase/w` by `<~ delta (1/w* + T*)`; `delta = (wh)^2/2`
//! is 2.5x that estimate. Measured on all test sets the remainder
//! `nu_0 h - (T* - c h)` is 0.04..0.14 of `w* h^2 (1 + w* T*)`, i.e. at most
//! 28 % of this margin.
//!
//! The spectral tolerance can at most push `N_crit` one step later when
//! `nu_0` is within ~`SPECTRAL_TOLERANCE / (h^2 dRe(s)/dT)` of an integer,
//! which the confirmation step reports by stepping on.
//!
//! # Use
//! [`critical_delay`] / [`modes`] give `T*` and `w*`;
//! [`discrete_critical_delay`] gives `N_crit` for a step `h`;
//! [`discretisation_bound_s`] is the tolerance for `|T_sim - T*|` when a
//! sampled simulator of this loop is held against the continuous boundary.
//! `cargo run -p analysis --example boundary_table --release` prints the
//! table for the test sets.
#![forbid(unsafe_code)]

pub mod complex;
pub mod continuous;
pub mod discrete;
pub mod error;
pub mod poly;

pub use complex::Complex;
pub use continuous::{
    Crossing, CrossingEvent, Mode, PdParams, QuasiPolynomial, critical_delay, modes,
    system_critical_delay,
};
pub use discrete::{
    DiscreteCrossing, DiscretePrediction, SPECTRAL_TOLERANCE, characteristic_polynomial,
    discrete_critical_delay, discrete_critical_delay_scan, discrete_crossing_prediction,
    discretisation_bound_s, discretisation_coefficient, is_discrete_stable,
    reduced_characteristic_polynomial, spectral_radius,
};
pub use error::AnalysisError;
pub use poly::Poly;
