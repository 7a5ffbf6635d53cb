//! What the robot avoids this step: the map's obstacles, the scan's (tracked, with their
//! velocities), its teammates as moving obstacles placed by what it senses of them before what
//! they broadcast; which laser beams are teammates; and formation targets kept out of safety
//! circles.
//!
//! # Teammates: sensed first, believed last
//! A teammate is placed, in this order of preference, by
//! 1. **a laser cluster attributed to it** (association, issue 22): a tracked scan circle is that
//!    teammate only if its measured centre lies within k·√(σ_me² + σ_them²) + slack of where the
//!    teammate's heartbeat puts it (both robots' uncertainty: see
//!    [`TeammateAvoidance`](super::TeammateAvoidance)) *and* its radius matches the teammate's body
//!    within the size tolerance and the beam spacing at its range. The teammate is then a disc
//!    at the cluster's measured centre, as large as the cluster or the body, whichever is larger,
//!    moving at its heartbeat's velocity. A cluster that matches no teammate stays a scan obstacle
//!    (with its tracked velocity), and a teammate that matches no cluster is still placed by its
//!    heartbeat: both are avoided.
//! 2. **a camera sighting of its marker** (range and bearing): where it is relative to this
//!    robot, whatever either belief says.
//! 3. **its heartbeat**, moved on by its velocity for its age, grown by how far it could have
//!    strayed since (an overdue heartbeat says less), and by k·√(σ_me² + σ_them²) (at most the
//!    inflation cap): the gap two beliefs give is wrong by about that much. After a touch (see
//!    the `contact` module) the heartbeat is corrected instead by the error the touch measured
//!    (where the touch put the teammate less where its heartbeat did), until the next touch of it.
//!
//! Each of 1-2 places the teammate for `seen_memory` after it was last sensed. Nothing is taken
//! out of the obstacles for being a teammate: an attributed cluster becomes the teammate's disc.
//! The beam mask, which only the narrow-passage detector reads (a teammate must not narrow a
//! passage), covers attributed clusters and clusters of a teammate's size near its believed
//! position, and never a return closer than the robot's stopping distance plus its safety
//! margin.
//!
//! # Robots of other teams, and no radio
//! Other teams' robots cannot be heard (a team's frames are authenticated with its key), so they
//! are avoided as what a laser sees of them: scan circles, re-seen every scan, followed by the
//! tracker. No key, no protocol between teams and no trust in another team's word is needed, and
//! it works as well against any moving thing that is not a robot. While no teammate is heard
//! (the radio is down) the tracked speeds also grow the circles by τ·|v| (eq. 5's radius); with
//! the radio up they do not (see `perceive_scan`), so another team's robot is avoided at the size
//! it is seen, re-placed at the scan rate. A robot without a laser sees no other team's robots;
//! the ones with lasers avoid it, and its bumpers catch the rest.

use super::{Controller, mission};
use crate::avoidance::{Obstacle, ObstacleSource, Shape};
use crate::config::MAX_ROBOTS;
use crate::fastmath;
use crate::geometry::{Pose, Vec2, norm};
use crate::sensors::{RangeScan, Sighting, SightingTarget};
use crate::time::Instant;
use protocol::{Heartbeat, RobotId};

/// How far beyond its safety circle a formation target is kept from a static obstacle, metres.
const STATIC_COMFORT_M: f32 = 0.2;

/// How far beyond its body a teammate's believed position may be from its cluster for the
/// passage detector's mask, metres: a heartbeat is a fraction of a second old.
const TEAMMATE_MASK_REACH_M: f32 = 0.3;

/// The most the association gate widens with both robots' uncertainty, metres: a teammate's
/// reach in the beam mask before association (its radius + 0.3 m, for the larger body), so a
/// cluster that mask would have hidden can still be recognised as the teammate.
pub(super) const ASSOCIATION_CAP_M: f32 = 0.5;

