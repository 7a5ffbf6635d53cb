//! The measurement updates: static landmarks (eq. 3) and teammates as moving landmarks (eq. 4),
//! with the robust likelihood every sighting is weighed by.

use super::heading_sums::HeadingSums;
use super::recovery::SightingGeometry;
use super::{MAX_COORD_M, Particle, ParticleFilter, UpdateError};
use crate::fastmath;
use crate::geometry::Vec2;
use crate::localization::belief::{Covariance2, TeammateBelief};
use crate::localization::config::SensorNoise;
use crate::localization::map::LandmarkMap;
use crate::sensors::{MarkerKind, Sighting, SightingTarget};
use crate::time::Instant;
use protocol::RobotId;

/// What one measurement update did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UpdateReport {
    /// The sighting's likelihood averaged over the prior particle weights, in
    /// [floor, 1]: about ½ for a well-localized filter and a correct sighting, near the floor
    /// when the sighting contradicts every particle.
    pub likelihood: f32,
    /// The effective sample size after the update, in [1, N].
    pub effective_sample_size: f32,
}

/// The likelihood of a squared Mahalanobis distance d²: a Student-t kernel with ν = 3,
/// `(1 + d²/(2ν))^(-ν)`, floored. Near the mode it is the Gaussian `exp(-d²/2)` (the
/// kernel tends to it as ν grows; at d = 1 the two differ by 3 %); beyond 3σ its tail is
/// polynomial, so a belief that is wrong by several σ still feels a pull toward the sighting
/// where a Gaussian would flatten every particle to the floor alike; the floor caps what a
/// misread can cost. One division and two multiplies: no exponential per particle.
/// A NaN or negative d² gets the floor.
#[inline]
fn robust_likelihood(d2: f32, floor: f32) -> f32 {
    if d2 >= 0.0 {
        let x = 1.0 / (1.0 + d2 * (1.0 / 6.0));
        fastmath::max(x * x * x, floor)
    } else {
        floor
    }
}

/// The kinds of key in the filter's table of recent sightings (see `count_recent`): a
/// landmark's reading (its id, kind 0), a teammate's single- or sequenced-colour marker, and a
/// teammate's broadcast belief.
const SINGLE_MARKER: u16 = 0x100;
/// See [`SINGLE_MARKER`].
const SEQUENCED_MARKER: u16 = 0x200;
/// See [`SINGLE_MARKER`].
const TEAMMATE_BELIEF: u16 = 0x300;

/// Whether a sighting's target is where the map says (a static landmark: the range scale can be
/// learned from it) or itself uncertain (a teammate).
#[derive(Debug, Clone, Copy, PartialEq)]
enum Target {
    Known,
    /// A teammate, with its validity q.
    Uncertain(f32),
}

impl Target {
    /// How much a fix from this target is worth to the odometry calibration.
    fn weight(self) -> f32 {
        match self {
            Target::Known => 1.0,
            Target::Uncertain(q) => q,
        }
    }
}

impl<const N: usize> ParticleFilter<N> {
    /// Measurement update (eq. 3) with a static landmark of `map`: range and bearing, or range
    /// only when the sighting has no bearing.
    ///
    /// # Errors
    /// [`UpdateError`]: an invalid sighting, a kind other than [`MarkerKind::Landmark`], an id
    /// not in the map, or a range beyond [`FilterConfig::landmark`]'s maximum.
    ///
    /// [`FilterConfig::landmark`]: crate::localization::FilterConfig::landmark
    pub fn update_landmark(
        &mut self,
        sighting: &Sighting,
        map: &LandmarkMap,
        now: Instant,
    ) -> Result<UpdateReport, UpdateError> {
        if !sighting.is_valid() {
            return Err(UpdateError::InvalidSighting);
        }
        let (SightingTarget::Landmark(id), MarkerKind::Landmark) = (sighting.target, sighting.kind)
        else {
            return Err(UpdateError::WrongKind);
        };
        let landmark = map.get(id).ok_or(UpdateError::UnknownLandmark)?;
        let noise = self.config.landmark;
        let cov = Covariance2::isotropic(landmark.sigma_m * landmark.sigma_m);
        self.update_point(
            sighting,
            landmark.position,
            cov,
            &noise,
            sighting.bearing_rad,
            Target::Known,
            now,
        )
    }

