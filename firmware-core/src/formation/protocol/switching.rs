//! Formations in force and pending: commands, custom offsets, switching at a period boundary,
//! and the least-squared-travel assignment of places.

use super::*;
use crate::geometry::{norm, norm2};

impl Protocol {
    /// Issues a formation switch: `formation` at `heading` with gain `epsilon`, effective
    /// `switch_lead` periods from now. The command is repeated every slot until then.
    ///
    /// # Errors
    /// [`CommandError`].
    pub fn command(
        &mut self,
        now: Instant,
        formation: &Formation,
        heading: f32,
        epsilon: f32,
    ) -> Result<FormationCommand, CommandError> {
        if self.id == RobotId::UNASSIGNED {
            return Err(CommandError::Unassigned);
        }
        let gain = Gain::from_epsilon(epsilon).map_err(|_| CommandError::BadGain)?;
        if !(epsilon > 0.0 && epsilon < 2.0) {
            return Err(CommandError::BadGain);
        }
        let heading = Angle::from_rad(heading).map_err(|_| CommandError::BadHeading)?;
        let scale = if formation.shape() == Shape::Custom {
            Length::from_m(0.0)
        } else {
            Length::from_m(formation.scale())
        }
        .map_err(|_| CommandError::NotEncodable)?;
        let mut offsets = heapless::Vec::new();
        for f in formation.offsets() {
            if Coord::from_m(f.x).is_err() || Coord::from_m(f.y).is_err() {
                return Err(CommandError::NotEncodable);
            }
            // Offsets travel at 1 mm: use the quantised value locally too, as receivers will.
            let q = Vec2::new(
                Coord::from_m(f.x).map_or(0.0, Coord::m),
                Coord::from_m(f.y).map_or(0.0, Coord::m),
            );
            offsets
                .push(Some(q))
                .map_err(|_| CommandError::NotEncodable)?;
        }
        let slot = self.slot_at(now);
        let newest = self
            .pending
            .as_ref()
            .map(|p| p.command)
            .or(self.active.as_ref().map(|a| a.command));
        let id = newest.map_or(0, |c| c.id.wrapping_add(1));
        let min_eff = newest.map_or(0, |c| c.effective_period.0.saturating_add(1));
        let effective = self
            .period_of(slot)
            .saturating_add(self.cfg.switch_lead.max(1))
            .max(min_eff);
        let command = FormationCommand {
            id,
            shape: formation.shape(),
            scale,
            heading,
            gain,
            effective_period: Period(effective),
            members: formation.len() as u8,
        };
        self.pending = Some(Pending {
            command,
            offsets,
            issuer: true,
        });
        Ok(command)
    }

    /// Starts in `formation` at once, without a command (every robot of a team configured
    /// alike at boot): places by id (robot i takes place i, the paper's fixed indices), then the
    /// dependent robots' places ([`crate::formation::places`]) by the roles the team's
    /// configuration gave ([`Protocol::set_team_roles`]; none given: the fixed indices).
    ///
    /// # Errors
    /// [`CommandError`] as for [`Protocol::command`].
    pub fn start_in(
        &mut self,
        formation: &Formation,
        heading: f32,
        epsilon: f32,
    ) -> Result<(), CommandError> {
        let gain = Gain::from_epsilon(epsilon).map_err(|_| CommandError::BadGain)?;
        let heading = Angle::from_rad(heading).map_err(|_| CommandError::BadHeading)?;
        let scale = Length::from_m(formation.scale()).map_err(|_| CommandError::NotEncodable)?;
        let command = FormationCommand {
            id: 0,
            shape: formation.shape(),
            scale,
            heading,
            gain,
            effective_period: Period(0),
            members: formation.len() as u8,
        };
        let mut out = [None; MAX_ROBOTS];
        for (i, o) in out.iter_mut().enumerate().take(formation.len()) {
            *o = Some(i);
        }
        let dependent = |r: usize| self.is_dependent(r as u8);
        crate::formation::places::serve_dependents(formation.offsets(), dependent, &mut out);
        for (m, o) in self.members.iter_mut().zip(out.iter()) {
            m.place = o.map_or(NO_PLACE, |p| p as u8);
        }
        self.active = Some(Active {
            command,
            formation: formation.clone(),
            rotation: Rotation::new(heading.rad()),
            epsilon: gain.epsilon(),
        });
        Ok(())
    }

