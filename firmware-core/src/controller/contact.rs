//! Touches: what the robot does when its bumpers feel a contact, and what it reports.
//!
//! A contact ([`crate::sensors::Contact`], from the base's bumpers through
//! [`crate::hal::Drive::contact`]) gives the bearing of the touch; the contact normal points the
//! other way. The robot then:
//!
//! 1. names what it touched: the obstacle of the last step whose surface is nearest the touch
//!    point, within the reach of both robots' uncertainty (a teammate by id, a map obstacle by
//!    its label); else the nearest teammate within k·√(σ_me² + σ_them²) of it, the error of the
//!    two beliefs; else the nearest map obstacle within k·σ_me (at least the association cap),
//!    this robot's own error; else the place itself;
//! 2. backs away along the normal ([`crate::motion::Demand::Retreat`]: a wheeled body reverses,
//!    it does not turn round first) for `backoff_m`, then goes on toward its target;
//! 3. corrects a touched teammate's heartbeat by where the touch says it is (beside this robot,
//!    both bodies' radii away: the difference is the error of the two beliefs) until it touches
//!    that teammate again; places a touched map obstacle, the whole of it, where the touch says
//!    (a pillar both radii away, a wall's surface through the touch point: the difference is
//!    this robot's own error) until the next touch replaces it; and keeps a touched place as a
//!    small obstacle for `memory` (times the contacts with it in the repeat window): the
//!    avoider then steers round where the body really is, whatever the beliefs say;
//! 4. reports: every new contact, a second contact with the same body within `repeat_window`,
//!    and a *pinned* robot (`pinned_after` contacts with one body within the window, or a contact
//!    that backing off does not clear). A pinned robot stops pushing: it holds still until the
//!    bumpers are clear, and backs off again when they are.
//!
//! Why bumpers, not laser returns inside the body: a laser sees only ahead (180°), most
//! dependent robots carry none, and the returns of a body pressed against the sensor fall below
//! its minimum range; every mobile base of the paper's kind has bumpers or stall detection, which
//! feel a touch from any side.

use super::Controller;
use super::io::StepEvents;
use crate::avoidance::{Obstacle, ObstacleSource, Shape};
use crate::fastmath;
use crate::geometry::{Pose, Vec2, norm};
use crate::motion::Demand;
use crate::sensors::Contact;
use crate::time::{Duration, Instant};
use protocol::RobotId;

/// Touches remembered at once.
const TOUCHES: usize = 2;

/// The radius of the disc a touched place is remembered as, metres: its surface is the touch
/// point.
const TOUCH_DISC_M: f32 = 0.05;

/// Two touches of "a place" closer than this are the same place, metres.
const SAME_PLACE_M: f32 = 0.3;

/// What a touch was of.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Touched {
    Teammate(RobotId),
    Map(u16),
    Place,
}

/// One remembered touch.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Touch {
    what: Touched,
    /// The centre of the disc the touched place is remembered as (its surface is the touch
    /// point), world frame of this robot's estimate.
    disc: Vec2,
    at: Instant,
    /// Contacts with this body within the repeat window.
    count: u8,
    /// For a teammate: where the touch puts it less where its heartbeat did, at the touch; for
    /// a map obstacle: where the touch puts its surface less where the map does.
    offset: Vec2,
}

/// A back-off in progress.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Backoff {
    normal: Vec2,
    from: Vec2,
    since: Instant,
}

/// The contact state of a Controller.
#[derive(Debug, Clone)]
pub(super) struct ContactState {
    touches: heapless::Vec<Touch, TOUCHES>,
    backing: Option<Backoff>,
    pinned: bool,
}

impl ContactState {
    pub(super) const fn new() -> Self {
        Self {
            touches: heapless::Vec::new(),
            backing: None,
            pinned: false,
        }
    }
}

