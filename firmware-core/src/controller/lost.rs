//! When a robot is lost, and what it does then.

use super::{Controller, Localization};
use crate::geometry::Pose;
use crate::motion::Demand;
use protocol::Role;

/// How far ahead of its heading a lost robot aims its turn, radians (it turns at its limit).
const LOOK_ROUND_RAD: f32 = 1.0;

impl<const N: usize> Controller<N> {
    /// Whether the robot is lost, with hysteresis: below `lost_validity` it is, above
    /// `found_validity` it is not. Only an independent robot whose q comes from its own filter
    /// can be lost: it has landmarks to find itself on. A dependent robot's q is low whenever no
    /// teammate is in view, which is often in formation, and stopping it would stall the team;
    /// it keeps following the formation on odometry.
    pub(super) fn update_lost(&mut self, q: f32) -> bool {
        // A robot started at a known pose is not lost before its first sighting (q is at its
        // floor then by definition); one started anywhere is, until it has found itself.
        let known_start = matches!(
            self.config.localization,
            Localization::Filter { start: Some(_) }
        );
        let own_q = self.config.fixed_validity.is_none()
            && self.config.protocol.role == Role::Independent
            && matches!(self.config.localization, Localization::Filter { .. })
            && (self.filter.last_sighting().is_some() || !known_start);
        self.lost = own_q
            && if self.lost {
                q < self.config.found_validity
            } else {
                q < self.config.lost_validity
            };
        self.lost
    }

    /// Lost: stop and look round (turning in place brings landmarks and teammates into the
    /// camera's view, so the filter can find itself again). The step says nothing of where the
    /// robot is meanwhile: a wrong pose broadcast would pull the whole team after it.
    pub(super) fn lost_demand(&mut self, estimate: Pose) -> Demand {
        self.holding = true;
        Demand::Pose(Pose::new(
            estimate.x,
            estimate.y,
            estimate.theta + LOOK_ROUND_RAD,
        ))
    }
}
