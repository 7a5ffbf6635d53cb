//! The team every binary flies: four robots, 0.5 s slots, a 1.5 m square, the arena of
//! [`crate::world`]; and [`Echo`], a scripted teammate for the single-robot image.

use crate::board::{CameraPort, DrivePort, OdometerPort, PortRunner, RadioPort, RangeDevice};
use crate::world::{LANDMARKS, POSTS};
use core::mem::MaybeUninit;
use firmware_core::avoidance::{Obstacle, ObstacleSource};
use firmware_core::config::MAX_ROBOTS;
use firmware_core::controller::{Controller, ControllerConfig, Localization, RadioPayload};
use firmware_core::formation::Formation;
use firmware_core::geometry::{Pose, Vec2};
use firmware_core::hal::Runner;
use firmware_core::localization::{Landmark, LandmarkMap};
use firmware_core::time::{Duration, Instant};
use protocol::{
    Alpha, Angle, Body, Coord, Heartbeat, Link, MAX_FRAME_LEN, Message, PoseBroadcast,
    PoseUncertainty, Radius, RobotId, Role, Shape, Sigma, Slot, Speed, TeamKey, TopSpeed, Validity,
};

/// Particles in each robot's filter: `firmware_core::config::PARTICLES` (128), or what the
/// build-time variable `HETFORM_PARTICLES` says (64 to 512; for the smaller-chip figures).
pub const PARTICLES: usize = match option_env!("HETFORM_PARTICLES") {
    Some(s) => parse(s),
    None => firmware_core::config::PARTICLES,
};

const fn parse(s: &str) -> usize {
    let b = s.as_bytes();
    let mut i = 0;
    let mut n = 0;
    while i < b.len() {
        assert!(b[i].is_ascii_digit(), "HETFORM_PARTICLES must be a number");
        n = n * 10 + (b[i] - b'0') as usize;
        i += 1;
    }
    n
}

/// The team's key.
pub const KEY: TeamKey = TeamKey(*b"hetform team key");
/// The control period.
pub const STEP: Duration = Duration::from_millis(50);
/// Robots in the team.
pub const TEAM: usize = 4;
/// The formation: a square of side 1.5 m, heading 0.
pub const SHAPE: Shape = Shape::Rectangle;
/// Its neighbour spacing, metres.
pub const SCALE: f32 = 1.5;
/// The feedback gain ε.
pub const EPSILON: f32 = 0.5;

/// Where the square's centre is in the arena, metres.
pub const CENTRE: (f32, f32) = (0.5, 0.3);

/// The single-robot image's scene, shared by `robot` and the budgets' closed loop: every
/// robot's place in the square, and robot 0's start, 1.5 m from its place. (Small values only:
/// the callers build the world and the scripted teammates in their own frames.) `None` if the
/// square cannot be built (it always can).
pub fn scene() -> Option<(Pose, [Pose; TEAM])> {
    let square = Formation::new(SHAPE, TEAM, SCALE).ok()?;
    let places = core::array::from_fn(|i| {
        let f = square.offset(i).unwrap_or_default();
        Pose::new(CENTRE.0 + f.x, CENTRE.1 + f.y, 0.0)
    });
    let start = Pose::new(places[0].x - 1.2, places[0].y - 0.9, 0.4);
    Some((start, places))
}

/// The arena's landmarks as a localization map.
pub fn landmark_map() -> LandmarkMap {
    let mut map = LandmarkMap::new();
    for &(id, x, y) in &LANDMARKS {
        let _ = map.add(Landmark {
            id,
            position: Vec2::new(x, y),
            sigma_m: 0.0,
        });
    }
    map
}

#[inline(never)]
/// Robot `id`'s configuration: `role` decides what it sees (landmarks or markers); it starts
/// knowing `start` to within 0.1 m and 0.05 rad.
pub fn config(id: u8, role: Role, start: Pose) -> ControllerConfig {
    let protocol = firmware_core::formation::ProtocolConfig::new(RobotId(id), role, Body::Wheeled)
        .with_epsilon(EPSILON)
        .with_period_slots(TEAM as u8);
    // Field by field, not through the by-value `with_*` builders: each of those moves the whole
    // 1.7 KB configuration, and the copies would be on the boot stack.
    let mut cfg = ControllerConfig::new(RobotId(id), role, Body::Wheeled, KEY);
    cfg.protocol = protocol;
    cfg.map = landmark_map();
    cfg.localization = Localization::Filter {
        start: Some((start, 0.1, 0.05)),
    };
    cfg.control_period = STEP;
    cfg.seed = 0x5eed_0000 + id as u64;
    for (k, &(x, y, r)) in POSTS.iter().enumerate() {
        if let Ok(o) = Obstacle::circle(ObstacleSource::Map(k as u16), Vec2::new(x, y), r) {
            let _ = cfg.map_obstacles.push(o);
        }
    }
    cfg
}

/// Robot `id`'s Controller, in formation from boot.
pub fn controller(id: u8, role: Role, start: Pose) -> Option<Controller<PARTICLES>> {
    controller_with(id, role, start, |_| {})
}

/// Robot `id`'s Controller with its configuration edited by `edit`.
pub fn controller_with(
    id: u8,
    role: Role,
    start: Pose,
    edit: impl FnOnce(&mut ControllerConfig),
) -> Option<Controller<PARTICLES>> {
    let mut cfg = config(id, role, start);
    edit(&mut cfg);
    let mut c = Controller::<PARTICLES>::new(cfg).ok()?;
    c.start_formation(SHAPE, TEAM, SCALE, 0.0, EPSILON).ok()?;
    Some(c)
}

