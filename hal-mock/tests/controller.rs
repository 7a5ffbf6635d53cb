//! The firmware proper against the mocked HAL: behaviour pinned step by step.

use firmware_core::controller::{Controller, ControllerConfig, Localization};
use firmware_core::formation::{Formation, Operator};
use firmware_core::geometry::{Pose, Vec2};
use firmware_core::hal::{NotFitted, Runner};
use firmware_core::localization::{Landmark, LandmarkMap};
use firmware_core::motion::{BodyCommand, LeggedSpec, WheeledLimits, WheeledSpec};
use firmware_core::sensors::{MarkerKind, OdometryDelta, Sighting, SightingTarget};
use firmware_core::time::Duration;
use hal_mock::clock::MockClock;
use hal_mock::scripted::{MockError, ScriptedDrive, ScriptedOdometer};
use hal_mock::world::{CameraPort, DrivePort, OdometerPort, RadioPort};
use protocol::*;

const KEY: TeamKey = TeamKey(*b"hal-mock team k!");
const STEP: Duration = Duration::from_millis(50);
const EPS: f32 = 0.5;

fn config(id: u8, start: Pose, q: f32) -> ControllerConfig {
    let protocol = firmware_core::formation::ProtocolConfig::new(
        RobotId(id),
        Role::Independent,
        Body::Wheeled,
    )
    .with_alpha(-0.2)
    .with_epsilon(EPS)
    .with_period_slots(2);
    ControllerConfig::new(RobotId(id), Role::Independent, Body::Wheeled, KEY)
        .with_protocol(protocol)
        .with_localization(Localization::Filter {
            start: Some((start, 0.0, 0.0)),
        })
        .with_fixed_validity(q)
}

type PortRunner = Runner<RadioPort, OdometerPort, CameraPort, NotFitted, DrivePort, 128>;

fn runner(cfg: ControllerConfig) -> PortRunner {
    let mut c = Controller::<128>::new(cfg).expect("valid config");
    c.start_formation(Shape::Line, 2, 1.0, 0.0, EPS).unwrap();
    Runner::new(
        c,
        RadioPort::default(),
        OdometerPort::default(),
        CameraPort::default(),
        NotFitted,
        DrivePort::default(),
    )
}

/// The frames a robot sent, as a teammate's link accepts them.
fn decode_all(frames: &[Vec<u8>]) -> Vec<Frame> {
    let mut teammate = Link::<8>::new(&KEY, RobotId(7));
    frames
        .iter()
        .filter_map(|f| teammate.accept(f).ok())
        .collect()
}

#[test]
fn in_its_slot_a_robot_stands_still_and_broadcasts_its_own_pose() {
    let start = Pose::new(1.25, -0.5, 0.0);
    let mut r = runner(config(1, start, 0.8));
    let mut clock = MockClock::default();
    let mut seen_pose = None;
    for _ in 0..80 {
        let out = r.poll(clock.advance(STEP));
        let sent = decode_all(&std::mem::take(&mut r.radio.outbox));
        if let Some(Message::Pose(p)) = sent
            .iter()
            .map(|f| &f.message)
            .find(|m| matches!(m, Message::Pose(_)))
        {
            assert!(
                out.hold_still,
                "a robot broadcasts only in its own slot, holding still"
            );
            assert!(
                out.command.is_still(),
                "and commands zero velocity: {:?}",
                out.command
            );
            assert!(matches!(r.drive.command, Some(c) if c.is_still()));
            seen_pose = Some(*p);
            break;
        }
    }
    let p = seen_pose.expect("a pose broadcast within 4 s");
    assert_eq!(
        (p.x, p.y),
        (Coord::from_m(1.25).unwrap(), Coord::from_m(-0.5).unwrap())
    );
    assert_eq!(p.validity, Validity::from_q(0.8).unwrap());
    assert_eq!(p.alpha, Alpha::from_alpha(-0.2).unwrap());
}

/// The robot under test is R1; R0's broadcasts are made by a link of its own.
fn broadcast_from_r0(r0: &mut Link<8>, slot: u32, x: f32, y: f32, q: f32, alpha: f32) -> Vec<u8> {
    let m = Message::Pose(PoseBroadcast {
        x: Coord::from_m(x).unwrap(),
        y: Coord::from_m(y).unwrap(),
        theta: Angle::ZERO,
        validity: Validity::from_q(q).unwrap(),
        alpha: Alpha::from_alpha(alpha).unwrap(),
        // The most certain code (1 mm): never less certain than the receiver, so the update
        // takes the whole gain ε (the formation protocol's uncertainty weight is 1).
        uncertainty: PoseUncertainty::from_covariance(0.0, 0.0, 0.0).unwrap(),
    });
    let mut buf = [0u8; MAX_FRAME_LEN];
    r0.encode(Slot(slot), &m, &mut buf).unwrap().to_vec()
}

