//! The scale benchmark's scene is one in which the team works: teams of ten Pioneers localize on
//! their cell's landmarks and form their circle without touching, so `host-sim bench` measures the
//! speed of a working system. (With four landmarks 11 m out the robots were off by 0.2 m and ten
//! of them bumped into each other three times in 20 s.)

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
