//! What `host-sim mrclam` prints and writes: one replay's JSON line, the figures over many seeds
//! (`--seeds`, `--json-out`), the README's table generated from those, and `--trace-csv`.

use super::residuals::Residuals;
use super::score::{Figures, Span};
use super::{Mode, ReplayConfig, ReplayResult, TraceRow, replay};
use crate::readme::Section;
use anyhow::Context;
use rayon::prelude::*;
use serde_json::{Value, json};

/// Rounds to 4 decimals, as every figure in the JSON is.
pub fn round4(x: f64) -> f64 {
    (x * 1e4).round() / 1e4
}

fn json_figures(f: &Figures) -> Value {
    json!({
        "rmse_m": round4(f.rmse_m),
        "dead_reckoning_rmse_m": round4(f.dead_reckoning_rmse_m),
        "oracle_rmse_m": round4(f.oracle_rmse_m),
        "samples": f.samples,
    })
}

/// One replay as JSON: each robot's figures over each span, and what its filter learned.
pub fn json_result(r: &ReplayResult) -> Value {
    let robots: Vec<Value> = r
        .robots
        .iter()
        .map(|x| {
            let w = x.figures(Span::Whole);
            let mut spans = serde_json::Map::new();
            for s in Span::ALL {
                spans.insert(s.name().into(), json_figures(x.figures(s)));
            }
            json!({
                "robot": x.robot,
                "role": if x.independent { "independent" } else { "dependent" },
                "rmse_m": round4(w.rmse_m),
                "dead_reckoning_rmse_m": round4(w.dead_reckoning_rmse_m),
                "samples": w.samples,
                "sightings_used": x.sightings_used,
                "resamples": x.resamples,
                "injected": x.injected,
                "range_scale": round4(x.range_scale),
                "odometry_factors": {
                    "distance_scale": round4(f64::from(x.odometry.distance_scale)),
                    "turn_scale": round4(f64::from(x.odometry.turn_scale)),
                    "drift_rad_per_m": round4(f64::from(x.odometry.drift_rad_per_m)),
                    "sigma": x.odometry_sigma.map(|v| round4(f64::from(v))),
                    "segments_learned": x.calibration_segments.0,
                    "segments_rejected": x.calibration_segments.1,
                },
                "spans": spans,
            })
        })
        .collect();
    json!({
        "robots": robots,
        "independent_max_rmse_m": round4(r.independent_max_rmse_m(Span::Whole)),
        "dependent_mean_rmse_m": round4(r.dependent_mean_rmse_m(Span::Whole)),
        "frames_accepted": r.frames_accepted,
    })
}

