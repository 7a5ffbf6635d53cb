//! `host-sim sweep SCENARIO --seeds 1..100 [--set protocol.epsilon=0.1,0.2,0.4]`: one scenario
//! over many seeds and parameter values, every combination in parallel, with a progress bar.
//! Writes `runs.csv` (one row a run), `runs.json` (the same, for merging), `summary.json`
//! (median, quartiles, extremes and worst seed per column and combination), a box plot per
//! column (`box_<column>.svg`) and `sweep.json` (what was swept), and prints a table.
//!
//! Past one machine, `--shard K/N` runs jobs K, K + N, K + 2N, ... (1-based) of the sweep's
//! fixed job list, so that any batch scheduler (a Slurm job array, say) spreads it, and
//! `host-sim sweep --merge DIR...` joins the shards' folders: it checks that they ran the same
//! sweep and that no job is missing or twice there. Nothing here schedules across machines.
//!
//! `--set` changes the scenario's TOML document before it is parsed, so a bad value is reported
//! by the same checks, naming the field, as in a file.

use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

use anyhow::{Context, bail};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use serde_json::{Value, json};

use crate::scenario::{Mode, Scenario};
use crate::sim::Simulation;

/// Arguments of `host-sim sweep`.
#[derive(Debug, clap::Args)]
#[command(group = clap::ArgGroup::new("what").required(true).args(["scenario", "merge"]))]
pub struct Args {
    /// The scenario file (TOML).
    pub scenario: Option<PathBuf>,
    /// Seeds: `1..100` (both ends included), `7`, or a list `1,5,9`.
    #[arg(long, default_value = "1..10")]
    pub seeds: String,
    /// `PATH=V1,V2,...`: a scenario field and the values it takes (TOML values; a bare word is a
    /// string). PATH is dotted, with `[k]` for the k-th entry of a list: `protocol.epsilon`,
    /// `radio.loss`, `robots[0].particles`. Repeat for a grid of every combination.
    #[arg(long = "set", value_name = "PATH=V1,V2,...")]
    pub sets: Vec<String>,
    /// Run only jobs K, K + N, K + 2N, ... (K from 1 to N) of the sweep.
    #[arg(long, value_name = "K/N")]
    pub shard: Option<String>,
    /// Join the folders of a sharded sweep (instead of running one).
    #[arg(long, value_name = "DIR", num_args = 1.., conflicts_with_all = ["scenario", "shard", "sets"])]
    pub merge: Vec<PathBuf>,
    /// Output folder (default: `out/sweep/<scenario name>`, or with --merge the first
    /// folder's name with `-merged`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// One `--set`: a path into the scenario document and the values it takes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Setting {
    /// The field, as given.
    pub path: String,
    /// The values, as TOML text.
    pub values: Vec<String>,
}

/// What a sweep runs: written to `sweep.json` and compared when merging.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Plan {
    /// The scenario's name.
    pub scenario: String,
    /// The scenario file as given.
    pub file: String,
    /// FNV-1a of the scenario's text, hex: shards of one sweep ran the same file.
    pub text_hash: String,
    /// The seeds, in order.
    pub seeds: Vec<u64>,
    /// The settings, in order.
    pub sets: Vec<Setting>,
    /// How many jobs the whole sweep has (combinations × seeds).
    pub jobs: usize,
    /// The shard that ran (K, N), if any.
    pub shard: Option<(usize, usize)>,
    /// The columns that mean something for this scenario (no convergence or formation error
    /// without a formation, no goal time without a goal).
    pub columns: Vec<String>,
}

/// One run of a sweep.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Row {
    /// Its index in the whole sweep.
    pub job: usize,
    /// The combination's values, one per setting, as TOML text.
    pub values: Vec<String>,
    /// The seed.
    pub seed: u64,
    /// `reached goal`, `converged`, `timed out` or `failed`.
    pub outcome: String,
    /// Simulated time until the run stopped, s.
    pub duration_s: Option<f64>,
    /// When the last formation converged (in the run's sense) and stayed so, s.
    pub converged_at_s: Option<f64>,
    /// When the team first counted as at its goal, s.
    pub goal_at_s: Option<f64>,
    /// Collisions.
    pub collisions: Option<u64>,
    /// The formation error at the end, in the paper's sense (x̄), m.
    pub final_error_m: Option<f64>,
    /// The formation error at the end from true positions, m.
    pub final_error_true_m: Option<f64>,
    /// Every robot's position error |x̂ - x|, averaged over robots and the run, m.
    pub mean_localization_error_m: Option<f64>,
    /// The largest position error of any robot at any time, m.
    pub max_localization_error_m: Option<f64>,
    /// Why the run failed.
    pub error: Option<String>,
}

/// The numeric columns of a row, by name, worst = largest for each.
pub const COLUMNS: [&str; 8] = [
    "duration_s",
    "converged_at_s",
    "goal_at_s",
    "collisions",
    "final_error_m",
    "final_error_true_m",
    "mean_localization_error_m",
    "max_localization_error_m",
];

