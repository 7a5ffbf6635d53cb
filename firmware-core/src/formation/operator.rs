//! The heterogeneous operator of Definition 2: x̄ = (1 + α e^(-q)) x.
//!
//! # What it means physically
//!
//! A robot's localization estimate x is turned into x̄ = k·x with k = 1 + α e^(-q), where q in
//! (0, 1) is the robot's current landmark-recognition validity (Definition 1) and α in (-1, 1)
//! its heterogeneous factor, calibrated per robot (Section 4.2, Fig. 7). The paper calibrates α
//! so that x̄ is *closer to the truth* than x: its Aibo "estimates distance and angle always
//! bigger than real ones", so it gets α < 0 and k < 1. The operator is therefore a **per-robot
//! correction of a proportional bias** of the estimate, stronger when q is low (e^(-q) is larger)
//! and vanishing for a well-localized robot with α ≈ 0 (the paper's Pioneers, α = 0.03, k ≈ 1).
//! Since |α| < 1 and 0 < e^(-q) < 1, k is in (0, 2): k > 0 and the operator is always invertible.
//!
//! Everything the formation protocol exchanges and agrees on lives in x̄ space: the team state
//! X_t of the paper is the vector of x̄_i, and Definition 3 ("in formation": X_t - 1 ⊗ c = f) is
//! a statement about x̄. So a robot with factor k_i, once the team has converged to centre c,
//! must make its **estimate** x_i = k_i⁻¹ (c + f_i): that is the physical target
//! ([`Factor::invert_point`]) it drives to. If the calibration is right (truth ≈ k_i x_i), its
//! true position is then c + f_i and the team is in formation in the world. If it is not (say an
//! unbiased robot given k ≠ 1), the robot ends k_i⁻¹(c + f_i), off its place by
//! (k_i⁻¹ - 1)(c + f_i): an error that grows with the distance from the **origin of the map
//! frame**, because the paper's operator scales about that origin. This implementation keeps the
//! paper's operator as it is (about the map origin): the bias it corrects is a bias of ranges
//! to the map's landmarks, which is about the map frame too. Choose α small where the bias is
//! not known.
//!
//! The paper applies the same factor to the heading θ. [`Factor::apply`] and
//! [`Factor::invert`] do so, on θ wrapped to [-π, π) first and the result wrapped again; a
//! proportional heading bias is only meaningful for small angles, so the protocol uses the
//! position part for the consensus and the heading only to turn the formation's heading into the
//! heading the robot's estimate must show.
//!
//! Cost: one `expf` per factor (libm's is pure f32: no f64 on a Cortex-M4F).

use crate::fastmath;
use core::fmt;

use crate::geometry::{Pose, Vec2};

/// Why an operator or a factor could not be formed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OperatorError {
    /// α is NaN or outside the open interval (-1, 1).
    BadAlpha,
    /// q is NaN or outside the open interval (0, 1).
    BadValidity,
}

impl fmt::Display for OperatorError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::BadAlpha => write!(f, "heterogeneous factor α must be in (-1, 1)"),
            Self::BadValidity => write!(f, "landmark-recognition validity q must be in (0, 1)"),
        }
    }
}

impl core::error::Error for OperatorError {}

/// One robot's operator: its heterogeneous factor α (Definition 2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Operator {
    alpha: f32,
}

impl Operator {
    /// α = 0: x̄ = x, the homogeneous team.
    pub const IDENTITY: Self = Self { alpha: 0.0 };

    /// An operator with heterogeneous factor `alpha`.
    ///
    /// # Errors
    /// [`OperatorError::BadAlpha`] unless -1 < α < 1.
    pub const fn new_checked(alpha: f32) -> Result<Self, OperatorError> {
        // `contains` is not const; NaN fails both comparisons.
        if alpha > -1.0 && alpha < 1.0 {
            Ok(Self { alpha })
        } else {
            Err(OperatorError::BadAlpha)
        }
    }

    /// The heterogeneous factor α.
    pub const fn alpha(&self) -> f32 {
        self.alpha
    }

    /// The factor k = 1 + α e^(-q) of Definition 2 for validity `q` (Definition 1).
    ///
    /// # Errors
    /// [`OperatorError::BadValidity`] unless 0 < q < 1.
    pub fn factor(&self, q: f32) -> Result<Factor, OperatorError> {
        if !(q > 0.0 && q < 1.0) {
            return Err(OperatorError::BadValidity);
        }
        let k = 1.0 + self.alpha * libm::expf(-q);
        // With |α| < 1 and q > 0, k is in (0, 2); the check only guards f32 rounding at the
        // open ends (α = ±(1 - 2⁻²⁴), q → 0).
        if k > 0.0 && k.is_finite() {
            Ok(Factor(k))
        } else {
            Err(OperatorError::BadAlpha)
        }
    }
}

/// A validated operator factor k = 1 + α e^(-q), always in (0, 2).
#[derive(Debug, Clone, Copy, PartialEq, PartialOrd)]
pub struct Factor(f32);

impl Factor {
    /// k = 1.
    pub const ONE: Self = Self(1.0);

