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
        x: Coord::from_m(1.0).unwrap(),    // 1000 mm, zigzag 2000 = 0xd0 0x0f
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

    let event = Message::Event(EventKind::PassageCleared);
    assert_eq!(body(&event), [0x03, 0x01]);
    let event = Message::Event(EventKind::NarrowPassageAhead {
        x: Coord::from_code(1).unwrap(),
        y: Coord::from_code(-1).unwrap(),
        width: Length::from_code(700).unwrap(), // 0xbc 0x05
    });
    assert_eq!(body(&event), [0x03, 0x00, 0x02, 0x01, 0xbc, 0x05]);

    let claim = Message::SlotClaim(SlotClaim {
        nonce: 0xdead_beef,
        wanted: RobotId(5),
        role: Role::Dependent,
        body: Body::Legged,
    });
    assert_eq!(
        body(&claim),
        [0x04, 0xef, 0xbe, 0xad, 0xde, 0x05, 0x01, 0x01]
    );

    assert_eq!(body(&heartbeat()), GOLDEN_HEARTBEAT_BODY);

    let placement = Message::Placement(Placement {
        robot: RobotId(5),
        x: Coord::from_code(1).unwrap(),
        y: Coord::from_code(-1).unwrap(),
        sigma: Sigma::from_m(0.032).unwrap(), // 2⁵ mm: code 80
    });
    assert_eq!(body(&placement), [0x06, 0x05, 0x02, 0x01, 0x50]);
}

fn heartbeat() -> Message {
    Message::Heartbeat(Heartbeat {
        x: Coord::ZERO,
        y: Coord::from_code(1).unwrap(),
        vx: Speed::from_code(-300).unwrap(), // zigzag 599 = 0xd7 0x04
        vy: Speed::ZERO,
        role: Role::Independent,
        body: Body::Legged,
        radius: Radius::from_m(0.25).unwrap(),       // 25 cm
        top_speed: TopSpeed::from_m_s(0.3).unwrap(), // 15 × 2 cm/s
        sigma: Sigma::from_m(0.032).unwrap(),        // 2⁵ mm: code 80
    })
}

const GOLDEN_HEARTBEAT_BODY: [u8; 11] = [
    0x05, // Message::Heartbeat
    0x00, 0x02, // x, y
    0xd7, 0x04, 0x00, // vx, vy
    0x00, 0x01, // role, body
    0x19, 0x0f, 0x50, // radius, top speed, sigma
];

fn encode(sender: u8, slot: u32, index: u8, m: &Message) -> Vec<u8> {
    let stamp = Stamp {
        slot: Slot(slot),
        index,
    };
    let mut buf = [0u8; MAX_FRAME_LEN];
    let auth = Authenticator::for_epoch(&KEY, stamp.slot.epoch());
    encode_frame(&auth, RobotId(sender), stamp, m, &mut buf)
        .unwrap()
        .to_vec()
}

#[test]
fn epoch_key_bytes() {
    // Slot 0x0102_0304 is in epoch 0x0102 = 258.
    assert_eq!(
        epoch_key(&KEY, 258).0,
        [
            0x23, 0xbf, 0xf2, 0xde, 0x23, 0x7a, 0xf9, 0x1c, 0x55, 0x63, 0x82, 0xdf, 0x1c, 0xa3,
            0xb7, 0xa4
        ]
    );
}

#[test]
fn pose_frame_bytes() {
    let wire = encode(3, 0x0102_0304, 2, &pose());
    // COBS of: 02 03 04 03 02 01 02 | body | mac(4) | crc(2 LE), then the 0x00 delimiter.
    assert_eq!(wire, GOLDEN_POSE_FRAME, "pose frame changed: {wire:02x?}");
    let mut link = Link::<8>::new(&KEY, RobotId(0));
    let frame = link.accept(&wire).unwrap();
    assert_eq!(frame.message, pose());
    assert_eq!(frame.sender, RobotId(3));
    assert_eq!(
        frame.stamp,
        Stamp {
            slot: Slot(0x0102_0304),
            index: 2
        }
    );
}

#[test]
fn heartbeat_frame_bytes() {
    let wire = encode(0, 7, 0, &heartbeat());
    assert_eq!(
        wire, GOLDEN_HEARTBEAT_FRAME,
        "heartbeat frame changed: {wire:02x?}"
    );
}

// Both frames were computed independently of this crate by `tools/golden_frames.py` (the MAC
// and the epoch key with Python's `cryptography`, AES-128-CMAC; the CRC-16/IBM-3740 and the COBS
// by hand), from SPEC.md alone.

const GOLDEN_POSE_FRAME: &[u8] = &[
    0x08, // COBS code: 7 non-zero bytes, then a zero (the Pose tag)
    0x02, 0x03, // version 2, sender 3
    0x04, 0x03, 0x02, 0x01, 0x02, // slot 0x01020304 LE, index 2
    0x11, // 16 non-zero bytes follow
    0xd0, 0x0f, 0x03, 0xb7, 0x17, 0xc8, 0xe0, 0x90, 0xa0, 0xff, // body after the tag
    0x0a, 0x35, 0xec, 0xc6, // MAC
    0xff, 0xb3, // CRC 0xb3ff, LE
    0x00, // delimiter
];

const GOLDEN_HEARTBEAT_FRAME: &[u8] = &[
    0x02, 0x02, // COBS code, version 2; then sender 0
    0x02, 0x07, // slot 7 ...
    0x01, 0x01, 0x01, // ... and its three zero bytes, then index 0
    0x02, 0x05, // the Heartbeat tag; then x = 0
    0x04, 0x02, 0xd7, 0x04, // y, vx; then vy = 0, role = 0
    0x01, 0x0b, 0x01, 0x19, 0x0f, 0x50, // body, radius, top speed, sigma
    0x37, 0x40, 0xc2, 0x8d, // MAC
    0x07, 0xb1, // CRC 0xb107, LE
    0x00, // delimiter
];
