//! The radio channel: broadcast within range, independent and bursty loss, latency. Frames are
//! only delivered within a team (teams use different channels and keys).

use std::collections::VecDeque;

use super::World;
use super::noise::Noise;

/// How the channel behaves.
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(default, deny_unknown_fields)]
pub struct RadioSpec {
    /// Range, metres.
    pub range: f64,
    /// Independent loss probability per frame and receiver.
    pub loss: f64,
    /// Gilbert-Elliott bursts per receiver: probability per frame of entering a burst (0: none).
    pub burst_enter: f64,
    /// Probability per frame of leaving a burst (mean burst length 1/leave frames).
    pub burst_leave: f64,
    /// Delivery delay, in world steps (0: delivered before the receiver's next control step).
    pub latency_steps: u32,
}

impl Default for RadioSpec {
    fn default() -> Self {
        Self {
            range: 50.0,
            loss: 0.0,
            burst_enter: 0.0,
            burst_leave: 0.5,
            latency_steps: 0,
        }
    }
}

/// Per-receiver channel state.
#[derive(Debug, Clone)]
pub struct Receiver {
    noise: Noise,
    in_burst: bool,
    /// (steps left, frame)
    in_flight: VecDeque<(u32, Vec<u8>)>,
    /// Frames lost to this receiver.
    pub lost: u64,
    /// Frames delivered to this receiver.
    pub delivered: u64,
}

impl Receiver {
    /// The channel state of receiver `robot`.
    pub fn new(seed: u64, robot: usize) -> Self {
        Self {
            noise: Noise::new(seed, robot, 3),
            in_burst: false,
            in_flight: VecDeque::new(),
            lost: 0,
            delivered: 0,
        }
    }

    fn lose(&mut self, spec: &RadioSpec) -> bool {
        if spec.burst_enter > 0.0 {
            self.in_burst = if self.in_burst {
                !self.noise.chance(spec.burst_leave)
            } else {
                self.noise.chance(spec.burst_enter)
            };
        }
        self.in_burst || self.noise.chance(spec.loss)
    }
}

impl World {
    /// Carries the frames sent this step, `(sender, frame)` in sender order, toward every
    /// teammate in range through the channel, and returns the frames due for delivery now as
    /// `(receiver, frame)`, including earlier frames whose latency has passed. `team[i]` is
    /// robot i's team; dead robots neither send nor receive. Deterministic.
    pub fn carry_frames(
        &self,
        sent: Vec<(usize, Vec<u8>)>,
        receivers: &mut [Receiver],
        team: &[usize],
        spec: &RadioSpec,
    ) -> Vec<(usize, Vec<u8>)> {
        let mut near = Vec::new();
        for (from, frame) in sent {
            if !self.bodies[from].alive {
                continue;
            }
            let origin = self.bodies[from].position;
            near.clear();
            self.grid.near(origin, spec.range, |j| near.push(j));
            near.sort_unstable();
            for &j in &near {
                if j == from || team[j] != team[from] || !self.bodies[j].alive {
                    continue;
                }
                if self.bodies[j].position.dist(origin) > spec.range {
                    continue;
                }
                let rx = &mut receivers[j];
                if rx.lose(spec) {
                    rx.lost += 1;
                } else {
                    rx.in_flight.push_back((spec.latency_steps, frame.clone()));
                }
            }
        }
        let mut due = Vec::new();
        for (j, rx) in receivers.iter_mut().enumerate() {
            // In place, oldest first: frames still waiting go round to the back in their order
            // (the deque keeps its buffer from step to step).
            for _ in 0..rx.in_flight.len() {
                let Some((left, frame)) = rx.in_flight.pop_front() else {
                    break;
                };
                if left == 0 {
                    rx.delivered += 1;
                    due.push((j, frame));
                } else {
                    rx.in_flight.push_back((left - 1, frame));
                }
            }
        }
        due
    }
}
