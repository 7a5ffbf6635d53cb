//! The laser never hides a real robot, and contacts are handled (issue 22), with the whole
//! firmware in host-sim's world:
//!
//! - a teammate whose belief is 0.3-0.5 m off crosses a laser robot's path: they do not touch,
//!   and keep at least half the safety margin, over a family of crossings (both ways across,
//!   errors toward and away from the laser robot's path, earlier and later meetings);
//! - the same with the roles swapped: the laser robot's belief is off;
//! - two robots pinned together, each believing the other a metre to the side, are separated
//!   within a few seconds, say so, and do not go on pushing;
//! - a target inside an obstacle is reported once, not retried;
//! - a robot with neither laser nor radio stops and says so; robots with lasers and no radio
//!   still avoid each other (issue 14, items 1 and 3).
//!
//! Beliefs are made wrong with the tracker's multiplicative bias: a robot at distance d from the
//! origin believes itself at (1 + bias)·d, so near the crossing point, 5 m from the origin, a bias
//! of ±e/5 puts its belief e metres off along the line from the origin.

use host_sim::scenario::Scenario;
use host_sim::sim::Simulation;

/// A crossing: the laser robot W drives along the x axis direction `psi` (degrees) through the
/// point (0, 5); the teammate M (an Aibo without a laser) crosses at right angles `side` (+1 or
/// −1), starting `dm` metres before the crossing.
fn crossing(psi: f64, side: f64, dm: f64, w_bias: f64, m_bias: f64) -> String {
    let c = (0.0f64, 5.0f64);
    let p = psi.to_radians();
    let q = (psi + 90.0 * side).to_radians();
    let (w0, w1) = (
        (c.0 - 4.0 * p.cos(), c.1 - 4.0 * p.sin()),
        (c.0 + 4.0 * p.cos(), c.1 + 4.0 * p.sin()),
    );
    let (m0, m1) = (
        (c.0 - dm * q.cos(), c.1 - dm * q.sin()),
        (c.0 + 3.0 * q.cos(), c.1 + 3.0 * q.sin()),
    );
    format!(
        r#"name = "crossing"
duration_s = 40
control_hz = 20
mode = "goals"
[[robots]]
name = "W"
role = "independent"
body = "pioneer"
start = {{ x = {:.3}, y = {:.3}, theta_deg = {psi} }}
goal = {{ x = {:.3}, y = {:.3} }}
laser = {{}}
localization = {{ tracker = {{ noise_m = 0.01, bias = {w_bias} }} }}
[[robots]]
name = "M"
role = "dependent"
body = "aibo"
start = {{ x = {:.3}, y = {:.3}, theta_deg = {} }}
goal = {{ x = {:.3}, y = {:.3} }}
localization = {{ tracker = {{ noise_m = 0.01, bias = {m_bias} }} }}
"#,
        w0.0,
        w0.1,
        w1.0,
        w1.1,
        m0.0,
        m0.1,
        psi + 90.0 * side,
        m1.0,
        m1.1
    )
}

fn run(text: &str) -> Simulation {
    let scenario = Scenario::parse(text).expect("a valid scenario");
    let seed = scenario.seed;
    let mut sim = Simulation::new(scenario, seed).expect("sets up");
    sim.run(|_| {});
    sim
}

/// A scene in "goals" mode: its header, then `robots` (from [`robot`]), then `rest` (obstacles).
fn goals_scene(name: &str, robots: &[String], rest: &str) -> String {
    format!(
        "name = \"{name}\"\nduration_s = 40\ncontrol_hz = 20\nmode = \"goals\"\n{}{rest}",
        robots.concat()
    )
}

/// A dependent robot without a laser on the tracker, its belief off by the multiplicative
/// `bias`: start (x, y, heading in degrees) and goal.
fn robot(name: &str, body: &str, start: (f64, f64, f64), goal: (f64, f64), bias: f64) -> String {
    format!(
        r#"[[robots]]
name = "{name}"
role = "dependent"
body = "{body}"
start = {{ x = {:.3}, y = {:.3}, theta_deg = {:.1} }}
goal = {{ x = {:.3}, y = {:.3} }}
localization = {{ tracker = {{ noise_m = 0.01, bias = {bias} }} }}
"#,
        start.0, start.1, start.2, goal.0, goal.1
    )
}

