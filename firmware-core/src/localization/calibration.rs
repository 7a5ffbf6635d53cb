//! Odometry that calibrates itself: a robot's distance scale, turn scale and heading drift,
//! learned online from the fixes the filter already makes.
//!
//! Odometry is biased in ways that are constant for a robot and different from robot to robot:
//! wheels a little smaller than nominal, a turn that falls short, one wheel slightly larger than
//! the other. Uncorrected, a bias turns every landmark gap into a drift that grows with the
//! gap. Three factors p = (s, k, c) model it:
//!
//! ```text
//! (dx', dy', dθ') = (s·dx, s·dy, k·dθ + c·dx)                              calibrated step
//! ```
//!
//! s the distance scale, k the turn scale, c the heading drift per metre driven forward
//! (a wheel-diameter mismatch). The filter moves its particles by the calibrated step (eq. 2).
//!
//! **Evidence**: the filter's own fixes. After each sighting that the filter used, its posterior
//! mean pose is a fix; two fixes a and b bracket a *segment*. Over the segment, the calibrated
//! steps compose into the chain g (where the odometry says b is, in a's frame), and alongside
//! it the chain's sensitivity to the factors J = ∂g/∂p and the odometry noise Q it
//! accumulated, step by step:
//!
//! ```text
//! g ← g ⊕ step'                   F = [[1, 0, -Δy], [0, 1, Δx], [0, 0, 1]]
//! J ← F J + G                     G = [[Δx/s, 0, 0], [Δy/s, 0, 0], [0, dθ, dx]]
//! Q ← F Q Fᵀ + M                  M: the step's noise from the motion model
//! ```
//!
//! (Δx, Δy) the step's translation in a's frame. At fix b the filter says where b is:
//! `z = (R(-θa)(pb - pa), θb - θa)`, and the innovation `ν = z - g` (heading wrapped) is, to
//! first order, `J δp` plus the fixes' own errors and the odometry's noise:
//!
//! ```text
//! S  = J Σ Jᵀ + R + Q             R: the fixes' covariance, each divided by its weight w
//! d² = νᵀ S⁻¹ ν                   accept the segment only if d² ≤ γ (χ²₃ at 0.999)
//! K  = Σ Jᵀ S⁻¹
//! p ← clamp(p + K ν),  Σ ← (I - K J) Σ + W·D
//! ```
//!
//! Σ the factors' covariance, from the prior [`CalibrationConfig::prior_sigma`]; W the wander
//! of the factors per metre driven ([`CalibrationConfig::wander_per_m`], a share of each
//! factor's prior variance) and D the segment's distance. The opening fix's own covariance is
//! linear in the chain: it enters Q when the segment opens (its position covariance turned into
//! its frame, its heading variance on the θ axis, which the F's carry into the lever arm
//! `(-g_y, g_x, 1)`), so a segment keeps of its fix only the pose and two variances. The weight w of a fix is 1 for a static landmark and, for a teammate's marker, the
//! teammate's own validity q (Definition 1): a fix is only as good as the landmark it came from.
//!
//! **Why it is slow, bounded and robust**:
//! - a segment closes only when the odometry noise it accumulated exceeds the noise of the fix
//!   that opened it, in heading or in position (`Q_θθ ≥ 2 var θa` or `tr Q_xy ≥ 2 tr Pa`):
//!   shorter segments would weigh the fixes' errors more than the odometry's bias;
//! - each accepted segment moves p by at most what Σ allows: the gain shrinks as evidence
//!   accumulates, and the wander keeps it from freezing;
//! - p stays within [`SCALE_RANGE`] and [`DRIFT_LIMIT`]: no plausible robot is outside;
//! - a segment whose innovation is improbable (a kidnapping, a recovery's jump, a wrong fix) is
//!   rejected whole by the gate, and the filter drops the open segment whenever recovery
//!   injects particles or it is initialised again.
//!
//! The prior's fixed point is the truth: when p is right, E[ν] = 0 whatever the filter's gain,
//! so the filter pulling its fixes toward the odometry slows the learning but does not bias it.
//! A factor whose prior σ is 0 is not learned.

