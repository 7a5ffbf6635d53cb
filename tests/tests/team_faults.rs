//! The team survives one bad member (issue 15): a teammate whose clock is wild, one that claims
//! every slot, one whose broadcasts jump faster than its body can move, one that shows a slot
//! near the end of the counter, a burst of more frames than a step takes, and a body kind from a
//! newer firmware. Each test names what the others must keep doing, and checks that they do.

mod formation_sim;

use firmware_core::controller::{Controller, ControllerConfig, Inputs, Localization, RadioPayload};
use firmware_core::formation::{Formation, Observation, Protocol, ProtocolConfig};
use firmware_core::geometry::{Pose, Vec2};
use firmware_core::sensors::OdometryDelta;
use firmware_core::time::{Duration, Instant};
use formation_sim::Sim;
use protocol::*;

const SLOT: Duration = Duration::from_millis(500);
const KEY: TeamKey = TeamKey(*b"team faults key!");

fn cfg(id: u8, n: u8) -> ProtocolConfig {
    ProtocolConfig::new(RobotId(id), Role::Independent, Body::Wheeled)
        .with_epsilon(0.5)
        .with_period_slots(n)
        .with_slot(SLOT, Duration::from_millis(100))
}

fn team(n: u8, seed: u64) -> Sim {
    let mut sim = Sim::new(0.0, seed, 50);
    let formation = Formation::new(Shape::Circle, n as usize, 1.5).unwrap();
    for i in 0..n {
        let pose = Pose::new(
            sim.rng.uniform_in(0.0, 8.0),
            sim.rng.uniform_in(0.0, 8.0),
            0.0,
        );
        let k = sim.add(cfg(i, n), pose, 0.5, 0.8);
        sim.bots[k].protocol.start_in(&formation, 0.0, 0.5).unwrap();
    }
    sim
}

/// The largest disagreement on the formation's centre among `honest`, by robot 0's view.
fn honest_disagreement(sim: &Sim, honest: &[usize]) -> f32 {
    let zs: Vec<Vec2> = honest.iter().filter_map(|&i| sim.z(0, i)).collect();
    assert_eq!(zs.len(), honest.len(), "every honest robot holds a place");
    let mut worst = 0.0f32;
    for a in &zs {
        for b in &zs {
            worst = worst.max((a - b).norm());
        }
    }
    worst
}

fn true_slot(sim: &Sim) -> i64 {
    sim.now_us / SLOT.micros()
}

#[test]
fn a_wild_clock_moves_no_teammates_clock_and_the_others_form() {
    for (seed, jump) in [
        (1, 1i64 << 27),
        (2, 40),
        (3, 1_000_000),
        (4, u32::MAX as i64),
    ] {
        let mut sim = team(5, seed);
        // Robot 4 stamps every frame `jump` slots off the team's clock, for the whole run.
        sim.tamper = Some(Box::new(move |bot, _, frames| {
            if bot == 4 {
                for f in frames.iter_mut() {
                    f.stamp.slot =
                        Slot((f.stamp.slot.0 as i64 + jump).clamp(0, u32::MAX as i64) as u32);
                }
            }
        }));
        sim.run_for(120.0);
        let honest = [0, 1, 2, 3];
        for &i in &honest {
            let slot = sim.bots[i].protocol.slot_at(sim.local_now(i)) as i64;
            assert!(
                (slot - true_slot(&sim)).abs() <= 1,
                "seed {seed}: robot {i} follows the wild clock: slot {slot}"
            );
            // (A robot that adopted the wild slot as the first it heard at boot came back when
            // two honest teammates agreed: that is a clock jump, and allowed.)
            let stats = sim.bots[i].protocol.stats();
            assert!(
                stats.poses_dropped.out_of_window > 0,
                "seed {seed}: {stats:?}"
            );
        }
        let d = honest_disagreement(&sim, &honest);
        assert!(d < 0.05, "seed {seed}: the honest four did not form: {d} m");
    }
}

#[test]
fn a_clock_that_jumped_follows_when_two_teammates_agree() {
    let mut sim = team(5, 4);
    sim.run_for(20.0);
    // Robot 3's own clock jumps 2,000 slots ahead: every honest teammate now looks far behind.
    sim.bots[3].clock_offset_us += 2_000 * SLOT.micros();
    let slot = sim.bots[3].protocol.slot_at(sim.local_now(3)) as i64;
    assert!(slot - true_slot(&sim) > 1_000);
    sim.run_for(40.0);
    let slot = sim.bots[3].protocol.slot_at(sim.local_now(3)) as i64;
    assert!(
        (slot - true_slot(&sim)).abs() <= 1,
        "robot 3 did not come back: {slot}"
    );
    assert!(sim.bots[3].protocol.stats().clock_jumps >= 1);
    // Nobody else moved.
    for i in [0, 1, 2, 4] {
        assert_eq!(sim.bots[i].protocol.stats().clock_jumps, 0, "robot {i}");
    }
    let d = honest_disagreement(&sim, &[0, 1, 2, 3, 4]);
    assert!(d < 0.05, "the team did not re-form: {d} m");
}

