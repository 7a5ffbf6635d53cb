//! The scan tracker: the small objects segmented from successive laser scans, followed from scan
//! to scan in a fixed-capacity table ([`MAX_TRACKS`]), each with a velocity for eq. 5's
//! time-variable radius, and optionally the teammate it was attributed to.
//!
//! # What it does with a scan
//! The scan's circles ([`super::perception::extract_obstacles`] turns every cluster no wider than
//! a body into one) are the measurements. Each is matched to the nearest live track whose
//! predicted position (its last position moved on by its velocity) lies within the gate
//! `max_speed · Δt + gate_m` (how far the fastest object followed could have gone since the track
//! was last seen, plus the jitter of a fitted centre); each track takes at most one measurement.
//! A matched track is updated by an α-β filter: with the residual e = z − ẑ,
//! p ← ẑ + α e, v ← v + (β / Δt) e, where β = α² / (2 − α) (Benedict and Bordner's choice for a
//! constant-velocity target: the least noise for a given lag). An unmatched measurement starts a
//! track (at rest), in a free slot or in place of the track seen longest ago; a track not seen for
//! `max_coast` is dropped.
//!
//! A track's velocity is used once it has been matched `confirm_hits` times (before that it is
//! zero: one or two fits say nothing of motion) and only above `still_speed`, the speed at which a
//! fitted centre of a static post wanders as the robot's view of it changes: below it the object
//! is taken as static. The velocity is capped at `max_speed`.
//!
//! # How the avoider uses it
//! In eq. 5's time-variable radius, and only there: the scan circle grows by τ·|v_object|, so
//! the avoider's radius R + R_robot + d + τ·|v_robot| bounds eq. 5's R + R_robot + d + τ·|v̄|
//! (|v̄| ≤ |v_robot| + |v_object|). The circle is not given the velocity to ride along with or to
//! brake against: an estimate of a few scans is not sure enough for that (the ends of a wall seen
//! at a grazing angle break off into small clusters that slide along it with the robot's view,
//! and a closing speed that is not there would stop a robot beside a wall).
//!
//! Positions are in the world frame of the robot's own estimate: a robot whose estimate jumps sees
//! static objects jump too, which the gate and `still_speed` absorb for the small corrections of a
//! localized robot.
//!
//! # Identity
//! Scan clusters have none; the Controller attributes a track to a teammate when the cluster
//! matches that teammate's believed position and body ([`Track::teammate`]). A camera sighting of a
//! teammate's marker places it directly ([`Tracker::observe_identified`]): such a track carries the
//! teammate's id from the start.

use super::obstacle::{Obstacle, ObstacleSource, Obstacles, Shape};
use crate::avoidance::bounds::{MAX_COORD_M, MAX_SIZE_M, vec_within};
use crate::config::MAX_TRACKS;
use crate::geometry::Vec2;
use crate::geometry::{norm, norm2};
use crate::time::{Duration, Instant};
use protocol::RobotId;

/// Parameters of the [`Tracker`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackerParams {
    /// The fastest object followed, m/s: the gate grows by this times the time since a track was
    /// last seen, and velocities are capped at it.
    pub max_speed: f32,
    /// The gate beyond the object's own motion, metres: the jitter of a fitted centre and of the
    /// robot's own estimate between two scans.
    pub gate_m: f32,
    /// α of the α-β filter, in (0, 1] (β = α² / (2 − α)).
    pub alpha: f32,
    /// Matches before a track's velocity is used.
    pub confirm_hits: u8,
    /// Speeds below this are read as still, m/s.
    pub still_speed: f32,
    /// A track not seen for this long is dropped.
    pub max_coast: Duration,
}

impl TrackerParams {
    /// Objects up to 1.5 m/s, a 0.15 m gate, α = 0.5, velocities used after 3 matches and above
    /// 0.08 m/s, tracks dropped after 0.6 s unseen.
    pub const DEFAULT: Self = Self {
        max_speed: 1.5,
        gate_m: 0.15,
        alpha: 0.5,
        confirm_hits: 3,
        still_speed: 0.08,
        max_coast: Duration::from_millis(600),
    };
}

impl Default for TrackerParams {
    fn default() -> Self {
        Self::DEFAULT
    }
}

