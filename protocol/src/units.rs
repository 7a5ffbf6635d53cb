//! Fixed-point field types: how SI quantities become the few bytes a radio frame can carry.
//!
//! Every type here holds the integer *code* that goes on the wire, and only a valid code: the
//! constructors check the range, and deserialization goes through the same check,
//! so a decoded message can never hold an out-of-range value. Conversions to SI are exact
//! functions of the code, so a sender and its receivers agree bit for bit on the decoded value.
//!
//! | type | wire | range | resolution |
//! | --- | --- | --- | --- |
//! | [`Coord`] | zigzag varint, ≤ 3 bytes | ±1048.575 m | 1 mm |
//! | [`Length`] | varint, ≤ 3 bytes | 0 to 2097.151 m | 1 mm |
//! | [`Angle`] | zigzag varint, ≤ 2 bytes | [-π, π] | 1 mrad |
//! | [`Speed`] | zigzag varint, ≤ 2 bytes | ±8.191 m/s | 1 mm/s |
//! | [`Validity`] | 1 byte | q in (0, 1) | 1/256 |
//! | [`Alpha`] | 1 byte | α in (-1, 1) | 1/128 |
//! | [`Sigma`] | 1 byte | 1 mm to 62.9 m, log scale | 4.4 % (2^(1/16)) |
//! | [`Correlation`] | 1 byte | ρ in [-1, 1] | 1/127 |
//! | [`Gain`] | varint, ≤ 2 bytes | ε in [0.001, 1.999] | 0.001 |
//! | [`Radius`] | 1 byte | 0 to 2.55 m, rounds up | 1 cm |
//! | [`TopSpeed`] | 1 byte | 0 to 5.10 m/s, rounds up | 2 cm/s |
//! | [`Slot`], [`Period`] | 4 bytes, little-endian | 0 to 2³² - 1 | 1 |

use core::fmt;
use serde::{Deserialize, Serialize};

/// A value that has no code in its wire type: out of range, NaN or infinite.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct OutOfRange {
    /// Which quantity was out of range.
    pub quantity: &'static str,
}

impl fmt::Display for OutOfRange {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} is out of range, NaN or infinite", self.quantity)
    }
}

impl core::error::Error for OutOfRange {}

// Every fixed-point constructor's core: one copy, not one a field (encoding is not a hot loop).
#[inline(never)]
fn round_to_i32(v: f32, limit: i32, quantity: &'static str) -> Result<i32, OutOfRange> {
    let r = libm::roundf(v);
    // `limit` is far below 2^24, so the f32 comparison is exact.
    if r.is_finite() && r >= -(limit as f32) && r <= limit as f32 {
        Ok(r as i32)
    } else {
        Err(OutOfRange { quantity })
    }
}

