//! Where robots start and where they drive to: a `start` of one robot, a random `region`, or a
//! `placement` of many (circle, grid, line, random with a minimum spacing), and their `goal` or
//! `goals`. Placing them refuses overlapping bodies and bodies inside obstacles.

use std::collections::HashMap;
use std::f64::consts::{PI, TAU};

use serde::{Deserialize, Serialize};

use super::validate::COORD_MAX_M;
use super::{FieldError, RobotSpec};
use crate::world::geometry::{Obstacle, P2, wrap};
use crate::world::noise::Noise;

/// Where the robots of one entry start: `placement = { circle = { ... } }` and its kin.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum Placement {
    /// Evenly round a circle, robot k at angle `phase_deg` + k·360°/count, facing the centre.
    Circle {
        /// Centre, metres.
        centre: [f64; 2],
        /// Radius, metres.
        radius: f64,
        /// Angle of the first robot, degrees (counter-clockwise from +x).
        #[serde(default)]
        phase_deg: f64,
    },
    /// Row-major: robot k in column k mod `columns` (along +x) and row k div `columns` (along
    /// +y) from `origin`.
    Grid {
        /// The first robot's position, metres.
        origin: [f64; 2],
        /// Robots a row.
        columns: usize,
        /// Distance between neighbouring robots' centres, metres.
        spacing: f64,
        /// Heading of every robot, degrees.
        #[serde(default)]
        theta_deg: f64,
    },
    /// Evenly along a segment, both ends included (one robot stands at `from`).
    Line {
        /// The first robot's position, metres.
        from: [f64; 2],
        /// The last robot's position, metres.
        to: [f64; 2],
        /// Heading of every robot, degrees.
        #[serde(default)]
        theta_deg: f64,
    },
    /// At random in a rectangle, at least `min_spacing` between any two robots' centres, with
    /// random headings.
    Random(RandomArea),
}

/// A rectangle to draw points in, with a least distance between them.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct RandomArea {
    /// x range, metres.
    pub x: [f64; 2],
    /// y range, metres.
    pub y: [f64; 2],
    /// The least distance between two drawn points (robots' centres), metres; bodies never
    /// overlap whatever it is.
    pub min_spacing: f64,
}

/// Where the robots of one entry drive to in `mode = "goals"`.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum Goals {
    /// Each goal is the robot's start reflected through the placement's centre (a circle's
    /// centre, the middle of a grid's or a random area's rectangle, a line's midpoint).
    Antipodal,
    /// Each goal is the robot's start plus this, metres.
    Offset([f64; 2]),
    /// At random in a rectangle, at least `min_spacing` apart.
    Random(RandomArea),
}

impl Placement {
    /// The centre that antipodal goals reflect through, for `count` robots.
    pub fn centre(&self, count: usize) -> P2 {
        match *self {
            Placement::Circle { centre, .. } => P2::new(centre[0], centre[1]),
            Placement::Grid {
                origin,
                columns,
                spacing,
                ..
            } => {
                let columns = columns.max(1);
                let cols = count.min(columns);
                let rows = count.div_ceil(columns);
                P2::new(
                    origin[0] + spacing * cols.saturating_sub(1) as f64 / 2.0,
                    origin[1] + spacing * rows.saturating_sub(1) as f64 / 2.0,
                )
            }
            Placement::Line { from, to, .. } => {
                P2::new((from[0] + to[0]) / 2.0, (from[1] + to[1]) / 2.0)
            }
            Placement::Random(a) => a.centre(),
        }
    }

    /// Robot `k` of `count`: its position and heading (radians), or None for `random`.
    pub fn fixed(&self, k: usize, count: usize) -> Option<(P2, f64)> {
        match *self {
            Placement::Circle {
                centre,
                radius,
                phase_deg,
            } => {
                let a = phase_deg.to_radians() + TAU * k as f64 / count as f64;
                let p = P2::new(centre[0] + radius * a.cos(), centre[1] + radius * a.sin());
                Some((p, wrap(a + PI)))
            }
            Placement::Grid {
                origin,
                columns,
                spacing,
                theta_deg,
            } => {
                let columns = columns.max(1);
                let (c, r) = (k % columns, k / columns);
                let p = P2::new(
                    origin[0] + spacing * c as f64,
                    origin[1] + spacing * r as f64,
                );
                Some((p, theta_deg.to_radians()))
            }
            Placement::Line {
                from,
                to,
                theta_deg,
            } => {
                let s = if count > 1 {
                    k as f64 / (count - 1) as f64
                } else {
                    0.0
                };
                let p = P2::new(
                    from[0] + s * (to[0] - from[0]),
                    from[1] + s * (to[1] - from[1]),
                );
                Some((p, theta_deg.to_radians()))
            }
            Placement::Random(_) => None,
        }
    }
}

impl RandomArea {
    /// The middle of the rectangle.
    pub fn centre(&self) -> P2 {
        P2::new((self.x[0] + self.x[1]) / 2.0, (self.y[0] + self.y[1]) / 2.0)
    }

