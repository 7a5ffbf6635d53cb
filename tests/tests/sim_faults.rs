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
    let worst = worst_error_over_last(&sim, 60.0);
    let accepted: u64 = sim
        .robots
        .iter()
        .map(|r| host_sim::with_runner!(&r.runner, x => x.controller.rx_stats().accepted as u64))
        .sum();
    println!(
        "loss30: worst x̄ disagreement over the last 60 s: {worst:.3} m ({accepted} frames accepted)"
    );
    assert!(
        worst <= sim.scenario.stop.converged_m,
        "formation lost under 30 % loss: {worst} m"
    );
    assert_eq!(sim.metrics.collisions, 0);
}

#[test]
fn a_kidnapped_robot_recovers_and_the_team_re_forms() {
    let sim = run("kidnap");
    let r2 = sim.robots.iter().position(|r| r.name == "R2").unwrap();
    // Its estimate is good again within 20 s of the kidnapping (at 40 s), and stays good.
    let bad_after = sim
        .metrics
        .trajectories
        .iter()
        .filter(|row| row.robot == r2 && row.t >= 60.0)
        .map(|row| (row.truth.0 - row.estimate.0).hypot(row.truth.1 - row.estimate.1))
        .fold(0.0, f64::max);
    println!("kidnap: R2's worst position error from 60 s on: {bad_after:.3} m");
    assert!(bad_after < 0.3, "R2 did not recover: error {bad_after} m");
    let worst = sim
        .metrics
        .series
        .iter()
        .rev()
        .take(200)
        .filter_map(|s| s.error_true)
        .fold(0.0, f64::max);
    assert!(worst < 0.5, "the team did not re-form: {worst} m");
    assert_eq!(sim.metrics.collisions, 0);
}

#[test]
fn a_robot_whose_camera_goes_dark_stops_and_the_team_holds() {
    let sim = run("camera_dark");
    let r2 = &sim.robots.iter().find(|r| r.name == "R2").unwrap().name;
    let lost_at = sim
        .metrics
        .events
        .iter()
        .find(|e| &e.1 == r2 && e.2.starts_with("lost"))
        .map(|e| e.0)
        .expect("R2 counts itself lost");
    println!("camera_dark: dark at 40 s, R2 lost at {lost_at:.1} s");
    assert!(
        (40.0..70.0).contains(&lost_at),
        "q fell too slowly or too soon: lost at {lost_at}"
    );
    assert!(
        !sim.metrics
            .events
            .iter()
            .any(|e| &e.1 == r2 && e.2.starts_with("found")),
        "a robot without a camera cannot find itself again"
    );
    // Lost, it stays where it stopped.
    let index = sim.robots.iter().position(|r| &r.name == r2).unwrap();
    let path: Vec<(f64, f64)> = sim
        .metrics
        .trajectories
        .iter()
        .filter(|t| t.robot == index && t.t >= lost_at + 2.0)
        .map(|t| (t.truth.0, t.truth.1))
        .collect();
    let moved = path
        .iter()
        .map(|p| (p.0 - path[0].0).hypot(p.1 - path[0].1))
        .fold(0.0, f64::max);
    assert!(moved < 0.05, "R2 drove {moved} m while lost");
    let worst = worst_error_over_last(&sim, 30.0);
    assert!(
        worst <= sim.scenario.stop.converged_m,
        "the team lost its formation: {worst} m"
    );
    assert_eq!(sim.metrics.collisions, 0);
}
