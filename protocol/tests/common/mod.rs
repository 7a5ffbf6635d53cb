//! Strategies and fixtures shared by the protocol's integration tests.
#![allow(dead_code)]

use proptest::prelude::*;
use protocol::*;

pub const KEY: TeamKey = TeamKey(*b"hetform test key");

pub fn coord() -> impl Strategy<Value = Coord> {
    Coord::CODES.prop_map(|c| Coord::from_code(c).unwrap())
}
pub fn length() -> impl Strategy<Value = Length> {
    Length::CODES.prop_map(|c| Length::from_code(c).unwrap())
}
pub fn angle() -> impl Strategy<Value = Angle> {
    Angle::CODES.prop_map(|c| Angle::from_code(c).unwrap())
}
pub fn speed() -> impl Strategy<Value = Speed> {
    Speed::CODES.prop_map(|c| Speed::from_code(c).unwrap())
}
pub fn slot() -> impl Strategy<Value = Slot> {
    any::<u32>().prop_map(Slot)
}
pub fn stamp() -> impl Strategy<Value = Stamp> {
    (slot(), 0..FRAMES_PER_SLOT).prop_map(|(slot, index)| Stamp { slot, index })
}
pub fn role() -> impl Strategy<Value = Role> {
    prop_oneof![Just(Role::Independent), Just(Role::Dependent)]
}
pub fn body() -> impl Strategy<Value = Body> {
    prop_oneof![Just(Body::Wheeled), Just(Body::Legged)]
}
pub fn shape() -> impl Strategy<Value = Shape> {
    prop::sample::select(
        Shape::NAMED
            .iter()
            .copied()
            .chain([Shape::Custom])
            .collect::<Vec<_>>(),
    )
}
pub fn uncertainty() -> impl Strategy<Value = PoseUncertainty> {
    (any::<u8>(), any::<u8>(), Correlation::CODES).prop_map(|(x, y, r)| PoseUncertainty {
        sigma_x: Sigma::from_code(x),
        sigma_y: Sigma::from_code(y),
        rho: Correlation::from_code(r).unwrap(),
    })
}
pub fn event_kind() -> impl Strategy<Value = EventKind> {
    prop_oneof![
        (coord(), coord(), length()).prop_map(|(x, y, width)| EventKind::NarrowPassageAhead {
            x,
            y,
            width
        }),
        Just(EventKind::PassageCleared),
        (coord(), coord()).prop_map(|(x, y)| EventKind::ObstacleAhead { x, y }),
        Just(EventKind::GoalReached),
        Just(EventKind::Halt),
        Just(EventKind::Resume),
    ]
}

pub fn message() -> impl Strategy<Value = Message> {
    prop_oneof![
        (
            coord(),
            coord(),
            angle(),
            any::<u8>(),
            Alpha::CODES,
            uncertainty()
        )
            .prop_map(
                |(x, y, theta, q, a, uncertainty)| Message::Pose(PoseBroadcast {
                    x,
                    y,
                    theta,
                    validity: Validity::from_code(q),
                    alpha: Alpha::from_code(a).unwrap(),
                    uncertainty,
                })
            ),
        (
            any::<u8>(),
            shape(),
            length(),
            angle(),
            Gain::CODES,
            any::<u32>(),
            any::<u8>()
        )
            .prop_map(
                |(id, shape, scale, heading, g, p, members)| Message::Formation(FormationCommand {
                    id,
                    shape,
                    scale,
                    heading,
                    gain: Gain::from_code(g).unwrap(),
                    effective_period: Period(p),
                    members,
                })
            ),
        (
            any::<u8>(),
            any::<u8>(),
            proptest::collection::vec((coord(), coord()), 0..=OFFSETS_PER_MESSAGE)
        )
            .prop_map(
                |(id, first, v)| Message::FormationOffsets(FormationOffsets {
                    id,
                    first,
                    offsets: v.into_iter().map(|(x, y)| Offset { x, y }).collect(),
                })
            ),
        event_kind().prop_map(Message::Event),
        (any::<u32>(), any::<u8>(), role(), body()).prop_map(|(nonce, wanted, role, body)| {
            Message::SlotClaim(SlotClaim {
                nonce,
                wanted: RobotId(wanted),
                role,
                body,
            })
        }),
        (
            (coord(), coord(), speed(), speed()),
            (role(), body()),
            (any::<u8>(), any::<u8>(), any::<u8>())
        )
            .prop_map(
                |((x, y, vx, vy), (role, body), (r, v, s))| Message::Heartbeat(Heartbeat {
                    x,
                    y,
                    vx,
                    vy,
                    role,
                    body,
                    radius: Radius::from_code(r),
                    top_speed: TopSpeed::from_code(v),
                    sigma: Sigma::from_code(s),
                })
            ),
    ]
}
