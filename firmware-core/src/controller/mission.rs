//! The team's mission behaviour of the paper's corridor run (Section 4.2): when an independent
//! robot's laser shows a passage too narrow for the formation ahead, the team switches to single
//! file; when the last robot is through, it tells the team, and the formation is restored.
//!
//! Rules, so that every robot reaches the same decision from the frames it has:
//!
//! - **Detection**: an independent robot with a scan looks `lookahead_m` ahead along the
//!   direction of travel for a free width below the formation's width across that direction
//!   plus `clearance_m`; on finding one it broadcasts [`EventKind::NarrowPassageAhead`].
//! - **Commands** come from one robot only, the *mission leader*: the live independent robot
//!   with the lowest id (by the heartbeats heard). It switches the team to `PassagePolicy::shape`
//!   on the first report of a passage, and remembers the formation to restore.
//! - **Cleared**: a robot is through when it is `past_m` beyond the passage's centre along the
//!   direction of travel. A robot that is through and knows every live teammate to be through
//!   (their heartbeats) broadcasts [`EventKind::PassageCleared`] once; the leader, on hearing it
//!   (or finding it so itself), restores the formation.
//! - **The way through**: the route gives only the corridor's direction. While a passage is
//!   held, the independent robots carry the formation's centre along the route shifted across
//!   it to the passage's centre ([`Protocol::set_route_offset`]), and back onto the route once
//!   it is cleared. Every robot holds the same passage of a narrowing (reports whose centres lie
//!   less than the detector's look-ahead apart along the way), by one rule applied to the reports it
//!   heard and its own: the passage nearer the route line wins; two whose distances to it differ
//!   by less than the avoider's safety margin are equally near, and then the one on the
//!   right-hand side of the direction of travel wins ("keep right"); on the same side, the lower
//!   reporter id's.
//! - **Dead end**: an independent robot whose laser shows, for [`CONFIRM_SCANS`] scans in a row
//!   and before the route's end, a place ahead where no usable interval is as wide as the
//!   narrowest formation (one body and the avoider's margins on either side: 2 (r + m)) stops
//!   the route and broadcasts [`EventKind::ObstacleAhead`] there once; every robot that hears it
//!   stops its route too and reports the dead end. The formation protocol runs on: the team
//!   holds its formation where it stopped.
//!
//! The mission owns the team's events ([`EventKind`]: halt, resume, goal reached, the passage
//! events) and the route-speed share; it reads the [`Protocol`] but never changes it. What it
//! decides is a [`MissionOutput`] that the Controller applies, so the formation state changes in
//! one place.
//!
//! The narrow passages and dead ends found by the laser are the `corridor` cargo feature's
//! (see [`CORRIDOR`]); the team's other events and the route-speed share are always built.

use super::config::ControllerConfig;
use crate::avoidance::perception::{BeamMask, Widths, detect_way_ahead_masked};
use crate::config::MAX_ROBOTS;
use crate::formation::{Protocol, Route};
use crate::geometry::{Pose, Vec2, cross, norm};
use crate::sensors::RangeScan;
use protocol::{Coord, EventKind, Frame, Length, Message, RobotId, Role, Shape};

/// Whether the corridor behaviour is built (the `corridor` feature). Without it a mission is the
/// team's events of halt, resume, goal reached and dead end heard, and the route-speed share: no
/// passage is looked for, held, switched for or reported cleared, and a teammate's passage
/// reports are not acted on (the config's passage detection is refused by
/// [`ControllerConfig::validate`]).
pub const CORRIDOR: bool = cfg!(feature = "corridor");

/// Scans in a row that must show the same narrow passage before the team is told.
pub const CONFIRM_SCANS: u8 = 3;
/// Sightings of a passage within this of each other are the same passage, metres.
const CONFIRM_RADIUS_M: f32 = 0.5;
/// The laser must face within this of the direction of travel, radians (its field covers the way).
const FACING_RAD: f32 = 0.6;