impl<const N: usize> Controller<N> {
    /// Takes in this step's bumper reading (see the module documentation); returns the demand
    /// that overrides the avoider's while the robot backs off or is pinned.
    pub(super) fn handle_contact(
        &mut self,
        now: Instant,
        estimate: Pose,
        contact: Option<Contact>,
        events: &mut StepEvents,
    ) -> Option<Demand> {
        let policy = self.config.contact;
        let me = estimate.position();
        // A touched place is forgotten after a while; a touched teammate's or map obstacle's
        // correction is kept until a newer touch replaces it (see `touch_offset`).
        self.contact.touches.retain(|t| {
            let kept = policy.memory.micros().saturating_mul(i64::from(t.count));
            matches!(t.what, Touched::Teammate(_) | Touched::Map(_))
                || now - t.at <= policy.repeat_window.max(Duration::from_micros(kept))
        });
        let felt = contact.filter(Contact::is_valid);
        if let Some(c) = felt {
            let (s, co) = crate::avoidance::sin_cos(estimate.theta + c.bearing_rad);
            let toward = Vec2::new(co, s);
            let point = me + toward * self.config.radius_m;
            let normal = -toward;
            let what = self.touched(point);
            // A touched teammate is beside this robot, both radii away: how far its heartbeat
            // is from there is the error of the two beliefs, which the avoider corrects for
            // `memory` (see `build_obstacles`).
            let offset = match what {
                Touched::Teammate(id) => {
                    let r = self.teammate_radius_of(id);
                    let centre = me + toward * (self.config.radius_m + r);
                    self.believed_teammate(now, id)
                        .map_or(Vec2::zeros(), |believed| centre - believed)
                }
                // The map obstacle's surface is at the touch point: how far its believed
                // surface is from there is this robot's own error.
                Touched::Map(k) => self.map_obstacle(k).map_or(Vec2::zeros(), |o| {
                    map_offset(o, me, toward, self.config.radius_m)
                }),
                Touched::Place => Vec2::zeros(),
            };
            let new = self.contact.backing.is_none() && !self.contact.pinned;
            if new {
                events.contact = true;
                self.stats.contacts = self.stats.contacts.saturating_add(1);
                let same = self
                    .contact
                    .touches
                    .iter_mut()
                    .find(|t| same_body(t, what, point));
                let count = match same {
                    Some(t) => {
                        if now - t.at <= policy.repeat_window {
                            events.repeated_contact = true;
                            self.stats.repeated_contacts =
                                self.stats.repeated_contacts.saturating_add(1);
                            t.count = t.count.saturating_add(1);
                        } else {
                            t.count = 1;
                        }
                        t.disc = point - normal * TOUCH_DISC_M;
                        t.at = now;
                        t.offset = offset;
                        t.count
                    }
                    None => {
                        let touch = Touch {
                            what,
                            disc: point - normal * TOUCH_DISC_M,
                            at: now,
                            count: 1,
                            offset,
                        };
                        if self.contact.touches.push(touch).is_err()
                            && let Some(oldest) =
                                self.contact.touches.iter_mut().min_by_key(|t| t.at)
                        {
                            *oldest = touch;
                        }
                        1
                    }
                };
                if count >= policy.pinned_after {
                    self.pin(events);
                }
                self.contact.backing = Some(Backoff {
                    normal,
                    from: me,
                    since: now,
                });
            } else if let Some(b) = self.contact.backing.as_mut() {
                // Still pressed while backing off: back off from where it presses now; if that
                // goes on past the time the back-off needs, the robot is pinned.
                b.normal = normal;
                let needed = policy.backoff_m / policy.backoff_speed;
                if (now - b.since).secs_f32() > 2.0 * needed + 1.0 {
                    self.pin(events);
                }
            }
        }
        if self.contact.pinned {
            if felt.is_some() {
                self.holding = true;
                return Some(Demand::HoldStill);
            }
            // Clear again: back off once more, then go on.
            self.contact.pinned = false;
        }
        let b = self.contact.backing?;
        let needed = policy.backoff_m / policy.backoff_speed;
        let done = norm(me - b.from) >= policy.backoff_m
            || (now - b.since).secs_f32() > 2.0 * needed + 1.0;
        if done && felt.is_none() {
            self.contact.backing = None;
            // The time spent backing off is not a lack of progress (nor is it progress).
            self.avoider.resume(now);
            return None;
        }
        Some(Demand::Retreat {
            velocity: b.normal * policy.backoff_speed,
        })
    }

    fn pin(&mut self, events: &mut StepEvents) {
        if !self.contact.pinned {
            self.contact.pinned = true;
            events.pinned = true;
            self.stats.pinned = self.stats.pinned.saturating_add(1);
        }
    }

    /// What a touch at `point` was of: the obstacle of the last step whose surface is nearest
    /// it, if within the reach of both robots' uncertainty; else the nearest teammate within
    /// k·√(σ_me² + σ_them²) of it (`touch_gate_m`): where no map obstacle or scan circle
    /// explains a touch, a teammate whose belief is off is the body there, and correcting its
    /// place by the touch puts its disc where the touch was. The gate is the two beliefs' own
    /// error, not a fixed cap: two robots whose beliefs are a metre apart from the truth touch
    /// again and again if the touch is taken for a place, which is forgotten.
    fn touched(&self, point: Vec2) -> Touched {
        let reach = self.teammate_reach_slack();
        let mut best: Option<(f32, Touched)> = None;
        let mut mate: Option<(f32, RobotId)> = None;
        for o in self.obstacles.as_slice() {
            let what = match o.source() {
                ObstacleSource::Teammate(id) => Touched::Teammate(id),
                ObstacleSource::Map(k) => Touched::Map(k),
                ObstacleSource::Scan => Touched::Place,
            };
            let d = o.surface_distance(point).abs();
            if d <= reach && best.is_none_or(|(b, _)| d < b) {
                best = Some((d, what));
            }
            if let ObstacleSource::Teammate(id) = o.source()
                && d <= reach + self.touch_gate_m(id.index())
                && mate.is_none_or(|(b, _)| d < b)
            {
                mate = Some((d, id));
            }
        }
        match (best, mate) {
            (Some((_, w)), _) => w,
            (None, Some((_, id))) => Touched::Teammate(id),
            (None, None) => self.touched_map(point, reach),
        }
    }

