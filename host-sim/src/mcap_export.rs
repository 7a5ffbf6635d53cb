//! `host-sim run --mcap FILE`: a finished run as MCAP for Foxglove, in Foxglove's well-known
//! schemas with JSON encoding.
//!
//! | topic | schema | what, when |
//! | --- | --- | --- |
//! | `/world` | `foxglove.SceneUpdate` | obstacles, walls, landmarks, the route: once |
//! | `/robots` | `foxglove.SceneUpdate` | every body to scale with its heading and name, its estimate, its target; the slot holder ringed: every recorded instant |
//! | `/tf` | `foxglove.FrameTransform` | `world` → each robot's true pose, and → `<name>/estimate`: every recorded instant |
//! | `/laser/<name>` | `foxglove.LaserScan` | each fresh scan, in the robot's frame |
//! | `/q` | JSON | every robot's validity q: every recorded instant |
//! | `/formation_error` | JSON | the formation error (x̄ and true) and F: every control step |
//! | `/events` | JSON | switches, passages, stuck, lost, faults, collisions, formations commanded |
//!
//! The schemas here are the parts of Foxglove's JSON Schemas (the `foxglove/schemas`
//! repository) that these messages use, under their names, which is how Foxglove recognises
//! them.

use std::collections::BTreeMap;
use std::io::{BufWriter, Seek, Write};
use std::path::Path;

use anyhow::Context;
use serde_json::{Value, json};

use crate::sim::Simulation;
use crate::sim::recording::Frame;
use crate::world::geometry::Obstacle;

/// The topics written for every run (lasers add `/laser/<name>` per robot with a laser).
pub const TOPICS: [&str; 6] = [
    "/world",
    "/robots",
    "/tf",
    "/q",
    "/formation_error",
    "/events",
];

/// Positions and lengths to 0.1 mm, angles to 10⁻⁴ rad: finer than anything the simulation
/// resolves, and a third of the digits of an f64.
fn r4(v: f64) -> f64 {
    (v * 1e4).round() / 1e4
}

fn ns(t: f64) -> u64 {
    (t.max(0.0) * 1e9).round() as u64
}

fn time(t: f64) -> Value {
    let n = ns(t);
    json!({ "sec": n / 1_000_000_000, "nsec": n % 1_000_000_000 })
}

fn yaw(theta: f64) -> Value {
    let (z, w) = (theta / 2.0).sin_cos();
    json!({ "x": 0.0, "y": 0.0, "z": r4(z), "w": r4(w) })
}

fn pose(x: f64, y: f64, z: f64, theta: f64) -> Value {
    json!({ "position": { "x": r4(x), "y": r4(y), "z": r4(z) }, "orientation": yaw(theta) })
}

fn rgba(c: (f64, f64, f64), a: f64) -> Value {
    json!({ "r": c.0, "g": c.1, "b": c.2, "a": a })
}

/// Robot `i`'s colour, as on the replay page: hues a golden angle apart.
fn colour(i: usize) -> (f64, f64, f64) {
    let (h, s, l) = ((i as f64 * 137.508) % 360.0 / 60.0, 0.65, 0.42);
    let c = (1.0 - (2.0 * l - 1.0_f64).abs()) * s;
    let x = c * (1.0 - (h % 2.0 - 1.0).abs());
    let (r, g, b) = match h as u32 {
        0 => (c, x, 0.0),
        1 => (x, c, 0.0),
        2 => (0.0, c, x),
        3 => (0.0, x, c),
        4 => (x, 0.0, c),
        _ => (c, 0.0, x),
    };
    let m = l - c / 2.0;
    (r + m, g + m, b + m)
}

// ---- schemas: the fields of Foxglove's JSON Schemas that the messages use -------------------

fn number() -> Value {
    json!({ "type": "number" })
}

fn object(title: Option<&str>, properties: Value) -> Value {
    let mut o = json!({ "type": "object", "properties": properties });
    if let Some(t) = title {
        o["title"] = json!(t);
    }
    o
}

fn time_schema() -> Value {
    json!({ "type": "object", "title": "time", "properties": {
        "sec": { "type": "integer", "minimum": 0 },
        "nsec": { "type": "integer", "minimum": 0, "maximum": 999_999_999 } } })
}

fn duration_schema() -> Value {
    json!({ "type": "object", "title": "duration", "properties": {
        "sec": { "type": "integer" },
        "nsec": { "type": "integer", "minimum": 0, "maximum": 999_999_999 } } })
}

