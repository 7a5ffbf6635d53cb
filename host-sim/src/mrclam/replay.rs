//! The replay itself: five filters, their odometers and radio links, run through the dataset's
//! events in one global time order.

use super::data::{Dataset, depth_to_range};
use super::model::filter_config;
use super::odometer::Odometer;
use super::persistence::{self, ErrorSeries, LagSums};
use super::score::{Figures, Score, Span};
use super::truth::truth_at;
use super::{INDEPENDENT, ROBOTS};
use anyhow::{Context, bail};
use firmware_core::geometry::{Pose, Vec2};
use firmware_core::localization::{
    Bounds, CalibrationConfig, FilterConfig, Landmark, LandmarkMap, OdometryFactors, ParticleCount,
    ParticleFilter, TeammateBelief, WithParticles,
};
use firmware_core::sensors::{MarkerKind, Sighting, SightingTarget};
use firmware_core::time::Instant;
use protocol::{Alpha, Link, Message, RobotId, Slot, TeamKey};

/// The rate of the range-scale learning with [`ReplayConfig::learn_range_scale`]: a time
/// constant of about 100 of the landmark sightings it learns from.
pub const RANGE_SCALE_RATE: f32 = 0.01;

/// The control tick, µs: every filter predicts and is scored this often.
const TICK_US: i64 = 100_000;
/// A broadcast slot, µs: the robots broadcast in turn, one a slot.
const SLOT_US: i64 = 100_000;

/// Which teammates a dependent robot uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// Robots 1 and 2 only, the independent ones (the paper's setting).
    Paper,
    /// Every teammate's broadcast, dependent ones included.
    EveryTeammate,
}

impl Mode {
    /// Both modes, in the order results list them.
    pub const ALL: [Mode; 2] = [Mode::Paper, Mode::EveryTeammate];

    /// The mode's name in JSON and tables.
    pub fn name(self) -> &'static str {
        match self {
            Mode::Paper => "paper",
            Mode::EveryTeammate => "every_teammate",
        }
    }

    /// Whether a dependent robot uses sightings of robot `j` (0-based) in this mode.
    fn uses(self, j: usize) -> bool {
        match self {
            Mode::Paper => j < ROBOTS && INDEPENDENT[j],
            Mode::EveryTeammate => j < ROBOTS,
        }
    }
}

/// How to replay.
#[derive(Debug, Clone, Copy)]
pub struct ReplayConfig {
    /// Which teammates dependent robots use.
    pub mode: Mode,
    /// Particles per robot: 64, 128, 256 or 512.
    pub particles: usize,
    /// Seed; robot i's filter gets `seed + i`.
    pub seed: u64,
    /// Teammate sightings as range only (sequenced-colour markers) instead of range and bearing.
    pub range_only: bool,
    /// Use the dataset's "range" as recorded, instead of reading it as the depth along the
    /// camera's axis ([`depth_to_range`]).
    pub raw_range: bool,
    /// Let each filter learn its camera's range scale from the landmarks
    /// ([`firmware_core::localization::ParticleFilter::range_scale`]); only the independent
    /// robots see landmarks, so only they learn.
    pub learn_range_scale: bool,
    /// The odometer applies each velocity record this long after its timestamp, µs.
    pub command_delay_us: i64,
    /// `FilterConfig::teammate_error_time_s` of every filter: a teammate's repeated sightings
    /// within about this many seconds are together trusted as one of its beliefs, not as
    /// independent evidence; 0 turns it off.
    pub teammate_error_time_s: f32,
    /// How the filters calibrate their odometry ([`CalibrationConfig::OFF`]: not at all).
    pub calibration: CalibrationConfig,
    /// Keep every robot's error at every scored tick ([`ReplayResult::trace`]).
    pub trace: bool,
}