use crate::fastmath;
use crate::geometry::Pose;
use crate::sensors::OdometryDelta;

/// The range a learned distance or turn scale is kept in.
pub const SCALE_RANGE: (f32, f32) = (0.8, 1.25);
/// The largest heading drift learned, rad/m (a 5 % wheel mismatch on a 0.25 m track).
pub const DRIFT_LIMIT: f32 = 0.2;
/// χ²₃ at 0.999: segments whose squared Mahalanobis innovation exceeds it are rejected.
pub const GATE: f32 = 16.27;

/// How the calibration learns.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CalibrationConfig {
    /// The prior σ of the distance scale, the turn scale and the heading drift (rad/m), around
    /// 1, 1 and 0; 0 for a factor that is not learned (all 0: no calibration).
    pub prior_sigma: [f32; 3],
    /// How much each factor may wander per metre driven, as a share of its prior variance
    /// (`prior_sigma²`): the process noise that keeps the learning from freezing.
    pub wander_per_m: f32,
}

impl CalibrationConfig {
    /// No calibration: the odometry as it is.
    pub const OFF: Self = Self {
        prior_sigma: [0.0; 3],
        wander_per_m: 0.0,
    };

    /// The distance and turn scales learned, the heading drift not: a prior σ of 0.1 each,
    /// odometry "good to about 10 %"; each may wander by a tenth of its prior σ per 100 m
    /// driven (10⁻⁴ of its prior variance per metre: 1 % per 100 m), wheels and floors
    /// changing slowly.
    pub const SCALES: Self = Self {
        prior_sigma: [0.1, 0.1, 0.0],
        wander_per_m: 1e-4,
    };

    /// [`Self::SCALES`] and the heading drift, with a prior σ of 0.1 rad/m.
    pub const SCALES_AND_DRIFT: Self = Self {
        prior_sigma: [0.1, 0.1, 0.1],
        wander_per_m: 1e-4,
    };

    /// Whether the config asks for any factor to be learned.
    pub fn is_requested(&self) -> bool {
        self.prior_sigma.iter().any(|s| *s > 0.0)
    }

    /// Whether any factor is learned: asked for, and built in (the `odometry-calibration`
    /// feature). Every use of the calibration is behind this, so an image built without the
    /// feature carries none of its code.
    pub fn is_on(&self) -> bool {
        cfg!(feature = "odometry-calibration") && self.is_requested()
    }

    /// Whether every value is finite and non-negative.
    pub fn is_valid(&self) -> bool {
        self.prior_sigma
            .iter()
            .chain(core::iter::once(&self.wander_per_m))
            .all(|v| v.is_finite() && *v >= 0.0)
    }
}

/// The factors learned so far.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OdometryFactors {
    /// s: distance travelled over distance reported.
    pub distance_scale: f32,
    /// k: angle turned over angle reported.
    pub turn_scale: f32,
    /// c: heading drift per metre reported forward, rad/m.
    pub drift_rad_per_m: f32,
}

impl OdometryFactors {
    /// No correction.
    pub const IDENTITY: Self = Self {
        distance_scale: 1.0,
        turn_scale: 1.0,
        drift_rad_per_m: 0.0,
    };
}

/// A fix: the filter's posterior after a sighting, and its weight.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fix {
    /// The mean pose.
    pub pose: Pose,
    /// The position covariance (xx, xy, yy), m².
    pub position: [f32; 3],
    /// The heading variance, rad².
    pub heading_var: f32,
    /// The fix's weight in (0, 1]: 1 for a static landmark, the teammate's q for a teammate.
    pub weight: f32,
}

/// What the calibration did with a fix.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FixOutcome {
    /// No segment was open: this fix opens one.
    Opened,
    /// The segment was too short to learn from, and stays open.
    TooShort,
    /// The segment was learned from; this fix opens the next.
    Learned,
    /// The segment's innovation failed the gate: nothing learned; this fix opens the next.
    Rejected,
}

/// A symmetric 3×3 matrix: (00, 01, 02, 11, 12, 22).
type Sym3 = [f32; 6];

/// The (row, column) of each entry of a [`Sym3`].
const UPPER: [(usize, usize); 6] = [(0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)];

