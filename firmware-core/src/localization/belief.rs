//! Beliefs on the radio: what this robot broadcasts about itself ([`BeliefSummary`]) and what it
//! keeps of a teammate's broadcast ([`TeammateBelief`]) to use that teammate as a moving
//! landmark (eq. 4 of the paper).

use crate::geometry::{Pose, Vec2};
use crate::time::Instant;
use core::fmt;
use protocol::{Alpha, Angle, Coord, OutOfRange, PoseBroadcast, PoseUncertainty, Sigma, Validity};

/// A 2×2 position covariance `[[xx, xy], [xy, yy]]`, m².
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Covariance2 {
    /// Variance of x.
    pub xx: f32,
    /// Covariance of x and y.
    pub xy: f32,
    /// Variance of y.
    pub yy: f32,
}

impl Covariance2 {
    /// The zero covariance.
    pub const ZERO: Self = Self {
        xx: 0.0,
        xy: 0.0,
        yy: 0.0,
    };

    /// σ² on both axes, uncorrelated.
    pub const fn isotropic(variance: f32) -> Self {
        Self {
            xx: variance,
            xy: 0.0,
            yy: variance,
        }
    }

    /// Whether it is finite and positive semi-definite.
    pub fn is_valid(&self) -> bool {
        self.xx.is_finite()
            && self.xy.is_finite()
            && self.yy.is_finite()
            && self.xx >= 0.0
            && self.yy >= 0.0
            && self.xx * self.yy - self.xy * self.xy >= -1e-12 * (self.xx * self.yy).max(1e-30)
    }

    /// The largest eigenvalue: the variance along the worst direction.
    pub fn max_eigenvalue(&self) -> f32 {
        let half_trace = 0.5 * (self.xx + self.yy);
        let half_diff = 0.5 * (self.xx - self.yy);
        half_trace + crate::fastmath::sqrt(half_diff * half_diff + self.xy * self.xy)
    }

    /// Whether `self - other` is positive semi-definite (with a relative tolerance): `self` is
    /// at least as uncertain as `other` in every direction.
    pub fn dominates(&self, other: &Covariance2) -> bool {
        let (a, b, c) = (self.xx - other.xx, self.xy - other.xy, self.yy - other.yy);
        let tol = 1e-6 * (self.xx + self.yy);
        a >= -tol && c >= -tol && a * c - b * b >= -tol * (a + c).abs().max(tol)
    }
}

/// What a robot broadcasts about its own belief: the mean pose, the landmark-recognition
/// validity q and the position uncertainty, already quantized as the protocol encodes them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BeliefSummary {
    /// The mean pose (unquantized; quantized when the broadcast is built).
    pub pose: Pose,
    /// The filter's position covariance (unquantized).
    pub covariance: Covariance2,
    /// q, quantized.
    pub validity: Validity,
    /// The position covariance, quantized so that the covariance a receiver decodes dominates
    /// the filter's: a teammate never trusts this robot more than it trusts itself.
    pub uncertainty: PoseUncertainty,
}

impl BeliefSummary {
    /// Quantizes a belief. A non-finite or invalid covariance gives [`PoseUncertainty::UNKNOWN`].
    pub fn new(pose: Pose, covariance: Covariance2, q: f32) -> Self {
        let validity =
            Validity::from_q(q.clamp(0.5 / 256.0, 255.5 / 256.0)).unwrap_or(Validity::from_code(0));
        Self {
            pose,
            covariance,
            validity,
            uncertainty: quantize_covariance(&covariance),
        }
    }

    /// The pose broadcast of this belief, with the sender's heterogeneous factor α (the frame
    /// that carries it carries its slot).
    ///
    /// # Errors
    /// [`OutOfRange`] if the position is beyond ±1048 m or not finite.
    pub fn to_broadcast(&self, alpha: Alpha) -> Result<PoseBroadcast, OutOfRange> {
        Ok(PoseBroadcast {
            x: Coord::from_m(self.pose.x)?,
            y: Coord::from_m(self.pose.y)?,
            theta: Angle::from_rad(self.pose.theta)?,
            validity: self.validity,
            alpha,
            uncertainty: self.uncertainty,
        })
    }
}