fn vector3_schema() -> Value {
    object(
        Some("foxglove.Vector3"),
        json!({ "x": number(), "y": number(), "z": number() }),
    )
}

fn quaternion_schema() -> Value {
    object(
        Some("foxglove.Quaternion"),
        json!({ "x": number(), "y": number(), "z": number(), "w": number() }),
    )
}

fn pose_schema() -> Value {
    object(
        Some("foxglove.Pose"),
        json!({ "position": vector3_schema(), "orientation": quaternion_schema() }),
    )
}

fn color_schema() -> Value {
    object(
        Some("foxglove.Color"),
        json!({ "r": number(), "g": number(), "b": number(), "a": number() }),
    )
}

fn array(items: Value) -> Value {
    json!({ "type": "array", "items": items })
}

fn scene_update_schema() -> Value {
    let sized = |title: &str| {
        object(
            Some(title),
            json!({ "pose": pose_schema(), "size": vector3_schema(), "color": color_schema() }),
        )
    };
    let mut cylinder = sized("foxglove.CylinderPrimitive");
    cylinder["properties"]["bottom_scale"] = number();
    cylinder["properties"]["top_scale"] = number();
    let arrow = object(
        Some("foxglove.ArrowPrimitive"),
        json!({ "pose": pose_schema(), "shaft_length": number(), "shaft_diameter": number(),
            "head_length": number(), "head_diameter": number(), "color": color_schema() }),
    );
    let line = object(
        Some("foxglove.LinePrimitive"),
        json!({
            "type": { "title": "foxglove.LineType", "oneOf": [
                { "title": "LINE_STRIP", "const": 0 }, { "title": "LINE_LOOP", "const": 1 },
                { "title": "LINE_LIST", "const": 2 } ] },
            "pose": pose_schema(), "thickness": number(),
            "scale_invariant": { "type": "boolean" },
            "points": array(vector3_schema()), "color": color_schema() }),
    );
    let text = object(
        Some("foxglove.TextPrimitive"),
        json!({ "pose": pose_schema(), "billboard": { "type": "boolean" }, "font_size": number(),
            "scale_invariant": { "type": "boolean" }, "color": color_schema(),
            "text": { "type": "string" } }),
    );
    let entity = object(
        Some("foxglove.SceneEntity"),
        json!({
            "timestamp": time_schema(), "frame_id": { "type": "string" },
            "id": { "type": "string" }, "lifetime": duration_schema(),
            "frame_locked": { "type": "boolean" },
            "cylinders": array(cylinder), "cubes": array(sized("foxglove.CubePrimitive")),
            "spheres": array(sized("foxglove.SpherePrimitive")), "arrows": array(arrow),
            "lines": array(line), "texts": array(text) }),
    );
    let deletion = object(
        Some("foxglove.SceneEntityDeletion"),
        json!({ "timestamp": time_schema(),
            "type": { "title": "foxglove.SceneEntityDeletionType", "oneOf": [
                { "title": "MATCHING_ID", "const": 0 }, { "title": "ALL", "const": 1 } ] },
            "id": { "type": "string" } }),
    );
    object(
        Some("foxglove.SceneUpdate"),
        json!({ "deletions": array(deletion), "entities": array(entity) }),
    )
}

fn frame_transform_schema() -> Value {
    object(
        Some("foxglove.FrameTransform"),
        json!({ "timestamp": time_schema(), "parent_frame_id": { "type": "string" },
            "child_frame_id": { "type": "string" }, "translation": vector3_schema(),
            "rotation": quaternion_schema() }),
    )
}

fn laser_scan_schema() -> Value {
    object(
        Some("foxglove.LaserScan"),
        json!({ "timestamp": time_schema(), "frame_id": { "type": "string" },
            "pose": pose_schema(), "start_angle": number(), "end_angle": number(),
            "ranges": array(number()), "intensities": array(number()) }),
    )
}

// ---- messages -------------------------------------------------------------------------------

fn entity(t: f64, id: &str, lifetime_s: f64) -> Value {
    let life = ns(lifetime_s);
    json!({ "timestamp": time(t), "frame_id": "world", "id": id,
        "lifetime": { "sec": life / 1_000_000_000, "nsec": life % 1_000_000_000 },
        "frame_locked": false })
}