/// Writes every robot's error at every scored tick, both modes, as CSV.
///
/// # Errors
/// The file cannot be written.
pub fn write_trace(path: &std::path::Path, traces: &[(Mode, Vec<TraceRow>)]) -> anyhow::Result<()> {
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

/// Mean, standard deviation (population), minimum and maximum.
fn stats(xs: &[f64]) -> Value {
    let n = xs.len().max(1) as f64;
    let mean = xs.iter().sum::<f64>() / n;
    let sd = (xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n).sqrt();
    json!({
        "mean": round4(mean),
        "sd": round4(sd),
        "min": round4(xs.iter().copied().fold(f64::INFINITY, f64::min)),
        "max": round4(xs.iter().copied().fold(f64::NEG_INFINITY, f64::max)),
        "per_seed": xs.iter().map(|x| round4(*x)).collect::<Vec<_>>(),
    })
}

/// Replays `config` in both modes at every seed of `seeds`, in parallel: results by mode, then
/// by seed.
///
/// # Errors
/// As [`replay`].
pub fn replay_seeds(
    data: &super::Dataset,
    config: &ReplayConfig,
    seeds: &[u64],
) -> anyhow::Result<Vec<Vec<ReplayResult>>> {
    Mode::ALL
        .iter()
        .map(|&mode| {
            seeds
                .par_iter()
                .map(|&seed| {
                    replay(
                        data,
                        &ReplayConfig {
                            mode,
                            seed,
                            ..*config
                        },
                    )
                })
                .collect()
        })
        .collect()
}

/// The figures of [`replay_seeds`]: per mode and span, each robot's RMSE, oracle and dead
/// reckoning, and the dependent mean, each as mean, spread and per seed; and per robot the
/// odometry factors learned by the end (every-teammate mode, mean over seeds) beside Vicon's.
pub fn seeds_json(results: &[Vec<ReplayResult>], vicon: &Residuals) -> Value {
    let mut modes = serde_json::Map::new();
    for (mode, runs) in Mode::ALL.iter().zip(results) {
        let mut spans = serde_json::Map::new();
        for span in Span::ALL {
            let robots: Vec<Value> = (0..super::ROBOTS)
                .map(|i| {
                    let f = |g: fn(&Figures) -> f64| -> Vec<f64> {
                        runs.iter().map(|r| g(r.robots[i].figures(span))).collect()
                    };
                    json!({
                        "robot": i + 1,
                        "role": if super::INDEPENDENT[i] { "independent" } else { "dependent" },
                        "rmse_m": stats(&f(|x| x.rmse_m)),
                        "oracle_rmse_m": stats(&f(|x| x.oracle_rmse_m)),
                        "dead_reckoning_rmse_m": stats(&f(|x| x.dead_reckoning_rmse_m)),
                    })
                })
                .collect();
            let dependent: Vec<f64> = runs.iter().map(|r| r.dependent_mean_rmse_m(span)).collect();
            spans.insert(
                span.name().into(),
                json!({ "robots": robots, "dependent_mean_rmse_m": stats(&dependent) }),
            );
        }
        modes.insert(mode.name().into(), Value::Object(spans));
    }
    let every = results.last().map(Vec::as_slice).unwrap_or(&[]);
    let factors: Vec<Value> = (0..super::ROBOTS)
        .map(|i| {
            let mean = |g: fn(&super::RobotResult) -> f32| {
                round4(
                    every
                        .iter()
                        .map(|r| f64::from(g(&r.robots[i])))
                        .sum::<f64>()
                        / every.len().max(1) as f64,
                )
            };
            let v = &vicon.robots[i].factors;
            json!({
                "robot": i + 1,
                "learned": {
                    "distance_scale": mean(|r| r.odometry.distance_scale),
                    "turn_scale": mean(|r| r.odometry.turn_scale),
                    "drift_rad_per_m": mean(|r| r.odometry.drift_rad_per_m),
                    "segments_learned": mean(|r| f32::from(r.calibration_segments.0)),
                    "segments_rejected": mean(|r| f32::from(r.calibration_segments.1)),
                },
                "vicon": {
                    "distance_scale": round4(v.distance_scale),
                    "turn_scale": round4(v.turn_scale),
                    "drift_rad_per_m": round4(v.drift_rad_per_m),
                },
            })
        })
        .collect();
    json!({ "modes": modes, "odometry_factors": factors })
}

/// The four headline figures of a [`seeds_json`] over `span`: robots 1 and 2, the dependent
/// means in paper and every-teammate mode (means over seeds).
pub fn headline(summary: &Value, span: Span) -> anyhow::Result<[f64; 4]> {
    let get = |mode: &str, path: &[&str]| -> anyhow::Result<f64> {
        let mut v = &summary["modes"][mode][span.name()];
        for p in path {
            v = &v[*p];
        }
        v.as_f64()
            .with_context(|| format!("no {mode}/{}/{path:?} in the figures", span.name()))
    };
    let robot = |i: usize| -> anyhow::Result<f64> {
        summary["modes"]["paper"][span.name()]["robots"][i]["rmse_m"]["mean"]
            .as_f64()
            .with_context(|| format!("no robot {} in the figures", i + 1))
    };
    Ok([
        robot(0)?,
        robot(1)?,
        get("paper", &["dependent_mean_rmse_m", "mean"])?,
        get("every_teammate", &["dependent_mean_rmse_m", "mean"])?,
    ])
}

/// The targets of the headline figures over the whole run, metres (issue 16): robots 1 and 2,
/// dependent mean in paper and in every-teammate mode. The held-out half is allowed 10 % more.
pub const TARGETS: [f64; 4] = [0.14, 0.14, 0.40, 0.33];

/// How one configuration is scored for a choice, on the first half: the mean of its headline
/// figures, each over its target. Lower is better.
pub fn choice_score(figures: &[f64; 4]) -> f64 {
    figures.iter().zip(TARGETS).map(|(f, t)| f / t).sum::<f64>() / 4.0
}

/// The README's generated section of the MRCLAM figures.
pub const README: Section = Section {
    begin: "<!-- mrclam figures: generated by `host-sim mrclam --json-out`, do not edit -->",
    end: "<!-- end of mrclam figures -->",
};

fn f3(v: &Value) -> String {
    v.as_f64().map_or_else(|| "?".into(), |x| format!("{x:.3}"))
}

fn pm(v: &Value) -> String {
    format!("{} ± {}", f3(&v["mean"]), f3(&v["sd"]))
}

/// The README's MRCLAM tables, from the figures file `host-sim mrclam --json-out` writes.
///
/// # Errors
/// A figures file without the fields the tables need.
pub fn readme_tables(figures: &Value) -> anyhow::Result<String> {
    let s = &figures["seeds"];
    let main = &figures["default"];
    let seeds = s.as_array().map_or(0, Vec::len);
    let mut out = String::new();
    out.push_str(&format!(
        "{} particles, seeds {} to {} (mean ± standard deviation over the {seeds} seeds), \
         the defaults. Position RMSE in metres; the oracle is dead reckoning restarted from the \
         true pose at every sighting the filter used.\n\n",
        figures["particles"],
        s[0],
        s[seeds.saturating_sub(1)],
    ));
    out.push_str(
        "| robot | role | whole run: paper / every teammate | oracle | second half: paper / \
         every teammate | oracle | dead reckoning |\n| --- | --- | ---: | ---: | ---: | ---: | ---: |\n",
    );
    for i in 0..super::ROBOTS {
        let cell = |span: Span, key: &str| -> String {
            let p = &main["modes"]["paper"][span.name()]["robots"][i][key];
            let e = &main["modes"]["every_teammate"][span.name()]["robots"][i][key];
            if super::INDEPENDENT[i] || key == "dead_reckoning_rmse_m" {
                if key == "rmse_m" {
                    pm(p)
                } else {
                    f3(&p["mean"])
                }
            } else if key == "rmse_m" {
                format!("{} / {}", pm(p), pm(e))
            } else {
                format!("{} / {}", f3(&p["mean"]), f3(&e["mean"]))
            }
        };
        out.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {} |\n",
            i + 1,
            if super::INDEPENDENT[i] {
                "independent"
            } else {
                "dependent"
            },
            cell(Span::Whole, "rmse_m"),
            cell(Span::Whole, "oracle_rmse_m"),
            cell(Span::SecondHalf, "rmse_m"),
            cell(Span::SecondHalf, "oracle_rmse_m"),
            cell(Span::Whole, "dead_reckoning_rmse_m"),
        ));
    }
    let dep =
        |span: Span, mode: &str| pm(&main["modes"][mode][span.name()]["dependent_mean_rmse_m"]);
    out.push_str(&format!(
        "| dependent mean | | {} / {} | | {} / {} | | |\n\n",
        dep(Span::Whole, "paper"),
        dep(Span::Whole, "every_teammate"),
        dep(Span::SecondHalf, "paper"),
        dep(Span::SecondHalf, "every_teammate"),
    ));
    out.push_str(
        "| target | whole run | met | second half (target + 10 %) | met |\n| --- | ---: | --- | ---: | --- |\n",
    );
    let whole = headline(main, Span::Whole)?;
    let second = headline(main, Span::SecondHalf)?;
    let names = [
        "robot 1",
        "robot 2",
        "dependent mean, paper mode",
        "dependent mean, every teammate",
    ];
    for k in 0..4 {
        let mark = |x: f64, t: f64| if x <= t { "yes" } else { "**no**" };
        out.push_str(&format!(
            "| {} ≤ {:.2} m | {:.3} | {} | {:.3} (≤ {:.3}) | {} |\n",
            names[k],
            TARGETS[k],
            whole[k],
            mark(whole[k], TARGETS[k]),
            second[k],
            TARGETS[k] * 1.1,
            mark(second[k], TARGETS[k] * 1.1),
        ));
    }
    // The factors of a configuration that learns them: the defaults', or the alternative's
    // that `--compare` adds when the defaults do not.
    let (factors, which) = match figures["learned_odometry_factors"].as_array() {
        Some(f) => (f.as_slice(), " with `--odometry learned`"),
        None => (
            main["odometry_factors"]
                .as_array()
                .map_or(&[][..], Vec::as_slice),
            "",
        ),
    };
    out.push_str(&format!(
        "\nOdometry factors{which}: learned online by the end of the run (every-teammate mode, \
         mean over seeds), against Vicon's (least squares over the whole run, `--residuals`).\n\n\
         | robot | distance scale: learned / Vicon | turn scale: learned / Vicon | Vicon's heading drift, rad/m | segments learned from / rejected |\n\
         | --- | ---: | ---: | ---: | ---: |\n",
    ));
    for f in factors {
        out.push_str(&format!(
            "| {} | {} / {} | {} / {} | {} | {:.0} / {:.0} |\n",
            f["robot"],
            f3(&f["learned"]["distance_scale"]),
            f3(&f["vicon"]["distance_scale"]),
            f3(&f["learned"]["turn_scale"]),
            f3(&f["vicon"]["turn_scale"]),
            f3(&f["vicon"]["drift_rad_per_m"]),
            f["learned"]["segments_learned"].as_f64().unwrap_or(0.0),
            f["learned"]["segments_rejected"].as_f64().unwrap_or(0.0),
        ));
    }
    if let Some(alts) = figures["alternatives"].as_array() {
        out.push_str(
            "\nThe choices (means over the seeds; the score is the mean of the four figures over \
             their targets, lower is better): the figures and score of the first half, where \
             choices are made, and the score of the second. An alternative that scores better on \
             the first half and no worse on the held-out second is the default (issue 16).\n\n\
             | configuration | robot 1 | robot 2 | paper mode | every teammate | score | second half's score |\n\
             | --- | ---: | ---: | ---: | ---: | ---: | ---: |\n",
        );
        for a in alts {
            let f = &a["first_half"];
            out.push_str(&format!(
                "| {} | {} | {} | {} | {} | {} | {} |\n",
                a["name"].as_str().unwrap_or("?"),
                f3(&f[0]),
                f3(&f[1]),
                f3(&f[2]),
                f3(&f[3]),
                f3(&a["score"]),
                f3(&a["score_second_half"]),
            ));
        }
    }
    Ok(out)
}
