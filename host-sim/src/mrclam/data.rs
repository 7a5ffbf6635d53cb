//! Reading a MRCLAM dataset directory: barcodes, landmarks, and each robot's odometry,
//! measurements and ground truth, in one time base.

use super::ROBOTS;
use anyhow::{Context, bail};
use std::collections::HashMap;
use std::path::Path;

/// The dataset's "range" is the barcode's depth along the camera axis, not its distance:
/// against Vicon truth its relative error is `c - 0.46 b²` on every robot (b the bearing,
/// c = 0.03 to 0.05), which is `cos b ≈ 1 - b²/2` of a depth. Dividing by `cos b` turns it into
/// the range the measurement models expect, and shrinks the relative error's spread from about
/// 4 % to 1-1.5 % (the on-axis scale offset c, a calibration, is left in).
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

fn rows(path: &Path) -> anyhow::Result<Vec<Vec<f64>>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let mut out = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let fields: Result<Vec<f64>, _> = line.split_whitespace().map(str::parse).collect();
        out.push(fields.with_context(|| format!("{}:{}: not numbers", path.display(), n + 1))?);
    }
    Ok(out)
}

fn column(row: &[f64], i: usize, path: &str) -> anyhow::Result<f64> {
    row.get(i)
        .copied()
        .with_context(|| format!("{path}: a row has fewer than {} columns", i + 1))
}

/// Loads a MRCLAM dataset directory.
///
/// # Errors
/// Missing or malformed files.
pub fn load(dir: &Path) -> anyhow::Result<Dataset> {
    let mut barcode_to_subject = HashMap::new();
    for row in rows(&dir.join("Barcodes.dat"))? {
        let subject = column(&row, 0, "Barcodes.dat")? as u8;
        let barcode = column(&row, 1, "Barcodes.dat")? as u32;
        barcode_to_subject.insert(barcode, subject);
    }
    let mut landmarks = Vec::new();
    for row in rows(&dir.join("Landmark_Groundtruth.dat"))? {
        let p = "Landmark_Groundtruth.dat";
        let sigma = column(&row, 3, p)?.max(column(&row, 4, p)?);
        landmarks.push((
            column(&row, 0, p)? as u8,
            column(&row, 1, p)?,
            column(&row, 2, p)?,
            sigma,
        ));
    }
    let mut raw = Vec::new();
    for r in 1..=ROBOTS {
        let odo = rows(&dir.join(format!("Robot{r}_Odometry.dat")))?;
        let meas = rows(&dir.join(format!("Robot{r}_Measurement.dat")))?;
        let gt = rows(&dir.join(format!("Robot{r}_Groundtruth.dat")))?;
        raw.push((odo, meas, gt));
    }
    let epoch_s = raw
        .iter()
        .filter_map(|(odo, _, _)| odo.first().and_then(|row| row.first().copied()))
        .fold(f64::INFINITY, f64::min);
    if !epoch_s.is_finite() {
        bail!("no odometry in {}", dir.display());
    }
    let us = |t: f64| ((t - epoch_s) * 1e6).round() as i64;
    let mut robots = Vec::new();
    let mut misreads = 0;
    for (odo, meas, gt) in raw {
        let mut data = RobotData::default();
        for row in odo {
            let f = "odometry";
            data.odometry.push((
                us(column(&row, 0, f)?),
                column(&row, 1, f)?,
                column(&row, 2, f)?,
            ));
        }
        for row in meas {
            let f = "measurement";
            let barcode = column(&row, 1, f)? as u32;
            let Some(&subject) = barcode_to_subject.get(&barcode) else {
                misreads += 1;
                continue;
            };
            data.measurements.push((
                us(column(&row, 0, f)?),
                subject,
                column(&row, 2, f)? as f32,
                column(&row, 3, f)? as f32,
            ));
        }
        for row in gt {
            let f = "groundtruth";
            data.groundtruth.push((
                us(column(&row, 0, f)?),
                column(&row, 1, f)?,
                column(&row, 2, f)?,
                column(&row, 3, f)?,
            ));
        }
        data.odometry.sort_by_key(|r| r.0);
        data.measurements.sort_by_key(|r| r.0);
        data.groundtruth.sort_by_key(|r| r.0);
        robots.push(data);
    }
    Ok(Dataset {
        robots,
        landmarks,
        epoch_s,
        misreads,
    })
}