/// What a step of the mission reads.
#[derive(Debug, Clone, Copy)]
pub struct MissionInput<'a> {
    /// This robot's pose estimate.
    pub estimate: Pose,
    /// The frames received this step.
    pub inbox: &'a [Frame],
    /// A fresh scan, with the beams that its teammate mask hides.
    pub scan: Option<(&'a RangeScan, &'a BeamMask)>,
    /// The live teammates.
    pub live: &'a [LiveTeammate],
}

/// What a step of the mission asks for.
#[derive(Debug, Clone, Default)]
pub struct MissionOutput {
    /// Team events to broadcast.
    pub send: heapless::Vec<Message, 2>,
    /// This robot reported a passage ahead.
    pub passage_ahead: bool,
    /// This robot reported the passage cleared.
    pub passage_cleared: bool,
    /// This robot found, or heard of, a dead end ahead: the route stops (once).
    pub dead_end: bool,
    /// Formation commands to issue, in order; when one fails, the rest are dropped and
    /// [`Mission::command_failed`] told.
    pub commands: heapless::Vec<FormationRequest, 2>,
    /// A teammate's halt (`true`) or resume (`false`), the last heard this step.
    pub halt: Option<bool>,
    /// A teammate reported the goal reached: the route ends.
    pub goal_reached: bool,
    /// This robot's share of the route speed, m/s (an independent robot on a route).
    pub route_speed: Option<f32>,
}

/// A formation command the mission asks for: `Formation::new(shape, members, scale)` at
/// `heading`, with the protocol's ε.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FormationRequest {
    /// The shape.
    pub shape: Shape,
    /// Its members.
    pub members: u8,
    /// Its scale, metres.
    pub scale: f32,
    /// Its heading, radians.
    pub heading: f32,
    /// What the mission remembered in asking, undone if the command fails.
    then: Remembered,
}

/// The mission's memory that a command changed.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Remembered {
    /// The formation to restore after the passage.
    Restore,
    /// The restore done: the formation to restore forgotten (kept in `Mission::undo`).
    Restored,
}

/// The formation to restore: shape, scale, heading, members.
type Restore = (Shape, f32, f32, usize);

#[derive(Debug, Clone, Copy, PartialEq)]
struct Passage {
    centre: Vec2,
    /// Unit vector of the direction of travel through it.
    direction: Vec2,
    /// From the route's nearest point to the centre (zero without a route).
    offset: Vec2,
    /// Who reported it.
    reporter: RobotId,
    cleared_sent: bool,
}

impl Passage {
    /// The gap rule of the module documentation: whether the team takes `self` rather than
    /// `other`, with distances to the route line equal within `tie_m`.
    fn preferred_to(&self, other: &Self, tie_m: f32) -> bool {
        let (mine, theirs) = (norm(self.offset), norm(other.offset));
        if (mine - theirs).abs() > tie_m {
            return mine < theirs;
        }
        let right = |p: &Self| cross(p.direction, p.offset) < 0.0;
        match (right(self), right(other)) {
            (true, false) => true,
            (false, true) => false,
            _ => self.reporter < other.reporter,
        }
    }

    /// Whether a passage centred at `centre` belongs to the same narrowing (`span_m`: see
    /// [`same_narrowing`]).
    fn same_narrowing(&self, centre: Vec2, span_m: f32) -> bool {
        same_narrowing(self.centre, self.direction, centre, span_m)
    }
}

/// Whether a passage centred at `centre` belongs to the narrowing of one centred at `held`
/// with direction of travel `direction`: their centres lie less than `span_m` apart along the
/// way. The span is the passage detector's look-ahead (`PassagePolicy::lookahead_m`): one
/// detection describes the narrowest way within one look-ahead, so two reports closer than that
/// along the way may be of the same narrowing, seen from different places; and a cleared
/// passage is not reported again while it is within one look-ahead behind.
fn same_narrowing(held: Vec2, direction: Vec2, centre: Vec2, span_m: f32) -> bool {
    (centre - held).dot(&direction).abs() < span_m
}

