//! Rules 5 and 6: the blended field of the engaged obstacles, each obstacle's through the one
//! implementation of eq. 5 and eq. 8 ([`LimitCycle`]).

use super::{Avoider, Work};
use crate::avoidance::Steer;
use crate::avoidance::limit_cycle::{LimitCycle, Rotation};
use crate::avoidance::obstacle::{CycleFactors, Obstacle, ObstacleSource};
use crate::geometry::Vec2;
use crate::geometry::norm;

impl Avoider {
    /// Rules 5 and 6: the blended field of the engaged obstacles, or the free velocity.
    pub(super) fn field(
        &self,
        work: &[Work],
        obs: &[Obstacle],
        p: Vec2,
        goal_dir: Vec2,
        free_speed: f32,
        free_velocity: Vec2,
    ) -> (Steer, Option<usize>) {
        let prm = &self.params;
        let mut gov: Option<usize> = None;
        for (i, w) in work.iter().enumerate() {
            if w.engaged && gov.and_then(|g| work.get(g)).is_none_or(|g| w.s < g.s) {
                gov = Some(i);
            }
        }
        let (Some(g), Some(gw)) = (gov, gov.and_then(|g| work.get(g))) else {
            let free = Steer::Free {
                velocity: free_velocity,
            };
            return (free, None);
        };
        let speed_cap = free_speed.max(prm.min_speed);
        let mut sum = Vec2::zeros();
        let mut weight_sum = 0.0f32;
        let mut governing_velocity = Vec2::zeros();
        for (i, (w, o)) in work.iter().zip(obs).enumerate() {
            if !w.engaged {
                continue;
            }
            let weight = if i == g {
                1.0
            } else if prm.blend_band > 0.0 {
                1.0 - (w.s - gw.s) / prm.blend_band
            } else {
                0.0
            };
            if weight <= 0.0 {
                continue;
            }
            let rotation = w.rotation.unwrap_or(Rotation::CounterClockwise);
            let v = cycle_velocity(
                p,
                w.q,
                w.r,
                o,
                rotation,
                goal_dir,
                speed_cap,
                prm.min_speed,
                prm.cruise_speed,
                self.feed_forward(o),
                self.params.characters.of(o.source()),
            );
            if i == g {
                governing_velocity = v;
            }
            sum += v * weight;
            weight_sum += weight;
        }
        let blended = if weight_sum > 0.0 {
            sum / weight_sum
        } else {
            governing_velocity
        };
        // Opposed fields can cancel where cycles meet: then the governing one alone.
        let velocity = if norm(blended) >= 0.5 * prm.min_speed {
            blended
        } else {
            governing_velocity
        };
        let (governing, rotation) = match (obs.get(g), gw.rotation) {
            (Some(o), Some(r)) => (o.source(), r),
            (Some(o), None) => (o.source(), Rotation::CounterClockwise),
            (None, _) => (ObstacleSource::Scan, Rotation::CounterClockwise),
        };
        let steer = Steer::Avoiding {
            velocity,
            governing,
            rotation,
        };
        (steer, Some(g))
    }

    /// The share of an obstacle's velocity fed forward (rule 5): all of it for an obstacle that
    /// does not avoid us, `teammate_share` of it for a teammate, which avoids us too.
    pub(super) fn feed_forward(&self, o: &Obstacle) -> f32 {
        match o.source() {
            ObstacleSource::Teammate(_) => self.params.teammate_share,
            _ => 1.0,
        }
    }
}

/// Rules 5 and 6 for one obstacle: its velocity plus the direction of its field at `rel_pos`,
/// at the field's speed within [min_speed, speed_cap], the world speed capped at `cruise`.
#[allow(clippy::too_many_arguments)]
pub(super) fn cycle_velocity(
    p: Vec2,
    centre: Vec2,
    r: f32,
    o: &Obstacle,
    rotation: Rotation,
    goal_dir: Vec2,
    speed_cap: f32,
    min_speed: f32,
    cruise: f32,
    feed: f32,
    factors: CycleFactors,
) -> Vec2 {
    // Eq. 5 / eq. 8 round the cycle's centre, by the one implementation of the paper's field
    // (θ0 = 0: a circular cycle's field does not depend on it, see `LimitCycle`). A cycle that
    // does not validate (a radius beyond 1 km) has no field here: the robot leaves sideways.
    let f = LimitCycle::new_checked(centre, r, factors.rho, factors.gamma, rotation)
        .map_or(Vec2::zeros(), |cycle| cycle.velocity(p));
    let fnorm = norm(f);
    let dir = if fnorm > 1e-6 && fnorm.is_finite() {
        f / fnorm
    } else {
        // On the core point itself the field vanishes: leave sideways, on the chosen side.
        let right = Vec2::new(goal_dir.y, -goal_dir.x);
        if rotation == Rotation::CounterClockwise {
            right
        } else {
            -right
        }
    };
    let speed = if fnorm.is_finite() {
        fnorm.clamp(min_speed, speed_cap.max(min_speed))
    } else {
        speed_cap
    };
    let vo = o.velocity() * feed;
    let world = vo + dir * speed;
    let world_speed = norm(world);
    if world_speed <= cruise {
        return world;
    }
    // Largest λ ≤ speed with |vo + λ dir| = cruise, keeping the relative direction.
    let b = vo.dot(&dir);
    let c = vo.norm_squared() - cruise * cruise;
    let disc = b * b - c;
    if c <= 0.0 && disc >= 0.0 {
        let lambda = (-b + crate::fastmath::sqrt(disc)).clamp(0.0, speed);
        let v = vo + dir * lambda;
        if norm(v) <= cruise * 1.0001 {
            return v;
        }
    }
    // The obstacle outruns the robot: the direction cannot be kept, only the speed limit.
    world * (cruise / world_speed)
}
