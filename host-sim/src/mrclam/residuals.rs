//! `host-sim mrclam --residuals`: the robots' odometry and cameras measured against Vicon, the
//! physical measurements every default of the replay's noise model comes from ([`super::model`]).
//!
//! Everything here compares a recorded quantity with the same quantity computed from ground
//! truth, over one [`Span`] of the run:
//!
//! - **Odometry**, over windows of [`ODOMETRY_WINDOW_S`]: the distance and turn the commands
//!   report against what Vicon saw (the path length along the heading, and the heading change,
//!   summed over 0.1 s steps). Each robot's factors (distance scale s, turn scale k, heading
//!   drift per metre c) are the least-squares fit `turn = k·turn_cmd + c·dist_cmd`,
//!   `dist = s·dist_cmd`: Vicon's factors, against which the filter's learned ones are compared.
//!   The walk coefficients are the least-squares fit of the squared residuals:
//!   `e_θ² = turn_walk·|turn| + rot_walk·dist`, `e_along² = trans_walk·dist` (the
//!   [`firmware_core::localization::MotionNoise`] terms), once with each robot's factors removed
//!   (what is left when the filter has learned them) and once with none (the raw commands).
//! - **Cameras**, every sighting of a landmark: range (after [`depth_to_range`]) and bearing
//!   against those from the robot's true pose to the surveyed landmark. Each camera's range
//!   scale (measured over true range); the range residual's RMS in 1 m bins of range and its
//!   least-squares line `σ = a + b·r`, with each camera's scale removed (the independent
//!   robots learn it) and kept (the dependent robots cannot); the bearing residual's RMS; how
//!   the residuals of one landmark seen again correlate with the time between sightings; and
//!   the share of sightings more than [`OUTLIER_D2`] (squared Mahalanobis) off.
//! - **Teammate markers**: the same for every sighting of another robot, against its Vicon
//!   position.
//! - **Speed**: the fastest commanded forward speed.
//! - **Gaps**: what the independent robots' odometry loses between landmark sightings (dead
//!   reckoning restarted from the truth at each).

use super::data::{Dataset, depth_to_range};
use super::odometer::Odometer;
use super::score::Span;
use super::truth::truth_at;
use super::{INDEPENDENT, ROBOTS};
use crate::world::geometry::wrap;

/// Length of the odometry windows, seconds: long enough that the residuals' variance grows in
/// proportion to the window (the random walk the motion model assumes; over shorter windows
/// the commands' lag and short-lived slips make it grow faster).
pub const ODOMETRY_WINDOW_S: f64 = 10.0;
/// Vicon is integrated in steps of this many µs over a window.
const PATH_STEP_US: i64 = 100_000;
/// A sighting whose squared Mahalanobis residual (range and bearing, under the fitted σs)
/// exceeds this is an outlier: χ²₂ at 0.999.
pub const OUTLIER_D2: f64 = 13.82;
/// The lag bins of the residuals' autocorrelation, seconds.
pub const LAG_BINS_S: [(f64, f64); 4] = [(0.0, 1.0), (1.0, 3.0), (3.0, 10.0), (10.0, 30.0)];

/// One odometry window: what the commands report and what Vicon saw.
#[derive(Debug, Clone, Copy)]
struct Window {
    dist_cmd: f64,
    abs_dist_cmd: f64,
    turn_cmd: f64,
    abs_turn_cmd: f64,
    dist: f64,
    turn: f64,
}

/// A robot's odometry factors against Vicon.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Factors {
    /// s: distance travelled over distance commanded.
    pub distance_scale: f64,
    /// k: turn over turn commanded.
    pub turn_scale: f64,
    /// c: heading drift per metre commanded, rad/m.
    pub drift_rad_per_m: f64,
}

impl Factors {
    const IDENTITY: Self = Self {
        distance_scale: 1.0,
        turn_scale: 1.0,
        drift_rad_per_m: 0.0,
    };
}

/// Walk coefficients of the odometry residuals.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Walk {
    /// Heading variance per radian turned, rad²/rad.
    pub turn_walk: f64,
    /// Heading variance per metre driven, rad²/m.
    pub rot_walk: f64,
    /// Along-track variance per metre driven, m²/m.
    pub trans_walk: f64,
}