/// A touch gate: an uncapped uncertainty term, at least [`ASSOCIATION_CAP_M`] (the widest error
/// the Controller takes a belief to have), and the cap where the term is not a number (a σ
/// that is unknown or NaN).
pub(super) fn at_least_the_cap(term: f32) -> f32 {
    if term.is_finite() {
        term.max(ASSOCIATION_CAP_M)
    } else {
        ASSOCIATION_CAP_M
    }
}

/// How fast a teammate may stray from its last heartbeat's velocity, m/s, and how much its disc
/// may grow from that, metres (see `build_obstacles`).
const TEAMMATE_STRAY_M_S: f32 = 0.2;
const TEAMMATE_STRAY_MAX_M: f32 = 0.3;

/// A broadcast uncertainty's worst-axis σ, metres; infinite when its code says "unknown" (the
/// code's largest value is no measurement). Codes are monotone in σ.
pub(super) fn worst_sigma_m(u: &protocol::PoseUncertainty) -> f32 {
    let worst = u.sigma_x.code().max(u.sigma_y.code());
    if worst == protocol::Sigma::UNKNOWN.code() {
        f32::INFINITY
    } else {
        protocol::Sigma::from_code(worst).m()
    }
}

impl<const N: usize> Controller<N> {
    /// A teammate's body radius, from its heartbeat (frame v2 carries it, rounded up): the one
    /// place that reads it.
    pub(super) fn teammate_radius(&self, hb: &Heartbeat) -> f32 {
        hb.radius.m()
    }

    /// A teammate's body radius by id: from its heartbeat if one was heard, else the largest
    /// heard from any teammate (or this robot's own, if none was).
    pub(super) fn teammate_radius_of(&self, id: RobotId) -> f32 {
        match self.teammates.get(id.index()).and_then(|t| t.heartbeat) {
            Some((hb, _)) => self.teammate_radius(&hb),
            None => self
                .teammates
                .iter()
                .filter_map(|t| t.heartbeat.map(|(hb, _)| self.teammate_radius(&hb)))
                .fold(self.config.radius_m, f32::max),
        }
    }

    /// A teammate's position σ, metres: the worst-axis σ of its latest heartbeat, else of the
    /// covariance it last broadcast with its pose; `None` when it has said it does not know, or
    /// nothing.
    pub(super) fn teammate_sigma(&self, i: usize) -> Option<f32> {
        let mate = self.teammates.get(i)?;
        if let Some((hb, _)) = mate.heartbeat {
            return (hb.sigma != protocol::Sigma::UNKNOWN).then(|| hb.sigma.m());
        }
        let belief = mate.belief?;
        Some(fastmath::sqrt(belief.covariance.max_eigenvalue().max(0.0)))
    }

    /// The uncertainty term k·√(σ_me² + σ_them²), at most `cap` (and `cap` when the teammate
    /// has not said its σ).
    fn uncertainty_within(&self, i: usize, cap: f32) -> f32 {
        let t = &self.config.teammate_avoidance;
        let Some(them) = self.teammate_sigma(i) else {
            return cap;
        };
        let rel = fastmath::sqrt(self.sigma_me * self.sigma_me + them * them);
        (t.sigma_k * rel).min(cap)
    }

    /// By how much a heartbeat-only teammate's disc grows: the uncertainty term within the
    /// inflation cap.
    fn uncertainty_m(&self, i: usize) -> f32 {
        self.uncertainty_within(i, self.config.teammate_avoidance.inflation_cap_m)
    }

    /// The association gate's width beyond its slack: the uncertainty term within
    /// [`ASSOCIATION_CAP_M`]. A wide gate risks only taking an unknown body for a teammate, which
    /// is then still avoided where the laser sees it.
    pub(super) fn association_width_m(&self, i: usize) -> f32 {
        self.uncertainty_within(i, ASSOCIATION_CAP_M)
    }

