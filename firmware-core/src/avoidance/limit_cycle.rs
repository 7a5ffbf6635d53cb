//! The limit-cycle field of one obstacle: eq. 5 and eq. 8 of the paper (the field), eq. 6 and
//! eq. 7 (its Lyapunov function and absorbing region) and eq. 9 (the obstacle's frame).
//!
//! In the obstacle's frame (x̃, ỹ relative to its centre, rotated by its orientation θ0) the
//! clockwise system of eq. 5 is
//!
//! ```text
//! dx̃/dt = ρ ( ỹ + γ x̃ (r² − x̃² − ỹ²))
//! dỹ/dt = ρ (−x̃ + γ ỹ (r² − x̃² − ỹ²))
//! ```
//!
//! and the counter-clockwise system of eq. 8 flips the sign of the rotational part. With the
//! Lyapunov function V = x̃² + ỹ² (eq. 6) both give, exactly,
//!
//! ```text
//! dV/dt = 2 x̃ dx̃/dt + 2 ỹ dỹ/dt = 2ργ (r² − V) V,
//! ```
//!
//! (the rotational terms cancel), negative outside the circle V = r², positive inside it, so the
//! annulus ρ1 ≤ V ≤ ρ2 around it is absorbing (eq. 7) and the circle is the limit cycle. The angular
//! momentum x̃ dỹ/dt − ỹ dx̃/dt is −ρV for eq. 5 and +ρV for eq. 8: the sense of rotation.
//!
//! # The radius
//! The paper writes the cycle as x̃² + ỹ² = v̄², with v̄ the relative velocity to the obstacle: the
//! circle grows with the relative speed (its Fig. 3 uses v̄ = 280 in millimetres, i.e. the distance
//! covered in one second). We keep that idea but give the radius a size in metres that keeps the
//! robot off the obstacle:
//!
//! ```text
//! r(t) = R_obstacle + R_robot + d_margin + τ · min(|v̄(t)|, v̄_cap)
//! ```
//!
//! R_obstacle + R_robot is contact; d_margin is the clearance the robot promises to keep; τ is the
//! reaction time of the loop (age of the obstacle estimate + one control period + the time the body
//! needs to turn onto the field), so τ|v̄| is how much closer the two can get before fresh data
//! acts. The paper's r = v̄ · 1 s is the special case of point bodies, no margin and τ = 1 s. The
//! cap v̄_cap bounds the circle when a velocity estimate is wild. The radius may change at every
//! step (the "time-variable" cycle); V̇ = 2ργ(r(t)² − V)V still holds pointwise, because V does not
//! depend on r: the switched system shares the one Lyapunov function, as the paper argues.
//!
//! # The transformation of eq. 9
//! We read eq. 9 as the rigid transformation p = c + R(θ0) x̃ (with c the obstacle's centre in the
//! world). As printed, the paper rotates the centre too, x = R(θ0)(x̃ + x0), which would put the
//! cycle at R(θ0)c rather than around the obstacle; both agree for θ0 = 0, and only the rigid form
//! makes the paper's heading θ = atan2(ẏ̃, ẋ̃) + θ0 the heading in the world. Because the field of
//! eqs. 5 and 8 commutes with rotations, θ0 does not change the world-frame field of a circular
//! cycle at all (a property test checks this); it is kept for fidelity to the paper.

use crate::avoidance::bounds::{MAX_COORD_M, MAX_SIZE_M};
use crate::fastmath::{self, sin_cos};
use crate::geometry::Vec2;
use crate::geometry::norm2;
use core::fmt;

/// The sense in which the field circulates around its obstacle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Rotation {
    /// Eq. 5: the robot keeps the obstacle on its right.
    Clockwise,
    /// Eq. 8: the robot keeps the obstacle on its left.
    CounterClockwise,
}

impl Rotation {
    /// +1 for counter-clockwise, −1 for clockwise: the sign of the angular velocity about the
    /// centre.
    pub const fn sign(self) -> f32 {
        match self {
            Rotation::Clockwise => -1.0,
            Rotation::CounterClockwise => 1.0,
        }
    }

    /// The other sense.
    pub const fn reversed(self) -> Self {
        match self {
            Rotation::Clockwise => Rotation::CounterClockwise,
            Rotation::CounterClockwise => Rotation::Clockwise,
        }
    }
}

