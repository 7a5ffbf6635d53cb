//! Position feedback, eq. 10 through the operator of Definition 2: a teammate's pose broadcast
//! moves this robot's target, by rules that keep one faulty teammate from dragging the team.
//!
//! - **One broadcast a period.** Definition 4: in a period every robot broadcasts once. A second
//!   pose from the same robot in one period (a robot that claims every slot) is dropped.
//! - **No faster than its body.** A broadcast position farther from the sender's last one than
//!   its top speed (from its heartbeats) allows over the slots between them, plus three of its
//!   σ, is used only as far as the body could have gone ([`ProtocolStats::moves_clamped`]).
//! - **Weighed by uncertainty.** The correction δ = (x̄_r - f_r) - (x̄_i - f_i) of eq. 10 is a
//!   measurement, noisy by the broadcast's uncertainty. Where the sender is less certain than
//!   this robot, its excess variance e = max(0, v_r - v_i) (v the mean position variance
//!   (σx² + σy²)/2 of the broadcast, v_r, and of this robot's own belief, v_i) is noise this robot
//!   would chase; it shrinks the gain to ε·w with w = |δ|² / (|δ|² + e), the shrinkage of a
//!   noisy measurement toward zero by its signal-to-noise ratio. So a broadcast as certain as
//!   this robot's own belief, or more, takes the whole gain (the paper's protocol: w = 1); a far
//!   correction (|δ| ≫ σ) is taken almost whole whoever sends it, and the team forms as fast as
//!   before; a correction within the noise of a doubtful sender moves this robot little, and an
//!   unknown position (σ of tens of metres) not at all. The gains stay in (0, ε], so a period is
//!   still a product of the contractions of Theorem 1 with gains in (0, 2).
use super::*;

/// The mean position variance (σx² + σy²)/2 of a broadcast uncertainty, m².
fn variance(u: &PoseUncertainty) -> f32 {
    let (xx, _, yy) = u.covariance();
    0.5 * (xx + yy)
}

/// w of the module doc: the share of ε of a correction whose squared length is `delta2`, from a
/// broadcast of variance `v_r` at a robot of variance `v_i`.
pub(super) fn uncertainty_weight(v_i: f32, v_r: f32, delta2: f32) -> f32 {
    let excess = v_r - v_i;
    if excess.is_nan() || excess <= 0.0 {
        return 1.0; // no evidence against the broadcast
    }
    let w = delta2 / (delta2 + excess);
    if w.is_finite() {
        w.clamp(0.0, 1.0)
    } else {
        1.0
    }
}

impl Protocol {
    /// This robot's factor from the *quantised* q and α it broadcasts, so that its own x̄ is
    /// exactly the x̄ its teammates compute for it (an unquantised α would differ by up to
    /// 1/256 · |x|: 10 cm at 25 m from the origin).
    pub(super) fn own_factor(&self, obs: &Observation) -> Factor {
        Factor::from_wire(alpha_code(self.cfg.alpha), validity_code(obs.validity))
    }