const fn sym_diag(d: [f32; 3]) -> Sym3 {
    [d[0], 0.0, 0.0, d[1], 0.0, d[2]]
}

fn sym_at(m: &Sym3, i: usize, j: usize) -> f32 {
    let (a, b) = if i <= j { (i, j) } else { (j, i) };
    m[match (a, b) {
        (0, 0) => 0,
        (0, 1) => 1,
        (0, 2) => 2,
        (1, 1) => 3,
        (1, 2) => 4,
        _ => 5,
    }]
}

/// The inverse of a symmetric 3×3 matrix, if it is well conditioned.
fn sym_inverse(m: &Sym3) -> Option<Sym3> {
    let [a, b, c, d, e, f] = *m;
    let (c00, c01, c02) = (d * f - e * e, c * e - b * f, b * e - c * d);
    let det = a * c00 + b * c01 + c * c02;
    let scale = a * d * f;
    if !(det.is_finite() && det > 1e-12 * fastmath::max(scale, 1e-30)) {
        return None;
    }
    let inv = 1.0 / det;
    Some([
        c00 * inv,
        c01 * inv,
        c02 * inv,
        (a * f - c * c) * inv,
        (b * c - a * e) * inv,
        (a * d - b * b) * inv,
    ])
}

/// A fix's covariance weighed (divided by its weight) and, for the position, turned into the
/// frame of a heading (sin, cos): (xx, xy, yy) and the heading variance.
fn weighed_in_frame(fix: &Fix, sin: f32, cos: f32) -> ([f32; 3], f32) {
    let w = 1.0 / fastmath::max(fix.weight, 1e-3);
    let [p0, p1, p2] = fix.position.map(|v| v * w);
    let (c, s) = (cos, sin);
    (
        [
            c * c * p0 + 2.0 * c * s * p1 + s * s * p2,
            -c * s * p0 + (c * c - s * s) * p1 + c * s * p2,
            s * s * p0 - 2.0 * c * s * p1 + c * c * p2,
        ],
        fix.heading_var * w,
    )
}

/// An open segment: where the fix that opened it was, and what the odometry did since.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Segment {
    /// The opening fix's pose.
    anchor: Pose,
    /// The opening fix's weighed heading variance and position trace, for the length rule.
    anchor_var: (f32, f32),
    /// J = ∂g/∂p: its x and y rows, and its θ row's turn and drift columns (the distance
    /// scale does not turn: that column is 0). The factors stay put while a segment is open,
    /// so J also gives the chain g itself ([`Self::chain`]).
    jx: [f32; 3],
    /// See [`Self::jx`].
    jy: [f32; 3],
    /// See [`Self::jx`].
    jt: [f32; 2],
    /// The opening fix's covariance and the odometry noise accumulated since, Q (x, y, θ).
    q: Sym3,
    /// Distance reported, metres.
    distance: f32,
}

impl Segment {
    fn open(anchor: &Fix) -> Self {
        let (sin, cos) = fastmath::sin_cos(anchor.pose.theta);
        let (p, heading) = weighed_in_frame(anchor, sin, cos);
        Self {
            anchor: anchor.pose,
            anchor_var: (heading, p[0] + p[2]),
            jx: [0.0; 3],
            jy: [0.0; 3],
            jt: [0.0; 2],
            q: [p[0], p[1], 0.0, p[2], 0.0, heading],
            distance: 0.0,
        }
    }

    /// The calibrated chain g (x, y, θ in the anchor's frame) under the factors `p` the
    /// segment was driven with: the x and y sums of the steps are s times J's scale column,
    /// the heading sum is k Σdθ + c Σdx.
    fn chain(&self, p: &[f32; 3]) -> [f32; 3] {
        let s = fastmath::max(p[0], 1e-3);
        [
            s * self.jx[0],
            s * self.jy[0],
            p[1] * self.jt[0] + p[2] * self.jt[1],
        ]
    }

    /// J as a 3×3 matrix, by rows x, y, θ.
    fn jacobian(&self) -> [[f32; 3]; 3] {
        [self.jx, self.jy, [0.0, self.jt[0], self.jt[1]]]
    }

