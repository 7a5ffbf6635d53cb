//! `host-sim crowd`: the crowd benchmark. Every scene of a suite (scenario files with
//! `mode = "goals"`) runs twice on the same course, in one run: hetform (the real firmware in
//! the simulator, as `host-sim run` runs it) and an ORCA peer ([`peer`]). One [`measure`] rule
//! gives both sides' figures; [`report`] prints the table, writes the figures (JSON) and the
//! README's section from them; [`plot`] draws each scene's trajectories and arrival times.
//!
//! Everything a scene is made of (bodies, radii, speeds, goals, obstacles, radio, duration,
//! control rate) comes from its file: the suite runs as well on scenes that are not in the
//! repository.

pub mod measure;
pub mod peer;
pub mod plot;
pub mod report;

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};

use crate::run::progress_bar;
use crate::scenario::{Mode, Scenario};
use crate::sim::Simulation;
use crate::world::geometry::P2;
use measure::{Course, Figures, PairRow, Recorder};
use peer::{OrcaParams, Peer};
use report::{SceneFigures, Suite};

/// Where the suite's scenes are, relative to the repository.
pub const SUITE_DIR: &str = "scenarios/crowd";

/// Arguments of `host-sim crowd`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Scenario files, or folders of them (default: scenarios/crowd).
    pub scenes: Vec<PathBuf>,
    /// Seed (overrides each scene's).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Output folder for the plots and crowd.json (default: out/crowd).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Write the figures (JSON) to this file as well (the repository's are
    /// host-sim/expected/crowd.json).
    #[arg(long)]
    pub figures: Option<PathBuf>,
    /// Regenerate this README's crowd section from the figures.
    #[arg(long)]
    pub readme: Option<PathBuf>,
    /// Run nothing: read the figures from this file (with --readme, only regenerate it).
    #[arg(long)]
    pub from: Option<PathBuf>,
    /// No progress bars.
    #[arg(long)]
    pub quiet: bool,
}

/// One scene of the suite: its file and its scenario.
#[derive(Debug, Clone)]
pub struct Scene {
    /// The file, as given (for reports).
    pub file: String,
    /// FNV-1a 64 of the file's text: the figures say which version of the scene they measured.
    pub digest: String,
    /// The scenario.
    pub scenario: Scenario,
}

/// FNV-1a 64 of `text`, in hex.
pub fn digest(text: &str) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in text.bytes() {
        h ^= b as u64;
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    format!("{h:016x}")
}

impl Scene {
    /// Reads a scene file.
    ///
    /// # Errors
    /// As [`Scenario::load`]; a scene that is not in `mode = "goals"`.
    pub fn load(path: &Path) -> anyhow::Result<Self> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("cannot read scenario {}", path.display()))?;
        let scenario =
            Scenario::parse(&text).with_context(|| format!("in scenario {}", path.display()))?;
        Self::new(path.display().to_string(), &text, scenario)
    }

    /// A scene from scenario text, named `file` in reports.
    ///
    /// # Errors
    /// The scenario is not in `mode = "goals"`.
    pub fn new(file: String, text: &str, scenario: Scenario) -> anyhow::Result<Self> {
        if scenario.mode != Mode::Goals {
            bail!(
                "{file}: a crowd scene needs mode = \"goals\" (every robot bound for its own goal)"
            );
        }
        Ok(Self {
            file,
            digest: digest(text),
            scenario,
        })
    }
}

/// The scene files named by `paths` (folders: their `.toml` files, sorted by name).
///
/// # Errors
/// A path that cannot be read, a folder without scenes.
pub fn scene_files(paths: &[PathBuf]) -> anyhow::Result<Vec<PathBuf>> {
    let mut files = Vec::new();
    for p in paths {
        if p.is_dir() {
            let mut found: Vec<PathBuf> = std::fs::read_dir(p)
                .with_context(|| format!("cannot read folder {}", p.display()))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|f| f.extension().is_some_and(|x| x == "toml"))
                .collect();
            if found.is_empty() {
                bail!("{} holds no scenario files (*.toml)", p.display());
            }
            found.sort();
            files.extend(found);
        } else {
            files.push(p.clone());
        }
    }
    Ok(files)
}

/// The course of a set-up simulation: what the peer runs on.
fn course_of(sim: &Simulation) -> anyhow::Result<Course> {
    let bodies = &sim.world.bodies;
    let goal = sim
        .goals()
        .iter()
        .zip(&sim.robots)
        .map(|(g, r)| g.with_context(|| format!("robot {} has no goal", r.name)))
        .collect::<anyhow::Result<Vec<P2>>>()?;
    Ok(Course {
        start: bodies.iter().map(|b| b.position).collect(),
        goal,
        radius: bodies.iter().map(|b| b.spec.radius).collect(),
        max_speed: bodies.iter().map(|b| b.spec.max_speed).collect(),
        obstacles: sim.world.obstacles.clone(),
    })
}

/// What running one scene gives: both sides' figures and trails.
#[derive(Debug, Clone)]
pub struct SceneRun {
    /// The figures (as in the JSON).
    pub figures: SceneFigures,
    /// The course.
    pub course: Course,
    /// hetform's trails.
    pub hetform_trails: Vec<Vec<(f64, f64)>>,
    /// The peer's trails.
    pub orca_trails: Vec<Vec<(f64, f64)>>,
}

