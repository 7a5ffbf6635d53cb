//! Budgets measured on target: instructions per call of each hot path, whole control steps, and
//! the sizes of the firmware's state. Prints one JSON line over semihosting and exits 0;
//! `check.py` adds the robot image's ELF sizes and compares with `expected/budget.json`.
//! README.md says how each figure is measured.
#![no_std]
#![no_main]

use core::hint::black_box;
use cortex_m_rt::entry;
use firmware_core::avoidance::{Avoider, AvoiderParams, Obstacle, ObstacleSource, Obstacles};
use firmware_core::config::MAX_ROBOTS;
use firmware_core::controller::{Controller, ControllerConfig, RadioPayload};
use firmware_core::formation::{Formation, Observation, Protocol, ProtocolConfig};
use firmware_core::geometry::{Pose, Vec2};
use firmware_core::localization::{Covariance2, FilterConfig, ParticleFilter, TeammateBelief};
use firmware_core::sensors::{MarkerKind, OdometryDelta, Sighting, SightingTarget};
use firmware_core::time::{Duration, Instant};
use firmware_mcu::board::PortRunner;
use firmware_mcu::chip;
use firmware_mcu::measure::{self, Counter};
use firmware_mcu::report::{Json, exit};
use firmware_mcu::team::{self, Echo, PARTICLES, SCALE, SHAPE, STEP, TEAM};
use firmware_mcu::world::{self, Eyes, World};
#[cfg(not(feature = "stm32f405"))]
use panic_semihosting as _;
use protocol::*;

const N: usize = PARTICLES;

/// `PROFILE_PHASE=<name> cargo build --release --bin budget` puts `tools/profile.py --window`
/// markers around one phase of the control-step measurements (closed, representative, worst).
const PROFILE_PHASE: Option<&str> = option_env!("PROFILE_PHASE");

fn profiling(phase: &str) -> bool {
    PROFILE_PHASE.is_some_and(|p| p.as_bytes() == phase.as_bytes())
}

/// Runs `f`, inside a profile window if `phase` is the one asked for.
fn phase<R>(name: &str, f: impl FnOnce() -> R) -> R {
    let on = profiling(name);
    if on {
        measure::profile_start();
    }
    let r = f();
    if on {
        measure::profile_stop();
    }
    r
}

#[entry]
fn main() -> ! {
    let chip = chip::init();
    measure::paint_stack();
    let Some(mut cp) = cortex_m::Peripherals::take() else {
        exit(false)
    };
    let c = Counter::new(&mut cp.SYST);
    let mut j = Json::new();
    j.chip(&chip);
    j.uint("instructions_per_tick_milli", c.per_tick_milli() as u64);
    j.uint("particles", N as u64)
        .uint("max_robots", MAX_ROBOTS as u64);
    let ok = fastmath(&c, &mut j)
        && filter(&c, &mut j)
        && formation(&c, &mut j)
        && avoidance(&c, &mut j)
        && perception(&c, &mut j)
        && link(&c, &mut j);
    let ok = ok && control_steps(&c, &mut j);
    j.uint("size_controller_bytes", size_of::<Controller<N>>() as u64)
        .uint(
            "size_controller_config_bytes",
            size_of::<ControllerConfig>() as u64,
        )
        .uint(
            "size_particle_filter_bytes",
            size_of::<ParticleFilter<N>>() as u64,
        )
        .uint("size_protocol_bytes", size_of::<Protocol>() as u64)
        .uint("size_avoider_bytes", size_of::<Avoider>() as u64)
        .uint("size_link_bytes", size_of::<Link<MAX_ROBOTS>>() as u64)
        .uint("size_runner_bytes", size_of::<PortRunner<N>>() as u64)
        .boolean("pass", ok)
        .print();
    exit(ok)
}

