//! Sensors as the robots have them: odometry with noise, slip and bias; cameras with a field of
//! view, a range per marker kind, noise and occlusion; a laser rangefinder.

use firmware_core::sensors::{MarkerKind, OdometryDelta, RangeScan, Sighting, SightingTarget};
use protocol::RobotId;

use super::World;
use super::body::Increment;
use super::geometry::{P2, wrap};
use super::noise::Noise;

/// How an odometer errs. Errors are a random walk: their variance grows with the motion.
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(default, deny_unknown_fields)]
pub struct OdometrySpec {
    /// Standard deviation of translation error, metres per √metre travelled.
    pub translation_noise: f64,
    /// Standard deviation of heading error, radians per √(radian turned + metre travelled).
    pub rotation_noise: f64,
    /// Multiplicative bias of the reported translation (0.1: always 10 % long).
    pub bias: f64,
    /// Probability per step that the wheels slip: the step's motion is not measured.
    pub slip: f64,
}

impl Default for OdometrySpec {
    fn default() -> Self {
        Self {
            translation_noise: 0.03,
            rotation_noise: 0.03,
            bias: 0.0,
            slip: 0.0,
        }
    }
}

/// What a robot's odometer reports for a true increment.
pub fn measure_odometry(spec: &OdometrySpec, truth: Increment, noise: &mut Noise) -> OdometryDelta {
    if noise.chance(spec.slip) {
        return OdometryDelta::ZERO;
    }
    let k = 1.0 + spec.bias;
    let dist = truth.dx.hypot(truth.dy);
    let r_sigma = spec.rotation_noise * (truth.dtheta.abs() + dist).sqrt();
    OdometryDelta {
        dx: (k * truth.dx + noise.gauss(spec.translation_noise * truth.dx.abs().sqrt())) as f32,
        dy: (k * truth.dy + noise.gauss(spec.translation_noise * truth.dy.abs().sqrt())) as f32,
        dtheta: (truth.dtheta + noise.gauss(r_sigma)) as f32,
    }
}

/// What a camera sees and how well.
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(default, deny_unknown_fields)]
pub struct CameraSpec {
    /// Horizontal field of view, degrees.
    pub fov_deg: f64,
    /// Longest range at which a static landmark is recognised, metres (0: it sees none).
    pub landmark_range: f64,
    /// Longest range for sequenced-colour markers, metres.
    pub sequenced_range: f64,
    /// Longest range for single-colour markers, metres.
    pub single_range: f64,
    /// Range noise: standard deviation relative to range.
    pub range_noise: f64,
    /// Bearing noise, radians.
    pub bearing_noise: f64,
    /// Multiplicative range bias (the paper's Aibo: estimates always too large).
    pub range_bias: f64,
}

impl Default for CameraSpec {
    fn default() -> Self {
        Self {
            fov_deg: 60.0,
            landmark_range: 0.0,
            sequenced_range: 6.0,
            single_range: 2.0,
            range_noise: 0.03,
            bearing_noise: 0.02,
            range_bias: 0.0,
        }
    }
}

/// What a laser rangefinder measures.
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(default, deny_unknown_fields)]
pub struct LaserSpec {
    /// Beams across the field of view.
    pub beams: usize,
    /// Field of view, degrees, centred ahead.
    pub fov_deg: f64,
    /// Longest range, metres.
    pub max_range: f64,
    /// Range noise, metres.
    pub noise: f64,
}

impl Default for LaserSpec {
    fn default() -> Self {
        Self {
            beams: 181,
            fov_deg: 180.0,
            max_range: 8.0,
            noise: 0.01,
        }
    }
}

impl World {
    /// Distance along a ray to the nearest obstacle or other robot body, up to `max`.
    pub fn cast(&self, origin: P2, dir: P2, max: f64, skip: usize) -> f64 {
        let mut best = max;
        for o in &self.obstacles {
            if let Some(t) = o.ray_hit(origin, dir) {
                best = best.min(t);
            }
        }
        self.grid.near(origin, max, |j| {
            if j != skip {
                let b = &self.bodies[j];
                if let Some(t) = super::geometry::ray_circle(origin, dir, b.position, b.spec.radius)
                {
                    best = best.min(t);
                }
            }
        });
        best
    }

