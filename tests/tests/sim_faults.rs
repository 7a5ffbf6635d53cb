//! The fault suite of the simulator: every scenario in `scenarios/faults/` runs the real firmware
//! and asserts its outcome. Nobody collides in any of them. Each test asserts that the team
//! first formed before its fault, and judges a window of the run sample by sample, every
//! sample with a formation error over the robots it names: a team that never forms, or a
//! window without samples, fails.

use std::path::PathBuf;

use host_sim::scenario::Scenario;
use host_sim::sim::Simulation;
use host_sim::sim::metrics::Sample;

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

/// What a window of the run's series shows: the worst disagreement on the formation's centre
/// (x̄ - f, or from true positions), over how many samples, with at least how many robots
/// placed in each.
#[derive(Debug)]
struct Judged {
    worst: f64,
    samples: usize,
    fewest_placed: usize,
}

/// The series from `from` s to the end, judged with `error` (x̄ or true). Every sample of the
/// window must carry a formation error: a window where the team has no formation is not a
/// window of small errors.
fn judge(sim: &Simulation, from: f64, error: impl Fn(&Sample) -> Option<f64>) -> Judged {
    let window: Vec<&Sample> = sim.metrics.series.iter().filter(|s| s.t >= from).collect();
    let mut worst: f64 = 0.0;
    for s in &window {
        let e = error(s).unwrap_or_else(|| panic!("no formation error at {:.2} s", s.t));
        worst = worst.max(e);
    }
    Judged {
        worst,
        samples: window.len(),
        fewest_placed: window.iter().map(|s| s.placed).min().unwrap_or(0),
    }
}

/// The last `secs` seconds, x̄ sense, asserting the window holds every control step and that
/// each sample measured `robots` robots.
fn judge_last(sim: &Simulation, secs: f64, robots: usize) -> Judged {
    let j = judge(sim, sim.metrics.duration_s - secs, |s| s.error_bar);
    assert_window(sim, &j, secs, robots);
    j
}

fn assert_window(sim: &Simulation, j: &Judged, secs: f64, robots: usize) {
    let expected = (secs * sim.scenario.control_hz) as usize;
    assert!(
        j.samples + 1 >= expected,
        "judged {} samples, expected {expected} over {secs} s",
        j.samples
    );
    assert_eq!(
        j.fewest_placed, robots,
        "a sample measured {} robots, not {robots}",
        j.fewest_placed
    );
}

/// When the scenario's first fault strikes, seconds.
fn first_fault_s(sim: &Simulation) -> f64 {
    sim.scenario
        .faults
        .iter()
        .map(|f| f.at_s)
        .min_by(f64::total_cmp)
        .expect("a fault scenario has a fault")
}

/// When the whole team (`robots` robots) first stood in formation (x̄ disagreement within the
/// scenario's converged_m), which must be before `fault_s`: a fault test shows the team
/// recovering what it had.
fn formed_before(sim: &Simulation, fault_s: f64, robots: usize) -> f64 {
    let threshold = sim.scenario.stop.converged_m;
    let t = sim
        .metrics
        .series
        .iter()
        .find(|s| s.placed == robots && s.error_bar.is_some_and(|e| e <= threshold))
        .map(|s| s.t)
        .unwrap_or_else(|| panic!("the team of {robots} never formed (within {threshold} m)"));
    assert!(
        t < fault_s,
        "the team formed only at {t:.1} s, after the fault at {fault_s} s"
    );
    t
}

#[test]
fn survivors_converge_when_a_robot_dies() {
    let sim = run("robot_dies");
    let dead = sim.robots.iter().position(|r| r.name == "R3").unwrap();
    assert!(!sim.world.bodies[dead].alive);
    let formed = formed_before(&sim, first_fault_s(&sim), 6);
    let j = judge_last(&sim, 30.0, 5);
    println!(
        "robot_dies: formed at {formed:.1} s; worst x̄ disagreement of the 5 survivors over the \
         last 30 s: {:.3} m ({} samples)",
        j.worst, j.samples
    );
    assert!(
        j.worst <= sim.scenario.stop.converged_m,
        "survivors disagree by {} m",
        j.worst
    );
    // The dead robot was dropped from every survivor's schedule.
    for r in sim.robots.iter().filter(|r| r.index != dead) {
        let drops = r.firmware.protocol().stats().drops;
        assert!(drops >= 1, "{} never dropped R3", r.name);
    }
    assert_eq!(sim.metrics.collisions, 0);
}

#[test]
fn the_team_holds_its_formation_through_30_percent_loss() {
    let sim = run("loss30");
    // Lossy from the start: the team must have formed before the judged window.
    let formed = formed_before(&sim, sim.metrics.duration_s - 60.0, 6);
    let j = judge_last(&sim, 60.0, 6);
    let worst = j.worst;
    let accepted: u64 = sim
        .robots
        .iter()
        .map(|r| r.firmware.rx_stats().accepted as u64)
        .sum();
    println!(
        "loss30: formed at {formed:.1} s; worst x̄ disagreement over the last 60 s: {worst:.3} m \
         ({} samples; {accepted} frames accepted)",
        j.samples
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
    let rows_after = sim
        .metrics
        .trajectories
        .iter()
        .filter(|row| row.robot == r2 && row.t >= 60.0)
        .count();
    assert!(
        rows_after > 100,
        "only {rows_after} rows of R2 from 60 s on"
    );
    println!(
        "kidnap: R2's worst position error from 60 s on: {bad_after:.3} m ({rows_after} rows)"
    );
    assert!(bad_after < 0.3, "R2 did not recover: error {bad_after} m");
    let formed = formed_before(&sim, first_fault_s(&sim), 4);
    let j = judge(&sim, sim.metrics.duration_s - 10.0, |s| s.error_true);
    assert_window(&sim, &j, 10.0, 4);
    println!(
        "kidnap: formed at {formed:.1} s; worst true-position disagreement over the last 10 s: \
         {:.3} m ({} samples)",
        j.worst, j.samples
    );
    assert!(j.worst < 0.5, "the team did not re-form: {} m", j.worst);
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
    let formed = formed_before(&sim, first_fault_s(&sim), 4);
    assert!(formed < dark_at);
    // R2 keeps its slot: the window judges all four.
    let j = judge_last(&sim, 30.0, 4);
    println!(
        "camera_dark: formed at {formed:.1} s; worst x̄ disagreement of the 4 over the last 30 s: \
         {:.3} m ({} samples)",
        j.worst, j.samples
    );
    assert!(
        j.worst <= sim.scenario.stop.converged_m,
        "the team lost its formation: {} m",
        j.worst
    );
    assert_eq!(sim.metrics.collisions, 0);
}
