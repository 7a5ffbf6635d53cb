//! Travel: the formation's centre carried along a route by the independent robots' targets.

use super::*;
use crate::geometry::norm;

impl Protocol {
    /// The route's contribution in one slot for an independent robot whose centre estimate is
    /// `z` = x̄ - f: towards the route point d ahead of z's projection, at most d long, once per
    /// slot (zero for dependent robots, without a route, halted, or already taken this slot).
    pub(super) fn route_step(&mut self, z: Vec2, slot: u32) -> Vec2 {
        if self.cfg.role != Role::Independent || self.halted {
            return Vec2::zeros();
        }
        let Some(t) = self.travel.as_mut() else {
            return Vec2::zeros();
        };
        if t.applied.is_some_and(|a| a >= slot) || !(z.x.is_finite() && z.y.is_finite()) {
            return Vec2::zeros();
        }
        t.applied = Some(slot);
        // The route shifted by the offset: progress is read on the route itself.
        let on_route = z - t.offset;
        t.progress = t
            .progress
            .max(t.route.project(on_route))
            .min(t.route.length());
        let carrot = t.route.at(t.progress + t.step) + t.offset;
        let d = carrot - z;
        let n = norm(d);
        if n > t.step && n > 0.0 {
            d * (t.step / n)
        } else {
            d
        }
    }

    /// Starts carrying the formation along `route` at `speed` m/s (independent robots; a
    /// dependent robot ignores it). The route is the path of the formation's centre: once per
    /// slot the robot adds to its target a step of at most d = speed · slot_length towards the
    /// route point d ahead of where its own centre estimate x̄_i - f_i projects. At the route's
    /// end the step pulls to the last waypoint, so the team comes to rest there.
    /// Speed is clamped to [0, 8] m/s; NaN stops.
    pub fn start_route(&mut self, route: Route, speed: f32) {
        let speed = if speed.is_nan() {
            0.0
        } else {
            speed.clamp(0.0, 8.0)
        };
        self.travel = Some(Travel {
            route,
            step: speed * self.cfg.slot_length.secs_f32(),
            progress: 0.0,
            applied: None,
            offset: Vec2::zeros(),
        });
    }

    /// Shifts the route the formation's centre follows by `offset` (world, metres; zero for
    /// the route itself): the mission's way through a passage beside the route. Non-finite
    /// offsets are ignored.
    pub fn set_route_offset(&mut self, offset: Vec2) {
        if let Some(t) = self.travel.as_mut()
            && offset.x.is_finite()
            && offset.y.is_finite()
        {
            t.offset = offset;
        }
    }

    /// Changes the route speed of a journey under way (the Controller scales it by the team's
    /// share of independent robots, which carry the route).
    pub fn set_route_speed(&mut self, speed: f32) {
        if let Some(t) = self.travel.as_mut() {
            let speed = if speed.is_nan() {
                0.0
            } else {
                speed.clamp(0.0, 8.0)
            };
            t.step = speed * self.cfg.slot_length.secs_f32();
        }
    }

    /// Stops travelling (the target stays where it is).
    pub fn stop_route(&mut self) {
        self.travel = None;
    }

    /// Arc length along the route reached by this robot's centre estimate (0 without a route).
    pub fn route_progress(&self) -> f32 {
        self.travel.as_ref().map_or(0.0, |t| t.progress)
    }
}
