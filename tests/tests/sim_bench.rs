//! The scale benchmark's scene is one in which the team works: teams of ten Pioneers localize on
//! their cell's landmarks and form their circle without touching, so `host-sim bench` measures the
//! speed of a working system; and the README's scale table is the bench's figures file.

use host_sim::sim::Simulation;

#[test]
fn the_benchmark_teams_form_their_circle_without_collisions() {
    let scenario = host_sim::bench::scenario(20, 64, 40.0).expect("the bench scenario");
    let mut sim = Simulation::new(scenario, 1).expect("sets up");
    sim.run(|_| {});
    let last = sim.metrics.series.last().expect("a series");
    println!(
        "bench, 20 robots, 40 s: collisions {}, formation error {:?} m",
        sim.metrics.collisions, last.error_bar
    );
    assert_eq!(sim.metrics.collisions, 0);
    let error = last.error_bar.expect("a formation error");
    assert!(error <= sim.scenario.stop.converged_m, "{error} m");
}

#[test]
fn the_readme_scale_table_is_the_figures_file() {
    let repo = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let text =
        std::fs::read_to_string(repo.join("host-sim/expected/bench.json")).expect("bench.json");
    let figures: serde_json::Value = serde_json::from_str(&text).expect("JSON");
    let table = host_sim::bench::readme_table(&figures).expect("a table");
    let readme = std::fs::read_to_string(repo.join("README.md")).expect("README.md");
    let section = host_sim::bench::README
        .find(&readme)
        .expect("README has the scale table");
    assert!(
        section == host_sim::bench::README.render(&table),
        "README's scale table is stale: run `cargo run --release -p host-sim -- bench --from \
         host-sim/expected/bench.json --readme README.md`"
    );
}