/// firmware_core::fastmath against libm, on the target itself: cost per call, and the error
/// bounds the host tests check, checked again here with the target's FPU (`sqrt` is
/// `VSQRT.F32` here, libm on the host).
fn fastmath(c: &Counter, j: &mut Json) -> bool {
    use firmware_core::fastmath as fm;
    let xs: [f32; 16] = core::array::from_fn(|i| -7.0 + 0.93 * i as f32);
    let mut acc = 0.0f32;
    let mut i = 0usize;
    let mut next = || {
        i += 1;
        xs[i % 16]
    };
    let sin_cos = c.mean(64, || {
        let (s, co) = fm::sin_cos(black_box(next()));
        acc += s + co;
    });
    let libm_sin_cos = c.mean(64, || {
        let x = black_box(next());
        acc += libm::sinf(x) + libm::cosf(x);
    });
    let sqrt = c.mean(64, || acc += fm::sqrt(black_box(next().abs())));
    let libm_sqrt = c.mean(64, || acc += libm::sqrtf(black_box(next().abs())));
    let atan2 = c.mean(64, || acc += fm::atan2(black_box(next()), 1.5));
    black_box(acc);
    // The bounds, on target: sqrt exact, sin/cos within 3e-7 of libm's (f64 inside) to |x| 1000.
    let (mut sqrt_exact, mut sc_err) = (true, 0.0f32);
    for k in 0..4000u32 {
        let x = f32::from_bits(k.wrapping_mul(0x9e37_79b9) >> 2);
        sqrt_exact &= fm::sqrt(x).to_bits() == libm::sqrtf(x).to_bits();
        let a = -1000.0 + 0.5 * k as f32;
        let (s, co) = fm::sin_cos(a);
        sc_err = sc_err
            .max((s - libm::sinf(a)).abs())
            .max((co - libm::cosf(a)).abs());
    }
    j.uint("fastmath_sin_cos", sin_cos as u64)
        .uint("libm_sinf_cosf", libm_sin_cos as u64)
        .uint("fastmath_sqrt", sqrt as u64)
        .uint("libm_sqrtf", libm_sqrt as u64)
        .uint("libm_atan2f", atan2 as u64)
        .boolean("fastmath_sqrt_exact", sqrt_exact)
        .num("fastmath_sin_cos_error_e9", sc_err * 1e9);
    sqrt_exact && sc_err < 3.5e-7
}

fn sighting_of(from: Pose, id: u8, at: Vec2) -> Sighting {
    let d = at - from.position();
    Sighting {
        target: SightingTarget::Landmark(id),
        kind: MarkerKind::Landmark,
        range_m: d.norm(),
        bearing_rad: Some(libm::atan2f(d.y, d.x) - from.theta),
    }
}

/// Predict, update (range and bearing; range only) and resample, per call and per particle.
fn filter(c: &Counter, j: &mut Json) -> bool {
    let Ok(mut f) = ParticleFilter::<N>::new_checked(FilterConfig::DEFAULT, 1) else {
        return false;
    };
    let truth = Pose::new(0.5, 0.3, 0.2);
    if f.init_pose(truth, 0.3, 0.1).is_err() {
        return false;
    }
    let odo = OdometryDelta {
        dx: 0.02,
        dy: 0.0,
        dtheta: 0.01,
    };
    let predict = phase("predict", || {
        c.mean(16, || {
            let _ = f.predict(black_box(&odo));
        })
    });
    let map = team::landmark_map();
    let now = Instant::from_micros(1_000_000);
    let s = sighting_of(truth, 3, Vec2::new(6.5, 0.0));
    let update = phase("update", || {
        c.mean(16, || {
            let _ = f.update_landmark(black_box(&s), &map, now);
        })
    });
    let belief = TeammateBelief {
        position: Vec2::new(2.0, 1.0),
        covariance: Covariance2::isotropic(0.01),
        validity: 0.9,
        received_at: now,
    };
    let ranged = Sighting {
        target: SightingTarget::Robot(RobotId(1)),
        kind: MarkerKind::SequencedColour,
        range_m: (belief.position - truth.position()).norm(),
        bearing_rad: None,
    };
    let update_range = c.mean(16, || {
        let _ = f.update_teammate(black_box(&ranged), &belief, now);
    });
    let summary = c.mean(16, || {
        black_box(f.summary(now));
    });
    // Resampling: each round spreads the particles, concentrates the weights with a sighting
    // (not counted), then counts the resampling itself.
    let mut total = 0u32;
    let rounds = 16;
    for _ in 0..rounds {
        let _ = f.init_pose(truth, 0.5, 0.2);
        let _ = f.update_landmark(&s, &map, now);
        let (n, out) = phase("resample", || c.count(|| f.resample_if_needed()));
        if !out.resampled {
            return false;
        }
        total += n;
    }
    let resample = total / rounds;
    j.uint("filter_predict", predict as u64)
        .uint("filter_predict_per_particle", (predict / N as u32) as u64)
        .uint("filter_update", update as u64)
        .uint("filter_update_per_particle", (update / N as u32) as u64)
        .uint("filter_update_range_only", update_range as u64)
        .uint("filter_resample", resample as u64)
        .uint("filter_resample_per_particle", (resample / N as u32) as u64)
        .uint("filter_summary", summary as u64);
    true
}

