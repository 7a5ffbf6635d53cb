//! Determinism: the same scenario and seed give byte-identical outputs, whatever the number of
//! threads the robots are stepped on; another seed gives other bytes.

use std::hash::{DefaultHasher, Hash, Hasher};
use std::path::{Path, PathBuf};

use host_sim::run::write_outputs;
use host_sim::scenario::Scenario;
use host_sim::sim::Simulation;

fn outputs_hash(seed: u64, threads: usize, dir: &Path) -> u64 {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../scenarios/rect_to_diamond8.toml");
    let mut scenario = Scenario::load(&path).unwrap();
    scenario.duration_s = 30.0;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    let sim = pool.install(|| {
        let mut sim = Simulation::new(scenario, seed).unwrap();
        sim.run(|_| {});
        sim
    });
    write_outputs(&sim, dir).unwrap();
    let mut h = DefaultHasher::new();
    for f in [
        "trajectories.csv",
        "metrics.json",
        "trajectories.svg",
        "formation_error.svg",
    ] {
        std::fs::read(dir.join(f)).unwrap().hash(&mut h);
    }
    h.finish()
}

#[test]
fn same_scenario_and_seed_give_identical_bytes() {
    let base = std::env::temp_dir().join(format!("hetform-determinism-{}", std::process::id()));
    let one = outputs_hash(5, 1, &base.join("a"));
    let two = outputs_hash(5, 2, &base.join("b"));
    let other = outputs_hash(6, 2, &base.join("c"));
    let _ = std::fs::remove_dir_all(&base);
    println!(
        "output hashes: seed 5 on 1 thread {one:016x}, on 2 threads {two:016x}, seed 6 {other:016x}"
    );
    assert_eq!(one, two, "the thread count changed the outputs");
    assert_ne!(one, other, "the seed did not change the outputs");
}