    /// How far a touch that nothing else explains may be from teammate `i`'s believed surface
    /// and still be taken for it, beyond the reach slack: the association cap (the widest error
    /// the Controller takes a belief to have), or the uncertainty term uncapped where that is
    /// wider. A touch is certain to be of some body, and the two beliefs' error is what it
    /// measures, however large the robots say it is.
    pub(super) fn touch_gate_m(&self, i: usize) -> f32 {
        // Uncapped, `uncertainty_within` is infinite for a teammate that has not said its σ
        // and for this robot's own unknown σ (and NaN for a NaN σ, which `min` passes over):
        // those fall to the cap.
        at_least_the_cap(self.uncertainty_within(i, f32::INFINITY))
    }

    /// How far from the obstacles' surfaces a touch may be and still be of one of them, metres.
    pub(super) fn teammate_reach_slack(&self) -> f32 {
        let t = &self.config.teammate_avoidance;
        t.association_slack_m + t.inflation_cap_m
    }

    /// Where teammate `id`'s latest live heartbeat puts it now (moved on by its velocity).
    pub(super) fn believed_teammate(&self, now: Instant, id: RobotId) -> Option<Vec2> {
        let (hb, at) = self.teammates.get(id.index())?.heartbeat?;
        let age = now - at;
        if age > self.config.heartbeat_max_age {
            return None;
        }
        let v = Vec2::new(hb.vx.m_s(), hb.vy.m_s());
        Some(Vec2::new(hb.x.m(), hb.y.m()) + v * age.secs_f32().clamp(0.0, 1.0))
    }

    /// A target inside an obstacle's safety circle cannot be reached: the limit cycle would carry
    /// the robot round a teammate without end, ever farther from the formation, and a static
    /// obstacle would stop it for good. Before a formation has converged, or where it passes
    /// obstacles, targets do fall there; so the target is moved to the nearest point outside the
    /// safety circle (two passes, for targets between two obstacles): the robot goes as close as
    /// it can, and position feedback (eq. 10 from its current estimate) takes it from there.
    ///
    /// Also returns whether the target lay inside a static obstacle's safety circle (a map
    /// obstacle or a wall, not a teammate nor a scan circle that may be a body at rest): a target
    /// that cannot be reached as given, which the Controller reports.
    pub(super) fn make_way(&self, me: Vec2, target: Pose) -> (Pose, bool) {
        let mut goal = target.position();
        let mut blocked = false;
        for _ in 0..2 {
            for o in self.obstacles.as_slice() {
                let core = o.core_point(goal);
                // Static obstacles get a comfort band as well around a formation target: a target
                // just outside the safety circle draws the straight path into the obstacle's
                // cycle, and a robot carried round a wall's cycle would carry the formation with
                // it (position feedback). Not round a goal of the robot's own, which it is to come
                // as near to as its margin lets it (rule 1 shrinks the cycle to reach it).
                let comfort = match (o.source(), self.task) {
                    (ObstacleSource::Teammate(_), _) | (_, super::Task::Goal(_)) => 0.0,
                    _ => STATIC_COMFORT_M,
                };
                let contact_free =
                    o.size() + self.config.radius_m + self.config.avoider.safety_margin;
                let safety = contact_free + comfort;
                let away = goal - core;
                let d = norm(away);
                if d < contact_free && matches!(o.source(), ObstacleSource::Map(_)) {
                    blocked = true;
                }
                if d < safety {
                    let dir = if d > 1e-3 {
                        away / d
                    } else {
                        (me - core) / norm(me - core).max(1e-3)
                    };
                    goal = core + dir * (safety + 0.01);
                }
            }
        }
        (Pose::new(goal.x, goal.y, target.theta), blocked)
    }