    /// An upper bound on how many points at least `spacing` apart the rectangle holds (discs
    /// of radius spacing/2 round each, packed no denser than hexagonally, in the rectangle
    /// grown by spacing/2 on every side), or None when the spacing is 0.
    pub fn capacity(&self, spacing: f64) -> Option<f64> {
        if spacing <= 0.0 {
            return None;
        }
        let w = (self.x[1] - self.x[0]) + spacing;
        let h = (self.y[1] - self.y[0]) + spacing;
        let disc = PI * spacing * spacing / 4.0;
        Some(w * h * (PI / 12f64.sqrt()) / disc)
    }
}

/// Draws tried for one random position before a placement counts as full.
const DRAWS: usize = 10_000;
/// Clearance round a body placed at random in a `region` (bodies and obstacles), metres.
const REGION_CLEARANCE: f64 = 0.1;
/// The cells of the placed bodies' index, metres.
const CELL: f64 = 2.0;

/// Bodies placed so far (starts, or goals), indexed by a coarse grid.
#[derive(Debug, Default)]
struct Layer {
    bodies: Vec<(P2, f64, String)>,
    cells: HashMap<(i64, i64), Vec<usize>>,
}

fn cell(p: P2) -> (i64, i64) {
    ((p.x / CELL).floor() as i64, (p.y / CELL).floor() as i64)
}

impl Layer {
    /// The first placed body within `reach` of `p` that is `too_close(distance, its radius)`.
    fn conflict(&self, p: P2, reach: f64, too_close: impl Fn(f64, f64) -> bool) -> Option<usize> {
        let n = (reach / CELL).ceil() as i64 + 1;
        let (cx, cy) = cell(p);
        (-n..=n)
            .flat_map(|dx| (-n..=n).map(move |dy| (cx + dx, cy + dy)))
            .filter_map(|c| self.cells.get(&c))
            .flatten()
            .copied()
            .filter(|&j| {
                let (q, r, _) = &self.bodies[j];
                too_close(q.dist(p), *r)
            })
            .min()
    }

    fn add(&mut self, p: P2, radius: f64, name: String) {
        self.cells
            .entry(cell(p))
            .or_default()
            .push(self.bodies.len());
        self.bodies.push((p, radius, name));
    }
}

/// One robot, placed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Placed {
    /// Start position.
    pub position: P2,
    /// Start heading, radians.
    pub theta: f64,
    /// Its goal in `mode = "goals"`.
    pub goal: Option<P2>,
}

/// Places robots one after another, refusing overlaps.
#[derive(Debug)]
pub struct Placer<'a> {
    obstacles: &'a [Obstacle],
    largest_radius: f64,
    starts: Layer,
    goals: Layer,
    goal_noise: Noise,
}

impl<'a> Placer<'a> {
    /// A placer among `obstacles`, for bodies of radius at most `largest_radius`; random goals
    /// draw from their own stream of `seed`.
    pub fn new(obstacles: &'a [Obstacle], largest_radius: f64, seed: u64) -> Self {
        Self {
            obstacles,
            largest_radius,
            starts: Layer::default(),
            goals: Layer::default(),
            goal_noise: Noise::new(seed, usize::MAX >> 8, 8),
        }
    }

    /// Robot `k` of entry `entry` (`spec`), named `name`, with body radius `radius`; random
    /// starts draw from `noise`.
    ///
    /// # Errors
    /// Its body would overlap another or an obstacle, or a random placement finds no room; the
    /// error names the entry's field.
    pub fn place(
        &mut self,
        entry: usize,
        spec: &RobotSpec,
        k: usize,
        name: &str,
        radius: f64,
        noise: &mut Noise,
    ) -> Result<Placed, FieldError> {
        let at = |field: &str| format!("robots[{entry}].{field}");
        let (position, theta, field) = if let Some(s) = spec.start {
            (P2::new(s.x, s.y), s.theta_deg.to_radians(), "start")
        } else if let Some(region) = spec.region {
            let area = RandomArea {
                x: region.x,
                y: region.y,
                min_spacing: 0.0,
            };
            let p = self
                .draw(&area, radius, REGION_CLEARANCE, noise, false)
                .ok_or_else(|| FieldError::new(at("region"), self.full(name, spec.count, k)))?;
            (p, noise.range(-PI, PI), "region")
        } else if let Some(placement) = spec.placement {
            match (placement.fixed(k, spec.count), placement) {
                (Some((p, th)), _) => (p, th, "placement"),
                (None, Placement::Random(area)) => {
                    let p = self.draw(&area, radius, 0.0, noise, false).ok_or_else(|| {
                        FieldError::new(at("placement"), self.full(name, spec.count, k))
                    })?;
                    (p, noise.range(-PI, PI), "placement")
                }
                (None, _) => unreachable!("only a random placement has no fixed position"),
            }
        } else {
            return Err(FieldError::new(
                at("name"),
                "give a `start`, a `region` or a `placement`",
            ));
        };
        self.check_free(position, radius, name, &at(field), false)?;
        self.starts.add(position, radius, name.to_string());
        let goal = self.goal(entry, spec, k, position, radius, name)?;
        Ok(Placed {
            position,
            theta,
            goal,
        })
    }

