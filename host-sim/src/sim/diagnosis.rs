//! Why a run did not converge, in words the run prints: what each robot's own counters and last
//! outputs say, so that a scene that cannot converge for a stated reason says which.

use super::Simulation;

/// The reasons the last formation did not converge, most basic first: robots that never used a
/// sighting (on a particle filter), robots lost or stuck at the end, robots the team never
/// heard from, and otherwise the formation error that remained. Empty if the run converged.
pub fn unconverged_reasons(sim: &Simulation) -> Vec<String> {
    let m = &sim.metrics;
    let threshold = sim.scenario.stop.converged_m;
    let from = m.formations.last().map_or(0.0, |f| f.0);
    if m.converged_at(threshold, from).is_some() {
        return Vec::new();
    }
    let mut blind = Vec::new();
    let mut lost = Vec::new();
    let mut stuck = Vec::new();
    let mut unplaced = Vec::new();
    for robot in &sim.robots {
        let (used, placed) = {
            let id = robot.firmware.id();
            let placed = id != protocol::RobotId::UNASSIGNED
                && robot.firmware.protocol().place_of(id).is_some();
            (robot.firmware.stats().sightings_used, placed)
        };
        if robot.senses.tracker.is_none() && used == 0 {
            blind.push(robot.name.as_str());
        }
        if robot.was_lost {
            lost.push(robot.name.as_str());
        }
        if robot.last.as_ref().is_some_and(|o| o.events.stuck) {
            stuck.push(robot.name.as_str());
        }
        if !placed {
            unplaced.push(robot.name.as_str());
        }
    }
    let mut reasons = Vec::new();
    let list = |names: &[&str]| names.join(", ");
    if !blind.is_empty() {
        reasons.push(format!(
            "saw no landmark or teammate in the whole run: {}",
            list(&blind)
        ));
    }
    if !lost.is_empty() {
        reasons.push(format!("lost at the end: {}", list(&lost)));
    }
    if !stuck.is_empty() {
        reasons.push(format!("stuck at the end: {}", list(&stuck)));
    }
    if !unplaced.is_empty() {
        reasons.push(format!(
            "without a place in the formation: {}",
            list(&unplaced)
        ));
    }
    let last = m.series.last();
    match last.and_then(|s| s.error_true) {
        Some(e) if reasons.is_empty() => reasons.push(format!(
            "still converging: formation error {e:.2} m against {threshold} m at {:.0} s",
            m.duration_s
        )),
        None if reasons.is_empty() => reasons.push("no formation was measured".into()),
        _ => {}
    }
    reasons
}
