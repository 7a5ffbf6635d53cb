//! Which places the dependent robots take in the first formation: each between independent
//! robots, where the team's roles allow it.
//!
//! A dependent robot localizes on its teammates' markers (eq. 4), the surest of which are the
//! independent robots', and an independent robot with a laser places it
//! (`controller::placement`): the nearer its independent neighbours, the better it knows where
//! it is. Two dependent robots side by side avoid each other by two beliefs that are both
//! uncertain, where their cameras do not see each other. The paper's fixed indices (robot k at
//! place k) put the dependent robots wherever their ids fall; a team whose independent robots
//! have the low ids has all its dependent robots together at the shape's end, far from the
//! robots they localize on.
//!
//! # The rule
//! A place's *nearest places* are those at the least distance from it (ties within [`TIE`]).
//! A dependent robot's place scores 2 when every held one of its nearest places holds an
//! independent robot, 1 when some do, 0 when none does; the team's score is the sum over its
//! dependent robots. Starting from the fixed indices, each dependent robot whose place scores
//! below 2, in row order, swaps places with the independent robot that raises the team's score
//! most (ties: the nearest to it, then the lowest row), if any does; passes repeat until none
//! does. The front place ([`FRONT`]) is never given to a dependent robot.
//!
//! Every swap raises the score, which is at most twice the number of dependent robots: the rule
//! ends within that many swaps. Everything is decided in row and place order from the offsets
//! and the roles, which every robot of the team is configured with alike, so every robot
//! computes the same places. It runs once, at boot ([`crate::formation::Protocol::start_in`]);
//! a switch's least-travel assignment mostly keeps the robots' neighbours, and so the spread.

use crate::config::MAX_ROBOTS;
use crate::geometry::{Vec2, norm2};

/// Places this much (relatively) farther than the nearest are still among the nearest: the
/// shapes' own rounding, not a second ring of neighbours.
pub const TIE: f32 = 1.0e-3;

/// The formation's front place: the first in reading order for the generated shapes (front to
/// back, then left to right). The rule never gives it to a dependent robot: the robot there
/// leads a route and sees what lies ahead first (its laser, the passage detector).
pub const FRONT: usize = 0;

/// Who holds a place.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Holder {
    Nobody,
    Independent,
    Dependent,
}

/// Applies the rule of the module documentation to `out` (row r at place `out[r]`, `None` for a
/// row without a place) for the places `offsets`; `dependent(r)` says whether row r's robot is
/// dependent. Returns the number of swaps made.
///
/// Cost: O(d·i·d·n) distance comparisons a pass for d dependent and i independent robots on n
/// places, once at boot.
pub fn serve_dependents(
    offsets: &[Vec2],
    dependent: impl Fn(usize) -> bool,
    out: &mut [Option<usize>],
) -> usize {
    let n = offsets.len().min(MAX_ROBOTS);
    let offsets = &offsets[..n];
    let mut held = [Holder::Nobody; MAX_ROBOTS];
    for (r, o) in out.iter().enumerate() {
        if let Some(p) = o.filter(|&p| p < n) {
            held[p] = if dependent(r) {
                Holder::Dependent
            } else {
                Holder::Independent
            };
        }
    }
    let mut near = [0.0f32; MAX_ROBOTS];
    for (p, v) in near.iter_mut().enumerate().take(n) {
        *v = nearest2(offsets, p) * (1.0 + TIE) * (1.0 + TIE);
    }
    let places = Places {
        offsets,
        near: &near[..n],
    };
    let mut swaps = 0;
    loop {
        let made = places.pass(&dependent, out, &mut held);
        if made == 0 {
            return swaps;
        }
        swaps += made;
    }
}

/// The places and, for each, the squared distance within which its nearest places lie.
struct Places<'a> {
    offsets: &'a [Vec2],
    near: &'a [f32],
}

impl Places<'_> {
    fn is_nearest(&self, p: usize, q: usize) -> bool {
        q != p && norm2(self.offsets[p] - self.offsets[q]) <= self.near[p]
    }

    /// How well place `p` serves a dependent robot: 2 when every held one of its nearest places
    /// holds an independent robot (and one does), 1 when some do, 0 when none does.
    fn score(&self, held: &[Holder; MAX_ROBOTS], p: usize) -> u32 {
        let (mut ind, mut dep) = (false, false);
        for (q, h) in held.iter().enumerate().take(self.offsets.len()) {
            if self.is_nearest(p, q) {
                match h {
                    Holder::Independent => ind = true,
                    Holder::Dependent => dep = true,
                    Holder::Nobody => {}
                }
            }
        }
        match (ind, dep) {
            (true, false) => 2,
            (true, true) => 1,
            _ => 0,
        }
    }

    /// The team's score: the sum over the dependent robots' places.
    fn total(&self, held: &[Holder; MAX_ROBOTS]) -> u32 {
        (0..self.offsets.len())
            .filter(|&p| held[p] == Holder::Dependent)
            .map(|p| self.score(held, p))
            .sum()
    }

    /// One pass over the rows: each dependent robot not served fully takes the swap with an
    /// independent robot that raises the team's score most (ties: the nearest, then the lowest
    /// row). Returns the swaps made.
    fn pass(
        &self,
        dependent: &impl Fn(usize) -> bool,
        out: &mut [Option<usize>],
        held: &mut [Holder; MAX_ROBOTS],
    ) -> usize {
        let n = self.offsets.len();
        let mut swaps = 0;
        for d in 0..out.len() {
            let Some(pd) = out[d].filter(|&p| p < n && dependent(d)) else {
                continue;
            };
            if self.score(held, pd) == 2 {
                continue;
            }
            let now = self.total(held);
            let mut best: Option<(u32, f32, usize, usize)> = None;
            for (i, o) in out.iter().enumerate() {
                let Some(pi) = o.filter(|&p| p != FRONT && p < n && held[p] == Holder::Independent)
                else {
                    continue;
                };
                let mut after = *held;
                after[pd] = Holder::Independent;
                after[pi] = Holder::Dependent;
                let total = self.total(&after);
                let d2 = norm2(self.offsets[pd] - self.offsets[pi]);
                let better = total > now
                    && best.is_none_or(|(t, b, _, _)| total > t || (total == t && d2 < b));
                if better {
                    best = Some((total, d2, i, pi));
                }
            }
            if let Some((_, _, i, pi)) = best {
                out[d] = Some(pi);
                out[i] = Some(pd);
                held[pd] = Holder::Independent;
                held[pi] = Holder::Dependent;
                swaps += 1;
            }
        }
        swaps
    }
}

