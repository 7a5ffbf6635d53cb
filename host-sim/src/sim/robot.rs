//! One simulated robot: the real firmware (`firmware_core::hal::Runner` over a `Controller`)
//! on world ports, and how the world senses for it.

use firmware_core::controller::{
    BodySpec as FirmwareBody, ControllerConfig, Localization, Outputs, PassagePolicy,
};
use firmware_core::formation::ProtocolConfig;
use firmware_core::geometry::{Pose, Vec2};
use firmware_core::localization::{Bounds, FilterConfig, Landmark, LandmarkMap};
use firmware_core::motion::{LeggedSpec, WheeledSpec};
use firmware_core::time::{Duration, Instant};
use protocol::{Body, RobotId, Role, TeamKey};

use super::firmware::Firmware;

use crate::scenario::{LocalizationSpec, RoleSpec};
use crate::world::body::{Actuation, BodyKind, BodySpec};
use crate::world::geometry::P2;
use crate::world::noise::Noise;
use crate::world::sensors::{CameraSpec, LaserSpec, OdometrySpec};

/// The team key of every simulated team (teams are told apart by their radio channel).
pub const SIM_KEY: TeamKey = TeamKey(*b"host-sim team k.");

/// How a robot senses, as the world simulates it.
#[derive(Debug, Clone)]
pub struct Senses {
    /// Odometry errors.
    pub odometry: OdometrySpec,
    /// The camera.
    pub camera: CameraSpec,
    /// A laser, if fitted.
    pub laser: Option<LaserSpec>,
    /// Pose from a tracker instead of the filter.
    pub tracker: Option<(f64, f64)>,
    /// Which robots' markers this robot can recognise: by world index, their radio id.
    pub markers_of: Vec<Option<RobotId>>,
}

/// One robot of the simulation.
#[derive(Debug)]
pub struct SimRobot {
    /// Name from the scenario.
    pub name: String,
    /// World index.
    pub index: usize,
    /// Its team (radio channel).
    pub team: usize,
    /// Its role.
    pub role: Role,
    /// The radio id it was given (dependent robots that claim one start unassigned).
    pub id: RobotId,
    /// Its heterogeneous factor α.
    pub alpha: f64,
    /// The firmware.
    pub firmware: Box<dyn Firmware>,
    /// How it senses.
    pub senses: Senses,
    /// Waypoints still to drive through alone before the formation.
    pub approach: Vec<P2>,
    /// Route speed, m/s.
    pub route_speed: f64,
    /// The last outputs of the firmware.
    pub last: Option<Outputs>,
    /// It was lost at the last step (for logging the change).
    pub was_lost: bool,
    /// Noise streams: odometry, camera, laser, tracker.
    pub noise: [Noise; 4],
    /// The laser scan it was given this step, kept for the recording (see
    /// [`super::recording`]) while the simulation records.
    pub recorded_scan: Option<firmware_core::sensors::RangeScan>,
}

/// What the simulation needs to configure one robot.
#[derive(Debug, Clone)]
pub struct RobotSetup {
    /// Name.
    pub name: String,
    /// World index.
    pub index: usize,
    /// Team.
    pub team: usize,
    /// Radio id.
    pub id: RobotId,
    /// Role.
    pub role: RoleSpec,
    /// Body.
    pub body: BodySpec,
    /// α.
    pub alpha: f64,
    /// A fixed q.
    pub fixed_q: Option<f64>,
    /// True start pose.
    pub start: Pose,
    /// Start spread known to the filter.
    pub start_sigma_m: f64,
    /// Particles.
    pub particles: usize,
    /// Localization.
    pub localization: LocalizationSpec,
    /// Sensing.
    pub odometry: OdometrySpec,
    /// Camera.
    pub camera: CameraSpec,
    /// Laser.
    pub laser: Option<LaserSpec>,
    /// Approach waypoints.
    pub approach: Vec<P2>,
    /// Route speed.
    pub route_speed: f64,
}

/// What the whole team shares.
#[derive(Debug, Clone)]
pub struct TeamSetup {
    /// Robots in the team.
    pub members: usize,
    /// ε.
    pub epsilon: f64,
    /// Slot length, seconds.
    pub slot_s: f64,
    /// K.
    pub silence_slots: u32,
    /// Control period, seconds.
    pub control_s: f64,
    /// Landmarks.
    pub landmarks: Vec<(u8, P2)>,
    /// The static obstacles, as the firmware knows them.
    pub obstacles: Vec<firmware_core::avoidance::Obstacle>,
    /// Where robots can be: (min, max).
    pub bounds: (P2, P2),
    /// The corridor behaviour, if the formation sequence uses it.
    pub passage: Option<PassagePolicy>,
    /// Scenario seed.
    pub seed: u64,
}