impl Row {
    fn column(&self, name: &str) -> Option<f64> {
        match name {
            "duration_s" => self.duration_s,
            "converged_at_s" => self.converged_at_s,
            "goal_at_s" => self.goal_at_s,
            "collisions" => self.collisions.map(|c| c as f64),
            "final_error_m" => self.final_error_m,
            "final_error_true_m" => self.final_error_true_m,
            "mean_localization_error_m" => self.mean_localization_error_m,
            "max_localization_error_m" => self.max_localization_error_m,
            _ => None,
        }
    }
}

/// The columns that mean something for `scenario`.
fn columns_of(scenario: &Scenario) -> Vec<String> {
    let formation = scenario.mode == Mode::Formation;
    let goal = scenario.mode == Mode::Goals || !scenario.waypoints.is_empty();
    COLUMNS
        .iter()
        .filter(|c| match **c {
            "converged_at_s" | "final_error_m" | "final_error_true_m" => formation,
            "goal_at_s" => goal,
            _ => true,
        })
        .map(|c| c.to_string())
        .collect()
}

/// Seeds from `1..100` (inclusive), `7` or `1,5,9`.
///
/// # Errors
/// Not of those forms, or an empty range.
pub fn parse_seeds(text: &str) -> anyhow::Result<Vec<u64>> {
    let text = text.trim();
    let bad = || {
        format!(
            "--seeds {text:?}: give a range 1..100 (both ends included), a seed, or a list 1,5,9"
        )
    };
    if let Some((a, b)) = text.split_once("..") {
        let a: u64 = a.trim().parse().with_context(bad)?;
        let b: u64 = b.trim().trim_start_matches('=').parse().with_context(bad)?;
        if b < a {
            bail!("--seeds {text:?}: the range is empty ({b} < {a})");
        }
        return Ok((a..=b).collect());
    }
    let seeds: Vec<u64> = text
        .split(',')
        .map(|s| s.trim().parse::<u64>())
        .collect::<Result<_, _>>()
        .with_context(bad)?;
    if seeds.is_empty() {
        bail!(bad());
    }
    Ok(seeds)
}

/// `K/N` with 1 ≤ K ≤ N.
///
/// # Errors
/// Not of that form.
pub fn parse_shard(text: &str) -> anyhow::Result<(usize, usize)> {
    let bad = || format!("--shard {text:?}: give K/N with 1 <= K <= N, as 3/8");
    let (k, n) = text.split_once('/').with_context(bad)?;
    let (k, n): (usize, usize) = (
        k.trim().parse().with_context(bad)?,
        n.trim().parse().with_context(bad)?,
    );
    if k == 0 || n == 0 || k > n {
        bail!(bad());
    }
    Ok((k, n))
}

/// Splits `a,b,[c, d],"e,f"` at the commas outside brackets, braces and quotes.
fn split_values(text: &str) -> Vec<String> {
    let (mut out, mut cur, mut depth, mut quote) = (Vec::new(), String::new(), 0i32, None);
    for c in text.chars() {
        match (quote, c) {
            (Some(q), _) if c == q => quote = None,
            (Some(_), _) => {}
            (None, '"' | '\'') => quote = Some(c),
            (None, '[' | '{') => depth += 1,
            (None, ']' | '}') => depth -= 1,
            (None, ',') if depth == 0 => {
                out.push(std::mem::take(&mut cur).trim().to_string());
                continue;
            }
            _ => {}
        }
        cur.push(c);
    }
    out.push(cur.trim().to_string());
    out
}

/// `PATH=V1,V2,...`.
///
/// # Errors
/// No `=`, no path, or an empty value.
pub fn parse_setting(text: &str) -> anyhow::Result<Setting> {
    let (path, values) = text.split_once('=').with_context(|| {
        format!("--set {text:?}: give PATH=V1,V2,..., as protocol.epsilon=0.1,0.2")
    })?;
    let path = path.trim().to_string();
    if path.is_empty() {
        bail!("--set {text:?}: no field before `=`");
    }
    let values = split_values(values);
    if values.iter().any(String::is_empty) {
        bail!("--set {text:?}: an empty value");
    }
    Ok(Setting { path, values })
}

/// One step of a `--set` path.
#[derive(Debug, Clone, PartialEq)]
enum Step {
    Key(String),
    Index(usize),
}

fn parse_path(path: &str) -> anyhow::Result<Vec<Step>> {
    let mut steps = Vec::new();
    for part in path.split('.') {
        let (key, mut rest) = part.split_once('[').map_or((part, ""), |(k, r)| (k, r));
        if key.is_empty() && steps.is_empty() {
            bail!("--set {path}: a path starts with a field name");
        }
        if !key.is_empty() {
            steps.push(Step::Key(key.to_string()));
        }
        while !rest.is_empty() {
            let (index, after) = rest
                .split_once(']')
                .with_context(|| format!("--set {path}: `[` without `]`"))?;
            steps.push(Step::Index(index.trim().parse().with_context(|| {
                format!("--set {path}: [{index}] is not an index")
            })?));
            rest = after.strip_prefix('[').unwrap_or(after);
            if !after.is_empty() && !after.starts_with('[') {
                bail!("--set {path}: unexpected {after:?} after [{index}]");
            }
        }
    }
    Ok(steps)
}

