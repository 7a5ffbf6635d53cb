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
fn a_robot_whose_camera_goes_dark_is_uncertain_not_lost_and_the_team_holds() {
    // Lost is decided from the belief (firmware-core's controller/lost.rs), not from the time
    // since the last sighting: R2 dead-reckons in its place, its belief stays where it is and
    // agrees with nothing new, so it keeps its slot and broadcasts its (growing) uncertainty.
    let sim = run("camera_dark");
    let index = sim.robots.iter().position(|r| r.name == "R2").unwrap();
    let dark_at = 40.0;
    let judged: Vec<f64> = sim
        .metrics
        .trajectories
        .iter()
        .filter(|t| t.robot == index && t.t >= dark_at)
        .map(|t| (t.truth.0 - t.estimate.0).hypot(t.truth.1 - t.estimate.1))
        .collect();
    assert!(
        judged.len() > 100,
        "only {} samples of R2 after dark",
        judged.len()
    );
    let worst = judged.iter().copied().fold(0.0, f64::max);
    println!(
        "camera_dark: R2's worst position error after dark, over {} samples: {worst:.3} m",
        judged.len()
    );
    assert!(worst < 0.3, "R2's dead reckoning drifted {worst} m");
    let lost: Vec<_> = sim
        .metrics
        .events
        .iter()
        .filter(|e| e.1 == "R2" && e.2.starts_with("lost"))
        .collect();
    assert!(
        lost.is_empty(),
        "an accurate robot called itself lost: {lost:?}"
    );
    // The team formed before the camera went dark, and holds after.
    assert!(
        sim.metrics
            .converged_at(sim.scenario.stop.converged_m, 0.0)
            .is_some_and(|t| t < dark_at),
        "the team never formed before 40 s"
    );
    let worst = worst_error_over_last(&sim, 30.0);
    assert!(
        worst <= sim.scenario.stop.converged_m,
        "the team lost its formation: {worst} m"
    );
    assert_eq!(sim.metrics.collisions, 0);
}