/// A formation step: one pose broadcast from the slot's owner, then the poll; and a poll alone.
fn formation(c: &Counter, j: &mut Json) -> bool {
    let cfg = ProtocolConfig::new(RobotId(0), Role::Independent, Body::Wheeled)
        .with_epsilon(team::EPSILON)
        .with_period_slots(TEAM as u8);
    let Ok(mut p) = Protocol::new(cfg) else {
        return false;
    };
    let Ok(square) = Formation::new(SHAPE, TEAM, SCALE) else {
        return false;
    };
    if p.start_in(&square, 0.0, team::EPSILON).is_err() {
        return false;
    }
    let obs = Observation::at(Pose::new(0.1, 0.2, 0.0), 0.8);
    let (mut with_pose, mut poll_only) = (0u32, 0u32);
    let rounds = 16u32;
    for k in 0..rounds {
        let slot = 1 + 4 * k; // robot 1's slot
        let at = Instant::from_micros(slot as i64 * 500_000 + 150_000);
        let message = Message::Pose(PoseBroadcast {
            x: Coord::from_m(1.6).unwrap_or(Coord::ZERO),
            y: Coord::from_m(0.9).unwrap_or(Coord::ZERO),
            theta: Angle::ZERO,
            validity: Validity::from_code(200),
            alpha: Alpha::ZERO,
            uncertainty: PoseUncertainty::UNKNOWN,
        });
        let stamp = Stamp {
            slot: Slot(slot),
            index: 0,
        };
        let inbox = [Frame {
            sender: RobotId(1),
            stamp,
            message,
        }];
        with_pose += c.count(|| p.step(at, &obs, black_box(&inbox))).0;
        let later = at + Duration::from_millis(50);
        poll_only += c.count(|| p.step(later, &obs, &[])).0;
    }
    if p.stats().updates < rounds {
        return false;
    }
    j.uint("formation_step", (with_pose / rounds) as u64)
        .uint("formation_poll", (poll_only / rounds) as u64);
    true
}

/// The avoider's steer with 1 and 8 obstacles near the path.
fn avoidance(c: &Counter, j: &mut Json) -> bool {
    let mut figures = [0u32; 2];
    for (k, count) in [1usize, 8].into_iter().enumerate() {
        let Ok(mut a) = Avoider::new_checked(AvoiderParams::default()) else {
            return false;
        };
        let mut obstacles = Obstacles::new();
        for i in 0..count {
            let x = 1.0 + 0.7 * i as f32;
            let y = if i % 2 == 0 { 0.1 } else { -0.9 };
            let Ok(o) = Obstacle::circle(ObstacleSource::Map(i as u16), Vec2::new(x, y), 0.2)
            else {
                return false;
            };
            let _ = obstacles.push(o);
        }
        let pose = Pose::new(0.0, 0.0, 0.0);
        let mut t = 0i64;
        figures[k] = c.mean(16, || {
            t += 50_000;
            black_box(a.steer(
                Instant::from_micros(t),
                pose,
                Vec2::new(0.3, 0.0),
                Vec2::new(6.0, 0.0),
                black_box(&obstacles),
            ));
        });
    }
    j.uint("avoidance_1_obstacle", figures[0] as u64)
        .uint("avoidance_8_obstacles", figures[1] as u64);
    true
}