impl TrackerParams {
    /// Whether every parameter is finite and in its range.
    pub fn is_valid(&self) -> bool {
        let positive = |v: f32, max: f32| v.is_finite() && v > 0.0 && v <= max;
        positive(self.max_speed, crate::avoidance::bounds::MAX_SPEED_M_S)
            && positive(self.gate_m, 10.0)
            && positive(self.alpha, 1.0)
            && self.still_speed.is_finite()
            && (0.0..=self.max_speed).contains(&self.still_speed)
            && self.max_coast.micros() > 0
    }

    fn beta(&self) -> f32 {
        self.alpha * self.alpha / (2.0 - self.alpha)
    }
}

/// One object followed from scan to scan.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Track {
    /// Filtered position, world frame (of the robot's estimate), metres.
    pub position: Vec2,
    /// Filtered velocity, m/s (see [`Track::velocity_for`]).
    velocity: Vec2,
    /// The last measured radius, millimetres, rounded up (see [`Track::radius`]).
    radius_mm: u16,
    /// When last matched.
    pub last_seen: Instant,
    /// Matches so far (saturating).
    pub hits: u8,
    /// The teammate this object is, if attributed.
    pub teammate: Option<RobotId>,
    /// How long before `last_seen` that identity was last confirmed (by association, a sighting
    /// or a touch), milliseconds, saturating: an identity is only ever confirmed when the track
    /// is seen, so a lag beside `last_seen` gives both times, in 8 bytes fewer a track than a
    /// second `Instant` (see [`Track::identified_at`]).
    identity_lag_ms: u16,
}

/// Milliseconds of `d`, within u16 (negative as 0).
fn lag_ms(d: Duration) -> u16 {
    u16::try_from(d.micros().max(0) / 1000).unwrap_or(u16::MAX)
}

/// Millimetres of a radius `r` (metres), rounded up (an object is never taken as smaller),
/// within u16.
fn radius_mm(r: f32) -> u16 {
    let mm = r * 1000.0;
    // `as` truncates and saturates (NaN and negatives to 0): one up where it cut something off.
    let cut = mm as u16;
    if f32::from(cut) < mm {
        cut.saturating_add(1)
    } else {
        cut
    }
}

impl Track {
    /// The last measured radius, metres, to the millimetre above (kept in two bytes: with the
    /// identity's lag, a track is 32 bytes rather than 40).
    pub fn radius(&self) -> f32 {
        f32::from(self.radius_mm) * 1.0e-3
    }

    /// When its identity was last confirmed; never more than about 65 s before `last_seen`
    /// (longer reads as that long).
    pub fn identified_at(&self) -> Instant {
        self.last_seen - Duration::from_millis(i64::from(self.identity_lag_ms))
    }

    /// Attributes the track to teammate `id`, confirmed at its last sighting.
    pub fn identify(&mut self, id: RobotId) {
        self.teammate = Some(id);
        self.identity_lag_ms = 0;
    }

    /// The velocity the avoider uses: the filtered one once confirmed and above the still speed,
    /// else zero.
    pub fn velocity_for(&self, params: &TrackerParams) -> Vec2 {
        let speed2 = norm2(self.velocity);
        if self.hits < params.confirm_hits || speed2 < params.still_speed * params.still_speed {
            return Vec2::zeros();
        }
        self.velocity
    }

    fn predicted(&self, now: Instant, params: &TrackerParams) -> Vec2 {
        let dt = (now - self.last_seen).secs_f32().clamp(0.0, 1.0);
        self.position + self.velocity_for(params) * dt
    }
}

/// The table of tracks (see the module documentation).
#[derive(Debug, Clone)]
pub struct Tracker {
    tracks: heapless::Vec<Track, MAX_TRACKS>,
}

/// The parameters, or the defaults where they are invalid.
fn checked(params: &TrackerParams) -> TrackerParams {
    if params.is_valid() {
        *params
    } else {
        TrackerParams::default()
    }
}

impl Default for Tracker {
    fn default() -> Self {
        Self::new()
    }
}

impl Tracker {
    /// An empty tracker. Its parameters come with each call (the Controller keeps them in its
    /// configuration, not twice); invalid ones count as the defaults.
    pub const fn new() -> Self {
        Self {
            tracks: heapless::Vec::new(),
        }
    }

    /// The live tracks.
    pub fn tracks(&self) -> &[Track] {
        &self.tracks
    }

    /// The live tracks, for attribution.
    pub fn tracks_mut(&mut self) -> &mut [Track] {
        &mut self.tracks
    }

    /// Forgets every track.
    pub fn clear(&mut self) {
        self.tracks.clear();
    }

