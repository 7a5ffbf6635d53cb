//! The whole firmware under arbitrary input: one robot's `Controller::step`, step after step, fed
//! wild sensor readings (NaN, infinities, huge and tiny values), wild timing (steps late, early,
//! repeated, clocks set back or jumped by centuries), garbage radio payloads, and frames that
//! this harness authenticates with the team key, so that they get past the MAC into the
//! formation protocol, the mission and the avoider: poses, heartbeats, events, slot claims and
//! formation commands from several teammate ids (and from ids that no teammate has), stamped with
//! slots near the robot's clock or anywhere, replayed, corrupted, packed several to a payload.
//!
//! Invariants, after every call into the firmware:
//! - no panic (and no arithmetic overflow: fuzz builds keep debug assertions);
//! - every body command is finite and within the body's limits (speed, turn rate, wheel speed);
//! - the pose estimate is finite and the validity q is in [0, 1];
//! - every frame the robot sends is one its teammates accept (authentic, fresh, well-formed);
//! - no heap allocation: the Controller's RAM is its static size, whatever it is fed (a counting
//!   global allocator; the harness itself allocates only between calls).
#![no_main]

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::RefCell;
use std::collections::HashMap;
use std::mem::MaybeUninit;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use arbitrary::Arbitrary;
use firmware_core::config::{MAX_ROBOTS, MAX_SCAN_BEAMS};
use firmware_core::controller::{
    BodySpec, Controller, ControllerConfig, Inputs, Localization, Outputs, RadioPayload,
};
use firmware_core::formation::{Formation, ProtocolConfig};
use firmware_core::geometry::{Pose, Vec2};
use firmware_core::localization::{Landmark, LandmarkMap};
use firmware_core::motion::BodyCommand;
use firmware_core::sensors::{
    Contact, MarkerKind, OdometryDelta, RangeScan, Sighting, SightingTarget,
};
use firmware_core::time::{Duration, Instant};
use libfuzzer_sys::fuzz_target;
use protocol::frame::encode_frame;
use protocol::*;

/// Particles. The filter's code is the same for any count (64 to 512; the shipped firmware has
/// 128): the smallest keeps executions fast, so that the fuzzer explores more inputs.
const PARTICLES: usize = 64;
/// Steps one input may take at most (longer inputs are cut): enough for several team periods at
/// the default slot timing when steps are long, few enough to keep executions fast.
const MAX_STEPS: usize = 48;
const KEY: TeamKey = TeamKey(*b"hetform fuzz key");

// ---------------------------------------------------------------------------------------------
// No heap: every allocation while the firmware runs is counted, and must not happen.

struct CountingAlloc;

static IN_FIRMWARE: AtomicBool = AtomicBool::new(false);
static FIRMWARE_ALLOCS: AtomicUsize = AtomicUsize::new(0);