    /// A teammate's pose broadcast: eq. 10 on this robot (eq. 12 and eq. 14 for later
    /// broadcasters), x̄_i ← x̄_i + εw((x̄_r - f_r) - (x̄_i - f_i)), with the rules of the module
    /// doc (one broadcast a period, Definition 4; bounded moves; the uncertainty weight w).
    pub(super) fn handle_pose(
        &mut self,
        now: Instant,
        obs: &Observation,
        idx: usize,
        theirs: u32,
        p: &PoseBroadcast,
    ) {
        let drops = &mut self.stats.poses_dropped;
        let repeated = self
            .members
            .get(idx)
            .and_then(|m| m.applied.get())
            .is_some_and(|a| {
                a >= theirs
                    || a / self.cfg.period_slots as u32 == theirs / self.cfg.period_slots as u32
            });
        if repeated {
            drops.repeated = drops.repeated.saturating_add(1);
            return;
        }
        match self.clock.follow(now, idx, theirs) {
            clock::Follow::InWindow { resynced } => {
                if resynced {
                    self.stats.resyncs = self.stats.resyncs.saturating_add(1);
                }
            }
            clock::Follow::Jumped => {
                self.stats.clock_jumps = self.stats.clock_jumps.saturating_add(1);
            }
            clock::Follow::Refused => {
                let drops = &mut self.stats.poses_dropped;
                drops.out_of_window = drops.out_of_window.saturating_add(1);
                return;
            }
        }
        self.hear(idx, theirs);
        self.last_pose_heard = Some(theirs);
        let position = self.bounded_position(idx, theirs, p);
        let x_bar_r = Factor::from_wire(p.alpha, p.validity).apply_point(position);
        let Some(m) = self.members.get_mut(idx) else {
            return;
        };
        m.x_bar = Some(x_bar_r);
        m.applied = SlotMark::at(theirs);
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
            let drops = &mut self.stats.poses_dropped;
            drops.unplaced = drops.unplaced.saturating_add(1);
            return;
        };
        if !obs.estimate.is_finite() {
            let drops = &mut self.stats.poses_dropped;
            drops.no_estimate = drops.no_estimate.saturating_add(1);
            return;
        }
        // Eq. 10 with position feedback: x̄_i from the current estimate, the gain weighed by
        // both robots' uncertainty (module doc).
        let x_bar_i = self.own_factor(obs).apply_point(obs.estimate.position());
        let delta = (x_bar_r - f_r) - (x_bar_i - f_i);
        let w = uncertainty_weight(
            variance(&obs.uncertainty),
            variance(&p.uncertainty),
            delta.norm_squared(),
        );
        let new = x_bar_i + delta * (active.epsilon * w);
        let new = new + self.route_step(new - f_i, theirs);
        if new.x.is_finite() && new.y.is_finite() {
            self.base = Some(new);
            self.stats.updates = self.stats.updates.saturating_add(1);
        }
    }

    /// The broadcast position, no farther from the sender's last than its body can have moved
    /// in the slots between (module doc); remembered for the next.
    fn bounded_position(&mut self, idx: usize, theirs: u32, p: &PoseBroadcast) -> Vec2 {
        let claimed = Vec2::new(p.x.m(), p.y.m());
        let slot_s = self.cfg.slot_length.secs_f32();
        let Some(m) = self.members.get_mut(idx) else {
            return claimed;
        };
        let used = match (m.seen.1.get(), m.top_speed) {
            (Some(at), Some(top)) if theirs > at => {
                let last = m.seen.0;
                let u = &p.uncertainty;
                let sigma = u.sigma_x.max(u.sigma_y).m();
                let reach = top.m_s() * (theirs - at) as f32 * slot_s + 3.0 * sigma;
                let moved = claimed - last;
                let d = fastmath::sqrt(moved.norm_squared());
                if d > reach && d.is_finite() {
                    self.stats.moves_clamped = self.stats.moves_clamped.saturating_add(1);
                    last + moved * (reach / d)
                } else {
                    claimed
                }
            }
            _ => claimed,
        };
        m.seen = (used, SlotMark::at(theirs));
        used
    }
}

#[cfg(test)]
mod tests {
    use super::uncertainty_weight;

    #[test]
    fn the_uncertainty_weight_shrinks_only_corrections_within_a_doubtful_senders_noise() {
        for v in [1e-6f32, 1e-3, 0.01, 1.0, 3000.0] {
            for d2 in [0.0f32, 1e-4, 1.0, 100.0] {
                // As certain as this robot, or more: the paper's whole gain.
                assert_eq!(uncertainty_weight(v, v, d2), 1.0);
                assert_eq!(uncertainty_weight(v, 0.1 * v, d2), 1.0);
            }
            // A doubtful sender: the gain falls as its excess variance grows against δ²...
            let mut last = 1.0;
            for k in [2.0f32, 4.0, 16.0, 1000.0] {
                let w = uncertainty_weight(v, k * v, v);
                assert!(w > 0.0 && w < last, "{v} {k}: {w}");
                assert!((w - 1.0 / k).abs() < 1e-5, "{w}");
                last = w;
            }
            // ...and rises to the whole gain as the correction outgrows the noise.
            let (far, near) = (
                uncertainty_weight(v, 5.0 * v, 1e4 * v),
                uncertainty_weight(v, 5.0 * v, 0.1 * v),
            );
            assert!(far > 0.999 && near < 0.03, "{far} {near}");
        }
        assert_eq!(uncertainty_weight(f32::NAN, 1.0, 1.0), 1.0);
        assert_eq!(
            uncertainty_weight(0.0, 3900.0, 0.0),
            0.0,
            "an unknown position moves no one"
        );
    }
}
