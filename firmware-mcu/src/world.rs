//! A minimal world on the chip: bodies that move as commanded, landmarks and posts, a camera, a
//! laser and a broadcast radio, enough to close the loop around real Controllers.
//!
//! Deliberately simple (the host simulator is the full one): the bodies follow their commands
//! exactly (a wheeled body along the arc of (v, ω), a legged one by (vx, vy, ω)), and only the
//! sensors err: odometry by a few per cent, sightings by a few centimetres and hundredths of a
//! radian, from the world's own seeded [`Rng`], so every run is the same.

use crate::board::PortRunner;
use firmware_core::config::MAX_SIGHTINGS;
use firmware_core::controller::RadioPayload;
use firmware_core::fastmath;
use firmware_core::geometry::{Pose, Vec2};
use firmware_core::motion::BodyCommand;
use firmware_core::rng::Rng;
use firmware_core::sensors::{MarkerKind, OdometryDelta, RangeScan, Sighting, SightingTarget};
use protocol::RobotId;

/// The landmarks of the arena (id, x, y), metres: its walls' corners and midpoints.
pub const LANDMARKS: [(u8, f32, f32); 8] = [
    (0, -6.0, -6.0),
    (1, 0.0, -6.5),
    (2, 6.0, -6.0),
    (3, 6.5, 0.0),
    (4, 6.0, 6.0),
    (5, 0.0, 6.5),
    (6, -6.0, 6.0),
    (7, -6.5, 0.0),
];

/// Posts in the arena (x, y, radius), metres: in the map, and seen by the laser.
pub const POSTS: [(f32, f32, f32); 2] = [(3.0, -2.5, 0.2), (-2.5, 3.0, 0.25)];

/// A robot's body radius, metres (what the laser sees of a teammate).
pub const BODY_RADIUS: f32 = 0.25;

/// What a robot's camera reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Eyes {
    /// The static landmarks (independent robots).
    Landmarks,
    /// Teammates' markers (dependent robots): single-colour up close, sequenced-colour far.
    Markers,
}

/// The camera: range, field of view, noise.
#[derive(Debug, Clone, Copy)]
pub struct CameraModel {
    /// Longest range at which a landmark is recognised, metres.
    pub landmark_range: f32,
    /// Half the horizontal field of view, radians.
    pub half_fov: f32,
    /// Most sightings in a frame (the nearest are kept).
    pub max_sightings: usize,
    /// Range noise σ: this plus `range_sigma_rel` per metre.
    pub range_sigma: f32,
    /// Relative range noise.
    pub range_sigma_rel: f32,
    /// Bearing noise σ, radians.
    pub bearing_sigma: f32,
    /// Single-colour markers are recognised (with a bearing) up to this range, metres.
    pub single_colour_range: f32,
    /// Sequenced-colour markers (range only) up to this range, metres.
    pub sequenced_colour_range: f32,
}

impl CameraModel {
    /// A wide-angle camera on an indoor robot.
    pub const DEFAULT: Self = Self {
        landmark_range: 9.0,
        half_fov: 1.2,
        max_sightings: 3,
        range_sigma: 0.02,
        range_sigma_rel: 0.01,
        bearing_sigma: 0.02,
        single_colour_range: 3.0,
        sequenced_colour_range: 9.0,
    };
}

/// The laser: a 180° scan at 1°, 8 m.
pub const SCAN_BEAMS: usize = 181;
/// The laser's range, metres.
pub const SCAN_RANGE: f32 = 8.0;

/// The world of `R` robots.
#[derive(Debug)]
pub struct World<const R: usize> {
    /// True poses.
    pub truth: [Pose; R],
    /// What each robot's camera sees.
    pub eyes: [Eyes; R],
    /// Whether robot `i` is independent (carries markers its teammates see).
    pub independent: [bool; R],
    /// The camera.
    pub camera: CameraModel,
    /// Relative odometry error σ (translation and rotation).
    pub odometry_sigma: f32,
    commands: [(f32, f32, f32); R],
    rng: Rng,
}

impl<const R: usize> World<R> {
    /// Robots at `truth`, all still.
    pub fn new(truth: [Pose; R], eyes: [Eyes; R], seed: u64) -> Self {
        Self {
            truth,
            eyes,
            independent: eyes.map(|e| e == Eyes::Landmarks),
            camera: CameraModel::DEFAULT,
            odometry_sigma: 0.02,
            commands: [(0.0, 0.0, 0.0); R],
            rng: Rng::new(seed),
        }
    }

