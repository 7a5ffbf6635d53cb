//! One simulated robot's firmware behind one type, whatever its particle count: the
//! `firmware_core::hal::Runner` on the world's ports, built for the count the scenario chose by
//! [`ParticleCount::run`] (the only dispatch over counts), and used through the
//! [`Firmware`] trait.

use firmware_core::controller::{
    ConfigError, Controller, ControllerConfig, ControllerStats, Outputs,
};
use firmware_core::formation::{Formation, Protocol};
use firmware_core::geometry::{Pose, Vec2};
use firmware_core::hal::Runner;
use firmware_core::localization::{ParticleCount, WithParticles};
use firmware_core::time::Instant;
use hal_mock::world::{CameraPort, DrivePort, OdometerPort, RadioPort, RangePort};
use protocol::{RobotId, RxStats};

/// The firmware on the world's ports, with `N` particles.
pub type PortRunner<const N: usize> =
    Runner<RadioPort, OdometerPort, CameraPort, RangePort, DrivePort, N>;

/// The world's side of a robot's devices: what the simulation writes (sensor readings, received
/// frames, a bumper contact) and reads (sent frames, the drive command).
#[derive(Debug)]
pub struct Ports<'a> {
    /// The radio.
    pub radio: &'a mut RadioPort,
    /// The odometer.
    pub odometer: &'a mut OdometerPort,
    /// The camera.
    pub camera: &'a mut CameraPort,
    /// The laser.
    pub range: &'a mut RangePort,
    /// The drive and its bumper.
    pub drive: &'a mut DrivePort,
}

/// What the simulation does with a robot's firmware: the part of the Controller's interface that
/// does not depend on the particle count, and the ports.
pub trait Firmware: std::fmt::Debug + Send {
    /// One control step ([`Runner::poll_tracked`]).
    fn poll_tracked(&mut self, now: Instant, tracker: Option<Pose>) -> Outputs;
    /// The devices.
    fn ports(&mut self) -> Ports<'_>;
    /// The drive, to read its command.
    fn drive(&self) -> &DrivePort;
    /// [`Controller::id`].
    fn id(&self) -> RobotId;
    /// [`Controller::protocol`].
    fn protocol(&self) -> &Protocol;
    /// [`Controller::stats`].
    fn stats(&self) -> &ControllerStats;
    /// [`Controller::rx_stats`].
    fn rx_stats(&self) -> &RxStats;
    /// [`Controller::obstacles`]: what the last step avoided (for diagnostics).
    fn obstacles(&self) -> &firmware_core::avoidance::Obstacles;
    /// The filter's worst-axis position σ at `now`, metres (for diagnostics).
    fn position_sigma(&self, now: Instant) -> f32;
    /// Every `stride`-th particle's position (for the recording).
    fn particle_positions(&self, stride: usize) -> Vec<(f32, f32)>;
    /// The number of particles.
    fn particles(&self) -> usize;
    /// [`Controller::set_goal`].
    fn set_goal(&mut self, goal: Vec2);
    /// [`Controller::clear_goal`].
    fn clear_goal(&mut self);
    /// [`Controller::set_team_roles`].
    fn set_team_roles(&mut self, roles: &[protocol::Role]);
    /// [`Controller::start_in`].
    ///
    /// # Errors
    /// As [`Controller::start_in`].
    fn start_in(
        &mut self,
        formation: &Formation,
        heading: f32,
        eps: f32,
    ) -> Result<(), ConfigError>;
    /// [`Controller::start_route`].
    ///
    /// # Errors
    /// As [`Controller::start_route`].
    fn start_route(&mut self, waypoints: &[Vec2], speed: f32) -> Result<(), ConfigError>;
    /// [`Controller::command_formation`].
    ///
    /// # Errors
    /// As [`Controller::command_formation`].
    fn command_formation(
        &mut self,
        now: Instant,
        formation: &Formation,
        heading: f32,
        eps: f32,
    ) -> Result<(), ConfigError>;
}

impl<const N: usize> Firmware for PortRunner<N> {
    fn poll_tracked(&mut self, now: Instant, tracker: Option<Pose>) -> Outputs {
        Runner::poll_tracked(self, now, tracker)
    }
    fn ports(&mut self) -> Ports<'_> {
        Ports {
            radio: &mut self.radio,
            odometer: &mut self.odometer,
            camera: &mut self.camera,
            range: &mut self.range,
            drive: &mut self.drive,
        }
    }
    fn drive(&self) -> &DrivePort {
        &self.drive
    }
    fn id(&self) -> RobotId {
        self.controller.id()
    }
    fn protocol(&self) -> &Protocol {
        self.controller.protocol()
    }
    fn stats(&self) -> &ControllerStats {
        self.controller.stats()
    }
    fn rx_stats(&self) -> &RxStats {
        self.controller.rx_stats()
    }
    fn obstacles(&self) -> &firmware_core::avoidance::Obstacles {
        self.controller.obstacles()
    }
    fn position_sigma(&self, now: Instant) -> f32 {
        let c = self.controller.filter().summary(now).covariance;
        firmware_core::fastmath::sqrt(c.xx.max(c.yy).max(0.0))
    }
    fn particle_positions(&self, stride: usize) -> Vec<(f32, f32)> {
        let particles = self.controller.filter().particles();
        particles
            .step_by(stride.max(1))
            .map(|(p, _)| (p.x, p.y))
            .collect()
    }
    fn particles(&self) -> usize {
        N
    }
    fn set_goal(&mut self, goal: Vec2) {
        self.controller.set_goal(goal);
    }
    fn clear_goal(&mut self) {
        self.controller.clear_goal();
    }
    fn set_team_roles(&mut self, roles: &[protocol::Role]) {
        self.controller.set_team_roles(roles);
    }
    fn start_in(
        &mut self,
        formation: &Formation,
        heading: f32,
        eps: f32,
    ) -> Result<(), ConfigError> {
        self.controller.start_in(formation, heading, eps)
    }
    fn start_route(&mut self, waypoints: &[Vec2], speed: f32) -> Result<(), ConfigError> {
        self.controller.start_route(waypoints, speed)
    }
    fn command_formation(
        &mut self,
        now: Instant,
        formation: &Formation,
        heading: f32,
        eps: f32,
    ) -> Result<(), ConfigError> {
        self.controller
            .command_formation(now, formation, heading, eps)
    }
}

/// Builds a robot's firmware for a particle count: the work [`ParticleCount::run`] does.
struct Build(ControllerConfig);

impl WithParticles for Build {
    type Output = anyhow::Result<Box<dyn Firmware>>;
    fn run<const N: usize>(self) -> Self::Output {
        let controller = Controller::<N>::new(self.0)
            .map_err(|e| anyhow::anyhow!("robot configuration: {e}"))?;
        Ok(Box::new(Runner::new(
            controller,
            RadioPort::default(),
            OdometerPort::default(),
            CameraPort::default(),
            RangePort::default(),
            DrivePort::default(),
        )))
    }
}

/// The firmware of one robot with `particles` particles, configured by `config`.
///
/// # Errors
/// A configuration the firmware refuses.
pub fn build(
    particles: ParticleCount,
    config: ControllerConfig,
) -> anyhow::Result<Box<dyn Firmware>> {
    particles.run(Build(config))
}

/// Bytes of one robot's firmware with `particles` particles.
pub fn firmware_bytes(particles: ParticleCount) -> usize {
    struct Size;
    impl WithParticles for Size {
        type Output = usize;
        fn run<const N: usize>(self) -> usize {
            size_of::<PortRunner<N>>()
        }
    }
    particles.run(Size)
}