    /// Follows the scan's circles (obstacles of source [`ObstacleSource::Scan`] in `scan`) at
    /// `now`, and grows each by its track's speed times `reaction_time` (eq. 5's τ, see the
    /// module documentation). Segments (walls) are not tracked: they stay static. Returns, for
    /// each obstacle of `scan`, the index of its track (for circles that got one).
    pub fn update(
        &mut self,
        now: Instant,
        params: &TrackerParams,
        reaction_time: f32,
        scan: &mut Obstacles,
    ) -> heapless::Vec<Option<u8>, { crate::config::MAX_OBSTACLES }> {
        let params = checked(params);
        self.expire(now, &params);
        let mut taken = [false; MAX_TRACKS];
        let mut out: heapless::Vec<Option<u8>, { crate::config::MAX_OBSTACLES }> =
            heapless::Vec::new();
        for o in scan.as_mut_slice() {
            let (centre, radius) = match o.shape() {
                Shape::Circle { centre, radius } if o.source() == ObstacleSource::Scan => {
                    (centre, radius)
                }
                _ => {
                    let _ = out.push(None);
                    continue;
                }
            };
            let k = self.observe(now, &params, centre, radius, &mut taken);
            if let Some(t) = k.and_then(|k| self.tracks.get(k)) {
                let speed = norm(t.velocity_for(&params));
                if speed > 0.0
                    && reaction_time > 0.0
                    && let Ok(grown) = Obstacle::circle(
                        ObstacleSource::Scan,
                        centre,
                        radius + reaction_time.clamp(0.0, 10.0) * speed,
                    )
                {
                    *o = grown;
                }
            }
            let _ = out.push(k.map(|k| k as u8));
        }
        out
    }

    /// A teammate seen directly (a camera sighting of its marker, at `position` in the world frame
    /// of this robot's estimate): its track is updated, or the nearest unattributed track within
    /// the gate is taken for it, or a new one is started.
    pub fn observe_identified(
        &mut self,
        now: Instant,
        params: &TrackerParams,
        id: RobotId,
        position: Vec2,
        radius: f32,
    ) {
        let params = checked(params);
        if !(vec_within(position, MAX_COORD_M) && radius.is_finite() && radius > 0.0) {
            return;
        }
        self.expire(now, &params);
        let mut taken = [false; MAX_TRACKS];
        // Tracks already of another teammate are not candidates.
        for (t, slot) in self.tracks.iter().zip(taken.iter_mut()) {
            *slot = t.teammate.is_some_and(|other| other != id);
        }
        let own = self.tracks.iter().position(|t| t.teammate == Some(id));
        let k = match own {
            Some(k) => {
                self.correct(k, now, &params, position, radius);
                Some(k)
            }
            None => self.observe(now, &params, position, radius, &mut taken),
        };
        if let Some(t) = k.and_then(|k| self.tracks.get_mut(k)) {
            t.identify(id);
        }
    }

    /// Drops the tracks not seen for `max_coast` (and any "seen" after `now`: a clock that went
    /// back). Every way in does this first: a robot without a laser feeds only camera sightings
    /// ([`Self::observe_identified`]), and tracks it kept of teammates long out of view would
    /// hold every slot, so that no teammate seen later is tracked.
    fn expire(&mut self, now: Instant, params: &TrackerParams) {
        self.tracks
            .retain(|t: &Track| now - t.last_seen <= params.max_coast && now >= t.last_seen);
    }

    /// Matches one measurement to a track not yet `taken` (or starts one); returns its index.
    fn observe(
        &mut self,
        now: Instant,
        params: &TrackerParams,
        z: Vec2,
        radius: f32,
        taken: &mut [bool; MAX_TRACKS],
    ) -> Option<usize> {
        if !(vec_within(z, MAX_COORD_M) && radius.is_finite() && radius <= MAX_SIZE_M) {
            return None;
        }
        let mut best: Option<(usize, f32)> = None;
        for (k, t) in self.tracks.iter().enumerate() {
            if taken.get(k).copied().unwrap_or(true) {
                continue;
            }
            let dt = (now - t.last_seen).secs_f32().clamp(0.0, 1.0);
            let gate = params.max_speed * dt + params.gate_m;
            let d2 = norm2(z - t.predicted(now, params));
            if d2 <= gate * gate && best.is_none_or(|(_, b)| d2 < b) {
                best = Some((k, d2));
            }
        }
        let k = match best {
            Some((k, _)) => {
                self.correct(k, now, params, z, radius);
                k
            }
            None => {
                let fresh = Track {
                    position: z,
                    velocity: Vec2::zeros(),
                    radius_mm: radius_mm(radius),
                    last_seen: now,
                    hits: 1,
                    teammate: None,
                    identity_lag_ms: u16::MAX,
                };
                if self.tracks.push(fresh).is_ok() {
                    self.tracks.len() - 1
                } else {
                    // Full: the track seen longest ago (not one matched this scan) gives way.
                    let stalest = self
                        .tracks
                        .iter()
                        .enumerate()
                        .filter(|(k, _)| !taken.get(*k).copied().unwrap_or(true))
                        .min_by_key(|(_, t)| t.last_seen)
                        .map(|(k, _)| k)?;
                    *self.tracks.get_mut(stalest)? = fresh;
                    stalest
                }
            }
        };
        if let Some(slot) = taken.get_mut(k) {
            *slot = true;
        }
        Some(k)
    }

