//! `host-sim sweep`: a sharded sweep merged is the same, byte for byte, as the sweep run whole;
//! each row is what a single run of that scenario and seed measures; `--set` reaches the
//! scenario before its checks, which still name the field; a merge refuses missing or foreign
//! shards.

use std::path::{Path, PathBuf};

use host_sim::scenario::Scenario;
use host_sim::sim::Simulation;
use host_sim::sweep::{self, Args, Row};

const SCENARIO: &str = "../scenarios/faults/loss30.toml";

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("hetform-sweep-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn args(out: &Path, shard: Option<&str>, sets: &[&str]) -> Args {
    Args {
        scenario: Some(SCENARIO.into()),
        seeds: "1..3".into(),
        sets: sets.iter().map(|s| s.to_string()).collect(),
        shard: shard.map(str::to_string),
        merge: Vec::new(),
        out: Some(out.to_path_buf()),
        quiet: true,
    }
}

fn merge(out: &Path, dirs: &[PathBuf]) -> Result<(), String> {
    sweep::run(&Args {
        scenario: None,
        seeds: String::new(),
        sets: Vec::new(),
        shard: None,
        merge: dirs.to_vec(),
        out: Some(out.to_path_buf()),
        quiet: true,
    })
    .map_err(|e| format!("{e:#}"))
}

fn rows(dir: &Path) -> Vec<Row> {
    serde_json::from_str(&std::fs::read_to_string(dir.join("runs.json")).unwrap()).unwrap()
}

#[test]
fn shards_merged_are_the_whole_sweep_and_rows_are_single_runs() {
    let root = scratch("shards");
    // Three seeds, two gains, the runs cut to 40 s: six jobs over three shards.
    let sets = ["protocol.epsilon=0.2,0.4", "duration_s=40"];
    let whole = root.join("whole");
    sweep::run(&args(&whole, None, &sets)).unwrap();
    let shards: Vec<PathBuf> = (1..=3).map(|k| root.join(format!("s{k}"))).collect();
    for (k, dir) in shards.iter().enumerate() {
        sweep::run(&args(dir, Some(&format!("{}/3", k + 1)), &sets)).unwrap();
        let part = rows(dir);
        assert_eq!(part.len(), 2, "every third job");
        assert!(part.iter().all(|r| r.job % 3 == k));
    }
    let merged = root.join("merged");
    merge(&merged, &shards).unwrap();
    for file in ["runs.csv", "runs.json", "summary.json", "sweep.json"] {
        assert_eq!(
            std::fs::read_to_string(whole.join(file)).unwrap(),
            std::fs::read_to_string(merged.join(file)).unwrap(),
            "{file}"
        );
    }
    let all = rows(&whole);
    assert_eq!(all.len(), 6);
    assert!(
        all.iter()
            .all(|r| r.error.is_none() && r.duration_s == Some(40.0))
    );

    // A row is the run itself: the scenario with the values, the seed.
    let text = std::fs::read_to_string(SCENARIO).unwrap();
    let row = all
        .iter()
        .find(|r| r.seed == 2 && r.values[0] == "0.4")
        .unwrap();
    let changed =
        sweep::apply(&text, &[("protocol.epsilon", "0.4"), ("duration_s", "40")]).unwrap();
    let scenario = Scenario::parse(&changed).unwrap();
    assert_eq!(scenario.protocol.epsilon, 0.4);
    let mut sim = Simulation::new(scenario, 2).unwrap();
    sim.run(|_| {});
    let from = sim.metrics.formations.last().map_or(0.0, |f| f.0);
    assert_eq!(
        row.converged_at_s,
        sim.metrics
            .converged_at(sim.scenario.stop.converged_m, from)
    );
    assert_eq!(
        row.final_error_m,
        sim.metrics.series.last().unwrap().error_bar
    );
    assert_eq!(row.collisions, Some(sim.metrics.collisions));
    // The gains differ, so do the runs.
    let other = all
        .iter()
        .find(|r| r.seed == 2 && r.values[0] == "0.2")
        .unwrap();
    assert_ne!(other.final_error_m, row.final_error_m);

    // A missing shard, or a shard of another sweep, is refused.
    let e = merge(&root.join("x"), &shards[..2])
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("2 of 6 jobs are missing") && e.contains("shard 3/3"),
        "{e}"
    );
    let foreign = root.join("foreign");
    sweep::run(&args(
        &foreign,
        Some("3/3"),
        &["protocol.epsilon=0.2,0.3", "duration_s=40"],
    ))
    .unwrap();
    let mut mixed = shards[..2].to_vec();
    mixed.push(foreign);
    let e = merge(&root.join("y"), &mixed).unwrap_err();
    assert!(e.contains("different sweep"), "{e}");
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn a_bad_value_is_refused_before_anything_runs_naming_the_field() {
    let root = scratch("bad");
    let e = sweep::run(&args(&root, None, &["protocol.epsilon=0.2,2.5"])).unwrap_err();
    let e = format!("{e:#}");
    assert!(e.contains("protocol.epsilon") && e.contains("2.5"), "{e}");
    // An unknown field is the TOML checks' error, with its line.
    let e = format!(
        "{:#}",
        sweep::run(&args(&root, None, &["protocol.epsilom=0.2"])).unwrap_err()
    );
    assert!(e.contains("epsilom") && e.contains("line"), "{e}");
    assert!(!root.join("runs.csv").exists(), "nothing ran");
}