fn world_update(sim: &Simulation, t: f64) -> Value {
    let mut entities = Vec::new();
    for (k, o) in sim.world.obstacles.iter().enumerate() {
        let mut e = entity(t, &format!("obstacle {k}"), 0.0);
        let grey = rgba((0.6, 0.62, 0.66), 1.0);
        match *o {
            Obstacle::Circle { centre, radius } => {
                e["cylinders"] = json!([{ "pose": pose(centre.x, centre.y, 0.25, 0.0),
                    "size": { "x": 2.0 * radius, "y": 2.0 * radius, "z": 0.5 },
                    "bottom_scale": 1.0, "top_scale": 1.0, "color": grey }]);
            }
            Obstacle::Wall { a, b } => {
                let (dx, dy) = (b.x - a.x, b.y - a.y);
                e["cubes"] = json!([{ "pose": pose((a.x + b.x) / 2.0, (a.y + b.y) / 2.0, 0.25, dy.atan2(dx)),
                    "size": { "x": dx.hypot(dy), "y": 0.05, "z": 0.5 }, "color": rgba((0.23, 0.26, 0.31), 1.0) }]);
            }
        }
        entities.push(e);
    }
    for (id, p) in &sim.world.landmarks {
        let mut e = entity(t, &format!("landmark {id}"), 0.0);
        e["cylinders"] = json!([{ "pose": pose(p.x, p.y, 0.15, 0.0),
            "size": { "x": 0.08, "y": 0.08, "z": 0.3 }, "bottom_scale": 1.0, "top_scale": 1.0,
            "color": rgba((0.16, 0.62, 0.56), 1.0) }]);
        e["texts"] = json!([{ "pose": pose(p.x, p.y, 0.45, 0.0), "billboard": true,
            "font_size": 14.0, "scale_invariant": true, "color": rgba((0.11, 0.42, 0.38), 1.0),
            "text": id.to_string() }]);
        entities.push(e);
    }
    if !sim.scenario.waypoints.is_empty() {
        let mut e = entity(t, "route", 0.0);
        e["lines"] = json!([{ "type": 0, "pose": pose(0.0, 0.0, 0.01, 0.0), "thickness": 2.0,
            "scale_invariant": true,
            "points": sim.scenario.waypoints.iter().map(|w| json!({ "x": w.x, "y": w.y, "z": 0.0 })).collect::<Vec<_>>(),
            "color": rgba((0.12, 0.47, 0.71), 0.6) }]);
        entities.push(e);
    }
    json!({ "deletions": [], "entities": entities })
}

fn robots_update(sim: &Simulation, frame: &Frame, lifetime_s: f64) -> Value {
    let t = frame.t;
    let mut entities = Vec::new();
    for (i, r) in frame.robots.iter().enumerate() {
        let Some(r) = r else { continue };
        let name = &sim.robots[i].name;
        let radius = sim.world.bodies[i].spec.radius;
        let c = if r.alive {
            colour(i)
        } else {
            (0.33, 0.33, 0.33)
        };
        let (x, y, th) = r.truth;
        let mut body = entity(t, name, lifetime_s);
        let mut cylinders = vec![json!({ "pose": pose(x, y, 0.1, th),
            "size": { "x": 2.0 * radius, "y": 2.0 * radius, "z": 0.2 },
            "bottom_scale": 1.0, "top_scale": 1.0, "color": rgba(c, 0.9) })];
        if r.holding {
            cylinders.push(json!({ "pose": pose(x, y, 0.01, 0.0),
                "size": { "x": 2.0 * radius + 0.16, "y": 2.0 * radius + 0.16, "z": 0.02 },
                "bottom_scale": 1.0, "top_scale": 1.0, "color": rgba((0.95, 0.72, 0.0), 1.0) }));
        }
        body["cylinders"] = json!(cylinders);
        body["arrows"] = json!([{ "pose": pose(x, y, 0.22, th), "shaft_length": radius,
            "shaft_diameter": 0.03, "head_length": 0.08, "head_diameter": 0.08,
            "color": rgba((1.0, 1.0, 1.0), 1.0) }]);
        let state = [
            (r.holding, "slot"),
            (r.lost, "lost"),
            (r.stuck, "stuck"),
            (!r.alive, "dead"),
        ]
        .iter()
        .filter(|s| s.0)
        .map(|s| s.1)
        .collect::<Vec<_>>()
        .join(", ");
        let label = if state.is_empty() {
            name.clone()
        } else {
            format!("{name} ({state})")
        };
        body["texts"] = json!([{ "pose": pose(x, y, 0.45, 0.0), "billboard": true,
            "font_size": 12.0, "scale_invariant": true, "color": rgba((0.1, 0.1, 0.1), 1.0),
            "text": label }]);
        entities.push(body);
        let (ex, ey, eth) = r.estimate;
        let mut estimate = entity(t, &format!("{name}/estimate"), lifetime_s);
        estimate["cylinders"] = json!([{ "pose": pose(ex as f64, ey as f64, 0.1, eth as f64),
            "size": { "x": 2.0 * radius, "y": 2.0 * radius, "z": 0.2 },
            "bottom_scale": 1.0, "top_scale": 1.0, "color": rgba(c, 0.25) }]);
        entities.push(estimate);
        if let Some((tx, ty)) = r.target {
            let mut target = entity(t, &format!("{name}/target"), lifetime_s);
            target["spheres"] = json!([{ "pose": pose(tx as f64, ty as f64, 0.05, 0.0),
                "size": { "x": 0.1, "y": 0.1, "z": 0.1 }, "color": rgba(c, 1.0) }]);
            target["lines"] = json!([{ "type": 0, "pose": pose(0.0, 0.0, 0.02, 0.0),
                "thickness": 1.0, "scale_invariant": true,
                "points": [{ "x": r4(x), "y": r4(y), "z": 0.0 },
                    { "x": r4(tx as f64), "y": r4(ty as f64), "z": 0.0 }],
                "color": rgba(c, 0.6) }]);
            entities.push(target);
        }
    }
    json!({ "deletions": [], "entities": entities })
}

