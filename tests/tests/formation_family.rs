//! The generated family of formation scenes (`host-sim family`): every scene is drawn within the
//! stated ranges and parses; the same seed gives the same scenes; and the figures pinned in
//! `host-sim/expected/family.json` are what the current code gives (re-run here for the
//! smallest scenes; the whole family is `host-sim family --count 50 --out DIR`, whose
//! `family.json` replaces the pinned one on a deliberate re-bless).

use host_sim::family::{run_scene, scene};
use rayon::prelude::*;
use serde_json::Value;

const SEED: u64 = 1;
const COUNT: usize = 50;

#[test]
fn every_scene_is_drawn_within_the_stated_ranges_and_parses() {
    let mut sizes = Vec::new();
    for k in 0..COUNT {
        let s = scene(SEED, k).unwrap_or_else(|e| panic!("scene {k}: {e:#}"));
        assert!(
            (4..=30).contains(&s.robots),
            "{}: {} robots",
            s.name,
            s.robots
        );
        let share = s.dependents as f64 / s.robots as f64;
        // 20-70 % dependents, rounded to whole robots.
        let slack = 0.5 / s.robots as f64;
        assert!(
            (0.2 - slack..=0.7 + slack).contains(&share),
            "{}: {share} dependent",
            s.name
        );
        let wheeled = s.robots - s.legged;
        assert!(
            s.legged <= 2 * wheeled + 1,
            "{}: {} legged",
            s.name,
            s.legged
        );
        assert!((3..=15).contains(&s.landmarks));
        assert!((0.0..=0.3).contains(&s.loss));
        assert!(s.pillars <= 3);
        assert!((2..=3).contains(&s.shapes.len()));
        assert!(s.shapes.windows(2).all(|w| w[0] != w[1]), "{}", s.name);
        assert!(s.duration_s > 0.0 && s.duration_s.is_finite());
        host_sim::scenario::Scenario::parse(&s.toml)
            .unwrap_or_else(|e| panic!("{} does not parse: {e:#}\n{}", s.name, s.toml));
        sizes.push(s.robots);
    }
    // A family, not one scene repeated: sizes spread over the range.
    sizes.sort_unstable();
    assert!(sizes[0] <= 8 && sizes[COUNT - 1] >= 25, "sizes {sizes:?}");
}

#[test]
fn the_same_seed_gives_the_same_scenes_and_another_seed_others() {
    for k in [0, 7, 49] {
        assert_eq!(scene(SEED, k).unwrap().toml, scene(SEED, k).unwrap().toml);
        assert_ne!(
            scene(SEED, k).unwrap().toml,
            scene(SEED + 1, k).unwrap().toml
        );
    }
}

#[test]
fn the_pinned_figures_are_what_the_code_gives() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../host-sim/expected/family.json"
    );
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let pinned: Value = serde_json::from_str(&text).unwrap();
    assert_eq!(pinned["seed"], SEED);
    assert_eq!(pinned["scenes"], COUNT);
    let outcomes = pinned["outcomes"].as_array().unwrap();
    assert_eq!(outcomes.len(), COUNT);
    // The summary figures are the outcomes' own.
    let converged = outcomes
        .iter()
        .filter(|o| !o["converged_at_s"].is_null())
        .count();
    assert_eq!(pinned["converged"], converged);
    // Every collision is of one body pair, in each scene and in the sum.
    let pair_sum = |v: &Value| -> u64 {
        v.as_object()
            .unwrap()
            .values()
            .map(|n| n.as_u64().unwrap())
            .sum()
    };
    for o in outcomes {
        assert_eq!(
            pair_sum(&o["collisions_by_body_pair"]),
            o["collisions"].as_u64().unwrap(),
            "{}",
            o["name"]
        );
    }
    assert_eq!(
        pair_sum(&pinned["collisions_by_body_pair"]),
        pinned["collisions"].as_u64().unwrap()
    );
    // Re-run the three smallest scenes (the debug build is slow) and compare.
    let mut small: Vec<usize> = (0..COUNT).collect();
    small.sort_by_key(|&k| {
        (
            outcomes[k]["robots"].as_u64().unwrap()
                * outcomes[k]["duration_s"].as_f64().unwrap() as u64,
            k,
        )
    });
    small.truncate(3);
    small.par_iter().for_each(|&k| {
        let o = run_scene(scene(SEED, k).unwrap()).unwrap();
        let p = &outcomes[k];
        assert_eq!(p["name"], o.scene.name.as_str());
        assert_eq!(p["collisions"], o.collisions, "{}", o.scene.name);
        assert_eq!(
            p["collisions_by_body_pair"],
            serde_json::to_value(&o.collisions_by_body_pair).unwrap(),
            "{}",
            o.scene.name
        );
        assert_eq!(p["lost_events"], o.lost_events, "{}", o.scene.name);
        let at = p["converged_at_s"].as_f64();
        match (at, o.converged_at_s) {
            (Some(a), Some(b)) => assert!((a - b).abs() < 1e-6, "{}: {a} vs {b}", o.scene.name),
            (None, None) => {}
            (a, b) => panic!("{}: pinned {a:?}, now {b:?}", o.scene.name),
        }
    });
}