    /// Whether the odometry noise since the anchor exceeds the anchor's own, twice over, in
    /// heading or in position (see the module); Q less the anchor's part is the odometry's.
    fn is_long_enough(&self, p: &[f32; 3]) -> bool {
        let (heading, trace) = self.anchor_var;
        let g = self.chain(p);
        let lever = g[0] * g[0] + g[1] * g[1];
        self.q[5] - heading >= 2.0 * heading
            || self.q[0] + self.q[3] - trace - heading * lever >= 2.0 * trace
    }
}

/// The calibration's state: the factors, their covariance, and the open segment. The
/// [`CalibrationConfig`] is not kept (the filter holds it): the methods that need it take it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OdometryCalibration {
    p: [f32; 3],
    sigma: Sym3,
    segment: Option<Segment>,
    learned: u16,
    rejected: u16,
}

impl OdometryCalibration {
    /// The prior: factors (1, 1, 0) with the configured σ, no segment open.
    pub const fn new(config: CalibrationConfig) -> Self {
        let s = config.prior_sigma;
        Self {
            p: [1.0, 1.0, 0.0],
            sigma: sym_diag([s[0] * s[0], s[1] * s[1], s[2] * s[2]]),
            segment: None,
            learned: 0,
            rejected: 0,
        }
    }

    /// The factors learned so far.
    pub fn factors(&self) -> OdometryFactors {
        OdometryFactors {
            distance_scale: self.p[0],
            turn_scale: self.p[1],
            drift_rad_per_m: self.p[2],
        }
    }

    /// The factors' standard deviations, as the calibration believes them.
    pub fn sigma(&self) -> [f32; 3] {
        let d = [self.sigma[0], self.sigma[3], self.sigma[5]];
        d.map(|v| fastmath::sqrt(fastmath::max(v, 0.0)))
    }

    /// Segments learned from, and rejected by the gate.
    pub fn segments(&self) -> (u16, u16) {
        (self.learned, self.rejected)
    }

    /// The calibrated step of a reported one.
    pub fn apply(&self, raw: &OdometryDelta) -> OdometryDelta {
        let [s, k, c] = self.p;
        OdometryDelta {
            dx: s * raw.dx,
            dy: s * raw.dy,
            dtheta: k * raw.dtheta + c * raw.dx,
        }
    }

    /// Drops the open segment: the filter's belief has jumped (recovery) or restarted.
    pub fn restart(&mut self) {
        self.segment = None;
    }

    /// Adds a step to the open segment: `raw` as reported, `step` as calibrated
    /// ([`Self::apply`]), and the step's noise: along- and across-track variances (m²) in the
    /// direction `(ux, uy)` of the step in the body frame, and the heading variance (rad²).
    pub fn accumulate(
        &mut self,
        raw: &OdometryDelta,
        step: &OdometryDelta,
        noise: [f32; 3],
        direction: (f32, f32),
    ) {
        let Some(seg) = self.segment.as_mut() else {
            return;
        };
        let s = fastmath::max(self.p[0], 1e-3);
        let (sin, cos) = fastmath::sin_cos(seg.chain(&self.p)[2]);
        // The step's translation in the anchor's frame.
        let dx_w = cos * step.dx - sin * step.dy;
        let dy_w = sin * step.dx + cos * step.dy;
        // J ← F J + G, with F's heading column (-Δy, Δx) applied to the old heading row
        // (whose scale column is 0).
        for (c, t) in seg.jt.iter().enumerate() {
            seg.jx[c + 1] -= dy_w * t;
            seg.jy[c + 1] += dx_w * t;
        }
        seg.jx[0] += dx_w / s;
        seg.jy[0] += dy_w / s;
        seg.jt[0] += raw.dtheta;
        seg.jt[1] += raw.dx;
        // Q ← F Q Fᵀ + M.
        let (a, b) = (-dy_w, dx_w);
        let q = seg.q;
        let [qxx, qxy, qxt, qyy, qyt, qtt] = q;
        let mut n = [
            qxx + 2.0 * a * qxt + a * a * qtt,
            qxy + a * qyt + b * qxt + a * b * qtt,
            qxt + a * qtt,
            qyy + 2.0 * b * qyt + b * b * qtt,
            qyt + b * qtt,
            qtt,
        ];
        // The step's along/across noise, turned into the anchor's frame.
        let (ux, uy) = (
            cos * direction.0 - sin * direction.1,
            sin * direction.0 + cos * direction.1,
        );
        let [along, across, rot] = noise;
        n[0] += along * ux * ux + across * uy * uy;
        n[1] += (along - across) * ux * uy;
        n[3] += along * uy * uy + across * ux * ux;
        n[5] += rot;
        seg.q = n;
        seg.distance += fastmath::sqrt(raw.dx * raw.dx + raw.dy * raw.dy);
    }