    /// Measurement update with a teammate's marker (eq. 4): the teammate is a landmark at its
    /// broadcast position whose covariance, widened by how far it may have moved since
    /// ([`FilterConfig::teammate_speed_m_s`] times the belief's age) and, with
    /// [`FilterConfig::teammate_error_time_s`], multiplied by the count of this teammate's
    /// recent sightings, widens the likelihood.
    /// Single-colour markers give range and bearing; sequenced-colour markers range only.
    ///
    /// Range only: one sighting constrains the robot to a ring around the teammate; a second
    /// ring, from another teammate's marker in the same step or a little later, intersects it,
    /// and the particles keep the first ring meanwhile (resampling waits for the effective
    /// sample size to fall), so the two together fix a position.
    ///
    /// # Errors
    /// [`UpdateError`]: an invalid sighting, a [`MarkerKind::Landmark`] kind or landmark target,
    /// a range beyond the marker kind's maximum, or a stale belief.
    ///
    /// [`FilterConfig::teammate_speed_m_s`]: crate::localization::FilterConfig::teammate_speed_m_s
    /// [`FilterConfig::teammate_error_time_s`]: crate::localization::FilterConfig::teammate_error_time_s
    pub fn update_teammate(
        &mut self,
        sighting: &Sighting,
        belief: &TeammateBelief,
        now: Instant,
    ) -> Result<UpdateReport, UpdateError> {
        if !sighting.is_valid() {
            return Err(UpdateError::InvalidSighting);
        }
        if !matches!(sighting.target, SightingTarget::Robot(_)) {
            return Err(UpdateError::WrongKind);
        }
        let (noise, bearing) = match sighting.kind {
            MarkerKind::Landmark => return Err(UpdateError::WrongKind),
            MarkerKind::SingleColour => (self.config.single_colour, sighting.bearing_rad),
            MarkerKind::SequencedColour => (self.config.sequenced_colour, None),
        };
        if now < belief.received_at {
            return Err(UpdateError::StaleBelief);
        }
        let age = (now - belief.received_at).secs_f32();
        if age > self.config.teammate_max_age_s {
            return Err(UpdateError::StaleBelief);
        }
        if !(belief.position.x.abs() <= MAX_COORD_M
            && belief.position.y.abs() <= MAX_COORD_M
            && belief.covariance.is_valid())
        {
            return Err(UpdateError::InvalidSighting);
        }
        let drift = self.config.teammate_speed_m_s * age;
        let mut cov = belief.covariance;
        cov.xx += drift * drift;
        cov.yy += drift * drift;
        let tau = self.config.teammate_error_time_s;
        if tau > 0.0
            && let SightingTarget::Robot(id) = sighting.target
        {
            let n = self.count_recent(TEAMMATE_BELIEF | u16::from(id.0), now);
            cov.xx *= n;
            cov.xy *= n;
            cov.yy *= n;
        }
        self.update_point(
            sighting,
            belief.position,
            cov,
            &noise,
            bearing,
            Target::Uncertain(belief.validity),
            now,
        )
    }

    /// Dispatches a sighting: static landmarks to [`Self::update_landmark`], teammates'
    /// markers to [`Self::update_teammate`] with the belief `teammate` gives for their id.
    ///
    /// # Errors
    /// As those two, and [`UpdateError::UnknownTeammate`] when `teammate` has no belief.
    pub fn update(
        &mut self,
        sighting: &Sighting,
        map: &LandmarkMap,
        teammate: impl FnOnce(RobotId) -> Option<TeammateBelief>,
        now: Instant,
    ) -> Result<UpdateReport, UpdateError> {
        match sighting.target {
            SightingTarget::Landmark(_) => self.update_landmark(sighting, map, now),
            SightingTarget::Robot(id) => {
                let belief = teammate(id).ok_or(UpdateError::UnknownTeammate)?;
                self.update_teammate(sighting, &belief, now)
            }
        }
    }

    /// Measurement update with a position fix: a teammate's laser saw this robot at `at`, with
    /// standard deviation `sigma_m` (a [`protocol::Placement`] from `sender`). A fix's error is
    /// mostly the sender's own belief error, which repeats from one fix to the next and is the
    /// error its pose broadcasts carry too: its variance is multiplied by the count of the
    /// sender's recent beliefs and fixes used, as in [`Self::update_teammate`].
    ///
    /// # Errors
    /// [`UpdateError::InvalidSighting`]: a place beyond the coordinate range or a σ that is not
    /// positive and finite.
    pub fn update_position(
        &mut self,
        at: Vec2,
        sigma_m: f32,
        sender: RobotId,
        now: Instant,
    ) -> Result<UpdateReport, UpdateError> {
        if !(at.x.abs() <= MAX_COORD_M
            && at.y.abs() <= MAX_COORD_M
            && sigma_m > 0.0
            && sigma_m.is_finite())
        {
            return Err(UpdateError::InvalidSighting);
        }
        let mut var = sigma_m * sigma_m;
        if self.config.teammate_error_time_s > 0.0 {
            var *= self.count_recent(TEAMMATE_BELIEF | u16::from(sender.0), now);
        }
        let inv = 1.0 / var;
        // The camera's averages (ℓ, which judges whether the belief is lost, and the recovery's)
        // are left alone: their levels are those of sightings, and a fix surer than the cloud is
        // wide has a lower mean likelihood however right the cloud is.
        Ok(self.reweigh_only(|p| {
            let (ex, ey) = (p.x - at.x, p.y - at.y);
            (ex * ex + ey * ey) * inv
        }))
    }

