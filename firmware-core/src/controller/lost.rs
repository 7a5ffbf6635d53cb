//! When a robot is lost, and what it does then.
//!
//! "Lost" is a property of the belief, not of the landmarks' distance: a robot far from every
//! landmark whose particles still agree is uncertain, not lost, and keeps its slot (its
//! broadcast carries its uncertainty, which teammates weigh; see the formation module). The
//! belief is lost when either
//! - **its sightings disagree with it**: ℓ, the running mean likelihood of the sightings used
//!   ([`crate::localization::ParticleFilter::sighting_consistency`]), is about ½ for a filter
//!   whose prediction matches what it sees and falls to the likelihood floor `f` once every
//!   particle is wrong (a kidnapping). The belief is lost below the geometric mean √(f·½) of the
//!   two, found again above the geometric mean of that and ½, and judged only once ℓ rests on
//!   enough sightings for its running mean to have forgotten its start at 0 (half its weight:
//!   ln 2 / rate sightings);
//! - **it is spread wider than the camera sees**: when 2σ (σ the worst axis of the particles'
//!   position covariance) exceeds the longest range at which this robot's camera recognises
//!   anything, the belief cannot even say what should be in view. It is found again below half
//!   that.
//!
//! The effective sample size is not a criterion on its own: a kidnapped filter's weights all fall
//! to the floor together and flatten (a high ESS), while one informative sighting against a
//! spread cloud concentrates them (a low ESS) in a robot that is fine. Its information is in ℓ.
//!
//! A lost robot stops broadcasting its pose (a wrong pose would pull the team after it), and
//! goes looking: it drives, avoiding what it senses, toward where it last saw a landmark or a
//! teammate; once there (or if it never saw one) it searches, a spiral of places where it
//! looks round ([`super::search`]), until it is found. Only a robot with a laser drives while
//! lost: what it avoids must be placed relative to itself, and a lost belief places heartbeats
//! wrongly. One without a laser turns in place, looking round, until it is found.

use super::search::{Search, SearchAim};
use super::{Controller, Localization};
use crate::fastmath;
use crate::geometry::{Pose, Vec2};
use crate::sensors::{OdometryDelta, Sighting, SightingTarget};
use crate::time::Instant;
use protocol::PoseUncertainty;

/// How far ahead of its heading a lost robot aims its turn, radians (it turns at its limit).
const LOOK_ROUND_RAD: f32 = 1.0;

/// What the lost rule reads of a belief.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct BeliefHealth {
    /// The worst-axis position standard deviation, metres.
    pub sigma_m: f32,
    /// ℓ, the running mean likelihood of the sightings used, in [0, 1].
    pub consistency: f32,
    /// Sightings used since the filter was (re)started.
    pub sightings: u32,
}

/// The constants of the rule, all from the filter's and the camera's configuration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct LostRule {
    /// The filter's likelihood floor f.
    pub likelihood_floor: f32,
    /// The rate of ℓ's running mean.
    pub consistency_rate: f32,
    /// The longest range at which this robot's camera recognises a marker, metres.
    pub see_range_m: f32,
}

impl LostRule {
    /// Whether the belief is lost, with hysteresis (`was_lost`: the previous answer).
    pub fn is_lost(&self, was_lost: bool, h: &BeliefHealth) -> bool {
        let localized = 0.5f32;
        let lost_below = fastmath::sqrt(self.likelihood_floor * localized);
        let found_above = fastmath::sqrt(lost_below * localized);
        let warm = self.warm_up_sightings();
        let judged = h.sightings >= warm;
        let inconsistent = judged
            && if was_lost {
                h.consistency.is_nan() || h.consistency <= found_above
            } else {
                h.consistency < lost_below
            };
        let spread_limit = if was_lost {
            0.5 * self.see_range_m
        } else {
            self.see_range_m
        };
        // NaN spread: nothing is known of where the robot is.
        let dispersed = h.sigma_m.is_nan() || 2.0 * h.sigma_m > spread_limit;
        inconsistent || dispersed
    }