fn pose_frame(sender: u8, slot: u32, x: f32, y: f32) -> Frame {
    Frame {
        sender: RobotId(sender),
        stamp: Stamp {
            slot: Slot(slot),
            index: 0,
        },
        message: Message::Pose(PoseBroadcast {
            x: Coord::from_m(x).unwrap(),
            y: Coord::from_m(y).unwrap(),
            theta: Angle::ZERO,
            validity: Validity::from_code(200),
            alpha: Alpha::ZERO,
            uncertainty: PoseUncertainty::from_covariance(0.0, 0.0, 0.0).unwrap(),
        }),
    }
}

/// When robot 0, in a team of `n`, receives a broadcast of `slot`: just after it was sent.
fn at_slot(slot: u32) -> Instant {
    Instant::from_micros(slot as i64 * SLOT.micros() + 150_000)
}

#[test]
fn a_robot_that_claims_every_slot_is_heard_once_a_period() {
    for n in [2u8, 4, 7] {
        let mut p = Protocol::new(cfg(0, n)).unwrap();
        p.start_in(
            &Formation::new(Shape::Line, n as usize, 1.0).unwrap(),
            0.0,
            0.5,
        )
        .unwrap();
        let obs = Observation::at(Pose::new(0.0, 0.0, 0.0), 0.8);
        let periods = 10u32;
        for slot in 0..periods * n as u32 {
            p.handle(at_slot(slot), &obs, &pose_frame(1, slot, 3.0, 1.0));
            p.poll(at_slot(slot), &obs);
        }
        let stats = p.stats();
        assert!(stats.updates <= periods, "n = {n}: {stats:?}");
        assert_eq!(
            stats.updates + stats.poses_dropped.repeated,
            periods * n as u32,
            "n = {n}: every broadcast is either applied or counted: {stats:?}"
        );
    }
}

#[test]
fn a_broadcast_that_outruns_its_body_moves_the_target_no_farther_than_the_body_can() {
    let mut p = Protocol::new(cfg(0, 2)).unwrap();
    let line = Formation::new(Shape::Line, 2, 1.0).unwrap();
    p.start_in(&line, 0.0, 0.5).unwrap();
    let obs = Observation::at(Pose::new(0.0, 0.0, 0.0), 0.8);
    let heartbeat = |slot: u32| Frame {
        sender: RobotId(1),
        stamp: Stamp {
            slot: Slot(slot),
            index: 1,
        },
        message: Message::Heartbeat(Heartbeat {
            x: Coord::ZERO,
            y: Coord::ZERO,
            vx: Speed::ZERO,
            vy: Speed::ZERO,
            role: Role::Independent,
            body: Body::Wheeled,
            radius: Radius::from_m(0.25).unwrap(),
            top_speed: TopSpeed::from_m_s(0.5).unwrap(),
            sigma: Sigma::from_code(0),
        }),
    };
    p.handle(at_slot(1), &obs, &heartbeat(1));
    p.handle(at_slot(1), &obs, &pose_frame(1, 1, 1.0, 0.0));
    let first = p.target_bar().unwrap();
    // One period (two slots, 1 s) later it claims to be 100 m on: its body can do 0.5 m.
    p.handle(at_slot(3), &obs, &pose_frame(1, 3, 101.0, 0.0));
    let second = p.target_bar().unwrap();
    assert_eq!(p.stats().moves_clamped, 1);
    // Eq. 10 moves the target by ε times the change of x̄_r: at most ε (0.5 m + 3σ).
    let moved = (second - first).norm();
    assert!(moved <= 0.5 * (0.5 + 0.01), "target moved {moved} m");
    // A move the body can make is taken whole.
    p.handle(at_slot(5), &obs, &pose_frame(1, 5, 1.9, 0.0));
    assert_eq!(p.stats().moves_clamped, 1);
}

fn controller(id: u8) -> Controller<64> {
    let protocol = ProtocolConfig::new(RobotId(id), Role::Independent, Body::Wheeled)
        .with_period_slots(3)
        .with_slot(SLOT, Duration::from_millis(100));
    let config = ControllerConfig::new(RobotId(id), Role::Independent, Body::Wheeled, KEY)
        .with_protocol(protocol)
        .with_localization(Localization::Filter {
            start: Some((Pose::new(0.0, 0.0, 0.0), 0.05, 0.02)),
        })
        .with_fixed_validity(0.8);
    let mut c = Controller::<64>::new(config).unwrap();
    c.start_formation(Shape::Line, 3, 1.0, 0.0, 0.5).unwrap();
    c
}

fn payload(link: &mut Link<8>, slot: u32, message: &Message) -> RadioPayload {
    let mut buf = [0u8; MAX_FRAME_LEN];
    RadioPayload::new(link.encode(Slot(slot), message, &mut buf).unwrap()).unwrap()
}

fn pose_message(x: f32) -> Message {
    pose_frame(0, 0, x, 0.0).message
}

