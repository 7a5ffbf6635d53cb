//! How much memory a run will hold, estimated before it starts, and whether that fits: a run
//! whose robots or records would not fit is refused up front with the estimate and a way out,
//! instead of growing until the machine gives out.
//!
//! The estimate counts what grows with the scenario: each robot's firmware (its `Runner`, the
//! particle filter inline), the simulator's per-robot state (each robot's list of whose markers
//! it knows is one entry per robot: that part grows with the square of the team), the trajectory
//! rows (every robot every output period), the series (one sample a control step, or an output
//! period) and the plots built from them. Vectors may hold up to twice their length while they
//! grow; the estimate counts that.

use std::mem::size_of;

use super::{Mode, Scenario};
use crate::sim::metrics::{Sample, TrajectoryRow};
use crate::sim::robot::SimRobot;
use crate::world::body::Body;
use crate::world::radio::Receiver;

/// The default period of trajectory rows, seconds (`run::write_outputs` writes them all).
pub const TRAJECTORY_PERIOD_S: f64 = 0.1;

/// Bytes each SVG point of a plot takes while the plot is drawn (plotters builds the document in
/// memory): a coordinate pair as text and its share of the path element.
const PLOT_BYTES_PER_POINT: usize = 32;

/// A run's memory, by part, in bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Estimate {
    /// The robots: firmware and simulator state.
    pub robots: u64,
    /// Trajectory rows and the trajectory plot.
    pub trajectories: u64,
    /// The per-step series and its plots.
    pub series: u64,
}

impl Estimate {
    /// Everything.
    pub fn total(&self) -> u64 {
        self.robots
            .saturating_add(self.trajectories)
            .saturating_add(self.series)
    }
}

/// Bytes of one robot's firmware with `particles` particles (0 for a count the simulator does
/// not build).
pub fn runner_bytes(particles: usize) -> u64 {
    firmware_core::localization::ParticleCount::new(particles)
        .map_or(0, crate::sim::firmware::firmware_bytes) as u64
}

/// Bytes of the robots of a world of `robots` robots, with `runner` bytes of firmware each.
pub fn robots_bytes(robots: u64, runner: u64) -> u64 {
    let each = runner
        + (size_of::<SimRobot>() + size_of::<Body>() + size_of::<Receiver>()) as u64
        // Radio frames in flight and the spatial grid: a few frames of at most 32 bytes.
        + 1024;
    let markers = robots.saturating_mul(robots.saturating_mul(2 * size_of::<u16>() as u64));
    robots.saturating_mul(each).saturating_add(markers)
}

/// The estimate for running `s` to its end, recording every `period_s` (None: trajectories every
/// [`TRAJECTORY_PERIOD_S`] and the series every control step, the defaults).
pub fn estimate(s: &Scenario, period_s: Option<f64>) -> Estimate {
    let robots: u64 = s
        .robots
        .iter()
        .map(|r| r.count as u64)
        .fold(0, u64::saturating_add);
    let firmware: u64 = s
        .robots
        .iter()
        .map(|r| (r.count as u64).saturating_mul(runner_bytes(r.particles)))
        .fold(0, u64::saturating_add);
    let robots_part = robots_bytes(robots, 0).saturating_add(firmware);
    let duration = s.duration_s.max(0.0);
    let times = |period: f64| -> u64 {
        let n = (duration / period).ceil() + 1.0;
        if n.is_finite() && n < u64::MAX as f64 {
            n as u64
        } else {
            u64::MAX
        }
    };
    let rows_period = period_s.unwrap_or(TRAJECTORY_PERIOD_S).max(1e-9);
    let series_period = period_s.unwrap_or(1.0 / s.control_hz).max(1e-9);
    let rows = times(rows_period).saturating_mul(robots);
    let samples = times(series_period);
    let row_bytes = (2 * size_of::<TrajectoryRow>() + PLOT_BYTES_PER_POINT) as u64;
    // Formation mode plots two error curves from the series; goals mode, distances from rows.
    let sample_bytes = (2 * size_of::<Sample>()
        + if s.mode == Mode::Formation {
            2 * PLOT_BYTES_PER_POINT
        } else {
            0
        }) as u64;
    Estimate {
        robots: robots_part,
        trajectories: rows.saturating_mul(row_bytes),
        series: samples.saturating_mul(sample_bytes),
    }
}