/// One robot at one scored tick, for `--trace-csv`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TraceRow {
    /// Seconds since the replay's start.
    pub t_s: f64,
    /// 1 to 5.
    pub robot: u8,
    /// The filter's position error, metres.
    pub error_m: f64,
    /// The oracle's position error, metres.
    pub oracle_error_m: f64,
    /// Seconds since the last sighting the filter used (since the start before the first).
    pub since_sighting_s: f64,
    /// The filter's validity q.
    pub validity: f32,
    /// The filter's position σ (root of the mean of the two variances), metres.
    pub sigma_m: f32,
    /// The filter's heading error, radians.
    pub heading_error_rad: f64,
}

/// One robot's figures.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotResult {
    /// 1 to 5.
    pub robot: u8,
    /// Independent (1, 2) or dependent (3, 4, 5).
    pub independent: bool,
    /// Over the whole run, the first half and the second half, in [`Span::ALL`]'s order.
    pub spans: [Figures; 3],
    /// Sightings the filter used.
    pub sightings_used: usize,
    /// Resamplings.
    pub resamples: usize,
    /// Particles injected by recovery.
    pub injected: usize,
    /// The range scale the filter learned by the end (1 if it learned none).
    pub range_scale: f64,
    /// The odometry factors the filter learned by the end.
    pub odometry: OdometryFactors,
    /// Their σ, as the filter believes them.
    pub odometry_sigma: [f32; 3],
    /// Segments the calibration learned from, and rejected.
    pub calibration_segments: (u16, u16),
}

impl RobotResult {
    /// The figures over `span`.
    pub fn figures(&self, span: Span) -> &Figures {
        &self.spans[Span::ALL.iter().position(|s| *s == span).unwrap_or(0)]
    }

    /// Position RMSE of the filter over the whole run, metres.
    pub fn rmse_m(&self) -> f64 {
        self.figures(Span::Whole).rmse_m
    }
}

/// One replay's figures.
#[derive(Debug, Clone, PartialEq)]
pub struct ReplayResult {
    /// How it was run.
    pub mode: Mode,
    /// Robots 1 to 5.
    pub robots: Vec<RobotResult>,
    /// Pose broadcasts accepted by receivers' links.
    pub frames_accepted: u32,
    /// Every robot at every scored tick, if [`ReplayConfig::trace`] asked for it.
    pub trace: Vec<TraceRow>,
    /// The persistence of the independent robots' broadcast errors over the first half, by
    /// [`persistence::LAG_BINS_S`] (to pool over seeds).
    pub broadcast_error_sums: [LagSums; persistence::LAG_BINS_S.len()],
}

impl ReplayResult {
    /// Mean position RMSE of the dependent robots over `span`.
    pub fn dependent_mean_rmse_m(&self, span: Span) -> f64 {
        let dep: Vec<f64> = self
            .robots
            .iter()
            .filter(|r| !r.independent)
            .map(|r| r.figures(span).rmse_m)
            .collect();
        dep.iter().sum::<f64>() / dep.len().max(1) as f64
    }

    /// Largest position RMSE of the independent robots over `span`.
    pub fn independent_max_rmse_m(&self, span: Span) -> f64 {
        self.robots
            .iter()
            .filter(|r| r.independent)
            .map(|r| r.figures(span).rmse_m)
            .fold(0.0, f64::max)
    }
}

/// Replays the dataset.
///
/// # Errors
/// An unsupported particle count, or a dataset without five robots or without ground truth at
/// the start.
pub fn replay(data: &Dataset, config: &ReplayConfig) -> anyhow::Result<ReplayResult> {
    /// The replay with the count's const generic.
    struct Replay<'a>(&'a Dataset, &'a ReplayConfig);
    impl WithParticles for Replay<'_> {
        type Output = anyhow::Result<ReplayResult>;
        fn run<const N: usize>(self) -> Self::Output {
            replay_n::<N>(self.0, self.1)
        }
    }
    ParticleCount::new(config.particles)?.run(Replay(data, config))
}