    /// Fills robot `i`'s sensor ports before its step: a camera frame, and a laser scan if
    /// `with_scan` (in the laser-less image the robot has no laser: nothing is rendered).
    pub fn sense<const N: usize>(&mut self, i: usize, r: &mut PortRunner<N>, with_scan: bool) {
        let mut frame = heapless::Vec::new();
        self.sightings(i, &mut frame);
        r.camera.frame = Some(frame);
        #[cfg(feature = "laser")]
        if with_scan {
            let mut scan = RangeScan::new(0.0, 0.0, 0.0);
            self.scan(i, &mut scan);
            r.range.load(&scan);
        }
        #[cfg(not(feature = "laser"))]
        let _ = with_scan;
    }

    /// Takes robot `i`'s drive command after its step, moves its body for `dt` seconds and adds
    /// the measured motion to its odometer.
    pub fn act<const N: usize>(&mut self, i: usize, r: &mut PortRunner<N>, dt: f32) {
        if let Some(c) = r.drive.command {
            self.command(i, &c);
        }
        let d = self.advance(i, dt);
        let p = &mut r.odometer.pending;
        let (s, c) = sin_cos(p.dtheta);
        *p = OdometryDelta {
            dx: p.dx + c * d.dx - s * d.dy,
            dy: p.dy + s * d.dx + c * d.dy,
            dtheta: p.dtheta + d.dtheta,
        };
    }

    /// Sets robot `i`'s body velocity from a command.
    pub fn command(&mut self, i: usize, c: &BodyCommand) {
        if let Some(v) = self.commands.get_mut(i) {
            *v = c.body_velocity();
        }
    }

    /// Moves robot `i` for `dt` seconds at its commanded velocity; returns its odometer's
    /// (noisy) reading of the motion, in the body frame at the start.
    pub fn advance(&mut self, i: usize, dt: f32) -> OdometryDelta {
        let Some(&(vx, vy, w)) = self.commands.get(i) else {
            return OdometryDelta::ZERO;
        };
        let dth = w * dt;
        // The exact arc: the chord of a constant-velocity turn points half the turn ahead.
        let (sh, ch) = sin_cos(0.5 * dth);
        let sinc = if dth.abs() < 1e-4 {
            1.0
        } else {
            sh / (0.5 * dth)
        };
        let (fx, fy) = (vx * dt * sinc, vy * dt * sinc);
        let d = OdometryDelta {
            dx: ch * fx - sh * fy,
            dy: sh * fx + ch * fy,
            dtheta: dth,
        };
        let p = &mut self.truth[i];
        let (s, c) = sin_cos(p.theta);
        p.x += c * d.dx - s * d.dy;
        p.y += s * d.dx + c * d.dy;
        p.theta = fastmath::wrap(p.theta + d.dtheta);
        let e = self.odometry_sigma;
        OdometryDelta {
            dx: d.dx * (1.0 + e * self.rng.normal()),
            dy: d.dy * (1.0 + e * self.rng.normal()),
            dtheta: d.dtheta * (1.0 + e * self.rng.normal()),
        }
    }

