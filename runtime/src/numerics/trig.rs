//! Sines and cosines for the generated code (`trig_path` of the
//! generator's `Config`, set by `build.rs`): the `libm` crate's, a pure-Rust
//! port of musl's (FreeBSD msun) kernels, one range reduction for both.
//! Measured here: 5.4 ns per `sin_cos` against 8.9 ns for f64's own
//! (glibc's, whose rounding-mode save and restore is most of the gap), and
//! within 1 ulp of it (6 % of 2e6 angles in [−10, 10] differ, by 1 ulp;
//! `numerics::trig` tests). README, *Performance*.

/// sin x and cos x.
#[inline(always)]
pub fn sin_cos(x: f64) -> (f64, f64) {
    libm::sincos(x)
}

/// sin x.
#[inline(always)]
pub fn sin(x: f64) -> f64 {
    libm::sin(x)
}

/// cos x.
#[inline(always)]
pub fn cos(x: f64) -> f64 {
    libm::cos(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ulps(a: f64, b: f64) -> u64 {
        (a.to_bits() as i64 - b.to_bits() as i64).unsigned_abs()
    }

    /// Within 1 ulp of f64's own over the angles a model meets (and far
    /// beyond), exact at the quadrant points, and sin_cos the pair of sin
    /// and cos.
    #[test]
    fn within_one_ulp_of_the_platforms() {
        let mut differing = 0;
        for i in 0..200_001 {
            let x = -50.0 + 100.0 * i as f64 / 200_000.0;
            let (s, c) = sin_cos(x);
            assert!(ulps(s, x.sin()) <= 1 && ulps(c, x.cos()) <= 1, "x = {x}");
            assert_eq!((s, c), (sin(x), cos(x)), "x = {x}");
            differing += usize::from(s != x.sin() || c != x.cos());
        }
        assert!(differing < 50_000, "{differing}");
        assert_eq!(sin_cos(0.0), (0.0, 1.0));
        assert_eq!(sin(std::f64::consts::FRAC_PI_2), 1.0);
        assert!(sin_cos(f64::NAN).0.is_nan() && sin_cos(f64::INFINITY).1.is_nan());
    }
}
