//! The localization filter on real data: UTIAS MRCLAM dataset 6 (five robots, Vicon truth).
//!
//! Invariant guarded: robots 1 and 2 localize from landmarks, and robots 3 to 5, which see no
//! landmark at all, localize from sightings of their teammates and the beliefs those broadcast
//! through the real protocol, far better than their dead reckoning. The bounds are the figures
//! measured with 128 particles and seed 1 (the replay is deterministic), plus about 12 %:
//! a regression of the filter shows here. See `host_sim::mrclam` for how the replay evaluates.
//!
//! Reads the dataset from `MRCLAM_DIR`, else `$HETFORM_SHARED/data/mrclam/dataset6`, else the
//! workspace's `../shared/data/mrclam/dataset6`; skipped, saying so, when it is absent.

use host_sim::mrclam::{self, Mode, ReplayConfig, ReplayResult};
use std::path::PathBuf;

fn dataset_dir() -> Option<PathBuf> {
    let dir = std::env::var_os("MRCLAM_DIR")
        .map(PathBuf::from)
        .or_else(|| {
            std::env::var_os("HETFORM_SHARED")
                .map(|s| PathBuf::from(s).join("data/mrclam/dataset6"))
        })
        .unwrap_or_else(|| {
            PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/data/mrclam/dataset6")
        });
    if dir.join("Barcodes.dat").is_file() {
        Some(dir)
    } else {
        eprintln!(
            "SKIP mrclam: no MRCLAM dataset at {} (set MRCLAM_DIR or HETFORM_SHARED)",
            dir.display()
        );
        None
    }
}

/// The replay as `host-sim mrclam` runs it: the cameras' range scale learned.
fn replay(data: &mrclam::Dataset, mode: Mode) -> ReplayResult {
    replay_with(data, mode, true)
}

fn replay_with(data: &mrclam::Dataset, mode: Mode, learn_range_scale: bool) -> ReplayResult {
    replay_config(data, &config(mode, learn_range_scale))
}

fn config(mode: Mode, learn_range_scale: bool) -> ReplayConfig {
    ReplayConfig {
        mode,
        particles: 128,
        seed: 1,
        range_only: false,
        raw_range: false,
        learn_range_scale,
        command_delay_us: 0,
        teammate_error_time_s: 0.0,
    }
}

fn replay_config(data: &mrclam::Dataset, config: &ReplayConfig) -> ReplayResult {
    mrclam::replay(data, config).expect("replay")
}

fn print(r: &ReplayResult) {
    for x in &r.robots {
        eprintln!(
            "{:?} robot {} rmse {:.4} m, dead reckoning {:.4} m, {} samples, {} sightings",
            r.mode, x.robot, x.rmse_m, x.dead_reckoning_rmse_m, x.samples, x.sightings_used
        );
    }
}

/// Each robot's RMSE, from robot `first` (0-based) on, is at most its measured figure times
/// `slack`.
fn assert_rmse_within(r: &ReplayResult, first: usize, measured: &[f64], slack: f64) {
    for (x, m) in r.robots.iter().skip(first).zip(measured) {
        assert!(
            x.rmse_m <= m * slack,
            "{:?} mode, robot {}: measured {m} m, now {x:?}",
            r.mode,
            x.robot
        );
    }
}

#[test]
fn mrclam_dataset6_independent_and_dependent_robots_localize() {
    let Some(dir) = dataset_dir() else { return };
    let data = mrclam::load(&dir).expect("dataset loads");
    let paper = replay(&data, Mode::Paper);
    let every = replay(&data, Mode::EveryTeammate);
    print(&paper);
    print(&every);

    for r in [&paper, &every] {
        // Dead reckoning drifts by metres; evaluation covers the whole run.
        for x in &r.robots {
            assert!(
                x.samples > 7000,
                "robot {} evaluated {} times",
                x.robot,
                x.samples
            );
            assert!(x.dead_reckoning_rmse_m > 1.5, "robot {}: {x:?}", x.robot);
            assert!(
                x.rmse_m < x.dead_reckoning_rmse_m / 2.0,
                "robot {}: {x:?}",
                x.robot
            );
        }
        // Every pose broadcast reached the four other robots through the protocol.
        assert!(r.frames_accepted > 35_000, "{}", r.frames_accepted);
    }

    // Measured (seed 1, 128 particles, range scale learned): independent 0.148 and 0.157 m
    // (the target, 0.15 m, is not reached by robot 2: its error is in two stretches
    // without a landmark in sight, 11 to 59 s and the last minutes, where it turns more than
    // commanded); dependent, paper mode 0.328, 0.586, 0.349 m, mean 0.421 m (target 0.6 m);
    // every-teammate mode 0.217, 0.562, 0.299 m, mean 0.359 m (target 0.35 m: missed at this
    // seed; over seeds 1 to 12 the mean is 0.355 m, from 0.317 to 0.415 m).
    assert_rmse_within(&paper, 0, &[0.1477, 0.1574], 1.05);
    assert!(paper.dependent_mean_rmse_m() <= 0.4208 * 1.12, "{paper:?}");
    assert!(every.dependent_mean_rmse_m() <= 0.3590 * 1.12, "{every:?}");
    // The target for the paper mode's dependent robots.
    assert!(paper.dependent_mean_rmse_m() <= 0.6, "{paper:?}");
    assert_rmse_within(&paper, 2, &[0.3276, 0.5857, 0.3490], 1.15);
    assert_rmse_within(&every, 2, &[0.2165, 0.5615, 0.2991], 1.15);
    // The learned scales find the bias Vicon shows (after the depth correction, measured range
    // over true range, mean of every landmark sighting: robot 1 1.029, robot 2 1.053); learned
    // 1.019 and 1.044. The dependent robots see no landmarks and keep 1.
    for (x, truth) in paper.robots.iter().zip([1.029, 1.053]) {
        eprintln!("robot {} learned range scale {:.4}", x.robot, x.range_scale);
        assert!(
            (x.range_scale - truth).abs() < 0.012,
            "robot {}: {x:?}",
            x.robot
        );
    }
    for x in paper.robots.iter().skip(2) {
        assert_eq!(
            x.range_scale, 1.0,
            "dependent robots see no landmarks: {x:?}"
        );
    }
    // Using every teammate beats using the independent ones only.
    assert!(every.dependent_mean_rmse_m() < paper.dependent_mean_rmse_m());
}

