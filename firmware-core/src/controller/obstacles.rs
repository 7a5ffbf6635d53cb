//! What the robot avoids this step: the map's obstacles, the scan's, and its teammates as moving
//! obstacles; which laser beams are teammates; and formation targets kept out of safety circles.

use super::{Controller, mission};
use crate::avoidance::Obstacle;
use crate::geometry::{Pose, Vec2};
use crate::sensors::RangeScan;
use crate::time::Instant;
use protocol::{Heartbeat, RobotId};

/// How far beyond its safety circle a formation target is kept from a static obstacle, metres.
const STATIC_COMFORT_M: f32 = 0.2;

/// How fast a teammate may stray from its last heartbeat's velocity, m/s, and how much its disc
/// may grow from that, metres (see `build_obstacles`).
const TEAMMATE_STRAY_M_S: f32 = 0.2;
const TEAMMATE_STRAY_MAX_M: f32 = 0.3;

impl<const N: usize> Controller<N> {
    /// A target inside an obstacle's safety circle cannot be reached: the limit cycle would carry
    /// the robot round a teammate without end, ever farther from the formation, and a static
    /// obstacle would stop it for good. Before a formation has converged, or where it passes
    /// obstacles, targets do fall there; so the target is moved to the nearest point outside the
    /// safety circle (two passes, for targets between two obstacles): the robot goes as close as
    /// it can, and position feedback (eq. 10 from its current estimate) takes it from there.
    pub(super) fn make_way(&self, me: Vec2, target: Pose) -> Pose {
        let mut goal = target.position();
        for _ in 0..2 {
            for o in self.obstacles.as_slice() {
                let core = o.core_point(goal);
                // Static obstacles get a comfort band as well: a target just outside the safety
                // circle draws the straight path into the obstacle's cycle, and a robot carried
                // round a wall's cycle would carry the formation with it (position feedback).
                let comfort = match o.source() {
                    crate::avoidance::ObstacleSource::Teammate(_) => 0.0,
                    _ => STATIC_COMFORT_M,
                };
                let safety =
                    o.size() + self.config.radius_m + self.config.avoider.safety_margin + comfort;
                let away = goal - core;
                let d = away.norm();
                if d < safety {
                    let dir = if d > 1e-3 {
                        away / d
                    } else {
                        (me - core) / (me - core).norm().max(1e-3)
                    };
                    goal = core + dir * (safety + 0.01);
                }
            }
        }
        Pose::new(goal.x, goal.y, target.theta)
    }

    /// Masks the scan's returns that are teammates (by their heartbeats): a teammate is avoided
    /// as a moving obstacle by its broadcast velocity, and must not narrow a passage.
    pub(super) fn mask_teammates(
        &mut self,
        scan: &RangeScan,
        pose: Pose,
        live: &[mission::LiveTeammate],
    ) {
        self.scan_mask.clear();
        if live.is_empty() {
            return;
        }
        let max = scan.max_range;
        // A teammate's position is a fraction of a second old: allow for that.
        let largest = self
            .teammates
            .iter()
            .filter_map(|t| t.heartbeat.map(|(hb, _)| hb.radius.m()))
            .fold(0.0, f32::max);
        let reach = largest + 0.3;
        let (mut s, mut c) = crate::avoidance::sin_cos(pose.theta + scan.angle_min);
        let (ds, dc) = crate::avoidance::sin_cos(scan.angle_increment);
        for (k, &r) in scan.ranges.iter().enumerate() {
            if r.is_finite() && r < max {
                let hit = pose.position() + Vec2::new(c, s) * r;
                if live
                    .iter()
                    .any(|t| (t.1 - hit).norm_squared() < reach * reach)
                {
                    self.scan_mask.insert(k);
                }
            }
            // Rotate (c, s) by one beam.
            (c, s) = (c * dc - s * ds, s * dc + c * ds);
        }
    }

    /// The obstacles of this step: the map's, the scan's, and every live teammate from its
    /// latest heartbeat. The owner of the slot holds still (every robot knows the schedule), so
    /// its heartbeat's velocity is not carried forward: it has stopped where it was.
    pub(super) fn build_obstacles(&mut self, now: Instant, me: Vec2, owner: Option<RobotId>) {
        self.obstacles.clear();
        for o in self
            .config
            .map_obstacles
            .iter()
            .chain(self.scan_obstacles.as_slice())
        {
            let _ = self.obstacles.push_nearest(*o, me);
        }
        let own = self.link.sender();
        for (i, t) in self.teammates.iter().enumerate() {
            let Some((hb, at)) = t.heartbeat else {
                continue;
            };
            let age = now - at;
            if i == own.index() || age > self.config.heartbeat_max_age {
                continue;
            }
            // A heartbeat overdue (heartbeats come every slot; frames were lost) says less and
            // less where the teammate is: its disc grows with the delay, by how far it could
            // have strayed from its broadcast velocity.
            let overdue = (age.secs_f32() - self.config.protocol.slot_length.secs_f32()).max(0.0);
            let stray = (overdue * TEAMMATE_STRAY_M_S).min(TEAMMATE_STRAY_MAX_M);
            let radius = hb.radius.m() + stray;
            let id = RobotId(i as u8);
            let hb = if owner == Some(id) {
                Heartbeat {
                    vx: protocol::Speed::ZERO,
                    vy: protocol::Speed::ZERO,
                    ..hb
                }
            } else {
                hb
            };
            if let Ok(o) = Obstacle::from_heartbeat(id, &hb, radius, age) {
                let _ = self.obstacles.push_nearest(o, me);
            }
        }
    }
}
