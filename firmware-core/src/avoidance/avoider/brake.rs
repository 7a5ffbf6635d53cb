//! Rule 7, the braking barrier: the safety filter on top of the limit-cycle fields.

use super::{Avoider, CREEP_SPEED, Work};
use crate::avoidance::Steer;
use crate::avoidance::limit_cycle::Rotation;
use crate::avoidance::obstacle::Obstacle;
use crate::fastmath::sin_cos;
use crate::geometry::Vec2;
use crate::geometry::norm;

impl Avoider {
    /// Rule 7, the braking barrier: scales the desired velocity down so that the robot closes on
    /// no obstacle's safety circle faster than it could stop before it, at `arrive_decel`:
    /// closing speed ≤ √(2·a·(d − safety)). Checked for the velocity itself (a legged body steps
    /// along it) and, unless the body is holonomic, for its part along the current heading (a
    /// wheeled body drives along its heading while it turns onto the velocity). Nor more than the
    /// gap in one control period.
    /// The gap is counted from `brake_buffer` outside the safety circle; the closing speed counts
    /// the obstacle's own motion, except its motion away inside the safety circle. Scaling keeps the
    /// direction, so the body still turns onto the field while it slows.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn brake(
        &self,
        steer: Steer,
        work: &[Work],
        obs: &[Obstacle],
        p: Vec2,
        theta: f32,
        period: f32,
        goal_dir: Vec2,
        free_speed: f32,
    ) -> Steer {
        let v = steer.velocity();
        if norm(v) <= 0.0 {
            return steer;
        }
        let (sin, cos) = sin_cos(theta);
        let h = Vec2::new(cos, sin);
        let (mut velocity, (mut lambda_v, mut lambda_h)) =
            (v, self.barrier(v, h, work, obs, p, period));
        // Where the blend of several fields must brake (a concave corner between cycles), an
        // engaged obstacle's own field may lead on: take whichever goes fastest within the
        // barrier. The blend wins ties.
        if lambda_v < 1.0 && matches!(steer, Steer::Avoiding { .. }) {
            let speed_cap = free_speed.max(self.params.min_speed);
            let mut best = lambda_v * norm(v);
            for (w, o) in work.iter().zip(obs) {
                if !w.engaged {
                    continue;
                }
                let candidate = super::field::cycle_velocity(
                    p,
                    w.q,
                    w.r,
                    o,
                    w.rotation.unwrap_or(Rotation::CounterClockwise),
                    goal_dir,
                    speed_cap,
                    self.params.min_speed,
                    self.params.cruise_speed,
                    self.feed_forward(o),
                    self.params.characters.of(o.source()),
                );
                let (lv, lh) = self.barrier(candidate, h, work, obs, p, period);
                if lv * norm(candidate) > best * 1.01 {
                    best = lv * norm(candidate);
                    (velocity, lambda_v, lambda_h) = (candidate, lv, lh);
                }
            }
        }
        let speed = norm(velocity);
        let mut lambda = lambda_v.min(lambda_h).clamp(0.0, 1.0);
        if lambda_v > 0.0 && lambda * speed < CREEP_SPEED && speed > 0.0 {
            // The direction is safe but the heading is not: keep the direction, at a creep, so a
            // wheeled body turns onto it in place instead of freezing.
            lambda = (CREEP_SPEED / speed).min(1.0);
        }
        let velocity = velocity * lambda;
        match steer {
            Steer::Free { .. } => Steer::Free { velocity },
            Steer::Avoiding {
                governing,
                rotation,
                ..
            } => Steer::Avoiding {
                velocity,
                governing,
                rotation,
            },
            other => other,
        }
    }

    /// The braking barrier's factors for velocity `v`: (λ for `v` itself, λ for its part along
    /// the heading `h`, always 1 for a holonomic body, which does not follow that part), each the
    /// largest in [0, 1] that keeps every closing speed within min(√(2·a·gap), gap / period), gap
    /// counted from `brake_buffer` outside the safety circle.
    fn barrier(
        &self,
        v: Vec2,
        h: Vec2,
        work: &[Work],
        obs: &[Obstacle],
        p: Vec2,
        period: f32,
    ) -> (f32, f32) {
        let along = if self.params.holonomic {
            Vec2::zeros()
        } else {
            h * h.dot(&v)
        };
        let (mut lambda_v, mut lambda_h) = (1.0f32, 1.0f32);
        for (w, o) in work.iter().zip(obs) {
            if !w.in_range || w.d <= 1e-6 {
                continue;
            }
            let n = (p - w.q) / w.d; // outward
            // The obstacle's own motion: + toward the robot. Inside the safety circle its motion
            // away is not credited: it may have stopped since it was last seen or heard (a
            // heartbeat's velocity is up to a TDMA period old, more where frames are lost), and a
            // robot already within the margin must not close in on the strength of it.
            let carried = o.velocity().dot(&n);
            let carried = if w.d < w.safety {
                carried.max(0.0)
            } else {
                carried
            };
            let (cv, ca) = (v.dot(&n), along.dot(&n)); // negative when closing in
            if cv >= 0.0 && ca >= 0.0 {
                continue;
            }
            let gap = (w.d - w.safety - self.params.brake_buffer).max(0.0);
            let braking2 = 2.0 * self.params.arrive_decel * gap;
            // Far enough that even the full closing speed could be stopped: no square root.
            if carried <= 0.0
                && cv.min(ca) * cv.min(ca) <= braking2
                && (period <= 0.0 || -cv.min(ca) * period <= gap)
            {
                continue;
            }
            let mut allowed = crate::fastmath::sqrt(braking2);
            if period > 0.0 {
                // The square root alone would let the last step cross by up to a·period².
                allowed = allowed.min(gap / period);
            }
            for (closing, lambda) in [(cv, &mut lambda_v), (ca, &mut lambda_h)] {
                if closing < 0.0 {
                    // λ·closing − carried ≥ −allowed
                    let bound = (allowed - carried) / -closing;
                    *lambda = lambda.min(bound.max(0.0));
                }
            }
        }
        (lambda_v.clamp(0.0, 1.0), lambda_h.clamp(0.0, 1.0))
    }
}