    /// Whether a fix now would be used: no segment is open, or the open one is long enough.
    /// The filter asks before it computes the fix (a pass over its particles).
    pub fn wants_fix(&self, config: &CalibrationConfig) -> bool {
        config.is_on() && self.segment.is_none_or(|s| s.is_long_enough(&self.p))
    }

    /// Takes a fix: closes the open segment and learns from it (if it is long enough and
    /// passes the gate), and opens the next one at this fix. `config` is the one the
    /// calibration was made with ([`Self::new`]).
    pub fn fix(&mut self, fix: Fix, config: &CalibrationConfig) -> FixOutcome {
        let Some(seg) = self.segment else {
            self.segment = Some(Segment::open(&fix));
            return FixOutcome::Opened;
        };
        if !seg.is_long_enough(&self.p) {
            return FixOutcome::TooShort;
        }
        self.segment = Some(Segment::open(&fix));
        if self.learn(&seg, &fix, config) {
            self.learned = self.learned.saturating_add(1);
            FixOutcome::Learned
        } else {
            self.rejected = self.rejected.saturating_add(1);
            FixOutcome::Rejected
        }
    }

    /// The Kalman update of the factors from a closed segment; false if the gate rejects it.
    fn learn(&mut self, seg: &Segment, b: &Fix, config: &CalibrationConfig) -> bool {
        let a = &seg.anchor;
        let (sa, ca) = fastmath::sin_cos(a.theta);
        let (ex, ey) = (b.pose.x - a.x, b.pose.y - a.y);
        let z = [
            ca * ex + sa * ey,
            -sa * ex + ca * ey,
            fastmath::wrap(b.pose.theta - a.theta),
        ];
        let g = seg.chain(&self.p);
        let j = seg.jacobian();
        let nu = [z[0] - g[0], z[1] - g[1], fastmath::wrap(z[2] - g[2])];
        // S = Q (the anchor's covariance and the odometry's) + R_b (b's covariance in a's
        // frame, divided by its weight) + J Σ Jᵀ.
        let (rb, vb) = weighed_in_frame(b, sa, ca);
        let mut s = seg.q;
        s[0] += rb[0];
        s[1] += rb[1];
        s[3] += rb[2];
        s[5] += vb;
        // J Σ (3×3) and S += J Σ Jᵀ.
        let mut js = [[0.0f32; 3]; 3];
        for (r, row) in js.iter_mut().enumerate() {
            for (c, v) in row.iter_mut().enumerate() {
                *v = (0..3).map(|k| j[r][k] * sym_at(&self.sigma, k, c)).sum();
            }
        }
        for (x, &(r, c)) in s.iter_mut().zip(&UPPER) {
            *x += (0..3).map(|k| js[r][k] * j[c][k]).sum::<f32>();
        }
        let Some(si) = sym_inverse(&s) else {
            return false;
        };
        let d2: f32 = (0..3)
            .map(|r| {
                (0..3)
                    .map(|c| nu[r] * sym_at(&si, r, c) * nu[c])
                    .sum::<f32>()
            })
            .sum();
        if d2.is_nan() || d2 > GATE {
            return false;
        }
        // K = Σ Jᵀ S⁻¹ = (J Σ)ᵀ S⁻¹: K[k][r] = Σ_m js[m][k] · si[m][r].
        let mut k = [[0.0f32; 3]; 3];
        for (kk, row) in k.iter_mut().enumerate() {
            for (r, v) in row.iter_mut().enumerate() {
                *v = (0..3).map(|m| js[m][kk] * sym_at(&si, m, r)).sum();
            }
        }
        for (kk, row) in k.iter().enumerate() {
            self.p[kk] += (0..3).map(|r| row[r] * nu[r]).sum::<f32>();
        }
        // Σ ← Σ - K (J Σ), symmetric.
        for (v, &(r, c)) in self.sigma.iter_mut().zip(&UPPER) {
            *v -= (0..3).map(|m| k[r][m] * js[m][c]).sum::<f32>();
        }
        let prior = config.prior_sigma;
        for (i, d) in [0usize, 3, 5].into_iter().enumerate() {
            // A factor with a zero prior is not learned: its variance stays 0.
            if prior[i] > 0.0 {
                let wander = config.wander_per_m * prior[i] * prior[i];
                self.sigma[d] = fastmath::max(self.sigma[d], 0.0) + wander * seg.distance;
            }
        }
        self.p[0] = self.p[0].clamp(SCALE_RANGE.0, SCALE_RANGE.1);
        self.p[1] = self.p[1].clamp(SCALE_RANGE.0, SCALE_RANGE.1);
        self.p[2] = self.p[2].clamp(-DRIFT_LIMIT, DRIFT_LIMIT);
        true
    }
}

