//! Rule 4: clusters of obstacles too close to pass between, and the sense of rotation each
//! cluster is rounded in, remembered across steps.

use super::{Avoider, Record, Work};
use crate::avoidance::limit_cycle::Rotation;
use crate::avoidance::obstacle::{Obstacle, ObstacleSource, Shape};
use crate::config::MAX_OBSTACLES;
use crate::geometry::Vec2;
use crate::geometry::{
    angle_between, norm, norm2, point_segment_distance2, segment_segment_distance2,
};
use crate::time::Instant;
use core::f32::consts::FRAC_PI_2;

impl Avoider {
    /// Rule 8: turns round the remembered sense of every obstacle (the road rule keeps the
    /// clusters of moving teammates counter-clockwise whatever is remembered).
    pub(super) fn reverse_senses(&mut self) {
        for r in self.records.iter_mut() {
            r.rotation = r.rotation.reversed();
        }
    }

    /// Marks every remembered obstacle as no longer engaged.
    pub(super) fn release_all(&mut self) {
        for r in self.records.iter_mut() {
            r.engaged = false;
            r.governing = false;
        }
    }

    /// The record remembering obstacle `o`, not already matched this step.
    pub(super) fn find_record(
        &self,
        o: &Obstacle,
        matched: &[bool; MAX_OBSTACLES],
    ) -> Option<usize> {
        let free = |k: usize| !matched.get(k).copied().unwrap_or(true);
        match o.source() {
            ObstacleSource::Scan => {
                // Nearest remembered scan obstacle within a gate of its size + 0.25 m.
                let gate = o.size() + 0.25;
                let mut best: Option<(usize, f32)> = None;
                for (k, rec) in self.records.iter().enumerate() {
                    if rec.source != ObstacleSource::Scan || !free(k) {
                        continue;
                    }
                    let gap = norm(rec.anchor - o.core_point(rec.anchor));
                    if gap <= gate && best.is_none_or(|(_, g)| gap < g) {
                        best = Some((k, gap));
                    }
                }
                best.map(|(k, _)| k)
            }
            source => self
                .records
                .iter()
                .enumerate()
                .find(|(k, rec)| rec.source == source && free(*k))
                .map(|(k, _)| k),
        }
    }

