//! `formation::Protocol` end to end in a small seeded world: heterogeneous convergence, loss,
//! a robot that dies and rejoins, clock offsets and drift, slot claims, switches that happen
//! together under loss with the same least-squared-travel assignment on every robot, switches
//! that keep every pair apart on the way (CAPT), custom offsets, and a late joiner that infers
//! the places.

mod formation_sim;

use firmware_core::formation::{Formation, ProtocolConfig};
use firmware_core::geometry::Pose;
use firmware_core::time::Duration;
use formation_sim::Sim;
use protocol::{Body, RobotId, Role, Shape};

fn cfg(id: u8, n: u8, eps: f32) -> ProtocolConfig {
    ProtocolConfig::new(RobotId(id), Role::Independent, Body::Wheeled)
        .with_epsilon(eps)
        .with_period_slots(n)
        .with_slot(Duration::from_millis(500), Duration::from_millis(100))
}

fn team(n: u8, eps: f32, loss: f32, seed: u64, shape: Shape) -> (Sim, Formation) {
    let mut sim = Sim::new(loss, seed, 50);
    let formation = Formation::new(shape, n as usize, 1.0).unwrap();
    for i in 0..n {
        let alpha = sim.rng.uniform_in(-0.2, 0.2);
        let q = sim.rng.uniform_in(0.1, 0.8);
        let pose = Pose::new(
            sim.rng.uniform_in(0.0, 10.0),
            sim.rng.uniform_in(0.0, 10.0),
            0.0,
        );
        let k = sim.add(cfg(i, n, eps).with_alpha(alpha), pose, 0.5, q);
        sim.bots[k].protocol.start_in(&formation, 0.0, eps).unwrap();
    }
    (sim, formation)
}

#[test]
fn eight_heterogeneous_robots_converge() {
    let (mut sim, formation) = team(8, 0.5, 0.0, 1, Shape::Rectangle);
    let d0 = sim.disagreement(0);
    sim.run_for(90.0);
    let d = sim.disagreement(0);
    println!("8 robots, eps 0.5, no loss: D {d0:.3} -> {d:.5} m");
    assert!(d < 0.01, "{d}");
    // Physically, each robot's estimate is at k_i⁻¹ (c + f_i): the operator's inverse.
    let c = sim.centre(0);
    for i in 0..8 {
        let p = sim.bots[i].protocol.place_of(RobotId(i as u8)).unwrap();
        let target = c + formation.offset(p).unwrap();
        let k = sim.x_bar(i).norm() / sim.bots[i].pose.position().norm();
        assert!((sim.bots[i].pose.position() * k - target).norm() < 0.02);
    }
    // Every slot had exactly one broadcast: 180 slots, 8 robots.
    let sent: u32 = sim.bots.iter().map(|b| b.protocol.stats().broadcasts).sum();
    assert!((178..=181).contains(&sent), "{sent}");
}

#[test]
fn converges_with_twenty_and_fifty_percent_loss() {
    for (loss, secs) in [(0.2f32, 120.0f32), (0.5, 240.0)] {
        let (mut sim, _) = team(8, 0.5, loss, 2, Shape::Circle);
        let ok = sim.run_until(secs, |s| s.disagreement(0) < 0.01);
        println!(
            "loss {loss}: D = {:.4} m after {:.1} s, {} of {} frames lost",
            sim.disagreement(0),
            sim.now_us as f32 * 1e-6,
            sim.frames_lost,
            sim.frames_sent
        );
        assert!(ok, "loss {loss}: D = {}", sim.disagreement(0));
    }
}

#[test]
fn a_dead_robot_is_dropped_and_may_rejoin() {
    let (mut sim, _) = team(6, 0.5, 0.1, 3, Shape::Diamond);
    sim.run_for(20.0);
    sim.bots[2].alive = false;
    sim.run_for(60.0);
    // Everyone dropped it: nobody's schedule gives robot 2 a slot any more.
    for i in [0usize, 1, 3, 4, 5] {
        let p = &sim.bots[i].protocol;
        assert!(p.stats().drops >= 1);
        let now = sim.local_now(i);
        let slot = p.slot_at(now);
        for s in slot..slot + 12 {
            assert_ne!(p.owner_of(s), Some(RobotId(2)));
        }
    }
    assert!(sim.disagreement(0) < 0.01, "{}", sim.disagreement(0));
    // It comes back (where it stopped) and takes its old place and slot again.
    sim.bots[2].alive = true;
    sim.run_for(60.0);
    assert_eq!(sim.bots[0].protocol.place_of(RobotId(2)), Some(2));
    let p = &sim.bots[0].protocol;
    let slot = p.slot_at(sim.local_now(0));
    assert!((slot..slot + 6).any(|s| p.owner_of(s) == Some(RobotId(2))));
    assert!(sim.disagreement(0) < 0.01, "{}", sim.disagreement(0));
}