/// Quantizes a covariance to the protocol's σx, σy, ρ so that the decoded covariance dominates
/// it. `Sigma` rounds σ up, but ρ rounds to nearest, so the rounded-up σs alone do not always
/// dominate when |ρ| is near 1: then σx and σy step up together, one code at a time (4.4 %
/// each), until the decoded covariance does.
// Out of line: inlined into the belief summary, it costs more flash than the call.
#[inline(never)]
pub fn quantize_covariance(cov: &Covariance2) -> PoseUncertainty {
    if !cov.is_valid() {
        return PoseUncertainty::UNKNOWN;
    }
    let Ok(mut u) = PoseUncertainty::from_covariance(cov.xx, cov.xy, cov.yy) else {
        return PoseUncertainty::UNKNOWN;
    };
    for _ in 0..64 {
        let (xx, xy, yy) = u.covariance();
        if (Covariance2 { xx, xy, yy }).dominates(cov) {
            return u;
        }
        let (cx, cy) = (u.sigma_x.code(), u.sigma_y.code());
        if cx == Sigma::UNKNOWN.code() && cy == Sigma::UNKNOWN.code() {
            break;
        }
        u.sigma_x = Sigma::from_code(cx.saturating_add(1));
        u.sigma_y = Sigma::from_code(cy.saturating_add(1));
    }
    PoseUncertainty::UNKNOWN
}

/// Why a teammate belief was rejected.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BeliefError {
    /// Position or covariance not finite, or the covariance not positive semi-definite.
    Invalid,
}

impl fmt::Display for BeliefError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("teammate belief is not finite or its covariance is not positive semi-definite")
    }
}

impl core::error::Error for BeliefError {}

/// A teammate's broadcast belief, kept to use it as a moving landmark (eq. 4): where it said it
/// was, how sure it was, and when this robot heard it (the belief ages: see
/// [`super::FilterConfig::teammate_speed_m_s`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TeammateBelief {
    /// The teammate's mean position, metres.
    pub position: Vec2,
    /// Its position covariance, m².
    pub covariance: Covariance2,
    /// Its landmark-recognition validity q.
    pub validity: f32,
    /// When the broadcast was received.
    pub received_at: Instant,
}

impl TeammateBelief {
    /// A belief from its parts, checked.
    ///
    /// # Errors
    /// [`BeliefError::Invalid`] for a non-finite position or an invalid covariance.
    pub fn new_checked(
        position: Vec2,
        covariance: Covariance2,
        validity: f32,
        received_at: Instant,
    ) -> Result<Self, BeliefError> {
        if !(position.x.is_finite() && position.y.is_finite() && covariance.is_valid()) {
            return Err(BeliefError::Invalid);
        }
        Ok(Self {
            position,
            covariance,
            validity: if validity > 0.0 && validity < 1.0 {
                validity
            } else {
                0.5 / 256.0
            },
            received_at,
        })
    }

    /// The belief a received pose broadcast carries. Every decoded field is in range by
    /// construction (the protocol checks codes on decode), so this cannot fail.
    pub fn from_broadcast(pose: &PoseBroadcast, received_at: Instant) -> Self {
        let (xx, xy, yy) = pose.uncertainty.covariance();
        Self {
            position: Vec2::new(pose.x.m(), pose.y.m()),
            covariance: Covariance2 { xx, xy, yy },
            validity: pose.validity.q(),
            received_at,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn quantized_covariance_dominates(
            sx in 1e-4f32..30.0, sy in 1e-4f32..30.0, rho in -1.0f32..=1.0
        ) {
            let cov = Covariance2 { xx: sx * sx, xy: rho * sx * sy, yy: sy * sy };
            let u = quantize_covariance(&cov);
            let (xx, xy, yy) = u.covariance();
            prop_assert!(Covariance2 { xx, xy, yy }.dominates(&cov), "{cov:?} -> {u:?}");
            // Not wildly conservative: within a few codes of σ unless |ρ| is at its limit.
            if rho.abs() < 0.95 {
                prop_assert!(u.sigma_x.m() <= sx.max(1e-3) * 1.2);
            }
        }
    }

    #[test]
    fn invalid_covariance_is_unknown() {
        let bad = Covariance2 {
            xx: f32::NAN,
            xy: 0.0,
            yy: 1.0,
        };
        assert_eq!(quantize_covariance(&bad), PoseUncertainty::UNKNOWN);
        let not_psd = Covariance2 {
            xx: 1.0,
            xy: 2.0,
            yy: 1.0,
        };
        assert_eq!(quantize_covariance(&not_psd), PoseUncertainty::UNKNOWN);
    }
}