/// A TOML value from `--set` text; a bare word that is not TOML is a string.
fn toml_value(text: &str) -> toml_edit::Value {
    text.parse::<toml_edit::Value>()
        .unwrap_or_else(|_| toml_edit::Value::from(text))
}

/// Sets `path` to `value` in `doc`, creating tables on the way if they are missing.
fn set_in(
    doc: &mut toml_edit::DocumentMut,
    path: &str,
    value: toml_edit::Value,
) -> anyhow::Result<()> {
    use toml_edit::{Item, TableLike};
    let steps = parse_path(path)?;
    let Some((last, walk)) = steps.split_last() else {
        bail!("--set {path}: no field");
    };
    enum At<'a> {
        Item(&'a mut Item),
        Table(&'a mut toml_edit::Table),
        Value(&'a mut toml_edit::Value),
    }
    fn table_like<'a>(at: At<'a>, path: &str) -> anyhow::Result<&'a mut dyn TableLike> {
        Ok(match at {
            At::Item(i) => i
                .as_table_like_mut()
                .with_context(|| format!("--set {path}: not a table on the way"))?,
            At::Table(t) => t,
            At::Value(v) => v
                .as_inline_table_mut()
                .map(|t| t as &mut dyn TableLike)
                .with_context(|| format!("--set {path}: not a table on the way"))?,
        })
    }
    let mut at = At::Table(doc.as_table_mut());
    for step in walk {
        at = match step {
            Step::Key(k) => {
                let t = table_like(at, path)?;
                if t.get(k).is_none() {
                    t.insert(k, Item::Table(toml_edit::Table::new()));
                }
                At::Item(
                    t.get_mut(k)
                        .with_context(|| format!("--set {path}: no {k}"))?,
                )
            }
            Step::Index(i) => {
                let out_of = |n: usize| format!("--set {path}: [{i}] but the list has {n} entries");
                match at {
                    At::Item(Item::ArrayOfTables(a)) => {
                        let n = a.len();
                        At::Table(a.get_mut(*i).with_context(|| out_of(n))?)
                    }
                    At::Item(Item::Value(toml_edit::Value::Array(a)))
                    | At::Value(toml_edit::Value::Array(a)) => {
                        let n = a.len();
                        At::Value(a.get_mut(*i).with_context(|| out_of(n))?)
                    }
                    _ => bail!("--set {path}: [{i}] of something that is not a list"),
                }
            }
        };
    }
    match last {
        Step::Key(k) => {
            let t = table_like(at, path)?;
            match t.get_mut(k) {
                // Keep the line's comment and spacing: only the value changes.
                Some(Item::Value(old)) => {
                    let decor = old.decor().clone();
                    *old = value;
                    *old.decor_mut() = decor;
                }
                _ => {
                    t.insert(k, Item::Value(value));
                }
            }
        }
        Step::Index(i) => match at {
            At::Item(Item::Value(toml_edit::Value::Array(a)))
            | At::Value(toml_edit::Value::Array(a)) => {
                let n = a.len();
                let slot = a
                    .get_mut(*i)
                    .with_context(|| format!("--set {path}: [{i}] but the list has {n} entries"))?;
                *slot = value;
            }
            _ => bail!("--set {path}: [{i}] of something that is not a list of values"),
        },
    }
    Ok(())
}

/// The scenario text with `assignments` (path, value as TOML text) applied.
///
/// # Errors
/// The text is not TOML, or a path does not lead anywhere.
pub fn apply(text: &str, assignments: &[(&str, &str)]) -> anyhow::Result<String> {
    let mut doc: toml_edit::DocumentMut = text.parse().map_err(|e| anyhow::anyhow!("{e}"))?;
    for (path, value) in assignments {
        set_in(&mut doc, path, toml_value(value))?;
    }
    Ok(doc.to_string())
}

fn fnv1a(text: &str) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in text.bytes() {
        h ^= b as u64;
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    format!("{h:016x}")
}

/// Every combination of the settings' values, in order (the last setting varies fastest).
fn combinations(sets: &[Setting]) -> Vec<Vec<String>> {
    sets.iter().fold(vec![Vec::new()], |acc, s| {
        acc.iter()
            .flat_map(|prefix| {
                s.values.iter().map(move |v| {
                    let mut c = prefix.clone();
                    c.push(v.clone());
                    c
                })
            })
            .collect()
    })
}