    /// Robot `i`'s camera frame: the nearest landmarks or teammate markers in view.
    pub fn sightings(&mut self, i: usize, out: &mut heapless::Vec<Sighting, MAX_SIGHTINGS>) {
        out.clear();
        let me = self.truth[i];
        let cam = self.camera;
        let mut found: heapless::Vec<(f32, SightingTarget, MarkerKind, Vec2), 16> =
            heapless::Vec::new();
        match self.eyes[i] {
            Eyes::Landmarks => {
                for &(id, x, y) in &LANDMARKS {
                    let at = Vec2::new(x, y);
                    let _ =
                        found.push((0.0, SightingTarget::Landmark(id), MarkerKind::Landmark, at));
                }
            }
            Eyes::Markers => {
                for j in 0..R {
                    if j != i && self.independent[j] {
                        let at = self.truth[j].position();
                        let target = SightingTarget::Robot(RobotId(j as u8));
                        let _ = found.push((0.0, target, MarkerKind::SingleColour, at));
                    }
                }
            }
        }
        for f in found.iter_mut() {
            let d = f.3 - me.position();
            f.0 = d.norm();
        }
        // Nearest first (an insertion sort: a handful of entries, and no sort code in flash).
        for i in 1..found.len() {
            let mut j = i;
            while j > 0 && found[j].0 < found[j - 1].0 {
                found.swap(j, j - 1);
                j -= 1;
            }
        }
        for &(range, target, kind, at) in &found {
            if out.len() >= cam.max_sightings.min(MAX_SIGHTINGS) {
                break;
            }
            let d = at - me.position();
            let bearing = fastmath::wrap(firmware_core::fastmath::atan2(d.y, d.x) - me.theta);
            let kind = match kind {
                MarkerKind::Landmark if range <= cam.landmark_range => MarkerKind::Landmark,
                MarkerKind::SingleColour if range <= cam.single_colour_range => kind,
                MarkerKind::SingleColour if range <= cam.sequenced_colour_range => {
                    MarkerKind::SequencedColour
                }
                _ => continue,
            };
            if bearing.abs() > cam.half_fov {
                continue;
            }
            let range_m =
                range + (cam.range_sigma + cam.range_sigma_rel * range) * self.rng.normal();
            let bearing_rad = match kind {
                MarkerKind::SequencedColour => None,
                _ => Some(bearing + cam.bearing_sigma * self.rng.normal()),
            };
            let _ = out.push(Sighting {
                target,
                kind,
                range_m: range_m.max(0.0),
                bearing_rad,
            });
        }
    }

    /// Robot `i`'s laser scan: posts and the other robots' bodies.
    pub fn scan(&mut self, i: usize, out: &mut RangeScan) {
        let me = self.truth[i];
        let inc = core::f32::consts::PI / (SCAN_BEAMS - 1) as f32;
        *out = RangeScan::new(-core::f32::consts::FRAC_PI_2, inc, SCAN_RANGE);
        let mut circles: heapless::Vec<(Vec2, f32), { POSTS.len() + 16 }> = heapless::Vec::new();
        for &(x, y, r) in &POSTS {
            let _ = circles.push((Vec2::new(x, y), r));
        }
        for (j, p) in self.truth.iter().enumerate() {
            if j != i {
                let _ = circles.push((p.position(), BODY_RADIUS));
            }
        }
        let (s0, c0) = sin_cos(me.theta + out.angle_min);
        let (si, ci) = sin_cos(inc);
        let mut dir = Vec2::new(c0, s0);
        for _ in 0..SCAN_BEAMS {
            let mut best = SCAN_RANGE;
            for &(centre, r) in &circles {
                // |o + t·dir - c|² = r², the nearer root.
                let oc = me.position() - centre;
                let b = oc.dot(&dir);
                let disc = b * b - (oc.dot(&oc) - r * r);
                if disc >= 0.0 {
                    let t = -b - fastmath::sqrt(disc);
                    if t > 0.0 && t < best {
                        best = t;
                    }
                }
            }
            let noisy = if best < SCAN_RANGE {
                best + 0.01 * self.rng.normal()
            } else {
                SCAN_RANGE
            };
            let _ = out.ranges.push(noisy);
            dir = Vec2::new(ci * dir.x - si * dir.y, si * dir.x + ci * dir.y);
        }
    }
}

/// Delivers every robot's sent frames to every other robot (a broadcast radio within range of
/// all; a full inbox drops the frame, as a radio's full receive FIFO does).
pub fn exchange<const N: usize>(runners: &mut [PortRunner<N>]) {
    for from in 0..runners.len() {
        let sent = core::mem::take(&mut runners[from].radio.outbox);
        for (to, r) in runners.iter_mut().enumerate() {
            if to != from {
                for frame in &sent {
                    let _ = r.radio.inbox.push_back(*frame);
                }
            }
        }
    }
}

/// Delivers `frames` to one robot.
pub fn deliver<const N: usize>(r: &mut PortRunner<N>, frames: &[RadioPayload]) {
    for f in frames {
        let _ = r.radio.inbox.push_back(*f);
    }
}

fn sin_cos(x: f32) -> (f32, f32) {
    fastmath::sin_cos(x)
}
