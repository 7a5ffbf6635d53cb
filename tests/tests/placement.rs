//! Teammates placed by the laser (issue 20, collaborative localization): a robot whose laser
//! attributes a cluster to a less sure teammate tells it where it saw it, and the teammate's
//! filter takes that as a position fix. With the whole firmware in host-sim's world:
//!
//! - an Aibo that sees nothing (its camera's field of view a hair) walks past a Pioneer on its
//!   odometry alone (the simulator's default odometry noise, which the filter's motion model
//!   assumes), over a family of passes (sides, distances, seeds): with the Pioneer's laser
//!   its estimate stays within the association gate's cap of the truth in every pass, and over
//!   the family is at most half as far off as with the same Pioneer without a laser (no
//!   placements possible), which is the control. The control is compared over the family, not
//!   pass by pass: dead reckoning alone is sometimes lucky, and a lucky control says nothing of
//!   the placements.

use host_sim::scenario::Scenario;
use host_sim::sim::Simulation;

/// The Aibo walks along y = `side`·`offset` from x = −5 to x = 5 past the Pioneer at the origin,
/// which faces the Aibo's way (its laser sees the half-plane ahead).
fn pass(side: f64, offset: f64, laser: bool, seed: u64) -> String {
    let y = side * offset;
    let facing = 90.0 * side;
    let laser = if laser { "laser = {}" } else { "" };
    format!(
        r#"name = "placement"
seed = {seed}
duration_s = 70
control_hz = 20
mode = "goals"
[[robots]]
name = "W"
role = "independent"
body = "pioneer"
start = {{ x = 0.0, y = 0.0, theta_deg = {facing} }}
goal = {{ x = 0.0, y = 0.0 }}
{laser}
localization = {{ tracker = {{ noise_m = 0.01 }} }}
[[robots]]
name = "M"
role = "dependent"
body = "aibo"
start = {{ x = -5.0, y = {y:.3}, theta_deg = 0 }}
goal = {{ x = 5.0, y = {y:.3} }}
camera = {{ fov_deg = 0.01 }}
"#
    )
}

/// The Aibo's mean estimate error over the second half of the run, metres, and the placements
/// of it that it used.
fn late_error(toml: &str) -> (f64, u32) {
    let scenario = Scenario::parse(toml).expect("a valid scenario");
    let seed = scenario.seed;
    let mut sim = Simulation::new(scenario, seed).expect("sets up");
    sim.run(|_| {});
    let rows: Vec<_> = sim
        .metrics
        .trajectories
        .iter()
        .filter(|r| r.robot == 1)
        .collect();
    let half = rows.len() / 2;
    let late = &rows[half..];
    let sum: f64 = late
        .iter()
        .map(|r| ((r.estimate.0 - r.truth.0).powi(2) + (r.estimate.1 - r.truth.1).powi(2)).sqrt())
        .sum();
    (
        sum / late.len() as f64,
        sim.robots[1].firmware.stats().placements_used,
    )
}

/// The most the Controller takes a belief's error to be when it associates a cluster.
const ASSOCIATION_CAP_M: f64 = 0.5;

#[test]
fn a_robot_that_sees_nothing_is_kept_placed_by_a_teammates_laser() {
    let mut report = Vec::new();
    let mut cases = 0;
    let (mut sum_with, mut sum_without) = (0.0, 0.0);
    for (k, (side, offset)) in [(1.0, 1.0), (-1.0, 1.0), (1.0, 1.6), (-1.0, 2.2)]
        .into_iter()
        .enumerate()
    {
        for seed in 1..=3u64 {
            let seed = seed + 10 * k as u64;
            let (with, used) = late_error(&pass(side, offset, true, seed));
            let (without, none) = late_error(&pass(side, offset, false, seed));
            assert_eq!(none, 0, "placements without a laser");
            report.push(format!(
                "{side:+} {offset} seed {seed}: {with:.2} m ({used} placements) vs {without:.2} m"
            ));
            assert!(
                with < ASSOCIATION_CAP_M && used > 0,
                "placed {with:.2} m off ({used} placements used):\n{}",
                report.join("\n")
            );
            sum_with += with;
            sum_without += without;
            cases += 1;
        }
    }
    assert_eq!(cases, 12);
    assert!(
        sum_with <= 0.5 * sum_without,
        "placed {:.3} m off on average, unplaced {:.3} m:\n{}",
        sum_with / 12.0,
        sum_without / 12.0,
        report.join("\n")
    );
    eprintln!("{}", report.join("\n"));
}
