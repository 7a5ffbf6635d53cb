//! `replay.html`: a finished run as one self-contained page that plays it back in a browser
//! (bodies to scale, estimates, particle clouds, targets, the slot holder, places, obstacles,
//! laser beams, radio links, events on a timeline, the formation error, F and q under the field).
//!
//! The page is `page.html`, `page.css` and `page.js` beside this file, compiled in; the run is
//! injected as JSON. Nothing is loaded from the network. To keep a page light, the data is
//! quantised (positions to a millimetre or finer, angles to 10⁻⁴ rad, q to 1/255) and packed
//! as base64 typed arrays, and thinned in time to fit [`BUDGET_BYTES`]: every robot stays in every
//! kept frame; only frames are dropped, evenly.

use std::path::Path;

use anyhow::Context;
use base64::Engine;
use serde_json::{Value, json};

use crate::scenario::{Mode, RoleSpec};
use crate::sim::Simulation;
use crate::sim::recording::{Frame, PARTICLES_KEPT};
use crate::world::body::BodyKind;
use crate::world::geometry::Obstacle;

const PAGE: &str = include_str!("page.html");
const STYLE: &str = include_str!("page.css");
const SCRIPT: &str = include_str!("page.js");

/// What the data of a page may take, bytes: under the 5 MB of a 50-robot, 100 s run with room
/// for the page itself.
pub const BUDGET_BYTES: usize = 4_000_000;

/// Shares of [`BUDGET_BYTES`]: poses (the track), particle clouds, laser scans, radio links.
const SHARES: [f64; 4] = [0.5, 0.2, 0.15, 0.1];

/// At most this many beams a scan are drawn (evenly through the scan).
const BEAMS_KEPT: usize = 61;

/// At most this many points a plotted series.
const SERIES_POINTS: usize = 4000;

/// A missing position or angle in the packed arrays.
const MISSING: i16 = i16::MIN;

/// Values per robot and frame in the track: true x, y, θ; estimate x, y, θ; target x, y.
const TRACK_FIELDS: usize = 8;

fn b64(bytes: &[u8]) -> String {
    base64::engine::general_purpose::STANDARD.encode(bytes)
}

/// Every `stride`-th index of `0..n`, and always the last, so that the end of a run is shown.
fn thin(n: usize, stride: usize) -> Vec<usize> {
    let mut kept: Vec<usize> = (0..n).step_by(stride.max(1)).collect();
    if n > 0 && kept.last() != Some(&(n - 1)) {
        kept.push(n - 1);
    }
    kept
}

/// The stride that brings `frames` frames of `bytes_per_frame` (base64 expanded) within `budget`.
fn stride_for(frames: usize, bytes_per_frame: usize, budget: f64) -> usize {
    let total = (frames * bytes_per_frame) as f64 * 4.0 / 3.0;
    (total / budget).ceil().max(1.0) as usize
}

/// Positions as i16 about a centre, in quanta of a fixed size.
struct Quantiser {
    centre: (f64, f64),
    quantum: f64,
}

impl Quantiser {
    fn new(lo: (f64, f64), hi: (f64, f64)) -> Self {
        let half = ((hi.0 - lo.0).max(hi.1 - lo.1) / 2.0).max(1.0);
        // Whole tenths of a millimetre, the finest that leaves a margin in i16 past the bounds.
        let quantum = ((half * 1.25 / 32_000.0) * 1e4).ceil() / 1e4;
        Self {
            centre: ((lo.0 + hi.0) / 2.0, (lo.1 + hi.1) / 2.0),
            quantum,
        }
    }

    fn q(&self, v: f64, axis: usize) -> i16 {
        let c = if axis == 0 {
            self.centre.0
        } else {
            self.centre.1
        };
        let k = ((v - c) / self.quantum).round();
        if k.is_finite() {
            k.clamp(-32_767.0, 32_767.0) as i16
        } else {
            MISSING
        }
    }

    fn push(&self, out: &mut Vec<u8>, x: f64, y: f64) {
        out.extend_from_slice(&self.q(x, 0).to_le_bytes());
        out.extend_from_slice(&self.q(y, 1).to_le_bytes());
    }
}

