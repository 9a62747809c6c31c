//! Deterministic randomness for the plant noise and the link model.
//!
//! Why our own generator: the simulator must be bit-for-bit repeatable from a
//! seed across releases and platforms, and the shim must draw exactly the same
//! sequence as the simulator. A fixed, documented algorithm (xoshiro256++
//! seeded through splitmix64) gives that without tracking a third-party
//! crate's value-stability policy. `no_std`, no allocation, `Copy` state.
#![no_std]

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
        libm_sqrt(-2.0 * libm_ln(u1)) * libm_cos(core::f64::consts::TAU * u2)
    }

    /// Normal draw with the given mean and standard deviation.
    pub fn normal(&mut self, mean: f64, std_dev: f64) -> f64 {
        mean + std_dev * self.standard_normal()
    }
}

// `core` has no transcendental functions; these small, exact-enough versions
// keep the crate `no_std` without pulling in libm. They are used only for
// noise generation, where 1e-15 relative accuracy is far beyond what matters.

fn libm_sqrt(x: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    // Newton iterations from a bit-level initial guess converge in <6 steps.
    let mut y = f64::from_bits((x.to_bits() >> 1) + (1023u64 << 51));
    for _ in 0..6 {
        y = 0.5 * (y + x / y);
    }
    y
}

fn libm_ln(x: f64) -> f64 {
    // x = m * 2^e with m in [1, 2); ln x = e ln2 + ln m, ln m by atanh series.
    let bits = x.to_bits();
    let e = ((bits >> 52) & 0x7ff) as i64 - 1023;
    let m = f64::from_bits((bits & 0x000f_ffff_ffff_ffff) | (1023u64 << 52));
    let z = (m - 1.0) / (m + 1.0);
    let z2 = z * z;
    let mut term = z;
    let mut sum = 0.0;
    let mut k = 1.0;
    // |z| <= 1/3, so 15 terms leave an error below z^31/31 < 1e-16.
    for _ in 0..15 {
        sum += term / k;
        term *= z2;
        k += 2.0;
    }
    e as f64 * core::f64::consts::LN_2 + 2.0 * sum
}

fn libm_cos(x: f64) -> f64 {
    // Reduce to [-pi, pi], then Taylor series (converges fast there).
    let tau = core::f64::consts::TAU;
    let mut r = x - tau * ((x / tau) as i64 as f64);
    if r > core::f64::consts::PI {
        r -= tau;
    } else if r < -core::f64::consts::PI {
        r += tau;
    }
    let r2 = r * r;
    let mut term = 1.0;
    let mut sum = 1.0;
    // |r| <= pi: the 15th term is below pi^30/30! < 1e-17.
    for n in 1..15 {
        let k = (2 * n) as f64;
        term *= -r2 / ((k - 1.0) * k);
        sum += term;
    }
    sum
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;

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
        for &x in &[1e-12, 0.01, 0.5, 1.0, 1.7, 3.0, 100.0, 1e9] {
            assert!((libm_sqrt(x) - x.sqrt()).abs() <= 1e-12 * x.sqrt().max(1.0));
            assert!((libm_ln(x) - x.ln()).abs() < 1e-12, "ln {x}");
        }
        for i in -100..100 {
            let x = i as f64 * 0.173;
            assert!((libm_cos(x) - x.cos()).abs() < 1e-12, "cos {x}");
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
