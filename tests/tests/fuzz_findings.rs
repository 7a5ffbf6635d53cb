//! What firmware-core's `step` fuzz target found, kept as tests of the Controller, for every
//! body and role the finding concerns (the fuzz target itself is in `firmware-core/fuzz`).

use firmware_core::controller::{Controller, ControllerConfig, Inputs, Localization, RadioPayload};
use firmware_core::geometry::Pose;
use firmware_core::time::{Duration, Instant};
use protocol::*;

const KEY: TeamKey = TeamKey(*b"fuzz finding key");

fn event_from(sender: &mut Link<8>, slot: u32, kind: EventKind) -> RadioPayload {
    let mut buf = [0u8; MAX_FRAME_LEN];
    let frame = sender
        .encode(Slot(slot), &Message::Event(kind), &mut buf)
        .unwrap();
    RadioPayload::new(frame).unwrap()
}

/// A robot without an id (a dependent robot before its claim succeeds) may send nothing but a
/// slot claim: teammates drop anything else from `RobotId::UNASSIGNED`. Told of a passage it is
/// already past, with no teammate in sight, it used to send `PassageCleared`, which no one took.
#[test]
fn a_robot_without_an_id_sends_only_what_its_teammates_accept() {
    for role in [Role::Dependent, Role::Independent] {
        for body in [Body::Wheeled, Body::Legged] {
            for passage_x in [-3.0f32, 0.0, 2.0] {
                let cfg = ControllerConfig::new(RobotId::UNASSIGNED, role, body, KEY)
                    .with_localization(Localization::External);
                let mut robot = Controller::<64>::new(cfg).unwrap();
                robot
                    .start_formation(Shape::Diamond, 4, 1.0, 0.0, 0.5)
                    .unwrap();
                let mut teammate = Link::<8>::new(&KEY, RobotId(0));
                let mut listener = Link::<64>::new(&KEY, RobotId(7));
                let mut now = Instant::ZERO;
                let mut sent = 0;
                for k in 0..200u32 {
                    now += Duration::from_millis(50);
                    let event = EventKind::NarrowPassageAhead {
                        x: Coord::from_m(passage_x).unwrap(),
                        y: Coord::ZERO,
                        width: Length::from_m(0.8).unwrap(),
                    };
                    let frames = [event_from(&mut teammate, k / 10, event)];
                    let inputs = Inputs {
                        frames: if k % 10 == 0 { &frames } else { &[] },
                        external_pose: Some(Pose::new(3.0, 0.0, 0.0)),
                        ..Inputs::default()
                    };
                    let out = robot.step(now, &inputs);
                    for p in &out.transmit {
                        let heard = listener.accept(p.as_bytes());
                        assert!(
                            heard.is_ok(),
                            "{role:?} {body:?}, passage at {passage_x}: step {k} sent a frame \
                             its teammates drop: {heard:?}"
                        );
                        sent += 1;
                    }
                }
                // It did speak: its claims went out (and were heard).
                assert!(sent > 0, "{role:?} {body:?}: sent nothing");
            }
        }
    }
}
