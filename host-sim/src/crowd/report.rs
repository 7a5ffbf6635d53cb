//! The crowd benchmark's figures: the JSON file, the table, the targets checked against
//! the figures, and the README's section generated from them.

use crate::readme::Section;
use std::path::Path;

use anyhow::Context;
use serde::{Deserialize, Serialize};

use super::Scene;
use super::measure::{Course, Figures};

/// One scene's figures, both runners.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SceneFigures {
    /// The scenario's name.
    pub scene: String,
    /// Its file.
    pub file: String,
    /// FNV-1a 64 of the file's text when measured.
    pub digest: String,
    /// The seed.
    pub seed: u64,
    /// Robots.
    pub robots: usize,
    /// Teams (radio channels).
    pub teams: usize,
    /// Robots with a laser.
    pub lasers: usize,
    /// The radio: "heartbeats", "N % loss" or "off".
    pub radio: String,
    /// Independent loss probability of a frame.
    pub radio_loss: f64,
    /// The bodies, as "count × radius m, top speed m/s".
    pub bodies: String,
    /// hetform: the firmware in the simulator.
    pub hetform: Figures,
    /// The ORCA peer.
    pub orca: Figures,
}

impl SceneFigures {
    /// The figures of `scene` run with `seed` on `course`.
    pub fn new(scene: &Scene, seed: u64, course: &Course, hetform: Figures, orca: Figures) -> Self {
        let s = &scene.scenario;
        let mut teams: Vec<usize> = s.robots.iter().map(|r| r.team).collect();
        teams.sort_unstable();
        teams.dedup();
        let mut kinds: Vec<((i64, i64), usize)> = Vec::new();
        for (&r, &v) in course.radius.iter().zip(&course.max_speed) {
            let key = ((r * 1000.0).round() as i64, (v * 1000.0).round() as i64);
            match kinds.iter_mut().find(|k| k.0 == key) {
                Some(k) => k.1 += 1,
                None => kinds.push((key, 1)),
            }
        }
        let bodies = kinds
            .iter()
            .map(|((r, v), n)| {
                format!(
                    "{n} × {:.2} m, {:.2} m/s",
                    *r as f64 / 1000.0,
                    *v as f64 / 1000.0
                )
            })
            .collect::<Vec<_>>()
            .join(" + ");
        let loss = s.radio.loss;
        let radio = if loss >= 1.0 {
            "off".to_string()
        } else if loss > 0.0 || s.radio.burst_enter > 0.0 {
            format!("{:.0} % loss", loss * 100.0)
        } else {
            "heartbeats".to_string()
        };
        Self {
            scene: s.name.clone(),
            file: scene.file.clone(),
            digest: scene.digest.clone(),
            seed,
            robots: course.len(),
            teams: teams.len(),
            lasers: s
                .robots
                .iter()
                .filter(|r| r.laser.is_some())
                .map(|r| r.count)
                .sum(),
            radio,
            radio_loss: loss,
            bodies,
            hetform,
            orca,
        }
    }

    /// The radio is off: every frame lost.
    pub fn radio_off(&self) -> bool {
        self.radio_loss >= 1.0
    }
}

/// The whole suite's figures: what `host-sim crowd` writes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Suite {
    /// What wrote it.
    pub written_by: String,
    /// How the columns are measured.
    pub rules: String,
    /// Every scene, in the order run.
    pub scenes: Vec<SceneFigures>,
}

const RULES: &str = "arrived: centre within the body's radius of its goal (RVO2's reachedGoal); \
all arrived: when every robot is so at once (the run stops then); path ratio: distance \
travelled over the straight line, robots that arrived; min separation: smallest gap between two \
robots' surfaces at any control step (negative: overlap); collisions: contacts the simulated \
world stopped (hetform), overlaps: pairs that interpenetrated (ORCA, which has no physics), each \
counted once as it began; freezes: hetform's Controller's own reports (stalls it escapes, and \
giving up on a target), ORCA's by the avoider's progress rule applied from outside (no 0.1 m gain \
within 30 s); at the end: still frozen when the run ended";