// The learning needs the feature; what a build without it does is tested in `config`.
#[cfg(all(test, feature = "odometry-calibration"))]
mod tests {
    use super::*;
    use crate::rng::Rng;
    use proptest::prelude::*;

    fn fix(pose: Pose) -> Fix {
        Fix {
            pose,
            position: [0.02 * 0.02, 0.0, 0.02 * 0.02],
            heading_var: 0.01 * 0.01,
            weight: 1.0,
        }
    }

    /// Drives `steps` reported steps of a path that turns left and right; the true motion is
    /// the reported one through `truth`'s factors. A fix from the true pose every `every` steps.
    fn drive(
        cal: &mut OdometryCalibration,
        config: CalibrationConfig,
        truth: OdometryFactors,
        pose: &mut Pose,
        steps: usize,
        every: usize,
        rng: &mut Rng,
    ) -> Vec<FixOutcome> {
        let mut out = Vec::new();
        for i in 0..steps {
            let turn = if (i / 40) % 2 == 0 { 0.03 } else { -0.02 };
            let raw = OdometryDelta {
                dx: 0.01,
                dy: 0.0,
                dtheta: turn,
            };
            let step = cal.apply(&raw);
            cal.accumulate(&raw, &step, [1e-6, 1e-6, 1e-5], (1.0, 0.0));
            let (s, c) = pose.theta.sin_cos();
            let d = truth.distance_scale * raw.dx;
            *pose = Pose::new(
                pose.x + c * d,
                pose.y + s * d,
                pose.theta + truth.turn_scale * raw.dtheta + truth.drift_rad_per_m * raw.dx,
            );
            if i % every == 0 {
                let noisy = Pose::new(
                    pose.x + 0.02 * rng.normal(),
                    pose.y + 0.02 * rng.normal(),
                    pose.theta + 0.01 * rng.normal(),
                );
                out.push(cal.fix(fix(noisy), &config));
            }
        }
        out
    }

    const CONFIG: CalibrationConfig = CalibrationConfig::SCALES_AND_DRIFT;

    const TRUTH: OdometryFactors = OdometryFactors {
        distance_scale: 0.93,
        turn_scale: 1.06,
        drift_rad_per_m: -0.04,
    };

    #[test]
    fn the_factors_converge_to_the_truth() {
        let mut cal = OdometryCalibration::new(CONFIG);
        let mut pose = Pose::new(0.0, 0.0, 0.0);
        let mut rng = Rng::new(3);
        drive(&mut cal, CONFIG, TRUTH, &mut pose, 20_000, 10, &mut rng);
        let f = cal.factors();
        assert!((f.distance_scale - 0.93).abs() < 0.01, "{f:?}");
        assert!((f.turn_scale - 1.06).abs() < 0.01, "{f:?}");
        assert!((f.drift_rad_per_m + 0.04).abs() < 0.01, "{f:?}");
        let (learned, rejected) = cal.segments();
        assert!(
            learned > 100 && rejected < learned / 20,
            "{learned} / {rejected}"
        );
    }

