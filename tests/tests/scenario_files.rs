//! Every scenario file shipped in `scenarios/` parses and validates, and builds a simulation:
//! a user's first `host-sim run` must not meet a broken example.

use std::path::{Path, PathBuf};

use host_sim::scenario::Scenario;
use host_sim::sim::Simulation;

fn files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            files(&path, out);
        } else if path.extension().is_some_and(|e| e == "toml") {
            out.push(path);
        }
    }
}

#[test]
fn every_shipped_scenario_loads_and_sets_up() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../scenarios");
    let mut all = Vec::new();
    files(&dir, &mut all);
    all.sort();
    assert!(all.len() >= 10, "found only {all:?}");
    for path in all {
        let scenario =
            Scenario::load(&path).unwrap_or_else(|e| panic!("{}: {e:#}", path.display()));
        let seed = scenario.seed;
        Simulation::new(scenario, seed).unwrap_or_else(|e| panic!("{}: {e:#}", path.display()));
    }
}

/// A goals-mode scenario with one entry of `count` Pioneers placed by `placement` with `goals`.
fn placed(count: usize, placement: &str, goals: &str) -> Result<Simulation, String> {
    let text = format!(
        r#"
name = "placed"
duration_s = 1
mode = "goals"
[[robots]]
name = "P"
count = {count}
role = "independent"
body = "pioneer"
placement = {placement}
goals = {goals}
localization = {{ tracker = {{}} }}
"#
    );
    let scenario = Scenario::parse(&text).map_err(|e| format!("{e:#}"))?;
    Simulation::new(scenario, 1).map_err(|e| format!("{e:#}"))
}

fn positions(sim: &Simulation) -> Vec<(f64, f64)> {
    sim.world
        .bodies
        .iter()
        .map(|b| (b.position.x, b.position.y))
        .collect()
}

fn close(a: (f64, f64), b: (f64, f64)) -> bool {
    (a.0 - b.0).hypot(a.1 - b.1) < 1e-9
}

#[test]
fn a_circle_placement_faces_its_centre_and_antipodal_goals_cross_it() {
    for (count, phase) in [(2, 0.0), (8, 0.0), (13, 30.0), (40, -90.0)] {
        let sim = placed(
            count,
            &format!(
                "{{ circle = {{ centre = [1.0, -2.0], radius = 5.0, phase_deg = {phase} }} }}"
            ),
            "\"antipodal\"",
        )
        .unwrap();
        for (k, (body, goal)) in sim.world.bodies.iter().zip(sim.goals()).enumerate() {
            let a = (phase + 360.0 * k as f64 / count as f64).to_radians();
            let want = (1.0 + 5.0 * a.cos(), -2.0 + 5.0 * a.sin());
            assert!(close((body.position.x, body.position.y), want), "robot {k}");
            // Facing the centre.
            let to_centre = (-2.0f64 - body.position.y).atan2(1.0 - body.position.x);
            let d = (body.theta - to_centre + 1.0).rem_euclid(std::f64::consts::TAU) - 1.0;
            assert!(d.abs() < 1e-9, "robot {k} heading");
            let g = goal.expect("a goal");
            assert!(close((g.x, g.y), (2.0 - want.0, -4.0 - want.1)), "goal {k}");
        }
        assert_eq!(sim.robots[0].name, if count > 1 { "P1" } else { "P" });
    }
}

#[test]
fn a_grid_placement_is_row_major_and_its_centre_is_the_grid_s_middle() {
    let sim = placed(
        10,
        "{ grid = { origin = [0.0, 0.0], columns = 4, spacing = 1.0 } }",
        "\"antipodal\"",
    )
    .unwrap();
    let p = positions(&sim);
    assert!(close(p[0], (0.0, 0.0)) && close(p[3], (3.0, 0.0)));
    assert!(close(p[4], (0.0, 1.0)) && close(p[9], (1.0, 2.0)));
    // Four columns by three rows: the middle is (1.5, 1).
    let g = sim.goals()[9].unwrap();
    assert!(close((g.x, g.y), (2.0, 0.0)), "{g:?}");
}

#[test]
fn a_line_placement_spaces_robots_evenly_ends_included() {
    let sim = placed(
        5,
        "{ line = { from = [0.0, 1.0], to = [4.0, 3.0] } }",
        "{ offset = [10.0, 0.0] }",
    )
    .unwrap();
    for (k, (p, g)) in positions(&sim).iter().zip(sim.goals()).enumerate() {
        let want = (k as f64, 1.0 + 0.5 * k as f64);
        assert!(close(*p, want), "robot {k}: {p:?}");
        let g = g.unwrap();
        assert!(close((g.x, g.y), (want.0 + 10.0, want.1)));
    }
}

#[test]
fn random_placements_and_goals_keep_their_spacing_inside_their_areas() {
    for seed in 1..=12 {
        let text = |s: u64| {
            format!(
                r#"
name = "random"
seed = {s}
duration_s = 1
mode = "goals"
[[robots]]
name = "P"
count = 30
role = "independent"
body = "pioneer"
placement = {{ random = {{ x = [-5.0, 5.0], y = [-3.0, 3.0], min_spacing = 0.9 }} }}
goals = {{ random = {{ x = [10.0, 19.0], y = [0.0, 9.0], min_spacing = 1.2 }} }}
localization = {{ tracker = {{}} }}
"#
            )
        };
        let scenario = Scenario::parse(&text(seed)).unwrap();
        let sim = Simulation::new(scenario, seed).unwrap();
        let starts = positions(&sim);
        let goals: Vec<(f64, f64)> = sim
            .goals()
            .iter()
            .map(|g| g.map(|g| (g.x, g.y)).unwrap())
            .collect();
        for (points, spacing, x, y) in [
            (&starts, 0.9, (-5.0, 5.0), (-3.0, 3.0)),
            (&goals, 1.2, (10.0, 19.0), (0.0, 9.0)),
        ] {
            for (i, a) in points.iter().enumerate() {
                assert!((x.0..=x.1).contains(&a.0) && (y.0..=y.1).contains(&a.1));
                for b in &points[i + 1..] {
                    assert!((a.0 - b.0).hypot(a.1 - b.1) >= spacing, "seed {seed}");
                }
            }
        }
    }
}