fn transform(t: f64, child: &str, x: f64, y: f64, theta: f64) -> Value {
    json!({ "timestamp": time(t), "parent_frame_id": "world", "child_frame_id": child,
        "translation": { "x": r4(x), "y": r4(y), "z": 0.0 }, "rotation": yaw(theta) })
}

/// Channel ids by topic, and messages written on each.
struct Out<W: Write + Seek> {
    writer: ::mcap::Writer<W>,
    channels: BTreeMap<String, u16>,
    sequence: u32,
}

impl<W: Write + Seek> Out<W> {
    fn channel(&mut self, topic: &str, schema: &str, data: &Value) -> anyhow::Result<u16> {
        if let Some(&id) = self.channels.get(topic) {
            return Ok(id);
        }
        let schema = self
            .writer
            .add_schema(schema, "jsonschema", &serde_json::to_vec(data)?)?;
        let id = self
            .writer
            .add_channel(schema, topic, "json", &BTreeMap::new())?;
        self.channels.insert(topic.to_string(), id);
        Ok(id)
    }

    fn write(&mut self, channel: u16, t: f64, message: &Value) -> anyhow::Result<()> {
        self.sequence += 1;
        self.writer.write_to_known_channel(
            &::mcap::records::MessageHeader {
                channel_id: channel,
                sequence: self.sequence,
                log_time: ns(t),
                publish_time: ns(t),
            },
            &serde_json::to_vec(message)?,
        )?;
        Ok(())
    }
}

fn plain_schema(title: &str, properties: Value) -> Value {
    object(Some(title), properties)
}