/// The period at which the records of `s` would take at most `budget` bytes besides its robots,
/// if one does.
pub fn period_for(s: &Scenario, budget: u64) -> Option<f64> {
    let robots = estimate(s, Some(s.duration_s.max(1e-9))).robots;
    let left = budget.checked_sub(robots)?;
    // Records scale as 1/period: bisect on the log of the period.
    let (mut lo, mut hi) = (1.0 / s.control_hz, s.duration_s.max(1.0 / s.control_hz));
    let records = |p: f64| {
        let e = estimate(s, Some(p));
        e.trajectories.saturating_add(e.series)
    };
    if records(hi) > left {
        return None;
    }
    if records(lo) <= left {
        return Some(lo);
    }
    for _ in 0..60 {
        let mid = (lo * hi).sqrt();
        if records(mid) <= left {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    // A round number a person would type.
    let step = 10f64.powf(hi.log10().floor());
    Some((hi / step).ceil() * step)
}

/// Refuses a run of `s` recording every `period_s` (see [`estimate`]) that would not fit in
/// `available` bytes, with the estimate and a way out: `period_flag` names the option that sets
/// the output period.
///
/// # Errors
/// The estimate exceeds what is available: the error stands at `duration_s` when records are
/// the bulk, at `robots` when the robots alone do not fit.
pub fn check(
    s: &Scenario,
    period_s: Option<f64>,
    available: Option<u64>,
    period_flag: &str,
) -> Result<Estimate, super::FieldError> {
    let e = estimate(s, period_s);
    let Some(free) = available else {
        return Ok(e);
    };
    if e.total() <= free {
        return Ok(e);
    }
    let parts = format!(
        "about {} in memory (robots {}, trajectory rows {}, series {}), more than the {} \
         available",
        human(e.total()),
        human(e.robots),
        human(e.trajectories),
        human(e.series),
        human(free)
    );
    if e.robots > free / 2 {
        return Err(super::FieldError::new(
            "robots",
            format!(
                "this run would hold {parts}: its robots alone need {}; use fewer robots or \
                 fewer particles",
                human(e.robots)
            ),
        ));
    }
    let way_out = match period_for(s, free / 2) {
        Some(p) => format!(
            "record less often with {period_flag} {} (then about {}), or shorten duration_s",
            super::check::num(p),
            human(estimate(s, Some(p)).total())
        ),
        None => "shorten duration_s".to_string(),
    };
    Err(super::FieldError::new(
        "duration_s",
        format!("this run would hold {parts}: {way_out}"),
    ))
}

/// Bytes this process may still allocate: the least of the memory the system has available
/// (Linux `MemAvailable`), what is left under its cgroup's limit, and its address-space limit;
/// None where none of these can be read.
pub fn available() -> Option<u64> {
    let mut best: Option<u64> = None;
    let mut take = |v: Option<u64>| {
        if let Some(v) = v {
            best = Some(best.map_or(v, |b| b.min(v)));
        }
    };
    let meminfo = std::fs::read_to_string("/proc/meminfo").ok();
    take(
        meminfo
            .as_deref()
            .and_then(|m| field_kib(m, "MemAvailable:")),
    );
    let cgroup_max = std::fs::read_to_string("/sys/fs/cgroup/memory.max")
        .ok()
        .and_then(|s| s.trim().parse::<u64>().ok());
    let cgroup_now = std::fs::read_to_string("/sys/fs/cgroup/memory.current")
        .ok()
        .and_then(|s| s.trim().parse::<u64>().ok());
    if let (Some(max), Some(now)) = (cgroup_max, cgroup_now) {
        take(Some(max.saturating_sub(now)));
    }
    let limits = std::fs::read_to_string("/proc/self/limits").ok();
    let status = std::fs::read_to_string("/proc/self/status").ok();
    if let (Some(limit), Some(used)) = (
        limits.as_deref().and_then(address_space_limit),
        status.as_deref().and_then(|s| field_kib(s, "VmSize:")),
    ) {
        take(Some(limit.saturating_sub(used)));
    }
    best
}

/// A `Name: N kB` line of /proc, in bytes.
fn field_kib(text: &str, name: &str) -> Option<u64> {
    let line = text.lines().find(|l| l.starts_with(name))?;
    let kib: u64 = line[name.len()..].split_whitespace().next()?.parse().ok()?;
    Some(kib.saturating_mul(1024))
}

/// The soft "Max address space" of /proc/self/limits, in bytes (None when unlimited).
fn address_space_limit(limits: &str) -> Option<u64> {
    let line = limits
        .lines()
        .find(|l| l.starts_with("Max address space"))?;
    line["Max address space".len()..]
        .split_whitespace()
        .next()?
        .parse()
        .ok()
}

/// Bytes for people: "1.2 GB", "350 MB".
pub fn human(bytes: u64) -> String {
    let b = bytes as f64;
    if b >= 1e12 {
        format!("{:.1} TB", b / 1e12)
    } else if b >= 1e9 {
        format!("{:.1} GB", b / 1e9)
    } else if b >= 1e6 {
        format!("{:.0} MB", b / 1e6)
    } else {
        format!("{:.0} kB", (b / 1e3).max(1.0))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn proc_fields_read_in_bytes() {
        assert_eq!(
            field_kib(
                "MemTotal: 10 kB\nMemAvailable:   2048 kB\n",
                "MemAvailable:"
            ),
            Some(2048 * 1024)
        );
        let limits =
            "Limit Soft Limit Hard Limit Units\nMax address space 1073741824 unlimited bytes\n";
        assert_eq!(address_space_limit(limits), Some(1 << 30));
        assert_eq!(
            address_space_limit("Max address space unlimited unlimited bytes"),
            None
        );
    }

    #[test]
    fn a_bigger_particle_filter_costs_more() {
        assert!(runner_bytes(64) < runner_bytes(128));
        assert!(runner_bytes(256) < runner_bytes(512));
        assert_eq!(runner_bytes(100), 0);
    }
}
