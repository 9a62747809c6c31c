//! Deterministic randomness for the plant noise and the link model.
//!
//! Why our own generator: the simulator must be bit-for-bit repeatable from a
//! seed across releases and platforms, and the shim must draw exactly the same
//! sequence as the simulator. A fixed, documented algorithm (xoshiro256++
//! seeded through splitmix64) gives that without tracking a third-party
//! crate's value-stability policy. No allocation, `Copy` state; `no_std`
//! without the default `std` feature, which only adds the run-time check
//! that lets normal batches use AVX2 (same values, see `standard_normals`).
#![cfg_attr(not(feature = "std"), no_std)]

/// xoshiro256++ by Blackman and Vigna, seeded with splitmix64.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Rng {
    s: [u64; 4],
}

fn splitmix64(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

impl Rng {
    /// A generator fully determined by `seed`.
    pub fn new(seed: u64) -> Self {
        let mut sm = seed;
        let s = [
            splitmix64(&mut sm),
            splitmix64(&mut sm),
            splitmix64(&mut sm),
            splitmix64(&mut sm),
        ];
        Self { s }
    }

    /// An independent stream derived from this seed and a stream label, so
    /// that e.g. the forward and backward link directions never share draws.
    pub fn derive(seed: u64, stream: u64) -> Self {
        let mut sm = seed ^ stream.wrapping_mul(0xD6E8_FEB8_6659_FD93);
        Self::new(splitmix64(&mut sm))
    }

    pub fn next_u64(&mut self) -> u64 {
        let s = &mut self.s;
        let result = s[0].wrapping_add(s[3]).rotate_left(23).wrapping_add(s[0]);
        let t = s[1] << 17;
        s[2] ^= s[0];
        s[3] ^= s[1];
        s[1] ^= s[2];
        s[0] ^= s[3];
        s[2] ^= t;
        s[3] = s[3].rotate_left(45);
        result
    }

    /// Uniform in [0, 1) with 53 bits of precision.
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in [lo, hi).
    pub fn uniform_in(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }

    /// True with probability `p` (clamped to [0, 1]).
    pub fn bernoulli(&mut self, p: f64) -> bool {
        self.uniform() < p
    }

    /// Standard normal draw (Box-Muller; one value per call, the partner is
    /// discarded so the stream position does not depend on call history).
    pub fn standard_normal(&mut self) -> f64 {
        // 1 - uniform() is in (0, 1], so ln never sees zero.
        let u1 = 1.0 - self.uniform();
        let u2 = self.uniform();
        sqrt(-2.0 * ln(u1)) * cos_2pi(u2)
    }

    /// Normal draw with the given mean and standard deviation.
    pub fn normal(&mut self, mean: f64, std_dev: f64) -> f64 {
        mean + std_dev * self.standard_normal()
    }

    /// The next [`NORMAL_BATCH`] values of [`Self::standard_normal`], bit for
    /// bit, leaving the generator where those calls would.
    ///
    /// Why: one draw is a chain of ~45 dependent floating-point operations
    /// (ln, then sqrt, beside cos), so single calls run at the chain's
    /// latency; the draws of a batch are independent of each other, and
    /// computed stage by stage the processor overlaps them.
    pub fn standard_normals(&mut self) -> [f64; NORMAL_BATCH] {
        let mut u1 = [0.0; NORMAL_BATCH];
        let mut u2 = [0.0; NORMAL_BATCH];
        // The stream order of single calls: u1 then u2, draw after draw.
        for (a, b) in u1.iter_mut().zip(u2.iter_mut()) {
            *a = 1.0 - self.uniform();
            *b = self.uniform();
        }
        #[cfg(all(feature = "std", target_arch = "x86_64"))]
        if std::is_x86_feature_detected!("avx2") {
            // SAFETY: the processor has AVX2, checked just above.
            return unsafe { box_muller_avx2(&u1, &u2) };
        }
        box_muller(&u1, &u2)
    }
}

/// The batch's Box-Muller transform, stage by stage so the lanes' chains
/// sit side by side.
#[inline(always)]
fn box_muller(u1: &[f64; NORMAL_BATCH], u2: &[f64; NORMAL_BATCH]) -> [f64; NORMAL_BATCH] {
    // Plain loops over arrays: `array::map` stayed a call per lane.
    let mut radius = [0.0; NORMAL_BATCH];
    for (r, &a) in radius.iter_mut().zip(u1) {
        *r = sqrt(-2.0 * ln(a));
    }
    let mut z = [0.0; NORMAL_BATCH];
    for ((z, &r), &b) in z.iter_mut().zip(&radius).zip(u2) {
        *z = r * cos_2pi(b);
    }
    z
}

/// [`box_muller`] compiled for four lanes instead of the baseline's two.
/// The same IEEE operations in the same order per lane (Rust never fuses a
/// multiply and an add), so the values are bit-identical; a test compares.
#[cfg(all(feature = "std", target_arch = "x86_64"))]
#[target_feature(enable = "avx2")]
fn box_muller_avx2(u1: &[f64; NORMAL_BATCH], u2: &[f64; NORMAL_BATCH]) -> [f64; NORMAL_BATCH] {
    box_muller(u1, u2)
}

/// Draws per [`Rng::standard_normals`] batch.
pub const NORMAL_BATCH: usize = 16;

// `core` has no transcendental functions; these small versions keep the
// crate `no_std` and bit-identical on every platform (no libm differences).
// They serve noise generation only: ~1e-14 relative accuracy is far beyond
// what matters, and they are cheap (the link draws one normal per sample, so
// this sits on the simulator's hot path).

// Every helper is branch-free (selects, no jumps), so a batch's lanes
// compile to straight-line code the processor overlaps (or the compiler
// vectorises); a select returns exactly what the branch it replaces did.

#[inline(always)]
fn sqrt(x: f64) -> f64 {
    // Newton on 1/sqrt(x), multiplications only (a division costs as much
    // as the whole iteration): from a bit-level guess within ~3.5 % the
    // error squares each step, 3.5e-2 -> 1.8e-3 -> 5e-6 -> 4e-11 -> 2e-21,
    // so four steps reach rounding; sqrt = x / sqrt(x) = x * rsqrt.
    let mut y = f64::from_bits(0x5fe6_eb50_c7b5_37a9_u64.wrapping_sub(x.to_bits() >> 1));
    let half = 0.5 * x;
    for _ in 0..4 {
        y *= 1.5 - half * y * y;
    }
    // One Newton step on sqrt itself removes the last ulps of rsqrt's error.
    let r = x * y;
    let root = r + 0.5 * y * (x - r * r);
    if x <= 0.0 { 0.0 } else { root }
}

/// 2^52: adding and subtracting it rounds a smaller non-negative double to
/// an integer; it also turns small integer bit patterns into doubles.
const TWO_52: f64 = 4_503_599_627_370_496.0;

/// Natural log for finite x > 0 (normal numbers).
#[inline(always)]
fn ln(x: f64) -> f64 {
    // x = m * 2^e with m in [sqrt(1/2), sqrt(2)); ln m = 2 atanh(z) with
    // z = (m-1)/(m+1), |z| <= 0.172, so the series to z^15 errs < 1e-14.
    let bits = x.to_bits();
    // The biased exponent as a double, exactly (2^52 + field, minus 2^52).
    let field = f64::from_bits(TWO_52.to_bits() | ((bits >> 52) & 0x7ff)) - TWO_52;
    let m = f64::from_bits((bits & 0x000f_ffff_ffff_ffff) | (1023u64 << 52));
    let high = m > core::f64::consts::SQRT_2;
    let m = if high { m * 0.5 } else { m };
    let e = field - 1023.0 + if high { 1.0 } else { 0.0 };
    let z = (m - 1.0) / (m + 1.0);
    let w = z * z;
    let series = 1.0
        + w * (1.0 / 3.0
            + w * (1.0 / 5.0
                + w * (1.0 / 7.0
                    + w * (1.0 / 9.0 + w * (1.0 / 11.0 + w * (1.0 / 13.0 + w * (1.0 / 15.0)))))));
    e * core::f64::consts::LN_2 + 2.0 * z * series
}

/// cos(2 pi u) for u in [0, 1).
#[inline(always)]
fn cos_2pi(u: f64) -> f64 {
    // Quadrant k = round(4u), remainder r in [-pi/4, pi/4]:
    // cos(k pi/2 + r) is ±cos r or ±sin r; Taylor to r^14 / r^15 errs < 1e-15.
    // Horner in r^2 with the factorials folded into constants (no division
    // on the hot path); both series run side by side, one is kept.
    const C: [f64; 8] = [
        1.0,
        -1.0 / 2.0,
        1.0 / 24.0,
        -1.0 / 720.0,
        1.0 / 40_320.0,
        -1.0 / 3_628_800.0,
        1.0 / 479_001_600.0,
        -1.0 / 87_178_291_200.0,
    ];
    const S: [f64; 8] = [
        1.0,
        -1.0 / 6.0,
        1.0 / 120.0,
        -1.0 / 5_040.0,
        1.0 / 362_880.0,
        -1.0 / 39_916_800.0,
        1.0 / 6_227_020_800.0,
        -1.0 / 1_307_674_368_000.0,
    ];
    let v = 4.0 * u;
    // k = trunc(v + 0.5) (u >= 0, so truncation rounds): round w to the
    // nearest integer with 2^52, one less where that rounded up.
    let w = v + 0.5;
    let nearest = (w + TWO_52) - TWO_52;
    let k = if nearest > w { nearest - 1.0 } else { nearest };
    let r = (v - k) * core::f64::consts::FRAC_PI_2;
    let r2 = r * r;
    let (mut c, mut s) = (C[7], S[7]);
    for i in (0..7).rev() {
        c = c * r2 + C[i];
        s = s * r2 + S[i];
    }
    let sin_r = r * s;
    // k in 0..=4 (4 is quadrant 0): cos, -sin, -cos, sin.
    let odd = k == 1.0 || k == 3.0;
    let negative = k == 1.0 || k == 2.0;
    let value = if odd { sin_r } else { c };
    if negative { -value } else { value }
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;
    use core::f64::consts::SQRT_2;

    #[test]
    fn same_seed_same_stream() {
        let mut a = Rng::new(42);
        let mut b = Rng::new(42);
        for _ in 0..1000 {
            assert_eq!(a.next_u64(), b.next_u64());
        }
        assert_ne!(Rng::new(1).next_u64(), Rng::new(2).next_u64());
        assert_ne!(Rng::derive(1, 0).next_u64(), Rng::derive(1, 1).next_u64());
    }

    #[test]
    fn math_helpers_match_std() {
        for &x in &[1e-300, 1e-12, 0.01, 0.5, 1.0, 1.7, 3.0, 100.0, 1e9] {
            assert!((sqrt(x) - x.sqrt()).abs() <= 1e-12 * x.sqrt().max(1.0));
            assert!(
                (ln(x) - x.ln()).abs() < 1e-12 * x.ln().abs().max(1.0),
                "ln {x}"
            );
        }
        // Either side of the sqrt(2) range split.
        for x in [
            SQRT_2 * 0.5 - 1e-9,
            SQRT_2 * 0.5 + 1e-9,
            SQRT_2 - 1e-9,
            SQRT_2 + 1e-9,
        ] {
            assert!((ln(x) - x.ln()).abs() < 1e-13, "ln {x}");
        }
        let mut r = Rng::new(3);
        for i in 0..10_000 {
            let u = if i < 9_000 {
                r.uniform()
            } else {
                (i - 9_000) as f64 / 1000.0
            };
            let want = (core::f64::consts::TAU * u).cos();
            assert!((cos_2pi(u) - want).abs() < 1e-13, "cos 2pi {u}");
            let x = r.uniform();
            assert!(
                (ln(x) - x.ln()).abs() < 1e-13 * x.ln().abs().max(1.0),
                "ln {x}"
            );
            // Box-Muller's radius: within an ulp or two of the exact root.
            let q = -2.0 * x.ln();
            assert!((sqrt(q) - q.sqrt()).abs() <= 4.5e-16 * q.sqrt(), "sqrt {q}");
        }
    }

    /// The stream is part of the product (every simulated figure and the
    /// shim's link decisions derive from it): these are the bits of the
    /// first draws and a digest of a million, from the Box-Muller with
    /// branches that came before the branch-free helpers.
    #[test]
    fn normal_stream_is_the_documented_one() {
        let mut r = Rng::new(1);
        let first = [
            0xbfa1_0473_e028_5fd1,
            0xbf86_5cc9_844f_2bb5,
            0xbfe1_3b77_9018_468e,
            0xc007_4be4_5ad7_3837,
            0x3fd3_2c7a_6631_0f6e,
            0xbff3_f361_9ee5_ac31,
        ];
        for bits in first {
            assert_eq!(r.standard_normal().to_bits(), bits);
        }
        let mut r = Rng::new(2);
        let mut h = 0xcbf2_9ce4_8422_2325_u64;
        for _ in 0..1_000_000 {
            h ^= r.standard_normal().to_bits();
            h = h.wrapping_mul(0x100_0000_01b3);
        }
        assert_eq!(h, 0x260a_e797_a520_9737);
    }

    #[test]
    fn batched_normals_are_single_draws_bit_for_bit() {
        for seed in [0, 1, 42, u64::MAX] {
            let mut single = Rng::new(seed);
            let mut batched = Rng::new(seed);
            for _ in 0..2_000 {
                for z in batched.standard_normals() {
                    assert_eq!(z.to_bits(), single.standard_normal().to_bits());
                }
                assert_eq!(batched, single, "stream position");
            }
        }
    }

    #[cfg(all(feature = "std", target_arch = "x86_64"))]
    #[test]
    fn avx2_lanes_are_the_baseline_bit_for_bit() {
        if !std::is_x86_feature_detected!("avx2") {
            return; // nothing to compare on this processor
        }
        let mut r = Rng::new(9);
        for _ in 0..20_000 {
            let mut u1 = [0.0; NORMAL_BATCH];
            let mut u2 = [0.0; NORMAL_BATCH];
            for (a, b) in u1.iter_mut().zip(u2.iter_mut()) {
                *a = 1.0 - r.uniform();
                *b = r.uniform();
            }
            // SAFETY: AVX2 is present, checked above.
            let fast = unsafe { box_muller_avx2(&u1, &u2) };
            let base = box_muller(&u1, &u2);
            assert_eq!(fast.map(f64::to_bits), base.map(f64::to_bits));
        }
    }

    #[test]
    fn moments_are_right() {
        let mut r = Rng::new(7);
        let n = 200_000;
        let (mut s, mut s2, mut u) = (0.0, 0.0, 0.0);
        for _ in 0..n {
            let x = r.normal(1.0, 2.0);
            s += x;
            s2 += x * x;
            u += r.uniform();
        }
        let mean = s / n as f64;
        let var = s2 / n as f64 - mean * mean;
        assert!((mean - 1.0).abs() < 0.02, "mean {mean}");
        assert!((var - 4.0).abs() < 0.08, "var {var}");
        assert!((u / n as f64 - 0.5).abs() < 0.005);
    }
}