/// A camera's (or a set of cameras') residuals.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Camera {
    /// Sightings measured.
    pub sightings: usize,
    /// Measured range over true range (least squares through the origin).
    pub range_scale: f64,
    /// Range residual σ ([`robust_sigma`]) by 1 m bin of true range: (bin start m, σ m,
    /// sightings).
    pub range_sigma_by_bin: Vec<(f64, f64, usize)>,
    /// σ_range = a + b·r + c·r² fitted to the bins, each robot's scale removed: (a m, b, c /m).
    pub range_sigma_scaled: (f64, f64, f64),
    /// The same with the scale kept.
    pub range_sigma_unscaled: (f64, f64, f64),
    /// Mean bearing residual, rad.
    pub bearing_bias_rad: f64,
    /// Bearing residual σ ([`robust_sigma`], bias included), rad.
    pub bearing_sigma_rad: f64,
    /// Correlation of two sightings' residuals of one target, by [`LAG_BINS_S`]: (range ratio,
    /// bearing, pairs).
    pub correlation_by_lag: Vec<(f64, f64, usize)>,
    /// The correlation model `ρ τ / (τ + Δt)` fitted to the mean of the range and bearing
    /// correlations by lag ([`fit_correlation`]): (ρ, τ s).
    pub correlation_fit: (f64, f64),
    /// Share of sightings whose squared Mahalanobis residual exceeds [`OUTLIER_D2`] under
    /// `range_sigma_scaled` and `bearing_rms_rad`.
    pub outlier_share: f64,
    /// Median true range, m.
    pub median_range_m: f64,
    /// The widest bearing seen either side, rad (the camera's half field of view).
    pub half_fov_rad: f64,
}

/// One robot's residuals.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct RobotResiduals {
    /// 1 to 5.
    pub robot: u8,
    /// Vicon's odometry factors.
    pub factors: Factors,
    /// Its camera on landmarks.
    pub landmarks: Camera,
    /// Fastest commanded forward speed, m/s.
    pub top_speed_m_s: f64,
}

/// Every residual over one span.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Residuals {
    /// The span measured.
    pub span: &'static str,
    /// Each robot's.
    pub robots: Vec<RobotResiduals>,
    /// Odometry walk with each robot's Vicon factors removed, all robots' windows together.
    pub walk_calibrated: Walk,
    /// Odometry walk of the raw commands, all robots' windows together.
    pub walk_raw: Walk,
    /// The independent robots' cameras (1 and 2) on landmarks, together.
    pub independent_cameras: Camera,
    /// The dependent robots' cameras (3 to 5) on landmarks, together.
    pub dependent_cameras: Camera,
    /// Every robot's camera on teammates' markers, together.
    pub teammate_markers: Camera,
    /// Fastest commanded forward speed of any robot, m/s.
    pub top_speed_m_s: f64,
    /// What odometry loses between landmark sightings: the RMS position error, at 10 Hz ticks,
    /// of the independent robots' dead reckoning restarted from the truth at every landmark
    /// sighting (the replay's oracle for them), robots 1 and 2 together, metres.
    pub independent_gap_drift_m: f64,
}

/// The independent robots' dead reckoning restarted from the truth at every landmark sighting:
/// (sum of squared position errors at 10 Hz ticks, ticks).
fn gap_drift(data: &Dataset, robot: usize, (from, to): (i64, i64)) -> (f64, usize) {
    let r = &data.robots[robot];
    let Some(start) = truth_at(&r.groundtruth, from) else {
        return (0.0, 0);
    };
    let mut odo = Odometer::new(&r.odometry, from, start, 0);
    let fixes: Vec<i64> = r
        .measurements
        .iter()
        .filter(|m| (6..=20).contains(&m.1) && m.0 >= from && m.0 < to)
        .map(|m| m.0)
        .collect();
    let (mut sum, mut n, mut k) = (0.0, 0, 0);
    let mut t = from;
    while t < to {
        while k < fixes.len() && fixes[k] <= t {
            odo.advance_to(fixes[k]);
            if let Some(p) = truth_at(&r.groundtruth, fixes[k]) {
                odo.restart(p);
            }
            k += 1;
        }
        odo.advance_to(t);
        if let Some((x, y, _)) = truth_at(&r.groundtruth, t) {
            sum += (odo.oracle.0 - x).powi(2) + (odo.oracle.1 - y).powi(2);
            n += 1;
        }
        t += 100_000;
    }
    (sum, n)
}

