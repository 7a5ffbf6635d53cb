//! Reading a MRCLAM dataset directory: barcodes, landmarks, and each robot's odometry,
//! measurements and ground truth, in one time base.

use super::ROBOTS;
use anyhow::{Context, bail};
use std::collections::HashMap;
use std::path::Path;

/// The dataset's "range" is the barcode's depth along the camera axis, not its distance:
/// against Vicon truth its relative error is `c - k b²` on every robot (b the bearing, c a few
/// percent, k near ½), which is `cos b ≈ 1 - b²/2` of a depth. Dividing by `cos b` turns it into
/// the range the measurement models expect and shrinks the relative error's spread (`host-sim
/// mrclam --residuals`, with and without `--raw-range`, prints both); the on-axis scale offset
/// c, a calibration, is left in.
pub fn depth_to_range(depth: f32, bearing: f32) -> f32 {
    depth / bearing.cos().max(0.5)
}

/// One robot's record: time (µs since the replay epoch) and values.
#[derive(Debug, Clone, Default)]
pub struct RobotData {
    /// (t, forward velocity m/s, angular velocity rad/s).
    pub odometry: Vec<(i64, f64, f64)>,
    /// (t, subject, range m, bearing rad); misread barcodes already dropped.
    pub measurements: Vec<(i64, u8, f32, f32)>,
    /// (t, x, y, θ).
    pub groundtruth: Vec<(i64, f64, f64, f64)>,
}

/// A loaded dataset.
#[derive(Debug, Clone)]
pub struct Dataset {
    /// Robots 1 to 5, in order.
    pub robots: Vec<RobotData>,
    /// Static landmarks: subject, x, y, σ (the larger of the two surveyed σs).
    pub landmarks: Vec<(u8, f64, f64, f64)>,
    /// The epoch all times count from, seconds (the dataset's clock).
    pub epoch_s: f64,
    /// Misread barcodes dropped.
    pub misreads: usize,
}

/// The longest a recording may span, seconds: one session of the robots in their room (the
/// nine MRCLAM datasets last 15 to 70 minutes). A time farther than this from the recording's
/// start is a bad timestamp, and the replay's timeline (10 Hz ticks over the whole span) stays
/// a few tens of megabytes.
pub const MAX_SPAN_S: f64 = 86_400.0;
/// The largest coordinate, metres (what a pose broadcast can carry).
const COORD_MAX_M: f64 = crate::scenario::COORD_MAX_M;
/// The largest speed, m/s (what a heartbeat can carry).
const SPEED_MAX_M_S: f64 = protocol::units::SPEED_MAX_MM_S as f64 / 1000.0;
/// The largest turn rate, rad/s: ten turns a second is past any robot.
const TURN_RATE_MAX: f64 = 20.0 * std::f64::consts::PI;

/// One data row of a file: its line number (1-based) and its numbers.
struct Row {
    line: usize,
    values: Vec<f64>,
}

/// A whitespace-separated table read from `dir/name`, with its column names; every refusal
/// names the file and line.
struct Table {
    path: String,
    rows: Vec<Row>,
}

impl Table {
    /// Reads `name` in `dir`: `#` lines are comments, every other non-blank line must hold
    /// exactly `columns.len()` finite numbers.
    fn read(dir: &Path, name: &str, columns: &[&str]) -> anyhow::Result<Self> {
        let path = dir.join(name);
        let shown = path.display().to_string();
        let size = std::fs::metadata(&path)
            .with_context(|| format!("cannot read {shown}"))?
            .len();
        // Held as numbers, a table takes about three times its text.
        if let Some(free) = crate::scenario::memory::available()
            && size.saturating_mul(3) > free
        {
            bail!(
                "{shown}: {} of text would not fit in the {} of memory available",
                crate::scenario::memory::human(size),
                crate::scenario::memory::human(free)
            );
        }
        let file = std::fs::File::open(&path).with_context(|| format!("cannot read {shown}"))?;
        let mut rows = Vec::new();
        for (n, line) in std::io::BufRead::lines(std::io::BufReader::new(file)).enumerate() {
            let line = line.with_context(|| {
                format!("{shown}:{}: cannot read the line (not UTF-8 text?)", n + 1)
            })?;
            let line = line.trim();
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            let mut values = Vec::with_capacity(columns.len());
            for (k, token) in line.split_whitespace().enumerate() {
                let what = columns.get(k).copied().unwrap_or("an extra column");
                let v: f64 = token.parse().map_err(|_| {
                    anyhow::anyhow!("{shown}:{}: {what}: {token:?} is not a number", n + 1)
                })?;
                if !v.is_finite() {
                    bail!(
                        "{shown}:{}: {what}: must be a finite number, not {token}",
                        n + 1
                    );
                }
                values.push(v);
            }
            if values.len() != columns.len() {
                bail!(
                    "{shown}:{}: {} columns, expected {} ({})",
                    n + 1,
                    values.len(),
                    columns.len(),
                    columns.join(", ")
                );
            }
            rows.push(Row {
                line: n + 1,
                values,
            });
        }
        Ok(Self { path: shown, rows })
    }