/// A teammate as the mission sees it: id, position, role.
pub type LiveTeammate = (RobotId, Vec2, Role);

/// The corridor state of one robot.
#[derive(Debug, Clone)]
pub struct Mission {
    route: Option<Route>,
    /// The route's speed, m/s (0 without a route).
    route_speed: f32,
    passage: Option<Passage>,
    /// The leader's memory of the formation to restore: shape, scale, heading, members.
    restore: Option<Restore>,
    /// What `restore` held before a restore was asked for, for [`Mission::command_failed`].
    undo: Option<Restore>,
    /// The last passage cleared, its centre and direction of travel: detections of its
    /// narrowing are the same passage seen again.
    last_cleared: Option<(Vec2, Vec2)>,
    /// A passage being confirmed, and in how many scans in a row it was seen.
    candidate: Option<Vec2>,
    sightings: u8,
    /// A blocked way being confirmed, and in how many scans in a row it was seen.
    blocked: Option<Vec2>,
    blocked_sightings: u8,
    /// The way is blocked, found or heard: the route is stopped.
    dead_end: bool,
}

impl Default for Mission {
    fn default() -> Self {
        Self::new()
    }
}

impl Mission {
    /// The shift of the route toward the passage held (zero without one).
    pub fn route_offset(&self) -> Vec2 {
        self.passage.map_or(Vec2::zeros(), |p| p.offset)
    }

    /// No route, no passage.
    pub const fn new() -> Self {
        Self {
            route: None,
            route_speed: 0.0,
            passage: None,
            restore: None,
            undo: None,
            last_cleared: None,
            candidate: None,
            sightings: 0,
            blocked: None,
            blocked_sightings: 0,
            dead_end: false,
        }
    }

    /// The route the team travels (for the direction of travel) and its speed, m/s.
    pub fn set_route(&mut self, route: Route, speed: f32) {
        self.route = Some(route);
        self.route_speed = speed;
    }

    /// A command of [`MissionOutput::commands`] failed: what the mission remembered in asking
    /// for it is undone.
    pub fn command_failed(&mut self, request: &FormationRequest) {
        self.restore = match request.then {
            Remembered::Restore => None,
            Remembered::Restored => self.undo,
        };
    }

    /// The route speed this robot carries: an independent robot on a route moves the team's
    /// centre alone with the other independent robots (updates toward each broadcaster cancel
    /// over a period), so each carries members / independents of the route speed, and the team
    /// travels at the route speed.
    fn route_share(&self, role: Role, live: &[LiveTeammate]) -> Option<f32> {
        if role != Role::Independent || self.route_speed <= 0.0 {
            return None;
        }
        let independents = 1 + live.iter().filter(|t| t.2 == Role::Independent).count();
        let members = 1 + live.len();
        let share = (members as f32 / independents as f32).min(4.0);
        Some(self.route_speed * share)
    }

    /// Whether a passage is being passed.
    pub fn in_passage(&self) -> bool {
        self.passage.is_some()
    }

    /// The direction of travel at `p`: along the route's nearest segment, else the formation's
    /// heading.
    fn direction(&self, p: Vec2, protocol: &Protocol) -> Vec2 {
        if let Some(dir) = self.route.as_ref().and_then(|r| r.direction_near(p)) {
            return dir;
        }
        let heading = protocol.formation().map_or(0.0, |(_, h)| h);
        let (s, c) = crate::avoidance::sin_cos(heading);
        Vec2::new(c, s)
    }