/// The span's time range, µs.
pub fn span_range(data: &Dataset, span: Span) -> (i64, i64) {
    let t_end = data
        .robots
        .iter()
        .filter_map(|r| r.odometry.last().map(|o| o.0))
        .max()
        .unwrap_or(0);
    match span {
        Span::Whole => (0, t_end),
        Span::FirstHalf => (0, t_end / 2),
        Span::SecondHalf => (t_end / 2, t_end),
    }
}

/// The commands integrated over [t0, t1): (∫v, ∫|v|, ∫ω, ∫|ω|).
fn commanded(records: &[(i64, f64, f64)], t0: i64, t1: i64) -> (f64, f64, f64, f64) {
    let mut i = records.partition_point(|r| r.0 <= t0);
    let (mut v, mut w) = match i.checked_sub(1) {
        Some(k) => (records[k].1, records[k].2),
        None => (0.0, 0.0),
    };
    let (mut t, mut out) = (t0, (0.0, 0.0, 0.0, 0.0));
    while t < t1 {
        let next = records.get(i).map_or(t1, |r| r.0.min(t1));
        let dt = (next - t) as f64 * 1e-6;
        out.0 += v * dt;
        out.1 += v.abs() * dt;
        out.2 += w * dt;
        out.3 += w.abs() * dt;
        t = next;
        if let Some(r) = records.get(i)
            && r.0 <= t
        {
            (v, w) = (r.1, r.2);
            i += 1;
        }
    }
    out
}

/// Vicon's path over [t0, t1]: distance along the heading and heading change, summed over
/// [`PATH_STEP_US`] steps; `None` if the truth has a gap.
fn vicon_path(gt: &[(i64, f64, f64, f64)], t0: i64, t1: i64) -> Option<(f64, f64)> {
    let mut a = truth_at(gt, t0)?;
    let (mut dist, mut turn) = (0.0, 0.0);
    let mut t = t0;
    while t < t1 {
        let next = (t + PATH_STEP_US).min(t1);
        let b = truth_at(gt, next)?;
        let (s, c) = a.2.sin_cos();
        dist += c * (b.0 - a.0) + s * (b.1 - a.1);
        turn += wrap(b.2 - a.2);
        (a, t) = (b, next);
    }
    Some((dist, turn))
}

fn windows(data: &Dataset, robot: usize, (from, to): (i64, i64)) -> Vec<Window> {
    let r = &data.robots[robot];
    let w_us = (ODOMETRY_WINDOW_S * 1e6) as i64;
    let mut out = Vec::new();
    let mut t = from;
    while t + w_us <= to {
        if let Some((dist, turn)) = vicon_path(&r.groundtruth, t, t + w_us) {
            let (d, ad, th, ath) = commanded(&r.odometry, t, t + w_us);
            out.push(Window {
                dist_cmd: d,
                abs_dist_cmd: ad,
                turn_cmd: th,
                abs_turn_cmd: ath,
                dist,
                turn,
            });
        }
        t += w_us;
    }
    out
}

/// Least squares of y on the columns of x (no intercept), by the normal equations.
fn least_squares<const K: usize>(rows: &[([f64; K], f64)]) -> Option<[f64; K]> {
    let mut a = [[0.0; K]; K];
    let mut b = [0.0; K];
    for (x, y) in rows {
        for i in 0..K {
            b[i] += x[i] * y;
            for j in 0..K {
                a[i][j] += x[i] * x[j];
            }
        }
    }
    // Gauss-Jordan with partial pivoting.
    for c in 0..K {
        let p = (c..K).max_by(|&i, &j| a[i][c].abs().total_cmp(&a[j][c].abs()))?;
        a.swap(c, p);
        b.swap(c, p);
        if a[c][c].abs() < 1e-12 {
            return None;
        }
        for r in 0..K {
            if r != c {
                let f = a[r][c] / a[c][c];
                let pivot = a[c];
                for (x, p) in a[r].iter_mut().zip(pivot) {
                    *x -= f * p;
                }
                b[r] -= f * b[c];
            }
        }
    }
    let mut x = [0.0; K];
    for i in 0..K {
        x[i] = b[i] / a[i][i];
    }
    Some(x)
}