macro_rules! checked_code {
    ($(#[$m:meta])* $name:ident($int:ty), $range:expr, $what:literal) => {
        $(#[$m])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize)]
        pub struct $name($int);

        impl $name {
            /// The smallest and largest valid codes.
            pub const CODES: core::ops::RangeInclusive<$int> = $range;

            /// From a raw wire code, checked.
            ///
            /// # Errors
            /// [`OutOfRange`] if the code is outside [`Self::CODES`].
            pub const fn from_code(code: $int) -> Result<Self, OutOfRange> {
                if code >= *Self::CODES.start() && code <= *Self::CODES.end() {
                    Ok(Self(code))
                } else {
                    Err(OutOfRange { quantity: $what })
                }
            }

            /// The raw wire code.
            pub const fn code(self) -> $int {
                self.0
            }
        }

        // Decoding goes through the same range check as construction.
        impl<'de> Deserialize<'de> for $name {
            fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
                let code = <$int>::deserialize(d)?;
                Self::from_code(code).map_err(serde::de::Error::custom)
            }
        }
    };
}

/// Largest coordinate magnitude in millimetres: zigzag(±2²⁰) fits a 3-byte varint.
pub const COORD_MAX_MM: i32 = (1 << 20) - 1;

checked_code!(
    /// A position coordinate, in millimetres (±1048.575 m).
    Coord(i32), -COORD_MAX_MM..=COORD_MAX_MM, "coordinate"
);

impl Coord {
    /// The origin.
    pub const ZERO: Self = Self(0);

    /// Rounds metres to the nearest millimetre.
    ///
    /// # Errors
    /// [`OutOfRange`] beyond ±1048.575 m, or for NaN and infinity.
    pub fn from_m(m: f32) -> Result<Self, OutOfRange> {
        round_to_i32(m * 1000.0, COORD_MAX_MM, "coordinate").map(Self)
    }

    /// Metres.
    pub fn m(self) -> f32 {
        self.0 as f32 / 1000.0
    }
}

checked_code!(
    /// A non-negative length, in millimetres (0 to 2097.151 m): formation scale, passage width.
    Length(u32), 0..=(1 << 21) - 1, "length"
);

impl Length {
    /// Rounds metres to the nearest millimetre.
    ///
    /// # Errors
    /// [`OutOfRange`] below 0 or beyond 2097.151 m, or for NaN and infinity.
    pub fn from_m(m: f32) -> Result<Self, OutOfRange> {
        let code = round_to_i32(m * 1000.0, (1 << 21) - 1, "length")?;
        u32::try_from(code)
            .map(Self)
            .map_err(|_| OutOfRange { quantity: "length" })
    }

    /// Metres.
    pub fn m(self) -> f32 {
        self.0 as f32 / 1000.0
    }
}

/// π in milliradians, rounded: the largest [`Angle`] code.
pub const PI_MRAD: i16 = 3142;

checked_code!(
    /// A heading in milliradians, in [-3142, 3142] (θ counter-clockwise from +x, REP-103).
    Angle(i16), -PI_MRAD..=PI_MRAD, "angle"
);

impl Angle {
    /// Zero heading (+x).
    pub const ZERO: Self = Self(0);

    /// Wraps any finite angle into [-π, π) and rounds to the nearest milliradian.
    ///
    /// # Errors
    /// [`OutOfRange`] for NaN and infinity.
    pub fn from_rad(rad: f32) -> Result<Self, OutOfRange> {
        if !rad.is_finite() {
            return Err(OutOfRange { quantity: "angle" });
        }
        let tau = core::f32::consts::TAU;
        let wrapped = rad - tau * libm::floorf((rad + core::f32::consts::PI) / tau);
        let code = round_to_i32(wrapped * 1000.0, 4000, "angle")?;
        // Rounding can land on ±3142 (π = 3141.59 mrad) or, after wrapping, just outside.
        Ok(Self(code.clamp(-(PI_MRAD as i32), PI_MRAD as i32) as i16))
    }

    /// Radians.
    pub fn rad(self) -> f32 {
        self.0 as f32 / 1000.0
    }
}

/// Largest speed magnitude in mm/s: zigzag(±2¹³) fits a 2-byte varint.
pub const SPEED_MAX_MM_S: i16 = (1 << 13) - 1;

checked_code!(
    /// A velocity component, in mm/s (±8.191 m/s).
    Speed(i16), -SPEED_MAX_MM_S..=SPEED_MAX_MM_S, "speed"
);

impl Speed {
    /// Standing still.
    pub const ZERO: Self = Self(0);

    /// Rounds m/s to the nearest mm/s, saturating at ±8.191 m/s (a beacon reports "at least this fast").
    ///
    /// # Errors
    /// [`OutOfRange`] for NaN and infinity.
    pub fn from_m_s(v: f32) -> Result<Self, OutOfRange> {
        if !v.is_finite() {
            return Err(OutOfRange { quantity: "speed" });
        }
        let max = SPEED_MAX_MM_S as f32;
        Ok(Self(libm::roundf((v * 1000.0).clamp(-max, max)) as i16))
    }

    /// Metres per second.
    pub fn m_s(self) -> f32 {
        self.0 as f32 / 1000.0
    }
}

/// Landmark-recognition validity q in (0, 1) (Definition 1 of the paper), as `q = (code + ½) / 256`.
///
/// Every one of the 256 codes is a valid q, strictly inside (0, 1) as the paper requires.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct Validity(u8);

impl Validity {
    /// From q, which must lie in (0, 1); rounds to the code whose value is nearest.
    ///
    /// # Errors
    /// [`OutOfRange`] if q is not strictly inside (0, 1), or NaN.
    pub fn from_q(q: f32) -> Result<Self, OutOfRange> {
        if q > 0.0 && q < 1.0 {
            Ok(Self(libm::floorf(q * 256.0).clamp(0.0, 255.0) as u8))
        } else {
            Err(OutOfRange {
                quantity: "validity",
            })
        }
    }

    /// From the raw code; every code is valid.
    pub const fn from_code(code: u8) -> Self {
        Self(code)
    }

    /// The raw wire code.
    pub const fn code(self) -> u8 {
        self.0
    }

    /// q, in (0, 1).
    pub fn q(self) -> f32 {
        (self.0 as f32 + 0.5) / 256.0
    }
}

checked_code!(
    /// The heterogeneous factor α in (-1, 1) (Definition 2), as `α = code / 128`, code in [-127, 127].
    Alpha(i8), -127..=127, "alpha"
);

impl Alpha {
    /// α = 0: the operator of Definition 2 is the identity.
    pub const ZERO: Self = Self(0);

    /// From α, which must lie in (-1, 1); rounds to the nearest 1/128.
    ///
    /// # Errors
    /// [`OutOfRange`] if α is not strictly inside (-1, 1), or NaN.
    pub fn from_alpha(alpha: f32) -> Result<Self, OutOfRange> {
        if alpha > -1.0 && alpha < 1.0 {
            Ok(Self(libm::roundf(alpha * 128.0).clamp(-127.0, 127.0) as i8))
        } else {
            Err(OutOfRange { quantity: "alpha" })
        }
    }

    /// α.
    pub fn alpha(self) -> f32 {
        self.0 as f32 / 128.0
    }
}

/// 2^(k/16) for k in 0..16: the mantissas of the [`Sigma`] log scale, so that neither encoding
/// nor decoding needs `exp2f`/`log2f` (which `libm` computes in f64, software-emulated on a
/// Cortex-M4F).
const SIGMA_STEPS: [f32; 16] = [
    1.0,
    1.0442738,
    1.0905077,
    1.1387886,
    1.1892071,
    1.2418578,
    1.2968396,
    1.3542555,
    core::f32::consts::SQRT_2,
    1.4768261,
    1.5422108,
    1.6104903,
    1.6817928,
    1.7562522,
    1.8340081,
    1.9152066,
];

/// A standard deviation on a log scale: `σ = 1 mm · 2^(code/16)`, from 1 mm to 62.9 m.
///
/// Encoding rounds *up* to the next code, so a quantized uncertainty is never smaller than the
/// true one (a receiver must not trust a teammate more than the teammate trusts itself). Values
/// beyond the top code saturate there: 62.9 m means "unknown".
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct Sigma(u8);

impl Sigma {
    /// The largest σ: about 62.9 m, read as "position unknown".
    pub const UNKNOWN: Self = Self(255);

    /// From a standard deviation in metres, rounded up to the next code.
    ///
    /// # Errors
    /// [`OutOfRange`] for negative values and NaN. +∞ saturates to [`Sigma::UNKNOWN`].
    pub fn from_m(sigma_m: f32) -> Result<Self, OutOfRange> {
        if sigma_m.is_nan() || sigma_m < 0.0 {
            return Err(OutOfRange { quantity: "sigma" });
        }
        let mm = sigma_m * 1000.0;
        if mm <= 1.0 {
            return Ok(Self(0));
        }
        // mm = 2^e · m with m in [1, 2), read off the f32 bits (mm is finite or +inf here).
        let bits = mm.to_bits();
        let exponent = ((bits >> 23) & 0xff) as i32 - 127;
        if exponent >= 16 {
            return Ok(Self::UNKNOWN);
        }
        let mantissa = f32::from_bits((bits & 0x007f_ffff) | 0x3f80_0000);
        // The first step at or above the mantissa; past the last one, the next octave.
        let step = SIGMA_STEPS
            .iter()
            .position(|&s| s >= mantissa)
            .unwrap_or(16) as i32;
        let code = exponent * 16 + step;
        Ok(Self(code.clamp(0, 255) as u8))
    }

    /// From the raw code; every code is valid.
    pub const fn from_code(code: u8) -> Self {
        Self(code)
    }

    /// The raw wire code.
    pub const fn code(self) -> u8 {
        self.0
    }

    /// σ in metres.
    pub fn m(self) -> f32 {
        let octave = (1u32 << (self.0 >> 4)) as f32;
        octave * SIGMA_STEPS[(self.0 & 0x0f) as usize] * 1e-3
    }
}

checked_code!(
    /// A correlation coefficient ρ in [-1, 1], as `ρ = code / 127`, code in [-127, 127].
    Correlation(i8), -127..=127, "correlation"
);

impl Correlation {
    /// No correlation.
    pub const ZERO: Self = Self(0);

    /// From ρ, clamped to ±126/127 so that the covariance it rebuilds stays positive definite.
    ///
    /// # Errors
    /// [`OutOfRange`] for NaN and infinity.
    pub fn from_rho(rho: f32) -> Result<Self, OutOfRange> {
        if !rho.is_finite() {
            return Err(OutOfRange {
                quantity: "correlation",
            });
        }
        Ok(Self(libm::roundf(rho * 127.0).clamp(-126.0, 126.0) as i8))
    }

    /// ρ.
    pub fn rho(self) -> f32 {
        self.0 as f32 / 127.0
    }
}

checked_code!(
    /// The formation protocol's feedback gain ε in (0, 2) (Theorem 1), in thousandths: 1 to 1999.
    Gain(u16), 1..=1999, "gain"
);

impl Gain {
    /// Rounds ε to the nearest thousandth.
    ///
    /// # Errors
    /// [`OutOfRange`] unless 0.001 ≤ ε ≤ 1.999 after rounding (Theorem 1 needs 0 < ε < 2).
    pub fn from_epsilon(epsilon: f32) -> Result<Self, OutOfRange> {
        let code = round_to_i32(epsilon * 1000.0, 1999, "gain")?;
        u16::try_from(code)
            .map_err(|_| OutOfRange { quantity: "gain" })
            .and_then(Self::from_code)
    }

    /// ε.
    pub fn epsilon(self) -> f32 {
        self.0 as f32 / 1000.0
    }
}

/// `v / step` rounded up to a whole code in `0..=255`: the one-byte body measures, which a
/// teammate must never under-estimate (a robot smaller or slower than it is would be passed too
/// close).
#[inline(never)]
fn ceil_code(v: f32, step: f32, quantity: &'static str) -> Result<u8, OutOfRange> {
    // Within a part in a million of a code counts as that code (0.35 m is 35 cm, not 36): the
    // quotient's own rounding error is about a tenth of that.
    let c = libm::ceilf(v / step * (1.0 - 1e-6));
    if v.is_finite() && v >= 0.0 && c <= 255.0 {
        Ok(c.max(0.0) as u8)
    } else {
        Err(OutOfRange { quantity })
    }
}

/// A body's radius, the disc that contains its footprint, in centimetres (0 to 2.55 m).
///
/// Encoding rounds *up*, so that teammates keep at least the true clearance.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct Radius(u8);

impl Radius {
    /// From metres, rounded up to the next centimetre.
    ///
    /// # Errors
    /// [`OutOfRange`] for negative values, NaN, infinity and radii over 2.55 m.
    pub fn from_m(m: f32) -> Result<Self, OutOfRange> {
        ceil_code(m, 0.01, "radius").map(Self)
    }

    /// From the raw code (centimetres); every code is valid.
    pub const fn from_code(code: u8) -> Self {
        Self(code)
    }

    /// The raw wire code.
    pub const fn code(self) -> u8 {
        self.0
    }

    /// The radius in metres (a division, so that a whole number of centimetres is the nearest
    /// f32 to its decimal value, as the sender wrote it).
    pub fn m(self) -> f32 {
        self.0 as f32 / 100.0
    }
}

/// A body's top speed over ground, in steps of 2 cm/s (0 to 5.10 m/s).
///
/// Encoding rounds *up*: a receiver that bounds how far a teammate can have moved must not
/// bound it too tightly.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct TopSpeed(u8);

impl TopSpeed {
    /// From m/s, rounded up to the next 2 cm/s.
    ///
    /// # Errors
    /// [`OutOfRange`] for negative values, NaN, infinity and speeds over 5.10 m/s.
    pub fn from_m_s(v: f32) -> Result<Self, OutOfRange> {
        ceil_code(v, 0.02, "top speed").map(Self)
    }

    /// From the raw code (units of 2 cm/s); every code is valid.
    pub const fn from_code(code: u8) -> Self {
        Self(code)
    }

    /// The raw wire code.
    pub const fn code(self) -> u8 {
        self.0
    }

    /// The speed in m/s (a division, as for [`Radius::m`]).
    pub fn m_s(self) -> f32 {
        self.0 as f32 / 50.0
    }
}

/// A slot number of the team's round-robin schedule (eq. 17), counted from the team's epoch.
///
/// Always 4 bytes on the wire: slot numbers grow past the sizes where a varint saves anything.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct Slot(#[serde(with = "postcard::fixint::le")] pub u32);

/// Slots in one key epoch: every frame's MAC key is derived for `slot / EPOCH_SLOTS`
/// ([`crate::auth::epoch_key`]).
pub const EPOCH_SLOTS: u32 = 1 << 16;

impl Slot {
    /// The key epoch this slot falls in.
    pub const fn epoch(self) -> u32 {
        self.0 / EPOCH_SLOTS
    }
}

/// A period number (Definition 4: every robot has had its slot once), counted from the team's epoch.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct Period(#[serde(with = "postcard::fixint::le")] pub u32);

/// A robot's radio address. Independent robots have fixed ids; dependent robots, which carry no
/// label of their own, claim one ([`crate::SlotClaim`]) and send as [`RobotId::UNASSIGNED`] until then.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct RobotId(pub u8);

impl RobotId {
    /// The sender id of a robot that has not claimed a slot yet.
    pub const UNASSIGNED: Self = Self(u8::MAX);

    /// The id as an index into per-robot tables.
    pub const fn index(self) -> usize {
        self.0 as usize
    }
}

impl fmt::Display for RobotId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if *self == Self::UNASSIGNED {
            f.write_str("R?")
        } else {
            write!(f, "R{}", self.0)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn coord_round_trips_to_the_millimetre() {
        let c = Coord::from_m(-12.3456).unwrap();
        assert_eq!(c.code(), -12346);
        assert!(Coord::from_m(1048.576).is_err());
        assert!(Coord::from_m(f32::NAN).is_err());
        assert_eq!(Coord::from_m(1048.575).unwrap().code(), COORD_MAX_MM);
    }

    #[test]
    fn angle_wraps_into_minus_pi_pi() {
        // [-π, π): +π wraps to -π, the same heading.
        assert_eq!(
            Angle::from_rad(core::f32::consts::PI).unwrap().code(),
            -3142
        );
        assert_eq!(Angle::from_code(-1571).unwrap().rad(), -1.571);
        assert_eq!(
            Angle::from_rad(-core::f32::consts::PI).unwrap().code(),
            -3142
        );
        assert_eq!(
            Angle::from_rad(3.0 * core::f32::consts::PI / 2.0)
                .unwrap()
                .code(),
            -1571
        );
        assert_eq!(
            Angle::from_rad(100.0).unwrap(),
            Angle::from_rad(100.0 - 16.0 * core::f32::consts::PI).unwrap()
        );
        assert!(Angle::from_rad(f32::INFINITY).is_err());
    }

    #[test]
    fn validity_is_strictly_inside_zero_one() {
        assert!(Validity::from_code(0).q() > 0.0);
        assert!(Validity::from_code(255).q() < 1.0);
        assert!(Validity::from_q(0.0).is_err());
        assert!(Validity::from_q(1.0).is_err());
        let q = Validity::from_q(0.8).unwrap().q();
        assert!((q - 0.8).abs() <= 0.5 / 256.0 + 1e-6);
    }

    #[test]
    fn sigma_rounds_up_and_never_shrinks() {
        for i in 1..4000 {
            let s = i as f32 * 0.0173;
            if s > Sigma::UNKNOWN.m() {
                break; // saturates, as documented
            }
            let code = Sigma::from_m(s).unwrap();
            assert!(code.m() >= s * (1.0 - 1e-6), "{s} -> {}", code.m());
            if code.code() > 0 {
                let below = Sigma::from_code(code.code() - 1).m();
                assert!(below < s * (1.0 + 1e-6), "{s}: code not minimal");
            }
        }
        assert_eq!(Sigma::from_m(0.0).unwrap().code(), 0);
        assert_eq!(Sigma::from_m(1.0e9).unwrap(), Sigma::UNKNOWN);
        assert_eq!(Sigma::from_m(f32::INFINITY).unwrap(), Sigma::UNKNOWN);
        assert!(Sigma::from_m(-1.0).is_err());
        assert!((Sigma::from_code(16).m() - 0.002).abs() < 1e-9);
    }

    #[test]
    fn sigma_steps_are_powers_of_two_sixteenths() {
        for (k, s) in SIGMA_STEPS.iter().enumerate() {
            let exact = libm::exp2(k as f64 / 16.0) as f32;
            assert!((s - exact).abs() < 1e-6, "step {k}");
        }
    }

    #[test]
    fn radius_and_top_speed_round_up_and_refuse_nonsense() {
        for i in 0..=2550 {
            let m = i as f32 * 0.001;
            let r = Radius::from_m(m).unwrap();
            assert!(r.m() >= m * (1.0 - 2e-6), "{m} -> {}", r.m());
            assert!(r.m() < m + 0.01 + 1e-6, "{m}: code not minimal");
            let v = TopSpeed::from_m_s(2.0 * m).unwrap();
            assert!(v.m_s() >= 2.0 * m * (1.0 - 2e-6) && v.m_s() < 2.0 * m + 0.02 + 1e-6);
        }
        assert_eq!(Radius::from_m(0.35).unwrap().code(), 35);
        assert_eq!(TopSpeed::from_m_s(0.5).unwrap().code(), 25);
        for bad in [-0.01, f32::NAN, f32::INFINITY, 2.56] {
            assert!(Radius::from_m(bad).is_err(), "{bad}");
            assert!(TopSpeed::from_m_s(2.0 * bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn gain_is_inside_theorem_1() {
        assert_eq!(Gain::from_epsilon(0.25).unwrap().code(), 250);
        assert!(Gain::from_epsilon(0.0).is_err());
        assert!(Gain::from_epsilon(2.0).is_err());
        assert!(Gain::from_epsilon(-0.5).is_err());
        assert!(Gain::from_code(2000).is_err());
    }

    #[test]
    fn alpha_rejects_its_open_bounds() {
        assert!(Alpha::from_alpha(1.0).is_err());
        assert!(Alpha::from_alpha(-1.0).is_err());
        assert_eq!(Alpha::from_alpha(0.999).unwrap().code(), 127);
        assert!(Alpha::from_code(-128).is_err());
    }
}
