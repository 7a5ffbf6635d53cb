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
//! filter's mean position against Vicon ground truth, interpolated linearly between the two
//! ground-truth samples around the tick. Ticks in a ground-truth gap (neighbours more than
//! 0.5 s apart, or past the end of a robot's ground truth) are skipped. No warm-up is excluded:
//! the start is known, so there is no convergence phase to hide. Beside it, two dead
//! reckonings of the same odometry: from the start pose, and the oracle, restarted from the
//! true pose at every sighting the filter used (see [`Figures::oracle_rmse_m`]). Each figure is
//! given over the whole run and over each half of it ([`Span`]).

use anyhow::Context;
use firmware_core::localization::FilterConfig;

mod data;
mod model;
mod odometer;
pub mod persistence;
mod replay;
mod report;
mod residuals;
mod score;
mod truth;

pub use data::{Dataset, RobotData, depth_to_range, load};
pub use model::{CALIBRATION, CALIBRATION_WITH_DRIFT, MEASURED, Measured, filter_config};
pub use replay::{
    Mode, RANGE_SCALE_RATE, ReplayConfig, ReplayResult, RobotResult, TraceRow, replay,
};
pub use report::{
    README, TARGETS, choice_score, headline, readme_tables, replay_seeds, round4, seeds_json,
};
pub use residuals::{Residuals, measure as measure_residuals};
pub use score::{Figures, Span};

/// Robots in the dataset.
pub const ROBOTS: usize = 5;
/// Robots 1 and 2 are independent; 3, 4 and 5 dependent.
pub const INDEPENDENT: [bool; ROBOTS] = [true, true, false, false, false];

/// Arguments of `host-sim mrclam`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The dataset directory (e.g. ../shared/data/mrclam/dataset6).
    pub dir: std::path::PathBuf,
    /// Particles per robot: 64, 128, 256 or 512 (128 is what firmware-mcu ships).
    #[arg(long, default_value_t = 128)]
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
    /// actuation latency; 0 by default).
    #[arg(long, default_value_t = 0)]
    pub command_delay_ms: u32,
    /// The odometry: as reported (the default: calibrating it online scores worse on the
    /// held-out second half, `host-sim/expected/mrclam.json`'s alternatives), or calibrated
    /// online, distance and turn scales, or those and the heading drift.
    #[arg(long, value_enum, default_value_t = Odometry::Raw)]
    pub odometry: Odometry,
    /// The correlation time of a teammate's belief error, seconds
    /// (`FilterConfig::teammate_error_time_s`, whose default is measured by this command; 0
    /// turns it off).
    #[arg(long, default_value_t = FilterConfig::DEFAULT.teammate_error_time_s)]
    pub teammate_error_time_s: f32,
    /// Print the odometry's and cameras' residuals against Vicon instead of replaying, over
    /// the whole run and each half: the measurements the replay's noise model is built from.
    #[arg(long)]
    pub residuals: bool,
    /// Replay this many seeds, from `--seed` on, and print (or write, `--json-out`) their
    /// figures: means, spreads and every seed's.
    #[arg(long, default_value_t = 1)]
    pub seeds: u64,
    /// Also replay the alternatives the defaults were chosen against (the other odometries, the
    /// teammate error time, 512 particles) over the same seeds, each scored on both halves.
    #[arg(long)]
    pub compare: bool,
    /// Write the figures of `--seeds` to this file (the checked-in one is
    /// `host-sim/expected/mrclam.json`).
    #[arg(long)]
    pub json_out: Option<std::path::PathBuf>,
    /// Regenerate this README's MRCLAM section from the figures.
    #[arg(long)]
    pub readme: Option<std::path::PathBuf>,
    /// Take the figures from this file instead of replaying (with `--readme`).
    #[arg(long)]
    pub figures: Option<std::path::PathBuf>,
    /// Also write every robot's error at every scored tick to this CSV file, both modes.
    #[arg(long)]
    pub trace_csv: Option<std::path::PathBuf>,
}

/// How the filters treat their odometry.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Odometry {
    /// Distance and turn scales learned online ([`CALIBRATION`]).
    Learned,
    /// Those and the heading drift per metre ([`CALIBRATION_WITH_DRIFT`]).
    LearnedWithDrift,
    /// As reported ([`firmware_core::localization::CalibrationConfig::OFF`]).
    Raw,
}

impl Odometry {
    /// The filters' calibration configuration.
    pub fn calibration(self) -> firmware_core::localization::CalibrationConfig {
        match self {
            Odometry::Learned => CALIBRATION,
            Odometry::LearnedWithDrift => CALIBRATION_WITH_DRIFT,
            Odometry::Raw => firmware_core::localization::CalibrationConfig::OFF,
        }
    }