    /// A new scan: its obstacles (every return covered), tracked for their velocities, its
    /// circles attributed to teammates where they match one, and the beam mask of the attributed
    /// ones for the passage detector (see the module documentation).
    #[inline(never)] // The scan's temporaries leave the stack before the step goes on.
    pub(super) fn perceive_scan(
        &mut self,
        now: Instant,
        scan: &RangeScan,
        pose: Pose,
        live: &[mission::LiveTeammate],
    ) {
        self.last_scan_at = now;
        self.scan_obstacles.clear();
        self.scan_mask.clear();
        let _ = crate::avoidance::perception::extract_obstacles(
            scan,
            pose,
            &self.config.extract,
            &mut self.scan_obstacles,
        );
        // Tracked speeds grow the scan's circles (eq. 5's radius) while no teammate is heard:
        // then the robots around are what the laser sees. With the radio up they are placed by
        // their heartbeats, and the speeds of what else the scan holds (the ends of walls seen
        // at a grazing angle slide along them with the robot's view) would only push a team
        // travelling beside a wall apart.
        let lead = if live.is_empty() {
            self.config.avoider.reaction_time
        } else {
            0.0
        };
        let tracks = self
            .tracker
            .update(now, &self.config.tracker, lead, &mut self.scan_obstacles);
        self.attribute(now, pose.position(), scan.angle_increment, live);
        // An attributed circle becomes its teammate's disc: where the laser saw it, at least as
        // large as its body, moving at its heartbeat's velocity.
        for (i, k) in tracks.iter().enumerate() {
            let Some(id) = k
                .and_then(|k| self.tracker.tracks().get(k as usize))
                .filter(|t| t.last_seen == now)
                .and_then(|t| t.teammate)
            else {
                continue;
            };
            let Some(&o) = self.scan_obstacles.as_slice().get(i) else {
                continue;
            };
            let (velocity, body) = match self.teammates.get(id.index()).and_then(|t| t.heartbeat) {
                Some((hb, _)) => (
                    Vec2::new(hb.vx.m_s(), hb.vy.m_s()),
                    self.teammate_radius(&hb),
                ),
                None => (o.velocity(), o.size()),
            };
            let centre = o.core_point(pose.position());
            if matches!(o.shape(), Shape::Circle { .. }) {
                let range = norm(centre - pose.position());
                self.consider_placement(now, id, centre, range, scan.angle_increment, live);
            }
            if let Ok(mate) =
                Obstacle::circle(ObstacleSource::Teammate(id), centre, o.size().max(body))
                    .and_then(|m| m.with_velocity(velocity))
                && let Some(slot) = self.scan_obstacles.as_mut_slice().get_mut(i)
            {
                *slot = mate;
            }
        }
        self.mask_teammates(now, scan, pose, live);
    }

    /// Association (see the module documentation): for each live teammate, the best-fitting
    /// circle of this scan, if any fits; a cluster attributed before keeps its teammate only while
    /// it still fits.
    fn attribute(
        &mut self,
        now: Instant,
        me: Vec2,
        angle_increment: f32,
        live: &[mission::LiveTeammate],
    ) {
        let inflate = self.config.extract.inflate;
        let t = self.config.teammate_avoidance;
        // Scan tracks lose an identity this scan does not confirm (camera tracks keep theirs).
        for tr in self.tracker.tracks_mut() {
            if tr.last_seen == now && now - tr.identified_at() > t.seen_memory {
                tr.teammate = None;
            }
        }
        for &(id, believed, _) in live {
            let i = id.index();
            let Some((hb, _)) = self.teammates.get(i).and_then(|m| m.heartbeat) else {
                continue;
            };
            let radius = self.teammate_radius(&hb);
            let gate = self.association_width_m(i) + t.association_slack_m;
            let mut best: Option<(usize, f32)> = None;
            for (k, tr) in self.tracker.tracks().iter().enumerate() {
                if tr.last_seen != now || tr.teammate.is_some_and(|other| other != id) {
                    continue;
                }
                let d = norm(tr.position - believed);
                let range = norm(tr.position - me);
                let size_tol = t.size_tolerance_m.max(2.0 * range * angle_increment);
                let size_ok = (tr.radius() - inflate - radius).abs() <= size_tol;
                if d <= gate && size_ok && best.is_none_or(|(_, b)| d < b) {
                    best = Some((k, d));
                }
            }
            if let Some(tr) = best.and_then(|(k, _)| self.tracker.tracks_mut().get_mut(k)) {
                tr.identify(id);
            }
        }
    }