fn fit_factors(ws: &[Window]) -> Factors {
    let turn = least_squares(
        &ws.iter()
            .map(|w| ([w.turn_cmd, w.dist_cmd], w.turn))
            .collect::<Vec<_>>(),
    );
    let s = ws.iter().map(|w| w.dist_cmd * w.dist).sum::<f64>()
        / ws.iter()
            .map(|w| w.dist_cmd * w.dist_cmd)
            .sum::<f64>()
            .max(1e-12);
    match turn {
        Some([k, c]) => Factors {
            distance_scale: s,
            turn_scale: k,
            drift_rad_per_m: c,
        },
        None => Factors::IDENTITY,
    }
}

/// Non-negative least squares of y on the columns of x: the best fit, by squared error, over
/// the subsets of columns whose unconstrained fit is non-negative (K is small).
fn nonneg_least_squares<const K: usize>(rows: &[([f64; K], f64)]) -> [f64; K] {
    let mut best = ([0.0; K], f64::INFINITY);
    for mask in 1u32..(1 << K) {
        let cols: Vec<usize> = (0..K).filter(|i| mask & (1 << i) != 0).collect();
        let fit = match cols.len() {
            1 => least_squares(
                &rows
                    .iter()
                    .map(|(x, y)| ([x[cols[0]]], *y))
                    .collect::<Vec<_>>(),
            )
            .map(|c| c.to_vec()),
            2 => least_squares(
                &rows
                    .iter()
                    .map(|(x, y)| ([x[cols[0]], x[cols[1]]], *y))
                    .collect::<Vec<_>>(),
            )
            .map(|c| c.to_vec()),
            _ => least_squares(rows).map(|c| c.to_vec()),
        };
        let Some(c) = fit else { continue };
        if c.iter().any(|v| *v < 0.0) {
            continue;
        }
        let mut coef = [0.0; K];
        for (i, &col) in cols.iter().enumerate() {
            coef[col] = c[i];
        }
        let sse: f64 = rows
            .iter()
            .map(|(x, y)| (y - (0..K).map(|i| coef[i] * x[i]).sum::<f64>()).powi(2))
            .sum();
        if sse < best.1 {
            best = (coef, sse);
        }
    }
    best.0
}

fn fit_walk(per_robot: &[(Vec<Window>, Factors)]) -> Walk {
    let mut heading = Vec::new();
    let mut along = Vec::new();
    for (ws, f) in per_robot {
        for w in ws {
            let e_t = w.turn - f.turn_scale * w.turn_cmd - f.drift_rad_per_m * w.dist_cmd;
            let e_a = w.dist - f.distance_scale * w.dist_cmd;
            heading.push(([w.abs_turn_cmd, w.abs_dist_cmd], e_t * e_t));
            along.push(([w.abs_dist_cmd], e_a * e_a));
        }
    }
    let [turn_walk, rot_walk] = nonneg_least_squares(&heading);
    Walk {
        turn_walk,
        rot_walk,
        trans_walk: least_squares(&along).map_or(0.0, |[c]| c.max(0.0)),
    }
}

/// One sighting against the truth.
#[derive(Debug, Clone, Copy)]
struct Residual {
    robot: usize,
    target: u8,
    t: i64,
    true_range: f64,
    range: f64,
    bearing: f64,
    bearing_error: f64,
}

