//! What a replay needs beyond the metrics: every robot at every recorded instant (true pose,
//! estimate with its heading, target, validity, holding, lost, stuck), a subsample of its
//! particle cloud, its newest laser scan, the teammates it heard on the radio, the formation's
//! places, and stuck episodes as marks. Kept only while [`Simulation::record`] is on, at the
//! instants of the trajectory rows; it only reads the firmware's state, so a run computes the
//! same with or without it.

use std::collections::HashMap;

use firmware_core::geometry::Vec2;
use firmware_core::sensors::RangeScan;

use super::Simulation;
use crate::world::CONTACT_HYSTERESIS_S;

/// At most this many particles a robot are kept per instant: enough to show the cloud's shape
/// and spread, a small part of a replay's size.
pub const PARTICLES_KEPT: usize = 24;

/// A laser scan as recorded: the beams' geometry and ranges (metres, in the robot's frame).
#[derive(Debug, Clone, PartialEq)]
pub struct ScanRecord {
    /// Angle of the first beam relative to the heading, radians.
    pub angle_min: f32,
    /// Angle between beams, radians.
    pub angle_increment: f32,
    /// The sensor's longest range; a reading at or beyond it saw nothing.
    pub max_range: f32,
    /// Ranges, metres.
    pub ranges: Vec<f32>,
}

impl From<&RangeScan> for ScanRecord {
    fn from(s: &RangeScan) -> Self {
        Self {
            angle_min: s.angle_min,
            angle_increment: s.angle_increment,
            max_range: s.max_range,
            ranges: s.ranges.to_vec(),
        }
    }
}

/// One robot at one recorded instant.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotFrame {
    /// True x, y (m) and heading (rad).
    pub truth: (f64, f64, f64),
    /// Its estimate x, y (m) and heading (rad).
    pub estimate: (f32, f32, f32),
    /// Its physical target, if it has one.
    pub target: Option<(f32, f32)>,
    /// Its validity q.
    pub validity: f32,
    /// It holds the team's slot (holds still).
    pub holding: bool,
    /// It counts itself lost.
    pub lost: bool,
    /// Its avoider reports no progress.
    pub stuck: bool,
    /// Its body is alive.
    pub alive: bool,
    /// Up to [`PARTICLES_KEPT`] of its particles (x, y), evenly through the filter's set; empty
    /// for a robot localized by a tracker (its filter is not used).
    pub particles: Vec<(f32, f32)>,
    /// Its newest laser scan since the previous instant, if one arrived.
    pub scan: Option<ScanRecord>,
    /// World indices of the robots whose frames it received since the previous instant.
    pub heard: Vec<u32>,
}

/// Every robot at one recorded instant.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// Time, seconds.
    pub t: f64,
    /// By world index; `None` before a robot's first control step.
    pub robots: Vec<Option<RobotFrame>>,
    /// The places of team 0's formation in force, about the centre its robots' true positions
    /// agree on (the mean of x_i - f_i); empty without a formation.
    pub places: Vec<(f64, f64)>,
}

/// A moment worth a mark on a replay's timeline that the metrics' events do not carry.
#[derive(Debug, Clone, PartialEq)]
pub struct Mark {
    /// Time, seconds.
    pub t: f64,
    /// World index of the robot.
    pub robot: usize,
    /// What began.
    pub what: &'static str,
}

/// What a run recorded for replays.
#[derive(Debug, Clone, Default)]
pub struct Recording {
    /// At the instants of the trajectory rows.
    pub frames: Vec<Frame>,
    /// Stuck episodes' starts (an episode ends after [`CONTACT_HYSTERESIS_S`] unstuck, as a
    /// contact does).
    pub marks: Vec<Mark>,
    /// Per robot: when it was last stuck.
    stuck_last: Vec<Option<f64>>,
    /// Per robot: senders heard since the last frame.
    heard: Vec<Vec<u32>>,
    /// Per robot: a laser scan not yet in a frame.
    scans: Vec<Option<ScanRecord>>,
    /// Frames in flight on the radio: bytes to sender (frames carry MACs and counters, so their
    /// bytes are unique within the latency).
    in_flight: HashMap<Vec<u8>, (usize, u64)>,
}

impl Recording {
    fn grow(&mut self, n: usize) {
        if self.heard.len() < n {
            self.heard.resize(n, Vec::new());
            self.scans.resize(n, None);
            self.stuck_last.resize(n, None);
        }
    }

