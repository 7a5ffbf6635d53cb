//! Why robots touch in the generated family: one line per contact between two robots, with what
//! each robot believed and sensed at that moment (a diagnostic, not a figure).
//!
//! `cargo run --release -p host-sim --example touches -- SEED SCENE... > touches.tsv`

use firmware_core::avoidance::ObstacleSource;
use host_sim::family;
use host_sim::sim::Simulation;
use rayon::prelude::*;

struct State {
    err: f64,
    sigma: f64,
    q: f32,
    lost: bool,
    hold: bool,
    contact: bool,
    avoiding: bool,
    speed: f64,
    /// This robot's obstacle for the other: (relative placement error, radius, speed, obstacles).
    sees: Option<(f64, f64, f64)>,
    obstacles: usize,
}

fn state(sim: &Simulation, a: usize, b: usize) -> State {
    let ra = &sim.robots[a];
    let body = &sim.world.bodies[a];
    let other = &sim.world.bodies[b];
    let out = ra.last.as_ref();
    let est = out.map(|o| o.estimate);
    let err = est.map_or(f64::NAN, |e| {
        ((e.x as f64 - body.position.x).powi(2) + (e.y as f64 - body.position.y).powi(2)).sqrt()
    });
    let now = firmware_core::time::Instant::from_micros((sim.time() * 1e6).round() as i64);
    let fw = &ra.firmware;
    let id_b = sim.robots[b].last.as_ref().map(|o| o.id);
    let sees = fw
        .obstacles()
        .as_slice()
        .iter()
        .find(|o| matches!(o.source(), ObstacleSource::Teammate(id) if Some(id) == id_b))
        .and_then(|o| {
            let e = est?;
            let centre = o.core_point(firmware_core::geometry::Vec2::new(e.x, e.y));
            let (dx, dy) = ((centre.x - e.x) as f64, (centre.y - e.y) as f64);
            let tx = other.position.x - body.position.x;
            let ty = other.position.y - body.position.y;
            let v = o.velocity();
            let speed = ((v.x * v.x + v.y * v.y) as f64).sqrt();
            Some((
                ((dx - tx).powi(2) + (dy - ty).powi(2)).sqrt(),
                o.size() as f64,
                speed,
            ))
        });
    let (sigma, obstacles) = (fw.position_sigma(now) as f64, fw.obstacles().len());
    State {
        err,
        sigma,
        q: out.map_or(f32::NAN, |o| o.validity),
        lost: out.is_some_and(|o| o.events.lost),
        hold: out.is_some_and(|o| o.hold_still),
        contact: out.is_some_and(|o| o.events.contact),
        avoiding: out.is_some_and(|o| o.events.avoiding),
        speed: body.velocity.norm(),
        sees,
        obstacles,
    }
}

fn fmt(s: &State) -> String {
    let sees = s.sees.map_or("-\t-\t-".to_string(), |(e, r, v)| {
        format!("{e:.2}\t{r:.2}\t{v:.2}")
    });
    format!(
        "{:.2}\t{:.2}\t{:.2}\t{}\t{}\t{}\t{}\t{:.2}\t{}\t{}",
        s.err,
        s.sigma,
        s.q,
        s.lost as u8,
        s.hold as u8,
        s.contact as u8,
        s.avoiding as u8,
        s.speed,
        s.obstacles,
        sees
    )
}

fn main() -> anyhow::Result<()> {
    let args: Vec<u64> = std::env::args()
        .skip(1)
        .map(|a| a.parse().unwrap())
        .collect();
    let (seed, scenes) = (args[0], &args[1..]);
    let lines: Vec<String> = scenes
        .par_iter()
        .map(|&k| k as usize)
        .map(|k| {
            let scene = family::scene(seed, k).unwrap();
            let scenario = host_sim::scenario::Scenario::parse(&scene.toml).unwrap();
            let s = scenario.seed;
            let mut sim = Simulation::new(scenario, s).unwrap();
            sim.record = false;
            let total = (sim.scenario.duration_s / sim.scenario.dt_s).round() as u64;
            let mut pairs: std::collections::HashMap<(usize, usize), (u32, f64)> =
                Default::default();
            let mut out = Vec::new();
            for _ in 0..total {
                if sim.step() {
                    break;
                }
                for &(a, b) in &sim.world.new_contacts.clone() {
                    if b >= host_sim::world::OBSTACLE {
                        continue;
                    }
                    let t = sim.time();
                    let e = pairs.entry((a, b)).or_insert((0, f64::NEG_INFINITY));
                    let (n, last) = *e;
                    *e = (n + 1, t);
                    let (ba, bb) = (&sim.world.bodies[a], &sim.world.bodies[b]);
                    let rel = (ba.velocity - bb.velocity).norm();
                    let (na, nb) = (&sim.robots[a].name, &sim.robots[b].name);
                    let sa = state(&sim, a, b);
                    let sb = state(&sim, b, a);
                    out.push(format!(
                        "{}\t{t:.1}\t{na}\t{nb}\t{n}\t{:.1}\t{rel:.2}\t{}\t{}\t{}",
                        scene.name,
                        t - last,
                        fmt(&sa),
                        fmt(&sb),
                        sim.robots.len(),
                    ));
                }
            }
            out
        })
        .flatten()
        .collect();
    println!(
        "scene\tt\ta\tb\tprev\tsince\trel_v\ta_err\ta_sigma\ta_q\ta_lost\ta_hold\ta_contact\ta_avoid\ta_speed\ta_obs\ta_place_err\ta_r\ta_v\tb_err\tb_sigma\tb_q\tb_lost\tb_hold\tb_contact\tb_avoid\tb_speed\tb_obs\tb_place_err\tb_r\tb_v\tn"
    );
    for l in lines {
        println!("{l}");
    }
    Ok(())
}