/// Why a [`LimitCycle`] could not be built.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LimitCycleError {
    /// A parameter was NaN or infinite, or a coordinate beyond ±10 km.
    NonFinite,
    /// The radius was not in (0, 1 km].
    BadRadius,
    /// The character factor ρ was not positive (the paper requires ρ > 0).
    BadRho,
    /// The convergence factor γ was not positive (γ = 0 is a neutral centre, not a limit cycle).
    BadGamma,
}

impl fmt::Display for LimitCycleError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            LimitCycleError::NonFinite => "limit cycle parameter not finite or out of range",
            LimitCycleError::BadRadius => "limit cycle radius not in (0, 1000] m",
            LimitCycleError::BadRho => "character factor rho must be positive and finite",
            LimitCycleError::BadGamma => "convergence factor gamma must be positive and finite",
        })
    }
}

impl core::error::Error for LimitCycleError {}

/// Largest ρ accepted, 1/s.
const MAX_RHO: f32 = 1.0e3;
/// Largest γ accepted, 1/m².
const MAX_GAMMA: f32 = 1.0e6;

/// One obstacle's limit cycle: eq. 5 (clockwise) or eq. 8 (counter-clockwise) around `centre`,
/// with radius r, character factor ρ (1/s: on the cycle the field moves at ρr) and convergence
/// factor γ (1/m²: how hard the field pulls onto the cycle; γr² of order 1 gives a gentle spiral).
///
/// ```
/// use firmware_core::avoidance::{LimitCycle, Rotation};
/// use firmware_core::geometry::Vec2;
///
/// let c = LimitCycle::new_checked(Vec2::new(1.0, 1.0), 0.5, 2.0, 1.5, Rotation::Clockwise).unwrap();
/// // On the cycle, east of the centre, eq. 5 points due south at ρr = 1 m/s.
/// let v = c.velocity(Vec2::new(1.5, 1.0));
/// assert!((v - Vec2::new(0.0, -1.0)).norm() < 1e-6);
/// // Outside, V = x̃² + ỹ² decreases: dV/dt = 2ργ(r² − V)V < 0.
/// let p = Vec2::new(2.0, 1.0);
/// assert!(c.lyapunov_rate(p) < 0.0);
/// assert!((2.0 * (p - c.centre()).dot(&c.velocity(p)) - c.lyapunov_rate(p)).abs() < 1e-5);
/// let (heading, speed) = c.heading_speed(p).unwrap();
/// assert!(heading < -core::f32::consts::FRAC_PI_2 && speed > 2.0);
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LimitCycle {
    centre: Vec2,
    radius: f32,
    rho: f32,
    gamma: f32,
    rotation: Rotation,
    theta0: f32,
}

impl LimitCycle {
    /// A cycle around `centre` with orientation θ0 = 0.
    ///
    /// # Errors
    /// [`LimitCycleError`] if a value is not finite, the centre beyond ±10 km, the radius not in
    /// (0, 1000] m, ρ not in (0, 1000] 1/s, or γ not in (0, 10⁶] 1/m².
    pub fn new_checked(
        centre: Vec2,
        radius: f32,
        rho: f32,
        gamma: f32,
        rotation: Rotation,
    ) -> Result<Self, LimitCycleError> {
        if !crate::avoidance::bounds::vec_within(centre, MAX_COORD_M) {
            return Err(LimitCycleError::NonFinite);
        }
        if !(radius > 0.0 && radius <= MAX_SIZE_M) {
            return Err(LimitCycleError::BadRadius);
        }
        if !(rho > 0.0 && rho <= MAX_RHO) {
            return Err(LimitCycleError::BadRho);
        }
        if !(gamma > 0.0 && gamma <= MAX_GAMMA) {
            return Err(LimitCycleError::BadGamma);
        }
        Ok(Self {
            centre,
            radius,
            rho,
            gamma,
            rotation,
            theta0: 0.0,
        })
    }

    /// The same cycle with the obstacle's orientation θ0 (radians) for eq. 9.
    ///
    /// # Errors
    /// [`LimitCycleError::NonFinite`] if θ0 is not finite.
    pub fn with_orientation(self, theta0: f32) -> Result<Self, LimitCycleError> {
        if !theta0.is_finite() {
            return Err(LimitCycleError::NonFinite);
        }
        Ok(Self {
            theta0: fastmath::wrap(theta0),
            ..self
        })
    }

    /// The centre (x0, y0), world frame.
    pub fn centre(&self) -> Vec2 {
        self.centre
    }

    /// The radius r, metres.
    pub fn radius(&self) -> f32 {
        self.radius
    }

    /// The character factor ρ, 1/s.
    pub fn rho(&self) -> f32 {
        self.rho
    }