fn angle(out: &mut Vec<u8>, a: f64) {
    let a = (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
    let k = if a.is_finite() {
        (a * 1e4).round() as i16
    } else {
        MISSING
    };
    out.extend_from_slice(&k.to_le_bytes());
}

fn missing(out: &mut Vec<u8>, values: usize) {
    for _ in 0..values {
        out.extend_from_slice(&MISSING.to_le_bytes());
    }
}

/// What kind of mark an event of the metrics is, from its text.
pub(crate) fn kind_of(what: &str) -> &'static str {
    if what.starts_with("collision") {
        "collision"
    } else if what.starts_with("formation switch") {
        "switch"
    } else if what.contains("passage") {
        "passage"
    } else if what.starts_with("lost") {
        "lost"
    } else if what.starts_with("found") {
        "found"
    } else if ["died", "camera went dark", "kidnapped", "loss burst"]
        .iter()
        .any(|f| what.starts_with(f))
    {
        "fault"
    } else {
        "event"
    }
}

fn round(v: f64, digits: i32) -> f64 {
    let k = 10f64.powi(digits);
    (v * k).round() / k
}

fn opt(v: Option<f64>, digits: i32) -> Value {
    v.filter(|v| v.is_finite())
        .map_or(Value::Null, |v| json!(round(v, digits)))
}

/// The bounds of everything there is to draw: bodies' paths, obstacles, landmarks, waypoints.
fn bounds(sim: &Simulation) -> ((f64, f64), (f64, f64)) {
    let (mut lo, mut hi) = (
        (f64::INFINITY, f64::INFINITY),
        (f64::NEG_INFINITY, f64::NEG_INFINITY),
    );
    let mut grow = |x: f64, y: f64| {
        if x.is_finite() && y.is_finite() {
            lo = (lo.0.min(x), lo.1.min(y));
            hi = (hi.0.max(x), hi.1.max(y));
        }
    };
    for f in &sim.recording.frames {
        for r in f.robots.iter().flatten() {
            grow(r.truth.0, r.truth.1);
        }
    }
    for b in &sim.world.bodies {
        grow(b.position.x, b.position.y);
    }
    for o in &sim.world.obstacles {
        let (a, b) = o.bounds();
        grow(a.x, a.y);
        grow(b.x, b.y);
    }
    for (_, p) in &sim.world.landmarks {
        grow(p.x, p.y);
    }
    for w in &sim.scenario.waypoints {
        grow(w.x, w.y);
    }
    if !lo.0.is_finite() {
        return ((-1.0, -1.0), (1.0, 1.0));
    }
    let pad = 0.5 + 0.03 * (hi.0 - lo.0).max(hi.1 - lo.1);
    ((lo.0 - pad, lo.1 - pad), (hi.0 + pad, hi.1 + pad))
}