/// The least gap between the two bodies over the run (from the recorded trajectories).
fn least_gap(sim: &Simulation) -> f64 {
    let rows = &sim.metrics.trajectories;
    let radii: Vec<f64> = sim.world.bodies.iter().map(|b| b.spec.radius).collect();
    let mut best = f64::INFINITY;
    for pair in rows.chunks(2) {
        if let [a, b] = pair
            && a.t == b.t
            && a.robot != b.robot
        {
            let d = ((a.truth.0 - b.truth.0).powi(2) + (a.truth.1 - b.truth.1).powi(2)).sqrt();
            best = best.min(d - radii[a.robot] - radii[b.robot]);
        }
    }
    best
}

fn events(sim: &Simulation, what: &str) -> usize {
    sim.metrics
        .events
        .iter()
        .filter(|e| e.2.contains(what))
        .count()
}

/// The least gap two crossing robots must keep, metres: half the avoider's safety margin (no
/// touch, and room for a body's lag behind its command).
const KEEP_M: f64 = 0.05;

/// The family of crossings, for an error of the laser robot (`laser_off`) or of the teammate.
fn crossings(laser_off: bool) {
    let mut worst = f64::INFINITY;
    let mut touched = Vec::new();
    for psi in [0.0, 180.0] {
        for side in [1.0, -1.0] {
            for error in [0.3, 0.4, 0.5] {
                for sign in [1.0, -1.0] {
                    for dm in [1.0, 1.3] {
                        let bias = sign * error / 5.0;
                        let (wb, mb) = if laser_off { (bias, 0.0) } else { (0.0, bias) };
                        let sim = run(&crossing(psi, side, dm, wb, mb));
                        let gap = least_gap(&sim);
                        worst = worst.min(gap);
                        if sim.metrics.collisions > 0 || gap < KEEP_M {
                            touched.push((psi, side, error, sign, dm, gap));
                        }
                    }
                }
            }
        }
    }
    println!(
        "crossings with the {} off: least gap {worst:.3} m; touched in {:?}",
        if laser_off {
            "laser robot's belief"
        } else {
            "teammate's belief"
        },
        touched
    );
    assert!(touched.is_empty(), "touched: {touched:?}");
}

#[test]
fn a_teammate_with_a_wrong_belief_crosses_a_laser_robots_path_untouched() {
    crossings(false);
}

#[test]
fn a_laser_robot_with_a_wrong_belief_crosses_a_teammates_path_untouched() {
    crossings(true);
}

/// Half the distance between the pinned pair's centres: 1 mm more than an Aibo's radius, so
/// that the scene's placer (which refuses starts that overlap, and a decimal centre's rounding
/// can make two exactly touching bodies overlap by 10⁻¹⁶ m) takes it; they touch in the first
/// control step.
const PRESSED_M: f64 = 0.1505;

/// Two Aibos pressed together, each driving to a goal behind the other, each believing the other
/// a metre to the side (their beliefs are 0.5 m off in opposite directions): the bumpers feel
/// it, both back off, and they pass.
#[test]
fn a_pinned_pair_is_separated_within_a_few_seconds() {
    for (x, y) in [(0.0, 5.0), (5.0, 0.0), (-3.5, 3.5)] {
        let text = goals_scene(
            "pinned",
            &[
                robot("A", "aibo", (x - PRESSED_M, y, 0.0), (x + 3.0, y), 0.1),
                robot("B", "aibo", (x + PRESSED_M, y, 180.0), (x - 3.0, y), -0.1),
            ],
            "",
        );
        let sim = run(&text);
        // The gap over time, from the trajectories (every 0.1 s, both robots a row each).
        let separated_at = sim
            .metrics
            .trajectories
            .chunks(2)
            .filter_map(|pair| match pair {
                [a, b] if a.t == b.t => {
                    let d =
                        ((a.truth.0 - b.truth.0).powi(2) + (a.truth.1 - b.truth.1).powi(2)).sqrt();
                    Some((a.t, d - 0.3))
                }
                _ => None,
            })
            .find(|&(_, gap)| gap > 0.05)
            .map(|(t, _)| t);
        println!(
            "pinned at ({x}, {y}): separated by 5 cm at {separated_at:?} s; {} contacts reported \
             again, {} pinned, {} collisions",
            events(&sim, "touched the same body again"),
            events(&sim, "pinned"),
            sim.metrics.collisions
        );
        assert!(
            separated_at.is_some_and(|t| t <= 4.0),
            "still together: {separated_at:?}"
        );
        // Not left pushing: the world counts a contact that goes on as one collision, and each
        // new touch after a second apart as another; a handful at most.
        assert!(
            sim.metrics.collisions <= 3,
            "{} collisions",
            sim.metrics.collisions
        );
    }
}

