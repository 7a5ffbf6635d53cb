//! Every message's worst case fits the 32-byte radio payload, and the `MAX_BODY_LEN` consts are
//! exactly the worst case: each is reached by the extreme values of its fields.

use protocol::*;

fn body_len(message: &Message) -> usize {
    let mut buf = [0u8; 64];
    postcard::to_slice(message, &mut buf).unwrap().len()
}

fn wire(message: &Message) -> Vec<u8> {
    // The largest slot and index: the header's fixed fields have no smaller or larger case.
    let mut link = Link::<4>::new(&TeamKey([7; 16]), RobotId(200));
    let mut buf = [0u8; MAX_FRAME_LEN];
    for _ in 0..FRAMES_PER_SLOT - 1 {
        link.encode(Slot(u32::MAX), message, &mut buf).unwrap();
    }
    link.encode(Slot(u32::MAX), message, &mut buf)
        .unwrap()
        .to_vec()
}

fn far() -> Coord {
    Coord::from_code(-Coord::CODES.end()).unwrap() // zigzag of the most negative value is largest
}

#[test]
fn pose_broadcast_worst_case() {
    let m = Message::Pose(PoseBroadcast {
        x: far(),
        y: far(),
        theta: Angle::from_code(-3142).unwrap(),
        validity: Validity::from_code(255),
        alpha: Alpha::from_code(-127).unwrap(),
        uncertainty: PoseUncertainty::UNKNOWN,
    });
    assert_eq!(body_len(&m), PoseBroadcast::MAX_BODY_LEN);
    assert_eq!(wire(&m).len(), wire_len(PoseBroadcast::MAX_BODY_LEN));
}

#[test]
fn formation_command_worst_case() {
    let m = Message::Formation(FormationCommand {
        id: 255,
        shape: Shape::Custom,
        scale: Length::from_code(*Length::CODES.end()).unwrap(),
        heading: Angle::from_code(-3142).unwrap(),
        gain: Gain::from_code(1999).unwrap(),
        effective_period: Period(u32::MAX),
        members: 255,
    });
    assert_eq!(body_len(&m), FormationCommand::MAX_BODY_LEN);
}

#[test]
fn formation_offsets_worst_case() {
    let offsets = core::iter::repeat_n(Offset { x: far(), y: far() }, OFFSETS_PER_MESSAGE);
    let m = Message::FormationOffsets(FormationOffsets {
        id: 255,
        first: 255,
        offsets: offsets.collect(),
    });
    assert_eq!(body_len(&m), FormationOffsets::MAX_BODY_LEN);
}

#[test]
fn team_event_worst_case() {
    let m = Message::Event(EventKind::NarrowPassageAhead {
        x: far(),
        y: far(),
        width: Length::from_code(*Length::CODES.end()).unwrap(),
    });
    assert_eq!(body_len(&m), EVENT_MAX_BODY_LEN);
    assert_eq!(wire(&m).len(), wire_len(EVENT_MAX_BODY_LEN));
}

#[test]
fn slot_claim_worst_case() {
    let m = Message::SlotClaim(SlotClaim {
        nonce: u32::MAX,
        wanted: RobotId(255),
        role: Role::Dependent,
        body: Body::Legged,
    });
    assert_eq!(body_len(&m), SlotClaim::MAX_BODY_LEN);
}

#[test]
fn heartbeat_worst_case() {
    let slow = Speed::from_code(-SPEED_MAX).unwrap();
    let m = Message::Heartbeat(Heartbeat {
        x: far(),
        y: far(),
        vx: slow,
        vy: slow,
        role: Role::Dependent,
        body: Body::Legged,
        radius: Radius::from_code(255),
        top_speed: TopSpeed::from_code(255),
        sigma: Sigma::UNKNOWN,
    });
    assert_eq!(body_len(&m), Heartbeat::MAX_BODY_LEN);
    assert_eq!(wire(&m).len(), wire_len(Heartbeat::MAX_BODY_LEN));
}

#[test]
fn placement_worst_case() {
    let m = Message::Placement(Placement {
        robot: RobotId(255),
        x: far(),
        y: far(),
        sigma: Sigma::UNKNOWN,
    });
    assert_eq!(body_len(&m), Placement::MAX_BODY_LEN);
    assert_eq!(wire(&m).len(), wire_len(Placement::MAX_BODY_LEN));
}

const SPEED_MAX: i16 = units::SPEED_MAX_MM_S;

#[test]
fn every_frame_fits_the_radio_payload() {
    const { assert!(MAX_FRAME_LEN <= RADIO_PAYLOAD_LEN) };
    assert_eq!(MAX_FRAME_LEN, wire_len(Message::MAX_BODY_LEN));
    // The table SPEC.md gives.
    let table = [
        ("pose", PoseBroadcast::MAX_BODY_LEN, 29),
        ("formation", FormationCommand::MAX_BODY_LEN, 30),
        ("formation-offsets", FormationOffsets::MAX_BODY_LEN, 31),
        ("event", EVENT_MAX_BODY_LEN, 26),
        ("slot-claim", SlotClaim::MAX_BODY_LEN, 23),
        ("heartbeat", Heartbeat::MAX_BODY_LEN, 31),
        ("placement", Placement::MAX_BODY_LEN, 24),
    ];
    for (name, body, frame) in table {
        assert_eq!(wire_len(body), frame, "{name}");
    }
}