    /// The convergence factor γ, 1/m².
    pub fn gamma(&self) -> f32 {
        self.gamma
    }

    /// The sense of rotation.
    pub fn rotation(&self) -> Rotation {
        self.rotation
    }

    /// The orientation θ0, radians.
    pub fn orientation(&self) -> f32 {
        self.theta0
    }

    /// A world point in the obstacle's frame: x̃ = R(θ0)ᵀ (p − c), the inverse of eq. 9.
    pub fn to_local(&self, p: Vec2) -> Vec2 {
        let (s, c) = sin_cos(self.theta0);
        let d = p - self.centre;
        Vec2::new(c * d.x + s * d.y, -s * d.x + c * d.y)
    }

    /// A point of the obstacle's frame in the world: eq. 9, p = c + R(θ0) x̃.
    pub fn to_world(&self, local: Vec2) -> Vec2 {
        let (s, c) = sin_cos(self.theta0);
        self.centre + Vec2::new(c * local.x - s * local.y, s * local.x + c * local.y)
    }

    /// The field in the obstacle's frame, (dx̃/dt, dỹ/dt): eq. 5 or eq. 8.
    pub fn local_velocity(&self, local: Vec2) -> Vec2 {
        let k = self.gamma * (self.radius * self.radius - norm2(local));
        let s = self.rotation.sign();
        Vec2::new(
            self.rho * (-s * local.y + k * local.x),
            self.rho * (s * local.x + k * local.y),
        )
    }

    /// The field at world point `p`, in the world frame: R(θ0) · f(R(θ0)ᵀ(p − c)).
    pub fn velocity(&self, p: Vec2) -> Vec2 {
        if self.theta0 == 0.0 {
            return self.local_velocity(p - self.centre);
        }
        let f = self.local_velocity(self.to_local(p));
        let (s, c) = sin_cos(self.theta0);
        Vec2::new(c * f.x - s * f.y, s * f.x + c * f.y)
    }

    /// The unicycle's heading and speed that follow the field at `p` (the paper's
    /// θ = atan2(ẏ̃, ẋ̃) + θ0, v = √(ẋ² + ẏ²)), or `None` at the centre, where the field vanishes.
    #[must_use]
    pub fn heading_speed(&self, p: Vec2) -> Option<(f32, f32)> {
        let f = self.local_velocity(self.to_local(p));
        let v2 = norm2(f);
        if v2 <= 0.0 || !v2.is_finite() {
            return None;
        }
        let theta = fastmath::wrap(fastmath::atan2(f.y, f.x) + self.theta0);
        Some((theta, fastmath::sqrt(v2)))
    }

    /// The Lyapunov function of eq. 6 at `p`: V = x̃² + ỹ².
    pub fn lyapunov(&self, p: Vec2) -> f32 {
        norm2(p - self.centre)
    }

    /// The closed form dV/dt = 2ργ(r² − V)V at `p` (eq. 6): negative outside the cycle and
    /// positive inside, which makes the annulus of eq. 7 absorbing.
    pub fn lyapunov_rate(&self, p: Vec2) -> f32 {
        let v = self.lyapunov(p);
        2.0 * self.rho * self.gamma * (self.radius * self.radius - v) * v
    }
}

/// The time-variable radius (see the module documentation):
/// r = `safety_radius` + τ · min(|v̄|, `relative_speed_cap`), where `safety_radius` is
/// R_obstacle + R_robot + d_margin. Non-finite or negative speeds count as the cap (the
/// conservative choice), a non-finite τ as zero.
pub fn time_variable_radius(
    safety_radius: f32,
    relative_speed: f32,
    reaction_time_s: f32,
    relative_speed_cap: f32,
) -> f32 {
    let cap = if relative_speed_cap.is_finite() {
        relative_speed_cap.max(0.0)
    } else {
        0.0
    };
    let speed = if relative_speed.is_finite() && relative_speed >= 0.0 {
        relative_speed.min(cap)
    } else {
        cap
    };
    let tau = if reaction_time_s.is_finite() {
        reaction_time_s.max(0.0)
    } else {
        0.0
    };
    safety_radius + tau * speed
}

#[cfg(test)]
mod tests {
    //! The mathematics of eqs. 5-9: V̇ in closed form, the sense of rotation, convergence to the
    //! circle from inside and outside, invariance under θ0.

    use super::*;
    use approx::assert_relative_eq;
    use proptest::prelude::*;