/// Eq. 10 through the operator of Definition 2, with the wire's quantised q and α.
fn expected_target(x_i: Vec2, q_i: f32, a_i: f32, x_r: Vec2, q_r: f32, a_r: f32) -> Vec2 {
    let k = |q: f32, a: f32| {
        let q = Validity::from_q(q).unwrap().q();
        let a = Alpha::from_alpha(a).unwrap().alpha();
        Operator::new_checked(a).unwrap().factor(q).unwrap()
    };
    let line = Formation::new(Shape::Line, 2, 1.0).unwrap();
    let (f_r, f_i) = (line.offset(0).unwrap(), line.offset(1).unwrap());
    let x_bar_i = k(q_i, a_i).apply_point(x_i);
    let x_bar_r = k(q_r, a_r).apply_point(x_r);
    let new_bar = x_bar_i + ((x_bar_r - f_r) - (x_bar_i - f_i)) * EPS;
    k(q_i, a_i).invert_point(new_bar)
}

#[test]
fn a_teammates_broadcast_sets_the_target_of_eq_10_and_bad_frames_change_nothing() {
    let start = Pose::new(2.0, 1.0, 0.0);
    let mut r = runner(config(1, start, 0.6));
    let mut r0 = Link::<8>::new(&KEY, RobotId(0));
    let mut clock = MockClock::default();
    r.poll(clock.advance(STEP));
    let frame = broadcast_from_r0(&mut r0, 0, -1.0, 3.0, 0.3, 0.1);
    r.radio.inbox.push_back(frame.clone());
    let out = r.poll(clock.advance(STEP));
    let want = expected_target(
        Vec2::new(2.0, 1.0),
        0.6,
        -0.2,
        Vec2::new(-1.0, 3.0),
        0.3,
        0.1,
    );
    let got = out.target.expect("a target after the broadcast").position();
    assert!(
        (got - want).norm() < 1e-5,
        "target {got:?}, eq. 10 gives {want:?}"
    );
    let stats = *r.controller.rx_stats();
    assert_eq!(stats.accepted, 1);

    // Corrupted, forged and replayed frames: dropped, counted, and the target stays.
    let mut corrupted = frame.clone();
    corrupted[6] ^= 0x10;
    let mut stranger = Link::<8>::new(&TeamKey(*b"someone else key"), RobotId(0));
    let mut buf = [0u8; MAX_FRAME_LEN];
    let forged_msg = Message::Pose(PoseBroadcast {
        x: Coord::from_m(40.0).unwrap(),
        y: Coord::from_m(40.0).unwrap(),
        theta: Angle::ZERO,
        validity: Validity::from_code(255),
        alpha: Alpha::ZERO,
        uncertainty: PoseUncertainty::UNKNOWN,
    });
    let forged = stranger
        .encode(Slot(0), &forged_msg, &mut buf)
        .unwrap()
        .to_vec();
    for bad in [corrupted, forged, frame] {
        r.radio.inbox.push_back(bad);
    }
    let after = r.poll(clock.advance(STEP));
    assert_eq!(
        after.target.map(|t| t.position()),
        Some(got),
        "bad frames moved the target"
    );
    let stats = *r.controller.rx_stats();
    assert_eq!(
        (
            stats.accepted,
            stats.corrupted,
            stats.forged,
            stats.replayed
        ),
        (1, 1, 1, 1),
        "{stats:?}"
    );
}

fn landmark_map() -> LandmarkMap {
    let mut map = LandmarkMap::new();
    for (id, x, y) in [(0u8, 3.0f32, 0.0f32), (1, 0.0, 3.0), (2, -3.0, 0.5)] {
        map.add(Landmark {
            id,
            position: Vec2::new(x, y),
            sigma_m: 0.0,
        })
        .unwrap();
    }
    map
}

fn sightings_from(pose: Pose, map: &LandmarkMap) -> Vec<Sighting> {
    map.landmarks()
        .iter()
        .map(|l| {
            let d = l.position - pose.position();
            Sighting {
                target: SightingTarget::Landmark(l.id),
                kind: MarkerKind::Landmark,
                range_m: d.norm(),
                bearing_rad: Some(d.y.atan2(d.x) - pose.theta),
            }
        })
        .collect()
}