/// The firmware's view of a body: limits no greater than what the world lets it do.
pub fn firmware_body(spec: &BodySpec) -> FirmwareBody {
    match spec.kind {
        BodyKind::Wheeled => FirmwareBody::Wheeled(WheeledSpec {
            max_speed: spec.max_speed as f32,
            max_turn_rate: spec.max_turn_rate as f32,
            max_wheel_speed: (spec.max_speed * 1.2) as f32,
            ..WheeledSpec::PIONEER
        }),
        BodyKind::Legged => FirmwareBody::Legged(LeggedSpec {
            max_vx: spec.max_speed as f32,
            max_vy: spec.max_lateral as f32,
            max_turn_rate: spec.max_turn_rate as f32,
            ..LeggedSpec::AIBO
        }),
    }
}

/// The firmware's configuration for one robot.
pub fn controller_config(robot: &RobotSetup, team: &TeamSetup) -> ControllerConfig {
    let role = match robot.role {
        RoleSpec::Independent => Role::Independent,
        RoleSpec::Dependent => Role::Dependent,
    };
    let body = firmware_body(&robot.body);
    let kind = if robot.body.kind == BodyKind::Wheeled {
        Body::Wheeled
    } else {
        Body::Legged
    };
    let control = Duration::from_micros((team.control_s * 1e6).round() as i64);
    // The owner of a slot needs a control step to notice it and the body's stopping time.
    let settle = Duration::from_micros((2 * control.micros()).max(100_000));
    let protocol = ProtocolConfig::new(robot.id, role, kind)
        .with_alpha(robot.alpha as f32)
        .with_epsilon(team.epsilon as f32)
        .with_slot(
            Duration::from_micros((team.slot_s * 1e6).round() as i64),
            settle,
        )
        .with_period_slots(team.members.min(firmware_core::config::MAX_ROBOTS) as u8)
        .with_silence_limit(team.silence_slots);
    let mut cfg = ControllerConfig::new(robot.id, role, kind, SIM_KEY)
        .with_protocol(protocol)
        .with_body(body, robot.body.radius as f32)
        .with_control_period(control)
        .with_seed(
            team.seed
                .wrapping_mul(0x9e37_79b9_7f4a_7c15)
                .wrapping_add(robot.index as u64),
        );
    cfg.localization = match robot.localization {
        LocalizationSpec::Tracker { .. } => Localization::External,
        LocalizationSpec::Filter => Localization::Filter {
            start: Some((robot.start, robot.start_sigma_m as f32, 0.05)),
        },
    };
    if let Some(q) = robot.fixed_q {
        cfg.fixed_validity = Some(q as f32);
    }
    let (lo, hi) = team.bounds;
    cfg.filter = FilterConfig {
        bounds: Bounds::new(lo.x as f32, lo.y as f32, hi.x as f32, hi.y as f32),
        ..FilterConfig::DEFAULT
    };
    let mut map = LandmarkMap::new();
    for &(id, p) in &team.landmarks {
        let _ = map.add(Landmark {
            id,
            position: Vec2::new(p.x as f32, p.y as f32),
            sigma_m: 0.0,
        });
    }
    cfg.map = map;
    cfg.avoider.cruise_speed = (robot.body.max_speed * 0.9) as f32;
    // A bumper reading names the middle of the segment pressed: half a segment of error.
    cfg.contact.bearing_error_rad = (std::f64::consts::PI / super::BUMPER_SEGMENTS) as f32;
    for o in team
        .obstacles
        .iter()
        .take(firmware_core::config::MAX_OBSTACLES)
    {
        let _ = cfg.map_obstacles.push(*o);
    }
    match (team.passage, role, robot.laser.is_some()) {
        (Some(p), Role::Independent, true) => cfg.passage = p,
        (Some(p), _, _) => cfg.passage = PassagePolicy { detect: false, ..p },
        (None, _, _) => cfg.passage.detect = false,
    }
    cfg
}

impl SimRobot {
    /// The actuation its last drive command asks of the body.
    pub fn actuation(&self) -> Actuation {
        let command = self.firmware.drive().command;
        command.map_or(Actuation::default(), |c| {
            let (vx, vy, omega) = c.body_velocity();
            Actuation {
                vx: vx as f64,
                vy: vy as f64,
                omega: omega as f64,
            }
        })
    }

    /// One control step of the firmware.
    pub fn poll(&mut self, now: Instant, tracker: Option<Pose>) {
        let out = self.firmware.poll_tracked(now, tracker);
        self.last = Some(out);
    }

    /// Frames sent since the last call.
    pub fn take_sent(&mut self) -> Vec<Vec<u8>> {
        std::mem::take(&mut self.firmware.ports().radio.outbox)
    }

    /// Delivers a frame.
    pub fn deliver(&mut self, frame: Vec<u8>) {
        self.firmware.ports().radio.inbox.push_back(frame);
    }
}