    /// ln 2 / rate, at least one: the sightings after which ℓ's start at 0 weighs under half.
    fn warm_up_sightings(&self) -> u32 {
        let rate = self.consistency_rate;
        if !(rate > 0.0 && rate <= 1.0) {
            return u32::MAX; // no running mean: consistency is never evidence
        }
        let n = core::f32::consts::LN_2 / -libm::log1pf(-rate.min(0.999_999));
        libm::ceilf(n).clamp(1.0, 1e6) as u32
    }
}

impl<const N: usize> Controller<N> {
    /// The lost rule for this robot's filter and camera.
    fn lost_rule(&self) -> LostRule {
        let c = self.filter.config();
        let sees = self.config.sees;
        let mut range = 0.0f32;
        for (seen, noise) in [
            (sees.landmarks, &c.landmark),
            (sees.sequenced_colour, &c.sequenced_colour),
            (sees.single_colour, &c.single_colour),
        ] {
            if seen {
                range = range.max(noise.max_range_m);
            }
        }
        LostRule {
            likelihood_floor: c.likelihood_floor,
            consistency_rate: c.validity_likelihood_rate,
            see_range_m: range,
        }
    }

    /// Whether the robot is lost (see the module doc). Only a robot on its particle filter can
    /// be: a tracker's or a fixed pose has no belief to lose. A robot started at a known pose
    /// is judged from its belief at once; one started anywhere is lost until it has found
    /// itself (its belief starts uniform, so wider than the camera sees).
    ///
    /// `uncertainty` is the step's belief summary as broadcast (the particles' covariance,
    /// floored and quantised), so the rule judges the spread teammates are told.
    pub(super) fn update_lost(&mut self, uncertainty: &PoseUncertainty) -> bool {
        if !matches!(self.config.localization, Localization::Filter { .. }) {
            self.lost = false;
            return false;
        }
        let (xx, _, yy) = uncertainty.covariance();
        let health = BeliefHealth {
            sigma_m: fastmath::sqrt(xx.max(yy)),
            consistency: self.filter.sighting_consistency(),
            sightings: self.sightings_since_start,
        };
        self.lost = self.lost_rule().is_lost(self.lost, &health);
        if !self.lost {
            self.search = None;
        }
        self.lost
    }

    /// Remembers where a used sighting's marker is: a landmark's place on the map, or the
    /// teammate's broadcast position (either is better than this robot's belief of it, which
    /// may be what is wrong).
    pub(super) fn remember_seen(&mut self, s: &Sighting) {
        self.sightings_since_start = self.sightings_since_start.saturating_add(1);
        let place = match s.target {
            SightingTarget::Landmark(id) => self.config.map.get(id).map(|l| l.position),
            SightingTarget::Robot(id) => self
                .teammates
                .get(id.index())
                .and_then(|t| t.belief)
                .map(|b| b.position),
        };
        if let Some(p) = place.filter(|p| p.x.is_finite() && p.y.is_finite()) {
            self.last_seen = Some(p);
        }
    }

    /// Lost: go looking (see the module doc). `odometry` is the step's, for the search.
    pub(super) fn lost_goal(
        &mut self,
        now: Instant,
        estimate: Pose,
        odometry: Option<&OdometryDelta>,
    ) -> LostGoal {
        let look_round = LostGoal::LookRound(Pose::new(
            estimate.x,
            estimate.y,
            estimate.theta + LOOK_ROUND_RAD,
        ));
        // Without a laser a lost robot cannot place anything near it: heartbeats are placed
        // relative to its belief, which is what is lost. It turns in place, which is safe.
        if self.scan_stale(now) {
            return look_round;
        }
        let range = self.lost_rule().see_range_m;
        if let (Some(seen), None) = (self.last_seen, &self.search) {
            let to = seen - estimate.position();
            let near = 0.5 * range;
            let d2 = to.norm_squared();
            // Far from it: go back there. Near enough to see it again: search from here.
            if d2.is_finite() && d2 > near * near {
                return LostGoal::GoTo(Pose::new(seen.x, seen.y, libm::atan2f(to.y, to.x)));
            }
        }
        // Nowhere to go: it never saw anything, or it is back where it last did.
        let search = self.search.get_or_insert_with(Search::new);
        if let Some(o) = odometry {
            search.advance(o);
        }
        match search.aim(range) {
            SearchAim::LookRound => look_round,
            SearchAim::Drive(ahead) => {
                // The search's aim is in the robot's frame; the avoider works in the belief's,
                // which places the robot's surroundings consistently within this step.
                let (s, c) = fastmath::sin_cos(estimate.theta);
                let at = estimate.position()
                    + Vec2::new(c * ahead.x - s * ahead.y, s * ahead.x + c * ahead.y);
                let heading = estimate.theta + fastmath::atan2(ahead.y, ahead.x);
                LostGoal::GoTo(Pose::new(at.x, at.y, heading))
            }
        }
    }
}

