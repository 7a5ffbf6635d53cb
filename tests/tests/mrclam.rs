//! The localization filter on real data: UTIAS MRCLAM dataset 6 (five robots, Vicon truth).
//!
//! Invariant guarded: robots 1 and 2 localize from landmarks, and robots 3 to 5, which see no
//! landmark at all, localize from sightings of their teammates and the beliefs those broadcast
//! through the real protocol, far better than their dead reckoning. The bounds are the figures
//! measured at seed 1 (the replay is deterministic) with 512 particles, as `host-sim mrclam`
//! runs, and with 128, the firmware-mcu budgets' count, plus 5 to 15 %: a regression of the
//! filter shows here. See `host_sim::mrclam` for how the replay evaluates.
//!
//! Reads the dataset from `MRCLAM_DIR`, else `$HETFORM_SHARED/data/mrclam/dataset6`, else the
//! workspace's `../shared/data/mrclam/dataset6`. When `MRCLAM_DIR` or `HETFORM_SHARED` is set,
//! the data must be there: a missing dataset fails the tests. Only with neither set are they
//! skipped, saying so, when the default place holds no data.

use host_sim::mrclam::{self, Mode, ReplayConfig, ReplayResult};
use std::path::PathBuf;

fn dataset_dir() -> Option<PathBuf> {
    let asked =
        std::env::var_os("MRCLAM_DIR").is_some() || std::env::var_os("HETFORM_SHARED").is_some();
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
    } else if asked {
        panic!(
            "no MRCLAM dataset at {} (MRCLAM_DIR or HETFORM_SHARED names where it must be)",
            dir.display()
        );
    } else {
        eprintln!(
            "SKIP mrclam: no MRCLAM dataset at {} (set MRCLAM_DIR or HETFORM_SHARED)",
            dir.display()
        );
        None
    }
}

/// The dataset, or None (the test skips, saying so) when it is absent.
fn dataset() -> Option<mrclam::Dataset> {
    dataset_dir().map(|dir| mrclam::load(&dir).expect("dataset loads"))
}

/// The replay as `host-sim mrclam` runs it: 512 particles, the cameras' range scale learned.
fn replay(data: &mrclam::Dataset, mode: Mode) -> ReplayResult {
    replay_config(data, &config(mode, true))
}