#[test]
fn tolerates_clock_offsets_and_drift() {
    let (mut sim, _) = team(8, 0.5, 0.0, 4, Shape::Grid);
    for i in 0..8 {
        // Offsets up to ±3 slots at boot, drift ±200 ppm: resynchronised from the broadcasts.
        sim.bots[i].clock_offset_us = sim.rng.uniform_in(-1.5e6, 1.5e6) as i64;
        sim.bots[i].ppm = sim.rng.uniform_in(-200.0, 200.0) as f64;
    }
    sim.run_for(120.0);
    assert!(sim.disagreement(0) < 0.01, "{}", sim.disagreement(0));
    // After the first broadcasts all clocks name the same slot (within one control step).
    let slots: Vec<u32> = (0..8)
        .map(|i| sim.bots[i].protocol.slot_at(sim.local_now(i)))
        .collect();
    assert!(
        slots.iter().max().unwrap() - slots.iter().min().unwrap() <= 1,
        "{slots:?}"
    );
}

#[test]
fn dependents_claim_free_slots_lower_nonce_first() {
    let mut sim = Sim::new(0.0, 5, 50);
    let n = 4;
    for i in 0..2u8 {
        sim.add(
            cfg(i, n, 0.5),
            Pose::new(i as f32 * 2.0, 0.0, 0.0),
            0.5,
            0.9,
        );
    }
    for (nonce, x) in [(9u32, 4.0f32), (5, 6.0)] {
        let c = ProtocolConfig::new(RobotId::UNASSIGNED, Role::Dependent, Body::Legged)
            .with_epsilon(0.5)
            .with_period_slots(n)
            .with_nonce(nonce);
        sim.add(c, Pose::new(x, 3.0, 0.0), 0.15, 0.4);
    }
    sim.run_for(20.0);
    assert_eq!(
        sim.bots[3].protocol.id(),
        RobotId(2),
        "lower nonce keeps id 2"
    );
    assert_eq!(
        sim.bots[2].protocol.id(),
        RobotId(3),
        "the other backs off to 3"
    );
    // Now an independent robot commands the diamond; the heterogeneous team forms it.
    let diamond = Formation::new(Shape::Diamond, 4, 1.0).unwrap();
    let now = sim.local_now(0);
    sim.bots[0]
        .protocol
        .command(now, &diamond, 0.0, 0.5)
        .unwrap();
    let ok = sim.run_until(200.0, |s| {
        (0..4).all(|i| s.bots[i].protocol.formation().is_some()) && s.disagreement(0) < 0.01
    });
    assert!(ok, "D = {}", sim.disagreement(0));
    for i in 0..4 {
        let p = &sim.bots[i].protocol;
        for id in 0..4 {
            assert_eq!(
                p.place_of(RobotId(id)),
                sim.bots[0].protocol.place_of(RobotId(id))
            );
        }
    }
}

#[test]
fn a_switch_under_loss_happens_together_with_one_assignment() {
    let (mut sim, _) = team(8, 0.5, 0.3, 6, Shape::Rectangle);
    sim.run_for(60.0);
    assert!(sim.disagreement(0) < 0.01);
    let diamond = Formation::new(Shape::Diamond, 8, 1.0).unwrap();
    let now = sim.local_now(0);
    let cmd = sim.bots[0]
        .protocol
        .command(now, &diamond, 0.3, 0.5)
        .unwrap();
    let mut switched_at = vec![None; 8];
    for _ in 0..(40.0 / 0.05) as usize {
        sim.step();
        for (i, b) in sim.bots.iter().enumerate() {
            if b.last.as_ref().is_some_and(|o| o.switched) {
                switched_at[i] = Some(b.last.as_ref().unwrap().slot.0);
            }
        }
    }
    let first = cmd.effective_period.0 * 8;
    assert!(
        switched_at.iter().all(|s| *s == Some(first)),
        "{switched_at:?}, effective slot {first}"
    );
    for b in &sim.bots {
        for id in 0..8 {
            assert_eq!(
                b.protocol.place_of(RobotId(id)),
                sim.bots[0].protocol.place_of(RobotId(id))
            );
        }
    }
    sim.run_for(60.0);
    assert!(sim.disagreement(0) < 0.01, "{}", sim.disagreement(0));
}

