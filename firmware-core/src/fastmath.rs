//! Fast f32 math for the hot paths, one module for the whole firmware.
//!
//! On a Cortex-M4F, `libm`'s f32 functions are not what their names suggest: `sinf`/`cosf`
//! reduce and evaluate in f64, which the single-precision FPU emulates in software, `sqrtf` is an integer routine although the FPU
//! has `VSQRT.F32`, `roundf` and `floorf` are bit manipulations that LTO inlines by the dozen, and
//! `f32::max`/`f32::min` become calls of `fmaxf`/`fminf` (FPv4 has no `VMAXNM`). The functions
//! here are what the firmware uses instead; each states its error bound, and the tests below
//! check it (against f64, or bit for bit against `libm`). What each costs on a Cortex-M4F, and
//! what libm's costs, `firmware-mcu/check.py` counts under QEMU and pins in
//! `firmware-mcu/expected/budget.json` (its README's fastmath table).
//!
//! | function | instead of | error |
//! | --- | --- | --- |
//! | [`sin_cos`] | `sinf`, `cosf` | ≤ 3·10⁻⁷ absolute for \|x\| ≤ 10³, ≤ 10⁻⁶ for \|x\| ≤ 10⁴ |
//! | [`sqrt`] | `sqrtf` | exact (IEEE, correctly rounded): `VSQRT.F32` on an FPU, `libm` elsewhere |
//! | [`round`] | `roundf` | exact: the same bits as `roundf` for every input |
//! | [`wrap`] | `libm::floorf` arithmetic | the firmware's one angle wrap: into [−π, π]; a − 2πk to within \|a\|·2·10⁻⁷ |
//! | [`atan2`] | — | `libm::atan2f` itself: pure f32 |
//! | [`max`], [`min`] | `f32::max`, `f32::min` | exact for numbers; NaN handling differs (documented) |
//! | [`normal`] | [`Rng::normal`] | unit variance, Irwin-Hall(4) shape, a quarter of the cost |
//! | [`i64_to_f32`] | `x as f32` | exact: the same bits |

use crate::rng::Rng;
use core::f32::consts::{PI, TAU};

/// (sin x, cos x) in f32 arithmetic: three-part Cody-Waite reduction to [−π/4, π/4] and the
/// minimax polynomials of Cephes' `sinf`/`cosf`. Absolute error below 3·10⁻⁷ for |x| ≤ 10³ and
/// 10⁻⁶ for |x| ≤ 10⁴ (the reduction loses bits as |x| grows); |x| above 10⁵ is first wrapped
/// into [−π, π]. Non-finite x gives (0, 1).
///
/// Not inlined (it has about a hundred callers, and a copy at each costs flash); the
/// per-particle loop inlines its own copy (`wrap_sin_cos_inline`).
#[inline(never)]
pub fn sin_cos(x: f32) -> (f32, f32) {
    // One test for the rare cases: large, infinite or NaN (NaN fails every comparison).
    let small = x.abs() <= 1.0e5;
    if !small {
        return sin_cos_outside(x);
    }
    sin_cos_small(x)
}

/// [`wrap`] of `a`, and [`sin_cos`] of that, inlined: for the loops that turn every particle.
/// An angle already in [−π, π] needs neither the wrap nor [`sin_cos`]'s test for large
/// arguments, so the common case takes one comparison for both.
#[inline(always)]
pub(crate) fn wrap_sin_cos_inline(a: f32) -> (f32, (f32, f32)) {
    if (-PI..=PI).contains(&a) {
        return (a, sin_cos_small(a));
    }
    wrap_sin_cos_outside(a)
}

#[cold]
#[inline(never)]
fn wrap_sin_cos_outside(a: f32) -> (f32, (f32, f32)) {
    let w = wrap(a);
    (w, sin_cos(w))
}