    fn goal(
        &mut self,
        entry: usize,
        spec: &RobotSpec,
        k: usize,
        start: P2,
        radius: f64,
        name: &str,
    ) -> Result<Option<P2>, FieldError> {
        let (goal, field) = match (spec.goal, spec.goals) {
            (Some(g), _) => (P2::new(g.x, g.y), "goal"),
            (None, Some(Goals::Offset([dx, dy]))) => (P2::new(start.x + dx, start.y + dy), "goals"),
            (None, Some(Goals::Antipodal)) => {
                let c = spec
                    .placement
                    .map(|p| p.centre(spec.count))
                    .ok_or_else(|| {
                        FieldError::new(
                            format!("robots[{entry}].goals"),
                            "antipodal goals reflect through a `placement`'s centre: give one",
                        )
                    })?;
                (P2::new(2.0 * c.x - start.x, 2.0 * c.y - start.y), "goals")
            }
            (None, Some(Goals::Random(area))) => {
                let mut noise = std::mem::replace(&mut self.goal_noise, Noise::new(0, 0, 0));
                let p = self.draw(&area, radius, 0.0, &mut noise, true);
                self.goal_noise = noise;
                let p = p.ok_or_else(|| {
                    FieldError::new(
                        format!("robots[{entry}].goals"),
                        format!(
                            "no room for the goal of {name} (robot {} of {}): the area is too \
                             small for its robots at this spacing",
                            k + 1,
                            spec.count
                        ),
                    )
                })?;
                (p, "goals")
            }
            (None, None) => return Ok(None),
        };
        let at = format!("robots[{entry}].{field}");
        self.check_free(goal, radius, name, &at, true)?;
        self.goals.add(goal, radius, name.to_string());
        Ok(Some(goal))
    }

    fn full(&self, name: &str, count: usize, k: usize) -> String {
        format!(
            "no room for {name} (robot {} of {count}) after {DRAWS} random draws: the area is too \
             small for its robots, or full of obstacles",
            k + 1
        )
    }

    /// A random point of `area` where a body of `radius` keeps `clearance` from every placed
    /// body and obstacle, and `area.min_spacing` from every placed centre.
    fn draw(
        &self,
        area: &RandomArea,
        radius: f64,
        clearance: f64,
        noise: &mut Noise,
        goals: bool,
    ) -> Option<P2> {
        let layer = if goals { &self.goals } else { &self.starts };
        let reach = (radius + self.largest_radius + clearance).max(area.min_spacing);
        for _ in 0..DRAWS {
            let p = P2::new(
                noise.range(area.x[0], area.x[1]),
                noise.range(area.y[0], area.y[1]),
            );
            let clear_of_bodies = layer
                .conflict(p, reach, |d, r| {
                    d <= r + radius + clearance || d < area.min_spacing
                })
                .is_none();
            let clear_of_obstacles = self
                .obstacles
                .iter()
                .all(|o| o.distance(p) > radius + clearance);
            if clear_of_bodies && clear_of_obstacles {
                return Some(p);
            }
        }
        None
    }

    /// Refuses a body of `radius` at `p` that overlaps a placed one or an obstacle.
    fn check_free(
        &self,
        p: P2,
        radius: f64,
        name: &str,
        at: &str,
        goals: bool,
    ) -> Result<(), FieldError> {
        let (layer, what) = if goals {
            (&self.goals, "goal")
        } else {
            (&self.starts, "start")
        };
        if !(p.x.abs() <= COORD_MAX_M && p.y.abs() <= COORD_MAX_M) {
            return Err(FieldError::new(
                at,
                format!(
                    "the {what} of {name} at ({:.3}, {:.3}) lies outside the radio's coordinate \
                     range, ±{COORD_MAX_M} m",
                    p.x, p.y
                ),
            ));
        }
        if let Some(j) = layer.conflict(p, radius + self.largest_radius, |d, r| d < r + radius) {
            let (q, _, other) = &layer.bodies[j];
            return Err(FieldError::new(
                at,
                format!(
                    "the {what} of {name} at ({:.3}, {:.3}) overlaps the {what} of {other} at \
                     ({:.3}, {:.3}): their bodies are {:.3} m apart centre to centre, less than \
                     their radii's sum",
                    p.x,
                    p.y,
                    q.x,
                    q.y,
                    p.dist(*q)
                ),
            ));
        }
        if let Some((k, o)) = self
            .obstacles
            .iter()
            .enumerate()
            .find(|(_, o)| o.distance(p) < radius)
        {
            return Err(FieldError::new(
                at,
                format!(
                    "the {what} of {name} at ({:.3}, {:.3}) is inside obstacles[{k}] (its body \
                     of radius {radius} m reaches {:.3} m into it)",
                    p.x,
                    p.y,
                    radius - o.distance(p)
                ),
            ));
        }
        Ok(())
    }
}