    pub(super) fn handle_command(&mut self, c: &FormationCommand) {
        if self.active.as_ref().is_some_and(|a| {
            a.command.id == c.id || a.command.effective_period.0 >= c.effective_period.0
        }) {
            return; // the one in force, or an older one relayed late
        }
        if self.pending.as_ref().is_some_and(|p| p.command.id == c.id) {
            return; // a repeat
        }
        if c.members == 0 || c.members as usize > MAX_ROBOTS {
            self.stats.commands_refused = self.stats.commands_refused.saturating_add(1);
            return;
        }
        let mut offsets = heapless::Vec::new();
        for _ in 0..c.members {
            let _ = offsets.push(None);
        }
        let pending = Pending {
            command: *c,
            offsets,
            issuer: false,
        };
        if c.shape != Shape::Custom && pending.complete().is_none() {
            self.stats.commands_refused = self.stats.commands_refused.saturating_add(1);
            return;
        }
        self.pending = Some(pending);
    }

    pub(super) fn handle_offsets(&mut self, o: &FormationOffsets) {
        let Some(p) = self.pending.as_mut() else {
            return;
        };
        if p.command.id != o.id || p.command.shape != Shape::Custom {
            return;
        }
        for (k, off) in o.offsets.iter().enumerate() {
            if let Some(slot) = p.offsets.get_mut(o.first as usize + k) {
                *slot = Some(Vec2::new(off.x.m(), off.y.m()));
            }
        }
    }

    /// Whether the switch to `pending` is due in `period`, and its formation when it is.
    pub(super) fn switch_if_due(&mut self, slot: u32) -> bool {
        let period = self.period_of(slot);
        let Some(p) = self.pending.as_ref() else {
            return false;
        };
        if p.command.effective_period.0 > period {
            return false;
        }
        let Some(formation) = p.complete() else {
            return false; // custom offsets still missing: switch late, when they arrive
        };
        if self.active.is_none() && self.team_in_formation(slot) && !self.heard_everyone(slot) {
            return false; // a joiner infers the places: wait for a period of broadcasts
        }
        let command = p.command;
        let rotation = Rotation::new(command.heading.rad());
        self.assign(&formation, &rotation, slot);
        self.active = Some(Active {
            command,
            formation,
            rotation,
            epsilon: command.gain.epsilon(),
        });
        self.pending = None;
        self.stats.switches = self.stats.switches.saturating_add(1);
        true
    }

    /// Whether teammates have been broadcasting poses lately (they hold a formation).
    pub(super) fn team_in_formation(&self, slot: u32) -> bool {
        self.last_pose_heard
            .is_some_and(|h| slot.saturating_sub(h) <= self.cfg.silence_limit)
    }

    /// Whether every live teammate's pose was heard within the last period.
    pub(super) fn heard_everyone(&self, slot: u32) -> bool {
        let window = self.cfg.period_slots as u32 + 1;
        self.members.iter().enumerate().all(|(id, m)| {
            id == self.id.index()
                || !self.live(id, slot)
                || m.applied
                    .get()
                    .is_some_and(|a| slot.saturating_sub(a) <= window)
        })
    }