    /// Rule 4: one sense per cluster with an engaged member, remembered or chosen.
    pub(super) fn assign_rotations(
        &self,
        work: &mut [Work],
        obs: &[Obstacle],
        p: Vec2,
        goal: Vec2,
        motion: Vec2,
    ) {
        for i in 0..work.len() {
            let Some(wi) = work.get(i).copied() else {
                continue;
            };
            // Handle each cluster once, from its first engaged member.
            if !wi.engaged
                || work
                    .iter()
                    .take(i)
                    .any(|w| w.engaged && w.cluster == wi.cluster)
            {
                continue;
            }
            let cluster = wi.cluster;
            // A sense already given this step, else the best remembered one (that of the obstacle
            // which governed last step, else of one engaged last step, else of the one nearest
            // its cycle), else a fresh choice.
            let mut given = work
                .iter()
                .find(|w| w.cluster == cluster && w.rotation.is_some())
                .and_then(|w| w.rotation);
            if given.is_none() {
                let mut best: Option<((bool, bool), f32, Rotation)> = None;
                for w in work.iter().filter(|w| w.cluster == cluster) {
                    let Some(rec) = w.record.and_then(|k| self.records.get(usize::from(k))) else {
                        continue;
                    };
                    let key = (rec.governing, rec.engaged);
                    let better = match best {
                        None => true,
                        Some((k, s, _)) => key > k || (key == k && w.s < s),
                    };
                    if better {
                        best = Some((key, w.s, rec.rotation));
                    }
                }
                given = best.map(|(_, _, r)| r);
            }
            // The road rule: a cluster with an engaged moving teammate in it is rounded
            // counter-clockwise, by every robot. Two robots avoiding each other in opposite
            // senses would have fields that carry both the same way, side by side, forever; in
            // the same sense they revolve about each other and part. A teammate slower than half
            // `min_speed` is not avoiding (rule 6), and one not engaged is not avoided: neither
            // can carry us along, so there the geometry decides. Nor a cluster with a wall in it:
            // a wall may have no way round on one side (counter-clockwise round a wall on the
            // right runs backward along it).
            let members = || work.iter().zip(obs).filter(|(w, _)| w.cluster == cluster);
            let road_rule = members().any(|(w, o)| {
                w.engaged
                    && matches!(o.source(), ObstacleSource::Teammate(_))
                    && !self.holds_still(o)
            }) && !members()
                .any(|(_, o)| matches!(o.shape(), Shape::Segment { .. }));
            let rotation = match given {
                _ if road_rule => Rotation::CounterClockwise,
                Some(r) => r,
                // On rungs 1 and 3 of the escape ladder (rule 8) fresh choices are reversed too.
                None if self.rung % 2 == 1 => self
                    .choose_rotation(work, obs, p, motion, cluster)
                    .reversed(),
                None => self.choose_rotation(work, obs, p, motion, cluster),
            };
            for (w, o) in work
                .iter_mut()
                .zip(obs)
                .filter(|(w, _)| w.cluster == cluster)
            {
                // A still disc whose cycle holds the goal (a neighbour of the robot's slot) is
                // rounded the shorter way to the goal along its cycle, which rule 1 made pass
                // through the goal: the robot is entering the cluster there, not rounding it.
                let to_goal = match o.shape() {
                    Shape::Circle { .. } if w.holds_goal && !road_rule && self.holds_still(o) => {
                        shorter_way(p - w.q, goal - w.q, self.params.tie_band)
                    }
                    _ => None,
                };
                w.rotation = Some(to_goal.unwrap_or(rotation));
            }
        }
    }

    /// A teammate or other obstacle slower than half `min_speed` is holding still, not avoiding
    /// (rule 6 keeps an avoiding robot at `min_speed` or more unless the barrier brakes it).
    fn holds_still(&self, o: &Obstacle) -> bool {
        norm(o.velocity()) < 0.5 * self.params.min_speed
    }

    /// Rule 4, a fresh choice: the side of the cluster needing the smaller turn from the
    /// direction of relative motion, keeping right within the tie band.
    fn choose_rotation(
        &self,
        work: &[Work],
        obs: &[Obstacle],
        p: Vec2,
        motion: Vec2,
        cluster: u8,
    ) -> Rotation {
        // The reference direction: relative motion with respect to the engaged member nearest
        // its cycle (the goal direction for static obstacles).
        let mut reference = motion;
        let mut best_s = f32::INFINITY;
        for (w, o) in work.iter().zip(obs) {
            if w.engaged && w.cluster == cluster && w.s < best_s {
                best_s = w.s;
                reference = motion - o.velocity();
            }
        }
        if norm(reference) <= 1e-6 {
            return Rotation::CounterClockwise;
        }
        let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
        for (w, o) in work.iter().zip(obs) {
            if w.cluster != cluster {
                continue;
            }
            let phi_q = angle_between(reference, w.q - p);
            let mut widen = |phi: f32, dist: f32| {
                let half = half_angle(w.r, dist);
                lo = lo.min(phi - half);
                hi = hi.max(phi + half);
            };
            widen(phi_q, w.d);
            if let Shape::Segment { a, b, .. } = o.shape() {
                for end in [a, b] {
                    let phi =
                        phi_q + crate::fastmath::wrap(angle_between(reference, end - p) - phi_q);
                    widen(phi, norm(end - p));
                }
            }
        }
        let right_cost = (-lo).max(0.0);
        let left_cost = hi.max(0.0);
        if right_cost <= left_cost + self.params.tie_band {
            Rotation::CounterClockwise
        } else {
            Rotation::Clockwise
        }
    }

