//! What the protocol sends: heartbeats, the pose broadcast in the own slot, relayed and
//! repeated formation commands with their offsets.

use super::*;

impl Protocol {
    pub(super) fn heartbeat(
        &self,
        slot: u32,
        obs: &Observation,
        send: &mut heapless::Vec<Message, MAX_SEND>,
    ) {
        let every = self.cfg.heartbeat_every;
        if every == 0 || !slot.is_multiple_of(every) {
            return;
        }
        let (Ok(x), Ok(y), Ok(vx), Ok(vy)) = (
            Coord::from_m(obs.estimate.x),
            Coord::from_m(obs.estimate.y),
            Speed::from_m_s(obs.velocity.x),
            Speed::from_m_s(obs.velocity.y),
        ) else {
            return;
        };
        let u = obs.uncertainty;
        let _ = send.push(Message::Heartbeat(Heartbeat {
            x,
            y,
            vx,
            vy,
            role: self.cfg.role,
            body: self.cfg.body,
            radius: self.cfg.radius,
            top_speed: self.cfg.top_speed,
            // Codes are monotone in σ: the larger code is the worse axis.
            sigma: u.sigma_x.max(u.sigma_y),
        }));
    }

    pub(super) fn pose_message(&self, obs: &Observation) -> Option<PoseBroadcast> {
        Some(PoseBroadcast {
            x: Coord::from_m(obs.estimate.x).ok()?,
            y: Coord::from_m(obs.estimate.y).ok()?,
            theta: Angle::from_rad(obs.estimate.theta).ok()?,
            validity: validity_code(obs.validity),
            alpha: alpha_code(self.cfg.alpha),
            uncertainty: obs.uncertainty,
        })
    }

    /// In its own slot a robot relays the pending command once, and every `refresh_periods`
    /// periods the command in force.
    pub(super) fn relay(&mut self, slot: u32, send: &mut heapless::Vec<Message, MAX_SEND>) {
        if self.pending.as_ref().is_some_and(|p| !p.issuer) {
            self.repeat_pending(send);
            return;
        }
        let every = self.cfg.refresh_periods;
        if every != 0
            && self.period_of(slot).is_multiple_of(every)
            && let Some(a) = self.active.as_ref()
            && self.pending.is_none()
        {
            let _ = send.push(Message::Formation(a.command));
            if a.command.shape == Shape::Custom {
                let offsets: heapless::Vec<Option<Vec2>, MAX_ROBOTS> =
                    a.formation.offsets().iter().map(|&f| Some(f)).collect();
                let id = a.command.id;
                self.push_offsets(id, &offsets, send);
            }
        }
    }

    pub(super) fn repeat_pending(&mut self, send: &mut heapless::Vec<Message, MAX_SEND>) {
        let Some(p) = self.pending.as_ref() else {
            return;
        };
        let _ = send.push(Message::Formation(p.command));
        if p.command.shape == Shape::Custom {
            let offsets = p.offsets.clone();
            let id = p.command.id;
            self.push_offsets(id, &offsets, send);
        }
    }

    /// Custom offsets, two a frame, as many frames as fit this step, rotating through them.
    pub(super) fn push_offsets(
        &mut self,
        id: u8,
        offsets: &[Option<Vec2>],
        send: &mut heapless::Vec<Message, MAX_SEND>,
    ) {
        let chunks = offsets.len().div_ceil(OFFSETS_PER_MESSAGE);
        if chunks == 0 {
            return;
        }
        for _ in 0..chunks {
            if send.is_full() {
                break;
            }
            let c = self.offsets_cursor as usize % chunks;
            self.offsets_cursor = ((c + 1) % chunks) as u8;
            let first = c * OFFSETS_PER_MESSAGE;
            let mut list = heapless::Vec::new();
            for f in offsets.iter().skip(first).take(OFFSETS_PER_MESSAGE) {
                let f = f.unwrap_or_else(Vec2::zeros);
                if let (Ok(x), Ok(y)) = (Coord::from_m(f.x), Coord::from_m(f.y)) {
                    let _ = list.push(Offset { x, y });
                }
            }
            let _ = send.push(Message::FormationOffsets(FormationOffsets {
                id,
                first: first as u8,
                offsets: list,
            }));
        }
    }
}
