//! A small world for `formation::Protocol` tests: robots that drive straight to their targets
//! at a top speed, a broadcast radio that loses frames at a seeded rate, per-robot clocks with
//! an offset and a drift. The robot's estimate is its true position (localization is not under
//! test here); the formation is judged in x̄ space, where the protocol defines it.

#![allow(dead_code)]

use firmware_core::formation::{Observation, ProtocolConfig};
use firmware_core::formation::{Operator, Output, Protocol};
use firmware_core::geometry::{Pose, Vec2};
use firmware_core::rng::Rng;
use firmware_core::time::Instant;
use protocol::{Alpha, Frame, Stamp, Validity};

pub struct Bot {
    pub protocol: Protocol,
    pub pose: Pose,
    pub speed: f32,
    pub q: f32,
    pub alive: bool,
    pub clock_offset_us: i64,
    pub ppm: f64,
    pub last: Option<Output>,
}

pub struct Sim {
    pub bots: Vec<Bot>,
    pub loss: f32,
    pub rng: Rng,
    pub now_us: i64,
    pub dt_us: i64,
    air: Vec<(usize, Frame)>,
    pub frames_sent: u64,
    pub frames_lost: u64,
    /// A faulty member: rewrites (or adds to, or drops) what bot `i` sends at `now_us`.
    pub tamper: Option<Tamper>,
}

/// `(bot, now_us, its frames of this step)`: what a faulty member does to its own frames.
pub type Tamper = Box<dyn FnMut(usize, i64, &mut Vec<Frame>)>;

impl Sim {
    pub fn new(loss: f32, seed: u64, dt_ms: i64) -> Self {
        Self {
            bots: Vec::new(),
            loss,
            rng: Rng::new(seed),
            now_us: 0,
            dt_us: dt_ms * 1000,
            air: Vec::new(),
            frames_sent: 0,
            frames_lost: 0,
            tamper: None,
        }
    }

    pub fn add(&mut self, cfg: ProtocolConfig, pose: Pose, speed: f32, q: f32) -> usize {
        self.bots.push(Bot {
            protocol: Protocol::new(cfg).expect("config"),
            pose,
            speed,
            q,
            alive: true,
            clock_offset_us: 0,
            ppm: 0.0,
            last: None,
        });
        self.bots.len() - 1
    }

    pub fn local_now(&self, i: usize) -> Instant {
        let b = &self.bots[i];
        Instant::from_micros((self.now_us as f64 * (1.0 + b.ppm * 1e-6)) as i64 + b.clock_offset_us)
    }

    /// One control step for every live robot; frames sent now are heard next step.
    pub fn step(&mut self) {
        let dt = self.dt_us as f32 * 1e-6;
        let air = std::mem::take(&mut self.air);
        let mut next = Vec::new();
        for i in 0..self.bots.len() {
            if !self.bots[i].alive {
                continue;
            }
            let now = self.local_now(i);
            let mut inbox = Vec::new();
            for (from, frame) in &air {
                if *from == i {
                    continue;
                }
                if self.rng.uniform() < self.loss {
                    self.frames_lost += 1;
                    continue;
                }
                inbox.push(frame.clone());
            }
            let b = &mut self.bots[i];
            let obs = Observation::at(b.pose, b.q);
            let out = b.protocol.step(now, &obs, &inbox);
            if let (Some(goal), false) = (out.target, out.hold_still) {
                let d = goal.position() - b.pose.position();
                let n = d.norm();
                let reach = b.speed * dt;
                let mv = if n > reach { d * (reach / n) } else { d };
                b.pose.x += mv.x;
                b.pose.y += mv.y;
                b.pose.theta = goal.theta;
            }
            // The link would stamp and authenticate each frame; the protocol reads the stamp's
            // slot and the sender.
            let mut frames: Vec<Frame> = out
                .send
                .iter()
                .enumerate()
                .map(|(index, message)| Frame {
                    sender: out.id,
                    stamp: Stamp {
                        slot: out.slot,
                        index: index as u8,
                    },
                    message: message.clone(),
                })
                .collect();
            b.last = Some(out);
            if let Some(tamper) = self.tamper.as_mut() {
                tamper(i, self.now_us, &mut frames);
            }
            self.frames_sent += frames.len() as u64;
            next.extend(frames.into_iter().map(|f| (i, f)));
        }
        self.air = next;
        self.now_us += self.dt_us;
    }

    pub fn run_for(&mut self, secs: f32) {
        let steps = (secs * 1e6 / self.dt_us as f32) as usize;
        for _ in 0..steps {
            self.step();
        }
    }

    /// Runs until `until(sim)` or `secs` pass; returns whether it held.
    pub fn run_until(&mut self, secs: f32, mut until: impl FnMut(&Sim) -> bool) -> bool {
        let steps = (secs * 1e6 / self.dt_us as f32) as usize;
        for _ in 0..steps {
            if until(self) {
                return true;
            }
            self.step();
        }
        until(self)
    }

    /// x̄ of robot i as its teammates compute it (quantised α and q, Definition 2).
    pub fn x_bar(&self, i: usize) -> Vec2 {
        let b = &self.bots[i];
        let alpha = Alpha::from_alpha(b.protocol.config().alpha)
            .unwrap()
            .alpha();
        let q = Validity::from_q(b.q).unwrap().q();
        let k = Operator::new_checked(alpha).unwrap().factor(q).unwrap();
        k.apply_point(b.pose.position())
    }

    /// z_i = x̄_i - f_i (world frame), by robot `judge`'s view of the formation and places.
    pub fn z(&self, judge: usize, i: usize) -> Option<Vec2> {
        let p = &self.bots[judge].protocol;
        let (formation, heading) = p.formation()?;
        let id = self.bots[i].protocol.id();
        let place = p.place_of(id)?;
        let rot = firmware_core::formation::Rotation::new(heading);
        Some(self.x_bar(i) - formation.world_offset(place, &rot)?)
    }

    /// Formation error D (max pairwise |z_i - z_j|) over the live placed robots, judged by
    /// robot `judge`.
    pub fn disagreement(&self, judge: usize) -> f32 {
        let zs: Vec<Vec2> = (0..self.bots.len())
            .filter(|&i| self.bots[i].alive)
            .filter_map(|i| self.z(judge, i))
            .collect();
        let mut worst = 0.0f32;
        for a in &zs {
            for b in &zs {
                worst = worst.max((a - b).norm());
            }
        }
        worst
    }

    pub fn centre(&self, judge: usize) -> Vec2 {
        let zs: Vec<Vec2> = (0..self.bots.len())
            .filter(|&i| self.bots[i].alive)
            .filter_map(|i| self.z(judge, i))
            .collect();
        zs.iter().fold(Vec2::zeros(), |a, b| a + b) / zs.len().max(1) as f32
    }
}