    /// k from the wire's quantised α and q, as every receiver of a pose broadcast computes it
    /// (and the sender for itself, so that both agree bit for bit). Always valid: the wire's α is
    /// inside (-1, 1) and its q inside (0, 1).
    pub fn from_wire(alpha: protocol::Alpha, q: protocol::Validity) -> Self {
        Operator::new_checked(alpha.alpha())
            .and_then(|op| op.factor(q.q()))
            .unwrap_or(Self::ONE)
    }

    /// The value k.
    pub const fn value(self) -> f32 {
        self.0
    }

    /// x̄ = k x.
    pub fn apply_point(self, x: Vec2) -> Vec2 {
        x * self.0
    }

    /// x = x̄ / k: where the robot's estimate must be for its x̄ to be `x_bar`.
    pub fn invert_point(self, x_bar: Vec2) -> Vec2 {
        x_bar / self.0
    }

    /// Definition 2 on a whole pose: x, y and the wrapped θ, each times k (θ̄ wrapped again).
    pub fn apply(self, p: Pose) -> Pose {
        Pose::new(
            p.x * self.0,
            p.y * self.0,
            fastmath::wrap(fastmath::wrap(p.theta) * self.0),
        )
    }

    /// The inverse of [`Factor::apply`]: x, y and θ divided by k (θ wrapped to [-π, π)).
    ///
    /// Exact inverse of `apply` for headings with |kθ| < π; beyond that, `apply` wrapped and
    /// the inverse returns a heading with the same k-scaled value modulo 2π.
    pub fn invert(self, p: Pose) -> Pose {
        Pose::new(p.x / self.0, p.y / self.0, fastmath::wrap(p.theta / self.0))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;
    use proptest::prelude::*;

    #[test]
    fn validates_open_intervals() {
        for a in [-1.0, 1.0, f32::NAN, 2.0, f32::INFINITY] {
            assert_eq!(Operator::new_checked(a), Err(OperatorError::BadAlpha));
        }
        let op = Operator::new_checked(-0.3).unwrap();
        for q in [0.0, 1.0, -0.1, f32::NAN] {
            assert_eq!(op.factor(q), Err(OperatorError::BadValidity));
        }
        const OP: Result<Operator, OperatorError> = Operator::new_checked(0.03);
        assert!(OP.is_ok());
    }

    #[test]
    fn paper_values() {
        // The Pioneers: α = 0.03, q ≈ 1 gives k ≈ 1.011: "almost rely on self-localization".
        let k = Operator::new_checked(0.03).unwrap().factor(0.99).unwrap();
        assert_abs_diff_eq!(k.value(), 1.0 + 0.03 * (-0.99f32).exp(), epsilon = 1e-7);
        assert!((k.value() - 1.0).abs() < 0.012);
        // An Aibo: α = -0.3 shrinks its over-estimated ranges.
        let k = Operator::new_checked(-0.3).unwrap().factor(0.4).unwrap();
        assert!(k.value() < 1.0);
        assert_eq!(Operator::IDENTITY.factor(0.5).unwrap(), Factor::ONE);
    }

    proptest! {
        /// Definition 2 in closed form: q · x = ((1 + α e^(-q)) x, (1 + α e^(-q)) y,
        /// (1 + α e^(-q)) θ), one factor on all three coordinates (θ wrapped to [-π, π)).
        #[test]
        fn definition_2_scales_x_y_and_theta_by_one_factor(
            alpha in -0.999f32..0.999, q in 0.001f32..0.999,
            x in -500f32..500.0, y in -500f32..500.0, t in -1.5f32..1.5,
        ) {
            let k = 1.0 + f64::from(alpha) * (-f64::from(q)).exp();
            let factor = Operator::new_checked(alpha).unwrap().factor(q).unwrap();
            // f32 rounding of 1 + α e^(-q): a few units in the last place of 1.
            prop_assert!((f64::from(factor.value()) - k).abs() <= 1e-6);
            let bar = factor.apply(Pose::new(x, y, t));
            let close = |got: f32, v: f32| {
                (f64::from(got) - k * f64::from(v)).abs() <= 2e-6 * (1.0 + f64::from(v).abs())
            };
            prop_assert!(close(bar.x, x) && close(bar.y, y), "{:?} k={}", bar, k);
            // |θ| < 1.5 and k < 2: kθ stays inside [-π, π), no wrap.
            prop_assert!(close(bar.theta, t), "{:?} k={}", bar, k);
            let p = factor.apply_point(Vec2::new(x, y));
            prop_assert!(close(p.x, x) && close(p.y, y));
        }

        #[test]
        fn factor_in_0_2_and_inverse_round_trips(
            alpha in -0.999f32..0.999, q in 0.001f32..0.999,
            x in -500f32..500.0, y in -500f32..500.0, t in -3.0f32..3.0,
        ) {
            let k = Operator::new_checked(alpha).unwrap().factor(q).unwrap();
            prop_assert!(k.value() > 0.0 && k.value() < 2.0);
            let p = Vec2::new(x, y);
            let back = k.invert_point(k.apply_point(p));
            prop_assert!((back - p).norm() <= 1e-5 * (1.0 + p.norm()) / k.value());
            let pose = Pose::new(x, y, t);
            let bar = k.apply(pose);
            if (t * k.value()).abs() < core::f32::consts::PI {
                let back = k.invert(bar);
                prop_assert!((back.theta - t).abs() < 1e-4 / k.value());
            }
            prop_assert!(bar.is_finite());
        }
    }
}
