//! The corridor family (`host-sim corridors`, issue 21): with only a straight route down a
//! corridor, the team finds its own way through the gap its lasers see (an obstacle against
//! either wall, one in the middle with two gaps, two in a row), reaching F without a collision,
//! and reports a dead end within 30 s of its arrival instead of waiting it out; the original
//! corridor, its route placed by hand, is one case among them. The scenes are generated within
//! the stated ranges; the runs here are two seeds of the teams of four and of the dead ends (the
//! debug build is slow; the whole table over seeds 1-12 is `host-sim corridors`).

use host_sim::corridors::{KINDS, family, met, run_family};

const SEED: u64 = 1;
const COUNT: usize = 10;

#[test]
fn every_scene_is_drawn_within_the_stated_ranges() {
    let scenes = family(SEED, COUNT).unwrap();
    assert_eq!(scenes[0].name, "corridor");
    for s in &scenes[1..] {
        assert!(
            (2.5..=5.0).contains(&s.width_m),
            "{}: {} m",
            s.name,
            s.width_m
        );
        assert!(s.robots == 4 || s.robots == 6, "{}", s.name);
        let pioneers = s.robots - s.aibos;
        assert!(
            (pioneers..=2 * pioneers).contains(&s.aibos),
            "{}: {} Aibos for {pioneers} Pioneers",
            s.name,
            s.aibos
        );
        if s.passable {
            assert!(
                s.gaps_m.iter().all(|g| (1.2..=1.8).contains(g)),
                "{}",
                s.name
            );
        } else {
            assert!(s.gaps_m.iter().all(|g| *g < 0.7), "{}", s.name);
        }
    }
    for kind in KINDS {
        assert!(scenes.iter().any(|s| s.kind == kind), "no {kind} scene");
    }
    assert!(scenes.iter().any(|s| s.robots == 6));
    assert!(scenes.iter().any(|s| s.width_m < 3.0));
    // The same seed, the same scenes.
    let again = family(SEED, COUNT).unwrap();
    assert!(scenes.iter().zip(&again).all(|(a, b)| a.toml == b.toml));
}

/// The figures pinned in `host-sim/expected/corridors.json` (written by `host-sim corridors
/// --count 10 --seed 1 --seeds 1..12 --figures host-sim/expected/corridors.json`, whose table
/// says which scenes meet the targets and which miss) are what the current code gives: the teams
/// of four and every dead end re-run here on two seeds (the debug build is slow), run by run.
#[test]
fn the_pinned_corridor_runs_are_what_the_code_gives() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../host-sim/expected/corridors.json"
    );
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let pinned: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(pinned["seed"], SEED);
    let rows = pinned["rows"].as_array().unwrap();
    assert_eq!(rows.len(), COUNT + 1);
    let scenes: Vec<_> = family(SEED, COUNT)
        .unwrap()
        .into_iter()
        .filter(|s| s.robots == 4 || !s.passable)
        .collect();
    let seeds = [1, 2];
    let ran = run_family(&scenes, &seeds).unwrap();
    print!("{}", host_sim::corridors::table(&ran));
    for row in &ran {
        let p = rows
            .iter()
            .find(|r| r["name"] == row.scene.name.as_str())
            .unwrap_or_else(|| panic!("{} is not pinned", row.scene.name));
        for run in &row.runs {
            let pinned_run = p["runs"]
                .as_array()
                .unwrap()
                .iter()
                .find(|r| r["seed"] == run.seed)
                .unwrap_or_else(|| panic!("{} seed {} is not pinned", row.scene.name, run.seed));
            assert_eq!(
                pinned_run,
                &serde_json::to_value(run).unwrap(),
                "{} seed {}: not the pinned run (re-bless with `host-sim corridors --figures` if \
                 the change is meant, and say what moved)",
                row.scene.name,
                run.seed
            );
            // The pinned verdict is the rule's.
            let met_pinned = p["met"].as_bool().unwrap();
            if met_pinned {
                assert!(met(&row.scene, run), "{} seed {}", row.scene.name, run.seed);
            }
        }
    }
}