    /// The update against a point landmark at `target` with position covariance `cov`.
    #[allow(clippy::too_many_arguments)]
    fn update_point(
        &mut self,
        sighting: &Sighting,
        target: Vec2,
        cov: Covariance2,
        noise: &SensorNoise,
        bearing: Option<f32>,
        kind: Target,
        now: Instant,
    ) -> Result<UpdateReport, UpdateError> {
        // Every sighting comes through the one camera: its range scale applies to all. The
        // scale learns from this sighting first, if it may, and the update uses what it learned.
        if sighting.range_m / self.range_scale > noise.max_range_m {
            return Err(UpdateError::OutOfRange);
        }
        if matches!(kind, Target::Known) {
            self.learn_range_scale(sighting.range_m, target);
        }
        let range = sighting.range_m / self.range_scale;
        let sigma_r =
            noise.range_sigma_m + (noise.range_sigma_rel + noise.range_sigma_quad * range) * range;
        // The camera's error repeats from one sighting of this target to the next: its shared
        // part counts once per correlation time.
        let repeat = self.sensor_repeat(sighting, noise, now);
        let var_r = sigma_r * sigma_r * repeat;
        let (tx, ty) = (target.x, target.y);
        let report = match bearing {
            Some(b) => {
                // In the sighting's frame (along the line of sight, and across it), the sensor
                // covariance is diag(σr², (r σb)²); the landmark's covariance rotates into that
                // frame through the measurement Jacobian. The rotation is taken at the mean
                // heading, once per sighting (exact when the landmark covariance is isotropic,
                // as for static landmarks and age-dominated teammate beliefs).
                let (sb, cb) = fastmath::sin_cos(b);
                let (ms, mc) = self.mean_heading_sin_cos();
                let (ux, uy) = (cb * mc - sb * ms, sb * mc + cb * ms);
                let along = cov.xx * ux * ux + 2.0 * cov.xy * ux * uy + cov.yy * uy * uy;
                let across = cov.xx * uy * uy - 2.0 * cov.xy * ux * uy + cov.yy * ux * ux;
                let cross = (cov.yy - cov.xx) * ux * uy + cov.xy * (ux * ux - uy * uy);
                let sigma_b = range * noise.bearing_sigma_rad;
                let s11 = var_r + along;
                let s22 = sigma_b * sigma_b * repeat + across;
                let s12 = cross;
                let det = fastmath::max(s11 * s22 - s12 * s12, 1e-12);
                let (i11, i12, i22) = (s22 / det, -s12 / det, s11 / det);
                self.reweigh(|p| {
                    // The sighting's direction in the world, from this particle's heading.
                    let vx = cb * p.cos - sb * p.sin;
                    let vy = sb * p.cos + cb * p.sin;
                    // Where the landmark is, less where this particle sees it.
                    let ex = tx - p.x - range * vx;
                    let ey = ty - p.y - range * vy;
                    let a = ex * vx + ey * vy;
                    let c = ey * vx - ex * vy;
                    i11 * a * a + 2.0 * i12 * a * c + i22 * c * c
                })
            }
            None => {
                // Range only: innovation r - |target - p|, variance σr² + uᵀ Σ u with u the
                // particle's line of sight (per particle: on a ring every direction occurs).
                self.reweigh(|p| {
                    let ex = tx - p.x;
                    let ey = ty - p.y;
                    let d2 = fastmath::max(ex * ex + ey * ey, 1e-6);
                    let innovation = range - fastmath::sqrt_inline(d2);
                    let q = cov.xx * ex * ex + 2.0 * cov.xy * ex * ey + cov.yy * ey * ey;
                    innovation * innovation * d2 / (var_r * d2 + q)
                })
            }
        };
        self.last_sighting = Some(now);
        self.take_fix(kind.weight(), &cov, range);
        self.last_geometry = Some(SightingGeometry {
            target,
            target_sigma: fastmath::sqrt(fastmath::max(cov.max_eigenvalue(), 0.0)),
            range,
            range_sigma: sigma_r,
            bearing: bearing.map(|b| (b, noise.bearing_sigma_rad)),
        });
        Ok(report)
    }

