//! From a target to what the body is asked to do: the avoider's velocity, holding still, backing
//! off a contact, stopping when blind, what the avoider's stalls and give-ups are reported as, and
//! where a dependent legged robot faces.

use super::{Controller, StepEvents, mission};
use crate::avoidance::Steer;
use crate::fastmath;
use crate::geometry::Pose;
use crate::motion::Demand;
use crate::sensors::Contact;
use crate::time::Instant;
use protocol::{RobotId, Role};

use super::{BodySpec, Localization};

impl<const N: usize> Controller<N> {
    /// Where a dependent legged robot faces: toward its nearest independent teammate, whose
    /// markers are what it localizes on (eq. 4). A legged body steps along its velocity
    /// whichever way it faces, so it keeps that teammate in its camera's view instead of
    /// facing the way it walks, as the robots beside or ahead of the independent ones in a
    /// formation would, and losing sight of the team: it has nothing else to localize on (in
    /// the corridor run that loss drove dependent robots into the walls). The price is speed,
    /// since a legged body walks sideways slower than forward. `None` (face the way of travel)
    /// for every other robot, and when no independent teammate is live.
    pub(super) fn look_heading(
        &self,
        estimate: Pose,
        live: &[mission::LiveTeammate],
    ) -> Option<f32> {
        let sees = self.config.sees;
        let looks = self.config.protocol.role == Role::Dependent
            && matches!(self.config.body, BodySpec::Legged(_))
            && matches!(self.config.localization, Localization::Filter { .. })
            && (sees.single_colour || sees.sequenced_colour);
        if !looks {
            return None;
        }
        let me = estimate.position();
        live.iter()
            .filter(|t| t.2 == Role::Independent)
            .map(|t| t.1 - me)
            .filter(|d| d.norm_squared() > 1e-6)
            .min_by(|a, b| a.norm_squared().total_cmp(&b.norm_squared()))
            .map(|d| fastmath::atan2(d.y, d.x))
    }

    /// No laser scan for `blind_after` (or none yet): what the robot sees round it by laser is
    /// not known now.
    pub(super) fn scan_stale(&self, now: Instant) -> bool {
        self.last_scan_at == super::NOT_YET || now - self.last_scan_at > self.config.blind_after
    }

    /// Blind: no laser scan for `blind_after` and no teammate heard (`live` is empty: no
    /// heartbeat within `heartbeat_max_age`) in a team of more than one robot. Such a robot
    /// cannot see what it would avoid: it holds still (from the start of the run too, until it
    /// hears a teammate), and says so once each time it stays blind for `blind_after`.
    pub(super) fn update_blind(
        &mut self,
        now: Instant,
        live: &[mission::LiveTeammate],
        events: &mut StepEvents,
    ) -> bool {
        let after = self.config.blind_after;
        let no_scan = self.scan_stale(now);
        let alone = self.config.protocol.period_slots <= 1;
        if !(no_scan && live.is_empty() && !alone) {
            self.blind_since = super::NOT_YET;
            self.blind = false;
            return false;
        }
        if self.blind_since == super::NOT_YET {
            self.blind_since = now;
        }
        let since = self.blind_since;
        if !self.blind && now - since >= after {
            self.blind = true;
            events.blind = true;
        }
        self.stats.blind_steps = self.stats.blind_steps.saturating_add(1);
        true
    }

    #[allow(clippy::too_many_arguments)]
    pub(super) fn demand(
        &mut self,
        now: Instant,
        estimate: Pose,
        target: Option<Pose>,
        hold_still: bool,
        owner: Option<RobotId>,
        look: Option<f32>,
        contact: Option<Contact>,
        blind: bool,
        events: &mut StepEvents,
    ) -> Demand {
        self.avoider.set_id(self.link.sender());
        let Some(target) = target.filter(|t| t.is_finite() && !hold_still) else {
            self.holding = true;
            return Demand::HoldStill;
        };
        if blind {
            self.holding = true;
            return Demand::HoldStill;
        }
        if let Some(d) = self.handle_contact(now, estimate, contact, events) {
            return d;
        }
        if self.holding {
            // The time held still in the own slot is not a lack of progress (nor is it progress).
            self.avoider.resume(now);
            self.holding = false;
        }
        self.build_obstacles(now, estimate.position(), owner);
        let (target, blocked) = self.make_way(estimate.position(), target);
        let steer = self.avoider.steer(
            now,
            estimate,
            self.velocity,
            target.position(),
            &self.obstacles,
        );
        if self.avoider.stalls() != self.stalls_seen {
            self.stalls_seen = self.avoider.stalls();
            if !matches!(steer, Steer::Stuck(_)) {
                events.stalled = true;
                self.stats.stalls = self.stats.stalls.saturating_add(1);
            }
        }
        // A goal of its own (not a formation target, which falls inside obstacles on the way to
        // converging and is moved out as designed) inside a static obstacle.
        let blocked = blocked && matches!(self.task, super::Task::Goal(_));
        if blocked && !self.unreachable_told {
            // The goal as given lies inside a static obstacle: the robot goes as near as its
            // margin lets it, and says so once (until the goal is clear of it again).
            self.unreachable_told = true;
            events.unreachable = true;
            events.goal_blocked = true;
            self.stats.unreachable = self.stats.unreachable.saturating_add(1);
        }
        if !blocked && !matches!(steer, Steer::Stuck(_)) {
            self.unreachable_told = false;
        }
        match steer {
            Steer::Arrived => Demand::Pose(match look {
                Some(theta) => Pose::new(target.x, target.y, theta),
                None => target,
            }),
            Steer::Stuck(why) => {
                events.stuck = true;
                self.stats.stuck_steps = self.stats.stuck_steps.saturating_add(1);
                // Reported once a target, not retried until it moves.
                if !self.unreachable_told {
                    self.unreachable_told = true;
                    events.unreachable = true;
                    events.goal_blocked = why == crate::avoidance::StuckReason::GoalBlocked;
                    self.stats.unreachable = self.stats.unreachable.saturating_add(1);
                }
                Demand::HoldStill
            }
            Steer::Invalid => Demand::HoldStill,
            steer => {
                events.avoiding = matches!(steer, Steer::Avoiding { .. });
                Demand::Velocity {
                    velocity: steer.velocity(),
                    heading: look,
                }
            }
        }
    }
}
