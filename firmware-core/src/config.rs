//! Every capacity of the firmware, in one place: the RAM a configuration needs is known at
//! compile time from these.

/// Most robots in a team: the formation tables, slot schedule and replay windows are this long.
///
/// Set at build time by the environment variable `HETFORM_MAX_ROBOTS` (1 to 254, default 64),
/// the way smoltcp sizes its tables: the Controller's tables grow linearly with it (its size at 8
/// is `size_controller_bytes` in `firmware-mcu/expected/budget.json`), so a chip that flies a
/// small team builds with a small number (`firmware-mcu` uses 8, through `[env]` in its
/// `.cargo/config.toml`). `build.rs`
/// refuses values outside the range; cargo rebuilds when the variable changes.
pub const MAX_ROBOTS: usize = include!(concat!(env!("OUT_DIR"), "/max_robots.rs"));

// Ids are `0..MAX_ROBOTS` in a `u8`; 255 is `RobotId::UNASSIGNED`.
const _: () = assert!(MAX_ROBOTS >= 1 && MAX_ROBOTS < protocol::RobotId::UNASSIGNED.0 as usize);

/// Most obstacles (static and moving) the avoidance layer tracks at once.
pub const MAX_OBSTACLES: usize = 16;
// The avoider indexes obstacles with u8 on the step's stack.
const _: () = assert!(MAX_OBSTACLES <= u8::MAX as usize);

/// Most objects the scan tracker follows at once (`avoidance::Tracker`): the small clusters of a
/// laser scan (bodies, posts) and the teammates seen by camera.
pub const MAX_TRACKS: usize = 6;

/// Most static landmarks in a localization map.
pub const MAX_LANDMARKS: usize = 32;

/// Most camera sightings handed to one control step.
pub const MAX_SIGHTINGS: usize = 8;

/// Most radio frames handed to one control step.
pub const MAX_FRAMES_PER_STEP: usize = 8;

/// Most beams in one range-sensor scan (a 180° laser at 1°: 181).
pub const MAX_SCAN_BEAMS: usize = 181;

/// Most waypoints of a travel route.
pub const MAX_WAYPOINTS: usize = 16;

// localization

/// Particles in each robot's localization filter (`localization::ParticleFilter`'s `N`, 64 to
/// 512): 128 fit a Cortex-M4F control step (about 3.3 KB of RAM) and localize on real data.
pub const PARTICLES: usize = 128;