    /// The factor `(1 - ρ) + ρ·n` that widens the camera's variance for a sighting of a target
    /// seen n times recently ([`SensorNoise::correlation_time_s`], ρ its
    /// [`SensorNoise::correlated_share`]); 1 when the correlation is off.
    fn sensor_repeat(&mut self, sighting: &Sighting, noise: &SensorNoise, now: Instant) -> f32 {
        let rho = noise.correlated_share;
        if !(noise.correlation_time_s > 0.0 && rho > 0.0) {
            return 1.0;
        }
        let key = match (sighting.target, sighting.kind) {
            (SightingTarget::Landmark(id), _) => u16::from(id),
            (SightingTarget::Robot(id), MarkerKind::SequencedColour) => {
                SEQUENCED_MARKER | u16::from(id.0)
            }
            (SightingTarget::Robot(id), _) => SINGLE_MARKER | u16::from(id.0),
        };
        let n = self.count_recent(key, now);
        (1.0 - rho) + rho * n
    }

    /// Counts a sighting in the one table of recent sightings ([`Recent`]) and returns the
    /// count. Its keys are a kind in the high byte (what the error that repeats is, and so its
    /// correlation time) and an id in the low one; every call decays every entry, each with the
    /// time of its kind.
    ///
    /// [`Recent`]: super::recent::Recent
    fn count_recent(&mut self, key: u16, now: Instant) -> f32 {
        let c = &self.config;
        let taus = [
            c.landmark.correlation_time_s,
            c.single_colour.correlation_time_s,
            c.sequenced_colour.correlation_time_s,
            c.teammate_error_time_s,
        ];
        self.recent.count(key, now, |k| {
            taus.get(usize::from(k >> 8)).copied().unwrap_or(0.0)
        })
    }

    /// Multiplies every weight by the robust likelihood of its squared Mahalanobis distance
    /// (see [`FilterConfig::likelihood_floor`]) and renormalizes; updates the recovery and
    /// validity averages.
    fn reweigh(&mut self, mahalanobis2: impl Fn(&Particle) -> f32) -> UpdateReport {
        let report = self.reweigh_only(mahalanobis2);
        let likelihood = report.likelihood;
        let c = &self.config;
        if c.recovery_alpha_slow > 0.0 {
            self.w_slow += c.recovery_alpha_slow * (likelihood - self.w_slow);
            self.w_fast += c.recovery_alpha_fast * (likelihood - self.w_fast);
        }
        self.likelihood_ema += c.validity_likelihood_rate * (likelihood - self.likelihood_ema);
        report
    }

    /// The reweighing of [`Self::reweigh`] alone, the averages left as they are.
    fn reweigh_only(&mut self, mahalanobis2: impl Fn(&Particle) -> f32) -> UpdateReport {
        let floor = self.config.likelihood_floor;
        let mut sum = 0.0f32;
        for p in self.particles.iter_mut() {
            let l = robust_likelihood(mahalanobis2(p), floor);
            p.weight *= l;
            sum += p.weight;
        }
        // Weights summed to 1 before, so the sum is the weighted mean likelihood.
        self.normalize(sum);
        UpdateReport {
            likelihood: sum,
            effective_sample_size: self.ess,
        }
    }

    /// Scales weights to sum 1 and recomputes the effective sample size. A sum that is not
    /// positive and finite (impossible with validated inputs) resets the weights to uniform.
    fn normalize(&mut self, sum: f32) {
        if !(sum > 1e-30 && sum.is_finite()) {
            let w = 1.0 / N as f32;
            for p in self.particles.iter_mut() {
                p.weight = w;
            }
            self.ess = N as f32;
            self.heading_sums = None;
            return;
        }
        let inv = 1.0 / sum;
        let mut sq = 0.0f32;
        let mut sums = HeadingSums::ZERO;
        for p in self.particles.iter_mut() {
            p.weight *= inv;
            sq += p.weight * p.weight;
            sums.add(p);
        }
        self.heading_sums = Some(sums);
        self.ess = if sq > 0.0 {
            (1.0 / sq).clamp(1.0, N as f32)
        } else {
            N as f32
        };
    }