#[test]
fn a_slot_near_the_end_of_the_counter_leaves_the_radio_alive() {
    let mut c = controller(1);
    let mut wild = [RobotId(0), RobotId(3)].map(|id| Link::<8>::new(&KEY, id));
    let mut r2 = Link::<8>::new(&KEY, RobotId(2));
    let step = Duration::from_millis(50);
    let mut now = Instant::ZERO;
    let mut sent_late = 0;
    for k in 0..400u32 {
        now += step;
        let slot = (now.micros() / SLOT.micros()) as u32;
        let mut frames = Vec::new();
        if k % 10 == 3 {
            // An honest teammate, then a faulty one at 2³² / 32, the slot where a v1 robot's
            // sequence numbers (32 a slot) saturated, and at the counter's very end.
            frames.push(payload(&mut r2, slot, &pose_message(1.0)));
            for (link, slot) in wild.iter_mut().zip([u32::MAX / 32 + k, u32::MAX - 400 + k]) {
                frames.push(payload(link, slot, &pose_message(50.0)));
            }
        }
        let inputs = Inputs {
            odometry: Some(OdometryDelta::ZERO),
            frames: &frames,
            ..Inputs::default()
        };
        let out = c.step(now, &inputs);
        if k >= 200 {
            sent_late += out.transmit.len();
        }
    }
    let stats = c.stats();
    assert_eq!(
        stats.unsent_clock_behind + stats.unsent_slot_full + stats.encode_errors,
        0,
        "{stats:?}"
    );
    assert!(
        sent_late >= 200 / 10,
        "the radio went quiet: {sent_late} frames in 10 s"
    );
    let slot = c.protocol().slot_at(now) as i64;
    assert!(
        (slot - now.micros() / SLOT.micros()).abs() <= 1,
        "clock moved to {slot}"
    );
    // Once the robot knew the team's clock, the wild frames were dropped before their MAC.
    assert!(c.rx_stats().out_of_epoch > 0, "{:?}", c.rx_stats());
}

#[test]
fn frames_beyond_a_steps_inbox_are_counted_not_lost_silently() {
    let mut c = controller(1);
    let mut r0 = Link::<8>::new(&KEY, RobotId(0));
    let burst = firmware_core::config::MAX_FRAMES_PER_STEP + 5;
    let frames: Vec<RadioPayload> = (0..burst)
        .map(|_| payload(&mut r0, 0, &Message::Event(EventKind::Resume)))
        .collect();
    let inputs = Inputs {
        odometry: Some(OdometryDelta::ZERO),
        frames: &frames,
        ..Inputs::default()
    };
    c.step(Instant::from_micros(50_000), &inputs);
    assert_eq!(c.rx_stats().accepted, burst as u32);
    assert_eq!(c.stats().inbox_full, 5);
}

#[test]
fn a_body_kind_from_a_newer_firmware_is_malformed_not_a_panic() {
    let mut c = controller(1);
    // A heartbeat whose `body` enum tag (the 7th byte of the body) is one this build lacks,
    // authenticated under the team's key: the body does not decode.
    let mut body = [0u8; 32];
    let hb = Message::Heartbeat(Heartbeat {
        x: Coord::ZERO,
        y: Coord::ZERO,
        vx: Speed::ZERO,
        vy: Speed::ZERO,
        role: Role::Independent,
        body: Body::Wheeled,
        radius: Radius::from_code(20),
        top_speed: TopSpeed::from_code(20),
        sigma: Sigma::from_code(20),
    });
    let n = postcard::to_slice(&hb, &mut body).unwrap().len();
    assert_eq!(body[6], 0, "the body tag of Wheeled");
    body[6] = 7;
    let mut raw = vec![PROTOCOL_VERSION, 0, 1, 0, 0, 0, 0];
    raw.extend_from_slice(&body[..n]);
    let tag = Authenticator::for_epoch(&KEY, 0).tag(&raw);
    raw.extend_from_slice(&tag);
    let crc = crc16(&raw);
    raw.extend_from_slice(&crc.to_le_bytes());
    let wire = cobs_encode(&raw);
    let frames = [RadioPayload::new(&wire).unwrap()];
    let inputs = Inputs {
        odometry: Some(OdometryDelta::ZERO),
        frames: &frames,
        ..Inputs::default()
    };
    c.step(Instant::from_micros(50_000), &inputs);
    assert_eq!(c.rx_stats().malformed, 1, "{:?}", c.rx_stats());
    assert_eq!(c.rx_stats().accepted, 0);
}

/// CRC-16/IBM-3740, from SPEC.md.
fn crc16(data: &[u8]) -> u16 {
    let mut crc = 0xffffu16;
    for &b in data {
        crc ^= (b as u16) << 8;
        for _ in 0..8 {
            crc = if crc & 0x8000 != 0 {
                (crc << 1) ^ 0x1021
            } else {
                crc << 1
            };
        }
    }
    crc
}

/// COBS with its delimiter, from SPEC.md (frames here are shorter than 254 bytes).
fn cobs_encode(raw: &[u8]) -> Vec<u8> {
    let mut out = Vec::new();
    let mut block = Vec::new();
    for &b in raw {
        if b == 0 {
            out.push(block.len() as u8 + 1);
            out.append(&mut block);
        } else {
            block.push(b);
        }
    }
    out.push(block.len() as u8 + 1);
    out.append(&mut block);
    out.push(0);
    out
}