#[test]
fn a_dead_camera_lowers_q_and_is_counted_and_the_loop_goes_on() {
    let start = Pose::new(0.0, 0.0, 0.0);
    let map = landmark_map();
    let mut cfg = config(1, start, 0.5).with_map(map.clone());
    cfg.fixed_validity = None; // q from the filter (Definition 1)
    let mut r = runner(cfg);
    let mut clock = MockClock::default();
    let mut q_seeing = 0.0;
    for _ in 0..100 {
        r.camera.frame = Some(sightings_from(start, &map));
        q_seeing = r.poll(clock.advance(STEP)).validity;
    }
    r.camera.failed = true;
    let mut q_dark = q_seeing;
    for _ in 0..400 {
        q_dark = r.poll(clock.advance(STEP)).validity;
    }
    println!("q with the camera: {q_seeing:.3}; after 20 s dark: {q_dark:.3}");
    assert!(
        q_dark < 0.5 * q_seeing,
        "q {q_seeing} with the camera, {q_dark} after 20 s dark"
    );
    assert!(q_dark > 0.0);
    assert_eq!(r.stats().camera_errors, 400);
    assert_eq!(r.controller.stats().steps, 500, "every step ran");
}

#[test]
fn device_errors_degrade_the_robot_but_never_stop_its_loop() {
    let start = Pose::new(0.0, 0.0, 0.0);
    let step = OdometryDelta {
        dx: 0.01,
        dy: 0.0,
        dtheta: 0.0,
    };
    let odometer = ScriptedOdometer::new((0..40).map(|i| {
        if i % 3 == 0 {
            Err(MockError("encoder glitch"))
        } else {
            Ok(step)
        }
    }));
    let drive = ScriptedDrive::new((0..40).map(|i| {
        if i % 5 == 0 {
            Err(MockError("H-bridge fault"))
        } else {
            Ok(())
        }
    }));
    let mut c = Controller::<128>::new(config(1, start, 0.6)).unwrap();
    c.start_formation(Shape::Line, 2, 1.0, 0.0, EPS).unwrap();
    let mut r = Runner::new(
        c,
        RadioPort::default(),
        odometer.clone(),
        CameraPort::default(),
        NotFitted,
        drive.clone(),
    );
    r.radio.failed = true;
    let mut clock = MockClock::default();
    for _ in 0..40 {
        let out = r.poll(clock.advance(STEP));
        assert!(out.estimate.is_finite());
    }
    odometer.done();
    drive.done();
    let s = *r.stats();
    assert_eq!(
        (s.odometer_errors, s.drive_errors, s.radio_receive_errors),
        (14, 8, 40),
        "{s:?}"
    );
    assert_eq!(
        drive.commands().len(),
        40,
        "a command every step, failing or not"
    );
    assert_eq!(r.controller.stats().odometry_missing, 14);
}

mod limits {
    use super::*;
    use proptest::prelude::*;

    fn odometry() -> impl Strategy<Value = OdometryDelta> {
        let v = prop_oneof![
            -1.0f32..1.0,
            Just(f32::NAN),
            Just(f32::INFINITY),
            Just(-1e30f32)
        ];
        (v.clone(), v.clone(), v).prop_map(|(dx, dy, dtheta)| OdometryDelta { dx, dy, dtheta })
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(24))]

        /// Whatever the sensors and the radio say, every command is within the body's limits,
        /// accelerations included.
        #[test]
        fn the_drive_never_exceeds_its_limits(
            odo in proptest::collection::vec(odometry(), 60),
            frames in proptest::collection::vec(proptest::collection::vec(any::<u8>(), 0..32), 0..20),
            goal in (-50.0f32..50.0, -50.0f32..50.0),
            legged in any::<bool>(),
        ) {
            let start = Pose::new(0.0, 0.0, 0.0);
            let mut cfg = config(1, start, 0.6);
            if legged {
                cfg = cfg.with_body(firmware_core::controller::BodySpec::Legged(LeggedSpec::AIBO), 0.15);
            }
            let mut r = runner(cfg);
            r.controller.set_goal(Vec2::new(goal.0, goal.1));
            let mut clock = MockClock::default();
            let mut prev = (0.0f32, 0.0f32, 0.0f32);
            let wheeled = WheeledLimits::new_checked(WheeledSpec::PIONEER).unwrap();
            let legs = firmware_core::motion::LeggedLimits::new_checked(LeggedSpec::AIBO).unwrap();
            for (i, d) in odo.iter().enumerate() {
                r.odometer.pending = *d;
                if let Some(f) = frames.get(i) {
                    r.radio.inbox.push_back(f.clone());
                }
                let out = r.poll(clock.advance(STEP));
                let next = out.command.body_velocity();
                let dt = STEP.secs_f32();
                match out.command {
                    BodyCommand::Wheeled { .. } => prop_assert!(wheeled.admits((prev.0, prev.2), (next.0, next.2), dt), "{prev:?} -> {next:?}"),
                    BodyCommand::Legged { .. } => prop_assert!(legs.admits(prev, next, dt), "{prev:?} -> {next:?}"),
                }
                prev = next;
            }
        }
    }
}

