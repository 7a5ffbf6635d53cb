//! `host-sim mrclam <DIR>`: the localization filter replayed on the UTIAS MRCLAM dataset.
//!
//! Five real robots (iRobot Create, camera reading barcodes) in a 15 m × 8 m room. Robots 1 and 2
//! play the paper's independent robots: odometry and the 15 static landmarks. Robots 3, 4 and 5
//! play dependent robots: odometry and sightings of teammates only, never a landmark. A
//! dependent robot uses a sighting of teammate j with the belief j last broadcast, sent through
//! the real protocol (`protocol::Link` encode, accept, `Message::Pose`, quantized as on the wire).
//!
//! - [`Mode::Paper`]: dependent robots use sightings of robots 1 and 2 only (Section 2.2).
//! - [`Mode::EveryTeammate`]: dependent robots use sightings of every teammate's broadcast,
//!   dependent ones included.
//!
//! The cameras' range scale is learned online from the landmarks by default (see
//! [`filter_config`]; `--range-scale fixed` reads ranges as they are).
//!
//! Everything runs in one global time order: odometry, camera sightings, broadcasts (a
//! round-robin of 100 ms slots, so each robot broadcasts every 500 ms), and a 10 Hz control
//! tick. The odometer integrates the recorded velocity commands exactly (constant v and ω
//! between records, each from its timestamp or, with `--command-delay-ms`, that much later) and
//! hands the filter the accumulated delta at each predict, as a HAL would.
//!
//! **What each robot knows at the start**: its ground-truth pose at the replay's start (the
//! first odometry record of any robot), as dead reckoning does too. The filter draws its
//! particles around it with σ = 0.1 m per axis and 0.1 rad. Nothing else: dependent robots
//! never see the landmark map.
//!
//! **Evaluation**: at every 10 Hz control tick from the start to the last odometry record, the
//! filter's mean position (and the dead-reckoning position) against Vicon ground truth,
//! interpolated linearly between the two ground-truth samples around the tick. Ticks in a
//! ground-truth gap (neighbours more than 0.5 s apart, or past the end of a robot's ground
//! truth) are skipped. No warm-up is excluded: the start is known, so there is no convergence
//! phase to hide.

use anyhow::{Context, bail};
use firmware_core::geometry::{Pose, Vec2};
use firmware_core::localization::{
    Bounds, FilterConfig, Landmark, LandmarkMap, MotionNoise, ParticleFilter, SensorNoise,
    TeammateBelief,
};
use firmware_core::sensors::{MarkerKind, OdometryDelta, Sighting, SightingTarget};
use firmware_core::time::Instant;
use protocol::{Alpha, Link, Message, RobotId, Slot, TeamKey};

mod data;

pub use data::{Dataset, RobotData, depth_to_range, load};

/// The rate of the range-scale learning with [`ReplayConfig::learn_range_scale`]: a time
/// constant of about 100 of the landmark sightings it learns from.
pub const RANGE_SCALE_RATE: f32 = 0.01;

/// Robots in the dataset.
pub const ROBOTS: usize = 5;
/// Robots 1 and 2 are independent; 3, 4 and 5 dependent.
pub const INDEPENDENT: [bool; ROBOTS] = [true, true, false, false, false];

/// Arguments of `host-sim mrclam`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The dataset directory (e.g. ../shared/data/mrclam/dataset6).
    pub dir: std::path::PathBuf,
    /// Particles per robot: 64, 128, 256 or 512 (the more, the better on this data: see
    /// `filter_config`).
    #[arg(long, default_value_t = 512)]
    pub particles: usize,
    /// Seed of the filters' PRNGs (robot i gets seed + i).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Dependent robots see teammates' markers as sequenced-colour ones: range only.
    #[arg(long)]
    pub range_only: bool,
    /// Use the recorded ranges as they are (by default they are read as depths along the
    /// camera axis and turned into ranges).
    #[arg(long)]
    pub raw_range: bool,
    /// The cameras' range scale: learned online from the landmarks (the default;
    /// `FilterConfig::range_scale_rate` = 0.01), or fixed at 1, the ranges as read.
    #[arg(long, value_enum, default_value_t = RangeScale::Learned)]
    pub range_scale: RangeScale,
    /// Apply each velocity record this many milliseconds after its timestamp (the robots'
    /// actuation latency; 0 by default, see `ReplayConfig::command_delay_us`).
    #[arg(long, default_value_t = 0)]
    pub command_delay_ms: u32,
    /// The correlation time of a teammate's belief error, seconds
    /// (`FilterConfig::teammate_error_time_s`; 0, off, by default: see
    /// `ReplayConfig::teammate_error_time_s`).
    #[arg(long, default_value_t = 0.0)]
    pub teammate_error_time_s: f32,
}