/// One job: the scenario with the combination's values, run with the seed, measured.
fn run_job(text: &str, plan: &Plan, job: usize, values: &[String], seed: u64) -> Row {
    let mut row = Row {
        job,
        values: values.to_vec(),
        seed,
        outcome: "failed".into(),
        duration_s: None,
        converged_at_s: None,
        goal_at_s: None,
        collisions: None,
        final_error_m: None,
        final_error_true_m: None,
        mean_localization_error_m: None,
        max_localization_error_m: None,
        error: None,
    };
    let result = (|| -> anyhow::Result<Simulation> {
        let assignments: Vec<(&str, &str)> = plan
            .sets
            .iter()
            .zip(values)
            .map(|(s, v)| (s.path.as_str(), v.as_str()))
            .collect();
        let text = apply(text, &assignments)?;
        let described = assignments
            .iter()
            .map(|(p, v)| format!("{p}={v}"))
            .collect::<Vec<_>>()
            .join(" ");
        let scenario = Scenario::parse(&text)
            .with_context(|| format!("in scenario {} with --set {described}", plan.file))?;
        let mut sim = Simulation::new(scenario, seed)?;
        sim.run(|_| {});
        Ok(sim)
    })();
    let sim = match result {
        Ok(sim) => sim,
        Err(e) => {
            row.error = Some(format!("{e:#}"));
            return row;
        }
    };
    let m = &sim.metrics;
    let last = m.series.last();
    let formation = sim.scenario.mode == Mode::Formation;
    let from = m.formations.last().map_or(0.0, |f| f.0);
    row.converged_at_s = formation
        .then(|| m.converged_at(sim.scenario.stop.converged_m, from))
        .flatten();
    row.goal_at_s = m.series.iter().find(|s| s.at_goal).map(|s| s.t);
    let reached = last.is_some_and(|s| s.at_goal);
    row.outcome = if reached {
        "reached goal"
    } else if row.converged_at_s.is_some() {
        "converged"
    } else {
        "timed out"
    }
    .into();
    row.duration_s = Some(m.duration_s);
    row.collisions = Some(m.collisions);
    row.final_error_m = last.and_then(|s| s.error_bar);
    row.final_error_true_m = last.and_then(|s| s.error_true);
    let errors: Vec<f64> = m
        .trajectories
        .iter()
        .map(|r| (r.estimate.0 - r.truth.0).hypot(r.estimate.1 - r.truth.1))
        .collect();
    if !errors.is_empty() {
        row.mean_localization_error_m = Some(errors.iter().sum::<f64>() / errors.len() as f64);
        row.max_localization_error_m = errors.iter().copied().reduce(f64::max);
    }
    row
}

/// Median, quartiles, extremes and worst seed of one column over some rows.
fn stats(rows: &[&Row], column: &str) -> Value {
    let mut v: Vec<(f64, u64)> = rows
        .iter()
        .filter_map(|r| {
            r.column(column)
                .filter(|x| x.is_finite())
                .map(|x| (x, r.seed))
        })
        .collect();
    let missing = rows.len() - v.len();
    if v.is_empty() {
        return json!({ "runs": 0, "missing": missing });
    }
    v.sort_by(|a, b| a.0.total_cmp(&b.0));
    let q = |p: f64| {
        // Linear interpolation between order statistics (type 7, as numpy and R's default).
        let h = p * (v.len() - 1) as f64;
        let (lo, hi) = (h.floor() as usize, h.ceil() as usize);
        v[lo].0 + (h - lo as f64) * (v[hi].0 - v[lo].0)
    };
    let r = |x: f64| (x * 1e4).round() / 1e4;
    // A run that never reached a time (never converged) is worse than any that did.
    let never = rows
        .iter()
        .find(|r| r.column(column).is_none() && r.error.is_none());
    let worst = match never {
        Some(r) if column.ends_with("_at_s") => Some(r.seed),
        // All alike: no run is the worst.
        _ if v[0].0 == v[v.len() - 1].0 => None,
        _ => Some(v[v.len() - 1].1),
    };
    json!({
        "runs": v.len(),
        "missing": missing,
        "median": r(q(0.5)),
        "p25": r(q(0.25)),
        "p75": r(q(0.75)),
        "min": r(v[0].0),
        "max": r(v[v.len() - 1].0),
        "worst_seed": worst,
    })
}

fn label(plan: &Plan, values: &[String]) -> String {
    if plan.sets.is_empty() {
        return "all".into();
    }
    plan.sets
        .iter()
        .zip(values)
        .map(|(s, v)| format!("{}={v}", s.path))
        .collect::<Vec<_>>()
        .join(" ")
}

/// The summary of `rows`: per combination, outcome counts and every column's statistics.
pub fn summary(plan: &Plan, rows: &[Row]) -> Value {
    let mut groups = Vec::new();
    for values in combinations(&plan.sets) {
        let of: Vec<&Row> = rows.iter().filter(|r| r.values == values).collect();
        let mut outcomes = BTreeMap::new();
        for r in &of {
            *outcomes.entry(r.outcome.clone()).or_insert(0usize) += 1;
        }
        let columns: serde_json::Map<String, Value> = plan
            .columns
            .iter()
            .map(|c| (c.to_string(), stats(&of, c)))
            .collect();
        let failed: Vec<Value> = of
            .iter()
            .filter_map(|r| {
                r.error
                    .as_ref()
                    .map(|e| json!({ "seed": r.seed, "error": e }))
            })
            .collect();
        groups.push(json!({
            "combination": label(plan, &values),
            "values": plan.sets.iter().zip(&values).map(|(s, v)| (s.path.clone(), json!(v))).collect::<serde_json::Map<_, _>>(),
            "runs": of.len(),
            "outcomes": outcomes,
            "columns": columns,
            "failed": failed,
        }));
    }
    json!({
        "scenario": plan.scenario,
        "seeds": plan.seeds.len(),
        "jobs": plan.jobs,
        "runs": rows.len(),
        "statistics": "median; p25 and p75 (linear interpolation); min and max; worst_seed: the seed of the largest value (for *_at_s, of a run that never reached the time), null when every run is alike",
        "combinations": groups,
    })
}

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