/// The run's data as the page reads it.
pub fn data(sim: &Simulation) -> Value {
    let frames: &[Frame] = &sim.recording.frames;
    let n = sim.robots.len();
    let (lo, hi) = bounds(sim);
    let quant = Quantiser::new(lo, hi);

    // The track: every robot in every kept frame.
    let track_stride = stride_for(
        frames.len(),
        n * (2 * TRACK_FIELDS + 2),
        BUDGET_BYTES as f64 * SHARES[0],
    );
    let kept = thin(frames.len(), track_stride);
    let (mut pose, mut q, mut flags) = (Vec::new(), Vec::new(), Vec::new());
    let (mut place_start, mut places) = (Vec::new(), Vec::new());
    for &k in &kept {
        let f = &frames[k];
        for r in &f.robots {
            let Some(r) = r else {
                missing(&mut pose, TRACK_FIELDS);
                q.push(0);
                flags.push(0);
                continue;
            };
            quant.push(&mut pose, r.truth.0, r.truth.1);
            angle(&mut pose, r.truth.2);
            quant.push(&mut pose, r.estimate.0 as f64, r.estimate.1 as f64);
            angle(&mut pose, r.estimate.2 as f64);
            match r.target {
                Some((x, y)) => quant.push(&mut pose, x as f64, y as f64),
                None => missing(&mut pose, 2),
            }
            q.push((r.validity.clamp(0.0, 1.0) * 255.0).round() as u8);
            flags.push(
                1 | (r.holding as u8) << 1
                    | (r.lost as u8) << 2
                    | (r.stuck as u8) << 3
                    | (!r.alive as u8) << 4,
            );
        }
        place_start.push(places.len() / 4);
        for &(x, y) in &f.places {
            quant.push(&mut places, x, y);
        }
    }
    place_start.push(places.len() / 4);
    let times: Vec<f64> = kept.iter().map(|&k| round(frames[k].t, 3)).collect();

    // Particle clouds, in every p-th kept frame.
    let with_particles = frames
        .iter()
        .any(|f| f.robots.iter().flatten().any(|r| !r.particles.is_empty()));
    let particles = with_particles.then(|| {
        let stride = stride_for(
            kept.len(),
            n * PARTICLES_KEPT * 4,
            BUDGET_BYTES as f64 * SHARES[1],
        );
        let at: Vec<usize> = thin(kept.len(), stride);
        let mut bytes = Vec::new();
        for &i in &at {
            for r in &frames[kept[i]].robots {
                let cloud = r.as_ref().map_or(&[][..], |r| &r.particles[..]);
                for p in 0..PARTICLES_KEPT {
                    match cloud.get(p) {
                        Some(&(x, y)) => quant.push(&mut bytes, x as f64, y as f64),
                        None => missing(&mut bytes, 2),
                    }
                }
            }
        }
        json!({ "frames": at, "count": PARTICLES_KEPT, "data": b64(&bytes) })
    });

    // Laser scans: each robot's newest scan as of each s-th kept frame, beams thinned.
    let mut geometry: Vec<Value> = vec![Value::Null; n];
    let mut beam_stride = vec![1usize; n];
    for f in frames {
        for (i, r) in f.robots.iter().enumerate() {
            if let (Some(scan), Value::Null) =
                (r.as_ref().and_then(|r| r.scan.as_ref()), &geometry[i])
            {
                let stride = scan.ranges.len().div_ceil(BEAMS_KEPT).max(1);
                beam_stride[i] = stride;
                geometry[i] = json!([
                    round(scan.angle_min as f64, 5),
                    round(scan.angle_increment as f64 * stride as f64, 6),
                    round(scan.max_range as f64, 3),
                    scan.ranges.len().div_ceil(stride),
                ]);
            }
        }
    }
    let lasers: Vec<usize> = (0..n).filter(|&i| !geometry[i].is_null()).collect();
    let scans = (!lasers.is_empty()).then(|| {
        let beams: usize = lasers
            .iter()
            .map(|&i| geometry[i][3].as_u64().unwrap_or(0) as usize)
            .sum();
        let stride = stride_for(kept.len(), beams, BUDGET_BYTES as f64 * SHARES[2]);
        let at: Vec<usize> = thin(kept.len(), stride);
        let mut newest: Vec<Option<&crate::sim::recording::ScanRecord>> = vec![None; n];
        let mut bytes = Vec::new();
        let mut next = 0;
        for (k, f) in frames.iter().enumerate() {
            for (i, r) in f.robots.iter().enumerate() {
                if let Some(s) = r.as_ref().and_then(|r| r.scan.as_ref()) {
                    newest[i] = Some(s);
                }
            }
            if next < at.len() && kept[at[next]] == k {
                next += 1;
                for &i in &lasers {
                    let count = geometry[i][3].as_u64().unwrap_or(0) as usize;
                    let ranges = newest[i].map(|s| {
                        s.ranges
                            .iter()
                            .step_by(beam_stride[i])
                            .map(|&r| {
                                // 0..=254 of the max range; 255: nothing within it.
                                if r.is_finite() && r < s.max_range {
                                    (r / s.max_range * 254.0).round().clamp(0.0, 254.0) as u8
                                } else {
                                    255
                                }
                            })
                            .collect::<Vec<u8>>()
                    });
                    let ranges = ranges.unwrap_or_default();
                    bytes.extend((0..count).map(|b| ranges.get(b).copied().unwrap_or(255)));
                }
            }
        }
        json!({ "frames": at, "robots": lasers, "data": b64(&bytes) })
    });

    // Radio links: who heard whom since the previous l-th kept frame, as bit rows.
    let heard_any = frames
        .iter()
        .any(|f| f.robots.iter().flatten().any(|r| !r.heard.is_empty()));
    let links = heard_any.then(|| {
        let row = n.div_ceil(8);
        let stride = stride_for(kept.len(), n * row, BUDGET_BYTES as f64 * SHARES[3]);
        let at: Vec<usize> = thin(kept.len(), stride);
        let mut bytes = Vec::new();
        let mut bits = vec![0u8; n * row];
        let mut next = 0;
        for (k, f) in frames.iter().enumerate() {
            for (to, r) in f.robots.iter().enumerate() {
                for &from in r.iter().flat_map(|r| &r.heard) {
                    let from = from as usize;
                    if from < n {
                        bits[to * row + from / 8] |= 1 << (from % 8);
                    }
                }
            }
            if next < at.len() && kept[at[next]] == k {
                next += 1;
                bytes.extend_from_slice(&bits);
                bits.iter_mut().for_each(|b| *b = 0);
            }
        }
        json!({ "frames": at, "data": b64(&bytes) })
    });

    // The series under the field.
    let series = &sim.metrics.series;
    let s_at = thin(series.len(), series.len().div_ceil(SERIES_POINTS));
    let plot = json!({
        "t": s_at.iter().map(|&k| round(series[k].t, 3)).collect::<Vec<_>>(),
        "error_bar": s_at.iter().map(|&k| opt(series[k].error_bar, 4)).collect::<Vec<_>>(),
        "error_true": s_at.iter().map(|&k| opt(series[k].error_true, 4)).collect::<Vec<_>>(),
        "f_deg": s_at.iter().map(|&k| opt(series[k].f_deg, 3)).collect::<Vec<_>>(),
    });

    let index_of = |name: &str| sim.robots.iter().position(|r| r.name == name);
    let mut events: Vec<(f64, Value)> = sim
        .metrics
        .events
        .iter()
        .map(|(t, who, what)| {
            let robot = index_of(who).map_or(Value::Null, |i| json!(i));
            (*t, json!([round(*t, 3), robot, kind_of(what), what]))
        })
        .collect();
    for m in &sim.recording.marks {
        events.push((m.t, json!([round(m.t, 3), m.robot, m.what, m.what])));
    }
    for (t, shape) in &sim.metrics.formations {
        let shape = format!("{shape:?}").to_lowercase();
        events.push((
            *t,
            json!([
                round(*t, 3),
                Value::Null,
                "formation",
                format!("formation: {shape}")
            ]),
        ));
    }
    events.sort_by(|a, b| a.0.total_cmp(&b.0));

    let goals: Vec<Value> = sim
        .scenario
        .robots
        .iter()
        .flat_map(|s| std::iter::repeat_n(s, s.count))
        .map(|s| s.goal.map_or(Value::Null, |g| json!([g.x, g.y])))
        .collect();
    let robots: Vec<Value> = sim
        .robots
        .iter()
        .map(|r| {
            let body = &sim.world.bodies[r.index].spec;
            json!({
                "name": r.name,
                "team": r.team,
                "role": if r.role == protocol::Role::Independent { "independent" } else { "dependent" },
                "body": if body.kind == BodyKind::Wheeled { "wheeled" } else { "legged" },
                "radius": round(body.radius, 4),
                "alpha": round(r.alpha, 4),
                "tracker": r.senses.tracker.is_some(),
            })
        })
        .collect();
    let obstacles: Vec<Value> = sim
        .world
        .obstacles
        .iter()
        .map(|o| match *o {
            Obstacle::Circle { centre, radius } => json!({"circle": [centre.x, centre.y, radius]}),
            Obstacle::Wall { a, b } => json!({"wall": [a.x, a.y, b.x, b.y]}),
        })
        .collect();
    let independents = sim
        .scenario
        .robots
        .iter()
        .filter(|r| r.role == RoleSpec::Independent)
        .map(|r| r.count)
        .sum::<usize>();
    json!({
        "format": 1,
        "name": sim.scenario.name,
        "description": sim.scenario.description,
        "mode": if sim.scenario.mode == Mode::Goals { "goals" } else { "formation" },
        "duration_s": round(sim.metrics.duration_s, 3),
        "converged_m": sim.scenario.stop.converged_m,
        "independents": independents,
        "collisions": sim.metrics.collisions,
        "bounds": [lo.0, lo.1, hi.0, hi.1],
        "centre": [quant.centre.0, quant.centre.1],
        "quantum": quant.quantum,
        "recorded_frames": frames.len(),
        "robots": robots,
        "obstacles": obstacles,
        "landmarks": sim.world.landmarks.iter().map(|(id, p)| json!([id, p.x, p.y])).collect::<Vec<_>>(),
        "waypoints": sim.scenario.waypoints.iter().map(|w| json!([w.x, w.y])).collect::<Vec<_>>(),
        "goals": goals,
        "track": {
            "t": times,
            "fields": TRACK_FIELDS,
            "pose": b64(&pose),
            "q": b64(&q),
            "flags": b64(&flags),
            "place_start": place_start,
            "places": b64(&places),
        },
        "particles": particles,
        "scans": scans.map(|mut s| { s["geometry"] = json!(geometry); s }),
        "links": links,
        "series": plot,
        "events": events.into_iter().map(|e| e.1).collect::<Vec<_>>(),
    })
}