    /// `file:line: message` for `row`.
    fn at(&self, row: &Row, message: impl std::fmt::Display) -> anyhow::Error {
        anyhow::anyhow!("{}:{}: {message}", self.path, row.line)
    }

    /// Refuses a value of column `k` outside `lo..=hi`.
    fn within(&self, row: &Row, k: usize, name: &str, lo: f64, hi: f64) -> anyhow::Result<f64> {
        let v = row.values[k];
        if (lo..=hi).contains(&v) {
            Ok(v)
        } else {
            Err(self.at(row, format!("{name}: must be in [{lo}, {hi}], not {v}")))
        }
    }

    /// Refuses a column `k` that is not a whole number in `lo..=hi`.
    fn whole(&self, row: &Row, k: usize, name: &str, lo: u32, hi: u32) -> anyhow::Result<u32> {
        let v = row.values[k];
        if v == v.trunc() && (f64::from(lo)..=f64::from(hi)).contains(&v) {
            Ok(v as u32)
        } else {
            Err(self.at(
                row,
                format!("{name}: must be a whole number from {lo} to {hi}, not {v}"),
            ))
        }
    }

    /// A robot's time series: at least `least` rows, times (column 0) in order.
    fn series(&self, robot: usize, what: &str, least: usize) -> anyhow::Result<()> {
        if self.rows.len() < least {
            bail!(
                "{}: robot {robot}'s {what} has {} data row{}: a replay needs at least {least}",
                self.path,
                self.rows.len(),
                if self.rows.len() == 1 { "" } else { "s" }
            );
        }
        for w in self.rows.windows(2) {
            if w[1].values[0] < w[0].values[0] {
                return Err(self.at(
                    &w[1],
                    format!(
                        "time {} s is earlier than line {}'s {} s: rows must be in time order",
                        w[1].values[0], w[0].line, w[0].values[0]
                    ),
                ));
            }
        }
        Ok(())
    }
}