    /// The formation in force's width across `direction`, metres.
    fn width_across(protocol: &Protocol, direction: Vec2) -> f32 {
        let Some((formation, heading)) = protocol.formation() else {
            return 0.0;
        };
        let normal = Vec2::new(-direction.y, direction.x);
        let mut offsets = [Vec2::zeros(); MAX_ROBOTS];
        let n = formation.world_offsets(heading, &mut offsets);
        let (lo, hi) =
            offsets[..n]
                .iter()
                .fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), f| {
                    let s = f.dot(&normal);
                    (lo.min(s), hi.max(s))
                });
        if n == 0 { 0.0 } else { hi - lo }
    }

    fn is_leader(me: RobotId, role: Role, live: &[LiveTeammate]) -> bool {
        role == Role::Independent
            && me != RobotId::UNASSIGNED
            && live
                .iter()
                .all(|&(id, _, r)| r != Role::Independent || id > me)
    }

    /// A passage reported (by `reporter`, perhaps this robot): held if none is, or if it is of
    /// the held one's narrowing and the gap rule prefers it. True for a new narrowing.
    fn note_passage(
        &mut self,
        centre: Vec2,
        direction: Vec2,
        reporter: RobotId,
        tie_m: f32,
        span_m: f32,
    ) -> bool {
        if self
            .last_cleared
            .is_some_and(|(c, d)| same_narrowing(c, d, centre, span_m))
        {
            return false;
        }
        let offset = self
            .route
            .as_ref()
            .map_or(Vec2::zeros(), |r| centre - r.at(r.project(centre)));
        let new = Passage {
            centre,
            direction,
            offset,
            reporter,
            cleared_sent: false,
        };
        match self.passage {
            None => {
                self.passage = Some(new);
                true
            }
            Some(held) if held.same_narrowing(centre, span_m) && new.preferred_to(&held, tie_m) => {
                self.passage = Some(Passage {
                    cleared_sent: held.cleared_sent,
                    ..new
                });
                false
            }
            Some(_) => false,
        }
    }

    /// Whether `p` lies before the route's end (the way beyond it is not the team's).
    fn before_end(&self, p: Vec2) -> bool {
        self.route
            .as_ref()
            .is_some_and(|r| r.project(p) < r.length())
    }

    /// Counts a sighting at `seen` into `count`, the scans in a row that saw it near `at`.
    fn confirm(count: &mut u8, at: &mut Option<Vec2>, seen: Option<Vec2>) -> bool {
        *count = match (seen, *at) {
            (Some(p), Some(c)) if norm(p - c) < CONFIRM_RADIUS_M => count.saturating_add(1),
            (Some(_), _) => 1,
            (None, _) => 0,
        };
        *at = seen;
        *count >= CONFIRM_SCANS
    }

    /// One step: reads the team's events, the scan (with the beams its mask marks read as a
    /// teammate's), and the teammates' positions; asks, in `out`, for formation commands,
    /// events to send and what the team's events mean for the protocol.
    #[inline(never)] // Its scan reading's temporaries leave the stack before the step goes on.
    pub fn step(
        &mut self,
        input: &MissionInput<'_>,
        config: &ControllerConfig,
        protocol: &Protocol,
        out: &mut MissionOutput,
    ) {
        let MissionInput {
            estimate,
            inbox,
            scan,
            live,
        } = *input;
        let me = protocol.id();
        // A robot without an id speaks for no one: teammates drop everything but a slot claim
        // from `RobotId::UNASSIGNED`. It reports no passage and clears none.
        let speaks = me != RobotId::UNASSIGNED;
        let role = config.protocol.role;
        let policy = config.passage;
        let position = estimate.position();
        let direction = self.direction(position, protocol);
        let mut cleared_heard = false;
        out.route_speed = self.route_share(role, live);
        let tie_m = config.avoider.safety_margin;
        let span_m = policy.lookahead_m;

        for frame in inbox {
            if let Message::Event(kind) = &frame.message {
                match *kind {
                    EventKind::NarrowPassageAhead { x, y, .. } if CORRIDOR => {
                        let centre = Vec2::new(x.m(), y.m());
                        self.note_passage(centre, direction, frame.sender, tie_m, span_m);
                    }
                    EventKind::PassageCleared => cleared_heard = CORRIDOR,
                    EventKind::NarrowPassageAhead { .. } => {}
                    EventKind::Halt => out.halt = Some(true),
                    EventKind::Resume => out.halt = Some(false),
                    EventKind::GoalReached => out.goal_reached = true,
                    EventKind::ObstacleAhead { .. } => {
                        if !self.dead_end {
                            self.dead_end = true;
                            out.dead_end = true;
                        }
                    }
                }
            }
        }

        // Narrow passages are looked for outside one, in a formation other than single file; a
        // blocked way always.
        if let (true, Role::Independent, Some((scan, mask)), false) = (
            CORRIDOR && policy.detect && speaks,
            role,
            scan,
            self.dead_end,
        ) && let Some((formation, _)) = protocol.formation()
        {
            let looking = self.passage.is_none() && formation.shape() != policy.shape;
            let floor = 2.0 * (config.radius_m + config.avoider.safety_margin);
            let needed = if looking {
                Self::width_across(protocol, direction) + policy.clearance_m
            } else {
                floor
            };
            let heading = crate::fastmath::atan2(direction.y, direction.x);
            // Trust what the laser shows only when it looks the way the team travels, and when
            // several scans in a row agree. A gap narrower than one body and its margins is no
            // way (it is a wall seen through a teammate's shadow, or a dead end).
            let facing = crate::fastmath::wrap(estimate.theta - heading).abs() < FACING_RAD;
            let widths = Widths { min: needed, floor };
            // The way a blocked place must close: the route's (shifted to the passage held),
            // else the line of travel.
            let offset = self.passage.map_or(Vec2::zeros(), |p| p.offset);
            let along = self
                .route
                .as_ref()
                .map(|r| (r, r.project(position - offset)));
            let way_at = |d: f32| match along {
                Some((r, s)) => r.at(s + d) + offset,
                None => position + direction * d,
            };
            let way = if facing {
                let lookahead = policy.lookahead_m;
                detect_way_ahead_masked(scan, mask, estimate, heading, widths, lookahead, &way_at)
            } else {
                Default::default()
            };
            // A narrowing or a blocked place beside or behind a teammate may be made by that
            // teammate (its beams unmasked): either counts only ahead of the whole team, by the
            // margin a robot is through a passage by, and a dead end only before the route's end.
            let ahead_of_team = |b: Vec2| {
                let ahead = |p: Vec2| (b - p).dot(&direction) > policy.past_m;
                ahead(position) && live.iter().all(|&(_, p, _)| ahead(p))
            };
            let blocked = way
                .blocked
                .map(|b| b.centre)
                .filter(|&b| self.before_end(b) && ahead_of_team(b));
            let seen = way.narrow.filter(|p| looking && ahead_of_team(p.centre));
            let confirmed_blocked =
                Self::confirm(&mut self.blocked_sightings, &mut self.blocked, blocked);
            let confirmed_seen = Self::confirm(
                &mut self.sightings,
                &mut self.candidate,
                seen.map(|p| p.centre),
            );
            if let (true, Some(at)) = (confirmed_blocked, blocked) {
                self.dead_end = true;
                out.dead_end = true;
                if let (Ok(x), Ok(y)) = (Coord::from_m(at.x), Coord::from_m(at.y)) {
                    let _ = out
                        .send
                        .push(Message::Event(EventKind::ObstacleAhead { x, y }));
                }
            } else if let Some(p) = seen
                && confirmed_seen
                && self.note_passage(p.centre, direction, me, tie_m, span_m)
            {
                out.passage_ahead = true;
                if let (Ok(x), Ok(y), Ok(width)) = (
                    Coord::from_m(p.centre.x),
                    Coord::from_m(p.centre.y),
                    Length::from_m(p.width),
                ) {
                    let _ = out.send.push(Message::Event(EventKind::NarrowPassageAhead {
                        x,
                        y,
                        width,
                    }));
                }
            }
        }

        let leader = Self::is_leader(me, role, live);
        // The leader switches to single file once, remembering what to restore.
        if let (true, Some(passage), true, None) = (CORRIDOR, self.passage, leader, self.restore)
            && let Some((formation, heading)) = protocol.formation()
            && formation.shape() != policy.shape
        {
            let restore = (
                formation.shape(),
                formation.scale(),
                heading,
                formation.len(),
            );
            let heading_through = crate::fastmath::atan2(passage.direction.y, passage.direction.x);
            let request = FormationRequest {
                shape: policy.shape,
                members: restore.3 as u8,
                scale: policy.scale_m,
                heading: heading_through,
                then: Remembered::Restore,
            };
            if out.commands.push(request).is_ok() {
                self.restore = Some(restore);
            }
        }

        if let (true, Some(passage)) = (CORRIDOR, self.passage.as_mut()) {
            let through = |p: Vec2| (p - passage.centre).dot(&passage.direction) > policy.past_m;
            let all_through = through(position) && live.iter().all(|&(_, p, _)| through(p));
            if speaks && all_through && !passage.cleared_sent {
                passage.cleared_sent = true;
                out.passage_cleared = true;
                let _ = out.send.push(Message::Event(EventKind::PassageCleared));
                cleared_heard = true;
            }
        }
        if cleared_heard {
            if let Some(p) = self.passage.take() {
                self.last_cleared = Some((p.centre, p.direction));
            }
            if let (true, Some(restore)) = (leader, self.restore) {
                let (shape, scale, heading, members) = restore;
                let request = FormationRequest {
                    shape,
                    members: members as u8,
                    scale,
                    heading,
                    then: Remembered::Restored,
                };
                if out.commands.push(request).is_ok() {
                    self.undo = self.restore.take();
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::formation::ProtocolConfig;
    use protocol::{Body, Slot, Stamp, TeamKey};

    /// The span of one narrowing: the default look-ahead.
    const SPAN_M: f32 = super::super::config::PassagePolicy::DEFAULT.lookahead_m;

    fn event(sender: u8, index: u8, kind: EventKind) -> Frame {
        Frame {
            sender: RobotId(sender),
            stamp: Stamp {
                slot: Slot(1),
                index,
            },
            message: Message::Event(kind),
        }
    }

    fn step(mission: &mut Mission, inbox: &[Frame], role: Role) -> MissionOutput {
        let config = ControllerConfig::new(RobotId(0), role, Body::Wheeled, TeamKey([7; 16]));
        let protocol = Protocol::new(ProtocolConfig::new(RobotId(0), role, Body::Wheeled)).unwrap();
        let live = [(RobotId(1), Vec2::new(1.0, 0.0), Role::Dependent)];
        let input = MissionInput {
            estimate: Pose::default(),
            inbox,
            scan: None,
            live: &live,
        };
        let mut out = MissionOutput::default();
        mission.step(&input, &config, &protocol, &mut out);
        out
    }

    #[test]
    fn the_team_events_are_the_missions_and_the_last_halt_or_resume_holds() {
        let mut m = Mission::new();
        let halt_then_resume = [event(1, 0, EventKind::Halt), event(1, 1, EventKind::Resume)];
        let out = step(&mut m, &halt_then_resume, Role::Dependent);
        assert_eq!((out.halt, out.goal_reached), (Some(false), false));
        let out = step(&mut m, &[event(1, 0, EventKind::Halt)], Role::Dependent);
        assert_eq!(out.halt, Some(true));
        let out = step(
            &mut m,
            &[event(1, 0, EventKind::GoalReached)],
            Role::Dependent,
        );
        assert_eq!((out.halt, out.goal_reached), (None, true));
    }

    #[test]
    fn an_independent_robot_carries_members_over_independents_of_the_route_speed() {
        let mut m = Mission::new();
        assert_eq!(step(&mut m, &[], Role::Independent).route_speed, None);
        m.set_route(
            Route::new(&[Vec2::zeros(), Vec2::new(5.0, 0.0)]).unwrap(),
            0.3,
        );
        // Two members, one of them independent: it carries twice the speed.
        let share = step(&mut m, &[], Role::Independent).route_speed.unwrap();
        assert!((share - 0.6).abs() < 1e-6, "{share}");
        assert_eq!(step(&mut m, &[], Role::Dependent).route_speed, None);
    }

    #[test]
    fn every_robot_holds_the_same_gap_whatever_order_it_hears_the_reports_in() {
        let route = Route::new(&[Vec2::zeros(), Vec2::new(30.0, 0.0)]).unwrap();
        let along = Vec2::new(1.0, 0.0);
        // Two gaps of one narrowing, equally near the route within the 0.1 m tie, and the
        // north one reported twice.
        let reports = [
            (Vec2::new(15.0, 1.2), RobotId(0)),
            (Vec2::new(15.3, -1.25), RobotId(2)),
            (Vec2::new(15.1, 1.21), RobotId(1)),
        ];
        let held = |order: [usize; 3], tie: f32| {
            let mut m = Mission::new();
            m.set_route(route.clone(), 0.2);
            for i in order {
                m.note_passage(reports[i].0, along, reports[i].1, tie, SPAN_M);
            }
            let p = m.passage.unwrap();
            // A report of the next narrowing does not move the team off the one it holds.
            m.note_passage(
                Vec2::new(16.0 + SPAN_M, 0.1),
                along,
                RobotId(0),
                tie,
                SPAN_M,
            );
            assert_eq!(m.passage, Some(p));
            (p.centre, p.offset)
        };
        let orders = [
            [0, 1, 2],
            [0, 2, 1],
            [1, 0, 2],
            [1, 2, 0],
            [2, 0, 1],
            [2, 1, 0],
        ];
        // Keep right: the south gap.
        for order in orders {
            let (centre, offset) = held(order, 0.1);
            assert_eq!(centre, reports[1].0, "{order:?}");
            assert!((offset - Vec2::new(0.0, -1.25)).norm() < 1e-5, "{offset:?}");
        }
        // Without the tie the nearer wins, and of one gap's two reports the lower id's.
        for order in orders {
            assert_eq!(held(order, 0.0).0, reports[0].0, "{order:?}");
        }
    }

    #[test]
    fn a_passage_report_heard_is_held_only_where_the_corridor_mission_is_built() {
        let mut m = Mission::new();
        let (x, y) = (Coord::from_m(5.0).unwrap(), Coord::from_m(0.0).unwrap());
        let width = Length::from_m(1.0).unwrap();
        let report = [event(1, 0, EventKind::NarrowPassageAhead { x, y, width })];
        step(&mut m, &report, Role::Dependent);
        assert_eq!(m.in_passage(), CORRIDOR);
    }

    #[test]
    fn a_dead_end_heard_stops_the_route_once() {
        let mut m = Mission::new();
        let x = Coord::from_m(12.0).unwrap();
        let y = Coord::from_m(0.0).unwrap();
        let dead_end = [event(1, 0, EventKind::ObstacleAhead { x, y })];
        assert!(step(&mut m, &dead_end, Role::Dependent).dead_end);
        assert!(!step(&mut m, &dead_end, Role::Dependent).dead_end);
    }

    #[test]
    fn a_failed_command_undoes_what_the_mission_remembered() {
        let mut m = Mission::new();
        let restore = (Shape::Diamond, 1.0, 0.0, 4);
        let request = FormationRequest {
            shape: Shape::Diamond,
            members: 4,
            scale: 1.0,
            heading: 0.0,
            then: Remembered::Restored,
        };
        m.undo = Some(restore);
        m.command_failed(&request);
        assert_eq!(m.restore, Some(restore));
        m.command_failed(&FormationRequest {
            then: Remembered::Restore,
            ..request
        });
        assert_eq!(m.restore, None);
    }
}