fn write_csv(plan: &Plan, rows: &[Row], path: &Path) -> anyhow::Result<()> {
    let mut out = std::io::BufWriter::new(
        std::fs::File::create(path).with_context(|| format!("cannot create {}", path.display()))?,
    );
    let mut header: Vec<String> = plan.sets.iter().map(|s| csv_field(&s.path)).collect();
    header.extend(["seed", "outcome"].map(String::from));
    header.extend(plan.columns.iter().cloned());
    header.push("error".into());
    writeln!(out, "{}", header.join(","))?;
    for r in rows {
        let mut f: Vec<String> = r.values.iter().map(|v| csv_field(v)).collect();
        f.push(r.seed.to_string());
        f.push(r.outcome.clone());
        for c in &plan.columns {
            f.push(r.column(c).map_or(String::new(), |v| {
                if c == "collisions" {
                    format!("{v}")
                } else {
                    format!("{v:.4}")
                }
            }));
        }
        f.push(csv_field(r.error.as_deref().unwrap_or("")));
        writeln!(out, "{}", f.join(","))?;
    }
    out.flush()?;
    Ok(())
}

/// A box plot of one column, a box per combination (whiskers at the extremes, every run a dot).
fn box_plot(plan: &Plan, rows: &[Row], column: &str, path: &Path) -> anyhow::Result<()> {
    use plotters::prelude::*;
    let err = |e: &dyn std::fmt::Display| anyhow::anyhow!("plot: {e}");
    let combos = combinations(&plan.sets);
    let groups: Vec<Vec<f64>> = combos
        .iter()
        .map(|values| {
            let mut v: Vec<f64> = rows
                .iter()
                .filter(|r| &r.values == values)
                .filter_map(|r| r.column(column).filter(|x| x.is_finite()))
                .collect();
            v.sort_by(f64::total_cmp);
            v
        })
        .collect();
    let all: Vec<f64> = groups.iter().flatten().copied().collect();
    if all.is_empty() {
        return Ok(());
    }
    let (lo, hi) = all
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
            (a.min(x), b.max(x))
        });
    let pad = ((hi - lo) * 0.08).max(1e-3 * hi.abs().max(1.0));
    let root = SVGBackend::new(path, (200 + 140 * combos.len() as u32, 420)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    // Each box is labelled by its values; the axis names the fields.
    let names: Vec<String> = combos.iter().map(|v| v.join(", ")).collect();
    let fields = plan
        .sets
        .iter()
        .map(|s| s.path.as_str())
        .collect::<Vec<_>>()
        .join(", ");
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!(
                "{}: {column} over {} seeds",
                plan.scenario,
                plan.seeds.len()
            ),
            ("sans-serif", 18),
        )
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(-0.5f64..(combos.len() as f64 - 0.5), (lo - pad)..(hi + pad))
        .map_err(|e| err(&e))?;
    chart
        .configure_mesh()
        .x_labels(combos.len().max(1))
        .x_label_formatter(&|x| {
            let k = x.round();
            if (x - k).abs() < 1e-6 && k >= 0.0 {
                names.get(k as usize).cloned().unwrap_or_default()
            } else {
                String::new()
            }
        })
        .x_desc(fields)
        .y_desc(column)
        .light_line_style(WHITE.mix(0.0))
        .draw()
        .map_err(|e| err(&e))?;
    let blue = RGBColor(31, 119, 180);
    for (k, v) in groups.iter().enumerate() {
        if v.is_empty() {
            continue;
        }
        let q = |p: f64| {
            let h = p * (v.len() - 1) as f64;
            let (a, b) = (h.floor() as usize, h.ceil() as usize);
            v[a] + (h - a as f64) * (v[b] - v[a])
        };
        let x = k as f64;
        let (w, m) = (0.25, q(0.5));
        chart
            .draw_series([Rectangle::new(
                [(x - w, q(0.25)), (x + w, q(0.75))],
                blue.mix(0.25).filled(),
            )])
            .map_err(|e| err(&e))?;
        chart
            .draw_series([Rectangle::new(
                [(x - w, q(0.25)), (x + w, q(0.75))],
                blue.stroke_width(1),
            )])
            .map_err(|e| err(&e))?;
        let (min, max) = (v[0], v[v.len() - 1]);
        chart
            .draw_series([
                PathElement::new(vec![(x - w, m), (x + w, m)], blue.stroke_width(3)),
                PathElement::new(vec![(x, min), (x, q(0.25))], blue.stroke_width(1)),
                PathElement::new(vec![(x, q(0.75)), (x, max)], blue.stroke_width(1)),
                PathElement::new(
                    vec![(x - w / 2.0, min), (x + w / 2.0, min)],
                    blue.stroke_width(1),
                ),
                PathElement::new(
                    vec![(x - w / 2.0, max), (x + w / 2.0, max)],
                    blue.stroke_width(1),
                ),
            ])
            .map_err(|e| err(&e))?;
        chart
            .draw_series(v.iter().enumerate().map(|(i, &y)| {
                // Spread the dots sideways a little, by rank, so equal values stay visible.
                let dx = ((i as f64 * 0.618_034).fract() - 0.5) * w;
                Circle::new((x + dx, y), 2, BLACK.mix(0.5).filled())
            }))
            .map_err(|e| err(&e))?;
    }
    root.present().map_err(|e| err(&e))?;
    Ok(())
}