    /// The α-β correction of track `k` by measurement `z`.
    fn correct(&mut self, k: usize, now: Instant, params: &TrackerParams, z: Vec2, radius: f32) {
        let Some(t) = self.tracks.get_mut(k) else {
            return;
        };
        let dt = (now - t.last_seen).secs_f32();
        if dt <= 1e-3 {
            // The same instant (a second sensor): take the measurement.
            t.position = z;
            t.radius_mm = radius_mm(radius);
            return;
        }
        let dt = dt.min(1.0);
        let predicted = t.position + t.velocity * dt;
        let e = z - predicted;
        t.position = predicted + e * params.alpha;
        let mut v = t.velocity + e * (params.beta() / dt);
        let speed = norm(v);
        if speed > params.max_speed {
            v *= params.max_speed / speed;
        }
        t.velocity = v;
        t.radius_mm = radius_mm(radius);
        t.identity_lag_ms = t.identity_lag_ms.saturating_add(lag_ms(now - t.last_seen));
        t.last_seen = now;
        t.hits = t.hits.saturating_add(1);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TAU: f32 = 0.3;
    const P: TrackerParams = TrackerParams::DEFAULT;

    fn scan_of(circles: &[(Vec2, f32)]) -> Obstacles {
        let mut o = Obstacles::new();
        for &(c, r) in circles {
            o.push(Obstacle::circle(ObstacleSource::Scan, c, r).unwrap())
                .unwrap();
        }
        o
    }

    #[test]
    fn camera_tracks_of_teammates_no_longer_seen_give_way_without_scans() {
        // A robot without a laser: only camera sightings, never a scan. It sees more teammates
        // over a run than it has tracks, one after the other.
        let mut tr = Tracker::new();
        let mut t = 0i64;
        for id in 0..(2 * MAX_TRACKS as u8) {
            for _ in 0..3 {
                t += 100_000;
                let at = Vec2::new(f32::from(id) * 3.0, 0.0);
                tr.observe_identified(Instant::from_micros(t), &P, RobotId(id), at, 0.25);
            }
            // The one seen now has a track, whatever was seen before.
            assert!(
                tr.tracks().iter().any(|k| k.teammate == Some(RobotId(id))),
                "teammate {id} seen but not tracked: {:?}",
                tr.tracks()
            );
            t += P.max_coast.micros() + 1;
        }
    }

    #[test]
    fn a_mover_gets_its_velocity_and_a_post_none() {
        let mut tr = Tracker::new();
        let v = Vec2::new(0.4, -0.2);
        for k in 0..15 {
            let t = Instant::from_micros(k * 200_000);
            let mover = Vec2::new(1.0, 2.0) + v * (k as f32 * 0.2);
            // The post's fitted centre jitters by a centimetre.
            let jitter = if k % 2 == 0 { 0.01 } else { -0.01 };
            let mut s = scan_of(&[(mover, 0.2), (Vec2::new(-2.0, 0.5 + jitter), 0.3)]);
            tr.update(t, &P, TAU, &mut s);
            if k >= 8 {
                let got = tr.tracks()[0].velocity_for(&P);
                assert!((got - v).norm() < 0.05, "step {k}: {got:?}");
                assert_eq!(tr.tracks()[1].velocity_for(&P), Vec2::zeros());
                // The mover's circle grows by τ·|v|; the post's does not.
                let grown = s.as_slice()[0].size() - 0.2;
                assert!((grown - TAU * got.norm()).abs() < 1e-4, "{grown}");
                assert_eq!(s.as_slice()[1].size(), 0.3);
            }
        }
        assert_eq!(tr.tracks().len(), 2);
    }

    #[test]
    fn unconfirmed_tracks_are_still_and_old_ones_dropped() {
        let mut tr = Tracker::new();
        let mut s = scan_of(&[(Vec2::new(0.0, 0.0), 0.2)]);
        tr.update(Instant::ZERO, &P, TAU, &mut s);
        let mut s = scan_of(&[(Vec2::new(0.1, 0.0), 0.2)]);
        tr.update(Instant::from_micros(200_000), &P, TAU, &mut s);
        assert_eq!(
            s.as_slice()[0].velocity(),
            Vec2::zeros(),
            "two hits: not yet"
        );
        let mut empty = Obstacles::new();
        tr.update(Instant::from_micros(2_000_000), &P, TAU, &mut empty);
        assert!(tr.tracks().is_empty());
    }

    #[test]
    fn a_full_table_takes_new_objects_in_place_of_the_stalest() {
        let mut tr = Tracker::new();
        for k in 0..(MAX_TRACKS + 3) {
            let t = Instant::from_micros(k as i64 * 10_000);
            let mut s = scan_of(&[(Vec2::new(k as f32 * 3.0, 0.0), 0.2)]);
            let idx = tr.update(t, &P, TAU, &mut s);
            assert!(idx[0].is_some());
        }
        assert_eq!(tr.tracks().len(), MAX_TRACKS);
        assert!(
            tr.tracks()
                .iter()
                .any(|t| t.position.x == (MAX_TRACKS + 2) as f32 * 3.0)
        );
    }

    #[test]
    fn a_sighted_teammate_keeps_its_id() {
        let mut tr = Tracker::new();
        tr.observe_identified(Instant::ZERO, &P, RobotId(3), Vec2::new(1.0, 1.0), 0.25);
        let mut s = scan_of(&[(Vec2::new(1.05, 1.0), 0.25)]);
        assert_eq!(P, TrackerParams::default());
        tr.update(Instant::from_micros(100_000), &P, TAU, &mut s);
        assert_eq!(tr.tracks().len(), 1);
        assert_eq!(tr.tracks()[0].teammate, Some(RobotId(3)));
        // Bad inputs change nothing.
        tr.observe_identified(
            Instant::ZERO,
            &P,
            RobotId(4),
            Vec2::new(f32::NAN, 1.0),
            0.25,
        );
        assert_eq!(tr.tracks().len(), 1);
    }
}

#[cfg(test)]
mod compact {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        /// A track's radius is the measured one to the millimetre above, never below it.
        #[test]
        fn radius_is_kept_to_the_millimetre_above(r in 0.0f32..60.0) {
            let kept = f32::from(radius_mm(r)) * 1.0e-3;
            prop_assert!(kept >= r - 1e-6 && kept - r < 1.0e-3 + 1e-6, "{r} kept as {kept}");
        }

