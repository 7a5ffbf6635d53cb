//! Position feedback, eq. 10 through the operator of Definition 2: a teammate's pose broadcast
//! moves this robot's target.

use super::*;

impl Protocol {
    /// This robot's factor from the *quantised* q and α it broadcasts, so that its own x̄ is
    /// exactly the x̄ its teammates compute for it (an unquantised α would differ by up to
    /// 1/256 · |x|: 10 cm at 25 m from the origin).
    pub(super) fn own_factor(&self, obs: &Observation) -> Factor {
        factor_of(alpha_code(self.cfg.alpha), validity_code(obs.validity))
    }

    pub(super) fn handle_pose(
        &mut self,
        now: Instant,
        obs: &Observation,
        idx: usize,
        theirs: u32,
        p: &PoseBroadcast,
    ) {
        let mine = self.slot_at(now);
        if !self.plausible(theirs, mine) {
            // A robot whose own clock went wrong follows the team after three strikes.
            self.out_of_window = self.out_of_window.saturating_add(1);
            if self.out_of_window < 3 {
                self.stats.ignored = self.stats.ignored.saturating_add(1);
                return;
            }
        }
        self.out_of_window = 0;
        // Resynchronise: the sender broadcast `settle` after its slot began, so slot `theirs`
        // began at most at (now - settle); radio latency and both robots' control steps only
        // make a frame look late. So: a frame that shows the sender's clock *ahead* of ours
        // always moves ours forward; one that looks late by less than `settle` is latency and
        // changes nothing (else every slot would stretch by the latency, team-wide); one later
        // than that means our clock runs ahead, and we follow the sender.
        let observed = now - self.cfg.settle;
        let error = observed.micros() - self.slot_start(theirs).micros();
        if !self.synced || error < 0 || error > self.cfg.settle.micros() {
            self.clock_base = observed;
            self.slot_base = theirs;
            self.stats.resyncs = self.stats.resyncs.saturating_add(1);
        }
        self.synced = true;
        self.hear(idx, theirs);
        self.last_pose_heard = Some(theirs);
        let x_bar_r = factor_of(p.alpha, p.validity).apply_point(Vec2::new(p.x.m(), p.y.m()));
        let Some(m) = self.members.get_mut(idx) else {
            return;
        };
        m.x_bar = Some(x_bar_r);
        if m.applied.is_some_and(|a| a >= theirs) {
            self.stats.ignored = self.stats.ignored.saturating_add(1);
            return;
        }
        m.applied = Some(theirs);
        let place_r = m.place;
        let Some(active) = self.active.as_ref() else {
            return;
        };
        let (Some(f_r), Some(f_i)) = (
            active
                .formation
                .world_offset(place_r as usize, &active.rotation),
            self.place_of(self.id)
                .and_then(|p| active.formation.world_offset(p, &active.rotation)),
        ) else {
            self.stats.ignored = self.stats.ignored.saturating_add(1);
            return;
        };
        if !obs.estimate.is_finite() {
            self.stats.ignored = self.stats.ignored.saturating_add(1);
            return;
        }
        // Eq. 10 with position feedback: x̄_i from the current estimate.
        let x_bar_i = self.own_factor(obs).apply_point(obs.estimate.position());
        let new = x_bar_i + ((x_bar_r - f_r) - (x_bar_i - f_i)) * active.epsilon;
        let new = new + self.route_step(new - f_i, theirs);
        if new.x.is_finite() && new.y.is_finite() {
            self.base = Some(new);
            self.stats.updates = self.stats.updates.saturating_add(1);
        }
    }
}