    /// The beam mask for the passage detector (a teammate must not narrow a passage): the
    /// returns of this scan's attributed clusters, and of clusters of a teammate's size within
    /// the geometric reach of its believed position (its radius + 0.3 m + the uncertainty
    /// term): the passage detector is no safety filter, and a teammate whose belief is off by
    /// more than the association gate must not read as a wall across the way either. Never a
    /// return within the stopping distance plus the safety margin; and the avoider gets every
    /// return whatever is masked here.
    fn mask_teammates(
        &mut self,
        now: Instant,
        scan: &RangeScan,
        pose: Pose,
        live: &[mission::LiveTeammate],
    ) {
        let speed = norm(self.velocity);
        let near = self.config.radius_m
            + self.config.avoider.safety_margin
            + speed * speed / (2.0 * self.config.avoider.arrive_decel);
        let tol = self.config.teammate_avoidance.size_tolerance_m;
        let inflate = self.config.extract.inflate;
        let mut discs: heapless::Vec<(Vec2, f32), { crate::config::MAX_TRACKS }> =
            heapless::Vec::new();
        for tr in self.tracker.tracks() {
            if tr.last_seen != now {
                continue;
            }
            let body_near_belief = || {
                live.iter().any(|&(id, believed, _)| {
                    let r = self.teammate_radius_of(id);
                    let reach = r + TEAMMATE_MASK_REACH_M + self.association_width_m(id.index());
                    (tr.radius() - inflate - r).abs() <= tol.max(0.5 * r)
                        && (tr.position - believed).norm_squared() <= reach * reach
                })
            };
            if tr.teammate.is_some() || body_near_belief() {
                let _ = discs.push((tr.position, tr.radius() + tol));
            }
        }
        if discs.is_empty() {
            return;
        }
        let (mut s, mut c) = crate::avoidance::sin_cos(pose.theta + scan.angle_min);
        let (ds, dc) = crate::avoidance::sin_cos(scan.angle_increment);
        for (k, &r) in scan.ranges.iter().enumerate() {
            if r.is_finite() && r < scan.max_range && r > near {
                let hit = pose.position() + Vec2::new(c, s) * r;
                if discs
                    .iter()
                    .any(|&(centre, reach)| (centre - hit).norm_squared() <= reach * reach)
                {
                    self.scan_mask.insert(k);
                }
            }
            // Rotate (c, s) by one beam.
            (c, s) = (c * dc - s * ds, s * dc + c * ds);
        }
    }

    /// A camera frame: every teammate whose marker gives a range and a bearing is placed where
    /// it is relative to this robot (see the module documentation).
    pub(super) fn see_teammates(&mut self, now: Instant, pose: Pose, sightings: &[Sighting]) {
        for s in sightings {
            let (SightingTarget::Robot(id), Some(bearing)) = (s.target, s.bearing_rad) else {
                continue;
            };
            if !s.is_valid() || id == self.link.sender() || id.index() >= MAX_ROBOTS {
                continue;
            }
            let (sin, cos) = crate::avoidance::sin_cos(pose.theta + bearing);
            let at = pose.position() + Vec2::new(cos, sin) * s.range_m;
            let r = self.teammate_radius_of(id);
            self.tracker
                .observe_identified(now, &self.config.tracker, id, at, r);
        }
    }

