//! Who is in the team: liveness from frames heard, the schedule's owner of each slot (eq. 17),
//! places for robots that join, dropped robots, and the slot claims of robots without an id.

use super::*;

impl Protocol {
    pub(super) fn live(&self, id: usize, slot: u32) -> bool {
        if id == self.id.index() {
            return true;
        }
        match self.members.get(id).and_then(|m| m.heard.get()) {
            Some(h) => slot.saturating_sub(h) <= self.cfg.silence_limit,
            None => false,
        }
    }

    /// Whose slot `slot` is, the broadcaster r(t) of eq. 17: the j-th live robot with a place
    /// (ascending id), j = slot mod period_slots (slot s is the paper's t = s + 1); `None` for an
    /// idle slot or without a formation.
    pub fn owner_of(&self, slot: u32) -> Option<RobotId> {
        self.active.as_ref()?;
        let j = (slot % self.cfg.period_slots as u32) as usize;
        let mut rank = 0;
        for (id, m) in self.members.iter().enumerate() {
            if m.place != NO_PLACE && self.live(id, slot) {
                if rank == j {
                    return Some(RobotId(id as u8));
                }
                rank += 1;
            }
        }
        None
    }

    pub(super) fn hear(&mut self, idx: usize, slot: u32) {
        let joined = !self.live(idx, slot);
        if let Some(m) = self.members.get_mut(idx) {
            m.heard = SlotMark::at(slot);
        }
        if joined {
            self.give_place(idx);
        }
    }

    /// A robot without a place that joins a formation takes the lowest free place.
    pub(super) fn give_place(&mut self, idx: usize) {
        let Some(active) = self.active.as_ref() else {
            return;
        };
        if self.members.get(idx).is_none_or(|m| m.place != NO_PLACE) {
            return;
        }
        let n = active.formation.len();
        let free = (0..n).find(|&p| self.members.iter().all(|m| m.place as usize != p));
        if let (Some(p), Some(m)) = (free, self.members.get_mut(idx)) {
            m.place = p as u8;
        }
    }

    pub(super) fn handle_claim(&mut self, now: Instant, theirs: u32, claim: &SlotClaim) {
        let slot = self.slot_at(now);
        if slot.saturating_sub(theirs) > self.cfg.silence_limit {
            return; // stale
        }
        if let Some(Claim::Claiming { wanted, .. }) = self.claim
            && claim.wanted.0 == wanted
            && claim.nonce < self.cfg.nonce
        {
            self.restart_claim(slot);
        }
    }

    pub(super) fn restart_claim(&mut self, slot: u32) {
        self.claim = Some(Claim::Listening {
            until: slot.saturating_add(1 + self.cfg.nonce % 4),
        });
    }

    pub(super) fn count_drops(&mut self, slot: u32) {
        let k = self.cfg.silence_limit;
        for m in self.members.iter() {
            if m.heard
                .get()
                .is_some_and(|h| slot.saturating_sub(h) == k.saturating_add(1))
            {
                self.stats.drops = self.stats.drops.saturating_add(1);
            }
        }
    }

    pub(super) fn run_claim(&mut self, slot: u32, send: &mut heapless::Vec<Message, MAX_SEND>) {
        match self.claim {
            None => {}
            Some(Claim::Listening { until }) if slot >= until => {
                let wanted =
                    (0..MAX_ROBOTS).find(|&id| !self.live(id, slot) || id == self.id.index());
                match wanted {
                    Some(w) if w < MAX_ROBOTS && self.id == RobotId::UNASSIGNED => {
                        self.claim = Some(Claim::Claiming {
                            wanted: w as u8,
                            until: slot.saturating_add(self.cfg.claim_slots),
                        });
                        self.send_claim(w as u8, send);
                    }
                    _ => self.restart_claim(slot),
                }
            }
            Some(Claim::Listening { .. }) => {}
            Some(Claim::Claiming { wanted, until }) => {
                if slot >= until {
                    self.id = RobotId(wanted);
                    self.claim = None;
                    self.give_place(wanted as usize);
                } else {
                    self.send_claim(wanted, send);
                }
            }
        }
    }

    pub(super) fn send_claim(&self, wanted: u8, send: &mut heapless::Vec<Message, MAX_SEND>) {
        let _ = send.push(Message::SlotClaim(SlotClaim {
            nonce: self.cfg.nonce,
            wanted: RobotId(wanted),
            role: self.cfg.role,
            body: self.cfg.body,
        }));
    }
}