// SAFETY: forwards to the system allocator unchanged; only counts.
unsafe impl GlobalAlloc for CountingAlloc {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if IN_FIRMWARE.load(Ordering::Relaxed) {
            FIRMWARE_ALLOCS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: the caller's contract is the system allocator's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: as above.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if IN_FIRMWARE.load(Ordering::Relaxed) {
            FIRMWARE_ALLOCS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: as above.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static ALLOC: CountingAlloc = CountingAlloc;

/// Runs `f` (a call into the firmware) and asserts that it allocated nothing.
fn firmware<R>(what: &str, f: impl FnOnce() -> R) -> R {
    FIRMWARE_ALLOCS.store(0, Ordering::Relaxed);
    IN_FIRMWARE.store(true, Ordering::Relaxed);
    let r = f();
    IN_FIRMWARE.store(false, Ordering::Relaxed);
    let n = FIRMWARE_ALLOCS.load(Ordering::Relaxed);
    assert_eq!(n, 0, "{what} allocated {n} times on the heap");
    r
}

// ---------------------------------------------------------------------------------------------
// The input.

/// An f32 drawn to hit the awkward values often.
#[derive(Arbitrary, Debug, Clone, Copy)]
enum Wild {
    /// Centimetres or centiradians: the everyday range.
    Small(i16),
    /// Any bit pattern (subnormals, signalling NaNs, ±0).
    Bits(u32),
    Nan,
    Inf,
    NegInf,
    /// ±1e30 and beyond: finite, but overflow after a multiplication or two.
    Huge(bool),
    Max(bool),
    /// The smallest normal and subnormal magnitudes.
    Tiny(bool),
}

impl Wild {
    fn f(self) -> f32 {
        match self {
            Wild::Small(c) => c as f32 / 100.0,
            Wild::Bits(b) => f32::from_bits(b),
            Wild::Nan => f32::NAN,
            Wild::Inf => f32::INFINITY,
            Wild::NegInf => f32::NEG_INFINITY,
            Wild::Huge(neg) => sign(neg, 1e30),
            Wild::Max(neg) => sign(neg, f32::MAX),
            Wild::Tiny(sub) => {
                if sub {
                    f32::from_bits(1)
                } else {
                    f32::MIN_POSITIVE
                }
            }
        }
    }
}

fn sign(neg: bool, v: f32) -> f32 {
    if neg { -v } else { v }
}

/// How much time passes before a step.
#[derive(Arbitrary, Debug, Clone, Copy)]
enum Delta {
    /// The control period the robot asked for (`next_step_at`).
    AsAsked,
    /// The control period, late or early by up to ±32 ms.
    Jitter(i16),
    /// Up to 65 s.
    Millis(u16),
    /// The same instant again.
    Same,
    /// Back in time, up to 4295 s.
    Back(u32),
    /// Anything (saturating at the ends of time).
    Raw(i64),
}

#[derive(Arbitrary, Debug)]
struct Setup {
    legged: bool,
    dependent: bool,
    /// `None`: unassigned (a dependent robot that claims its id).
    id: Option<u8>,
    localization: Loc,
    fixed_validity: Option<Wild>,
    landmarks: bool,
    obstacles: bool,
    members: u8,
    shape: u8,
    scale: Wild,
    heading: Wild,
    epsilon: Wild,
    route: Option<(Vec<(Wild, Wild)>, Wild)>,
    goal: Option<(Wild, Wild)>,
    seed: u64,
    start_us: i64,
}

#[derive(Arbitrary, Debug)]
enum Loc {
    Known(Wild, Wild, Wild, Wild, Wild),
    Unknown,
    External,
}

#[derive(Arbitrary, Debug)]
struct Step {
    delta: Delta,
    odometry: Option<(Wild, Wild, Wild)>,
    sightings: Option<Vec<SightingIn>>,
    scan: Option<ScanIn>,
    external_pose: Option<(Wild, Wild, Wild)>,
    /// A bumper's touch, at a wild bearing.
    contact: Option<Wild>,
    radio: Vec<Radio>,
    /// The robot's own frames of the last step, heard back.
    echo: bool,
    action: Option<Action>,
}

#[derive(Arbitrary, Debug)]
struct SightingIn {
    robot: bool,
    id: u8,
    kind: u8,
    range: Wild,
    bearing: Option<Wild>,
}

#[derive(Arbitrary, Debug)]
struct ScanIn {
    angle_min: Wild,
    angle_increment: Wild,
    max_range: Wild,
    /// A few values, repeated round the scan (a real scan's beams come in runs).
    pattern: Vec<Wild>,
    beams: u8,
}

#[derive(Arbitrary, Debug)]
enum Radio {
    /// A frame the harness authenticates with the team key.
    Frame {
        sender: Sender,
        slot: SlotAt,
        index: u8,
        message: Body,
        /// Into the previous payload if it fits (several frames in one payload).
        join: bool,
    },
    /// An earlier payload again (a replay, or a duplicate from the radio).
    Replay(u8),
    /// The last frame made, with one byte changed.
    Corrupt { at: u8, xor: u8 },
    /// Bytes from nowhere.
    Garbage(Vec<u8>),
}

#[derive(Arbitrary, Debug, Clone, Copy)]
enum Sender {
    /// One of a small team's ids.
    Teammate(u8),
    /// The robot's own id.
    Itself,
    /// Any id (ids past the team's size, and `RobotId::UNASSIGNED`).
    Raw(u8),
}

#[derive(Arbitrary, Debug, Clone, Copy)]
enum SlotAt {
    /// The robot's current slot plus this many.
    Near(i8),
    /// Any slot (other key epochs, the end of the counter).
    Raw(u32),
}

/// A message body, from raw wire codes brought into each field's range (so every body encodes).
#[derive(Arbitrary, Debug)]
enum Body {
    Pose {
        x: CoordIn,
        y: CoordIn,
        theta: i16,
        validity: u8,
        alpha: i8,
        sigma_x: u8,
        sigma_y: u8,
        rho: i8,
    },
    Heartbeat {
        x: CoordIn,
        y: CoordIn,
        vx: i16,
        vy: i16,
        dependent: bool,
        legged: bool,
        radius: u8,
        top_speed: u8,
        sigma: u8,
    },
    Event(EventIn),
    SlotClaim {
        nonce: u32,
        wanted: u8,
        dependent: bool,
        legged: bool,
    },
    Formation {
        id: u8,
        shape: u8,
        scale: u32,
        heading: i16,
        gain: u16,
        period: PeriodAt,
        members: u8,
    },
    Offsets {
        id: u8,
        first: u8,
        offsets: Vec<(CoordIn, CoordIn)>,
    },
    /// A teammate's laser placed `robot` (this robot's own id included, by chance or not).
    Placement {
        robot: u8,
        x: CoordIn,
        y: CoordIn,
        sigma: u8,
    },
}

#[derive(Arbitrary, Debug, Clone, Copy)]
enum CoordIn {
    /// Millimetres within ±32 m: where the robot is.
    Near(i16),
    /// Anywhere on the wire's range (±1048 m).
    Raw(i32),
}

#[derive(Arbitrary, Debug, Clone, Copy)]
enum PeriodAt {
    Soon(u8),
    Raw(u32),
}

#[derive(Arbitrary, Debug)]
enum EventIn {
    NarrowPassageAhead(CoordIn, CoordIn, u32),
    PassageCleared,
    ObstacleAhead(CoordIn, CoordIn),
    GoalReached,
    Halt,
    Resume,
}

#[derive(Arbitrary, Debug)]
enum Action {
    Goal(Wild, Wild),
    ClearGoal,
    Command {
        shape: u8,
        members: u8,
        scale: Wild,
        heading: Wild,
        epsilon: Wild,
    },
    Route(Vec<(Wild, Wild)>, Wild),
}

#[derive(Arbitrary, Debug)]
struct Run {
    setup: Setup,
    steps: Vec<Step>,
}

// ---------------------------------------------------------------------------------------------
// Wire values from raw codes.

macro_rules! code {
    ($ty:ty, $raw:expr) => {{
        let (lo, hi) = (*<$ty>::CODES.start(), *<$ty>::CODES.end());
        <$ty>::from_code(($raw).clamp(lo, hi)).expect("clamped into range")
    }};
}

impl CoordIn {
    fn coord(self) -> Coord {
        match self {
            CoordIn::Near(mm) => code!(Coord, mm as i32),
            CoordIn::Raw(c) => code!(Coord, c),
        }
    }
}

fn role(dependent: bool) -> Role {
    if dependent {
        Role::Dependent
    } else {
        Role::Independent
    }
}

fn body(legged: bool) -> protocol::Body {
    if legged {
        protocol::Body::Legged
    } else {
        protocol::Body::Wheeled
    }
}

/// The named shapes (not `Custom`, which needs offsets).
fn shape(k: u8) -> Shape {
    Shape::NAMED[k as usize % Shape::NAMED.len()]
}

/// Any shape, `Custom` included, as a wire value.
fn wire_shape(k: u8) -> Shape {
    if k % 9 == 8 { Shape::Custom } else { shape(k) }
}

impl Body {
    fn message(&self, now_period: u32) -> Message {
        match *self {
            Body::Pose {
                x,
                y,
                theta,
                validity,
                alpha,
                sigma_x,
                sigma_y,
                rho,
            } => Message::Pose(PoseBroadcast {
                x: x.coord(),
                y: y.coord(),
                theta: code!(Angle, theta),
                validity: Validity::from_code(validity),
                alpha: code!(Alpha, alpha),
                uncertainty: PoseUncertainty {
                    sigma_x: Sigma::from_code(sigma_x),
                    sigma_y: Sigma::from_code(sigma_y),
                    rho: code!(Correlation, rho),
                },
            }),
            Body::Heartbeat {
                x,
                y,
                vx,
                vy,
                dependent,
                legged,
                radius,
                top_speed,
                sigma,
            } => Message::Heartbeat(Heartbeat {
                x: x.coord(),
                y: y.coord(),
                vx: code!(Speed, vx),
                vy: code!(Speed, vy),
                role: role(dependent),
                body: body(legged),
                radius: Radius::from_code(radius),
                top_speed: TopSpeed::from_code(top_speed),
                sigma: Sigma::from_code(sigma),
            }),
            Body::Event(ref e) => Message::Event(match *e {
                EventIn::NarrowPassageAhead(x, y, w) => EventKind::NarrowPassageAhead {
                    x: x.coord(),
                    y: y.coord(),
                    width: code!(Length, w),
                },
                EventIn::PassageCleared => EventKind::PassageCleared,
                EventIn::ObstacleAhead(x, y) => EventKind::ObstacleAhead {
                    x: x.coord(),
                    y: y.coord(),
                },
                EventIn::GoalReached => EventKind::GoalReached,
                EventIn::Halt => EventKind::Halt,
                EventIn::Resume => EventKind::Resume,
            }),
            Body::Placement { robot, x, y, sigma } => Message::Placement(protocol::Placement {
                robot: RobotId(robot % MAX_ROBOTS as u8),
                x: x.coord(),
                y: y.coord(),
                sigma: Sigma::from_code(sigma),
            }),
            Body::SlotClaim {
                nonce,
                wanted,
                dependent,
                legged,
            } => Message::SlotClaim(protocol::SlotClaim {
                nonce,
                wanted: RobotId(wanted),
                role: role(dependent),
                body: body(legged),
            }),
            Body::Formation {
                id,
                shape,
                scale,
                heading,
                gain,
                period,
                members,
            } => Message::Formation(FormationCommand {
                id,
                shape: wire_shape(shape),
                scale: code!(Length, scale),
                heading: code!(Angle, heading),
                gain: code!(Gain, gain),
                effective_period: Period(match period {
                    PeriodAt::Soon(k) => now_period.saturating_add(k as u32),
                    PeriodAt::Raw(p) => p,
                }),
                members,
            }),
            Body::Offsets {
                id,
                first,
                ref offsets,
            } => Message::FormationOffsets(FormationOffsets {
                id,
                first,
                offsets: offsets
                    .iter()
                    .take(OFFSETS_PER_MESSAGE)
                    .map(|&(x, y)| Offset {
                        x: x.coord(),
                        y: y.coord(),
                    })
                    .collect(),
            }),
        }
    }
}

// ---------------------------------------------------------------------------------------------
// The robot.

fn config(s: &Setup) -> ControllerConfig {
    let members = (s.members % 8).max(1);
    let id = s.id.map_or(RobotId::UNASSIGNED, |i| RobotId(i % members));
    let role = role(s.dependent);
    let kind = body(s.legged);
    let protocol = ProtocolConfig::new(id, role, kind).with_period_slots(members);
    let mut cfg = ControllerConfig::new(id, role, kind, KEY)
        .with_protocol(protocol)
        .with_seed(s.seed)
        .with_localization(match s.localization {
            Loc::Known(x, y, t, sxy, st) => Localization::Filter {
                start: Some((Pose::new(x.f(), y.f(), t.f()), sxy.f(), st.f())),
            },
            Loc::Unknown => Localization::Filter { start: None },
            Loc::External => Localization::External,
        });
    if let Some(q) = s.fixed_validity {
        cfg = cfg.with_fixed_validity(q.f());
    }
    if s.landmarks {
        let mut map = LandmarkMap::new();
        for (id, x, y) in [
            (0u8, 4.0f32, 0.0f32),
            (1, 0.0, 4.0),
            (2, -4.0, 0.5),
            (3, 2.0, -3.0),
        ] {
            let _ = map.add(Landmark {
                id,
                position: Vec2::new(x, y),
                sigma_m: 0.05,
            });
        }
        cfg = cfg.with_map(map);
    }
    if s.obstacles {
        use firmware_core::avoidance::{Obstacle, ObstacleSource};
        let disc = Obstacle::circle(ObstacleSource::Map(0), Vec2::new(2.0, 1.0), 0.4);
        let wall = Obstacle::segment(
            ObstacleSource::Map(1),
            Vec2::new(-3.0, -2.0),
            Vec2::new(3.0, -2.0),
            0.05,
        );
        for o in [disc, wall].into_iter().flatten() {
            let _ = cfg.map_obstacles.push(o);
        }
    }
    cfg
}

fn waypoints(points: &[(Wild, Wild)]) -> Vec<Vec2> {
    points
        .iter()
        .take(20)
        .map(|&(x, y)| Vec2::new(x.f(), y.f()))
        .collect()
}

/// The body's limits, as the invariant reads them.
fn check_command(spec: &BodySpec, c: &BodyCommand) {
    let within = |v: f32, limit: f32| v.is_finite() && v.abs() <= limit;
    match (spec, *c) {
        (
            BodySpec::Wheeled(s),
            BodyCommand::Wheeled {
                v,
                omega,
                left,
                right,
            },
        ) => assert!(
            within(v, s.max_speed)
                && within(omega, s.max_turn_rate)
                && within(left, s.max_wheel_speed)
                && within(right, s.max_wheel_speed),
            "command {c:?} outside {s:?}"
        ),
        (BodySpec::Legged(s), BodyCommand::Legged { vx, vy, omega }) => assert!(
            within(vx, s.max_vx) && within(vy, s.max_vy) && within(omega, s.max_turn_rate),
            "command {c:?} outside {s:?}"
        ),
        _ => panic!("command {c:?} for the wrong body {spec:?}"),
    }
}

fn check_outputs(spec: &BodySpec, out: &Outputs, observer: &mut Link<MAX_ROBOTS>) {
    check_command(spec, &out.command);
    assert!(out.estimate.is_finite(), "estimate {:?}", out.estimate);
    assert!(
        (0.0..=1.0).contains(&out.validity),
        "validity {}",
        out.validity
    );
    for p in &out.transmit {
        let accepted = observer.accept(p.as_bytes());
        assert!(
            accepted.is_ok(),
            "a teammate refuses the robot's frame: {accepted:?}"
        );
    }
}

thread_local! {
    /// The robot, built again in place for every input (as a microcontroller builds it once in
    /// a static): allocated here once, outside the firmware's calls.
    static ROBOT: RefCell<Box<MaybeUninit<Controller<PARTICLES>>>> =
        RefCell::new(Box::new(MaybeUninit::uninit()));
    /// The team's epoch authenticators, derived once each.
    static KEYS: RefCell<HashMap<u32, Authenticator>> = RefCell::new(HashMap::new());
}

fn authenticated(sender: RobotId, stamp: Stamp, message: &Message) -> Option<Vec<u8>> {
    KEYS.with_borrow_mut(|keys| {
        if keys.len() > 64 {
            keys.clear();
        }
        let epoch = stamp.slot.epoch();
        let auth = keys
            .entry(epoch)
            .or_insert_with(|| Authenticator::for_epoch(&KEY, epoch));
        let mut buf = [0u8; MAX_FRAME_LEN];
        encode_frame(auth, sender, stamp, message, &mut buf)
            .ok()
            .map(<[u8]>::to_vec)
    })
}

fn run(input: &Run) {
    let setup = &input.setup;
    let cfg = config(setup);
    let spec = cfg.body;
    ROBOT.with_borrow_mut(|slot| {
        let Ok(robot) = firmware("init_in", move || Controller::init_in(slot, cfg)) else {
            return;
        };
        let members = (setup.members % 8).max(1) as usize;
        let _ = firmware("start_formation", || {
            robot.start_formation(
                shape(setup.shape),
                members,
                setup.scale.f(),
                setup.heading.f(),
                setup.epsilon.f(),
            )
        });
        if let Some((points, speed)) = &setup.route {
            let points = waypoints(points);
            let _ = firmware("start_route", || robot.start_route(&points, speed.f()));
        }
        if let Some((x, y)) = setup.goal {
            firmware("set_goal", || robot.set_goal(Vec2::new(x.f(), y.f())));
        }
        let mut observer = Link::<MAX_ROBOTS>::new(&KEY, RobotId(MAX_ROBOTS as u8 - 1));
        let mut now = Instant::from_micros(setup.start_us);
        let mut next = now;
        let mut history: Vec<RadioPayload> = Vec::new();
        let mut sent: Vec<RadioPayload> = Vec::new();
        for step in input.steps.iter().take(MAX_STEPS) {
            let period = robot.config().control_period;
            now = match step.delta {
                Delta::AsAsked => next.max(now),
                Delta::Jitter(us) => now + period + Duration::from_micros(us as i64),
                Delta::Millis(ms) => now + Duration::from_millis(ms as i64),
                Delta::Same => now,
                Delta::Back(us) => now - Duration::from_micros(us as i64),
                Delta::Raw(us) => Instant::from_micros(us),
            };
            if let Some(action) = &step.action {
                act(robot, now, action);
            }
            let slot = robot.protocol().slot_at(now);
            let period_slots = robot.protocol().config().period_slots.max(1) as u32;
            let echo = if step.echo { &sent[..] } else { &[] };
            let payloads = radio(step, slot, slot / period_slots, robot.id(), &history, echo);
            history.extend_from_slice(&payloads);
            if history.len() > 64 {
                history.drain(..32);
            }
            let sightings: Option<Vec<Sighting>> = step.sightings.as_ref().map(|s| {
                s.iter()
                    .take(12)
                    .map(|s| Sighting {
                        target: if s.robot {
                            SightingTarget::Robot(RobotId(s.id))
                        } else {
                            SightingTarget::Landmark(s.id)
                        },
                        kind: match s.kind % 3 {
                            0 => MarkerKind::Landmark,
                            1 => MarkerKind::SequencedColour,
                            _ => MarkerKind::SingleColour,
                        },
                        range_m: s.range.f(),
                        bearing_rad: s.bearing.map(Wild::f),
                    })
                    .collect()
            });
            let scan = step.scan.as_ref().map(|s| {
                let mut scan =
                    RangeScan::new(s.angle_min.f(), s.angle_increment.f(), s.max_range.f());
                if !s.pattern.is_empty() {
                    let beams = (s.beams as usize).min(MAX_SCAN_BEAMS);
                    for k in 0..beams {
                        let _ = scan.ranges.push(s.pattern[k % s.pattern.len()].f());
                    }
                }
                scan
            });
            let inputs = Inputs {
                odometry: step.odometry.map(|(dx, dy, dt)| OdometryDelta {
                    dx: dx.f(),
                    dy: dy.f(),
                    dtheta: dt.f(),
                }),
                sightings: sightings.as_deref(),
                scan: scan.as_ref(),
                frames: &payloads,
                external_pose: step
                    .external_pose
                    .map(|(x, y, t)| Pose::new(x.f(), y.f(), t.f())),
                contact: step.contact.map(|b| Contact { bearing_rad: b.f() }),
            };
            let out = firmware("step", || robot.step(now, &inputs));
            check_outputs(&spec, &out, &mut observer);
            next = out.next_step_at;
            sent.clear();
            sent.extend_from_slice(&out.transmit);
        }
    });
}

fn act(robot: &mut Controller<PARTICLES>, now: Instant, action: &Action) {
    match action {
        Action::Goal(x, y) => firmware("set_goal", || robot.set_goal(Vec2::new(x.f(), y.f()))),
        Action::ClearGoal => firmware("clear_goal", || robot.clear_goal()),
        Action::Command {
            shape: k,
            members,
            scale,
            heading,
            epsilon,
        } => {
            if let Ok(formation) = Formation::new(shape(*k), (*members % 9) as usize, scale.f()) {
                let _ = firmware("command_formation", || {
                    robot.command_formation(now, &formation, heading.f(), epsilon.f())
                });
            }
        }
        Action::Route(points, speed) => {
            let points = waypoints(points);
            let _ = firmware("start_route", || robot.start_route(&points, speed.f()));
        }
    }
}

/// The step's radio payloads.
fn radio(
    step: &Step,
    slot: u32,
    period: u32,
    own: RobotId,
    history: &[RadioPayload],
    echo: &[RadioPayload],
) -> Vec<RadioPayload> {
    let mut payloads: Vec<RadioPayload> = echo.to_vec();
    let mut last_frame: Option<Vec<u8>> = None;
    for r in step.radio.iter().take(12) {
        match r {
            Radio::Frame {
                sender,
                slot: at,
                index,
                message,
                join,
            } => {
                let sender = match *sender {
                    Sender::Teammate(k) => RobotId(k % 8),
                    Sender::Itself => own,
                    Sender::Raw(id) => RobotId(id),
                };
                let slot = match *at {
                    SlotAt::Near(d) => slot.saturating_add_signed(d as i32),
                    SlotAt::Raw(s) => s,
                };
                let stamp = Stamp {
                    slot: Slot(slot),
                    index: index % FRAMES_PER_SLOT,
                };
                let Some(frame) = authenticated(sender, stamp, &message.message(period)) else {
                    continue;
                };
                let joined = join
                    .then(|| payloads.last())
                    .flatten()
                    .and_then(|p| RadioPayload::new(&[p.as_bytes(), &frame].concat()));
                match joined {
                    Some(p) => *payloads.last_mut().expect("joined to it") = p,
                    None => payloads.extend(RadioPayload::new(&frame)),
                }
                last_frame = Some(frame);
            }
            Radio::Replay(k) => {
                if !history.is_empty() {
                    payloads.push(history[*k as usize % history.len()]);
                }
            }
            Radio::Corrupt { at, xor } => {
                if let Some(mut f) = last_frame.clone() {
                    let i = *at as usize % f.len();
                    f[i] ^= xor;
                    payloads.extend(RadioPayload::new(&f));
                }
            }
            Radio::Garbage(bytes) => payloads.extend(RadioPayload::new(
                &bytes[..bytes.len().min(RADIO_PAYLOAD_LEN)],
            )),
        }
    }
    payloads
}

fuzz_target!(|input: Run| run(&input));