/// The reduction and polynomials of [`sin_cos`], for |x| ≤ 10⁵.
#[inline(always)]
fn sin_cos_small(x: f32) -> (f32, f32) {
    const TWO_OVER_PI: f32 = core::f32::consts::FRAC_2_PI;
    // π/2 in three parts, the first two short enough that j times them is exact (Cephes).
    const DP1: f32 = 1.570_312_5;
    const DP2: f32 = 4.837_513e-4;
    const DP3: f32 = 7.549_79e-8;
    // |x| ≤ 10⁵: the nearest integer j to x·2/π fits an i32 (halves away from zero: at a tie
    // either neighbour keeps |r| within the polynomials' range).
    let q = x * TWO_OVER_PI;
    let j = (q + if q < 0.0 { -0.5 } else { 0.5 }) as i32;
    let jf = j as f32;
    let r = ((x - jf * DP1) - jf * DP2) - jf * DP3;
    let z = r * r;
    let s = r + r * z * (-1.666_665_5e-1 + z * (8.332_161e-3 + z * -1.951_529_6e-4));
    let c = 1.0 - 0.5 * z + z * z * (4.166_664_6e-2 + z * (-1.388_731_6e-3 + z * 2.443_315_7e-5));
    // The quadrant, j mod 4: an odd one swaps sine and cosine, the upper two negate both.
    let (s, c) = if j & 1 == 0 { (s, c) } else { (c, -s) };
    if j & 2 == 0 { (s, c) } else { (-s, -c) }
}

#[cold]
#[inline(never)]
fn sin_cos_outside(x: f32) -> (f32, f32) {
    if x.is_finite() {
        sin_cos(wrap(x))
    } else {
        (0.0, 1.0)
    }
}

/// √x, exact (IEEE 754, correctly rounded): NaN for negative x or NaN, as `libm::sqrtf`. On a
/// Cortex-M4F (any ARM target with a hard-float FPU) it is the FPU's `VSQRT.F32`, one
/// instruction; elsewhere `libm::sqrtf`, which gives the same bits.
///
/// Out of line: inlined, its operand's trip through the fixed register s15 costs moves and
/// spills at each of its many call sites, more flash than the calls (check.py's `flash_bytes`)
/// and no fewer instructions a step. Loops over particles take [`sqrt_inline`].
#[inline(never)]
pub fn sqrt(x: f32) -> f32 {
    sqrt_inline(x)
}

/// [`sqrt`] inlined, for the loops over every particle, where a call per particle costs more
/// than the copy (check.py's `filter_update_range_only`).
#[inline(always)]
pub fn sqrt_inline(x: f32) -> f32 {
    #[cfg(all(target_arch = "arm", target_abi = "eabihf"))]
    {
        vsqrt(x)
    }
    #[cfg(not(all(target_arch = "arm", target_abi = "eabihf")))]
    {
        libm::sqrtf(x)
    }
}

/// `VSQRT.F32` (the `sreg` register class needs the double-precision `vfp2` feature, which an
/// M4F lacks, so the operand goes through a fixed register).
#[cfg(all(target_arch = "arm", target_abi = "eabihf"))]
#[inline]
#[allow(unsafe_code)]
fn vsqrt(x: f32) -> f32 {
    let bits: u32;
    // SAFETY: three register-only instructions, no memory access, no flags: moves x into s15
    // (declared clobbered), takes its square root there, and moves it back.
    unsafe {
        core::arch::asm!(
            "vmov s15, {x}",
            "vsqrt.f32 s15, s15",
            "vmov {r}, s15",
            x = in(reg) x.to_bits(),
            r = out(reg) bits,
            out("s15") _,
            options(pure, nomem, nostack, preserves_flags),
        );
    }
    f32::from_bits(bits)
}

/// `x as f32`, the same bits (both round the integer to nearest, ties to even): on a Cortex-M4F
/// an x that fits an i32 goes through the FPU's `VCVT.F32.S32`, one instruction, where an i64's
/// conversion is a software routine. Out of line: a copy of the test and of both conversions at
/// every call site costs more flash than the call.
#[inline(never)]
pub fn i64_to_f32(x: i64) -> f32 {
    #[cfg(all(target_arch = "arm", target_abi = "eabihf"))]
    if let Ok(small) = i32::try_from(x) {
        return vcvt_s32(small);
    }
    x as f32
}

