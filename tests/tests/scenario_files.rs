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