/// A laser scan (181 beams, the world's two posts and three teammates in view) into obstacles,
/// and the narrow-passage detector on it, as the Controller runs them on a scan step.
fn perception(c: &Counter, j: &mut Json) -> bool {
    use firmware_core::avoidance::perception::{
        ExtractParams, detect_narrow_passage, extract_obstacles,
    };
    let me = Pose::new(0.0, 0.2, 0.3);
    let mut world = World::<TEAM>::new(
        [
            me,
            Pose::new(1.6, 0.9, 0.0),
            Pose::new(2.2, -0.8, 0.0),
            Pose::new(-0.5, 1.5, 0.0),
        ],
        [Eyes::Landmarks; TEAM],
        3,
    );
    let mut scan = firmware_core::sensors::RangeScan::new(0.0, 0.0, 0.0);
    world.scan(0, &mut scan);
    let params = ExtractParams::default();
    let mut out = Obstacles::new();
    let (extract, found) = phase("extract", || {
        c.count(|| {
            out.clear();
            extract_obstacles(black_box(&scan), me, &params, &mut out).map(|r| r.added)
        })
    });
    let (passage, _) = phase("passage", || {
        c.count(|| detect_narrow_passage(black_box(&scan), me, 0.0, 2.3, 4.0))
    });
    // The scan tracker on the same obstacles, scan after scan (5 Hz): association and the α-β
    // update of every circle, its tracks already live.
    let mut tracker = firmware_core::avoidance::Tracker::new();
    let track_params = firmware_core::avoidance::TrackerParams::default();
    let mut t = 0i64;
    let _ = tracker.update(Instant::from_micros(t), &track_params, 0.3, &mut out);
    let track = phase("track", || {
        c.mean(8, || {
            t += 200_000;
            black_box(tracker.update(
                Instant::from_micros(t),
                &track_params,
                0.3,
                black_box(&mut out),
            ));
        })
    });
    j.uint("perception_extract_obstacles", extract as u64)
        .uint("perception_narrow_passage", passage as u64)
        .uint("perception_track", track as u64);
    matches!(found, Ok(n) if n >= 3)
}

/// Encode + authenticate and verify + decode of a pose frame.
fn link(c: &Counter, j: &mut Json) -> bool {
    let key = TeamKey(*b"hetform team key");
    let mut tx = Link::<MAX_ROBOTS>::new(&key, RobotId(1));
    let mut rx = Link::<MAX_ROBOTS>::new(&key, RobotId(2));
    let pose = Message::Pose(PoseBroadcast {
        x: Coord::from_code(-12_345).unwrap_or(Coord::ZERO),
        y: Coord::from_code(6_789).unwrap_or(Coord::ZERO),
        theta: Angle::from_code(-1500).unwrap_or(Angle::ZERO),
        validity: Validity::from_code(200),
        alpha: Alpha::from_code(-40).unwrap_or(Alpha::ZERO),
        uncertainty: PoseUncertainty::UNKNOWN,
    });
    let mut wire = [0u8; MAX_FRAME_LEN];
    let mut frames = [[0u8; MAX_FRAME_LEN]; 16];
    let mut lens = [0usize; 16];
    let calls = 16u32;
    let mut i = 0usize;
    let encode = c.mean(calls, || {
        // One frame a slot, as a pose broadcast is.
        let f = tx
            .encode(Slot(1234 + i as u32), black_box(&pose), &mut wire)
            .map(|w| w.len())
            .unwrap_or(0);
        frames[i % 16][..f].copy_from_slice(&wire[..f]);
        lens[i % 16] = f;
        i += 1;
    });
    let mut k = 0usize;
    let mut accepted = 0u32;
    let decode = c.mean(calls, || {
        if rx
            .accept(black_box(&frames[k % 16][..lens[k % 16]]))
            .is_ok()
        {
            accepted += 1;
        }
        k += 1;
    });
    j.uint("pose_encode_authenticate", encode as u64)
        .uint("pose_verify_decode", decode as u64);
    accepted == calls
}

/// Running statistics of step counts.
#[derive(Default)]
struct Stats {
    n: u32,
    sum: u64,
    max: u32,
}

impl Stats {
    fn add(&mut self, v: u32) {
        self.n += 1;
        self.sum += v as u64;
        self.max = self.max.max(v);
    }
    fn mean(&self) -> u64 {
        self.sum / self.n.max(1) as u64
    }
}