/// `VCVT.F32.S32`, in asm so that LLVM does not fold it back into the i64 conversion (the
/// operand goes through a fixed register, as for [`vsqrt`]).
#[cfg(all(target_arch = "arm", target_abi = "eabihf"))]
#[inline]
#[allow(unsafe_code)]
fn vcvt_s32(x: i32) -> f32 {
    let bits: u32;
    // SAFETY: three register-only instructions, no memory access, no flags: moves x into s15
    // (declared clobbered), converts it there, and moves the f32 back.
    unsafe {
        core::arch::asm!(
            "vmov s15, {x}",
            "vcvt.f32.s32 s15, s15",
            "vmov {r}, s15",
            x = in(reg) x,
            r = out(reg) bits,
            out("s15") _,
            options(pure, nomem, nostack, preserves_flags),
        );
    }
    f32::from_bits(bits)
}

/// The nearest integer, halves away from zero: the same bits as `libm::roundf` for every input
/// (NaN, infinities and |x| ≥ 2²³, already integers, come back unchanged), in a truncating
/// conversion and a compare instead of libm's bit manipulation.
#[inline]
pub fn round(x: f32) -> f32 {
    // NaN fails the comparison too.
    let fractional = x.abs() < 8_388_608.0;
    if !fractional {
        return x;
    }
    let t = x as i32 as f32; // exact truncation toward zero for |x| < 2²³
    let frac = x - t; // exact
    let r = if frac >= 0.5 {
        t + 1.0
    } else if frac <= -0.5 {
        t - 1.0
    } else {
        t
    };
    // roundf keeps the sign of zero: round(-0.3) = -0.
    if r == 0.0 { 0.0f32.copysign(x) } else { r }
}

/// A finite angle wrapped into [−π, π] by subtracting the nearest multiple of 2π (one
/// multiply and a [`round`]); NaN and infinities come back unchanged.
///
/// The test for the common case is inlined; the reduction is not (a copy at each of the
/// firmware's angle sums would cost flash for a branch rarely taken).
#[inline]
pub fn wrap(a: f32) -> f32 {
    if (-PI..=PI).contains(&a) || !a.is_finite() {
        return a;
    }
    wrap_outside(a)
}

#[inline(never)]
fn wrap_outside(a: f32) -> f32 {
    let k = round(a * (1.0 / TAU));
    (a - k * TAU).clamp(-PI, PI)
}

/// atan2(y, x) in [−π, π]: `libm::atan2f`, which is pure f32 and cheap on a Cortex-M4F
/// (`libm_atan2f` in the budget; a polynomial of our own saved little and cost accuracy), so the
/// hot paths may call it; here so that every math call of the firmware goes through one module.
#[inline]
pub fn atan2(y: f32, x: f32) -> f32 {
    libm::atan2f(y, x)
}

/// The larger of two numbers by one comparison (`f32::max` is a call of `fmaxf` on a
/// Cortex-M4F). If either is NaN, the result is `b`: put the bound second, so that a NaN value
/// gives the bound (`max(x, floor)` is `floor` for NaN x).
#[inline]
pub fn max(a: f32, b: f32) -> f32 {
    if a > b { a } else { b }
}

/// The smaller of two numbers by one comparison. If either is NaN, the result is `b`.
#[inline]
pub fn min(a: f32, b: f32) -> f32 {
    if a < b { a } else { b }
}