#[test]
fn custom_formations_travel_as_offsets() {
    let (mut sim, _) = team(6, 0.5, 0.2, 7, Shape::Line);
    sim.run_for(30.0);
    let offsets: Vec<_> = (0..6)
        .map(|k| firmware_core::geometry::Vec2::new(k as f32 * 0.7 - 1.75, (k % 2) as f32))
        .collect();
    let custom = Formation::custom(&offsets).unwrap();
    let now = sim.local_now(0);
    sim.bots[0]
        .protocol
        .command(now, &custom, 0.0, 0.5)
        .unwrap();
    sim.run_for(90.0);
    for b in &sim.bots {
        let (f, _) = b.protocol.formation().unwrap();
        assert_eq!(f.shape(), Shape::Custom);
        assert_eq!(f.len(), 6);
    }
    assert!(sim.disagreement(0) < 0.01, "{}", sim.disagreement(0));
}

/// The world-frame offsets of the formation in force on robot 0, by robot id.
fn places_by_id(sim: &Sim, n: u8) -> Vec<nalgebra::Vector2<f32>> {
    let p = &sim.bots[0].protocol;
    let (f, heading) = p.formation().unwrap();
    let mut world = [nalgebra::Vector2::zeros(); 8];
    f.world_offsets(heading, &mut world);
    (0..n)
        .map(|id| world[p.place_of(RobotId(id)).unwrap()])
        .collect()
}

#[test]
fn a_switch_keeps_every_pair_apart_on_the_way() {
    // CAPT's bound (Turpin, Michael and Kumar 2014): under the least-squared-travel assignment,
    // robots moving on straight lines from their old places to their new ones, together, keep
    // each pair at least min(|u|, |w|)/√2 apart (u, w: the pair's difference of old and of new
    // places). Random teams, shapes, scales and headings; the assignment is the protocol's own.
    let shapes = Shape::NAMED;
    let mut cases = 0;
    for seed in 0..40u64 {
        let mut sim = Sim::new(0.0, 100 + seed, 50);
        let n = 3 + (seed % 6) as u8;
        let old = shapes[(seed % 8) as usize];
        let new = shapes[((seed / 8 + seed + 1) % 8) as usize];
        let (Ok(from), Ok(to)) = (
            Formation::new(old, n as usize, sim.rng.uniform_in(0.8, 2.0)),
            Formation::new(new, n as usize, sim.rng.uniform_in(0.8, 2.0)),
        ) else {
            continue;
        };
        let heading = sim.rng.uniform_in(-3.0, 3.0);
        for i in 0..n {
            let pose = Pose::new(
                sim.rng.uniform_in(0.0, 6.0),
                sim.rng.uniform_in(0.0, 6.0),
                0.0,
            );
            let k = sim.add(cfg(i, n, 0.5), pose, 0.5, 0.9);
            sim.bots[k].protocol.start_in(&from, 0.0, 0.5).unwrap();
        }
        sim.run_for(5.0);
        let before = places_by_id(&sim, n);
        let now = sim.local_now(0);
        sim.bots[0]
            .protocol
            .command(now, &to, heading, 0.5)
            .unwrap();
        sim.run_for(20.0);
        assert_eq!(sim.bots[0].protocol.formation().unwrap().0.shape(), new);
        let after = places_by_id(&sim, n);
        for i in 0..n as usize {
            for j in i + 1..n as usize {
                let u = before[i] - before[j];
                let w = after[i] - after[j];
                let bound = u.norm().min(w.norm()) / 2f32.sqrt();
                let closest = (0..=100)
                    .map(|k| {
                        let t = k as f32 / 100.0;
                        (u * (1.0 - t) + w * t).norm()
                    })
                    .fold(f32::INFINITY, f32::min);
                assert!(
                    closest >= bound - 1e-3,
                    "seed {seed}: {old:?} -> {new:?}, robots {i} and {j}: {closest} < {bound}"
                );
            }
        }
        cases += 1;
    }
    assert!(cases >= 30, "{cases} cases");
}

