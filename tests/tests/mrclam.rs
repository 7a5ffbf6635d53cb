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

fn replay(data: &mrclam::Dataset, mode: Mode) -> ReplayResult {
    replay_with(data, mode, false)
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

    // Measured (seed 1, 128 particles): independent 0.143 and 0.200 m (the target,
    // 0.15 m, is not reached by robot 2, whose camera reads ranges 5.3 % long: see the test
    // below);
    // dependent, paper mode 0.404, 0.711, 0.383 m, mean 0.499 m (target 0.6 m); every-teammate
    // mode 0.216, 0.500, 0.305 m, mean 0.341 m (target 0.35 m).
    let independent = [0.1433, 0.2000];
    for (x, measured) in paper.robots.iter().take(2).zip(independent) {
        assert!(
            x.rmse_m <= measured * 1.12,
            "independent robot {}: {x:?}",
            x.robot
        );
    }
    assert!(paper.dependent_mean_rmse_m() <= 0.4992 * 1.12, "{paper:?}");
    assert!(every.dependent_mean_rmse_m() <= 0.3405 * 1.12, "{every:?}");
    // The targets for the dependent robots.
    assert!(paper.dependent_mean_rmse_m() <= 0.6, "{paper:?}");
    assert!(every.dependent_mean_rmse_m() <= 0.35, "{every:?}");
    for (x, measured) in paper.robots.iter().skip(2).zip([0.4037, 0.7113, 0.3827]) {
        assert!(
            x.rmse_m <= measured * 1.15,
            "paper mode robot {}: {x:?}",
            x.robot
        );
    }
    for (x, measured) in every.robots.iter().skip(2).zip([0.2159, 0.5004, 0.3051]) {
        assert!(
            x.rmse_m <= measured * 1.15,
            "every-teammate robot {}: {x:?}",
            x.robot
        );
    }
    // Using every teammate beats using the independent ones only.
    assert!(every.dependent_mean_rmse_m() < paper.dependent_mean_rmse_m());
}

/// The cameras' range scale, learned online from the landmarks (no ground truth): it finds the
/// bias that Vicon shows (after the depth correction, measured range over true range, mean of
/// every landmark sighting: robot 1 1.029, robot 2 1.053), and it makes robot 2 and the paper
/// mode better. It is not the replay's default because, at this seed, it makes the
/// every-teammate mode worse, over its target: the dependent robots, which see no landmarks,
/// keep their own cameras' bias.
#[test]
fn mrclam_dataset6_range_scale_learning() {
    let Some(dir) = dataset_dir() else { return };
    let data = mrclam::load(&dir).expect("dataset loads");
    let paper = replay_with(&data, Mode::Paper, true);
    let every = replay_with(&data, Mode::EveryTeammate, true);
    print(&paper);
    print(&every);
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
    // Measured: robots 1 and 2 0.148 and 0.157 m, learned scales 1.019 and 1.044 (fixed scale:
    // 0.143, 0.200); dependent mean 0.421 m in paper mode (fixed: 0.499), 0.359 m with every
    // teammate (fixed: 0.341).
    assert!(
        paper.robots[1].rmse_m <= 0.1574 * 1.05,
        "{:?}",
        paper.robots[1]
    );
    assert!(
        paper.robots[0].rmse_m <= 0.1477 * 1.05,
        "{:?}",
        paper.robots[0]
    );
    assert!(paper.dependent_mean_rmse_m() <= 0.4208 * 1.12, "{paper:?}");
    assert!(every.dependent_mean_rmse_m() <= 0.3590 * 1.12, "{every:?}");
}

/// The teammate error time (10 s, opt-in): a teammate's repeated sightings count as one of its
/// beliefs, not as independent evidence. It makes the paper mode robust (over seeds 1 to 12 the
/// dependent mean goes from 0.540 to 0.483 m, the worst seed from 0.697 to 0.541 m, so that the
/// 0.6 m target holds at every seed) but not the every-teammate mode (0.368 → 0.376 m over seeds
/// 1 to 12), which is why it is not the default. Seed 7 is the one where the default misses the
/// paper target.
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
    for (x, measured) in paper.robots.iter().take(2).zip([0.1433, 0.2000]) {
        assert!(
            x.rmse_m <= measured * 1.01,
            "independent robot {}: {x:?}",
            x.robot
        );
    }
    assert!(paper.dependent_mean_rmse_m() <= 0.5119 * 1.12, "{paper:?}");
    assert!(every.dependent_mean_rmse_m() <= 0.3363 * 1.12, "{every:?}");
    // Seed 7: the default misses the paper target (0.697 m); with the correction, 0.470 m.
    let seed7 = replay_config(&data, &with(Mode::Paper, 7));
    print(&seed7);
    assert!(seed7.dependent_mean_rmse_m() <= 0.4698 * 1.12, "{seed7:?}");
    assert!(seed7.dependent_mean_rmse_m() <= 0.6, "{seed7:?}");
}