fn write_all(plan: &Plan, rows: &[Row], dir: &Path) -> anyhow::Result<Value> {
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    std::fs::write(
        dir.join("sweep.json"),
        serde_json::to_string_pretty(plan)? + "\n",
    )?;
    std::fs::write(
        dir.join("runs.json"),
        serde_json::to_string_pretty(rows)? + "\n",
    )?;
    write_csv(plan, rows, &dir.join("runs.csv"))?;
    let summary = summary(plan, rows);
    std::fs::write(
        dir.join("summary.json"),
        serde_json::to_string_pretty(&summary)? + "\n",
    )?;
    for c in &plan.columns {
        box_plot(plan, rows, c, &dir.join(format!("box_{c}.svg")))?;
    }
    Ok(summary)
}

/// The summary as a table: a row per column, a cell per combination.
fn print_summary(title: &str, plan: &Plan, summary: &Value) {
    println!("{title}");
    let groups = summary["combinations"]
        .as_array()
        .cloned()
        .unwrap_or_default();
    let mut table: Vec<Vec<String>> = vec![
        std::iter::once(String::new())
            .chain(
                groups
                    .iter()
                    .map(|g| g["combination"].as_str().unwrap_or("").to_string()),
            )
            .collect(),
    ];
    table.push(
        std::iter::once("outcomes".to_string())
            .chain(groups.iter().map(|g| {
                g["outcomes"]
                    .as_object()
                    .map(|o| {
                        o.iter()
                            .map(|(k, v)| format!("{v} {k}"))
                            .collect::<Vec<_>>()
                            .join(", ")
                    })
                    .unwrap_or_default()
            }))
            .collect(),
    );
    for c in &plan.columns {
        let c = c.as_str();
        table.push(
            std::iter::once(c.to_string())
                .chain(groups.iter().map(|g| {
                    let s = &g["columns"][c];
                    let missing = s["missing"].as_u64().unwrap_or(0);
                    if s["runs"].as_u64().unwrap_or(0) == 0 {
                        return if missing > 0 {
                            format!("never ({missing} runs)")
                        } else {
                            "-".into()
                        };
                    }
                    let f = |k: &str| {
                        let v = s[k].as_f64().unwrap_or(f64::NAN);
                        if c == "collisions" {
                            format!("{v}")
                        } else {
                            format!("{v:.3}")
                        }
                    };
                    let gap = if missing > 0 {
                        format!(", {missing} never")
                    } else {
                        String::new()
                    };
                    let worst = s["worst_seed"]
                        .as_u64()
                        .map_or(String::new(), |w| format!(" worst seed {w}"));
                    format!("{} ({}..{}){worst}{gap}", f("median"), f("min"), f("max"))
                }))
                .collect(),
        );
    }
    let widths: Vec<usize> = (0..table[0].len())
        .map(|k| {
            table
                .iter()
                .map(|r| r[k].chars().count())
                .max()
                .unwrap_or(0)
        })
        .collect();
    for row in &table {
        let cells: Vec<String> = row
            .iter()
            .zip(&widths)
            .map(|(c, w)| format!("{c:<w$}"))
            .collect();
        println!("  {}", cells.join("  ").trim_end());
    }
    println!("  (median (min..max) over the seeds, and the seed of the worst run)");
}