#[test]
fn a_late_joiner_infers_the_places() {
    // Four robots in a 5-place circle, switched to a 5-place wedge (a non-trivial least-travel
    // assignment); then an unlabelled robot joins and must agree with them on every place.
    let mut sim = Sim::new(0.0, 8, 50);
    let circle = Formation::new(Shape::Circle, 5, 1.2).unwrap();
    for i in 0..4u8 {
        let pose = Pose::new(
            sim.rng.uniform_in(0.0, 6.0),
            sim.rng.uniform_in(0.0, 6.0),
            0.0,
        );
        let k = sim.add(cfg(i, 5, 0.5), pose, 0.5, 0.9);
        sim.bots[k].protocol.start_in(&circle, 0.0, 0.5).unwrap();
    }
    sim.run_for(40.0);
    let wedge = Formation::new(Shape::Wedge, 5, 1.2).unwrap();
    let now = sim.local_now(0);
    sim.bots[0].protocol.command(now, &wedge, 1.0, 0.5).unwrap();
    sim.run_for(60.0);
    let joiner = ProtocolConfig::new(RobotId::UNASSIGNED, Role::Dependent, Body::Legged)
        .with_epsilon(0.5)
        .with_period_slots(5)
        .with_nonce(77);
    let j = sim.add(joiner, Pose::new(9.0, 9.0, 0.0), 0.3, 0.5);
    sim.run_for(120.0);
    assert_eq!(sim.bots[j].protocol.id(), RobotId(4));
    for id in 0..5 {
        assert_eq!(
            sim.bots[j].protocol.place_of(RobotId(id)),
            sim.bots[0].protocol.place_of(RobotId(id)),
            "place of {id}"
        );
    }
    assert!(sim.disagreement(0) < 0.01, "{}", sim.disagreement(0));
}

mod robustness {
    use firmware_core::formation::{Observation, Protocol, ProtocolConfig};
    use firmware_core::geometry::Pose;
    use firmware_core::time::Instant;
    use proptest::prelude::*;
    use protocol::*;

    fn any_message() -> impl Strategy<Value = (Slot, Message)> {
        (
            any::<u32>(),
            -1_000_000i32..1_000_000,
            -1_000_000i32..1_000_000,
            any::<u8>(),
            -127i8..=127,
            0u8..9,
            any::<u8>(),
            any::<u32>(),
        )
            .prop_map(|(slot, x, y, q, a, shape, members, period)| {
                let shapes: Vec<Shape> = Shape::NAMED
                    .iter()
                    .copied()
                    .chain([Shape::Custom])
                    .collect();
                // Poses come at slots a clock could plausibly be at; the rest anywhere.
                let at = if slot % 4 == 0 { slot / 4 % 64 } else { slot };
                let message = match slot % 4 {
                    0 => Message::Pose(PoseBroadcast {
                        x: Coord::from_code(x).unwrap(),
                        y: Coord::from_code(y).unwrap(),
                        theta: Angle::ZERO,
                        validity: Validity::from_code(q),
                        alpha: Alpha::from_code(a).unwrap(),
                        uncertainty: PoseUncertainty::UNKNOWN,
                    }),
                    1 => Message::Formation(FormationCommand {
                        id: q,
                        shape: shapes[shape as usize],
                        scale: Length::from_code((x.unsigned_abs()) % 2_000_000).unwrap(),
                        heading: Angle::ZERO,
                        gain: Gain::from_code(1 + (y.unsigned_abs() % 1999) as u16).unwrap(),
                        effective_period: Period(period % 8),
                        members,
                    }),
                    2 => Message::SlotClaim(SlotClaim {
                        nonce: period,
                        wanted: RobotId(members),
                        role: Role::Dependent,
                        body: Body::Legged,
                    }),
                    _ => Message::Event(EventKind::Halt),
                };
                (Slot(at), message)
            })
    }

    proptest! {
        /// Whatever authenticated teammates send, nothing panics and no NaN reaches a target.
        #[test]
        fn arbitrary_messages_never_panic(
            msgs in proptest::collection::vec((any::<u8>(), any_message(), 0i64..10_000_000), 1..40),
        ) {
            let cfg = ProtocolConfig::new(RobotId(1), Role::Independent, Body::Wheeled).with_period_slots(8);
            let mut p = Protocol::new(cfg).unwrap();
            let obs = Observation::at(Pose::new(1.0, 1.0, 0.0), 0.5);
            for (sender, (slot, message), t) in msgs {
                let now = Instant::from_micros(t);
                let stamp = Stamp { slot, index: 0 };
                p.handle(now, &obs, &Frame { sender: RobotId(sender), stamp, message });
                let out = p.poll(now, &obs);
                prop_assert!(out.target.is_none_or(|t| t.is_finite()));
            }
        }
    }
}

