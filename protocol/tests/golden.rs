//! Golden bytes: these pin the wire format of SPEC.md. A failure here means the encoding changed,
//! which is a protocol version bump, not a test to update.

use protocol::*;

const KEY: TeamKey = TeamKey(*b"hetform test key");

fn body(message: &Message) -> Vec<u8> {
    let mut buf = [0u8; 64];
    postcard::to_slice(message, &mut buf).unwrap().to_vec()
}

fn pose() -> Message {
    Message::Pose(PoseBroadcast {
        slot: Slot(0x0102_0304),
        x: Coord::from_m(1.0).unwrap(), // 1000 mm, zigzag 2000 = 0xd0 0x0f
        y: Coord::from_m(-0.002).unwrap(), // -2 mm, zigzag 3 = 0x03
        theta: Angle::from_rad(-1.5).unwrap(), // -1500 mrad, zigzag 2999 = 0xb7 0x17
        validity: Validity::from_code(200),
        alpha: Alpha::from_alpha(-0.25).unwrap(), // -32 = 0xe0
        uncertainty: PoseUncertainty {
            sigma_x: Sigma::from_code(0x90),
            sigma_y: Sigma::from_code(0xa0),
            rho: Correlation::from_code(-1).unwrap(), // 0xff
        },
    })
}

#[test]
fn pose_body_bytes() {
    assert_eq!(
        body(&pose()),
        [
            0x00, // Message::Pose
            0x04, 0x03, 0x02, 0x01, // slot, u32 LE
            0xd0, 0x0f, // x
            0x03, // y
            0xb7, 0x17, // theta
            0xc8, // validity
            0xe0, // alpha
            0x90, 0xa0, 0xff, // sigma_x, sigma_y, rho
        ]
    );
}

#[test]
fn formation_command_body_bytes() {
    let m = Message::Formation(FormationCommand {
        id: 7,
        shape: Shape::Diamond,
        scale: Length::from_m(1.5).unwrap(), // 1500 = 0xdc 0x0b
        heading: Angle::from_rad(0.0).unwrap(),
        gain: Gain::from_epsilon(0.25).unwrap(), // 250 = 0xfa 0x01
        effective_period: Period(300),
        members: 4,
    });
    assert_eq!(
        body(&m),
        [
            0x01, 0x07, 0x04, 0xdc, 0x0b, 0x00, 0xfa, 0x01, 0x2c, 0x01, 0x00, 0x00, 0x04
        ]
    );
}

#[test]
fn offsets_event_claim_heartbeat_body_bytes() {
    let offsets = Message::FormationOffsets(FormationOffsets {
        id: 9,
        first: 2,
        offsets: [Offset {
            x: Coord::from_code(-1).unwrap(),
            y: Coord::from_code(64).unwrap(),
        }]
        .into_iter()
        .collect(),
    });
    assert_eq!(body(&offsets), [0x02, 0x09, 0x02, 0x01, 0x01, 0x80, 0x01]);

    let event = Message::Event(TeamEvent {
        slot: Slot(1),
        kind: EventKind::PassageCleared,
    });
    assert_eq!(body(&event), [0x03, 0x01, 0x00, 0x00, 0x00, 0x01]);

    let claim = Message::SlotClaim(SlotClaim {
        nonce: 0xdead_beef,
        slot: Slot(2),
        wanted: RobotId(5),
        role: Role::Dependent,
        body: Body::Legged,
    });
    assert_eq!(
        body(&claim),
        [
            0x04, 0xef, 0xbe, 0xad, 0xde, 0x02, 0x00, 0x00, 0x00, 0x05, 0x01, 0x01
        ]
    );

    let heartbeat = Message::Heartbeat(Heartbeat {
        slot: Slot(3),
        x: Coord::ZERO,
        y: Coord::from_code(1).unwrap(),
        vx: Speed::from_code(-300).unwrap(), // zigzag 599 = 0xd7 0x04
        vy: Speed::ZERO,
        role: Role::Independent,
        body: Body::Wheeled,
    });
    assert_eq!(
        body(&heartbeat),
        [
            0x05, 0x03, 0x00, 0x00, 0x00, 0x00, 0x02, 0xd7, 0x04, 0x00, 0x00, 0x00
        ]
    );
}

#[test]
fn pose_frame_bytes() {
    let mut buf = [0u8; MAX_FRAME_LEN];
    let wire = encode_frame(
        &Authenticator::new(&KEY),
        RobotId(3),
        0x11,
        &pose(),
        &mut buf,
    )
    .unwrap();
    // COBS of: 01 03 11 00 00 00 | body | mac(4) | crc(2 LE), then the 0x00 delimiter.
    assert_eq!(wire, GOLDEN_POSE_FRAME, "pose frame changed: {wire:02x?}");
    let frame = decode_frame(&Authenticator::new(&KEY), wire).unwrap();
    assert_eq!(frame.message, pose());
}

/// Checked independently of this crate: the MAC with Python's `cryptography` (AES-128-CMAC), the
/// CRC-16/IBM-3740 and the COBS by hand.
const GOLDEN_POSE_FRAME: &[u8] = &[
    0x04, 0x01, 0x03, 0x11, // COBS code, version 1, sender 3, seq 0x11 ...
    0x01, 0x01, 0x01, // the seq's other two zero bytes and the Pose tag (0)
    0x15, // 20 non-zero bytes follow
    0x04, 0x03, 0x02, 0x01, 0xd0, 0x0f, 0x03, 0xb7, 0x17, 0xc8, 0xe0, 0x90, 0xa0,
    0xff, // body
    0xc1, 0x3d, 0xd6, 0x5d, // MAC
    0x4b, 0xa1, // CRC 0xa14b, LE
    0x00, // delimiter
];