/// Whole control steps (`Runner::poll`: device reads, `Controller::step`, drive and radio
/// writes) of robot 0 in the robot image's setting (scripted teammates, the on-chip world):
///
/// - closed loop: 30 s as the robot image runs it (3 sightings a frame, a scan at 5 Hz, the
///   teammates' traffic as it comes), mean and worst;
/// - representative: odometry, two landmark sightings and one received frame, no scan;
/// - worst: eight sightings, eight received frames (pose broadcasts and heartbeats) and a scan
///   with obstacles to extract, every step.
fn control_steps(c: &Counter, j: &mut Json) -> bool {
    let Some((start, places)) = team::scene() else {
        return false;
    };
    let mut echoes = [
        Echo::new(1, places[1]),
        Echo::new(2, places[2]),
        Echo::new(3, places[3]),
    ];
    let mut world = World::<TEAM>::new(
        [start, places[1], places[2], places[3]],
        [Eyes::Landmarks; TEAM],
        7,
    );
    let Some(r) = team::runner(0, Role::Independent, start) else {
        return false;
    };
    let Some(robot): Option<&'static mut PortRunner<N>> = cortex_m::singleton!(: PortRunner<N> = r)
    else {
        return false;
    };
    let dt = STEP.secs_f32();
    let mut k = 0i64;
    // The phase being profiled: its windows hold the control steps alone, not the on-chip
    // world's rendering or the scripted teammates' encoding between them.
    let window = core::cell::Cell::new(false);
    let mut step = |robot: &mut PortRunner<N>,
                    world: &mut World<TEAM>,
                    frames: &[RadioPayload],
                    scan: bool|
     -> u32 {
        let now = Instant::from_micros(k * STEP.micros());
        k += 1;
        world::deliver(robot, frames);
        world.sense(0, robot, scan);
        if window.get() {
            measure::profile_start();
        }
        let (n, _) = c.count(|| robot.poll(now));
        if window.get() {
            measure::profile_stop();
        }
        world.act(0, robot, dt);
        robot.radio.outbox.clear();
        n
    };
    let now_of = |k: i64| Instant::from_micros(k * STEP.micros());

    window.set(profiling("closed"));
    let mut closed = Stats::default();
    let mut closed_scan = Stats::default();
    for i in 0..600 {
        let mut frames = heapless::Vec::new();
        for e in echoes.iter_mut() {
            e.poll(now_of(i), &mut frames);
        }
        let scan = i % 4 == 0;
        let n = step(robot, &mut world, &frames, scan);
        if scan {
            closed_scan.add(n);
        } else {
            closed.add(n);
        }
    }

    window.set(profiling("representative"));
    world.camera.max_sightings = 2;
    let mut representative = Stats::default();
    for i in 0..40 {
        let mut frames = heapless::Vec::new();
        echoes[i % 3].heartbeat(now_of(600 + i as i64), &mut frames);
        representative.add(step(robot, &mut world, &frames, false));
    }

    window.set(profiling("worst"));
    world.camera.max_sightings = 8;
    world.camera.half_fov = core::f32::consts::PI;
    let mut worst = Stats::default();
    for i in 0..20 {
        let now = now_of(640 + i);
        let mut frames = heapless::Vec::new();
        for e in echoes.iter_mut() {
            e.pose(now, &mut frames);
            e.heartbeat(now, &mut frames);
        }
        echoes[0].heartbeat(now, &mut frames);
        echoes[1].heartbeat(now, &mut frames);
        worst.add(step(robot, &mut world, &frames, true));
    }
    j.uint("control_step", representative.mean())
        .uint("control_step_representative_max", representative.max as u64)
        .uint("control_step_closed_loop_mean", closed.mean())
        .uint("control_step_closed_loop_max", closed.max as u64)
        .uint("control_step_closed_loop_scan_mean", closed_scan.mean())
        .uint("control_step_closed_loop_scan_max", closed_scan.max as u64)
        .uint("control_step_worst_mean", worst.mean())
        .uint("control_step_worst", worst.max as u64);
    true
}
