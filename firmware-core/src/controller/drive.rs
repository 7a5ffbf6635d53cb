//! From a target to what the body is asked to do: the avoider's velocity, holding still, and
//! where a dependent legged robot faces.

use super::{Controller, StepEvents, mission};
use crate::avoidance::Steer;
use crate::fastmath;
use crate::geometry::Pose;
use crate::motion::Demand;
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

    #[allow(clippy::too_many_arguments)]
    pub(super) fn demand(
        &mut self,
        now: Instant,
        estimate: Pose,
        target: Option<Pose>,
        hold_still: bool,
        owner: Option<RobotId>,
        look: Option<f32>,
        events: &mut StepEvents,
    ) -> Demand {
        let Some(target) = target.filter(|t| t.is_finite() && !hold_still) else {
            self.holding = true;
            return Demand::HoldStill;
        };
        if self.holding {
            // The time held still in the own slot is not a lack of progress.
            self.avoider.reset();
            self.holding = false;
        }
        self.build_obstacles(now, estimate.position(), owner);
        let target = self.make_way(estimate.position(), target);
        match self.avoider.steer(
            now,
            estimate,
            self.velocity,
            target.position(),
            &self.obstacles,
        ) {
            Steer::Arrived => Demand::Pose(match look {
                Some(theta) => Pose::new(target.x, target.y, theta),
                None => target,
            }),
            Steer::Stuck(_) => {
                events.stuck = true;
                self.stats.stuck_steps = self.stats.stuck_steps.saturating_add(1);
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