/// Robot `id` on this board's ports, built in `slot` (a `static`): [`Runner::init_in`], so
/// that boot needs no stack for a copy of the Runner. In formation from boot.
pub fn runner_in(
    slot: &mut MaybeUninit<PortRunner<PARTICLES>>,
    id: u8,
    role: Role,
    start: Pose,
) -> Option<&mut PortRunner<PARTICLES>> {
    let r = Runner::init_in(
        slot,
        config(id, role, start),
        RadioPort::default(),
        OdometerPort::default(),
        CameraPort::default(),
        RangeDevice::default(),
        DrivePort::default(),
    )
    .ok()?;
    r.controller
        .start_formation(SHAPE, TEAM, SCALE, 0.0, EPSILON)
        .ok()?;
    Some(r)
}

/// Robot `id` on this board's ports, by value (for the self-test and the budgets, whose stack
/// is not measured).
pub fn runner(id: u8, role: Role, start: Pose) -> Option<PortRunner<PARTICLES>> {
    runner_with(id, role, start, |_| {})
}

/// Robot `id` on this board's ports, its configuration edited by `edit`.
pub fn runner_with(
    id: u8,
    role: Role,
    start: Pose,
    edit: impl FnOnce(&mut ControllerConfig),
) -> Option<PortRunner<PARTICLES>> {
    Some(Runner::new(
        controller_with(id, role, start, edit)?,
        RadioPort::default(),
        OdometerPort::default(),
        CameraPort::default(),
        RangeDevice::default(),
        DrivePort::default(),
    ))
}

/// A scripted teammate: stands at a fixed pose and sends what a robot of the team sends, a pose
/// broadcast `settle` into its own slot and a heartbeat in every slot, authenticated with the
/// team's key. It lets the single-robot image receive real traffic without a second Controller.
#[derive(Debug)]
pub struct Echo {
    id: RobotId,
    /// Where it stands.
    pub pose: Pose,
    link: Link<MAX_ROBOTS>,
    last_slot: Option<u32>,
    sent_pose: Option<u32>,
}

impl Echo {
    /// Teammate `id` standing at `pose`.
    pub fn new(id: u8, pose: Pose) -> Self {
        Self {
            id: RobotId(id),
            pose,
            link: Link::new(&KEY, RobotId(id)),
            last_slot: None,
            sent_pose: None,
        }
    }

    /// The frames it sends by `now`, appended to `out`: a heartbeat at the start of every slot,
    /// its pose broadcast `settle` into its own.
    pub fn poll(&mut self, now: Instant, out: &mut heapless::Vec<RadioPayload, 8>) {
        let cfg = Self::timing();
        let slot_us = cfg.slot_length.micros();
        let slot = (now.micros() / slot_us) as u32;
        let into = now.micros() - slot as i64 * slot_us;
        if self.last_slot != Some(slot) {
            self.last_slot = Some(slot);
            self.heartbeat(now, out);
        }
        let mine = slot % TEAM as u32 == self.id.0 as u32;
        if mine && into >= cfg.settle.micros() && self.sent_pose != Some(slot) {
            self.sent_pose = Some(slot);
            self.pose(now, out);
        }
    }

    fn timing() -> firmware_core::formation::ProtocolConfig {
        firmware_core::formation::ProtocolConfig::new(RobotId(0), Role::Independent, Body::Wheeled)
    }

    fn slot(now: Instant) -> Slot {
        Slot((now.micros() / Self::timing().slot_length.micros()) as u32)
    }

    fn position(&self) -> (Coord, Coord) {
        (
            Coord::from_m(self.pose.x).unwrap_or(Coord::ZERO),
            Coord::from_m(self.pose.y).unwrap_or(Coord::ZERO),
        )
    }

    /// Sends a heartbeat now (whatever the slot).
    pub fn heartbeat(&mut self, now: Instant, out: &mut heapless::Vec<RadioPayload, 8>) {
        let (x, y) = self.position();
        let hb = Message::Heartbeat(Heartbeat {
            x,
            y,
            vx: Speed::ZERO,
            vy: Speed::ZERO,
            role: Role::Independent,
            body: Body::Wheeled,
            radius: Radius::from_code(25),
            top_speed: TopSpeed::from_code(25),
            sigma: Sigma::from_code(0x60),
        });
        self.send(now, &hb, out);
    }

    /// Sends its pose broadcast now (whatever the slot).
    pub fn pose(&mut self, now: Instant, out: &mut heapless::Vec<RadioPayload, 8>) {
        let (x, y) = self.position();
        let pose = Message::Pose(PoseBroadcast {
            x,
            y,
            theta: Angle::from_rad(self.pose.theta).unwrap_or(Angle::ZERO),
            validity: Validity::from_q(0.9).unwrap_or(Validity::from_code(230)),
            alpha: Alpha::ZERO,
            uncertainty: PoseUncertainty::from_covariance(0.0025, 0.0, 0.0025)
                .unwrap_or(PoseUncertainty::UNKNOWN),
        });
        self.send(now, &pose, out);
    }

    fn send(&mut self, now: Instant, m: &Message, out: &mut heapless::Vec<RadioPayload, 8>) {
        let mut wire = [0u8; MAX_FRAME_LEN];
        if let Ok(frame) = self.link.encode(Self::slot(now), m, &mut wire)
            && let Some(p) = RadioPayload::new(frame)
        {
            let _ = out.push(p);
        }
    }
}