/// Writes `sim`'s run to `path` as MCAP.
///
/// # Errors
/// The file cannot be written.
pub fn write(sim: &Simulation, path: &Path) -> anyhow::Result<()> {
    let file =
        std::fs::File::create(path).with_context(|| format!("cannot create {}", path.display()))?;
    let writer = ::mcap::WriteOptions::new()
        .profile("")
        .create(BufWriter::new(file))
        .with_context(|| format!("cannot write MCAP to {}", path.display()))?;
    let mut out = Out {
        writer,
        channels: BTreeMap::new(),
        sequence: 0,
    };
    let frames = &sim.recording.frames;
    let start = frames.first().map_or(0.0, |f| f.t);
    let scene = scene_update_schema();
    let world = out.channel("/world", "foxglove.SceneUpdate", &scene)?;
    out.write(world, start, &world_update(sim, start))?;
    let robots = out.channel("/robots", "foxglove.SceneUpdate", &scene)?;
    let tf = out.channel("/tf", "foxglove.FrameTransform", &frame_transform_schema())?;
    let names: Value = sim
        .robots
        .iter()
        .map(|r| (r.name.clone(), number()))
        .collect::<serde_json::Map<_, _>>()
        .into();
    let q = out.channel(
        "/q",
        "hetform.Validity",
        &plain_schema("hetform.Validity", names),
    )?;
    let error = out.channel(
        "/formation_error",
        "hetform.FormationError",
        &plain_schema(
            "hetform.FormationError",
            json!({ "error_bar_m": number(), "error_true_m": number(), "f_deg": number() }),
        ),
    )?;
    let events = out.channel(
        "/events",
        "hetform.Event",
        &plain_schema(
            "hetform.Event",
            json!({ "robot": { "type": "string" }, "kind": { "type": "string" },
                "text": { "type": "string" } }),
        ),
    )?;
    let laser = laser_scan_schema();
    for (k, frame) in frames.iter().enumerate() {
        let t = frame.t;
        // An entity lives until the next instant's replaces it, with a margin.
        let next = frames.get(k + 1).map_or(0.0, |n| n.t - t);
        out.write(robots, t, &robots_update(sim, frame, 1.5 * next))?;
        let mut validity = serde_json::Map::new();
        for (i, r) in frame.robots.iter().enumerate() {
            let Some(r) = r else { continue };
            let name = &sim.robots[i].name;
            out.write(tf, t, &transform(t, name, r.truth.0, r.truth.1, r.truth.2))?;
            let (ex, ey, eth) = r.estimate;
            out.write(
                tf,
                t,
                &transform(
                    t,
                    &format!("{name}/estimate"),
                    ex as f64,
                    ey as f64,
                    eth as f64,
                ),
            )?;
            validity.insert(name.clone(), json!(r4(r.validity as f64)));
            if let Some(scan) = &r.scan {
                let topic = format!("/laser/{name}");
                let channel = out.channel(&topic, "foxglove.LaserScan", &laser)?;
                let end = scan.angle_min as f64
                    + scan.angle_increment as f64 * (scan.ranges.len().max(1) - 1) as f64;
                let ranges: Vec<Value> = scan
                    .ranges
                    .iter()
                    .map(|&r| {
                        // JSON has no infinity: a beam that saw nothing within the sensor's
                        // range reads as that range.
                        json!(if r.is_finite() {
                            r.min(scan.max_range)
                        } else {
                            scan.max_range
                        })
                    })
                    .collect();
                out.write(
                    channel,
                    t,
                    &json!({ "timestamp": time(t), "frame_id": name,
                        "pose": pose(0.0, 0.0, 0.0, 0.0), "start_angle": r4(scan.angle_min as f64),
                        "end_angle": r4(end), "ranges": ranges, "intensities": [] }),
                )?;
            }
        }
        out.write(q, t, &Value::Object(validity))?;
    }
    for s in &sim.metrics.series {
        out.write(
            error,
            s.t,
            &json!({ "error_bar_m": s.error_bar.map(r4), "error_true_m": s.error_true.map(r4),
                "f_deg": s.f_deg.map(r4) }),
        )?;
    }
    let mut marks: Vec<(f64, Value)> = sim
        .metrics
        .events
        .iter()
        .map(|(t, who, what)| {
            (
                *t,
                json!({ "robot": who, "kind": crate::replay::kind_of(what), "text": what }),
            )
        })
        .collect();
    marks.extend(sim.recording.marks.iter().map(|m| {
        (
            m.t,
            json!({ "robot": sim.robots[m.robot].name, "kind": m.what, "text": m.what }),
        )
    }));
    marks.extend(sim.metrics.formations.iter().map(|(t, shape)| {
        let shape = format!("{shape:?}").to_lowercase();
        (
            *t,
            json!({ "robot": "team", "kind": "formation", "text": format!("formation: {shape}") }),
        )
    }));
    marks.sort_by(|a, b| a.0.total_cmp(&b.0));
    for (t, m) in marks {
        out.write(events, t, &m)?;
    }
    out.writer
        .finish()
        .with_context(|| format!("cannot finish {}", path.display()))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn colours_are_in_range_and_yaw_is_a_unit_quaternion() {
        for i in 0..200 {
            let (r, g, b) = colour(i);
            assert!([r, g, b].iter().all(|v| (0.0..=1.0).contains(v)), "{i}");
        }
        for th in [-3.0, -1.0, 0.0, 0.5, 3.1] {
            let q = yaw(th);
            let n = q["z"].as_f64().unwrap().hypot(q["w"].as_f64().unwrap());
            // z and w are rounded to 10⁻⁴ each.
            assert!((n - 1.0).abs() < 1.5e-4, "{n}");
        }
        assert_eq!(time(1.25), json!({ "sec": 1, "nsec": 250_000_000 }));
    }
}
