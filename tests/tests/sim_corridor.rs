//! The corridor run (the paper's Figs. 10 and 11) is not one lucky seed: across several seeds the
//! team reaches F with nobody touching a wall, an obstacle or a teammate, switching diamond →
//! column → diamond. Guards the dependent robots' localization on the way: they see only their
//! teammates' markers, and before they kept an independent teammate in view (a legged body faces
//! it while it walks) they lost sight of the team in the diamond and drifted into the walls
//! (seeds 1 to 24 then: 21 reached F, 7 had collisions; now 24 and 0).

use std::path::PathBuf;

use host_sim::scenario::Scenario;
use host_sim::sim::Simulation;
use protocol::Shape;
use rayon::prelude::*;

const SEEDS: [u64; 6] = [1, 2, 7, 9, 14, 22];

#[test]
fn the_corridor_run_reaches_the_goal_without_collisions_across_seeds() {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../scenarios/corridor.toml");
    let scenario = Scenario::load(&path).expect("a valid scenario");
    let outcomes: Vec<_> = SEEDS
        .par_iter()
        .map(|&seed| {
            let mut sim = Simulation::new(scenario.clone(), seed).expect("sets up");
            sim.run(|_| {});
            let reached = sim.metrics.series.last().is_some_and(|s| s.at_goal);
            let shapes: Vec<Shape> = sim.metrics.formations.iter().map(|f| f.1).collect();
            (
                seed,
                reached,
                sim.metrics.collisions,
                sim.metrics.duration_s,
                shapes,
            )
        })
        .collect();
    for (seed, reached, collisions, duration, shapes) in &outcomes {
        println!(
            "corridor seed {seed}: reached {reached}, collisions {collisions}, {duration:.1} s, {shapes:?}"
        );
    }
    for (seed, reached, collisions, _, shapes) in outcomes {
        assert!(reached, "seed {seed}: the team did not reach F");
        assert_eq!(collisions, 0, "seed {seed}");
        assert_eq!(
            shapes,
            [Shape::Diamond, Shape::Column, Shape::Diamond],
            "seed {seed}"
        );
    }
}