    /// The obstacles of this step: the map's, the scan's, the touched places, and every
    /// teammate, sensed or heard (see the module documentation). The owner of the slot holds
    /// still (every robot knows the schedule), so its heartbeat's velocity is not carried
    /// forward: it has stopped where it was.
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
        self.push_touch_obstacles(now, me);
        let own = self.link.sender();
        let memory = self.config.teammate_avoidance.seen_memory;
        let mut placed = [false; MAX_ROBOTS];
        for o in self.scan_obstacles.as_slice() {
            if let ObstacleSource::Teammate(id) = o.source()
                && let Some(p) = placed.get_mut(id.index())
            {
                *p = true;
            }
        }
        let params = self.config.tracker;
        for tr in self.tracker.tracks() {
            let Some(id) = tr.teammate else { continue };
            if id == own
                || placed.get(id.index()).copied().unwrap_or(true)
                || now - tr.identified_at() > memory
                || now - tr.last_seen > memory
            {
                continue;
            }
            let heartbeat = self
                .teammates
                .get(id.index())
                .and_then(|t| t.heartbeat)
                .filter(|(_, at)| now - *at <= self.config.heartbeat_max_age);
            let velocity = match heartbeat {
                _ if owner == Some(id) => Vec2::zeros(),
                Some((hb, _)) => Vec2::new(hb.vx.m_s(), hb.vy.m_s()),
                None => tr.velocity_for(&params),
            };
            let radius = heartbeat
                .map_or(tr.radius(), |(hb, _)| self.teammate_radius(&hb))
                .max(tr.radius());
            let age = (now - tr.last_seen).secs_f32().clamp(0.0, 1.0);
            let centre = tr.position + velocity * age;
            if let Ok(o) = Obstacle::circle(ObstacleSource::Teammate(id), centre, radius)
                .and_then(|o| o.with_velocity(velocity))
            {
                let _ = self.obstacles.push_nearest(o, me);
                if let Some(p) = placed.get_mut(id.index()) {
                    *p = true;
                }
            }
        }
        for (i, t) in self.teammates.iter().enumerate() {
            let Some((hb, at)) = t.heartbeat else {
                continue;
            };
            let age = now - at;
            if i == own.index()
                || age > self.config.heartbeat_max_age
                || placed.get(i).copied().unwrap_or(true)
            {
                continue;
            }
            // A heartbeat overdue (heartbeats come every slot; frames were lost) says less and
            // less where the teammate is: its disc grows with the delay, by how far it could
            // have strayed from its broadcast velocity; and by both robots' uncertainty.
            let overdue = (age.secs_f32() - self.config.protocol.slot_length.secs_f32()).max(0.0);
            let stray = (overdue * TEAMMATE_STRAY_M_S).min(TEAMMATE_STRAY_MAX_M);
            let id = RobotId(i as u8);
            // A touch measured the beliefs' error: correct by it instead of inflating by the
            // beliefs' uncertainty, and grow by the touch's own (the bumper's bearing error).
            let touch = self.touch_offset(id);
            let inflation = if touch.is_some() {
                let (sin, _) = crate::avoidance::sin_cos(self.config.contact.bearing_error_rad);
                (self.config.radius_m + self.teammate_radius(&hb)) * sin
            } else {
                self.uncertainty_m(i)
            };
            let radius = self.teammate_radius(&hb) + stray + inflation;
            let offset = touch.unwrap_or(Vec2::zeros());
            let hb = Heartbeat {
                x: protocol::Coord::from_m(hb.x.m() + offset.x).unwrap_or(hb.x),
                y: protocol::Coord::from_m(hb.y.m() + offset.y).unwrap_or(hb.y),
                ..hb
            };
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

#[cfg(test)]
mod tests {
    use super::worst_sigma_m;
    use protocol::{Correlation, PoseUncertainty, Sigma};

    #[test]
    fn an_unknown_sigma_is_infinite_and_a_known_one_is_the_worse_axis() {
        let u = |x: u8, y: u8| PoseUncertainty {
            sigma_x: Sigma::from_code(x),
            sigma_y: Sigma::from_code(y),
            rho: Correlation::ZERO,
        };
        for code in 0..=255u8 {
            let known = code != Sigma::UNKNOWN.code();
            let got = worst_sigma_m(&u(code, 0));
            assert_eq!(got.is_finite(), known, "code {code}");
            assert_eq!(
                worst_sigma_m(&u(0, code)).to_bits(),
                got.to_bits(),
                "code {code}"
            );
            if known {
                assert_eq!(got, Sigma::from_code(code).m());
            }
        }
    }
}