/// Loads a MRCLAM dataset directory.
///
/// # Errors
/// A missing file, or a refused row, named by its file and line: not numbers, the wrong number
/// of columns, a value out of range (NaN and infinities never pass), times out of order or
/// farther than `MAX_SPAN_S` (a day) from the recording's start, a barcode or landmark table with
/// duplicates or holes, or a robot file with too few rows.
pub fn load(dir: &Path) -> anyhow::Result<Dataset> {
    let barcodes = Table::read(dir, "Barcodes.dat", &["subject", "barcode"])?;
    let mut barcode_to_subject: HashMap<u32, u8> = HashMap::new();
    let mut subjects: HashMap<u8, usize> = HashMap::new();
    for row in &barcodes.rows {
        let subject = barcodes.whole(row, 0, "subject", 1, 255)? as u8;
        let barcode = barcodes.whole(row, 1, "barcode", 0, u32::MAX)?;
        if let Some(line) = subjects.insert(subject, row.line) {
            return Err(barcodes.at(
                row,
                format!("subject {subject} already has a barcode (line {line})"),
            ));
        }
        if barcode_to_subject.insert(barcode, subject).is_some() {
            return Err(barcodes.at(
                row,
                format!("barcode {barcode} is already another subject's"),
            ));
        }
    }
    for r in 1..=ROBOTS as u8 {
        if !subjects.contains_key(&r) {
            bail!(
                "{}: robot {r} has no barcode (subjects 1 to {ROBOTS} are the robots)",
                barcodes.path
            );
        }
    }
    let lm = Table::read(
        dir,
        "Landmark_Groundtruth.dat",
        &["subject", "x", "y", "x std-dev", "y std-dev"],
    )?;
    let mut landmarks = Vec::new();
    let mut seen = HashMap::new();
    for row in &lm.rows {
        let subject = lm.whole(row, 0, "subject", ROBOTS as u32 + 1, 255)? as u8;
        if let Some(line) = seen.insert(subject, row.line) {
            return Err(lm.at(
                row,
                format!("landmark {subject} is already surveyed (line {line})"),
            ));
        }
        if !subjects.contains_key(&subject) {
            return Err(lm.at(
                row,
                format!("landmark {subject} has no barcode in {}", barcodes.path),
            ));
        }
        let x = lm.within(row, 1, "x", -COORD_MAX_M, COORD_MAX_M)?;
        let y = lm.within(row, 2, "y", -COORD_MAX_M, COORD_MAX_M)?;
        let sx = lm.within(row, 3, "x std-dev", 0.0, COORD_MAX_M)?;
        let sy = lm.within(row, 4, "y std-dev", 0.0, COORD_MAX_M)?;
        landmarks.push((subject, x, y, sx.max(sy)));
    }
    if landmarks.is_empty() {
        bail!("{}: no landmark is surveyed", lm.path);
    }
    let mut raw = Vec::new();
    for r in 1..=ROBOTS {
        let odo = Table::read(
            dir,
            &format!("Robot{r}_Odometry.dat"),
            &["time", "forward velocity", "angular velocity"],
        )?;
        odo.series(r, "odometry", 2)?;
        let meas = Table::read(
            dir,
            &format!("Robot{r}_Measurement.dat"),
            &["time", "barcode", "range", "bearing"],
        )?;
        meas.series(r, "measurements", 1)?;
        let gt = Table::read(
            dir,
            &format!("Robot{r}_Groundtruth.dat"),
            &["time", "x", "y", "orientation"],
        )?;
        gt.series(r, "ground truth", 2)?;
        raw.push((odo, meas, gt));
    }
    // The recording starts with the first odometry record of any robot.
    let (epoch_s, epoch_at) = raw
        .iter()
        .map(|(odo, _, _)| {
            (
                odo.rows[0].values[0],
                format!("{}:{}", odo.path, odo.rows[0].line),
            )
        })
        .min_by(|a, b| a.0.total_cmp(&b.0))
        .context("no robot")?;
    let time = |t: &Table, row: &Row| -> anyhow::Result<i64> {
        let v = row.values[0];
        if (v - epoch_s).abs() > MAX_SPAN_S {
            return Err(t.at(
                row,
                format!(
                    "time {v} s is {:.0} s from the recording's start ({epoch_s} s, {epoch_at}): \
                     a recording spans at most {MAX_SPAN_S} s",
                    v - epoch_s
                ),
            ));
        }
        Ok(((v - epoch_s) * 1e6).round() as i64)
    };
    let mut robots = Vec::new();
    let mut misreads = 0;
    for (odo, meas, gt) in raw {
        let mut data = RobotData::default();
        for row in &odo.rows {
            data.odometry.push((
                time(&odo, row)?,
                odo.within(row, 1, "forward velocity", -SPEED_MAX_M_S, SPEED_MAX_M_S)?,
                odo.within(row, 2, "angular velocity", -TURN_RATE_MAX, TURN_RATE_MAX)?,
            ));
        }
        for row in &meas.rows {
            let t = time(&meas, row)?;
            let barcode = meas.whole(row, 1, "barcode", 0, u32::MAX)?;
            let range = meas.within(row, 2, "range", 0.0, 2.0 * COORD_MAX_M)?;
            let bearing = meas.within(
                row,
                3,
                "bearing",
                -std::f64::consts::PI,
                std::f64::consts::PI,
            )?;
            let Some(&subject) = barcode_to_subject.get(&barcode) else {
                misreads += 1;
                continue;
            };
            data.measurements
                .push((t, subject, range as f32, bearing as f32));
        }
        for row in &gt.rows {
            data.groundtruth.push((
                time(&gt, row)?,
                gt.within(row, 1, "x", -COORD_MAX_M, COORD_MAX_M)?,
                gt.within(row, 2, "y", -COORD_MAX_M, COORD_MAX_M)?,
                gt.within(
                    row,
                    3,
                    "orientation",
                    -std::f64::consts::TAU,
                    std::f64::consts::TAU,
                )?,
            ));
        }
        robots.push(data);
    }
    Ok(Dataset {
        robots,
        landmarks,
        epoch_s,
        misreads,
    })
}