/// The page for `sim`, as text.
///
/// # Errors
/// The data cannot be serialised (it always can).
pub fn page(sim: &Simulation) -> anyhow::Result<String> {
    let data = serde_json::to_string(&data(sim))?;
    // Inside <script>, "</" would end the element: JSON allows "<\/" for it.
    let data = data.replace("</", "<\\/");
    let title = html_escape(&format!("{}: replay", sim.scenario.name));
    Ok(PAGE
        .replace("{{TITLE}}", &title)
        .replace("/*{{STYLE}}*/", STYLE)
        .replace("/*{{SCRIPT}}*/", SCRIPT)
        .replace("{{DATA}}", &data))
}

fn html_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

/// Writes `sim`'s replay page to `path`; returns its size in bytes.
///
/// # Errors
/// The file cannot be written.
pub fn write(sim: &Simulation, path: &Path) -> anyhow::Result<usize> {
    let text = page(sim)?;
    std::fs::write(path, &text).with_context(|| format!("cannot write {}", path.display()))?;
    Ok(text.len())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thinning_keeps_the_ends_and_fits_the_budget() {
        assert_eq!(thin(10, 3), vec![0, 3, 6, 9]);
        assert_eq!(thin(11, 3), vec![0, 3, 6, 9, 10]);
        assert_eq!(thin(0, 3), Vec::<usize>::new());
        for frames in [1usize, 10, 999, 10_000] {
            for per in [10usize, 900, 5_000] {
                let budget = 1e6;
                let s = stride_for(frames, per, budget);
                let kept = thin(frames, s).len();
                // Every s-th frame is ceil(frames / s) <= frames / s + 1 of them, and the last
                // may be added: two frames at most past the budget.
                assert!(
                    (kept.saturating_sub(2) * per) as f64 * 4.0 / 3.0 <= budget,
                    "{frames} {per}"
                );
            }
        }
    }

    #[test]
    fn quantiser_round_trips_within_half_a_quantum() {
        let q = Quantiser::new((-40.0, -3.0), (60.0, 3.0));
        for &(x, y) in &[(-40.0, -3.0), (60.0, 3.0), (10.123_456, -2.5), (0.0, 0.0)] {
            let (kx, ky) = (q.q(x, 0), q.q(y, 1));
            assert!((kx as f64 * q.quantum + q.centre.0 - x).abs() <= q.quantum / 2.0 + 1e-12);
            assert!((ky as f64 * q.quantum + q.centre.1 - y).abs() <= q.quantum / 2.0 + 1e-12);
        }
        assert_eq!(q.q(f64::NAN, 0), MISSING);
    }
}
