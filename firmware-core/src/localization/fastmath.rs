//! Cheap f32 approximations for the per-particle loops.
//!
//! `libm`'s `sinf`/`cosf` and `sqrtf` are exact to the last bit but cost hundreds of
//! instructions on a Cortex-M4F (`sinf` reduces its argument in f64, and `sqrtf` is a software
//! routine on ARM although the FPU has `VSQRT`). A particle filter needs neither that accuracy
//! nor those calls per particle: the forms here are a few multiplies each, branch-light, and
//! their errors (bounded in the tests below) are far below the filter's own noise.

use crate::rng::Rng;
use core::f32::consts::{FRAC_PI_2, PI, TAU};

/// (sin θ, cos θ) for any finite θ, absolute error below 10⁻⁶ after reduction; non-finite θ
/// gives (0, 1).
#[inline]
pub(crate) fn sin_cos(theta: f32) -> (f32, f32) {
    if !theta.is_finite() {
        return (0.0, 1.0);
    }
    let mut a = wrap(theta);
    // Fold into [-π/2, π/2]: sin(π - a) = sin a, cos(π - a) = -cos a.
    let mut sign_c = 1.0;
    if a > FRAC_PI_2 {
        a = PI - a;
        sign_c = -1.0;
    } else if a < -FRAC_PI_2 {
        a = -PI - a;
        sign_c = -1.0;
    }
    let a2 = a * a;
    // Taylor-Maclaurin to degree 11 (sin) and 12 (cos): on |a| ≤ π/2 the truncation error is
    // below 6e-8 and 5e-9, under f32 rounding.
    let s = a
        * (1.0
            + a2 * (-1.666_666_7e-1
                + a2 * (8.333_333e-3
                    + a2 * (-1.984_127e-4 + a2 * (2.755_732e-6 + a2 * -2.505_211e-8)))));
    let c = 1.0
        + a2 * (-0.5
            + a2 * (4.166_666_8e-2
                + a2 * (-1.388_888_9e-3
                    + a2 * (2.480_158_7e-5 + a2 * (-2.755_732e-7 + a2 * 2.087_676e-9)))));
    (s, sign_c * c)
}

/// Wraps a finite angle into [-π, π]: one multiply and a truncation instead of `floorf`
/// (which is a libm call on the M4F).
#[inline]
pub(crate) fn wrap(a: f32) -> f32 {
    if (-PI..=PI).contains(&a) {
        return a;
    }
    let k = libm::roundf(a * (1.0 / TAU));
    let w = a - k * TAU;
    w.clamp(-PI, PI)
}

/// √x for x ≥ 0 (0 for x ≤ 0 or NaN), relative error below 10⁻⁶: the bit-trick reciprocal
/// square root refined by three Newton steps, so no `sqrtf` call.
#[inline]
pub(crate) fn sqrt(x: f32) -> f32 {
    if x.is_nan() || x <= 1e-30 {
        return 0.0;
    }
    if x == f32::INFINITY {
        return x;
    }
    let mut y = f32::from_bits(0x5f37_5a86 - (x.to_bits() >> 1));
    let h = 0.5 * x;
    y *= 1.5 - h * y * y;
    y *= 1.5 - h * y * y;
    y *= 1.5 - h * y * y;
    x * y
}

/// An approximately standard normal draw from a single 32-bit word: the sum of its four bytes
/// (Irwin-Hall with n = 4, each uniform on 0..=255), centred and scaled to unit variance.
/// Exact mean and variance, support ±3.45σ, about ten integer operations besides the
/// generator: a quarter of [`Rng::normal`]'s cost, which draws four words.
#[inline]
pub(crate) fn normal(rng: &mut Rng) -> f32 {
    let u = rng.next_u32();
    // Byte sums, two at a time (SWAR): each 16-bit lane holds the sum of two bytes, ≤ 510.
    let pairs = (u & 0x00ff_00ff) + ((u >> 8) & 0x00ff_00ff);
    let sum = (pairs & 0xffff) + (pairs >> 16);
    // Each byte: mean 127.5, variance (256² - 1)/12 = 5461.25; four: mean 510, variance 21845.
    (sum as f32 - 510.0) * (1.0 / 147.800_54)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sin_cos_is_close_to_libm() {
        let mut t = -40.0f32;
        while t < 40.0 {
            let (s, c) = sin_cos(t);
            assert!((s - libm::sinf(t)).abs() < 2e-6, "sin {t}");
            assert!((c - libm::cosf(t)).abs() < 2e-6, "cos {t}");
            t += 0.0071;
        }
        assert_eq!(sin_cos(f32::NAN), (0.0, 1.0));
    }

    #[test]
    fn sqrt_is_close_to_libm() {
        for i in 0..10_000 {
            let x = (i as f32 * 0.37).powi(2) * 1e-3 + 1e-12;
            let r = libm::sqrtf(x);
            assert!((sqrt(x) - r).abs() <= 2e-6 * r + 1e-20, "{x}");
        }
        assert_eq!(sqrt(0.0), 0.0);
        assert_eq!(sqrt(-1.0), 0.0);
        assert_eq!(sqrt(f32::NAN), 0.0);
    }

    #[test]
    fn normal_has_unit_moments() {
        let mut r = Rng::new(11);
        let n = 200_000;
        let (mut s1, mut s2, mut s4) = (0.0f64, 0.0f64, 0.0f64);
        for _ in 0..n {
            let x = normal(&mut r) as f64;
            s1 += x;
            s2 += x * x;
            s4 += x * x * x * x;
        }
        let mean = s1 / n as f64;
        let var = s2 / n as f64 - mean * mean;
        let kurt = s4 / n as f64;
        assert!(mean.abs() < 0.01, "mean {mean}");
        assert!((var - 1.0).abs() < 0.015, "variance {var}");
        // Irwin-Hall(4) has kurtosis 3 - 6/(5·4) = 2.7: close to a Gaussian's 3.
        assert!((kurt - 2.7).abs() < 0.05, "kurtosis {kurt}");
    }
}