        /// The identity's time is its last confirmation however many sightings followed, up to
        /// the lag's reach.
        #[test]
        fn identity_time_survives_later_sightings(gaps in proptest::collection::vec(1i64..400, 1..40)) {
            let mut tracker = Tracker::new();
            let params = TrackerParams::default();
            let mut now = Instant::from_millis(1_000);
            tracker.observe_identified(now, &params, RobotId(3), Vec2::new(1.0, 0.0), 0.2);
            let confirmed = now;
            for g in gaps {
                now += Duration::from_millis(g);
                let mut scan = Obstacles::new();
                let post = Obstacle::circle(ObstacleSource::Scan, Vec2::new(1.0, 0.0), 0.2);
                prop_assert!(post.is_ok_and(|o| scan.push(o).is_ok()));
                let _ = tracker.update(now, &params, 0.3, &mut scan);
            }
            let t = tracker.tracks().first().copied();
            if let Some(t) = t.filter(|t| t.teammate.is_some()) {
                let lag = (t.last_seen - confirmed).micros();
                if lag <= i64::from(u16::MAX) * 1000 {
                    prop_assert_eq!(t.identified_at(), confirmed);
                }
            }
        }
    }

    #[test]
    fn odd_radii_are_clamped_not_wrapped() {
        assert_eq!(radius_mm(f32::NAN), 0);
        assert_eq!(radius_mm(-1.0), 0);
        assert_eq!(radius_mm(1.0e6), u16::MAX);
        assert_eq!(radius_mm(0.25), 250);
    }
}