/// The hetform side: the scene in the simulator, to the end or until every robot arrived.
fn run_hetform(scene: &Scene, seed: u64, quiet: bool) -> anyhow::Result<(Figures, Recorder)> {
    let name = scene.scenario.name.clone();
    // The benchmark's own arrival rule decides when the run stops.
    let mut scenario = scene.scenario.clone();
    scenario.stop.on_goal = false;
    scenario.stop.on_converged = false;
    let mut sim = Simulation::new(scenario, seed)
        .with_context(|| format!("{}: cannot set up the scene", scene.file))?;
    sim.record = false;
    let mut recorder = Recorder::new(course_of(&sim)?);
    let control_s = 1.0 / scene.scenario.control_hz;
    let mut next = control_s;
    let bar = progress_bar(&format!("{name} hetform"), quiet);
    sim.run_until(
        |f| bar.set_position((f * 1000.0) as u64),
        |sim| {
            let t = sim.time();
            if t + 1e-9 < next {
                return false;
            }
            next += control_s;
            recorder.observe(t, &sim.world);
            recorder.all_arrived()
        },
    );
    bar.finish_and_clear();
    let m = &sim.metrics;
    let mut figures = recorder.figures(Some((m.freezes.len(), m.permanent_freezes().count())));
    figures.collisions = Some(m.collisions);
    figures.by_pair = m
        .by_pair
        .iter()
        .map(|p| PairRow {
            pair: p.pair.clone(),
            min_separation_m: p.min_separation_m.map(|g| measure::round(g, 3)),
            collisions: p.collisions,
        })
        .collect();
    Ok((figures, recorder))
}

/// The peer's side on the same course and time step.
fn run_orca(
    scene: &Scene,
    course: &Course,
    seed: u64,
    quiet: bool,
) -> anyhow::Result<(Figures, Recorder)> {
    let s = &scene.scenario;
    let dt = 1.0 / s.control_hz;
    let mut peer = Peer::new(course, dt, seed, OrcaParams::RVO2_CIRCLE);
    let mut recorder = Recorder::new(course.clone());
    let steps = (s.duration_s / dt).round() as u64;
    let bar = progress_bar(&format!("{} ORCA", s.name), quiet);
    for k in 0..steps {
        peer.step();
        recorder.observe(peer.time(), peer.world());
        if k % 64 == 0 {
            bar.set_position(k * 1000 / steps.max(1));
        }
        if recorder.all_arrived() {
            break;
        }
    }
    bar.finish_and_clear();
    Ok((recorder.figures(None), recorder))
}

/// Runs one scene on both sides.
///
/// # Errors
/// The scene cannot be set up.
pub fn run_scene(scene: &Scene, seed: Option<u64>, quiet: bool) -> anyhow::Result<SceneRun> {
    let seed = seed.unwrap_or(scene.scenario.seed);
    let (hetform, het_rec) = run_hetform(scene, seed, quiet)?;
    let course = het_rec.course().clone();
    let (orca, orca_rec) = run_orca(scene, &course, seed, quiet)?;
    let figures = SceneFigures::new(scene, seed, &course, hetform, orca);
    Ok(SceneRun {
        figures,
        course,
        hetform_trails: het_rec.trails(),
        orca_trails: orca_rec.trails(),
    })
}

/// Runs every scene, writing each one's plots into `out` as it finishes.
///
/// # Errors
/// A scene that cannot be read or set up; a plot that cannot be written.
pub fn run_suite(
    scenes: &[Scene],
    seed: Option<u64>,
    out: &Path,
    quiet: bool,
) -> anyhow::Result<Suite> {
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let mut results = Vec::new();
    for (k, scene) in scenes.iter().enumerate() {
        if !quiet {
            eprintln!(
                "[{}/{}] {} ({} robots)",
                k + 1,
                scenes.len(),
                scene.scenario.name,
                scene.scenario.robots.iter().map(|r| r.count).sum::<usize>()
            );
        }
        let run = run_scene(scene, seed, quiet)?;
        plot::scene(&run, out)?;
        results.push(run.figures);
    }
    Ok(Suite::new(results))
}

/// `host-sim crowd`.
///
/// # Errors
/// Bad scenes, or outputs that cannot be written.
pub fn run(args: &Args) -> anyhow::Result<()> {
    let suite = match &args.from {
        Some(from) => Suite::load(from)?,
        None => {
            let paths = if args.scenes.is_empty() {
                vec![PathBuf::from(SUITE_DIR)]
            } else {
                args.scenes.clone()
            };
            let scenes = scene_files(&paths)?
                .iter()
                .map(|f| Scene::load(f))
                .collect::<anyhow::Result<Vec<_>>>()?;
            let out = args
                .out
                .clone()
                .unwrap_or_else(|| PathBuf::from("out/crowd"));
            let suite = run_suite(&scenes, args.seed, &out, args.quiet)?;
            suite.write(&out.join("crowd.json"))?;
            if let Some(f) = &args.figures {
                suite.write(f)?;
            }
            println!("plots and crowd.json in {}", out.display());
            suite
        }
    };
    println!("{}", report::table(&suite));
    for line in report::targets(&suite) {
        println!("{line}");
    }
    if let Some(readme) = &args.readme {
        let changed = report::README.update(readme, &report::readme_body(&suite))?;
        println!(
            "{} {}",
            readme.display(),
            if changed {
                "updated"
            } else {
                "already up to date"
            }
        );
    }
    Ok(())
}