    /// Places for a new formation. Shared information, the same on every robot that followed
    /// the team: the formation in force (offsets, heading), the places held in it (by id) and
    /// the new command. From that, the assignment of least squared travel (Hungarian, cost =
    /// squared distance between a robot's old place and a new place, both centred, in the world
    /// frame). Squared, not plain, distance is what keeps the robots apart on the way (Turpin,
    /// Michael and Kumar's CAPT, 2014). At the optimum no two robots i, j gain by swapping
    /// places; expanded, that is u·w ≥ 0 for u = a_i − a_j and w = b_i − b_j (old and new
    /// places). On straight paths taken together, a_i + t(b_i − a_i), the pair's difference is
    /// (1 − t)u + tw, and |(1 − t)u + tw|² ≥ ((1 − t)² + t²)·min(|u|, |w|)² ≥ min(|u|, |w|)²/2.
    /// Least plain travel has no such bound: into a column it sends a robot from the flank to
    /// the front past the robot already there. It also mostly keeps the robots' neighbours, so
    /// the dependent robots' places of the first formation ([`Protocol::start_in`]) carry over.
    pub(super) fn assign(&mut self, new: &Formation, rotation: &Rotation, slot: u32) {
        let mut rows: heapless::Vec<u8, MAX_ROBOTS> = heapless::Vec::new();
        let mut out = [None; MAX_ROBOTS];
        if let Some(old) = self.active.as_ref() {
            for (id, m) in self.members.iter().enumerate() {
                if m.place != NO_PLACE {
                    let _ = rows.push(id as u8);
                }
            }
            let members = &self.members;
            let cost = |r: usize, c: usize| {
                let from = rows
                    .get(r)
                    .and_then(|&id| members.get(id as usize))
                    .and_then(|m| old.formation.world_offset(m.place as usize, &old.rotation))
                    .unwrap_or_else(Vec2::zeros);
                let to = new.world_offset(c, rotation).unwrap_or_else(Vec2::zeros);
                norm2(from - to)
            };
            if self
                .hungarian
                .solve(rows.len(), new.len(), cost, &mut out)
                .is_err()
            {
                out = [None; MAX_ROBOTS];
                for (r, o) in out.iter_mut().enumerate().take(rows.len().min(new.len())) {
                    *o = Some(r);
                }
            }
        } else if self.team_in_formation(slot) {
            // Joining a team already in formation: infer its places from where it is.
            self.infer(new, rotation, slot, &mut rows, &mut out);
        } else {
            // The first formation: the paper's fixed indices, the k-th live id at place k
            // (robot i at place i for ids 0..N).
            for id in 0..MAX_ROBOTS {
                if self.live(id, slot) && rows.len() < new.len() {
                    let k = rows.len();
                    let _ = rows.push(id as u8);
                    out[k] = Some(k);
                }
            }
        }
        for m in self.members.iter_mut() {
            m.place = NO_PLACE;
        }
        for (r, o) in out.iter().enumerate().take(rows.len()) {
            if let (Some(c), Some(&id)) = (o, rows.get(r))
                && let Some(m) = self.members.get_mut(id as usize)
            {
                m.place = *c as u8;
            }
        }
        // Live robots left without a place (joined since) take the free ones, by id.
        for id in 0..MAX_ROBOTS {
            if self.live(id, slot) && self.members[id].place == NO_PLACE {
                let free =
                    (0..new.len()).find(|&p| self.members.iter().all(|m| m.place as usize != p));
                if let Some(p) = free {
                    self.members[id].place = p as u8;
                }
            }
        }
    }

    /// The roles of the team's robots by id (`roles[i]` robot i's), as the team's configuration
    /// gives them to every robot at boot: what [`Protocol::start_in`] places the dependent
    /// robots by. This robot's own role is its configuration's whatever `roles` says. Not
    /// called, or called with no roles: every robot takes the place of its id.
    pub fn set_team_roles(&mut self, roles: &[Role]) {
        for (m, r) in self.members.iter_mut().zip(roles) {
            m.dependent = *r == Role::Dependent;
        }
    }

    /// Whether robot `id` is dependent: this robot's own role, a teammate's as the team's
    /// configuration gave it ([`Protocol::set_team_roles`]).
    fn is_dependent(&self, id: u8) -> bool {
        if id == self.id.0 {
            self.cfg.role == Role::Dependent
        } else {
            self.members.get(id as usize).is_some_and(|m| m.dependent)
        }
    }

    /// Hungarian between the robots heard (their last broadcast x̄) and the places.
    pub(super) fn infer(
        &mut self,
        new: &Formation,
        rotation: &Rotation,
        slot: u32,
        rows: &mut heapless::Vec<u8, MAX_ROBOTS>,
        out: &mut [Option<usize>; MAX_ROBOTS],
    ) {
        for (id, m) in self.members.iter().enumerate() {
            if m.x_bar.is_some() && id != self.id.index() && self.live(id, slot) {
                let _ = rows.push(id as u8);
            }
        }
        let Some(anchor) = rows
            .first()
            .and_then(|&id| self.members.get(id as usize))
            .and_then(|m| m.x_bar)
        else {
            return;
        };
        // The centre c is unknown (places may be empty): anchor the first robot heard on each
        // place in turn, c = x̄_0 - f_p, and keep the assignment of least total residual. For a
        // team in formation the right anchor leaves residuals of almost zero and any wrong one
        // at least a spacing. N Hungarians: O(N⁴), once, when a robot joins.
        let mut best = f32::INFINITY;
        let mut trial = [None; MAX_ROBOTS];
        for p in 0..new.len() {
            let centre = anchor - new.world_offset(p, rotation).unwrap_or_else(Vec2::zeros);
            let members = &self.members;
            let cost = |r: usize, c: usize| {
                let x = rows
                    .get(r)
                    .and_then(|&id| members.get(id as usize))
                    .and_then(|m| m.x_bar)
                    .unwrap_or(centre);
                let f = new.world_offset(c, rotation).unwrap_or_else(Vec2::zeros);
                norm(x - centre - f)
            };
            match self
                .hungarian
                .solve(rows.len(), new.len(), cost, &mut trial)
            {
                Ok(total) if total < best => {
                    best = total;
                    *out = trial;
                }
                _ => {}
            }
        }
    }
}