/// The squared distance from place `p` to its nearest other place (infinite alone).
fn nearest2(offsets: &[Vec2], p: usize) -> f32 {
    offsets
        .iter()
        .enumerate()
        .filter(|&(q, _)| q != p)
        .map(|(_, &f)| norm2(offsets[p] - f))
        .fold(f32::INFINITY, f32::min)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::formation::Formation;
    use protocol::Shape;

    fn run(
        f: &Formation,
        dependent: &[bool],
    ) -> (heapless::Vec<Option<usize>, MAX_ROBOTS>, u32, u32, usize) {
        let n = f.len();
        let mut out: heapless::Vec<Option<usize>, MAX_ROBOTS> = (0..n).map(Some).collect();
        let before = score_of(f, dependent, &out);
        let swaps = serve_dependents(f.offsets(), |r| dependent[r], &mut out);
        let after = score_of(f, dependent, &out);
        (out, before, after, swaps)
    }

    fn score_of(f: &Formation, dependent: &[bool], out: &[Option<usize>]) -> u32 {
        let n = f.len();
        let mut held = [Holder::Nobody; MAX_ROBOTS];
        for (r, o) in out.iter().enumerate() {
            if let Some(p) = o {
                held[*p] = if dependent[r] {
                    Holder::Dependent
                } else {
                    Holder::Independent
                };
            }
        }
        let mut near = [0.0f32; MAX_ROBOTS];
        for (p, v) in near.iter_mut().enumerate().take(n) {
            *v = nearest2(f.offsets(), p) * (1.0 + TIE) * (1.0 + TIE);
        }
        Places {
            offsets: f.offsets(),
            near: &near[..n],
        }
        .total(&held)
    }

    #[test]
    fn the_papers_diamond_team_puts_its_dependent_robots_across() {
        // Section 4.2's team: R1 and R2 independent, R3 and R4 dependent. By the fixed indices
        // R3 (left) and R4 (back) are neighbours; spread, each is between R1 (still in front)
        // and R2.
        let f = Formation::new(Shape::Diamond, 4, 1.0).unwrap();
        let (out, before, after, swaps) = run(&f, &[false, false, true, true]);
        assert_eq!((before, after, swaps), (2, 4, 1));
        let (front, left, right, back) = (0, 1, 2, 3);
        assert_eq!(out[0], Some(front));
        assert_eq!(out[1], Some(back));
        let mut dependent_places = [out[2].unwrap(), out[3].unwrap()];
        dependent_places.sort_unstable();
        assert_eq!(dependent_places, [left, right]);
    }

    #[test]
    fn the_front_place_keeps_an_independent_robot() {
        // One independent robot in front of three dependent ones: nothing to gain but the front.
        let f = Formation::new(Shape::Column, 4, 1.0).unwrap();
        let (out, ..) = run(&f, &[false, true, true, true]);
        assert_eq!(out[0], Some(FRONT));
    }

    #[test]
    fn dependents_listed_last_are_spread_along_a_column() {
        // 22 independent robots, then 8 dependent: by the fixed indices the last 8 places.
        let f = Formation::new(Shape::Column, 30, 1.5).unwrap();
        let dependent: heapless::Vec<bool, 30> = (0..30).map(|r| r >= 22).collect();
        let (out, before, after, _) = run(&f, &dependent);
        assert_eq!(before, 1);
        assert_eq!(
            after, 16,
            "every dependent robot between two independent ones: {out:?}"
        );
    }

    proptest::proptest! {
        /// For every shape, size and role mix: the places stay a permutation, the score rises by
        /// at least one a swap, there are at most twice as many swaps as dependent robots, and
        /// the result is a fixed point. (A swap at a time is a local search: it need not reach
        /// the best score, as the column of 22 + 8 above does.)
        #[test]
        fn swaps_only_raise_the_score(
            shape in proptest::sample::select(Shape::NAMED.to_vec()),
            n in 2usize..40,
            mask in proptest::num::u64::ANY,
        ) {
            let f = Formation::new(shape, n, 1.0).unwrap();
            let dependent: heapless::Vec<bool, MAX_ROBOTS> = (0..n).map(|r| mask >> (r % 64) & 1 == 1).collect();
            let (out, before, after, swaps) = run(&f, &dependent);
            let deps = dependent.iter().filter(|&&d| d).count();
            proptest::prop_assert!(after as usize >= before as usize + swaps);
            proptest::prop_assert!(swaps <= 2 * deps);
            let mut seen = [false; MAX_ROBOTS];
            for p in out.iter().flatten() {
                proptest::prop_assert!(!seen[*p]);
                seen[*p] = true;
            }
            let mut again = out.clone();
            proptest::prop_assert_eq!(serve_dependents(f.offsets(), |r| dependent[r], &mut again), 0);
        }
    }
}
