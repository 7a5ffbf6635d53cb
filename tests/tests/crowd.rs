//! The crowd benchmark (`host-sim crowd`): a small scene of the suite through the harness, both
//! runners, with the invariants every figure must keep whatever the firmware does; and the
//! repository's figures file against the suite and the README generated from it.

use std::path::{Path, PathBuf};

use host_sim::crowd::measure::Figures;
use host_sim::crowd::report::{self, Suite};
use host_sim::crowd::{self, Scene};

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn expected() -> Suite {
    Suite::load(&repo().join("host-sim/expected/crowd.json")).expect("the figures file")
}

/// What holds of one runner's figures on `robots` robots whose straight lines are `lines` and
/// bodies `radius` across, at top speed `speed`.
fn sane(runner: &str, f: &Figures, lines: &[f64], radius: f64, speed: f64) {
    assert_eq!(f.robots, lines.len(), "{runner}");
    assert!(f.arrived <= f.robots, "{runner}");
    assert_eq!(
        f.arrival_s.len(),
        f.arrived,
        "{runner}: one arrival time an arrived robot"
    );
    assert!(
        f.arrival_s.windows(2).all(|w| w[0] <= w[1]),
        "{runner}: sorted"
    );
    assert!(
        f.arrival_s.iter().all(|&t| t > 0.0 && t <= f.ended_s),
        "{runner}"
    );
    match f.all_arrived_s {
        Some(t) => {
            assert_eq!(f.arrived, f.robots, "{runner}");
            assert_eq!(t, f.ended_s, "{runner}: the run stops when all arrived");
            assert_eq!(f.arrival_s.last(), Some(&t), "{runner}");
        }
        None => assert!(f.arrived < f.robots || f.robots == 0, "{runner}"),
    }
    if f.arrived > 0 {
        let (mean, max) = (f.path_ratio_mean.unwrap(), f.path_ratio_max.unwrap());
        // A robot counts as arrived within its radius of the goal, so its path can fall short of
        // the straight line by that much; it can never be longer than its top speed allows.
        let shortest = lines.iter().fold(f64::INFINITY, |a, &b| a.min(b));
        assert!(
            mean >= 1.0 - radius / shortest - 1e-3,
            "{runner}: mean ratio {mean}"
        );
        assert!(max >= mean - 1e-9, "{runner}");
        assert!(
            max * shortest <= speed * f.ended_s * 1.05 + 0.05,
            "{runner}: faster than its body"
        );
    } else {
        assert!(f.path_ratio_mean.is_none(), "{runner}");
    }
    assert!(f.permanent_stalls <= f.stalls, "{runner}");
}

#[test]
fn circle8_runs_on_both_sides_with_sane_figures() {
    let path = repo().join("scenarios/crowd/circle008.toml");
    let scene = Scene::load(&path).expect("the suite's Circle of eight");
    let run = crowd::run_scene(&scene, None, true).expect("runs");
    let f = &run.figures;
    let course = &run.course;
    assert_eq!(course.len(), 8);
    let lines: Vec<f64> = course
        .start
        .iter()
        .zip(&course.goal)
        .map(|(s, g)| s.dist(*g))
        .collect();
    let (radius, speed) = (course.radius[0], course.max_speed[0]);
    // The course is the scene's: its bodies and speeds, no constant of the bench.
    assert!(course.radius.iter().all(|&r| (r - 0.2).abs() < 1e-9));
    assert!(course.max_speed.iter().all(|&v| (v - 0.5).abs() < 1e-9));
    println!("{}", report::table(&Suite::new(vec![f.clone()])));
    sane("hetform", &f.hetform, &lines, radius, speed);
    sane("ORCA", &f.orca, &lines, radius, speed);
    // hetform runs in the simulated world, which stops a body at contact: bodies never overlap,
    // and the world's collision count is there; the peer has no physics and no freeze reports.
    assert_eq!(f.hetform.overlaps, 0);
    assert!(f.hetform.min_separation_m.is_none_or(|g| g >= -1e-9));
    assert!(f.hetform.collisions.is_some() && f.hetform.freezes.is_some());
    assert!(f.orca.collisions.is_none() && f.orca.freezes.is_none());
    // A runner that did not get every robot home ran the scene's whole duration.
    for side in [&f.hetform, &f.orca] {
        if side.all_arrived_s.is_none() {
            assert!(
                (side.ended_s - scene.scenario.duration_s).abs() < 0.06,
                "{side:?}"
            );
        }
    }
    // Both sides' trails start where the course does.
    for trails in [&run.hetform_trails, &run.orca_trails] {
        assert_eq!(trails.len(), 8);
        for (t, s) in trails.iter().zip(&course.start) {
            assert!((t[0].0 - s.x).abs() < 1e-9 && (t[0].1 - s.y).abs() < 1e-9);
        }
    }
    // The same seed gives the same figures, both sides.
    let again = crowd::run_scene(&scene, None, true).expect("runs");
    assert_eq!(&again.figures, f);
}

#[test]
fn the_readme_shows_the_figures_file() {
    let readme = std::fs::read_to_string(repo().join("README.md")).expect("README.md");
    let section = report::README
        .find(&readme)
        .expect("README has the crowd section");
    assert!(
        section == report::README.render(&report::readme_body(&expected())),
        "README's crowd section is stale: run `cargo run --release -p host-sim -- crowd --from \
         host-sim/expected/crowd.json --readme README.md`"
    );
}

#[test]
fn the_figures_file_measured_the_suite_as_it_is() {
    let suite = expected();
    let files = crowd::scene_files(&[repo().join(crowd::SUITE_DIR)]).expect("the suite");
    let mut named: Vec<String> = Vec::new();
    for file in &files {
        let text = std::fs::read_to_string(file).unwrap();
        let rel = Path::new(crowd::SUITE_DIR).join(file.file_name().unwrap());
        let rel = rel.display().to_string();
        let entry = suite
            .scenes
            .iter()
            .find(|s| s.file == rel)
            .unwrap_or_else(|| {
                panic!("{rel} is not in host-sim/expected/crowd.json: re-run the suite")
            });
        assert_eq!(
            entry.digest,
            crowd::digest(&text),
            "{rel} changed since its figures were measured: re-run `host-sim crowd --figures \
             host-sim/expected/crowd.json --readme README.md`"
        );
        named.push(rel);
    }
    for s in &suite.scenes {
        assert!(
            named.contains(&s.file),
            "{} is measured but no longer in the suite",
            s.file
        );
    }
}