#[test]
fn ram_of_one_controller() {
    let bytes = size_of::<Controller<128>>();
    println!(
        "Controller<128>: {bytes} bytes ({} robots max)",
        firmware_core::config::MAX_ROBOTS
    );
    assert!(bytes < 64 * 1024);
}

fn broadcast_from(link: &mut Link<8>, slot: u32, x: f32, y: f32) -> Vec<u8> {
    let m = Message::Pose(PoseBroadcast {
        x: Coord::from_m(x).unwrap(),
        y: Coord::from_m(y).unwrap(),
        theta: Angle::ZERO,
        validity: Validity::from_q(0.9).unwrap(),
        alpha: Alpha::ZERO,
        uncertainty: PoseUncertainty::from_covariance(0.01, 0.0, 0.01).unwrap(),
    });
    let mut buf = [0u8; MAX_FRAME_LEN];
    link.encode(Slot(slot), &m, &mut buf).unwrap().to_vec()
}

/// The largest turn rate a legged robot of `role` commands over 40 steps, standing at its place
/// in a line at the origin, facing +x, while an independent teammate's heartbeats come from
/// (0, 3), 90° to its left; and the steps it took.
fn legged_turn_toward_teammate(role: Role) -> (f32, f32) {
    let start = Pose::new(0.0, 0.0, 0.0);
    let protocol = firmware_core::formation::ProtocolConfig::new(RobotId(1), role, Body::Legged)
        .with_epsilon(EPS)
        .with_period_slots(2);
    let cfg = ControllerConfig::new(RobotId(1), role, Body::Legged, KEY)
        .with_protocol(protocol)
        .with_localization(Localization::Filter {
            start: Some((start, 0.0, 0.0)),
        })
        .with_fixed_validity(0.8);
    let mut r = runner(cfg);
    let mut r1 = Link::<8>::new(&KEY, RobotId(0));
    let mut clock = MockClock::default();
    let mut max_omega = f32::MIN;
    for k in 0..40u32 {
        let hb = Message::Heartbeat(Heartbeat {
            x: Coord::from_m(0.0).unwrap(),
            y: Coord::from_m(3.0).unwrap(),
            vx: Speed::ZERO,
            vy: Speed::ZERO,
            role: Role::Independent,
            body: Body::Wheeled,
            radius: Radius::from_m(0.25).unwrap(),
            top_speed: TopSpeed::from_m_s(0.7).unwrap(),
            sigma: Sigma::from_m(0.1).unwrap(),
        });
        let mut buf = [0u8; MAX_FRAME_LEN];
        r.radio
            .inbox
            .push_back(r1.encode(Slot(k / 10), &hb, &mut buf).unwrap().to_vec());
        if k == 0 {
            // R0's pose broadcast from where the line puts the robot's place at the origin:
            // eq. 10 gives it its own position as target, so it has arrived and only turns.
            let line = Formation::new(Shape::Line, 2, 1.0).unwrap();
            let at = line.offset(0).unwrap() - line.offset(1).unwrap();
            r.radio
                .inbox
                .push_back(broadcast_from(&mut r1, 0, at.x, at.y));
        }
        let out = r.poll(clock.advance(STEP));
        if let BodyCommand::Legged { omega, .. } = out.command {
            max_omega = max_omega.max(omega);
        }
    }
    (max_omega, r.controller.stats().steps as f32)
}

/// A dependent legged robot turns to keep its independent teammate (its moving landmark,
/// eq. 4) in view; an independent one, which has landmarks of its own, does not.
#[test]
fn a_dependent_legged_robot_faces_its_independent_teammate() {
    let (dependent, steps) = legged_turn_toward_teammate(Role::Dependent);
    let (independent, _) = legged_turn_toward_teammate(Role::Independent);
    assert!(steps >= 40.0);
    assert!(
        dependent > 0.3,
        "the dependent robot turns left toward the teammate: ω {dependent}"
    );
    assert!(
        independent.abs() < 1e-3,
        "the independent robot keeps its heading: ω {independent}"
    );
}