    /// The alternative's name in the choice table.
    fn choice(self) -> &'static str {
        match self {
            Odometry::Learned => "distance and turn scales learned (`--odometry learned`)",
            Odometry::LearnedWithDrift => {
                "heading drift learned too (`--odometry learned-with-drift`)"
            }
            Odometry::Raw => "odometry as reported (`--odometry raw`)",
        }
    }

    fn name(self) -> &'static str {
        match self {
            Odometry::Learned => "learned",
            Odometry::LearnedWithDrift => "learned_with_drift",
            Odometry::Raw => "raw",
        }
    }
}

/// How the filters treat their cameras' range scale.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum RangeScale {
    /// Learned from the landmarks, online (`ReplayConfig::learn_range_scale`).
    Learned,
    /// 1: the ranges as read.
    Fixed,
}

/// The replay configuration the arguments ask for, in `mode`.
pub fn config_of(args: &Args, mode: Mode) -> ReplayConfig {
    ReplayConfig {
        mode,
        particles: args.particles,
        seed: args.seed,
        range_only: args.range_only,
        raw_range: args.raw_range,
        learn_range_scale: args.range_scale == RangeScale::Learned,
        command_delay_us: i64::from(args.command_delay_ms) * 1000,
        teammate_error_time_s: args.teammate_error_time_s,
        calibration: args.odometry.calibration(),
        trace: args.trace_csv.is_some(),
    }
}

/// What the arguments set, for the JSON.
fn settings(args: &Args) -> serde_json::Value {
    serde_json::json!({
        "teammate_markers": if args.range_only { "range_only" } else { "range_bearing" },
        "ranges": if args.raw_range { "as recorded" } else { "recorded depth / cos(bearing)" },
        "range_scale": match args.range_scale {
            RangeScale::Learned => "learned from landmarks",
            RangeScale::Fixed => "fixed at 1",
        },
        "odometry": args.odometry.name(),
        "command_delay_ms": args.command_delay_ms,
        "teammate_error_time_s": args.teammate_error_time_s,
    })
}

const EVALUATION: &str = "10 Hz ticks from the first odometry record to the last, position error \
     against linearly interpolated Vicon truth, ticks in ground-truth gaps over 0.5 s skipped, \
     no warm-up excluded; every filter starts from the ground-truth pose with 0.1 m / 0.1 rad \
     spread, dead reckoning from the same pose; the oracle is dead reckoning restarted from the \
     true pose at every sighting the filter used; halves split at the middle of the run, the \
     filter running through both";

/// Runs the replay in both modes and prints one JSON line; or, with `--residuals`, the
/// measurements against Vicon; or, with `--seeds`, `--json-out` or `--readme`, the figures over
/// many seeds.
///
/// # Errors
/// Missing or malformed dataset files, an unsupported particle count, or files that cannot be
/// read or written.
pub fn run(args: &Args) -> anyhow::Result<()> {
    if let (Some(path), Some(readme)) = (&args.figures, &args.readme) {
        let text =
            std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
        let figures: serde_json::Value =
            serde_json::from_str(&text).with_context(|| format!("parsing {}", path.display()))?;
        return write_readme(readme, &figures);
    }
    let data = load(&args.dir).with_context(|| format!("loading {}", args.dir.display()))?;
    if args.residuals {
        let spans: Vec<Residuals> = Span::ALL
            .iter()
            .map(|&s| measure_residuals(&data, s, args.raw_range))
            .collect();
        println!("{}", serde_json::to_string(&spans)?);
        return Ok(());
    }
    if args.seeds > 1 || args.json_out.is_some() || args.readme.is_some() {
        let figures = many_seeds(args, &data)?;
        let text = serde_json::to_string_pretty(&figures)? + "\n";
        match &args.json_out {
            Some(path) => std::fs::write(path, &text)
                .with_context(|| format!("writing {}", path.display()))?,
            None => print!("{text}"),
        }
        if let Some(readme) = &args.readme {
            write_readme(readme, &figures)?;
        }
        return Ok(());
    }
    let mut modes = serde_json::Map::new();
    let mut traces = Vec::new();
    for mode in Mode::ALL {
        let result = replay(&data, &config_of(args, mode))?;
        modes.insert(mode.name().into(), report::json_result(&result));
        traces.push((mode, result.trace));
    }
    if let Some(path) = &args.trace_csv {
        report::write_trace(path, &traces)?;
    }
    let mut line = serde_json::json!({
        "dataset": args.dir.display().to_string(),
        "particles": args.particles,
        "seed": args.seed,
        "misreads_dropped": data.misreads,
        "evaluation": EVALUATION,
        "modes": modes,
    });
    if let (Some(l), serde_json::Value::Object(s)) = (line.as_object_mut(), settings(args)) {
        l.extend(s);
    }
    println!("{line}");
    Ok(())
}