impl Suite {
    /// The figures of these scenes.
    pub fn new(scenes: Vec<SceneFigures>) -> Self {
        Self {
            written_by: format!("host-sim crowd {}", env!("CARGO_PKG_VERSION")),
            rules: RULES.to_string(),
            scenes,
        }
    }

    /// Reads a figures file.
    ///
    /// # Errors
    /// It cannot be read or is not a figures file.
    pub fn load(path: &Path) -> anyhow::Result<Self> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("cannot read figures {}", path.display()))?;
        serde_json::from_str(&text)
            .with_context(|| format!("{} is not a crowd figures file", path.display()))
    }

    /// Writes the figures.
    ///
    /// # Errors
    /// The file cannot be written.
    pub fn write(&self, path: &Path) -> anyhow::Result<()> {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir)?;
        }
        let text = serde_json::to_string_pretty(self)? + "\n";
        std::fs::write(path, text).with_context(|| format!("cannot write {}", path.display()))
    }
}

fn opt(v: Option<f64>, digits: usize) -> String {
    v.map_or("–".into(), |v| format!("{v:.digits$}"))
}

fn gap(v: Option<f64>) -> String {
    v.map_or(format!("> {:.1}", crate::sim::metrics::GAP_REACH_M), |v| {
        format!("{v:.3}")
    })
}

/// hetform's time until all arrived over ORCA's, where both arrived.
pub fn time_ratio(s: &SceneFigures) -> Option<f64> {
    match (s.hetform.all_arrived_s, s.orca.all_arrived_s) {
        (Some(h), Some(o)) if o > 0.0 => Some(h / o),
        _ => None,
    }
}

fn row(s: &SceneFigures, runner: &str, f: &Figures, first: bool) -> String {
    let arrived = if f.arrived == f.robots {
        f.arrived.to_string()
    } else {
        format!("{} of {}", f.arrived, f.robots)
    };
    let mut all = opt(f.all_arrived_s, 1);
    if first && let Some(r) = time_ratio(s) {
        all = format!("{all} ({r:.2}× ORCA)");
    }
    let contacts = match f.collisions {
        Some(c) => format!("{c} collisions"),
        None => format!("{} overlaps", f.overlaps),
    };
    let freezes = format!("{} ({})", f.freeze_events(), f.frozen_at_end());
    let (scene, robots, radio) = if first {
        (
            s.scene.as_str(),
            s.robots.to_string(),
            if s.teams > 1 {
                format!("{}, {} teams", s.radio, s.teams)
            } else {
                s.radio.clone()
            },
        )
    } else {
        ("", String::new(), String::new())
    };
    format!(
        "| {scene} | {robots} | {radio} | {runner} | {arrived} | {all} | {} / {} | {} | {contacts} | {freezes} |",
        opt(f.path_ratio_mean, 2),
        opt(f.path_ratio_max, 2),
        gap(f.min_separation_m),
    )
}

/// The table: one pair of rows a scene, hetform above ORCA.
pub fn table(suite: &Suite) -> String {
    let mut lines = vec![
        "| scene | robots | radio | runner | arrived | all arrived (s) | path ratio mean / max | min separation (m) | contacts | freezes (at the end) |".to_string(),
        "| --- | ---: | --- | --- | ---: | ---: | ---: | ---: | ---: | ---: |".to_string(),
    ];
    for s in &suite.scenes {
        lines.push(row(s, "hetform", &s.hetform, true));
        lines.push(row(s, "ORCA", &s.orca, false));
    }
    lines.join("\n")
}

fn verdict(name: &str, misses: &[String]) -> String {
    if misses.is_empty() {
        format!("- {name}: met")
    } else {
        format!("- {name}: missed ({})", misses.join("; "))
    }
}

