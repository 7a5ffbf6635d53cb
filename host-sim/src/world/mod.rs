//! The simulated world: bodies with their kinematics and limits, static obstacles, collisions,
//! sensors and the radio channel. A spatial grid keeps a step about linear in the robots.

pub mod body;
pub mod geometry;
pub mod grid;
pub mod noise;
pub mod radio;
pub mod sensors;

use std::collections::HashSet;

use body::{Actuation, Body, Increment};
use geometry::{Obstacle, P2};
use grid::Grid;

/// Everything physical.
#[derive(Debug, Clone)]
pub struct World {
    /// The robots' bodies, by world index.
    pub bodies: Vec<Body>,
    /// Static obstacles.
    pub obstacles: Vec<Obstacle>,
    /// Static landmarks: (map id, position).
    pub landmarks: Vec<(u8, P2)>,
    /// Collisions so far: each new contact between two bodies, or a body and an obstacle, counts
    /// once (see [`CONTACT_HYSTERESIS_S`]).
    pub collisions: u64,
    /// Pairs in contact, with the time they last touched: a pair that parts and touches again
    /// within [`CONTACT_HYSTERESIS_S`] is the same collision (a body pressing on another flickers).
    contacts: std::collections::HashMap<(usize, usize), f64>,
    time: f64,
    /// The contacts that began in the last step: (body, body) or (body, `OBSTACLE` + k).
    pub new_contacts: Vec<(usize, usize)>,
    grid: Grid,
    /// Landmarks bucketed like the robots (they never move).
    landmark_grid: Grid,
    /// The largest body radius, for neighbour queries (bodies keep their specs for the run).
    max_body_radius: f64,
}

/// Parting and touching again within this long is one collision, seconds.
pub const CONTACT_HYSTERESIS_S: f64 = 1.0;

/// Contact pairs use this index for "an obstacle", offset by the obstacle's index.
pub const OBSTACLE: usize = usize::MAX / 2;

impl World {
    /// A world of these bodies and obstacles.
    pub fn new(bodies: Vec<Body>, obstacles: Vec<Obstacle>, landmarks: Vec<(u8, P2)>) -> Self {
        let mut world = Self {
            bodies,
            obstacles,
            landmarks,
            collisions: 0,
            contacts: std::collections::HashMap::new(),
            time: 0.0,
            new_contacts: Vec::new(),
            grid: Grid::new(4.0),
            landmark_grid: Grid::new(4.0),
            max_body_radius: 0.0,
        };
        world.max_body_radius = world
            .bodies
            .iter()
            .map(|b| b.spec.radius)
            .fold(0.0, f64::max);
        let landmarks = &world.landmarks;
        world
            .landmark_grid
            .rebuild(landmarks.len(), |k| landmarks[k].1);
        world.reindex();
        world
    }

    /// Rebuilds the spatial grid from the bodies' positions.
    pub fn reindex(&mut self) {
        let bodies = &self.bodies;
        self.grid.rebuild(bodies.len(), |i| bodies[i].position);
    }