fn sightings(
    data: &Dataset,
    (from, to): (i64, i64),
    raw_range: bool,
    landmarks: bool,
) -> Vec<Residual> {
    let mut out = Vec::new();
    for (i, robot) in data.robots.iter().enumerate() {
        for &(t, subject, range, bearing) in &robot.measurements {
            if t < from || t >= to {
                continue;
            }
            let target = if landmarks {
                data.landmarks
                    .iter()
                    .find(|l| l.0 == subject)
                    .map(|l| (l.1, l.2))
            } else {
                let j = usize::from(subject).wrapping_sub(1);
                (j < ROBOTS && j != i)
                    .then(|| truth_at(&data.robots[j].groundtruth, t).map(|p| (p.0, p.1)))
                    .flatten()
            };
            let (Some((tx, ty)), Some((x, y, th))) = (target, truth_at(&robot.groundtruth, t))
            else {
                continue;
            };
            let (dx, dy) = (tx - x, ty - y);
            let measured = if raw_range {
                range
            } else {
                depth_to_range(range, bearing)
            };
            out.push(Residual {
                robot: i,
                target: subject,
                t,
                true_range: dx.hypot(dy),
                range: f64::from(measured),
                bearing: f64::from(bearing),
                bearing_error: wrap(f64::from(bearing) - wrap(dy.atan2(dx) - th)),
            });
        }
    }
    out
}

/// Each robot's range scale (measured over true, least squares through the origin).
fn range_scales(rs: &[Residual]) -> [f64; ROBOTS] {
    let mut num = [0.0; ROBOTS];
    let mut den = [0.0; ROBOTS];
    for r in rs {
        num[r.robot] += r.range * r.true_range;
        den[r.robot] += r.true_range * r.true_range;
    }
    core::array::from_fn(|i| if den[i] > 0.0 { num[i] / den[i] } else { 1.0 })
}

/// The quantile of |x| that is σ for a Gaussian (68.27 %): a σ that the tails do not inflate.
pub fn robust_sigma(mut xs: Vec<f64>) -> f64 {
    if xs.is_empty() {
        return 0.0;
    }
    for x in xs.iter_mut() {
        *x = x.abs();
    }
    xs.sort_by(f64::total_cmp);
    xs[((xs.len() as f64 * SIGMA_QUANTILE) as usize).min(xs.len() - 1)]
}

/// The share of a Gaussian within ±1σ.
const SIGMA_QUANTILE: f64 = 0.6827;

/// One 1 m bin of range residuals: (range m, σ, sightings).
type RangeBin = (f64, f64, usize);

/// σ by 1 m bin of the residuals `e` ([`robust_sigma`]), and σ = a + b·r + c·r² fitted to
/// the bins.
fn range_model(rs: &[Residual], e: impl Fn(&Residual) -> f64) -> (Vec<RangeBin>, (f64, f64, f64)) {
    let mut bins: Vec<Vec<f64>> = Vec::new();
    for r in rs {
        let b = r.true_range.floor().max(0.0) as usize;
        if bins.len() <= b {
            bins.resize(b + 1, Vec::new());
        }
        bins[b].push(e(r));
    }
    // Bins with fewer than 20 sightings say little about their σ.
    let table: Vec<(f64, f64, usize)> = bins
        .into_iter()
        .enumerate()
        .filter(|(_, b)| b.len() >= 20)
        .map(|(i, b)| {
            let n = b.len();
            (i as f64, robust_sigma(b), n)
        })
        .collect();
    // Non-negative least squares of σ on (1, r, r²) at the bins' centres, weighted by count.
    let rows: Vec<([f64; 3], f64)> = table
        .iter()
        .map(|&(lo, sigma, n)| {
            let (w, r) = ((n as f64).sqrt(), lo + 0.5);
            ([w, w * r, w * r * r], w * sigma)
        })
        .collect();
    let [a, b, c] = nonneg_least_squares(&rows);
    (table, (a, b, c))
}