    /// A factor with a zero prior stays put, the others still learn.
    #[test]
    fn a_factor_with_no_prior_is_not_learned() {
        let mut cal = OdometryCalibration::new(CalibrationConfig::SCALES);
        let mut pose = Pose::new(0.0, 0.0, 0.0);
        let mut rng = Rng::new(4);
        let truth = OdometryFactors {
            drift_rad_per_m: 0.0,
            ..TRUTH
        };
        drive(
            &mut cal,
            CalibrationConfig::SCALES,
            truth,
            &mut pose,
            20_000,
            10,
            &mut rng,
        );
        let f = cal.factors();
        assert_eq!(f.drift_rad_per_m, 0.0);
        assert!((f.distance_scale - 0.93).abs() < 0.01, "{f:?}");
        assert!((f.turn_scale - 1.06).abs() < 0.01, "{f:?}");
    }

    /// A fix 2 m and 1 rad from where the odometry says (a kidnapping, a wrong fix) fails the
    /// gate: nothing is learned from it, and learning resumes from it.
    #[test]
    fn a_jump_is_rejected_whole() {
        let mut cal = OdometryCalibration::new(CONFIG);
        let mut pose = Pose::new(0.0, 0.0, 0.0);
        let mut rng = Rng::new(5);
        drive(&mut cal, CONFIG, TRUTH, &mut pose, 10_000, 10, &mut rng);
        // A fix opens a segment; 3 m of driving later, the jump.
        drive(&mut cal, CONFIG, TRUTH, &mut pose, 300, 1000, &mut rng);
        let before = cal.factors();
        pose = Pose::new(pose.x + 2.0, pose.y - 1.0, pose.theta + 1.0);
        let outcome = cal.fix(fix(pose), &CalibrationConfig::SCALES_AND_DRIFT);
        assert_eq!(outcome, FixOutcome::Rejected);
        assert_eq!(cal.factors(), before);
        drive(&mut cal, CONFIG, TRUTH, &mut pose, 5_000, 10, &mut rng);
        let f = cal.factors();
        assert!((f.turn_scale - 1.06).abs() < 0.01, "{f:?}");
    }

    proptest! {
        /// Whatever the odometry and the fixes, the factors stay finite and within bounds.
        #[test]
        fn the_factors_stay_bounded(
            steps in proptest::collection::vec((-1.0f32..1.0, -1.0f32..1.0, -3.0f32..3.0), 1..200),
            fixes in proptest::collection::vec((-50.0f32..50.0, -50.0f32..50.0, -7.0f32..7.0, 0.0f32..1.0), 1..200),
        ) {
            let mut cal = OdometryCalibration::new(CalibrationConfig::SCALES_AND_DRIFT);
            for (i, (dx, dy, dt)) in steps.iter().enumerate() {
                let raw = OdometryDelta { dx: *dx, dy: *dy, dtheta: *dt };
                let step = cal.apply(&raw);
                cal.accumulate(&raw, &step, [1e-4, 1e-4, 1e-3], (1.0, 0.0));
                if let Some(&(x, y, th, w)) = fixes.get(i) {
                    cal.fix(Fix { pose: Pose::new(x, y, th), position: [1e-4, 0.0, 1e-4], heading_var: 1e-4, weight: w }, &CalibrationConfig::SCALES_AND_DRIFT);
                }
                let f = cal.factors();
                prop_assert!(f.distance_scale >= SCALE_RANGE.0 && f.distance_scale <= SCALE_RANGE.1);
                prop_assert!(f.turn_scale >= SCALE_RANGE.0 && f.turn_scale <= SCALE_RANGE.1);
                prop_assert!(f.drift_rad_per_m.abs() <= DRIFT_LIMIT);
                prop_assert!(cal.sigma().iter().all(|s| s.is_finite()));
            }
        }
    }
}