/// How the filters treat their cameras' range scale.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum RangeScale {
    /// Learned from the landmarks, online (`ReplayConfig::learn_range_scale`).
    Learned,
    /// 1: the ranges as read.
    Fixed,
}

/// Which teammates a dependent robot uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// Robots 1 and 2 only, the independent ones (the paper's setting).
    Paper,
    /// Every teammate's broadcast, dependent ones included.
    EveryTeammate,
}

impl Mode {
    fn name(self) -> &'static str {
        match self {
            Mode::Paper => "paper",
            Mode::EveryTeammate => "every_teammate",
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
    /// ([`firmware_core::localization::ParticleFilter::range_scale`]; `host-sim mrclam` does by
    /// default, see [`filter_config`] for why); only the independent robots see landmarks, so
    /// only they learn.
    pub learn_range_scale: bool,
    /// The odometer applies each velocity record this long after its timestamp, µs.
    ///
    /// The records are the *commanded* velocities, logged when sent; the robots follow them
    /// about 0.2 s later. Against Vicon, the commanded turn rate matches the measured one best
    /// 0.2 to 0.25 s later on all five robots (the forward speed 0.25 to 0.3 s later), and over
    /// 1 s windows the heading-change error is 2.5 times smaller at 0.225 s than at 0, while
    /// camera timestamps match Vicon to 0.05 s. Over seeds 1 to 12, 512 particles, with 225 ms
    /// the independent robots improve (robot 1 0.133 → 0.121 m, robot 2 0.151 → 0.149 m,
    /// under 0.15 m at 7 of 12 seeds against 5), and so does the paper mode (0.456 → 0.435 m),
    /// but the every-teammate mode does not (0.328 → 0.350 m; dead reckoning is the same to the
    /// millimetre either way; the difference is robot 4, whose figure moves with the particles'
    /// random draws in its gaps). 0, the records as logged, by default.
    pub command_delay_us: i64,
    /// `FilterConfig::teammate_error_time_s` of every filter: a teammate's repeated sightings
    /// within about this many seconds are together trusted as one of its beliefs, not as
    /// independent evidence. 0 (off) by default.
    ///
    /// What it corrects: robot 4 sights teammates 373 times, in bursts of one teammate at a
    /// time every 0.25 s, between gaps of up to 156 s; each burst collapsed its particles'
    /// heading spread to 0.02 to 0.05 rad around a heading wrong by 0.15 to 0.25 rad, and a wrong
    /// heading at the start of a gap is what the gap turns into metres. In every-teammate mode,
    /// robots 4 and 5 sighting each other (seed 2, t = 584 to 600 s) talked each other into a
    /// shared error: robot 5 broadcast σ 0.15 m (the floor) with an error of 0.8 m. Over seeds
    /// 1 to 24, 512 particles, 10 s makes the paper mode better and steadier (dependent mean
    /// 0.454 → 0.439 m, worst seed 0.492 → 0.457 m) but not the every-teammate mode (0.330 →
    /// 0.334 m): most of robot 4's error is its odometry in the gaps (from the true pose at its
    /// start, the 156 s gap alone is 0.82 m RMS, a sixth of the run), which no sighting model
    /// changes. With this replay's earlier noise model (128 particles, range scale fixed) the
    /// paper-mode gain was larger, 0.540 → 0.483 m over seeds 1 to 12, with the worst seed
    /// 0.697 → 0.541 m, under the 0.6 m target. Off by default, since the every-teammate mode
    /// loses.
    pub teammate_error_time_s: f32,
}

/// Ground truth at `t`, interpolated; `None` in a gap over 0.5 s or outside the record.
fn truth_at(gt: &[(i64, f64, f64, f64)], t: i64) -> Option<(f64, f64, f64)> {
    let i = gt.partition_point(|r| r.0 <= t);
    let (a, b) = (gt.get(i.checked_sub(1)?)?, gt.get(i).or(gt.last())?);
    if a.0 == t {
        return Some((a.1, a.2, a.3));
    }
    if b.0 <= a.0 || b.0 - a.0 > 500_000 {
        return None;
    }
    let s = (t - a.0) as f64 / (b.0 - a.0) as f64;
    let dth =
        (b.3 - a.3 + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
    Some((a.1 + s * (b.1 - a.1), a.2 + s * (b.2 - a.2), a.3 + s * dth))
}

/// Local motion over `dt` at constant (v, ω): the exact arc, in the frame at its start.
fn arc(v: f64, w: f64, dt: f64) -> (f64, f64, f64) {
    let th = w * dt;
    if th.abs() < 1e-6 {
        (v * dt, 0.5 * v * dt * th, th)
    } else {
        (v / w * th.sin(), v / w * (1.0 - th.cos()), th)
    }
}

/// Composes `a` then `b` (each a body-frame motion).
fn compose(a: (f64, f64, f64), b: (f64, f64, f64)) -> (f64, f64, f64) {
    let (s, c) = a.2.sin_cos();
    (a.0 + c * b.0 - s * b.1, a.1 + s * b.0 + c * b.1, a.2 + b.2)
}

/// A robot's odometer: replays the velocity records exactly, and accumulates the motion since
/// the last predict.
struct Odometer<'a> {
    records: &'a [(i64, f64, f64)],
    next: usize,
    v: f64,
    w: f64,
    t: i64,
    pending: (f64, f64, f64),
    dead_reckoning: (f64, f64, f64),
    /// Each record takes effect this long after its timestamp, µs.
    delay: i64,
}

impl<'a> Odometer<'a> {
    fn new(records: &'a [(i64, f64, f64)], t0: i64, start: (f64, f64, f64), delay: i64) -> Self {
        Self {
            records,
            next: 0,
            v: 0.0,
            w: 0.0,
            t: t0,
            pending: (0.0, 0.0, 0.0),
            dead_reckoning: start,
            delay,
        }
    }