fn camera(rs: &[Residual]) -> Camera {
    let scales = range_scales(rs);
    let scaled = |r: &Residual| r.range / scales[r.robot] - r.true_range;
    let (range_sigma_by_bin, range_sigma_scaled) = range_model(rs, scaled);
    let (_, range_sigma_unscaled) = range_model(rs, |r| r.range - r.true_range);
    let n = rs.len().max(1) as f64;
    let bearing_sigma_rad = robust_sigma(rs.iter().map(|r| r.bearing_error).collect());
    let bearing_bias_rad = rs.iter().map(|r| r.bearing_error).sum::<f64>() / n;
    let (a, b, c) = range_sigma_scaled;
    let sigma_at = move |r: f64| (a + (b + c * r) * r).max(1e-3);
    let correlation_by_lag = correlations(rs, &scales, sigma_at, bearing_sigma_rad);
    let outliers = rs
        .iter()
        .filter(|r| {
            let sr = sigma_at(r.true_range);
            (scaled(r) / sr).powi(2) + (r.bearing_error / bearing_sigma_rad.max(1e-6)).powi(2)
                > OUTLIER_D2
        })
        .count();
    let mut ranges: Vec<f64> = rs.iter().map(|r| r.true_range).collect();
    ranges.sort_by(f64::total_cmp);
    Camera {
        sightings: rs.len(),
        range_scale: rs.iter().map(|r| r.range * r.true_range).sum::<f64>()
            / rs.iter()
                .map(|r| r.true_range.powi(2))
                .sum::<f64>()
                .max(1e-12),
        range_sigma_by_bin,
        range_sigma_scaled,
        range_sigma_unscaled,
        bearing_bias_rad,
        bearing_sigma_rad,
        correlation_by_lag: correlation_by_lag.clone(),
        correlation_fit: fit_correlation(&correlation_by_lag),
        outlier_share: outliers as f64 / n,
        median_range_m: ranges.get(ranges.len() / 2).copied().unwrap_or(0.0),
        half_fov_rad: rs.iter().map(|r| r.bearing.abs()).fold(0.0, f64::max),
    }
}

/// The correlation model `ρ τ / (τ + Δt)` fitted by least squares, weighted by pairs, to the
/// mean of the range and bearing correlations at each lag bin's centre ([`fit_hyperbolic`]).
pub fn fit_correlation(bins: &[(f64, f64, usize)]) -> (f64, f64) {
    let points: Vec<(f64, f64, f64)> = LAG_BINS_S
        .iter()
        .zip(bins)
        .filter(|(_, b)| b.0.is_finite() && b.1.is_finite() && b.2 > 0)
        .map(|(&(lo, hi), b)| (0.5 * (lo + hi), 0.5 * (b.0 + b.1), b.2 as f64))
        .collect();
    fit_hyperbolic(&points, 100.0)
}

/// (ρ, τ) of the model `ρ τ / (τ + Δt)` fitted by weighted least squares to points (Δt s,
/// correlation, weight): τ searched over 0.1 s steps from 0.1 s to `max_tau_s`, ρ in closed
/// form for each and clamped to [0, 1].
pub fn fit_hyperbolic(points: &[(f64, f64, f64)], max_tau_s: f64) -> (f64, f64) {
    let mut best = (0.0, 0.0, f64::INFINITY);
    for step in 1..=(max_tau_s * 10.0).round() as usize {
        let tau = step as f64 * 0.1;
        let shape = |lag: f64| tau / (tau + lag);
        let (num, den) = points.iter().fold((0.0, 0.0), |(n, d), &(lag, c, w)| {
            (n + w * c * shape(lag), d + w * shape(lag).powi(2))
        });
        let rho = (num / den.max(1e-300)).clamp(0.0, 1.0);
        let sse: f64 = points
            .iter()
            .map(|&(lag, c, w)| w * (c - rho * shape(lag)).powi(2))
            .sum();
        if sse < best.2 {
            best = (rho, tau, sse);
        }
    }
    (best.0, best.1)
}

/// Pearson correlation of pairs.
fn pearson(pairs: &[(f64, f64)]) -> f64 {
    let n = pairs.len() as f64;
    if pairs.len() < 10 {
        return f64::NAN;
    }
    let (ma, mb) = (
        pairs.iter().map(|p| p.0).sum::<f64>() / n,
        pairs.iter().map(|p| p.1).sum::<f64>() / n,
    );
    let (mut ab, mut aa, mut bb) = (0.0, 0.0, 0.0);
    for (a, b) in pairs {
        ab += (a - ma) * (b - mb);
        aa += (a - ma).powi(2);
        bb += (b - mb).powi(2);
    }
    ab / (aa * bb).sqrt().max(1e-300)
}

