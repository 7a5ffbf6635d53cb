//! Regression: a team travelling in formation close to a wall keeps moving on.
//!
//! Invariant guarded: in `scenarios/wall_travel.toml` (the corridor run without its obstacles, the
//! column's route 0.75 m from the lower wall, so every teammate is within one cluster of the wall
//! for the avoider) the team's centre advances along the route without falling back, reaches the
//! route's end in about the time the same team needs in the middle of the corridor, and nothing
//! touches.
//!
//! The failure it guards against: the avoider's second engagement pass looked a full look-ahead
//! beyond the goal, so a robot 0.2 m from its target engaged the teammate 1.5 m ahead; that
//! teammate is one cluster with the wall, and the road rule (teammates are rounded
//! counter-clockwise) sent the robot round the wall the wrong way, backward along it (the same
//! happened to a robot legitimately avoiding a teammate by the wall). With position feedback
//! (eq. 10 from the current estimate) the whole team followed: it stalled at x ≈ 14 and drifted
//! back for the rest of the run (400 s, 92 contacts).
//!
//! The run is the scenario's seed (10), deterministic. Its dependent robots take their pose from a
//! tracker: with their own filter, the one at the column's tail, which sees its teammates' markers
//! nearly in line ahead, lets its lateral estimate drift by 0.6 m or more on some seeds and walks
//! into the wall it believes 0.75 m away, a localization matter this test does not isolate.

use host_sim::scenario::Scenario;
use host_sim::sim::Simulation;
use std::path::PathBuf;

/// The run, stepped by hand: the team's true centre at every control step.
#[test]
fn a_column_along_a_wall_travels_to_the_end_of_its_route() {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../scenarios/wall_travel.toml");
    let scenario = Scenario::load(&path).expect("scenario loads");
    let seed = scenario.seed;
    let duration = scenario.duration_s;
    let mut sim = Simulation::new(scenario, seed).expect("simulation builds");
    sim.record = false;

    // From the time the column has formed (measured: assembled at 17 s, moving by 30 s).
    const WATCH_FROM_S: f64 = 30.0;
    // The centre never falls back more than this behind the farthest it reached...
    const PULLBACK_M: f64 = 0.25;
    // ... and gains GAIN_M at least every STALL_S (the route speed is 0.2 m/s: 2.5 s nominally).
    const GAIN_M: f64 = 0.5;
    const STALL_S: f64 = 15.0;
    // The route's end is reached by then (measured: 166.6 s; 160.5 s with the route in the middle
    // of the corridor).
    const ARRIVE_BY_S: f64 = 200.0;

    let mut farthest = f64::NEG_INFINITY;
    let mut mark = f64::NEG_INFINITY;
    let mut gained_at = WATCH_FROM_S;
    let mut worst_pullback = 0.0f64;
    let mut longest_stall = 0.0f64;
    let mut arrived = false;
    while sim.time() < duration {
        if sim.step() {
            arrived = true;
            break;
        }
        let t = sim.time();
        if t < WATCH_FROM_S {
            continue;
        }
        let bodies = &sim.world.bodies;
        let centre = bodies.iter().map(|b| b.position.x).sum::<f64>() / bodies.len() as f64;
        if centre >= mark + GAIN_M || mark == f64::NEG_INFINITY {
            mark = centre;
            gained_at = t;
        }
        farthest = farthest.max(centre);
        worst_pullback = worst_pullback.max(farthest - centre);
        longest_stall = longest_stall.max(t - gained_at);
        assert!(
            farthest - centre <= PULLBACK_M,
            "t = {t:.1} s: the team's centre fell back to x = {centre:.2} from {farthest:.2}"
        );
        assert!(
            t - gained_at <= STALL_S,
            "t = {t:.1} s: the team's centre has not gained {GAIN_M} m for {:.1} s (x = {centre:.2})",
            t - gained_at
        );
    }
    let t = sim.time();
    let collisions = sim.world.collisions;
    println!(
        "wall travel: at the route's end {arrived} at {t:.1} s, {collisions} contacts, longest \
         stall {longest_stall:.1} s, worst fall-back {worst_pullback:.2} m"
    );
    assert!(
        arrived,
        "the team did not reach the route's end in {duration} s"
    );
    assert!(t <= ARRIVE_BY_S, "the team took {t:.1} s");
    assert_eq!(collisions, 0, "bodies touched");
}
