//! A lost robot with nowhere to go searches (`firmware_core::controller` search): a robot whose
//! belief is lost from the start, with the one landmark beyond its camera's reach in any
//! direction, finds it within the time the search's pattern bounds.

use host_sim::scenario::Scenario;
use host_sim::sim::Simulation;
use host_sim::world::body::BodySpec;

/// The camera's landmark range in the simulator's robots, metres (the search's spacing).
const SEE_RANGE_M: f64 = 8.0;

/// One robot lost from the start (its start spread wider than its camera sees), on an open field
/// with one landmark `distance` metres away at `bearing`.
fn scene(bearing: f64, distance: f64, laser: bool, seed: u64, duration_s: f64) -> String {
    let (x, y) = (distance * bearing.cos(), distance * bearing.sin());
    let laser = if laser { "laser = {}" } else { "" };
    format!(
        r#"
name = "lost-search"
seed = {seed}
duration_s = {duration_s}
mode = "goals"

[[robots]]
name = "R"
role = "independent"
body = "pioneer"
start = [0.0, 0.0, 0.0]
start_sigma_m = {sigma}
goal = [0.0, 0.0]
{laser}

[[landmarks]]
id = 0
x = {x:.3}
y = {y:.3}
"#,
        sigma = SEE_RANGE_M,
    )
}

/// The search's bound for a landmark `distance` away: the spiral has swept every point within
/// k·s once its first (2k+1)² stations are done (s the spacing, k = ⌈distance / s⌉), and each
/// station costs at most 2·s of driving (then it is given up) and one full turn.
fn bound_s(distance: f64) -> f64 {
    let s = SEE_RANGE_M;
    let k = (distance / s).ceil();
    let stations = (2.0 * k + 1.0).powi(2);
    let body = BodySpec::PIONEER;
    stations * (2.0 * s / body.max_speed + std::f64::consts::TAU / body.max_turn_rate)
}

fn first_sighting_s(toml: &str) -> Option<f64> {
    let scenario = Scenario::parse(toml).expect("a valid scene");
    let seed = scenario.seed;
    let mut sim = Simulation::new(scenario, seed).expect("sets up");
    sim.record = false;
    let total = (sim.scenario.duration_s / sim.scenario.dt_s).round() as u64;
    for _ in 0..total {
        sim.step();
        if sim.robots[0].firmware.stats().sightings_used > 0 {
            return Some(sim.time());
        }
    }
    None
}

#[test]
fn a_lost_robot_with_a_laser_finds_a_landmark_beyond_its_reach() {
    // Bearings round the compass and distances from just beyond the camera's reach to twice it.
    let mut worst: f64 = 0.0;
    for k in 0..8 {
        let bearing = k as f64 * std::f64::consts::TAU / 8.0 + 0.3;
        let distance = SEE_RANGE_M * (1.2 + 0.1 * k as f64);
        let bound = bound_s(distance);
        let found = first_sighting_s(&scene(bearing, distance, true, k + 1, bound));
        let t = found.unwrap_or_else(|| {
            panic!("bearing {bearing:.2} rad, {distance:.1} m: not found within {bound:.0} s")
        });
        worst = worst.max(t / bound);
    }
    assert!(worst <= 1.0, "{worst}");
}

#[test]
fn a_lost_robot_without_a_laser_does_not_drive() {
    // It could not place what it would drive into: it turns in place, looking round.
    let toml = scene(0.5, 1.5 * SEE_RANGE_M, false, 3, 60.0);
    let scenario = Scenario::parse(&toml).expect("a valid scene");
    let seed = scenario.seed;
    let mut sim = Simulation::new(scenario, seed).expect("sets up");
    sim.record = false;
    sim.run(|_| {});
    let p = sim.world.bodies[0].position;
    assert!(p.norm() < 0.05, "drove to {p:?}");
    assert_eq!(sim.robots[0].firmware.stats().sightings_used, 0);
}
