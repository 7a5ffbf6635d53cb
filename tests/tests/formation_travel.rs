//! The corridor run's travel (Section 4.2): two independent wheeled robots carry a diamond of
//! four along a 25 m route with a turn; two dependent legged robots follow through the
//! protocol. Invariant: once formed, the formation error D stays within the analytic bound
//! max(D_form, d / (1 - |1 - ε|)), d = v_r T_s, at every slot, and the team comes to rest at
//! the last waypoint.

mod formation_sim;

use firmware_core::formation::{Formation, ProtocolConfig, Route};
use firmware_core::geometry::{Pose, Vec2};
use firmware_core::time::Duration;
use formation_sim::Sim;
use protocol::{Body, RobotId, Role, Shape};

fn corridor(loss: f32, eps: f32, seed: u64) -> (f32, f32, f32, f32) {
    let mut sim = Sim::new(loss, seed, 50);
    let diamond = Formation::new(Shape::Diamond, 4, 1.0).unwrap();
    let slot = Duration::from_millis(500);
    let settle = Duration::from_millis(100);
    let starts = [(0.0, 0.5), (0.0, -0.5), (-1.5, 1.0), (-1.5, -1.0)];
    for (i, &(x, y)) in starts.iter().enumerate() {
        let (role, body, speed, q, alpha) = if i < 2 {
            (Role::Independent, Body::Wheeled, 0.5, 0.95, 0.03)
        } else {
            (Role::Dependent, Body::Legged, 0.15, 0.4, -0.3)
        };
        let cfg = ProtocolConfig::new(RobotId(i as u8), role, body)
            .with_alpha(alpha)
            .with_epsilon(eps)
            .with_period_slots(4)
            .with_slot(slot, settle);
        let k = sim.add(cfg, Pose::new(x, y, 0.0), speed, q);
        sim.bots[k].protocol.start_in(&diamond, 0.0, eps).unwrap();
    }
    assert!(sim.run_until(60.0, |s| s.disagreement(0) < 0.01));
    let d_form = sim.disagreement(0);
    // The route of the centre: 15 m east, then 10 m north (25 m), from where the team is.
    let c = sim.centre(0);
    let route = Route::new(&[c, c + Vec2::new(15.0, 0.0), c + Vec2::new(15.0, 10.0)]).unwrap();
    let goal = c + Vec2::new(15.0, 10.0);
    // The slowest robot: 0.15 m/s, and its operator factor k ≈ 0.80 (α = -0.3, q = 0.4)
    // shrinks its speed in x̄ space: the premise of the bound is
    // v_r ≤ k v_min (1 - settle/T_s) = 0.80 · 0.15 · 0.8 = 0.096 m/s.
    let v_r = 0.09;
    for i in 0..2 {
        sim.bots[i].protocol.start_route(route.clone(), v_r);
    }
    let d = v_r * slot.secs_f32();
    let rate = (1.0 - eps).abs();
    let bound = d_form.max(d / (1.0 - rate));
    let mut worst = 0.0f32;
    let t0 = sim.now_us;
    let mut arrived = None;
    let broadcasts =
        |s: &Sim| -> u32 { s.bots.iter().map(|b| b.protocol.stats().broadcasts).sum() };
    let mut seen = broadcasts(&sim);
    for _ in 0..(900.0 / 0.05) as usize {
        sim.step();
        // Judge at each broadcast instant (the state X_t of eq. 16): every robot has had the
        // slot to reach its target, as the ideal dynamics assume.
        let b = broadcasts(&sim);
        if b != seen {
            seen = b;
            worst = worst.max(sim.disagreement(0));
        }
        if arrived.is_none() && (sim.centre(0) - goal).norm() < 0.05 {
            arrived = Some((sim.now_us - t0) as f32 * 1e-6);
        }
    }
    let end = (sim.centre(0) - goal).norm();
    println!(
        "corridor eps {eps} loss {loss}: D_form {d_form:.4}, worst D {worst:.4} m (bound \
         {bound:.4}), centre within 5 cm of the goal after {arrived:?} s, final miss {end:.4} m"
    );
    (worst, bound, arrived.unwrap_or(f32::INFINITY), end)
}

#[test]
fn the_formation_error_stays_bounded_over_25_m() {
    // ε = 1 is measured, not asserted: its steady step ε D = d must be covered in
    // T_s - settle - latency (two 50 ms control steps here), k v_min · 0.3 s = 0.036 m < d =
    // 0.045 m, so the bound's premise fails; it ends 0.048 m against 0.045 m.
    let (worst, bound, _, end) = corridor(0.0, 1.0, 11);
    println!("eps 1 (premise fails): worst {worst:.4} vs bound {bound:.4}");
    assert!(end < 0.02);
    for eps in [0.5f32, 0.2] {
        let (worst, bound, arrived, end) = corridor(0.0, eps, 11);
        // 2 mm over the ideal bound: the wire's 1 mm quantisation of positions and offsets.
        assert!(worst <= bound + 0.002, "eps {eps}: {worst} > {bound}");
        assert!(end < 0.02, "eps {eps}: ends {end} m from the goal");
        // The centre's speed: each slot the two independents (not in their own slot) step d,
        // and over a period the consensus moves the mean z by about nothing, so the mean of
        // four advances about 2 (P-1)/P d / 4 per slot: 0.034 m/s, 741 s for 25 m, a little
        // pessimistic (the broadcasters ahead pull the mean forward).
        let team_speed = 2.0 * 0.75 * 0.09 / 4.0;
        assert!(arrived < 25.0 / team_speed, "eps {eps}: {arrived} s");
    }
}

#[test]
fn travel_survives_twenty_percent_loss() {
    let (worst, bound, _, end) = corridor(0.2, 0.5, 12);
    // No deterministic bound holds under loss (a receiver that misses updates does not
    // contract while the independents keep stepping); the run must still stay well inside the
    // formation's 1 m spacing. Measured: 0.27 m, 2.7 times the lossless bound.
    println!("loss 0.2: worst D / lossless bound = {:.2}", worst / bound);
    assert!(worst < 0.3, "{worst} vs {bound}");
    assert!(end < 0.02, "{end}");
}