fn replay_n<const N: usize>(data: &Dataset, config: &ReplayConfig) -> anyhow::Result<ReplayResult> {
    if data.robots.len() != ROBOTS {
        bail!("expected {ROBOTS} robots");
    }
    let map = landmark_map(data)?;
    let mut fc = filter_config(room_bounds(data), config.calibration);
    if config.learn_range_scale {
        fc.range_scale_rate = RANGE_SCALE_RATE;
    }
    fc.teammate_error_time_s = config.teammate_error_time_s;
    let t_end = data
        .robots
        .iter()
        .filter_map(|r| r.odometry.last().map(|o| o.0))
        .max()
        .unwrap_or(0);
    let mut team = Team::<N>::new(data, config, fc, t_end)?;
    for (t, _, event) in schedule(data, t_end) {
        match event {
            Event::Tick => team.tick(t)?,
            Event::Broadcast(i) => team.broadcast(i, t)?,
            Event::Measurement(i, k) => team.measurement(i, k, t, &map)?,
        }
    }
    Ok(team.result())
}

/// The static landmarks, as the filter's map.
fn landmark_map(data: &Dataset) -> anyhow::Result<LandmarkMap> {
    let mut map = LandmarkMap::new();
    for &(id, x, y, sigma) in &data.landmarks {
        map.add(Landmark {
            id,
            position: Vec2::new(x as f32, y as f32),
            sigma_m: sigma as f32,
        })
        .map_err(|e| anyhow::anyhow!("landmark {id}: {e}"))?;
    }
    Ok(map)
}

/// The room, from the landmarks' extent plus a margin: where recovery draws particles.
fn room_bounds(data: &Dataset) -> Bounds {
    let (mut lo_x, mut lo_y, mut hi_x, mut hi_y) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
    for &(_, x, y, _) in &data.landmarks {
        (lo_x, lo_y, hi_x, hi_y) = (lo_x.min(x), lo_y.min(y), hi_x.max(x), hi_y.max(y));
    }
    Bounds::new(
        (lo_x - 2.0) as f32,
        (lo_y - 1.0) as f32,
        (hi_x + 2.0) as f32,
        (hi_y + 1.0) as f32,
    )
}

enum Event {
    Tick,
    Broadcast(usize),
    Measurement(usize, usize),
}

/// Every event from 0 to `t_end`, in time order (broadcasts, then sightings, then ticks at
/// the same instant): a 10 Hz control tick, a round-robin of broadcast slots offset by half a
/// slot so that they do not coincide with ticks, and each robot's camera sightings.
fn schedule(data: &Dataset, t_end: i64) -> Vec<(i64, u8, Event)> {
    let mut events: Vec<(i64, u8, Event)> = Vec::new();
    let mut t = 0;
    while t <= t_end {
        events.push((t, 2, Event::Tick));
        t += TICK_US;
    }
    let mut slot = 0i64;
    while slot * SLOT_US <= t_end {
        let r = (slot % ROBOTS as i64) as usize;
        events.push((slot * SLOT_US + SLOT_US / 2, 0, Event::Broadcast(r)));
        slot += 1;
    }
    for (i, robot) in data.robots.iter().enumerate() {
        for (k, m) in robot.measurements.iter().enumerate() {
            if m.0 >= 0 && m.0 <= t_end {
                events.push((m.0, 1, Event::Measurement(i, k)));
            }
        }
    }
    events.sort_by_key(|e| (e.0, e.1));
    events
}

/// One robot of the replay: its filter, odometer, link, the beliefs it holds of its
/// teammates, and its score.
struct Member<'a, const N: usize> {
    filter: Box<ParticleFilter<N>>,
    odometer: Odometer<'a>,
    link: Link<8>,
    beliefs: [Option<TeammateBelief>; ROBOTS],
    score: Score,
    used: usize,
    resamples: usize,
    injected: usize,
    /// Its broadcasts' errors against Vicon in the first half (independent robots only).
    broadcast_errors: ErrorSeries,
}

impl<const N: usize> Member<'_, N> {
    /// The filter, given the odometry up to `t`.
    fn predict(&mut self, t: i64) -> anyhow::Result<()> {
        self.odometer.advance_to(t);
        self.filter.predict(&self.odometer.take())?;
        Ok(())
    }
}