fn config(mode: Mode, learn_range_scale: bool) -> ReplayConfig {
    ReplayConfig {
        mode,
        particles: 512,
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

/// Both modes, each with the configuration `config` gives it, printed: (paper, every teammate).
fn both_modes(
    data: &mrclam::Dataset,
    config: impl Fn(Mode) -> ReplayConfig,
) -> (ReplayResult, ReplayResult) {
    let paper = replay_config(data, &config(Mode::Paper));
    let every = replay_config(data, &config(Mode::EveryTeammate));
    print(&paper);
    print(&every);
    (paper, every)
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
    let Some(data) = dataset() else { return };
    let (paper, every) = both_modes(&data, |mode| config(mode, true));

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

    // Measured (seed 1, 512 particles, range scale learned): independent 0.133 and 0.154 m
    // (the target, 0.15 m, is not reached by robot 2: its error is in two stretches
    // without a landmark in sight, 11 to 59 s and the last minutes, where it turns more than
    // commanded; over seeds 1 to 24 it is 0.153 m, under 0.15 m at 7); dependent, paper mode
    // 0.299, 0.694, 0.338 m, mean 0.443 m (target 0.6 m); every-teammate mode 0.209, 0.453,
    // 0.296 m, mean 0.319 m (target 0.35 m).
    assert_rmse_within(&paper, 0, &[0.1325, 0.1539], 1.05);
    assert!(paper.dependent_mean_rmse_m() <= 0.4433 * 1.12, "{paper:?}");
    assert!(every.dependent_mean_rmse_m() <= 0.3192 * 1.12, "{every:?}");
    // The targets for the dependent robots, in both modes.
    assert!(paper.dependent_mean_rmse_m() <= 0.6, "{paper:?}");
    assert!(every.dependent_mean_rmse_m() <= 0.35, "{every:?}");
    assert!(paper.robots[0].rmse_m <= 0.15, "{paper:?}");
    assert_rmse_within(&paper, 2, &[0.2990, 0.6935, 0.3376], 1.15);
    assert_rmse_within(&every, 2, &[0.2086, 0.4532, 0.2956], 1.15);
    // The learned scales find the bias Vicon shows (after the depth correction, measured range
    // over true range, mean of every landmark sighting: robot 1 1.029, robot 2 1.053); learned
    // 1.020 and 1.050. The dependent robots see no landmarks and keep 1.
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

/// With 128 particles, the count the firmware-mcu budgets are measured at: the same replay,
/// somewhat worse (over seeds 1 to 12: robots 1 and 2 0.141 and 0.165 m, dependent mean 0.462 m
/// in paper mode, 0.363 m with every teammate, against 0.133, 0.151, 0.456 and 0.328 m with
/// 512).
#[test]
fn mrclam_dataset6_128_particles() {
    let Some(data) = dataset() else { return };
    let (paper, every) = both_modes(&data, |mode| ReplayConfig {
        particles: 128,
        ..config(mode, true)
    });
    // Measured at seed 1: independent 0.146 and 0.162 m; dependent, paper mode 0.286, 0.702,
    // 0.349 m, mean 0.446 m (target 0.6 m); every-teammate mode 0.271, 0.618, 0.301 m, mean
    // 0.396 m (target 0.35 m: missed with 128 particles).
    assert_rmse_within(&paper, 0, &[0.1457, 0.1617], 1.05);
    assert!(paper.dependent_mean_rmse_m() <= 0.4457 * 1.12, "{paper:?}");
    assert!(every.dependent_mean_rmse_m() <= 0.3964 * 1.12, "{every:?}");
    assert!(paper.dependent_mean_rmse_m() <= 0.6, "{paper:?}");
    assert_rmse_within(&paper, 2, &[0.2863, 0.7017, 0.3492], 1.15);
    assert_rmse_within(&every, 2, &[0.2711, 0.6175, 0.3007], 1.15);
}

/// With the range scale fixed at 1 (`--range-scale fixed`), the ranges as read: robot 2, whose
/// camera reads 5.3 % long, is worse, and so are both modes (over seeds 1 to 12: robot 2
/// 0.213 m against 0.151 m learned, paper mode 0.478 against 0.456 m, every teammate 0.356
/// against 0.328 m).
#[test]
fn mrclam_dataset6_fixed_range_scale() {
    let Some(data) = dataset() else { return };
    let (paper, every) = both_modes(&data, |mode| config(mode, false));
    for x in &paper.robots {
        assert_eq!(x.range_scale, 1.0, "{x:?}");
    }
    // Measured: independent 0.146 and 0.215 m; dependent, paper mode 0.331, 0.741, 0.385 m,
    // mean 0.486 m; every-teammate mode 0.245, 0.467, 0.375 m, mean 0.362 m.
    assert_rmse_within(&paper, 0, &[0.1462, 0.2147], 1.05);
    assert!(paper.dependent_mean_rmse_m() <= 0.4855 * 1.12, "{paper:?}");
    assert!(every.dependent_mean_rmse_m() <= 0.3622 * 1.12, "{every:?}");
    assert_rmse_within(&every, 2, &[0.2449, 0.4672, 0.3746], 1.15);
    // The learned scale is the better for robot 2 and for both modes.
    let learned = replay(&data, Mode::Paper);
    let learned_every = replay(&data, Mode::EveryTeammate);
    assert!(learned.robots[1].rmse_m < paper.robots[1].rmse_m * 0.85);
    assert!(learned.dependent_mean_rmse_m() < paper.dependent_mean_rmse_m());
    assert!(learned_every.dependent_mean_rmse_m() < every.dependent_mean_rmse_m());
}

/// The teammate error time (10 s, opt-in): a teammate's repeated sightings count as one of its
/// beliefs, not as independent evidence. It makes the paper mode better and steadier (over
/// seeds 1 to 24 the dependent mean goes from 0.454 to 0.439 m, the worst seed from 0.492 to
/// 0.457 m) but not the every-teammate mode (0.330 → 0.334 m), which is why it is not the
/// default.
#[test]
fn mrclam_dataset6_teammate_error_time() {
    let Some(data) = dataset() else { return };
    let (paper, every) = both_modes(&data, |mode| ReplayConfig {
        teammate_error_time_s: 10.0,
        ..config(mode, true)
    });
    // The independent robots see no teammates' markers in this replay's roles, so the
    // correction cannot touch them: the same figures as without it, to the bit.
    let default = replay(&data, Mode::Paper);
    for (x, d) in paper.robots.iter().zip(&default.robots).take(2) {
        assert_eq!(x.rmse_m, d.rmse_m, "robot {}", x.robot);
    }
    // Measured at seed 1: dependent 0.321, 0.658, 0.321 m, mean 0.4334 m in paper mode (0.443
    // without); 0.218, 0.493, 0.291 m, mean 0.3341 m with every teammate (0.319 without).
    assert!(paper.dependent_mean_rmse_m() <= 0.4334 * 1.12, "{paper:?}");
    assert!(every.dependent_mean_rmse_m() <= 0.3341 * 1.12, "{every:?}");
    assert_rmse_within(&paper, 2, &[0.3210, 0.6579, 0.3214], 1.15);
    assert_rmse_within(&every, 2, &[0.2178, 0.4932, 0.2912], 1.15);
}