/// Eq. 10 (and eqs. 12 and 14, the same step for later broadcasters) on the firmware itself:
/// each pose broadcast a robot applies moves its target to
/// x̄_i + ε((x̄_r - f_r) - (x̄_i - f_i)), with x̄ = k x through each robot's wire-quantised factor
/// (Definition 2) and f its place. And eq. 17: slot s belongs to robot s mod N, which alone
/// broadcasts its pose then and holds still. All robots here report the same uncertainty, so the
/// uncertainty weight of `feedback` is 1: the paper's gain.
#[test]
fn eq_10_each_broadcast_moves_the_receiver_by_the_feedback_step_and_eq_17_picks_the_sender() {
    use firmware_core::formation::{Factor, Rotation};
    use firmware_core::geometry::Vec2;
    use protocol::{Frame, Message};
    use std::cell::RefCell;
    use std::rc::Rc;

    for (n, eps, seed, shape) in [
        (3u8, 0.5f32, 11u64, Shape::Line),
        (5, 0.2, 12, Shape::Circle),
        (8, 1.3, 13, Shape::Rectangle),
        (6, 1.0, 14, Shape::Diamond),
    ] {
        let (mut sim, _) = team(n, eps, 0.0, seed, shape);
        let heard: Rc<RefCell<Vec<Frame>>> = Rc::default();
        let record = heard.clone();
        sim.tamper = Some(Box::new(move |_, _, frames: &mut Vec<Frame>| {
            record.borrow_mut().extend(frames.iter().cloned());
        }));
        let mut factors: Vec<Option<Factor>> = vec![None; n as usize];
        let (mut checked, mut owners_checked) = (0u32, 0u32);
        // Each robot knows the others live once it has heard them: after the first period the
        // schedules agree (slots are 10 steps of 50 ms).
        let settled_after = 20 * n as usize;
        for step in 0..(60 * n as usize) {
            let settled = step >= settled_after;
            // Frames sent in this step are heard in the next.
            let air: Vec<Frame> = heard.borrow_mut().drain(..).collect();
            let poses_before: Vec<Pose> = sim.bots.iter().map(|b| b.pose).collect();
            let updates_before: Vec<u32> = sim
                .bots
                .iter()
                .map(|b| b.protocol.stats().updates)
                .collect();
            sim.step();
            let sent: Vec<Frame> = heard.borrow().clone();
            for frame in &sent {
                if let Message::Pose(p) = &frame.message {
                    // Eq. 17: the pose of slot s is robot s mod N's.
                    assert!(
                        !settled || frame.sender == RobotId((frame.stamp.slot.0 % n as u32) as u8),
                        "n={n}: a pose outside its owner's slot: {frame:?}"
                    );
                    factors[frame.sender.index()] = Some(Factor::from_wire(p.alpha, p.validity));
                }
            }
            for (i, b) in sim.bots.iter().enumerate() {
                let out = b.last.as_ref().unwrap();
                if let (true, Some(owner)) = (settled, out.owner) {
                    assert_eq!(owner, RobotId((out.slot.0 % n as u32) as u8), "eq. 17");
                    assert_eq!(
                        out.hold_still,
                        owner == b.protocol.id(),
                        "the owner holds still"
                    );
                    owners_checked += 1;
                }
                let poses: Vec<_> = air
                    .iter()
                    .filter_map(|f| match &f.message {
                        Message::Pose(p) if f.sender.index() != i => Some((f.sender, p)),
                        _ => None,
                    })
                    .collect();
                let (Some(k_i), [(sender, p)]) = (factors[i], poses.as_slice()) else {
                    continue;
                };
                if b.protocol.stats().updates != updates_before[i] + 1 {
                    continue;
                }
                let (formation, heading) = b.protocol.formation().unwrap();
                let rot = Rotation::new(heading);
                let place = |id: RobotId| {
                    let at = b.protocol.place_of(id).unwrap();
                    formation.world_offset(at, &rot).unwrap()
                };
                let x_bar_r =
                    Factor::from_wire(p.alpha, p.validity).apply_point(Vec2::new(p.x.m(), p.y.m()));
                let x_bar_i = k_i.apply_point(poses_before[i].position());
                let want = x_bar_i
                    + ((x_bar_r - place(*sender)) - (x_bar_i - place(b.protocol.id()))) * eps;
                let got = b.protocol.target_bar().unwrap();
                assert!(
                    (got - want).norm() <= 1e-4 * (1.0 + want.norm()),
                    "n={n} eps={eps} robot {i} from {sender:?}: {got:?} vs {want:?}"
                );
                checked += 1;
            }
        }
        // 6N slots; in every slot after the first period, each robot but the sender applied one.
        let n32 = n as u32;
        assert!(
            checked >= 5 * n32 * (n32 - 1),
            "n={n}: only {checked} updates checked"
        );
        assert!(owners_checked > 0);
    }
}
