//! The fault suite of the simulator: every scenario in `scenarios/faults/` runs the real firmware
//! and asserts its outcome. Nobody collides in any of them.

use std::path::PathBuf;

use host_sim::scenario::Scenario;
use host_sim::sim::Simulation;

fn run(name: &str) -> Simulation {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../scenarios/faults")
        .join(format!("{name}.toml"));
    let scenario = Scenario::load(&path).expect("a valid scenario");
    let seed = scenario.seed;
    let mut sim = Simulation::new(scenario, seed).expect("sets up");
    sim.run(|_| {});
    sim
}

/// The largest disagreement on the formation's centre (x̄ - f) over the last `secs` seconds.
fn worst_error_over_last(sim: &Simulation, secs: f64) -> f64 {
    let end = sim.metrics.duration_s;
    sim.metrics
        .series
        .iter()
        .filter(|s| s.t >= end - secs)
        .filter_map(|s| s.error_bar)
        .fold(0.0, f64::max)
}

#[test]
fn survivors_converge_when_a_robot_dies() {
    let sim = run("robot_dies");
    let dead = sim.robots.iter().position(|r| r.name == "R3").unwrap();
    assert!(!sim.world.bodies[dead].alive);
    let worst = worst_error_over_last(&sim, 30.0);
    println!("robot_dies: worst x̄ disagreement of the survivors over the last 30 s: {worst:.3} m");
    assert!(
        worst <= sim.scenario.stop.converged_m,
        "survivors disagree by {worst} m"
    );
    // The dead robot was dropped from every survivor's schedule.
    for r in sim.robots.iter().filter(|r| r.index != dead) {
        let drops = host_sim::with_runner!(&r.runner, x => x.controller.protocol().stats().drops);
        assert!(drops >= 1, "{} never dropped R3", r.name);
    }
    assert_eq!(sim.metrics.collisions, 0);
}

#[test]
fn the_team_holds_its_formation_through_30_percent_loss() {
    let sim = run("loss30");
    let lost: u64 = sim.metrics.events.len() as u64; // no faults: events are the firmware's
    let worst = worst_error_over_last(&sim, 60.0);
    println!("loss30: worst x̄ disagreement over the last 60 s: {worst:.3} m ({lost} events)");
    assert!(
        worst <= sim.scenario.stop.converged_m,
        "formation lost under 30 % loss: {worst} m"
    );
    assert_eq!(sim.metrics.collisions, 0);
}