/// What a lost robot does.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum LostGoal {
    /// Turn in place toward this pose's heading (it turns at its limit).
    LookRound(Pose),
    /// Drive there, avoiding what it senses: to see the marker last seen there, or to the
    /// search's next station.
    GoTo(Pose),
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rule() -> LostRule {
        LostRule {
            likelihood_floor: 0.01,
            consistency_rate: 0.1,
            see_range_m: 8.0,
        }
    }

    fn health(sigma_m: f32, consistency: f32, sightings: u32) -> BeliefHealth {
        BeliefHealth {
            sigma_m,
            consistency,
            sightings,
        }
    }

    #[test]
    fn an_agreeing_belief_far_from_landmarks_is_not_lost() {
        // No sighting for a long time leaves ℓ where it was and σ as wide as odometry made it.
        for sigma in [0.05, 0.5, 1.5, 3.9] {
            assert!(
                !rule().is_lost(false, &health(sigma, 0.45, 200)),
                "sigma {sigma}"
            );
        }
    }

    #[test]
    fn disagreeing_sightings_make_the_belief_lost() {
        let r = rule();
        assert!(r.is_lost(false, &health(0.1, 0.02, 200)));
        // ... but not before ℓ rests on enough sightings to say so.
        assert!(!r.is_lost(false, &health(0.1, 0.02, r.warm_up_sightings() - 1)));
        assert!(r.is_lost(false, &health(0.1, 0.02, r.warm_up_sightings())));
    }

    #[test]
    fn the_thresholds_are_the_stated_geometric_means() {
        let r = rule();
        let lost_below = (0.01f32 * 0.5).sqrt();
        let found_above = (lost_below * 0.5).sqrt();
        assert!(!r.is_lost(false, &health(0.1, lost_below * 1.01, 100)));
        assert!(r.is_lost(false, &health(0.1, lost_below * 0.99, 100)));
        // Hysteresis: a lost robot stays lost until ℓ is above the higher threshold.
        assert!(r.is_lost(true, &health(0.1, found_above * 0.99, 100)));
        assert!(!r.is_lost(true, &health(0.1, found_above * 1.01, 100)));
        // ln 2 / -ln(1 - 0.1) = 6.58: seven sightings.
        assert_eq!(r.warm_up_sightings(), 7);
    }

    #[test]
    fn a_belief_wider_than_the_camera_sees_is_lost() {
        let r = rule();
        assert!(r.is_lost(false, &health(4.1, 0.5, 200)));
        assert!(!r.is_lost(false, &health(3.9, 0.5, 200)));
        assert!(r.is_lost(true, &health(2.1, 0.5, 200)));
        assert!(!r.is_lost(true, &health(1.9, 0.5, 200)));
        assert!(r.is_lost(false, &health(f32::NAN, 0.5, 200)));
    }

    #[test]
    fn no_running_mean_means_consistency_is_never_evidence() {
        let mut r = rule();
        r.consistency_rate = 0.0;
        assert!(!r.is_lost(false, &health(0.1, 0.0, u32::MAX - 1)));
    }
}