    fn advance_to(&mut self, t: i64) {
        while self.t < t {
            let next_change = self
                .records
                .get(self.next)
                .map_or(i64::MAX, |r| r.0 + self.delay);
            if next_change <= self.t {
                let r = self.records[self.next];
                self.v = r.1;
                self.w = r.2;
                self.next += 1;
                continue;
            }
            let until = next_change.min(t);
            let step = arc(self.v, self.w, (until - self.t) as f64 * 1e-6);
            self.pending = compose(self.pending, step);
            self.dead_reckoning = compose(self.dead_reckoning, step);
            self.t = until;
        }
    }

    fn take(&mut self) -> OdometryDelta {
        let (dx, dy, dth) = std::mem::replace(&mut self.pending, (0.0, 0.0, 0.0));
        OdometryDelta {
            dx: dx as f32,
            dy: dy as f32,
            dtheta: dth as f32,
        }
    }
}

/// One robot's figures.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotResult {
    /// 1 to 5.
    pub robot: u8,
    /// Independent (1, 2) or dependent (3, 4, 5).
    pub independent: bool,
    /// Position RMSE of the filter's mean, metres.
    pub rmse_m: f64,
    /// Position RMSE of dead reckoning from the same start, metres.
    pub dead_reckoning_rmse_m: f64,
    /// Evaluation ticks.
    pub samples: usize,
    /// Sightings the filter used.
    pub sightings_used: usize,
    /// Resamplings, and particles injected by recovery.
    pub resamples: usize,
    /// Particles injected by recovery.
    pub injected: usize,
    /// The range scale the filter learned by the end (1 if it learned none).
    pub range_scale: f64,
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
}

impl ReplayResult {
    /// Mean position RMSE of the dependent robots.
    pub fn dependent_mean_rmse_m(&self) -> f64 {
        let dep: Vec<f64> = self
            .robots
            .iter()
            .filter(|r| !r.independent)
            .map(|r| r.rmse_m)
            .collect();
        dep.iter().sum::<f64>() / dep.len().max(1) as f64
    }