fn run_sweep(args: &Args, file: &Path) -> anyhow::Result<()> {
    let text = std::fs::read_to_string(file)
        .with_context(|| format!("cannot read scenario {}", file.display()))?;
    let base = Scenario::parse(&text).with_context(|| format!("in scenario {}", file.display()))?;
    let seeds = parse_seeds(&args.seeds)?;
    let sets: Vec<Setting> = args
        .sets
        .iter()
        .map(|s| parse_setting(s))
        .collect::<Result<_, _>>()?;
    let shard = args.shard.as_deref().map(parse_shard).transpose()?;
    let combos = combinations(&sets);
    let plan = Plan {
        scenario: base.name.clone(),
        file: file.display().to_string(),
        text_hash: fnv1a(&text),
        seeds: seeds.clone(),
        sets,
        jobs: combos.len() * seeds.len(),
        shard,
        columns: columns_of(&base),
    };
    // Every combination's document is checked once before anything runs: a bad --set fails
    // at once, not as every row's error.
    for values in &combos {
        let assignments: Vec<(&str, &str)> = plan
            .sets
            .iter()
            .zip(values)
            .map(|(s, v)| (s.path.as_str(), v.as_str()))
            .collect();
        let changed = apply(&text, &assignments)?;
        let described = assignments
            .iter()
            .map(|(p, v)| format!("{p}={v}"))
            .collect::<Vec<_>>()
            .join(" ");
        Scenario::parse(&changed)
            .with_context(|| format!("in scenario {} with --set {described}", file.display()))?;
    }
    let jobs: Vec<(usize, &Vec<String>, u64)> = combos
        .iter()
        .flat_map(|v| seeds.iter().map(move |&s| (v, s)))
        .enumerate()
        .map(|(j, (v, s))| (j, v, s))
        .filter(|(j, _, _)| shard.is_none_or(|(k, n)| j % n == k - 1))
        .collect();
    let dir = args.out.clone().unwrap_or_else(|| {
        let mut d = PathBuf::from("out").join("sweep").join(&plan.scenario);
        if let Some((k, n)) = shard {
            d = d.join(format!("shard-{k}-of-{n}"));
        }
        d
    });
    let bar = if args.quiet {
        indicatif::ProgressBar::hidden()
    } else {
        let bar = indicatif::ProgressBar::new(jobs.len() as u64);
        bar.set_style(
            indicatif::ProgressStyle::with_template(
                "{prefix:>18} [{bar:40}] {pos}/{len} runs {elapsed_precise} (eta {eta}) {msg}",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
            .progress_chars("=> "),
        );
        bar.set_prefix(plan.scenario.clone());
        bar
    };
    let failed = AtomicUsize::new(0);
    let mut rows: Vec<Row> = jobs
        .par_iter()
        .map(|&(j, values, seed)| {
            let row = run_job(&text, &plan, j, values, seed);
            if row.error.is_some() {
                let n = failed.fetch_add(1, Ordering::Relaxed) + 1;
                bar.set_message(format!("{n} failed"));
            }
            bar.inc(1);
            row
        })
        .collect();
    bar.finish_and_clear();
    rows.sort_by_key(|r| r.job);
    let summary = write_all(&plan, &rows, &dir)?;
    let part = shard.map_or(String::new(), |(k, n)| format!(", shard {k} of {n}"));
    print_summary(
        &format!(
            "{} over {} seeds, {} runs{part} → {}",
            plan.scenario,
            seeds.len(),
            rows.len(),
            dir.display()
        ),
        &plan,
        &summary,
    );
    Ok(())
}

/// Joins the folders of a sharded sweep.
fn merge(args: &Args) -> anyhow::Result<()> {
    let mut plan: Option<Plan> = None;
    let mut rows: Vec<Row> = Vec::new();
    let mut shards = Vec::new();
    for dir in &args.merge {
        let read = |name: &str| {
            let p = dir.join(name);
            std::fs::read_to_string(&p).with_context(|| format!("cannot read {}", p.display()))
        };
        let this: Plan = serde_json::from_str(&read("sweep.json")?)
            .with_context(|| format!("{}/sweep.json is not a sweep's", dir.display()))?;
        let part: Vec<Row> = serde_json::from_str(&read("runs.json")?)
            .with_context(|| format!("{}/runs.json is not a sweep's", dir.display()))?;
        if let Some(p) = &plan {
            let same = |a: &Plan, b: &Plan| {
                (&a.scenario, &a.text_hash, &a.seeds, &a.sets, a.jobs)
                    == (&b.scenario, &b.text_hash, &b.seeds, &b.sets, b.jobs)
            };
            if !same(p, &this) {
                bail!(
                    "{} is a different sweep from {} (scenario, its text, seeds or --set differ)",
                    dir.display(),
                    args.merge[0].display()
                );
            }
        }
        shards.push(this.shard);
        plan.get_or_insert(this);
        rows.extend(part);
    }
    let mut plan = plan.context("--merge needs at least one folder")?;
    rows.sort_by_key(|r| r.job);
    if let Some(w) = rows.windows(2).find(|w| w[0].job == w[1].job) {
        bail!(
            "job {} (seed {}) is in more than one folder",
            w[0].job,
            w[0].seed
        );
    }
    let have: std::collections::BTreeSet<usize> = rows.iter().map(|r| r.job).collect();
    let missing: Vec<usize> = (0..plan.jobs).filter(|j| !have.contains(j)).collect();
    if !missing.is_empty() {
        let n = shards.iter().flatten().map(|s| s.1).next();
        let shard_of =
            |j: usize| n.map_or(String::new(), |n| format!(" (shard {}/{n})", j % n + 1));
        bail!(
            "{} of {} jobs are missing, the first job {}{}: merge every shard's folder",
            missing.len(),
            plan.jobs,
            missing[0],
            shard_of(missing[0])
        );
    }
    plan.shard = None;
    let dir = args.out.clone().unwrap_or_else(|| {
        let first = &args.merge[0];
        let name = first
            .file_name()
            .map_or("sweep".into(), |n| n.to_string_lossy().to_string());
        first.with_file_name(format!("{name}-merged"))
    });
    let summary = write_all(&plan, &rows, &dir)?;
    print_summary(
        &format!(
            "{} over {} seeds, {} runs from {} folders → {}",
            plan.scenario,
            plan.seeds.len(),
            rows.len(),
            args.merge.len(),
            dir.display()
        ),
        &plan,
        &summary,
    );
    Ok(())
}

/// `host-sim sweep`.
///
/// # Errors
/// A bad scenario, seeds, `--set` or shard; folders that are not one sweep's shards; outputs
/// that cannot be written.
pub fn run(args: &Args) -> anyhow::Result<()> {
    match &args.scenario {
        Some(file) => run_sweep(args, file),
        None => merge(args),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seeds_shards_and_settings_parse() {
        assert_eq!(parse_seeds("1..4").unwrap(), vec![1, 2, 3, 4]);
        assert_eq!(parse_seeds("7").unwrap(), vec![7]);
        assert_eq!(parse_seeds("1, 5,9").unwrap(), vec![1, 5, 9]);
        assert!(parse_seeds("5..1").is_err());
        assert!(parse_seeds("a..b").is_err());
        assert_eq!(parse_shard("3/8").unwrap(), (3, 8));
        for bad in ["0/4", "5/4", "4", "a/b"] {
            assert!(parse_shard(bad).is_err(), "{bad}");
        }
        let s = parse_setting("robots[0].approach=[{x=1,y=2}],[]").unwrap();
        assert_eq!(s.path, "robots[0].approach");
        assert_eq!(s.values, vec!["[{x=1,y=2}]", "[]"]);
        assert_eq!(
            parse_setting("protocol.epsilon=0.1, 0.2").unwrap().values,
            vec!["0.1", "0.2"]
        );
        assert!(parse_setting("epsilon").is_err());
    }

    const TEXT: &str = "name = \"t\" # the name\nduration_s = 10\n\n[protocol]\nepsilon = 0.4 # gain\n\n[[robots]]\nname = \"A\"\nstart = { x = 1.0, y = 2.0 }\n\n[[robots]]\nname = \"B\"\n";

    #[test]
    fn set_changes_values_in_place_and_keeps_the_lines() {
        let out = apply(
            TEXT,
            &[
                ("protocol.epsilon", "0.1"),
                ("robots[1].name", "C"),
                ("robots[0].start.x", "-3.5"),
            ],
        )
        .unwrap();
        let lines: Vec<&str> = out.lines().collect();
        assert_eq!(lines.len(), TEXT.lines().count(), "{out}");
        assert_eq!(lines[4], "epsilon = 0.1 # gain");
        assert_eq!(lines[8], "start = { x = -3.5, y = 2.0 }");
        assert_eq!(lines[11], "name = \"C\"");
        // Missing tables are made.
        let out = apply(TEXT, &[("radio.loss", "0.2")]).unwrap();
        assert!(out.contains("[radio]\nloss = 0.2"), "{out}");
        for bad in ["robots[5].name", "name.x", "robots.name[0]", "protocol[0]"] {
            assert!(apply(TEXT, &[(bad, "1")]).is_err(), "{bad}");
        }
    }

    #[test]
    fn statistics_are_the_usual_quantiles_and_the_worst_seed_is_the_largest() {
        let row = |seed: u64, t: Option<f64>, e: f64| Row {
            job: seed as usize,
            values: vec![],
            seed,
            outcome: "x".into(),
            duration_s: Some(1.0),
            converged_at_s: t,
            goal_at_s: None,
            collisions: Some(0),
            final_error_m: Some(e),
            final_error_true_m: None,
            mean_localization_error_m: None,
            max_localization_error_m: None,
            error: None,
        };
        let rows = [
            row(1, Some(3.0), 0.1),
            row(2, Some(1.0), 0.4),
            row(3, None, 0.2),
            row(4, Some(2.0), 0.3),
        ];
        let refs: Vec<&Row> = rows.iter().collect();
        let e = stats(&refs, "final_error_m");
        assert_eq!(
            (e["median"].as_f64(), e["worst_seed"].as_u64()),
            (Some(0.25), Some(2))
        );
        assert_eq!(
            (e["p25"].as_f64(), e["p75"].as_f64()),
            (Some(0.175), Some(0.325))
        );
        let t = stats(&refs, "converged_at_s");
        assert_eq!(
            (t["runs"].as_u64(), t["missing"].as_u64()),
            (Some(3), Some(1))
        );
        assert_eq!(
            t["worst_seed"].as_u64(),
            Some(3),
            "the run that never converged"
        );
    }

    #[test]
    fn combinations_are_the_grid_in_order() {
        let s = |p: &str, v: &[&str]| Setting {
            path: p.into(),
            values: v.iter().map(|x| x.to_string()).collect(),
        };
        let c = combinations(&[s("a", &["1", "2"]), s("b", &["x", "y", "z"])]);
        assert_eq!(c.len(), 6);
        assert_eq!(c[0], vec!["1", "x"]);
        assert_eq!(c[5], vec!["2", "z"]);
        assert_eq!(combinations(&[]), vec![Vec::<String>::new()]);
    }
}