/// The targets, each met or missed by the figures, with the scenes that miss.
pub fn targets(suite: &Suite) -> Vec<String> {
    let each = |f: &dyn Fn(&SceneFigures) -> Option<String>| -> Vec<String> {
        suite.scenes.iter().filter_map(f).collect()
    };
    let mut out = vec![verdict(
        "hetform: every robot reaches its goal",
        &each(&|s| {
            (s.hetform.arrived < s.robots)
                .then(|| format!("{} {} of {}", s.scene, s.hetform.arrived, s.robots))
        }),
    )];
    out.push(verdict(
        "hetform: 0 collisions",
        &each(&|s| {
            let c = s.hetform.contacts();
            (c > 0).then(|| format!("{} {c}", s.scene))
        }),
    ));
    out.push(verdict(
        "hetform: min separation ≥ 0",
        &each(&|s| {
            s.hetform
                .min_separation_m
                .filter(|&g| g < 0.0)
                .map(|g| format!("{} {g:.3} m", s.scene))
        }),
    ));
    out.push(verdict(
        "hetform: 0 permanent freezes",
        &each(&|s| {
            let n = s.hetform.frozen_at_end();
            (n > 0).then(|| format!("{} {n}", s.scene))
        }),
    ));
    out.push(verdict(
        "radio off: 100 % arrive up to 24 robots, ≥ 95 % up to 64",
        &each(&|s| {
            let need = match s.robots {
                _ if !s.radio_off() => return None,
                0..=24 => 1.0,
                25..=64 => 0.95,
                _ => return None,
            };
            let share = s.hetform.arrived as f64 / s.robots as f64;
            (share < need).then(|| format!("{} {:.0} %", s.scene, share * 100.0))
        }),
    ));
    // A scene where ORCA did not finish has no time to compare with: said as such, not met.
    let uncompared =
        each(&|s| (!s.radio_off() && s.orca.all_arrived_s.is_none()).then(|| s.scene.clone()));
    let mut pace = verdict(
        "with heartbeats: all arrived within 1.25 × ORCA's time",
        &each(&|s| {
            if s.radio_off() {
                return None;
            }
            match (time_ratio(s), s.orca.all_arrived_s, s.hetform.all_arrived_s) {
                (Some(r), _, _) if r > 1.25 => Some(format!("{} {r:.2}×", s.scene)),
                (None, Some(_), None) => Some(format!("{} hetform did not finish", s.scene)),
                _ => None,
            }
        }),
    );
    if !uncompared.is_empty() {
        pace.push_str(&format!(
            "; not compared where ORCA did not finish: {}",
            uncompared.join(", ")
        ));
    }
    out.push(pace);
    out.push(verdict(
        "with heartbeats: mean path ratio ≤ 1.15",
        &each(&|s| {
            s.hetform
                .path_ratio_mean
                .filter(|&r| !s.radio_off() && r > 1.15)
                .map(|r| format!("{} {r:.2}", s.scene))
        }),
    ));
    let deadlocks = each(&|s| {
        (s.orca.arrived < s.robots).then(|| {
            format!(
                "{} ({} of {} arrived, {} stalled at the end)",
                s.scene, s.orca.arrived, s.robots, s.orca.permanent_stalls
            )
        })
    });
    let overlaps =
        each(&|s| (s.orca.overlaps > 0).then(|| format!("{} {}", s.scene, s.orca.overlaps)));
    out.push(format!(
        "- ORCA does not finish: {}",
        if deadlocks.is_empty() {
            "none".into()
        } else {
            deadlocks.join("; ")
        }
    ));
    out.push(format!(
        "- ORCA overlaps: {}",
        if overlaps.is_empty() {
            "none".into()
        } else {
            overlaps.join("; ")
        }
    ));
    out
}

/// The README's generated section of the crowd figures.
pub const README: Section = Section {
    begin: "<!-- crowd:begin: generated from host-sim/expected/crowd.json by `host-sim crowd --from host-sim/expected/crowd.json --readme README.md`; do not edit -->",
    end: "<!-- crowd:end -->",
};

/// The body of the README's section: the table and the targets.
pub fn readme_body(suite: &Suite) -> String {
    let mut s = table(suite);
    s.push_str("\n\nAgainst the targets:\n\n");
    for line in targets(suite) {
        s.push_str(&line);
        s.push('\n');
    }
    s
}