    fn mean_heading_sin_cos(&self) -> (f32, f32) {
        let HeadingSums { s, c } = self.heading_sums();
        let norm2 = s * s + c * c;
        if norm2 > 1e-12 {
            let inv = 1.0 / fastmath::sqrt(norm2);
            (s * inv, c * inv)
        } else {
            (0.0, 1.0)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::localization::Landmark;

    #[test]
    fn weights_stay_normalized_and_ess_in_range() {
        let mut f = ParticleFilter::<128>::new(3);
        f.init_uniform();
        let map = {
            let mut m = LandmarkMap::new();
            m.add(Landmark {
                id: 1,
                position: Vec2::new(1.0, 2.0),
                sigma_m: 0.0,
            })
            .unwrap();
            m
        };
        let s = Sighting {
            target: SightingTarget::Landmark(1),
            kind: MarkerKind::Landmark,
            range_m: 2.0,
            bearing_rad: Some(0.3),
        };
        for _ in 0..50 {
            let r = f.update_landmark(&s, &map, Instant::ZERO).unwrap();
            let sum: f32 = f.particles.iter().map(|p| p.weight).sum();
            assert!((sum - 1.0).abs() < 1e-4, "{sum}");
            assert!(r.effective_sample_size >= 1.0 && r.effective_sample_size <= 128.0);
            assert!(r.likelihood >= f.config.likelihood_floor * 0.999 && r.likelihood <= 1.0);
        }
    }

    mod position_fix {
        use super::*;
        use crate::geometry::Pose;
        use proptest::prelude::*;

        fn cloud(seed: u64, spread_m: f32) -> ParticleFilter<128> {
            let config = crate::localization::FilterConfig {
                teammate_error_time_s: 10.0,
                ..crate::localization::FilterConfig::DEFAULT
            };
            let mut f = ParticleFilter::<128>::new_checked(config, seed).unwrap();
            f.init_pose(Pose::new(2.0, -1.0, 0.3), spread_m, 0.05)
                .unwrap();
            f
        }

        fn error(f: &ParticleFilter<128>, at: Vec2) -> f32 {
            let e = f.estimate().pose;
            (Vec2::new(e.x, e.y) - at).norm()
        }

        proptest! {
            /// A fix within the cloud, surer than the cloud is wide but not so sharp that no
            /// particle lies near it, pulls the estimate toward
            /// it, and leaves the averages that judge the camera's sightings (ℓ and the
            /// recovery's) as they were. (A fix far beyond every particle's reach meets the
            /// likelihood floor everywhere and moves nothing: the floor caps a misread's cost.)
            #[test]
            fn a_fix_pulls_the_estimate_and_leaves_the_sighting_averages(
                seed in 0u64..1000,
                spread in 0.2f32..1.0,
                u in -1.0f32..1.0,
                v in -1.0f32..1.0,
                sharpness in 0.2f32..0.5,
            ) {
                let sigma = sharpness * spread;
                let mut f = cloud(seed, spread);
                let at = Vec2::new(2.0 + u * spread, -1.0 + v * spread);
                let before = error(&f, at);
                let (ema, slow, fast) = (f.likelihood_ema, f.w_slow, f.w_fast);
                f.update_position(at, sigma, RobotId(1), Instant::ZERO).unwrap();
                let after = error(&f, at);
                prop_assert!(after < before.max(sigma), "{before} -> {after}");
                prop_assert_eq!((f.likelihood_ema, f.w_slow, f.w_fast), (ema, slow, fast));
            }
        }

        /// One sender's fixes repeat its error: within the teammate error time (on here), a
        /// second fix from it weighs less than a first fix from another sender would.
        #[test]
        fn fixes_of_one_sender_count_once_per_error_time() {
            let at = Vec2::new(2.4, -1.0);
            let mut same = cloud(7, 0.5);
            let mut other = cloud(7, 0.5);
            for f in [&mut same, &mut other] {
                f.update_position(at, 0.1, RobotId(1), Instant::ZERO)
                    .unwrap();
            }
            let later = Instant::from_micros(100_000);
            same.update_position(at, 0.1, RobotId(1), later).unwrap();
            other.update_position(at, 0.1, RobotId(2), later).unwrap();
            assert!(error(&same, at) > error(&other, at));
        }

        #[test]
        fn a_fix_beyond_the_coordinates_or_without_a_sigma_is_refused() {
            let mut f = cloud(1, 0.3);
            let now = Instant::ZERO;
            for (at, sigma) in [
                (Vec2::new(f32::NAN, 0.0), 0.1),
                (Vec2::new(MAX_COORD_M * 2.0, 0.0), 0.1),
                (Vec2::new(0.0, 0.0), 0.0),
                (Vec2::new(0.0, 0.0), f32::INFINITY),
                (Vec2::new(0.0, 0.0), f32::NAN),
            ] {
                assert_eq!(
                    f.update_position(at, sigma, RobotId(1), now),
                    Err(UpdateError::InvalidSighting)
                );
            }
        }
    }
}