/// The five robots, run event by event.
struct Team<'a, const N: usize> {
    data: &'a Dataset,
    config: ReplayConfig,
    members: Vec<Member<'a, N>>,
    frames_accepted: u32,
    trace: Vec<TraceRow>,
    wire: [u8; protocol::MAX_FRAME_LEN],
}

impl<'a, const N: usize> Team<'a, N> {
    /// Each robot starts at its true pose at time 0: the filter draws its particles around it
    /// with σ = 0.1 m per axis and 0.1 rad, and both dead reckonings start there.
    fn new(
        data: &'a Dataset,
        config: &ReplayConfig,
        fc: FilterConfig,
        t_end: i64,
    ) -> anyhow::Result<Self> {
        let key = TeamKey(*b"mrclam replay 16");
        let mut members = Vec::new();
        for (i, robot) in data.robots.iter().enumerate() {
            let (x, y, th) =
                truth_at(&robot.groundtruth, 0).context("no ground truth at the start")?;
            let mut filter = Box::new(ParticleFilter::<N>::new_checked(
                fc,
                config.seed + i as u64,
            )?);
            filter.init_pose(Pose::new(x as f32, y as f32, th as f32), 0.1, 0.1)?;
            members.push(Member {
                filter,
                odometer: Odometer::new(&robot.odometry, 0, (x, y, th), config.command_delay_us),
                link: Link::new(&key, RobotId(i as u8 + 1)),
                beliefs: [None; ROBOTS],
                score: Score::new(t_end),
                used: 0,
                resamples: 0,
                injected: 0,
                broadcast_errors: Vec::new(),
            });
        }
        Ok(Self {
            data,
            config: *config,
            members,
            frames_accepted: 0,
            trace: Vec::new(),
            wire: [0; protocol::MAX_FRAME_LEN],
        })
    }

    /// The control tick: every robot predicts, and is scored where there is ground truth.
    fn tick(&mut self, t: i64) -> anyhow::Result<()> {
        for i in 0..ROBOTS {
            let truth = truth_at(&self.data.robots[i].groundtruth, t);
            let m = &mut self.members[i];
            m.predict(t)?;
            if let Some((x, y, th)) = truth {
                let est = m.filter.estimate();
                let p = est.pose;
                m.score.add(
                    t,
                    (p.x as f64, p.y as f64),
                    m.odometer.dead_reckoning,
                    m.odometer.oracle,
                    (x, y),
                );
                if self.config.trace {
                    let now = Instant::from_micros(t);
                    let last = m.filter.last_sighting().unwrap_or(Instant::ZERO);
                    let o = m.odometer.oracle;
                    self.trace.push(TraceRow {
                        t_s: t as f64 * 1e-6,
                        robot: i as u8 + 1,
                        error_m: (p.x as f64 - x).hypot(p.y as f64 - y),
                        oracle_error_m: (o.0 - x).hypot(o.1 - y),
                        since_sighting_s: (now - last).secs_f32() as f64,
                        validity: m.filter.validity(now),
                        sigma_m: (0.5 * (est.covariance.xx + est.covariance.yy)).sqrt(),
                        heading_error_rad: crate::world::geometry::wrap(p.theta as f64 - th),
                    });
                }
            }
        }
        Ok(())
    }

