//! Placing teammates by the laser (Section 2.2's collaborative localization, for robots that
//! carry no markers): a robot whose laser attributed a cluster to a teammate (see the
//! `obstacles` module) tells that teammate where it saw it, and a robot told so takes it as a
//! position fix in its filter.
//!
//! # Which placement is sent
//! Of this scan's attributed clusters, the one of the teammate that needs it most (the largest
//! σ it broadcast), if
//! - the placement says more than the teammate knows: its σ, √(σ_me² + σ_c²), is below the
//!   larger of the teammate's own σ and how far its believed position is from the cluster (a
//!   teammate that is surer than it should be is off by more than its σ, and the disagreement
//!   measures that). Information flows only toward a robot less sure, or more wrong, than the
//!   placement; two robots that place each other at most share one error, they cannot grow it;
//! - no other live teammate's believed position lies within its association gate of the
//!   cluster (an ambiguous cluster could be the other one, and a fix to the wrong robot would
//!   pull its belief onto its neighbour);
//! - a body of the teammate's size there would not overlap an obstacle of the map (the cluster
//!   is then that obstacle, of a size association took for the teammate's);
//! - this robot is not lost.
//!
//! σ_c, how well a cluster's centre places the body, is the larger of the size tolerance and
//! the beam spacing at its range: what association already allows a cluster's fit. It is sent
//! with the next heartbeat, its σ grown by how far the teammate could have moved since the scan
//! (its top speed times the age).
//!
//! # Taking one
//! A placement naming this robot reweighs its particles by the distance from the place, with the
//! placement's σ; the placements of one sender repeat that sender's own error, so they count
//! once per teammate error time, as that sender's pose broadcasts do (see
//! [`ParticleFilter::update_position`](crate::localization::ParticleFilter::update_position)).

use super::Controller;
use super::mission::LiveTeammate;
use crate::fastmath;
use crate::geometry::{Vec2, norm};
use crate::time::Instant;
use protocol::{Coord, Message, Placement, RobotId, Sigma};

/// A placement to send: the teammate, where the laser saw it, σ then, how much the teammate
/// needs it, and when.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Seen {
    robot: RobotId,
    at: Vec2,
    sigma_m: f32,
    need_m: f32,
    when: Instant,
}

impl<const N: usize> Controller<N> {
    /// A cluster of this scan attributed to teammate `id` at `centre`, `range` from this robot:
    /// kept as the placement to send if it is worth more than the one kept (see the module
    /// documentation).
    pub(super) fn consider_placement(
        &mut self,
        now: Instant,
        id: RobotId,
        centre: Vec2,
        range: f32,
        angle_increment: f32,
        live: &[LiveTeammate],
    ) {
        if self.lost {
            return;
        }
        let t = self.config.teammate_avoidance;
        let sigma_c = t.size_tolerance_m.max(range * angle_increment);
        let sigma = fastmath::sqrt(self.sigma_me * self.sigma_me + sigma_c * sigma_c);
        let need = self.teammate_need(id);
        let informative = sigma < need;
        if !informative {
            return;
        }
        // A teammate there would overlap an obstacle of the map: the cluster is that obstacle.
        let body = self.teammate_radius_of(id);
        if self
            .config
            .map_obstacles
            .iter()
            .any(|o| o.surface_distance(centre) < body)
        {
            return;
        }
        let ambiguous = live.iter().any(|&(other, believed, _)| {
            other != id
                && norm(believed - centre)
                    <= self.association_width_m(other.index()) + t.association_slack_m
        });
        if ambiguous {
            return;
        }
        let better = match self.placement {
            Some(kept) if kept.when == now => need > kept.need_m,
            _ => true,
        };
        if better {
            self.placement = Some(Seen {
                robot: id,
                at: centre,
                sigma_m: sigma,
                need_m: need,
                when: now,
            });
        }
    }

    /// How unsure teammate `id` says it is ([`Self::teammate_sigma`]), infinite if it has not
    /// said.
    fn teammate_need(&self, id: RobotId) -> f32 {
        self.teammate_sigma(id.index()).unwrap_or(f32::INFINITY)
    }

    /// The placement to send with a heartbeat at `now`, its σ grown by the teammate's top speed
    /// times its age; `None` if there is none, or if it is no longer surer than the teammate.
    pub(super) fn take_placement(&mut self, now: Instant) -> Option<Message> {
        let seen = self.placement.take()?;
        let (hb, _) = self.teammates.get(seen.robot.index())?.heartbeat?;
        let strayed = hb.top_speed.m_s() * (now - seen.when).secs_f32();
        let sigma = fastmath::sqrt(seen.sigma_m * seen.sigma_m + strayed * strayed);
        let informative = sigma < seen.need_m;
        if !informative {
            return None;
        }
        Some(Message::Placement(Placement {
            robot: seen.robot,
            x: Coord::from_m(seen.at.x).ok()?,
            y: Coord::from_m(seen.at.y).ok()?,
            sigma: Sigma::from_m(sigma).ok()?,
        }))
    }

    /// A placement heard from `sender`: a position fix if it names this robot and its filter
    /// localizes it.
    pub(super) fn take_placement_of_me(&mut self, now: Instant, sender: RobotId, p: &Placement) {
        if p.robot != self.protocol.id() || p.sigma == Sigma::UNKNOWN {
            return;
        }
        if !matches!(self.config.localization, super::Localization::Filter { .. }) {
            return;
        }
        let at = Vec2::new(p.x.m(), p.y.m());
        if self
            .filter
            .update_position(at, p.sigma.m(), sender, now)
            .is_ok()
        {
            self.stats.placements_used = self.stats.placements_used.saturating_add(1);
        }
    }
}