fn write_readme(path: &std::path::Path, figures: &serde_json::Value) -> anyhow::Result<()> {
    README.update(path, &readme_tables(figures)?).map(drop)
}

/// How long the independent robots' broadcast errors persist ([`persistence`]), pooled over
/// both modes' runs of every seed: the correlation by lag bin and the fitted (ρ, τ).
fn persistence_json(runs: &[Vec<ReplayResult>]) -> serde_json::Value {
    let mut sums = [persistence::LagSums::default(); persistence::LAG_BINS_S.len()];
    for r in runs.iter().flatten() {
        for (total, s) in sums.iter_mut().zip(&r.broadcast_error_sums) {
            total.add(s);
        }
    }
    let (rho, tau) = persistence::fit(&sums);
    serde_json::json!({
        "measured_on": "the independent robots' broadcasts, first half, against Vicon",
        "lag_bins_s": persistence::LAG_BINS_S,
        "correlation": sums.iter().map(|s| round4(s.correlation())).collect::<Vec<_>>(),
        "pairs": sums.iter().map(persistence::LagSums::pairs).collect::<Vec<_>>(),
        "rho": round4(rho),
        "tau_s": round4(tau),
    })
}

/// The figures over `--seeds` seeds: the configuration the arguments give, and with
/// `--compare` the alternatives, each scored on the first half ([`choice_score`]).
fn many_seeds(args: &Args, data: &Dataset) -> anyhow::Result<serde_json::Value> {
    let seeds: Vec<u64> = (args.seed..args.seed + args.seeds.max(1)).collect();
    let vicon = measure_residuals(data, Span::Whole, args.raw_range);
    let base = config_of(args, Mode::Paper);
    let default_runs = replay_seeds(
        data,
        &ReplayConfig {
            trace: false,
            ..base
        },
        &seeds,
    )?;
    let default = seeds_json(&default_runs, &vicon);
    let persistence = persistence_json(&default_runs);
    let mut alternatives = Vec::new();
    let mut learned_factors = None;
    if args.compare {
        let mut candidates: Vec<(String, ReplayConfig)> = vec![
            ("the defaults".into(), base),
            (
                "teammate error time off (`--teammate-error-time-s 0`)".into(),
                ReplayConfig {
                    teammate_error_time_s: 0.0,
                    ..base
                },
            ),
        ];
        // Every odometry the defaults do not use.
        for odometry in [Odometry::Raw, Odometry::Learned, Odometry::LearnedWithDrift] {
            if odometry != args.odometry {
                candidates.insert(
                    candidates.len() - 1,
                    (
                        odometry.choice().into(),
                        ReplayConfig {
                            calibration: odometry.calibration(),
                            ..base
                        },
                    ),
                );
            }
        }
        if args.particles != 512 {
            candidates.push((
                "512 particles (`--particles 512`)".into(),
                ReplayConfig {
                    particles: 512,
                    ..base
                },
            ));
        }
        for (name, config) in candidates {
            let summary = if name == "the defaults" {
                default.clone()
            } else {
                seeds_json(
                    &replay_seeds(
                        data,
                        &ReplayConfig {
                            trace: false,
                            ..config
                        },
                        &seeds,
                    )?,
                    &vicon,
                )
            };
            if config.calibration == Odometry::Learned.calibration()
                && args.odometry == Odometry::Raw
            {
                learned_factors = Some(summary["odometry_factors"].clone());
            }
            let first = headline(&summary, Span::FirstHalf)?;
            let second = headline(&summary, Span::SecondHalf)?;
            alternatives.push(serde_json::json!({
                "name": name,
                "first_half": first,
                "whole": headline(&summary, Span::Whole)?,
                "second_half": second,
                "score": round4(choice_score(&first)),
                "score_second_half": round4(choice_score(&second)),
            }));
        }
    }
    let mut out = serde_json::json!({
        "dataset": args.dir.file_name().map(|n| n.to_string_lossy().into_owned()),
        "particles": args.particles,
        "seeds": seeds,
        "evaluation": EVALUATION,
        "targets_m": TARGETS,
        "default": default,
        "teammate_error_time": persistence,
        "alternatives": alternatives,
    });
    if let (Some(o), serde_json::Value::Object(s)) = (out.as_object_mut(), settings(args)) {
        o.extend(s);
    }
    if let (Some(o), Some(f)) = (out.as_object_mut(), learned_factors) {
        o.insert("learned_odometry_factors".into(), f);
    }
    Ok(out)
}