    /// Largest position RMSE of the independent robots.
    pub fn independent_max_rmse_m(&self) -> f64 {
        self.robots
            .iter()
            .filter(|r| r.independent)
            .map(|r| r.rmse_m)
            .fold(0.0, f64::max)
    }
}

/// The filter configuration used on MRCLAM, for both roles and every particle count.
///
/// Where the numbers come from (residuals of this dataset against its ground truth, then a
/// few factors chosen on the replay's own figures, seeds 1 to 12, each measured alone against
/// the previous configuration; so they are fitted to it.
/// No per-robot value, and no bias is corrected from the truth):
/// - Odometry is the *commanded* velocity. Over 1 s windows its heading error grows about
///   linearly with the angle turned (≈ 0.016 rad²/rad) plus ≈ 0.003 rad²/m travelled, and its
///   along-track error is ≈ 7·10⁻⁴ m²/m. The heading terms here are those inflated about 1.5×,
///   the along-track term about 3× (0.002 m²/m: with 512 particles, 0.001 left robot 2 at
///   0.159 m over seeds 1 to 12, 0.002 at 0.156 m); no squared (Thrun) terms, so the noise does
///   not depend on the predict rate.
/// - Recorded range error grows with range (robust σ ≈ 0.07 m at 1-2 m, ≈ 0.2 m at 4-6 m),
///   mostly because it is a depth ([`depth_to_range`]). After that correction, what is left
///   is each camera's scale (below) and about 1 % of the range (standard deviation of measured
///   over true range, robots 1 and 2: 1.1 % and 0.8 %). σ_range = 0.05 + 0.03 r (0.08 to
///   0.23 m over 1 to 6 m) is looser than that, a choice on the figures: a model near the
///   residuals (0.03 + 0.015 r, with 0.02 rad of bearing) moves every column by less than the
///   seed-to-seed spread (seeds 1 to 12, 512 particles: robots 1 and 2 0.136 and 0.152 m,
///   dependent means 0.447 and 0.334 m). Bearing error is 0.012 to 0.019 rad against Vicon;
///   σ_bearing = 0.04 rad is again a choice on the figures (robot 1, seeds 1 to 12, 512
///   particles, only this changed: 0.150 m at 0.02 rad, 0.143 m at 0.04). The heavy tails are
///   left to the robust likelihood, with an outlier floor of 0.005.
/// - Teammates move at up to 0.1 m/s between their broadcasts (the fastest command in the
///   dataset is 0.086 m/s).
/// - A broadcast adds 0.15 m in quadrature to the particles' spread: the independent robots'
///   spread is a few centimetres while their error is 0.1 to 0.2 m (landmark gaps of up to
///   50 s, range errors that depend on where the barcode is in the image), and a teammate must
///   not trust them more than that.
/// - Each camera reads ranges a few percent long (after [`depth_to_range`], against Vicon:
///   robot 1 +2.9 %, robot 2 +5.3 %, alike for every landmark, while bearings are unbiased to
///   0.005 rad). With [`ReplayConfig::learn_range_scale`] the filters learn that scale online
///   from the landmarks they see, not from the truth ([`RANGE_SCALE_RATE`]; they learn from
///   landmarks beyond 3 m only, since the broadcast's 0.15 m floor is also the error the
///   learning assumes, see `ParticleFilter::range_scale`). `host-sim mrclam` learns it by
///   default (`--range-scale fixed` turns it off): over seeds 1 to 12, with 512 particles, it
///   is better in every column (robot 1 0.145 → 0.133 m, robot 2 0.213 → 0.151 m; dependent
///   mean, paper mode 0.478 → 0.456 m, every teammate 0.356 → 0.328 m). The dependent robots,
///   which see no landmarks, keep their own cameras' bias.
/// - Recovery injects only on a deep collapse (w_fast < 0.1 w_slow): on this data the milder
///   AMCL trigger replaced good particles of dependent robots after a few poor sightings.
///
/// The same configuration serves every particle count, and more particles are better on this
/// data (seeds 1 to 12, robots 1 and 2, dependent mean paper and every-teammate mode): 64
/// particles 0.147, 0.177, 0.516, 0.358 m; 128: 0.141, 0.165, 0.462, 0.363 m; 256: 0.140,
/// 0.156, 0.464, 0.345 m; 512: 0.133, 0.151, 0.456, 0.328 m. Hence `host-sim mrclam` runs 512
/// by default; the firmware-mcu budgets use 128.
pub fn filter_config(bounds: Bounds) -> FilterConfig {
    let camera = SensorNoise {
        range_sigma_m: 0.05,
        range_sigma_rel: 0.03,
        bearing_sigma_rad: 0.04,
        max_range_m: 10.0,
    };
    FilterConfig {
        motion: MotionNoise {
            rot_rot: 0.0,
            rot_trans: 0.0,
            trans_trans: 0.0,
            trans_rot: 0.0,
            strafe_trans: 0.0,
            trans_walk: 0.002,
            rot_walk: 0.004,
            turn_walk: 0.025,
        },
        landmark: camera,
        single_colour: camera,
        sequenced_colour: camera,
        likelihood_floor: 0.005,
        teammate_speed_m_s: 0.1,
        summary_sigma_floor_m: 0.15,
        recovery_alpha_slow: 0.001,
        recovery_trigger: 0.9,
        bounds,
        ..FilterConfig::DEFAULT
    }
}

