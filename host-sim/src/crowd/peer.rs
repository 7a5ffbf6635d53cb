//! The crowd benchmark's peer: ORCA (van den Berg et al., RVO2's algorithm) through the
//! `dodgy_2d` crate, a Rust port of RVO2, on the same course as hetform.
//!
//! Agents are holonomic discs that take the velocity ORCA gives them at once (no acceleration
//! limit, no physics: they may overlap, and the [`Recorder`](super::measure::Recorder) counts it).
//! Each has its body's radius and top speed, and chooses a velocity once per control period of
//! the scene (hetform's time step). Its preferred velocity heads for the goal at the top speed,
//! no faster than reaches the goal in one step, plus RVO2's symmetry-breaking perturbation (its
//! `Blocks` example): a random vector of length up to 10⁻⁴ of the preferred speed.
//!
//! ORCA's own parameters come from RVO2's `Circle` example, made dimensionless by the agent's
//! radius r and top speed v: neighbours within 15/1.5 = 10 r, at most 10 of them, a time horizon
//! (agents and obstacles) of 10 s at 2 units/s for radius 1.5, that is v·τ = 13.3 r. Static
//! obstacles are polygons: a disc becomes the 16-gon around it, a wall a 2 cm thick rectangle.

use std::borrow::Cow;

use dodgy_2d::{Agent, AvoidanceOptions, Obstacle as OrcaObstacle, Vec2};
use rayon::prelude::*;

use super::measure::Course;
use crate::world::World;
use crate::world::body::{Body, BodyKind, BodySpec};
use crate::world::geometry::{Obstacle, P2};
use crate::world::noise::Noise;

/// ORCA's parameters relative to an agent's radius r and top speed v (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OrcaParams {
    /// Neighbours are considered within this many radii.
    pub neighbour_radii: f32,
    /// At most this many neighbours, the nearest.
    pub max_neighbours: usize,
    /// v·τ in radii: the time horizon τ for agents and obstacles.
    pub horizon_radii: f32,
    /// The largest perturbation of the preferred velocity, as a share of the preferred speed.
    pub perturbation: f32,
}

impl OrcaParams {
    /// RVO2's `Circle` example: `setAgentDefaults(15, 10, 10, 10, 1.5, 2)` (neighbour distance,
    /// neighbours, time horizons, radius, top speed), and `Blocks`'s perturbation of 10⁻⁴ at a
    /// preferred speed of 1.
    pub const RVO2_CIRCLE: Self = Self {
        neighbour_radii: 15.0 / 1.5,
        max_neighbours: 10,
        horizon_radii: 2.0 * 10.0 / 1.5,
        perturbation: 1.0e-4,
    };
}

/// Sides of the polygon that stands for a disc obstacle.
const DISC_SIDES: usize = 16;
/// Thickness of the rectangle that stands for a wall, metres.
const WALL_THICKNESS_M: f64 = 0.02;

/// A static obstacle as ORCA's polygon (vertices counter-clockwise: the inside is solid).
fn polygon(o: &Obstacle) -> OrcaObstacle {
    let v = |p: P2| Vec2::new(p.x as f32, p.y as f32);
    let vertices = match *o {
        Obstacle::Circle { centre, radius } => {
            // The polygon's sides touch the disc: it holds the disc whole.
            let outer = radius / (std::f64::consts::PI / DISC_SIDES as f64).cos();
            (0..DISC_SIDES)
                .map(|k| {
                    let a = k as f64 * std::f64::consts::TAU / DISC_SIDES as f64;
                    v(P2::new(
                        centre.x + outer * a.cos(),
                        centre.y + outer * a.sin(),
                    ))
                })
                .collect()
        }
        Obstacle::Wall { a, b } => {
            let d = (b - a).scale(1.0 / a.dist(b).max(1e-9));
            let n = P2::new(-d.y, d.x).scale(WALL_THICKNESS_M / 2.0);
            vec![v(a - n), v(b - n), v(b + n), v(a + n)]
        }
    };
    OrcaObstacle::Closed { vertices }
}

/// The peer's run: agents, their goals, and a world of bodies that mirrors them for measuring.
#[derive(Debug)]
pub struct Peer {
    agents: Vec<Agent>,
    goals: Vec<Vec2>,
    max_speed: Vec<f32>,
    obstacles: Vec<OrcaObstacle>,
    params: OrcaParams,
    dt: f32,
    noise: Noise,
    world: World,
    steps: u64,
}

