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

mod data;
mod model;
mod odometer;
mod replay;
mod score;
mod truth;

pub use data::{Dataset, RobotData, depth_to_range, load};
pub use model::filter_config;
pub use replay::{
    Mode, RANGE_SCALE_RATE, ReplayConfig, ReplayResult, RobotResult, TraceRow, replay,
};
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
    /// The correlation time of a teammate's belief error, seconds
    /// (`FilterConfig::teammate_error_time_s`; 0, off, by default).
    #[arg(long, default_value_t = 0.0)]
    pub teammate_error_time_s: f32,
    /// Also write every robot's error at every scored tick to this CSV file, both modes.
    #[arg(long)]
    pub trace_csv: Option<std::path::PathBuf>,
}

/// How the filters treat their cameras' range scale.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum RangeScale {
    /// Learned from the landmarks, online (`ReplayConfig::learn_range_scale`).
    Learned,
    /// 1: the ranges as read.
    Fixed,
}

fn json_figures(f: &Figures) -> serde_json::Value {
    serde_json::json!({
        "rmse_m": round4(f.rmse_m),
        "dead_reckoning_rmse_m": round4(f.dead_reckoning_rmse_m),
        "oracle_rmse_m": round4(f.oracle_rmse_m),
        "samples": f.samples,
    })
}

fn json_result(r: &ReplayResult) -> serde_json::Value {
    let robots: Vec<serde_json::Value> = r
        .robots
        .iter()
        .map(|x| {
            let w = x.figures(Span::Whole);
            let mut spans = serde_json::Map::new();
            for s in Span::ALL {
                spans.insert(s.name().into(), json_figures(x.figures(s)));
            }
            serde_json::json!({
                "robot": x.robot,
                "role": if x.independent { "independent" } else { "dependent" },
                "rmse_m": round4(w.rmse_m),
                "dead_reckoning_rmse_m": round4(w.dead_reckoning_rmse_m),
                "samples": w.samples,
                "sightings_used": x.sightings_used,
                "resamples": x.resamples,
                "injected": x.injected,
                "range_scale": round4(x.range_scale),
                "spans": spans,
            })
        })
        .collect();
    serde_json::json!({
        "robots": robots,
        "independent_max_rmse_m": round4(r.independent_max_rmse_m(Span::Whole)),
        "dependent_mean_rmse_m": round4(r.dependent_mean_rmse_m(Span::Whole)),
        "frames_accepted": r.frames_accepted,
    })
}

fn write_trace(path: &std::path::Path, traces: &[(Mode, Vec<TraceRow>)]) -> anyhow::Result<()> {
    use std::io::Write;
    let file =
        std::fs::File::create(path).with_context(|| format!("creating {}", path.display()))?;
    let mut w = std::io::BufWriter::new(file);
    writeln!(
        w,
        "mode,t_s,robot,error_m,oracle_error_m,since_sighting_s,validity,sigma_m,heading_error_rad"
    )?;
    for (mode, rows) in traces {
        for r in rows {
            writeln!(
                w,
                "{},{:.1},{},{:.4},{:.4},{:.2},{:.4},{:.4},{:.4}",
                mode.name(),
                r.t_s,
                r.robot,
                r.error_m,
                r.oracle_error_m,
                r.since_sighting_s,
                r.validity,
                r.sigma_m,
                r.heading_error_rad
            )?;
        }
    }
    w.flush()?;
    Ok(())
}

fn round4(x: f64) -> f64 {
    (x * 1e4).round() / 1e4
}

/// Runs the replay in both modes and prints one JSON line.
///
/// # Errors
/// Missing or malformed dataset files, or an unsupported particle count.
pub fn run(args: &Args) -> anyhow::Result<()> {
    let data = load(&args.dir).with_context(|| format!("loading {}", args.dir.display()))?;
    let mut modes = serde_json::Map::new();
    let mut traces = Vec::new();
    for mode in Mode::ALL {
        let config = ReplayConfig {
            mode,
            particles: args.particles,
            seed: args.seed,
            range_only: args.range_only,
            raw_range: args.raw_range,
            learn_range_scale: args.range_scale == RangeScale::Learned,
            command_delay_us: i64::from(args.command_delay_ms) * 1000,
            teammate_error_time_s: args.teammate_error_time_s,
            trace: args.trace_csv.is_some(),
        };
        let result = replay(&data, &config)?;
        modes.insert(mode.name().into(), json_result(&result));
        traces.push((mode, result.trace));
    }
    if let Some(path) = &args.trace_csv {
        write_trace(path, &traces)?;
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