    /// Robot `i` broadcasts its belief through the real protocol; every other robot's link
    /// checks framing, CRC, MAC and freshness, and keeps the belief.
    fn broadcast(&mut self, i: usize, t: i64) -> anyhow::Result<()> {
        let now = Instant::from_micros(t);
        let m = &mut self.members[i];
        m.predict(t)?;
        let summary = m.filter.summary(now);
        if INDEPENDENT[i]
            && m.score.in_first_half(t)
            && let Some((x, y, _)) = truth_at(&self.data.robots[i].groundtruth, t)
        {
            let p = summary.pose;
            m.broadcast_errors
                .push((t, f64::from(p.x) - x, f64::from(p.y) - y));
        }
        let message = Message::Pose(summary.to_broadcast(Alpha::ZERO)?);
        let slot = Slot((t / SLOT_US) as u32);
        let frame = m.link.encode(slot, &message, &mut self.wire)?.to_vec();
        for j in (0..ROBOTS).filter(|&j| j != i) {
            let receiver = &mut self.members[j];
            if let Ok(received) = receiver.link.accept(&frame)
                && let Message::Pose(pose) = received.message
            {
                self.frames_accepted += 1;
                let sender = received.sender.index().wrapping_sub(1);
                if let Some(slot) = receiver.beliefs.get_mut(sender) {
                    *slot = Some(TeammateBelief::from_broadcast(&pose, now));
                }
            }
        }
        Ok(())
    }

    /// Robot `i`'s `k`-th camera record, at `t`: a landmark (independent robots only) or a
    /// teammate the mode allows (dependent robots only); anything else is not used.
    fn measurement(&mut self, i: usize, k: usize, t: i64, map: &LandmarkMap) -> anyhow::Result<()> {
        let Some(sighting) = self.sighting(i, k) else {
            return Ok(());
        };
        let now = Instant::from_micros(t);
        let truth = truth_at(&self.data.robots[i].groundtruth, t);
        let m = &mut self.members[i];
        m.predict(t)?;
        let teammates = m.beliefs;
        let lookup = |id: RobotId| teammates.get(id.index().wrapping_sub(1)).copied().flatten();
        if m.filter.update(&sighting, map, lookup, now).is_ok() {
            m.used += 1;
            if let Some(pose) = truth {
                m.odometer.restart(pose);
            }
        }
        let outcome = m.filter.resample_if_needed();
        m.resamples += usize::from(outcome.resampled);
        m.injected += outcome.injected;
        Ok(())
    }

    /// Robot `i`'s `k`-th camera record as the sighting its role and the mode let it use.
    fn sighting(&self, i: usize, k: usize) -> Option<Sighting> {
        let (_, subject, range, bearing) = self.data.robots[i].measurements[k];
        let range = if self.config.raw_range {
            range
        } else {
            depth_to_range(range, bearing)
        };
        if (6..=20).contains(&subject) {
            // Dependent robots see no landmarks.
            return INDEPENDENT[i].then_some(Sighting {
                target: SightingTarget::Landmark(subject),
                kind: MarkerKind::Landmark,
                range_m: range,
                bearing_rad: Some(bearing),
            });
        }
        let j = usize::from(subject).wrapping_sub(1);
        if INDEPENDENT[i] || !self.config.mode.uses(j) || j == i {
            return None;
        }
        Some(Sighting {
            target: SightingTarget::Robot(RobotId(subject)),
            kind: if self.config.range_only {
                MarkerKind::SequencedColour
            } else {
                MarkerKind::SingleColour
            },
            range_m: range,
            bearing_rad: Some(bearing),
        })
    }

    fn result(self) -> ReplayResult {
        let mut broadcast_error_sums = [LagSums::default(); persistence::LAG_BINS_S.len()];
        for m in &self.members {
            for (total, s) in broadcast_error_sums
                .iter_mut()
                .zip(persistence::lag_sums(&m.broadcast_errors))
            {
                total.add(&s);
            }
        }
        let robots = self
            .members
            .iter()
            .enumerate()
            .map(|(i, m)| RobotResult {
                robot: i as u8 + 1,
                independent: INDEPENDENT[i],
                spans: Span::ALL.map(|s| m.score.figures(s)),
                sightings_used: m.used,
                resamples: m.resamples,
                injected: m.injected,
                range_scale: f64::from(m.filter.range_scale()),
                odometry: m.filter.odometry_factors(),
                odometry_sigma: m.filter.calibration().sigma(),
                calibration_segments: m.filter.calibration().segments(),
            })
            .collect();
        ReplayResult {
            mode: self.config.mode,
            robots,
            frames_accepted: self.frames_accepted,
            trace: self.trace,
            broadcast_error_sums,
        }
    }
}