impl Peer {
    /// The course's agents at rest at their starts; velocities chosen every `dt` seconds.
    pub fn new(course: &Course, dt: f64, seed: u64, params: OrcaParams) -> Self {
        let v = |p: P2| Vec2::new(p.x as f32, p.y as f32);
        let agents = course
            .start
            .iter()
            .zip(&course.radius)
            .map(|(&p, &r)| Agent {
                position: v(p),
                velocity: Vec2::ZERO,
                radius: r as f32,
                avoidance_responsibility: 1.0,
            })
            .collect();
        let bodies = course
            .start
            .iter()
            .zip(course.radius.iter().zip(&course.max_speed))
            .map(|(&p, (&radius, &max_speed))| {
                let spec = BodySpec {
                    kind: BodyKind::Legged,
                    radius,
                    max_speed,
                    max_lateral: max_speed,
                    max_turn_rate: f64::INFINITY,
                };
                Body::new(spec, p, 0.0)
            })
            .collect();
        Self {
            agents,
            goals: course.goal.iter().map(|&g| v(g)).collect(),
            max_speed: course.max_speed.iter().map(|&s| s as f32).collect(),
            obstacles: course.obstacles.iter().map(polygon).collect(),
            params,
            dt: dt as f32,
            // A stream of its own: no robot of the simulator has this index.
            noise: Noise::new(seed, usize::MAX >> 4, 0),
            world: World::new(bodies, course.obstacles.clone(), Vec::new()),
            steps: 0,
        }
    }

    /// Simulated time, seconds.
    pub fn time(&self) -> f64 {
        self.steps as f64 * self.dt as f64
    }

    /// The agents as bodies of a world, for the recorder.
    pub fn world(&self) -> &World {
        &self.world
    }

    /// One time step: every agent's new velocity from the others' current ones, then every
    /// agent moves.
    pub fn step(&mut self) {
        let dt = self.dt;
        let prm = self.params;
        // Preferred velocities with the perturbation, drawn in agent order (deterministic).
        let preferred: Vec<Vec2> = (0..self.agents.len())
            .map(|i| {
                let to_goal = self.goals[i] - self.agents[i].position;
                let distance = to_goal.length();
                let speed = self.max_speed[i].min(distance / dt);
                let v = to_goal.normalize_or_zero() * speed;
                let angle = self.noise.uniform() as f32 * std::f32::consts::TAU;
                let length = self.noise.uniform() as f32 * prm.perturbation * self.max_speed[i];
                v + Vec2::new(angle.cos(), angle.sin()) * length
            })
            .collect();
        let agents = &self.agents;
        let obstacles: Vec<Cow<'_, OrcaObstacle>> =
            self.obstacles.iter().map(Cow::Borrowed).collect();
        let max_speed = &self.max_speed;
        let velocities: Vec<Vec2> = (0..agents.len())
            .into_par_iter()
            .map(|i| {
                let me = &agents[i];
                let reach = prm.neighbour_radii * me.radius;
                let mut near: Vec<(f32, usize)> = agents
                    .iter()
                    .enumerate()
                    .filter(|&(j, _)| j != i)
                    .map(|(j, a)| (a.position.distance_squared(me.position), j))
                    .filter(|&(d2, _)| d2 < reach * reach)
                    .collect();
                near.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
                near.truncate(prm.max_neighbours);
                let neighbours: Vec<Cow<'_, Agent>> = near
                    .iter()
                    .map(|&(_, j)| Cow::Borrowed(&agents[j]))
                    .collect();
                let horizon = prm.horizon_radii * me.radius / max_speed[i].max(1e-6);
                me.compute_avoiding_velocity(
                    &neighbours,
                    &obstacles,
                    preferred[i],
                    max_speed[i],
                    dt,
                    &AvoidanceOptions {
                        obstacle_margin: me.radius,
                        time_horizon: horizon,
                        obstacle_time_horizon: horizon,
                    },
                )
            })
            .collect();
        for ((agent, v), body) in self
            .agents
            .iter_mut()
            .zip(velocities)
            .zip(&mut self.world.bodies)
        {
            agent.velocity = v;
            agent.position += v * dt;
            let p = P2::new(agent.position.x as f64, agent.position.y as f64);
            body.velocity = (p - body.position).scale(1.0 / dt as f64);
            body.position = p;
        }
        self.world.reindex();
        self.steps += 1;
    }
}