    /// Notes the scan robot `i` was just given.
    pub fn scan(&mut self, i: usize, scan: &RangeScan) {
        self.grow(i + 1);
        self.scans[i] = Some(scan.into());
    }

    /// Notes the frames sent in control step `step`, `(sender, bytes)`.
    pub fn sent(&mut self, step: u64, sent: &[(usize, Vec<u8>)]) {
        for (from, bytes) in sent {
            self.in_flight.insert(bytes.clone(), (*from, step));
        }
    }

    /// Notes the frames delivered in control step `step`, `(receiver, bytes)`; forgets frames
    /// older than `latency` steps (delivered or lost by now).
    pub fn delivered(&mut self, step: u64, latency: u64, due: &[(usize, Vec<u8>)]) {
        for (to, bytes) in due {
            if let Some(&(from, _)) = self.in_flight.get(bytes) {
                self.grow(to + 1);
                let heard = &mut self.heard[*to];
                if !heard.contains(&(from as u32)) {
                    heard.push(from as u32);
                }
            }
        }
        self.in_flight
            .retain(|_, (_, sent)| step.saturating_sub(*sent) <= latency);
    }

    /// Notes robot `i`'s stuck flag at `t`: a mark when an episode begins.
    pub fn stuck(&mut self, t: f64, i: usize, stuck: bool) {
        self.grow(i + 1);
        if !stuck {
            return;
        }
        let new = self.stuck_last[i].is_none_or(|last| t - last > CONTACT_HYSTERESIS_S);
        if new {
            self.marks.push(Mark {
                t,
                robot: i,
                what: "stuck",
            });
        }
        self.stuck_last[i] = Some(t);
    }

    /// Records every robot of `sim` at `t`.
    pub fn capture(&mut self, sim: &Simulation, t: f64) {
        self.grow(sim.robots.len());
        let robots = sim
            .robots
            .iter()
            .map(|robot| {
                let out = robot.last.as_ref()?;
                let body = &sim.world.bodies[robot.index];
                let particles = if robot.senses.tracker.is_some() {
                    Vec::new()
                } else {
                    {
                        let n = robot.firmware.particles();
                        robot
                            .firmware
                            .particle_positions(n.div_ceil(PARTICLES_KEPT))
                    }
                };
                Some(RobotFrame {
                    truth: (body.position.x, body.position.y, body.theta),
                    estimate: (out.estimate.x, out.estimate.y, out.estimate.theta),
                    target: out.target.map(|p| (p.x, p.y)),
                    validity: out.validity,
                    holding: out.hold_still,
                    lost: out.events.lost,
                    stuck: out.events.stuck,
                    alive: body.alive,
                    particles,
                    scan: self.scans[robot.index].take(),
                    heard: std::mem::take(&mut self.heard[robot.index]),
                })
            })
            .collect();
        self.frames.push(Frame {
            t,
            robots,
            places: places(sim),
        });
    }
}

/// The places of team 0's formation in force, about the centre its placed robots' true
/// positions agree on.
fn places(sim: &Simulation) -> Vec<(f64, f64)> {
    let Some(leader) = sim.leader() else {
        return Vec::new();
    };
    let Some((formation, heading)) = sim.robots[leader]
        .firmware
        .protocol()
        .formation()
        .map(|(f, h)| (f.clone(), h))
    else {
        return Vec::new();
    };
    let mut offsets = vec![Vec2::zeros(); formation.len()];
    formation.world_offsets(heading, &mut offsets);
    let (mut sum, mut n) = ((0.0, 0.0), 0usize);
    for robot in sim
        .robots
        .iter()
        .filter(|r| r.team == 0 && sim.alive(r.index))
    {
        let place = {
            let id = robot.firmware.id();
            (id != protocol::RobotId::UNASSIGNED)
                .then(|| robot.firmware.protocol().place_of(id))
                .flatten()
        };
        let Some(offset) = place.and_then(|p| offsets.get(p)) else {
            continue;
        };
        let p = sim.world.bodies[robot.index].position;
        sum.0 += p.x - offset.x as f64;
        sum.1 += p.y - offset.y as f64;
        n += 1;
    }
    if n == 0 {
        return Vec::new();
    }
    let centre = (sum.0 / n as f64, sum.1 / n as f64);
    offsets
        .iter()
        .map(|o| (centre.0 + o.x as f64, centre.1 + o.y as f64))
        .collect()
}