    /// Writes this step's engagements and senses back to the records.
    pub(super) fn remember(
        &mut self,
        work: &[Work],
        obs: &[Obstacle],
        now: Instant,
        gov: Option<usize>,
    ) {
        // Records of obstacles not engaged this step are kept for `sense_memory`.
        for r in self.records.iter_mut() {
            r.engaged = false;
            r.governing = false;
        }
        for (i, (w, o)) in work.iter().zip(obs).enumerate() {
            let governing = gov == Some(i);
            let Some(rotation) = w.rotation else { continue };
            if !w.in_range {
                continue;
            }
            if let Some(rec) = w.record.and_then(|k| self.records.get_mut(usize::from(k))) {
                rec.rotation = rotation;
                rec.anchor = w.q;
                rec.governing = governing;
                if w.engaged {
                    rec.engaged = true;
                    rec.last_engaged = now;
                }
            } else if w.engaged {
                let rec = Record {
                    source: o.source(),
                    anchor: w.q,
                    rotation,
                    engaged: true,
                    governing,
                    last_engaged: now,
                };
                if self.records.push(rec).is_err() {
                    // Full: replace the stalest disengaged record, if any.
                    if let Some(stale) = self
                        .records
                        .iter_mut()
                        .filter(|r| !r.engaged)
                        .min_by_key(|r| r.last_engaged)
                    {
                        *stale = rec;
                    }
                }
            }
        }
    }
}

/// The sense that carries a point at `from` (relative to a centre) to `to` the shorter way round;
/// `None` within `tie_band` radians of half a turn, where either will do (the cluster's sense).
fn shorter_way(from: Vec2, to: Vec2, tie_band: f32) -> Option<Rotation> {
    let cross = from.x * to.y - from.y * to.x;
    let (sin_tie, _) = crate::fastmath::sin_cos(tie_band);
    if from.dot(&to) < 0.0 && cross.abs() <= sin_tie * norm(from) * norm(to) {
        None
    } else if cross > 0.0 {
        Some(Rotation::CounterClockwise)
    } else {
        Some(Rotation::Clockwise)
    }
}

/// asin(min(1, r/d)) without `asinf`: the half angle a disc of radius r subtends at distance d.
fn half_angle(r: f32, d: f32) -> f32 {
    if d <= r {
        FRAC_PI_2
    } else {
        crate::fastmath::atan2(r, crate::fastmath::sqrt(d * d - r * r))
    }
}

/// The squared distance between two obstacles' cores (centres or wall lines).
pub(super) fn core_distance2(a: &Obstacle, b: &Obstacle) -> f32 {
    match (a.shape(), b.shape()) {
        (Shape::Circle { centre: c1, .. }, Shape::Circle { centre: c2, .. }) => norm2(c1 - c2),
        (Shape::Circle { centre, .. }, Shape::Segment { a, b, .. })
        | (Shape::Segment { a, b, .. }, Shape::Circle { centre, .. }) => {
            point_segment_distance2(centre, a, b)
        }
        (Shape::Segment { a: a1, b: b1, .. }, Shape::Segment { a: a2, b: b2, .. }) => {
            segment_segment_distance2(a1, b1, a2, b2)
        }
    }
}

pub(super) fn find(parent: &[u8; MAX_OBSTACLES], mut i: usize) -> usize {
    // Depth is bounded by the count; the loop bound makes that explicit.
    for _ in 0..MAX_OBSTACLES {
        match parent.get(i).map(|&p| usize::from(p)) {
            Some(p) if p != i => i = p,
            _ => break,
        }
    }
    i
}

pub(super) fn union(parent: &mut [u8; MAX_OBSTACLES], i: usize, j: usize) {
    let (ri, rj) = (find(parent, i), find(parent, j));
    if ri != rj {
        let (lo, hi) = if ri < rj { (ri, rj) } else { (rj, ri) };
        if let Some(slot) = parent.get_mut(hi) {
            *slot = u8::try_from(lo).unwrap_or(u8::MAX);
        }
    }
}