enum Event {
    Tick,
    Broadcast(usize),
    Measurement(usize, usize),
}

/// Replays the dataset.
///
/// # Errors
/// An unsupported particle count, or an empty dataset.
pub fn replay(data: &Dataset, config: &ReplayConfig) -> anyhow::Result<ReplayResult> {
    match config.particles {
        64 => replay_n::<64>(data, config),
        128 => replay_n::<128>(data, config),
        256 => replay_n::<256>(data, config),
        512 => replay_n::<512>(data, config),
        n => bail!("{n} particles: use 64, 128, 256 or 512"),
    }
}

const TICK_US: i64 = 100_000;
const SLOT_US: i64 = 100_000;

fn replay_n<const N: usize>(data: &Dataset, config: &ReplayConfig) -> anyhow::Result<ReplayResult> {
    if data.robots.len() != ROBOTS {
        bail!("expected {ROBOTS} robots");
    }
    let mut map = LandmarkMap::new();
    for &(id, x, y, sigma) in &data.landmarks {
        map.add(Landmark {
            id,
            position: Vec2::new(x as f32, y as f32),
            sigma_m: sigma as f32,
        })
        .map_err(|e| anyhow::anyhow!("landmark {id}: {e}"))?;
    }
    // The room, from the landmarks' extent plus a margin: where recovery draws particles.
    let (mut lo_x, mut lo_y, mut hi_x, mut hi_y) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
    for &(_, x, y, _) in &data.landmarks {
        (lo_x, lo_y, hi_x, hi_y) = (lo_x.min(x), lo_y.min(y), hi_x.max(x), hi_y.max(y));
    }
    let bounds = Bounds::new(
        (lo_x - 2.0) as f32,
        (lo_y - 1.0) as f32,
        (hi_x + 2.0) as f32,
        (hi_y + 1.0) as f32,
    );
    let mut fc = filter_config(bounds);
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

    let mut filters = Vec::new();
    let mut odometers = Vec::new();
    for (i, robot) in data.robots.iter().enumerate() {
        let (x, y, th) = truth_at(&robot.groundtruth, 0).context("no ground truth at the start")?;
        let mut f = Box::new(ParticleFilter::<N>::new_checked(
            fc,
            config.seed + i as u64,
        )?);
        f.init_pose(Pose::new(x as f32, y as f32, th as f32), 0.1, 0.1)?;
        filters.push(f);
        odometers.push(Odometer::new(
            &robot.odometry,
            0,
            (x, y, th),
            config.command_delay_us,
        ));
    }
    let key = TeamKey(*b"mrclam replay 16");
    let mut links: Vec<Link<8>> = (0..ROBOTS)
        .map(|i| Link::new(&key, RobotId(i as u8 + 1)))
        .collect();
    let mut beliefs: Vec<[Option<TeammateBelief>; ROBOTS]> = vec![[None; ROBOTS]; ROBOTS];

    let mut events: Vec<(i64, u8, Event)> = Vec::new();
    let mut t = 0;
    while t <= t_end {
        events.push((t, 2, Event::Tick));
        t += TICK_US;
    }
    let mut slot = 0i64;
    while slot * SLOT_US <= t_end {
        // Offset by half a slot, so that broadcasts do not coincide with ticks.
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

    let mut err2 = [0.0f64; ROBOTS];
    let mut dr_err2 = [0.0f64; ROBOTS];
    let mut samples = [0usize; ROBOTS];
    let mut used = [0usize; ROBOTS];
    let mut resamples = [0usize; ROBOTS];
    let mut injected = [0usize; ROBOTS];
    let mut frames_accepted = 0u32;
    let mut wire = [0u8; protocol::MAX_FRAME_LEN];

    for (t, _, event) in &events {
        let now = Instant::from_micros(*t);
        match *event {
            Event::Tick => {
                for i in 0..ROBOTS {
                    odometers[i].advance_to(*t);
                    filters[i].predict(&odometers[i].take())?;
                    if let Some((x, y, _)) = truth_at(&data.robots[i].groundtruth, *t) {
                        let est = filters[i].estimate().pose;
                        let dr = odometers[i].dead_reckoning;
                        err2[i] += (est.x as f64 - x).powi(2) + (est.y as f64 - y).powi(2);
                        dr_err2[i] += (dr.0 - x).powi(2) + (dr.1 - y).powi(2);
                        samples[i] += 1;
                    }
                }
            }
            Event::Broadcast(i) => {
                odometers[i].advance_to(*t);
                filters[i].predict(&odometers[i].take())?;
                let message = Message::Pose(filters[i].summary(now).to_broadcast(Alpha::ZERO)?);
                let slot = Slot((*t / SLOT_US) as u32);
                let frame = links[i].encode(slot, &message, &mut wire)?.to_vec();
                for j in (0..ROBOTS).filter(|&j| j != i) {
                    // The receiver's own link checks framing, CRC, MAC and freshness.
                    if let Ok(received) = links[j].accept(&frame)
                        && let Message::Pose(pose) = received.message
                    {
                        frames_accepted += 1;
                        let sender = received.sender.index().wrapping_sub(1);
                        if let Some(slot) = beliefs[j].get_mut(sender) {
                            *slot = Some(TeammateBelief::from_broadcast(&pose, now));
                        }
                    }
                }
            }
            Event::Measurement(i, k) => {
                let (_, subject, range, bearing) = data.robots[i].measurements[k];
                let range = if config.raw_range {
                    range
                } else {
                    depth_to_range(range, bearing)
                };
                let sighting = if (6..=20).contains(&subject) {
                    if !INDEPENDENT[i] {
                        continue; // dependent robots see no landmarks
                    }
                    Sighting {
                        target: SightingTarget::Landmark(subject),
                        kind: MarkerKind::Landmark,
                        range_m: range,
                        bearing_rad: Some(bearing),
                    }
                } else {
                    let j = usize::from(subject).wrapping_sub(1);
                    let allowed = match config.mode {
                        Mode::Paper => j < ROBOTS && INDEPENDENT[j],
                        Mode::EveryTeammate => j < ROBOTS,
                    };
                    if INDEPENDENT[i] || !allowed || j == i {
                        continue;
                    }
                    Sighting {
                        target: SightingTarget::Robot(RobotId(subject)),
                        kind: if config.range_only {
                            MarkerKind::SequencedColour
                        } else {
                            MarkerKind::SingleColour
                        },
                        range_m: range,
                        bearing_rad: Some(bearing),
                    }
                };
                odometers[i].advance_to(*t);
                filters[i].predict(&odometers[i].take())?;
                let teammates = beliefs[i];
                let lookup =
                    |id: RobotId| teammates.get(id.index().wrapping_sub(1)).copied().flatten();
                if filters[i].update(&sighting, &map, lookup, now).is_ok() {
                    used[i] += 1;
                }
                let outcome = filters[i].resample_if_needed();
                resamples[i] += usize::from(outcome.resampled);
                injected[i] += outcome.injected;
            }
        }
    }

    let robots = (0..ROBOTS)
        .map(|i| {
            let n = samples[i].max(1) as f64;
            RobotResult {
                robot: i as u8 + 1,
                independent: INDEPENDENT[i],
                rmse_m: (err2[i] / n).sqrt(),
                dead_reckoning_rmse_m: (dr_err2[i] / n).sqrt(),
                samples: samples[i],
                sightings_used: used[i],
                resamples: resamples[i],
                injected: injected[i],
                range_scale: f64::from(filters[i].range_scale()),
            }
        })
        .collect();
    Ok(ReplayResult {
        mode: config.mode,
        robots,
        frames_accepted,
    })
}

fn json_result(r: &ReplayResult) -> serde_json::Value {
    let robots: Vec<serde_json::Value> = r
        .robots
        .iter()
        .map(|x| {
            serde_json::json!({
                "robot": x.robot,
                "role": if x.independent { "independent" } else { "dependent" },
                "rmse_m": round4(x.rmse_m),
                "dead_reckoning_rmse_m": round4(x.dead_reckoning_rmse_m),
                "samples": x.samples,
                "sightings_used": x.sightings_used,
                "resamples": x.resamples,
                "injected": x.injected,
                "range_scale": round4(x.range_scale),
            })
        })
        .collect();
    serde_json::json!({
        "robots": robots,
        "independent_max_rmse_m": round4(r.independent_max_rmse_m()),
        "dependent_mean_rmse_m": round4(r.dependent_mean_rmse_m()),
        "frames_accepted": r.frames_accepted,
    })
}

fn round4(x: f64) -> f64 {
    (x * 1e4).round() / 1e4
}

/// Runs the replay in both modes and prints one JSON line.
///
/// # Errors
/// Missing or malformed dataset files, or an unsupported particle count.
pub fn run(args: &Args) -> anyhow::Result<()> {
    let data = load(&args.dir)?;
    let mut modes = serde_json::Map::new();
    for mode in [Mode::Paper, Mode::EveryTeammate] {
        let config = ReplayConfig {
            mode,
            particles: args.particles,
            seed: args.seed,
            range_only: args.range_only,
            raw_range: args.raw_range,
            learn_range_scale: args.range_scale == RangeScale::Learned,
            command_delay_us: i64::from(args.command_delay_ms) * 1000,
            teammate_error_time_s: args.teammate_error_time_s,
        };
        modes.insert(mode.name().into(), json_result(&replay(&data, &config)?));
    }
    let evaluation = "10 Hz ticks from the first odometry record to the last, position error against \
         linearly interpolated Vicon truth, ticks in ground-truth gaps over 0.5 s skipped, no \
         warm-up excluded; every filter starts from the ground-truth pose with 0.1 m / 0.1 rad \
         spread, dead reckoning from the same pose";
    let line = serde_json::json!({
        "dataset": args.dir.display().to_string(),
        "particles": args.particles,
        "seed": args.seed,
        "teammate_markers": if args.range_only { "range_only" } else { "range_bearing" },
        "ranges": if args.raw_range { "as recorded" } else { "recorded depth / cos(bearing)" },
        "range_scale": match args.range_scale {
            RangeScale::Learned => "learned from landmarks",
            RangeScale::Fixed => "fixed at 1",
        },
        "command_delay_ms": args.command_delay_ms,
        "teammate_error_time_s": args.teammate_error_time_s,
        "misreads_dropped": data.misreads,
        "evaluation": evaluation,
        "modes": modes,
    });
    println!("{line}");
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_odometer_applies_each_record_after_the_delay() {
        // 0.1 m/s from t = 0 to 1 s, then stop; read at 1.1 s.
        let records = [(0, 0.1, 0.0), (1_000_000, 0.0, 0.0)];
        let mut prompt = Odometer::new(&records, 0, (0.0, 0.0, 0.0), 0);
        prompt.advance_to(1_100_000);
        assert!((prompt.take().dx - 0.1).abs() < 1e-6);
        // With 0.2 s of latency the robot has only been moving since 0.2 s, and still is.
        let mut late = Odometer::new(&records, 0, (0.0, 0.0, 0.0), 200_000);
        late.advance_to(1_100_000);
        assert!((late.take().dx - 0.09).abs() < 1e-6);
        late.advance_to(2_000_000);
        assert!((late.take().dx - 0.01).abs() < 1e-6);
    }
}