/// A goal inside a post's safety circle: reported once; the robot goes as near as it keeps its
/// margin, and stays. The scene's placer refuses a goal whose body would overlap the post, so the
/// goal lies in the band the avoider keeps free (post radius 0.5 m, Pioneer 0.25 m, safety
/// margin 0.1 m: the goal 0.8 m from the post's centre, 0.05 m inside the margin).
#[test]
fn a_goal_inside_an_obstacle_is_reported_once() {
    let sim = run(r#"name = "blocked"
duration_s = 60
control_hz = 20
mode = "goals"
[[robots]]
name = "W"
role = "independent"
body = "pioneer"
start = { x = 0.0, y = 0.0, theta_deg = 0 }
goal = { x = 4.0, y = 0.0 }
localization = { tracker = { noise_m = 0.01 } }
[[obstacles]]
circle = { x = 4.8, y = 0.0, r = 0.5 }
"#);
    let reported = events(&sim, "target inside an obstacle");
    println!("goal in a post: reported {reported} times");
    assert_eq!(reported, 1);
    assert_eq!(sim.metrics.collisions, 0);
}

/// With the radio off, a robot without a laser stops and says so; two robots with lasers cross
/// each other's ways avoiding what their lasers see (the tracker's velocities), without touching.
#[test]
fn without_the_radio_lasers_avoid_and_the_blind_stop() {
    let sim = run(r#"name = "radio_off"
duration_s = 40
control_hz = 20
mode = "goals"
[radio]
loss = 1.0
[[robots]]
name = "W1"
role = "independent"
body = "pioneer"
start = { x = -4.0, y = 0.0, theta_deg = 0 }
goal = { x = 4.0, y = 0.0 }
laser = {}
localization = { tracker = { noise_m = 0.01 } }
[[robots]]
name = "W2"
role = "independent"
body = "pioneer"
start = { x = 4.0, y = 0.2, theta_deg = 180 }
goal = { x = -4.0, y = 0.2 }
laser = {}
localization = { tracker = { noise_m = 0.01 } }
[[robots]]
name = "L"
role = "dependent"
body = "aibo"
start = { x = 0.0, y = -4.0, theta_deg = 90 }
goal = { x = 0.0, y = -1.5 }
localization = { tracker = { noise_m = 0.01 } }
"#);
    let blind = events(&sim, "blind");
    let l = sim.robots.iter().position(|r| r.name == "L").unwrap();
    let moved = sim.world.bodies[l].position.y + 4.0;
    println!(
        "radio off: {} collisions, L blind {blind} times, moved {moved:.2} m",
        sim.metrics.collisions
    );
    assert_eq!(sim.metrics.collisions, 0);
    assert_eq!(blind, 1);
    assert!(moved < 0.3, "the blind robot drove on: {moved} m");
}

/// A robot without a laser whose goal lies, in truth, where a parked teammate stands, though in
/// the beliefs the teammate is `error` metres beyond it: it touches the teammate once, and not
/// again. The touch measured where the teammate is; the goal is then kept outside it. Over a
/// family: errors of 0.3-0.5 m, approaches from three sides, an Aibo and a Pioneer without a
/// laser as the mover, the teammate on three bearings from the origin (its belief is off along
/// that bearing).
#[test]
fn a_touched_teammate_is_not_touched_again() {
    let mut repeated = Vec::new();
    for bearing in [90.0f64, 30.0, 200.0] {
        let r_hat = (bearing.to_radians().cos(), bearing.to_radians().sin());
        let parked = (5.0 * r_hat.0, 5.0 * r_hat.1);
        for error in [0.3, 0.4, 0.5] {
            let bias = error / 5.0;
            // The goal 0.2 m from the teammate's centre, on the side away from its belief: an
            // Aibo there overlaps it; in the beliefs the gap is 0.2 m + the error.
            let goal = (parked.0 - 0.2 * r_hat.0, parked.1 - 0.2 * r_hat.1);
            for approach in [0.0f64, 90.0, 180.0] {
                let a = (bearing + 180.0 + approach - 90.0).to_radians();
                let start = (goal.0 - 2.5 * a.cos(), goal.1 - 2.5 * a.sin());
                for body in ["aibo", "pioneer"] {
                    let heading = a.to_degrees().rem_euclid(360.0);
                    let text = goals_scene(
                        "retouch",
                        &[
                            robot(
                                "T",
                                "aibo",
                                (parked.0, parked.1, 0.0),
                                (parked.0 * (1.0 + bias), parked.1 * (1.0 + bias)),
                                bias,
                            ),
                            robot("M", body, (start.0, start.1, heading), goal, 0.0),
                        ],
                        "",
                    );
                    let sim = run(&text);
                    if sim.metrics.collisions > 1 {
                        repeated.push((bearing, error, approach, body, sim.metrics.collisions));
                    }
                }
            }
        }
    }
    println!("touched the same teammate again in {repeated:?}");
    assert!(repeated.is_empty(), "touched again: {repeated:?}");
}

/// A robot without a laser whose belief is `error` metres off along the line from the origin,
/// with its goal just clear of a pillar in its belief and so, in truth, against it: it touches
/// the pillar once, and not again. The touch measured the robot's own error; the pillar is then
/// avoided where the touch put it, the whole of it, not only the touch point. Over a family:
/// errors of 0.3-0.5 m, approaches from three sides, an Aibo and a Pioneer without a laser, the
/// pillar on three bearings from the origin.
#[test]
fn a_touched_pillar_is_not_touched_again() {
    let mut repeated = Vec::new();
    for bearing in [90.0f64, 30.0, 200.0] {
        let r_hat = (bearing.to_radians().cos(), bearing.to_radians().sin());
        let pillar = (5.0 * r_hat.0, 5.0 * r_hat.1);
        for error in [0.3, 0.4, 0.5] {
            for body in ["aibo", "pioneer"] {
                let radius = if body == "aibo" { 0.15 } else { 0.25 };
                // Clear of the pillar by 0.15 m in the belief; the robot's belief runs `error`
                // ahead of it along r̂ there, so it stops `error` short: against the pillar.
                let clear = 0.4 + radius + 0.15;
                let goal = (pillar.0 + clear * r_hat.0, pillar.1 + clear * r_hat.1);
                let bias = error / (5.0 + clear);
                for approach in [0.0f64, 90.0, 270.0] {
                    let a = (bearing + approach).to_radians();
                    let start = (goal.0 + 2.5 * a.cos(), goal.1 + 2.5 * a.sin());
                    let heading = (a.to_degrees() + 180.0).rem_euclid(360.0);
                    let text = goals_scene(
                        "pillar",
                        &[robot("M", body, (start.0, start.1, heading), goal, bias)],
                        &format!(
                            "[[obstacles]]\ncircle = {{ x = {:.3}, y = {:.3}, r = 0.4 }}\n",
                            pillar.0, pillar.1
                        ),
                    );
                    let sim = run(&text);
                    let touches = events(&sim, "collision with");
                    if touches > 1 {
                        repeated.push((bearing, error, approach, body, touches));
                    }
                }
            }
        }
    }
    println!("touched the pillar again in {repeated:?}");
    assert!(repeated.is_empty(), "touched again: {repeated:?}");
}