/// With the range scale fixed at 1 (`--range-scale fixed`), the ranges as read: robot 2, whose
/// camera reads 5.3 % long, is worse, and so is the paper mode; the every-teammate mode is
/// better at this seed (though worse over seeds 1 to 12: 0.368 against 0.355 m learned).
#[test]
fn mrclam_dataset6_fixed_range_scale() {
    let Some(dir) = dataset_dir() else { return };
    let data = mrclam::load(&dir).expect("dataset loads");
    let paper = replay_with(&data, Mode::Paper, false);
    let every = replay_with(&data, Mode::EveryTeammate, false);
    print(&paper);
    print(&every);
    for x in &paper.robots {
        assert_eq!(x.range_scale, 1.0, "{x:?}");
    }
    // Measured: independent 0.143 and 0.200 m; dependent, paper mode 0.404, 0.711, 0.383 m,
    // mean 0.499 m; every-teammate mode 0.216, 0.500, 0.305 m, mean 0.341 m.
    assert_rmse_within(&paper, 0, &[0.1433, 0.2000], 1.05);
    assert!(paper.dependent_mean_rmse_m() <= 0.4992 * 1.12, "{paper:?}");
    assert!(every.dependent_mean_rmse_m() <= 0.3405 * 1.12, "{every:?}");
    assert_rmse_within(&every, 2, &[0.2159, 0.5004, 0.3051], 1.15);
    // The learned scale is the better for robot 2 and the paper mode.
    let learned = replay(&data, Mode::Paper);
    assert!(learned.robots[1].rmse_m < paper.robots[1].rmse_m * 0.85);
    assert!(learned.dependent_mean_rmse_m() < paper.dependent_mean_rmse_m());
}

/// The teammate error time (10 s, opt-in), here with the range scale fixed, as it was first
/// measured: a teammate's repeated sightings count as one of its beliefs, not as independent
/// evidence. It makes the paper mode robust (over seeds 1 to 12 the dependent mean goes from
/// 0.540 to 0.483 m, the worst seed from 0.697 to 0.541 m, so that the 0.6 m target holds at
/// every seed) but not the every-teammate mode (0.368 → 0.376 m over seeds 1 to 12), which is
/// why it is not the default. Seed 7 is the one where the fixed scale alone misses the paper
/// target.
#[test]
fn mrclam_dataset6_teammate_error_time() {
    let Some(dir) = dataset_dir() else { return };
    let data = mrclam::load(&dir).expect("dataset loads");
    let with = |mode, seed| ReplayConfig {
        seed,
        teammate_error_time_s: 10.0,
        ..config(mode, false)
    };
    let paper = replay_config(&data, &with(Mode::Paper, 1));
    let every = replay_config(&data, &with(Mode::EveryTeammate, 1));
    print(&paper);
    print(&every);
    // Measured at seed 1: independent robots unchanged (they see no teammates' markers in this
    // replay's roles); dependent 0.498, 0.653, 0.385 m, mean 0.5119 m in paper mode; 0.218,
    // 0.446, 0.345 m, mean 0.3363 m with every teammate.
    assert_rmse_within(&paper, 0, &[0.1433, 0.2000], 1.01);
    assert!(paper.dependent_mean_rmse_m() <= 0.5119 * 1.12, "{paper:?}");
    assert!(every.dependent_mean_rmse_m() <= 0.3363 * 1.12, "{every:?}");
    // Seed 7: the default misses the paper target (0.697 m); with the correction, 0.470 m.
    let seed7 = replay_config(&data, &with(Mode::Paper, 7));
    print(&seed7);
    assert!(seed7.dependent_mean_rmse_m() <= 0.4698 * 1.12, "{seed7:?}");
    assert!(seed7.dependent_mean_rmse_m() <= 0.6, "{seed7:?}");
}