    fn visible(&self, from: usize, target: P2, target_body: Option<usize>) -> bool {
        let origin = self.bodies[from].position;
        let d = target.dist(origin);
        if d < 1e-9 {
            return false;
        }
        let dir = (target - origin).scale(1.0 / d);
        let mut clear = true;
        for o in &self.obstacles {
            if o.ray_hit(origin, dir).is_some_and(|t| t < d - 1e-6) {
                clear = false;
            }
        }
        if clear {
            // A body that cuts the segment has its centre within half its length and a radius of
            // the segment's middle: a quarter of the cells of a query round the origin.
            let middle = origin + (target - origin).scale(0.5);
            self.grid.near(middle, 0.5 * d + self.max_body_radius, |j| {
                if clear && j != from && Some(j) != target_body {
                    let b = &self.bodies[j];
                    let surface = d - b.spec.radius;
                    if super::geometry::ray_circle(origin, dir, b.position, b.spec.radius)
                        .is_some_and(|t| t < surface)
                    {
                        clear = false;
                    }
                }
            });
        }
        clear
    }

    /// One camera frame of robot `i`: landmarks and teammates' markers in view, with noise.
    /// `markers(j)` says which robot ids' markers robot `j` carries (`None`: no markers, or not
    /// a teammate).
    pub fn camera_frame(
        &self,
        i: usize,
        spec: &CameraSpec,
        markers: &dyn Fn(usize) -> Option<RobotId>,
        noise: &mut Noise,
    ) -> Vec<Sighting> {
        let me = &self.bodies[i];
        let half_fov = spec.fov_deg.to_radians() / 2.0;
        let mut out = Vec::new();
        let mut consider =
            |target: SightingTarget, kind: MarkerKind, p: P2, body: Option<usize>, max: f64| {
                let rel = p - me.position;
                let range = rel.norm();
                if range > max || range < 1e-6 {
                    return;
                }
                let bearing = wrap(rel.y.atan2(rel.x) - me.theta);
                if bearing.abs() > half_fov || !self.visible(i, p, body) {
                    return;
                }
                let measured =
                    range * (1.0 + spec.range_bias) * (1.0 + noise.gauss(spec.range_noise));
                let b = wrap(bearing + noise.gauss(spec.bearing_noise));
                out.push(Sighting {
                    target,
                    kind,
                    range_m: measured.max(0.0) as f32,
                    bearing_rad: (kind != MarkerKind::SequencedColour).then_some(b as f32),
                });
            };
        if spec.landmark_range > 0.0 {
            let mut near = Vec::new();
            self.landmark_grid
                .near(me.position, spec.landmark_range, |k| near.push(k));
            near.sort_unstable();
            for k in near {
                let (id, p) = self.landmarks[k];
                consider(
                    SightingTarget::Landmark(id),
                    MarkerKind::Landmark,
                    p,
                    None,
                    spec.landmark_range,
                );
            }
        }
        let reach = spec.sequenced_range.max(spec.single_range);
        if reach <= 0.0 {
            return out;
        }
        let mut near = Vec::new();
        self.grid.near(me.position, reach, |j| near.push(j));
        near.sort_unstable();
        for j in near {
            if j == i {
                continue;
            }
            let Some(id) = markers(j) else { continue };
            let p = self.bodies[j].position;
            let target = SightingTarget::Robot(id);
            consider(
                target,
                MarkerKind::SequencedColour,
                p,
                Some(j),
                spec.sequenced_range,
            );
            consider(
                target,
                MarkerKind::SingleColour,
                p,
                Some(j),
                spec.single_range,
            );
        }
        out
    }

    /// One laser scan of robot `i`, in its frame.
    pub fn laser_scan(&self, i: usize, spec: &LaserSpec, noise: &mut Noise) -> RangeScan {
        let me = &self.bodies[i];
        let beams = spec.beams.clamp(1, firmware_core::config::MAX_SCAN_BEAMS);
        let fov = spec.fov_deg.to_radians();
        let step = if beams > 1 {
            fov / (beams - 1) as f64
        } else {
            0.0
        };
        let mut scan = RangeScan::new(-fov as f32 / 2.0, step as f32, spec.max_range as f32);
        for k in 0..beams {
            let a = me.theta - fov / 2.0 + k as f64 * step;
            let dir = P2::new(a.cos(), a.sin());
            let r = self.cast(me.position, dir, spec.max_range, i);
            let r = if r >= spec.max_range {
                spec.max_range
            } else {
                (r + noise.gauss(spec.noise)).max(0.0)
            };
            let _ = scan.ranges.push(r as f32);
        }
        scan
    }
}