#[test]
fn placements_that_cannot_stand_are_refused_naming_the_field() {
    let refused = |placement: &str, goals: &str, words: &[&str]| {
        let e = match placed(6, placement, goals) {
            Ok(_) => panic!("{placement} {goals} was accepted"),
            Err(e) => e,
        };
        for w in words {
            assert!(e.contains(w), "{placement} {goals}: {e:?} lacks {w:?}");
        }
    };
    // Pioneers are 0.5 m across: 0.3 m apart they overlap.
    refused(
        "{ grid = { origin = [0.0, 0.0], columns = 3, spacing = 0.3 } }",
        "{ offset = [5.0, 0.0] }",
        &["robots[0].placement", "line 10", "overlaps"],
    );
    refused(
        "{ line = { from = [1.0, 1.0], to = [1.0, 1.0] } }",
        "{ offset = [5.0, 0.0] }",
        &["robots[0].placement.line.to", "line 10", "zero length"],
    );
    refused(
        "{ circle = { centre = [0.0, 0.0], radius = -1.0 } }",
        "\"antipodal\"",
        &["robots[0].placement.circle.radius", "line 10"],
    );
    refused(
        "{ random = { x = [0.0, 1.0], y = [0.0, 1.0], min_spacing = 0.8 } }",
        "{ offset = [5.0, 0.0] }",
        &[
            "robots[0].placement.random.min_spacing",
            "line 10",
            "cannot fit",
        ],
    );
    // Goals on one spot overlap.
    refused(
        "{ grid = { origin = [0.0, 0.0], columns = 3, spacing = 1.0 } }",
        "{ random = { x = [0.0, 0.1], y = [0.0, 0.1], min_spacing = 0.0 } }",
        &["robots[0].goals", "line 11"],
    );
}

#[test]
fn antipodal_goals_need_a_placement() {
    let text = r#"
name = "bad"
duration_s = 1
mode = "goals"
[[robots]]
name = "P"
role = "independent"
body = "pioneer"
start = { x = 0.0, y = 0.0 }
goals = "antipodal"
"#;
    let e = format!("{:#}", Scenario::parse(text).unwrap_err());
    assert!(
        e.contains("robots[0].goals") && e.contains("line 10"),
        "{e}"
    );
}

const CUSTOM_FIRST: &str = r#"
name = "custom_first"
seed = 3
duration_s = 90
[protocol]
epsilon = 0.3
[[robots]]
name = "R"
count = 4
role = "independent"
body = "pioneer"
placement = { grid = { origin = [-1.5, -1.5], columns = 2, spacing = 3.0 } }
localization = { tracker = {} }
[[formations]]
shape = "custom"
offsets = [[0.0, 1.2], [-1.0, -0.6], [1.0, -0.6], [0.0, 0.0]]
[stop]
on_converged = true
converged_m = 0.1
"#;

/// A custom formation first in the sequence is the one the team takes at boot (the firmware's
/// start takes custom offsets as well as generated shapes, and a refusal would be an event).
#[test]
fn a_custom_formation_first_in_the_sequence_is_taken() {
    let scenario = Scenario::parse(CUSTOM_FIRST).unwrap();
    let mut sim = Simulation::new(scenario, 3).unwrap();
    sim.run(|_| {});
    let m = &sim.metrics;
    assert!(
        !m.events.iter().any(|e| e.2.contains("refused")),
        "{:?}",
        m.events
    );
    // Every robot had a target from its first second on.
    for r in &sim.robots {
        let targeted = m
            .trajectories
            .iter()
            .filter(|row| row.robot == r.index && row.t >= 1.0)
            .all(|row| row.target.is_some());
        assert!(targeted, "{} has no target", r.name);
    }
    // The team stands in the custom shape: the leader holds it, and the true positions agree
    // on the formation's centre.
    let shape = sim.robots[0]
        .firmware
        .protocol()
        .formation()
        .map(|(f, _)| f.shape());
    assert_eq!(shape, Some(host_sim::scenario::Shape::Custom));
    let last = m.series.last().unwrap();
    let converged = m.converged_at(0.1, 0.0);
    println!(
        "custom first: converged at {converged:?} s, final x̄ error {:?} m, true {:?} m",
        last.error_bar, last.error_true
    );
    assert!(converged.is_some(), "never converged");
    assert!(
        last.error_true.is_some_and(|e| e < 0.15),
        "{:?}",
        last.error_true
    );
}

#[test]
fn a_custom_formation_needs_one_offset_a_robot_and_only_custom_takes_offsets() {
    let fewer = CUSTOM_FIRST.replace(", [0.0, 0.0]]", "]");
    let e = format!("{:#}", Scenario::parse(&fewer).unwrap_err());
    assert!(
        e.contains("formations[0].offsets")
            && e.contains("line 16")
            && e.contains("3 offsets for team 0 of 4 robots"),
        "{e}"
    );
    let generated = CUSTOM_FIRST.replace("shape = \"custom\"", "shape = \"diamond\"");
    let e = format!("{:#}", Scenario::parse(&generated).unwrap_err());
    assert!(
        e.contains("formations[0].offsets") && e.contains("only a custom formation"),
        "{e}"
    );
}