    /// The map obstacle a touch that no obstacle of the step and no teammate explains was of:
    /// the nearest whose believed surface is within the reach slack plus this robot's own
    /// error (k·σ_me, at least the association cap), else a place. The map is right and the
    /// robot's belief is what is off, by as much as the touch measures.
    fn touched_map(&self, point: Vec2, reach: f32) -> Touched {
        let own = self.config.teammate_avoidance.sigma_k * self.sigma_me;
        let gate = reach + super::obstacles::at_least_the_cap(own);
        let mut best: Option<(f32, u16)> = None;
        for o in self.config.map_obstacles.iter() {
            let ObstacleSource::Map(k) = o.source() else {
                continue;
            };
            let d = o.surface_distance(point).abs();
            if d <= gate && best.is_none_or(|(b, _)| d < b) {
                best = Some((d, k));
            }
        }
        best.map_or(Touched::Place, |(_, k)| Touched::Map(k))
    }

    /// Map obstacle `o` where a touch put it: moved by `offset`, and a disc grown, as a touched
    /// teammate's, by what the bumper's bearing error makes of its place, (R_me + r)·sin of it.
    fn corrected_map_obstacle(&self, o: &Obstacle, offset: Vec2) -> Option<Obstacle> {
        match o.shape() {
            Shape::Circle { centre, radius } => {
                let (sin, _) = crate::avoidance::sin_cos(self.config.contact.bearing_error_rad);
                let grow = (self.config.radius_m + radius) * sin;
                Obstacle::circle(o.source(), centre + offset, radius + grow).ok()
            }
            Shape::Segment { .. } => o.translated(offset).ok(),
        }
    }

    /// The map obstacle labelled `Map(k)`.
    fn map_obstacle(&self, k: u16) -> Option<&Obstacle> {
        self.config
            .map_obstacles
            .iter()
            .find(|o| o.source() == ObstacleSource::Map(k))
    }

    /// The correction the last touch of teammate `id` gives its heartbeat's position, if any.
    ///
    /// It is kept, not forgotten after a time: the touch measured the difference of the two
    /// robots' belief errors, and those drift only as slowly as the beliefs do (robots that
    /// localize on the same few markers stay wrong by the same offset for minutes). A correction
    /// forgotten while the error remains sends the robot back into the same body; one outlived
    /// by a corrected belief misplaces the teammate by at most the old offset, and the next
    /// touch replaces it.
    pub(super) fn touch_offset(&self, id: RobotId) -> Option<Vec2> {
        self.contact
            .touches
            .iter()
            .find(|t| t.what == Touched::Teammate(id))
            .map(|t| t.offset)
    }

    /// Adds the obstacles the remembered touches of places make: a small disc just beyond each
    /// touch point, for `memory` (times the contacts with it) after the touch.
    pub(super) fn push_touch_obstacles(&mut self, now: Instant, me: Vec2) {
        let memory = self.config.contact.memory;
        for t in self.contact.touches.iter() {
            // A touched map obstacle is where the touch says, the whole of it, until the next
            // touch replaces the correction (as a teammate's, see `touch_offset`: the robot's
            // error drifts only as slowly as its belief does). A robot whose belief is off slides
            // along it, and would touch it again a little further on if only the touch point
            // were kept.
            if let Touched::Map(k) = t.what
                && norm(t.offset) > 1e-3
                && let Some(moved) = self
                    .map_obstacle(k)
                    .and_then(|o| self.corrected_map_obstacle(o, t.offset))
            {
                let _ = self.obstacles.push_nearest(moved, me);
            }
            // Each repeat makes the place remembered longer: a robot drawn back to the same
            // body (its belief is off, its target lies there) keeps off it for longer.
            let kept = Duration::from_micros(memory.micros().saturating_mul(i64::from(t.count)));
            if !matches!(t.what, Touched::Place | Touched::Map(_)) || now - t.at > kept {
                continue;
            }
            if let Ok(o) = Obstacle::circle(ObstacleSource::Scan, t.disc, TOUCH_DISC_M) {
                let _ = self.obstacles.push_nearest(o, me);
            }
        }
    }
}

/// By how much map obstacle `o` must move to touch a robot of radius `radius` at `me` in the
/// direction `toward` (unit): a disc's centre is then on that line, both radii away (two touching
/// discs), which places it in full; a wall's surface passes through the touch point, which
/// places it across (along it, a touch says nothing, nor does it matter for avoiding it).
fn map_offset(o: &Obstacle, me: Vec2, toward: Vec2, radius: f32) -> Vec2 {
    let point = me + toward * radius;
    match o.shape() {
        Shape::Circle { centre, radius: r } => me + toward * (radius + r) - centre,
        Shape::Segment { .. } => {
            let d = point - o.core_point(point);
            let dist = norm(d);
            if dist <= 1e-6 {
                return Vec2::zeros();
            }
            d * (1.0 - o.size() / dist)
        }
    }
}

fn same_body(t: &Touch, what: Touched, point: Vec2) -> bool {
    match (t.what, what) {
        (Touched::Place, Touched::Place) => {
            let d = point - t.disc;
            fastmath::sqrt(d.x * d.x + d.y * d.y) < SAME_PLACE_M
        }
        (a, b) => a == b,
    }
}