/// The correlation of two sightings' residuals of one target by one robot, by lag bin; the
/// residuals clipped at ±3σ, so that a few outliers do not decide it.
fn correlations(
    rs: &[Residual],
    scales: &[f64; ROBOTS],
    sigma_at: impl Fn(f64) -> f64,
    bearing_sigma: f64,
) -> Vec<(f64, f64, usize)> {
    let range_e = |r: &Residual| {
        let s = sigma_at(r.true_range);
        (r.range / scales[r.robot] - r.true_range).clamp(-3.0 * s, 3.0 * s) / s
    };
    let bearing_e = |r: &Residual| {
        let s = bearing_sigma.max(1e-6);
        r.bearing_error.clamp(-3.0 * s, 3.0 * s)
    };
    let mut by_target: std::collections::BTreeMap<(usize, u8), Vec<&Residual>> =
        std::collections::BTreeMap::new();
    for r in rs {
        by_target.entry((r.robot, r.target)).or_default().push(r);
    }
    LAG_BINS_S
        .iter()
        .map(|&(lo, hi)| {
            let (mut range, mut bearing) = (Vec::new(), Vec::new());
            for seq in by_target.values() {
                for (i, a) in seq.iter().enumerate() {
                    for b in &seq[i + 1..] {
                        let lag = (b.t - a.t) as f64 * 1e-6;
                        if lag >= hi {
                            break;
                        }
                        if lag >= lo {
                            range.push((range_e(a), range_e(b)));
                            bearing.push((bearing_e(a), bearing_e(b)));
                        }
                    }
                }
            }
            (pearson(&range), pearson(&bearing), range.len())
        })
        .collect()
}

/// Every residual over `span`.
pub fn measure(data: &Dataset, span: Span, raw_range: bool) -> Residuals {
    let range = span_range(data, span);
    let per_robot: Vec<(Vec<Window>, Factors)> = (0..ROBOTS)
        .map(|i| {
            let ws = windows(data, i, range);
            let f = fit_factors(&ws);
            (ws, f)
        })
        .collect();
    let raw: Vec<(Vec<Window>, Factors)> = per_robot
        .iter()
        .map(|(ws, _)| (ws.clone(), Factors::IDENTITY))
        .collect();
    let landmark_sightings = sightings(data, range, raw_range, true);
    let teammate_sightings = sightings(data, range, raw_range, false);
    let top = |i: usize| {
        data.robots[i]
            .odometry
            .iter()
            .filter(|o| o.0 >= range.0 && o.0 < range.1)
            .map(|o| o.1.abs())
            .fold(0.0, f64::max)
    };
    let robots = (0..ROBOTS)
        .map(|i| {
            let own: Vec<Residual> = landmark_sightings
                .iter()
                .filter(|r| r.robot == i)
                .copied()
                .collect();
            RobotResiduals {
                robot: i as u8 + 1,
                factors: per_robot[i].1,
                landmarks: camera(&own),
                top_speed_m_s: top(i),
            }
        })
        .collect();
    let role = |independent: bool| -> Vec<Residual> {
        landmark_sightings
            .iter()
            .filter(|r| INDEPENDENT[r.robot] == independent)
            .copied()
            .collect()
    };
    Residuals {
        span: span.name(),
        robots,
        walk_calibrated: fit_walk(&per_robot),
        walk_raw: fit_walk(&raw),
        independent_cameras: camera(&role(true)),
        dependent_cameras: camera(&role(false)),
        teammate_markers: camera(&teammate_sightings),
        top_speed_m_s: (0..ROBOTS).map(top).fold(0.0, f64::max),
        independent_gap_drift_m: {
            let (sum, n) = (0..ROBOTS)
                .filter(|&i| INDEPENDENT[i])
                .map(|i| gap_drift(data, i, range))
                .fold((0.0, 0), |a, b| (a.0 + b.0, a.1 + b.1));
            (sum / n.max(1) as f64).sqrt()
        },
    }
}