/// An approximately standard normal draw from a single 32-bit word: the sum of its four bytes
/// (Irwin-Hall with n = 4, each uniform on 0..=255), centred and scaled to unit variance.
/// Exact mean and variance, support ±3.45σ, about ten integer operations besides the
/// generator: a quarter of [`Rng::normal`]'s cost, which draws four words.
#[inline]
pub fn normal(rng: &mut Rng) -> f32 {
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

    /// Arguments from -range to range, denser near zero.
    fn sweep(range: f32, n: usize) -> impl Iterator<Item = f32> {
        (0..=n).map(move |i| {
            let u = i as f32 / n as f32 * 2.0 - 1.0;
            range * u * u * u.signum()
        })
    }

    #[test]
    fn sin_cos_error_is_bounded() {
        for (range, bound) in [(4.0f32, 2e-7f64), (1_000.0, 3e-7), (10_000.0, 1e-6)] {
            let mut worst = 0.0f64;
            for x in sweep(range, 400_000) {
                let (s, c) = sin_cos(x);
                let xd = x as f64;
                worst = worst
                    .max((s as f64 - xd.sin()).abs())
                    .max((c as f64 - xd.cos()).abs());
            }
            assert!(worst < bound, "|x| <= {range}: worst error {worst}");
        }
        assert_eq!(sin_cos(f32::NAN), (0.0, 1.0));
        assert_eq!(sin_cos(f32::INFINITY), (0.0, 1.0));
        let (s, c) = sin_cos(3.0e30);
        assert!(s.is_finite() && c.is_finite() && ((s * s + c * c) - 1.0).abs() < 1e-5);
    }

    #[test]
    fn sqrt_is_exact() {
        for i in 0..200_000u32 {
            let x = f32::from_bits(i.wrapping_mul(0x9e37_79b9) >> 1); // every exponent
            assert_eq!(sqrt(x).to_bits(), libm::sqrtf(x).to_bits(), "{x}");
            let y = i as f32 * 0.37;
            assert_eq!(
                sqrt(y).to_bits(),
                ((y as f64).sqrt() as f32).to_bits(),
                "{y}"
            );
        }
        assert!(sqrt(-1.0).is_nan() && sqrt(f32::NAN).is_nan());
        assert_eq!(sqrt(f32::INFINITY), f32::INFINITY);
        assert_eq!(sqrt(-0.0).to_bits(), (-0.0f32).to_bits());
    }

    #[test]
    fn round_is_roundf_bit_for_bit() {
        let special = [
            0.0,
            -0.0,
            0.5,
            -0.5,
            1.5,
            -1.5,
            2.5,
            0.499_999_97,
            -0.499_999_97,
            8_388_607.5,
            -8_388_607.5,
            8_388_608.0,
            1e30,
            -1e30,
            f32::MIN_POSITIVE,
            f32::INFINITY,
            f32::NEG_INFINITY,
        ];
        for x in special {
            assert_eq!(round(x).to_bits(), libm::roundf(x).to_bits(), "{x}");
        }
        assert!(round(f32::NAN).is_nan());
        for i in 0..400_000u32 {
            let x = f32::from_bits(i.wrapping_mul(0x9e37_79b9));
            if !x.is_nan() {
                assert_eq!(round(x).to_bits(), libm::roundf(x).to_bits(), "{x}");
            }
        }
        for x in sweep(10_000.0, 200_000) {
            assert_eq!(round(x).to_bits(), libm::roundf(x).to_bits(), "{x}");
        }
    }

    #[test]
    fn wrap_lands_in_range_and_keeps_the_angle() {
        for a in sweep(1.0e6, 200_000) {
            let w = wrap(a);
            assert!((-PI..=PI).contains(&w), "{a} -> {w}");
            let turns = (a as f64 - w as f64) / core::f64::consts::TAU;
            // A multiple of 2π, to the precision of a itself.
            let tol = (a.abs() as f64 * 2e-7 + 1e-6) / core::f64::consts::TAU;
            assert!((turns - turns.round()).abs() <= tol, "{a} -> {w}");
        }
        assert_eq!(wrap(1.0), 1.0);
        assert!(wrap(f32::NAN).is_nan());
    }

    #[test]
    fn max_and_min_are_exact_with_nan_giving_the_second() {
        assert_eq!(max(1.0, 2.0), 2.0);
        assert_eq!(max(3.0, 2.0), 3.0);
        assert_eq!(min(1.0, 2.0), 1.0);
        assert_eq!(max(f32::NAN, 0.01), 0.01);
        assert_eq!(min(f32::NAN, 5.0), 5.0);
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