    /// Moves every live body by its actuation for `dt` seconds, within its limits. A body that
    /// would overlap an obstacle or another body stays where it is (and the contact is counted
    /// once when it starts). Returns each body's true increment (zero when blocked or dead).
    pub fn step(&mut self, actuations: &[Actuation], dt: f64) -> Vec<Increment> {
        let mut increments = vec![Increment::default(); self.bodies.len()];
        debug_assert!(
            self.bodies
                .iter()
                .all(|b| b.spec.radius <= self.max_body_radius),
            "a body grew after World::new: max_body_radius is stale"
        );
        let reach = 2.0 * self.max_body_radius
            + 2.0
                * dt
                * self
                    .bodies
                    .iter()
                    .map(|b| b.spec.max_speed)
                    .fold(0.0, f64::max);
        let mut touching: HashSet<(usize, usize)> = HashSet::new();
        #[allow(clippy::needless_range_loop)] // each body reads the others' positions
        for i in 0..self.bodies.len() {
            if !self.bodies[i].alive {
                self.bodies[i].velocity = P2::default();
                continue;
            }
            let a = self.bodies[i].limit(actuations.get(i).copied().unwrap_or_default());
            let inc = Body::increment(a, dt);
            let (p, theta) = self.bodies[i].after(inc);
            let r = self.bodies[i].spec.radius;
            let mut blocked = false;
            for (k, o) in self.obstacles.iter().enumerate() {
                if o.distance(p) < r {
                    touching.insert((i, OBSTACLE + k));
                    // Moving away from an obstacle one already touches is allowed.
                    blocked |= o.distance(p) < o.distance(self.bodies[i].position);
                }
            }
            let me = self.bodies[i].position;
            let bodies = &self.bodies;
            self.grid.near(me, reach, |j| {
                if j == i {
                    return;
                }
                let other = &bodies[j];
                let gap = p.dist(other.position) - r - other.spec.radius;
                if gap < 0.0 {
                    touching.insert((i.min(j), i.max(j)));
                    blocked |= p.dist(other.position) < me.dist(other.position);
                }
            });
            let body = &mut self.bodies[i];
            if blocked {
                body.velocity = P2::default();
                body.theta = theta; // turning in place is never blocked
                increments[i] = Increment {
                    dtheta: inc.dtheta,
                    ..Default::default()
                };
            } else {
                body.velocity = (p - body.position).scale(1.0 / dt);
                body.position = p;
                body.theta = theta;
                increments[i] = inc;
            }
        }
        self.time += dt;
        let now = self.time;
        let mut new: Vec<(usize, usize)> = touching
            .iter()
            .filter(|pair| {
                self.contacts
                    .get(pair)
                    .is_none_or(|&last| now - last > CONTACT_HYSTERESIS_S + dt)
            })
            .copied()
            .collect();
        new.sort_unstable();
        self.collisions += new.len() as u64;
        self.new_contacts = new;
        for pair in touching {
            self.contacts.insert(pair, now);
        }
        self.contacts
            .retain(|_, last| now - *last <= CONTACT_HYSTERESIS_S + dt);
        self.reindex();
        increments
    }

    /// The smallest gap between any two live bodies, and between any body and an obstacle.
    pub fn clearances(&self) -> (f64, f64) {
        let mut robot_gap = f64::INFINITY;
        let mut obstacle_gap = f64::INFINITY;
        for (i, b) in self.bodies.iter().enumerate() {
            for o in &self.obstacles {
                obstacle_gap = obstacle_gap.min(o.distance(b.position) - b.spec.radius);
            }
            self.grid.near(b.position, 3.0, |j| {
                if j > i {
                    let o = &self.bodies[j];
                    robot_gap =
                        robot_gap.min(b.position.dist(o.position) - b.spec.radius - o.spec.radius);
                }
            });
        }
        (robot_gap, obstacle_gap)
    }
}

#[cfg(test)]
mod tests {
    use super::body::BodySpec;
    use super::*;

    #[test]
    fn bodies_stop_at_obstacles_and_each_other_and_collisions_count_once() {
        let bodies = vec![
            Body::new(BodySpec::PIONEER, P2::new(0.0, 0.0), 0.0),
            Body::new(BodySpec::PIONEER, P2::new(3.0, 0.0), std::f64::consts::PI),
        ];
        let wall = Obstacle::Wall {
            a: P2::new(-1.0, -5.0),
            b: P2::new(-1.0, 5.0),
        };
        let mut world = World::new(bodies, vec![wall], vec![]);
        let ahead = Actuation {
            vx: 0.5,
            vy: 0.0,
            omega: 0.0,
        };
        for _ in 0..100 {
            world.step(&[ahead, ahead], 0.1);
        }
        let gap = world.bodies[1].position.x - world.bodies[0].position.x - 0.5;
        assert!((-0.05..0.1).contains(&gap), "they meet and stop: gap {gap}");
        assert_eq!(world.collisions, 1, "one contact, counted once");
        // Both reverse: one drives into the wall.
        let back = Actuation {
            vx: -0.5,
            vy: 0.0,
            omega: 0.0,
        };
        for _ in 0..100 {
            world.step(&[back, back], 0.1);
        }
        assert!(
            world.bodies[0].position.x >= -1.0 + 0.25 - 0.06,
            "stopped by the wall"
        );
        assert_eq!(world.collisions, 2);
    }
}
