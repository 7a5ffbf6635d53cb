//! `host-sim run --mcap`: the file read back with the `mcap` crate has the channels, schemas and
//! message counts the run implies, and every message is JSON that its channel's schema declares
//! field by field.

use std::collections::BTreeMap;

use host_sim::paper::CORRIDOR;
use host_sim::scenario::Scenario;
use host_sim::sim::Simulation;
use serde_json::Value;

/// Every key of `message` is declared by `schema` (recursively through objects and arrays), and
/// numbers, strings and booleans are where the schema says.
fn conforms(message: &Value, schema: &Value, at: &str) -> Result<(), String> {
    match message {
        Value::Object(fields) => {
            let props = schema["properties"]
                .as_object()
                .ok_or_else(|| format!("{at}: an object where the schema has none"))?;
            for (k, v) in fields {
                let s = props
                    .get(k)
                    .ok_or_else(|| format!("{at}.{k}: not in the schema"))?;
                conforms(v, s, &format!("{at}.{k}"))?;
            }
            Ok(())
        }
        Value::Array(items) => {
            let s = &schema["items"];
            if s.is_null() {
                return Err(format!("{at}: an array where the schema has none"));
            }
            items
                .iter()
                .enumerate()
                .try_for_each(|(i, v)| conforms(v, s, &format!("{at}[{i}]")))
        }
        Value::Number(_) => match schema["type"].as_str() {
            Some("number" | "integer") => Ok(()),
            // An enum (oneOf consts).
            None if schema["oneOf"].is_array() => Ok(()),
            t => Err(format!("{at}: a number where the schema has {t:?}")),
        },
        Value::String(_) => (schema["type"] == "string")
            .then_some(())
            .ok_or_else(|| format!("{at}: a string where the schema has {}", schema["type"])),
        Value::Bool(_) => (schema["type"] == "boolean")
            .then_some(())
            .ok_or_else(|| format!("{at}: a boolean where the schema has {}", schema["type"])),
        // The formation error before there is a formation.
        Value::Null => Ok(()),
    }
}

#[test]
fn the_corridor_as_mcap_reads_back_with_foxglove_schemas_and_the_runs_message_counts() {
    let mut scenario = Scenario::parse(CORRIDOR).unwrap();
    scenario.duration_s = 30.0;
    let mut sim = Simulation::new(scenario, 10).unwrap();
    sim.run(|_| {});
    let dir = std::env::temp_dir().join(format!("hetform-mcap-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("corridor.mcap");
    host_sim::mcap_export::write(&sim, &path).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let _ = std::fs::remove_dir_all(&dir);

    let summary = mcap::Summary::read(&bytes).unwrap().expect("a summary");
    let mut topics: BTreeMap<String, (String, String, String)> = BTreeMap::new();
    for c in summary.channels.values() {
        let schema = c.schema.as_ref().expect("every channel has a schema");
        topics.insert(
            c.topic.clone(),
            (
                schema.name.clone(),
                schema.encoding.clone(),
                c.message_encoding.clone(),
            ),
        );
        let doc: Value = serde_json::from_slice(&schema.data).unwrap();
        assert_eq!(doc["title"], schema.name.as_str(), "{}", c.topic);
    }
    let lasers: Vec<String> = sim
        .robots
        .iter()
        .filter(|r| r.senses.laser.is_some())
        .map(|r| format!("/laser/{}", r.name))
        .collect();
    assert_eq!(lasers.len(), 2, "the corridor's independents carry lasers");
    let expected: Vec<String> = host_sim::mcap_export::TOPICS
        .iter()
        .map(|t| t.to_string())
        .chain(lasers.iter().cloned())
        .collect();
    let mut got: Vec<String> = topics.keys().cloned().collect();
    let mut want = expected.clone();
    got.sort();
    want.sort();
    assert_eq!(got, want);
    let schema_of = |t: &str| topics[t].0.as_str();
    assert_eq!(schema_of("/world"), "foxglove.SceneUpdate");
    assert_eq!(schema_of("/robots"), "foxglove.SceneUpdate");
    assert_eq!(schema_of("/tf"), "foxglove.FrameTransform");
    for l in &lasers {
        assert_eq!(schema_of(l), "foxglove.LaserScan");
    }
    for (topic, (_, schema_encoding, encoding)) in &topics {
        assert_eq!(
            (schema_encoding.as_str(), encoding.as_str()),
            ("jsonschema", "json"),
            "{topic}"
        );
    }

    // Message counts from what the run recorded.
    let frames = &sim.recording.frames;
    let robot_frames: usize = frames
        .iter()
        .map(|f| f.robots.iter().flatten().count())
        .sum();
    let mut want: BTreeMap<String, u64> = BTreeMap::new();
    want.insert("/world".into(), 1);
    want.insert("/robots".into(), frames.len() as u64);
    want.insert("/tf".into(), 2 * robot_frames as u64);
    want.insert("/q".into(), frames.len() as u64);
    want.insert("/formation_error".into(), sim.metrics.series.len() as u64);
    want.insert(
        "/events".into(),
        (sim.metrics.events.len() + sim.recording.marks.len() + sim.metrics.formations.len())
            as u64,
    );
    for (i, r) in sim.robots.iter().enumerate() {
        if r.senses.laser.is_some() {
            let scans = frames
                .iter()
                .filter(|f| f.robots[i].as_ref().is_some_and(|r| r.scan.is_some()))
                .count();
            assert!(scans > 50, "{}: {scans} scans in 30 s at 5 Hz", r.name);
            want.insert(format!("/laser/{}", r.name), scans as u64);
        }
    }
    let mut count: BTreeMap<String, u64> = BTreeMap::new();
    let mut last_time: BTreeMap<String, u64> = BTreeMap::new();
    let schemas: BTreeMap<String, Value> = summary
        .channels
        .values()
        .map(|c| {
            let s = c.schema.as_ref().unwrap();
            (c.topic.clone(), serde_json::from_slice(&s.data).unwrap())
        })
        .collect();
    for message in mcap::MessageStream::new(&bytes).unwrap() {
        let message = message.unwrap();
        let topic = message.channel.topic.clone();
        let value: Value = serde_json::from_slice(&message.data).unwrap();
        conforms(&value, &schemas[&topic], &topic).unwrap();
        if topic == "/tf" {
            let child = value["child_frame_id"].as_str().unwrap();
            let name = child.strip_suffix("/estimate").unwrap_or(child);
            assert!(sim.robots.iter().any(|r| r.name == name), "{child}");
        }
        let last = last_time.entry(topic.clone()).or_insert(0);
        assert!(message.log_time >= *last, "{topic}: time runs forward");
        *last = message.log_time;
        *count.entry(topic).or_insert(0) += 1;
    }
    assert_eq!(count, want);
    let stats = summary.stats.expect("statistics");
    assert_eq!(stats.message_count, want.values().sum::<u64>());
}