    fn cycle(r: f32, rho: f32, gamma: f32, rot: Rotation) -> LimitCycle {
        LimitCycle::new_checked(Vec2::new(1.5, -2.0), r, rho, gamma, rot).unwrap()
    }

    /// One classical Runge-Kutta step of the field, world frame.
    fn rk4(c: &LimitCycle, p: Vec2, h: f32) -> Vec2 {
        let k1 = c.velocity(p);
        let k2 = c.velocity(p + k1 * (h / 2.0));
        let k3 = c.velocity(p + k2 * (h / 2.0));
        let k4 = c.velocity(p + k3 * h);
        p + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0)
    }

    fn rotation_strategy() -> impl Strategy<Value = Rotation> {
        prop_oneof![Just(Rotation::Clockwise), Just(Rotation::CounterClockwise)]
    }

    #[test]
    fn eq5_is_clockwise_and_eq8_counter_clockwise() {
        // At (r, 0) relative to the centre the pure rotation is (0, −ρr) for eq. 5, (0, ρr) for eq. 8.
        let cw = cycle(1.0, 2.0, 1.0, Rotation::Clockwise);
        let ccw = cycle(1.0, 2.0, 1.0, Rotation::CounterClockwise);
        let p = cw.centre() + Vec2::new(1.0, 0.0);
        assert!((cw.velocity(p) - Vec2::new(0.0, -2.0)).norm() < 1e-6);
        assert!((ccw.velocity(p) - Vec2::new(0.0, 2.0)).norm() < 1e-6);
    }

    #[test]
    fn rejects_bad_parameters() {
        let c = Vec2::zeros();
        let rot = Rotation::Clockwise;
        assert_eq!(
            LimitCycle::new_checked(c, 0.0, 1.0, 1.0, rot),
            Err(LimitCycleError::BadRadius)
        );
        assert_eq!(
            LimitCycle::new_checked(c, 1.0, 0.0, 1.0, rot),
            Err(LimitCycleError::BadRho)
        );
        assert_eq!(
            LimitCycle::new_checked(c, 1.0, 1.0, f32::NAN, rot),
            Err(LimitCycleError::BadGamma)
        );
        assert_eq!(
            LimitCycle::new_checked(Vec2::new(f32::INFINITY, 0.0), 1.0, 1.0, 1.0, rot),
            Err(LimitCycleError::NonFinite)
        );
        let ok = LimitCycle::new_checked(c, 1.0, 1.0, 1.0, rot).unwrap();
        assert_eq!(
            ok.with_orientation(f32::NAN),
            Err(LimitCycleError::NonFinite)
        );
    }

    #[test]
    fn radius_formula() {
        // 0.25 + 0.25 + 0.1 contact + margin, 1 m/s closing for 0.5 s: 1.1 m.
        assert_relative_eq!(time_variable_radius(0.6, 1.0, 0.5, 3.0), 1.1);
        // Capped speed; non-finite speed counts as the cap.
        assert_relative_eq!(time_variable_radius(0.6, 10.0, 0.5, 3.0), 2.1);
        assert_relative_eq!(time_variable_radius(0.6, f32::NAN, 0.5, 3.0), 2.1);
        // The paper's r = v̄ · 1 s: point bodies, no margin.
        assert_relative_eq!(time_variable_radius(0.0, 0.28, 1.0, 10.0), 0.28);
    }

    proptest! {
        /// dV/dt computed as ∇V · f from the implemented field equals 2ργ(r² − V)V pointwise
        /// (eqs. 6-7), for both senses and any orientation θ0.
        #[test]
        fn lyapunov_rate_matches_closed_form(
            r in 0.1f32..5.0, rho in 0.01f32..10.0, gamma in 0.01f32..10.0,
            rot in rotation_strategy(), theta0 in -6.0f32..6.0,
            x in -8.0f32..8.0, y in -8.0f32..8.0,
        ) {
            let c = cycle(r, rho, gamma, rot).with_orientation(theta0).unwrap();
            let p = c.centre() + Vec2::new(x, y);
            let d = p - c.centre();
            let f = c.velocity(p);
            let numeric = 2.0 * d.dot(&f);
            let closed = c.lyapunov_rate(p);
            let scale = 2.0 * rho * (1.0 + gamma * (r * r + d.norm_squared())) * d.norm_squared();
            prop_assert!((numeric - closed).abs() <= 1e-4 * scale.max(1e-6),
                "numeric {numeric} closed {closed}");
            // Sign structure of eq. 7: decreasing outside, increasing inside.
            let v = c.lyapunov(p);
            if v > r * r * 1.001 { prop_assert!(closed < 0.0); }
            if v < r * r * 0.999 && v > 0.0 { prop_assert!(closed > 0.0); }
        }

        /// The angular momentum about the centre is −ρV for eq. 5 and +ρV for eq. 8: the
        /// trajectory turns clockwise, respectively counter-clockwise, everywhere but the centre.
        #[test]
        fn sense_of_rotation(
            r in 0.1f32..5.0, rho in 0.01f32..10.0, gamma in 0.01f32..10.0,
            rot in rotation_strategy(), x in -8.0f32..8.0, y in -8.0f32..8.0,
        ) {
            let c = cycle(r, rho, gamma, rot);
            let p = c.centre() + Vec2::new(x, y);
            let d = p - c.centre();
            let f = c.velocity(p);
            let l = d.x * f.y - d.y * f.x;
            let expected = rot.sign() * rho * d.norm_squared();
            prop_assert!((l - expected).abs() <= 1e-4 * (1.0 + expected.abs()) * (1.0 + gamma * r * r));
        }

        /// θ0 does not change the world-frame field of a circular cycle, and the unicycle's
        /// heading θ = atan2(ẏ̃, ẋ̃) + θ0 is the direction of the world-frame velocity.
        #[test]
        fn orientation_is_a_symmetry(
            r in 0.1f32..5.0, rot in rotation_strategy(), theta0 in -6.0f32..6.0,
            x in -8.0f32..8.0, y in -8.0f32..8.0,
        ) {
            prop_assume!(x * x + y * y > 1e-3);
            let base = cycle(r, 1.0, 1.0, rot);
            let turned = base.with_orientation(theta0).unwrap();
            let p = base.centre() + Vec2::new(x, y);
            let (f0, f1) = (base.velocity(p), turned.velocity(p));
            prop_assert!((f0 - f1).norm() <= 1e-4 * (1.0 + f0.norm()));
            let (theta, v) = turned.heading_speed(p).unwrap();
            prop_assert!((v - f0.norm()).abs() <= 1e-4 * (1.0 + v));
            let dir = Vec2::new(libm::cosf(theta), libm::sinf(theta));
            prop_assert!((dir * v - f0).norm() <= 1e-3 * (1.0 + v));
            // Eq. 9 and its inverse.
            let back = turned.to_world(turned.to_local(p));
            prop_assert!((back - p).norm() <= 1e-4 * (1.0 + p.norm()));
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(48))]

        /// Trajectories from inside (but off the centre) and from outside converge to the circle
        /// x̃² + ỹ² = r², turning in the sense of the system, and never cross it (the circle is
        /// invariant): the absorbing annulus of eq. 7 shrinking to the cycle.
        #[test]
        fn trajectories_converge_to_the_circle(
            r in 0.3f32..3.0, gamma_r2 in 0.3f32..5.0, rot in rotation_strategy(),
            start_ratio in prop_oneof![0.05f32..0.95, 1.05f32..3.0],
            angle in -core::f32::consts::PI..core::f32::consts::PI,
        ) {
            let gamma = gamma_r2 / (r * r);
            let rho = 1.0;
            let c = cycle(r, rho, gamma, rot);
            let mut p = c.centre() + Vec2::new(libm::cosf(angle), libm::sinf(angle)) * (r * start_ratio);
            let outside = start_ratio > 1.0;
            let h = 0.01f32;
            // Time to converge: ln(ratio) / (2ργr²) from both sides, many times over.
            let t_end = 40.0 / (rho * gamma_r2);
            let steps = (t_end / h) as usize;
            let mut winding = 0.0f32;
            let mut prev = p - c.centre();
            for _ in 0..steps {
                p = rk4(&c, p, h);
                let d = p - c.centre();
                // Never crosses the cycle.
                if outside { prop_assert!(d.norm() >= r * 0.9999); }
                else { prop_assert!(d.norm() <= r * 1.0001); }
                winding += libm::atan2f(prev.x * d.y - prev.y * d.x, prev.dot(&d));
                prev = d;
            }
            let final_r = (p - c.centre()).norm();
            prop_assert!((final_r - r).abs() <= 2e-3 * r, "ended at {final_r}, cycle {r}");
            // The angle about the centre advanced in the sense of rotation.
            prop_assert!(winding * rot.sign() > 0.0);
            prop_assert!((winding.abs() - rho * t_end).abs() < 0.05 * rho * t_end + 0.1);
        }
    }
}
