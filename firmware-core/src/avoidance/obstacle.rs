//! What the avoidance layer avoids: circles (teammates, posts, scan clusters) and segments (walls,
//! corridor edges), static or moving, validated on entry and kept in static storage.

use crate::avoidance::bounds::{MAX_COORD_M, MAX_SIZE_M, MAX_SPEED_M_S, vec_within};
use crate::config::MAX_OBSTACLES;
use crate::geometry::Vec2;
use crate::geometry::closest_on_segment;
use crate::time::Duration;
use core::fmt;
use protocol::{Heartbeat, RobotId};

/// Default character factor ρ, 1/s. On a cycle of radius r the field runs at ρr; 2/s makes that
/// faster than any cruise speed of the paper's robots for r ≥ 0.4 m, so the cruise speed governs.
/// Give a kind of obstacle a smaller ρ to make robots pass it slowly (the paper's "character",
/// see [`Characters`]).
pub const DEFAULT_RHO: f32 = 2.0;

/// Default convergence factor γ, 1/m². γr² ≈ 1 at the radii of the paper's robots (0.5-1 m): the
/// field meets the cycle at a moderate angle instead of diving at the centre (see `Avoider`).
pub const DEFAULT_GAMMA: f32 = 1.5;

/// Longest extrapolation of a teammate's broadcast position, seconds: beyond it the velocity in an
/// old heartbeat says little about where the teammate is now.
pub const MAX_EXTRAPOLATION_S: f32 = 1.0;

/// Where an obstacle comes from: the key by which the avoider remembers its choice of direction
/// across steps.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ObstacleSource {
    /// Entry `n` of a static map (stable across steps).
    Map(u16),
    /// A teammate, from its broadcasts (stable across steps).
    Teammate(RobotId),
    /// Extracted from a range scan: no identity across scans; the avoider associates it with
    /// what it remembers by position.
    Scan,
}

/// The factors of eq. 5 for one kind of obstacle: character factor ρ (1/s) and convergence
/// factor γ (1/m²).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CycleFactors {
    /// ρ, 1/s.
    pub rho: f32,
    /// γ, 1/m².
    pub gamma: f32,
}

impl CycleFactors {
    /// [`DEFAULT_RHO`] and [`DEFAULT_GAMMA`].
    pub const DEFAULT: Self = Self {
        rho: DEFAULT_RHO,
        gamma: DEFAULT_GAMMA,
    };

    /// Whether 0 < ρ ≤ 1000 and 0 < γ ≤ 10⁶.
    pub fn is_valid(&self) -> bool {
        self.rho > 0.0 && self.rho <= 1.0e3 && self.gamma > 0.0 && self.gamma <= 1.0e6
    }
}

/// The paper's obstacle "characters" (Section 2.3: "different obstacles have their own
/// characters, with ρ matching to characters"): one pair of eq. 5's factors for each kind of
/// obstacle the robot can tell apart, which is where it comes from. Kept per kind rather than in
/// every obstacle: the robot knows no more of an obstacle's character than its source, and the
/// obstacle lists are the largest part of its RAM.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Characters {
    /// Obstacles of the map.
    pub map: CycleFactors,
    /// Teammates, heard or sensed.
    pub teammate: CycleFactors,
    /// What the laser sees that is no teammate.
    pub scan: CycleFactors,
}

impl Characters {
    /// [`CycleFactors::DEFAULT`] for every kind.
    pub const DEFAULT: Self = Self {
        map: CycleFactors::DEFAULT,
        teammate: CycleFactors::DEFAULT,
        scan: CycleFactors::DEFAULT,
    };

    /// The factors of an obstacle from `source`.
    pub fn of(&self, source: ObstacleSource) -> CycleFactors {
        match source {
            ObstacleSource::Map(_) => self.map,
            ObstacleSource::Teammate(_) => self.teammate,
            ObstacleSource::Scan => self.scan,
        }
    }

    /// Whether every kind's factors are valid.
    pub fn is_valid(&self) -> bool {
        self.map.is_valid() && self.teammate.is_valid() && self.scan.is_valid()
    }
}

/// An obstacle's shape, world frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Shape {
    /// A disc.
    Circle {
        /// Centre, metres.
        centre: Vec2,
        /// Radius, metres.
        radius: f32,
    },
    /// A wall or corridor edge: the segment [a, b] thickened by `half_width` on each side.
    Segment {
        /// One end, metres.
        a: Vec2,
        /// The other end, metres.
        b: Vec2,
        /// Half the thickness, metres (0 for a line).
        half_width: f32,
    },
}

/// Why an obstacle could not be built.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ObstacleError {
    /// A coordinate or velocity was NaN or infinite, or beyond ±10 km (±100 m/s).
    NonFinite,
    /// A size (radius, half width) was negative or beyond 1 km, or a circle's radius zero.
    BadSize,
}

impl fmt::Display for ObstacleError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            ObstacleError::NonFinite => {
                "obstacle coordinate or velocity not finite or out of range"
            }
            ObstacleError::BadSize => "obstacle size out of range",
        })
    }
}

impl core::error::Error for ObstacleError {}

/// One obstacle: a shape, a velocity (zero for static ones) and where it comes from (which
/// gives its factors of eq. 5, see [`Characters`]). Every field is validated on construction, so
/// the avoider never meets a NaN.
///
/// Stored as a thickened segment [a, b]: a disc is the segment of zero length (a = b) thickened
/// by its radius, which takes no tag beside the shape (32 bytes an obstacle, not 36, in lists
/// that are most of the robot's RAM). [`Obstacle::shape`] gives the shape back; a segment given
/// with both ends equal is that disc.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Obstacle {
    a: Vec2,
    b: Vec2,
    /// A disc's radius, a segment's half width.
    size: f32,
    velocity: Vec2,
    source: ObstacleSource,
}

fn size_ok(s: f32) -> bool {
    s.is_finite() && (0.0..=MAX_SIZE_M).contains(&s)
}

impl Obstacle {
    /// A static disc.
    ///
    /// # Errors
    /// [`ObstacleError::NonFinite`] for a bad centre, [`ObstacleError::BadSize`] for a radius not
    /// in (0, 1000] m.
    // Built from the map, from scan clusters and from heartbeats: one copy, not one in each.
    #[inline(never)]
    pub fn circle(
        source: ObstacleSource,
        centre: Vec2,
        radius: f32,
    ) -> Result<Self, ObstacleError> {
        if !vec_within(centre, MAX_COORD_M) {
            return Err(ObstacleError::NonFinite);
        }
        if !(size_ok(radius) && radius > 0.0) {
            return Err(ObstacleError::BadSize);
        }
        Ok(Self {
            a: centre,
            b: centre,
            size: radius,
            velocity: Vec2::zeros(),
            source,
        })
    }

    /// A static wall from `a` to `b`, `half_width` thick on each side.
    ///
    /// # Errors
    /// [`ObstacleError::NonFinite`] for a bad end, [`ObstacleError::BadSize`] for a half width not
    /// in [0, 1000] m.
    pub fn segment(
        source: ObstacleSource,
        a: Vec2,
        b: Vec2,
        half_width: f32,
    ) -> Result<Self, ObstacleError> {
        if !(vec_within(a, MAX_COORD_M) && vec_within(b, MAX_COORD_M)) {
            return Err(ObstacleError::NonFinite);
        }
        if !size_ok(half_width) {
            return Err(ObstacleError::BadSize);
        }
        Ok(Self {
            a,
            b,
            size: half_width,
            velocity: Vec2::zeros(),
            source,
        })
    }

    /// A teammate from its latest heartbeat: a disc of `radius` at the broadcast position moved on
    /// by the broadcast velocity for `age` (the time since it was sent, capped at
    /// [`MAX_EXTRAPOLATION_S`]; negative ages count as zero), moving at that velocity.
    ///
    /// # Errors
    /// As [`Obstacle::circle`].
    pub fn from_heartbeat(
        id: RobotId,
        heartbeat: &Heartbeat,
        radius: f32,
        age: Duration,
    ) -> Result<Self, ObstacleError> {
        let velocity = Vec2::new(heartbeat.vx.m_s(), heartbeat.vy.m_s());
        let age_s = age.secs_f32().clamp(0.0, MAX_EXTRAPOLATION_S);
        let centre = Vec2::new(heartbeat.x.m(), heartbeat.y.m()) + velocity * age_s;
        Self::circle(ObstacleSource::Teammate(id), centre, radius)?.with_velocity(velocity)
    }

    /// The same obstacle moved by `offset`, metres.
    ///
    /// # Errors
    /// [`ObstacleError::NonFinite`] if it would leave the coordinates' range.
    pub fn translated(self, offset: Vec2) -> Result<Self, ObstacleError> {
        let (a, b) = (self.a + offset, self.b + offset);
        if !(vec_within(a, MAX_COORD_M) && vec_within(b, MAX_COORD_M)) {
            return Err(ObstacleError::NonFinite);
        }
        Ok(Self { a, b, ..self })
    }

    /// The same obstacle moving at `velocity` (m/s, world frame).
    ///
    /// # Errors
    /// [`ObstacleError::NonFinite`] if not finite or beyond ±100 m/s.
    pub fn with_velocity(self, velocity: Vec2) -> Result<Self, ObstacleError> {
        if !vec_within(velocity, MAX_SPEED_M_S) {
            return Err(ObstacleError::NonFinite);
        }
        Ok(Self { velocity, ..self })
    }

    /// The shape.
    // In the avoider's inner loops (every pair of obstacles): inlined, and the ends compared by
    // coordinate (nalgebra's `==` iterates over the storage and is not inlined at opt-level s).
    #[inline(always)]
    pub fn shape(&self) -> Shape {
        if self.a.x == self.b.x && self.a.y == self.b.y {
            Shape::Circle {
                centre: self.a,
                radius: self.size,
            }
        } else {
            Shape::Segment {
                a: self.a,
                b: self.b,
                half_width: self.size,
            }
        }
    }

    /// The velocity, m/s.
    pub fn velocity(&self) -> Vec2 {
        self.velocity
    }

    /// Where it comes from.
    pub fn source(&self) -> ObstacleSource {
        self.source
    }

    /// Its size beyond its core: a circle's radius, a segment's half width.
    pub fn size(&self) -> f32 {
        self.size
    }

    /// The point of the obstacle's core (a circle's centre, a segment's line) nearest to `p`: the
    /// centre of its limit cycle as seen from `p`. For a segment this is the "moving virtual
    /// circle": it slides along the wall with the robot.
    pub fn core_point(&self, p: Vec2) -> Vec2 {
        match self.shape() {
            Shape::Circle { centre, .. } => centre,
            Shape::Segment { a, b, .. } => closest_on_segment(p, a, b),
        }
    }

    /// The distance from `p` to the obstacle's surface (negative inside).
    pub fn surface_distance(&self, p: Vec2) -> f32 {
        crate::geometry::norm(p - self.core_point(p)) - self.size()
    }
}

/// The obstacles of one control step, in static storage (capacity [`MAX_OBSTACLES`]). The
/// Controller clears and refills it every step: map obstacles in range, scan obstacles, teammates.
#[derive(Debug, Clone, Default)]
pub struct Obstacles {
    items: heapless::Vec<Obstacle, MAX_OBSTACLES>,
}

impl Obstacles {
    /// No obstacles.
    pub const fn new() -> Self {
        Self {
            items: heapless::Vec::new(),
        }
    }

    /// Forgets every obstacle.
    pub fn clear(&mut self) {
        self.items.clear();
    }

    /// Adds one.
    ///
    /// # Errors
    /// Hands the obstacle back when the store is full.
    pub fn push(&mut self, obstacle: Obstacle) -> Result<(), Obstacle> {
        self.items.push(obstacle)
    }

    /// Adds one, replacing the obstacle whose surface is farthest from `p` if the store is full
    /// and the new one is nearer: a full store keeps the nearest obstacles.
    ///
    /// # Errors
    /// Hands back whichever obstacle did not fit (the new one, or the one it replaced).
    pub fn push_nearest(&mut self, obstacle: Obstacle, p: Vec2) -> Result<(), Obstacle> {
        let Err(obstacle) = self.items.push(obstacle) else {
            return Ok(());
        };
        let d_new = obstacle.surface_distance(p);
        let mut worst: Option<(usize, f32)> = None;
        for (i, o) in self.items.iter().enumerate() {
            let d = o.surface_distance(p);
            if worst.is_none_or(|(_, w)| d > w) {
                worst = Some((i, d));
            }
        }
        match worst {
            Some((i, d)) if d > d_new => match self.items.get_mut(i) {
                Some(slot) => Err(core::mem::replace(slot, obstacle)),
                None => Err(obstacle),
            },
            _ => Err(obstacle),
        }
    }

    /// The obstacles.
    pub fn as_slice(&self) -> &[Obstacle] {
        &self.items
    }

    /// The obstacles, to change in place (the tracker gives scan obstacles their velocity).
    pub fn as_mut_slice(&mut self) -> &mut [Obstacle] {
        &mut self.items
    }

    /// How many.
    pub fn len(&self) -> usize {
        self.items.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.items.is_empty()
    }

    /// Keeps only the obstacles for which `keep` is true.
    pub fn retain(&mut self, keep: impl FnMut(&Obstacle) -> bool) {
        self.items.retain(keep);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use protocol::{Body, Coord, Radius, Role, Sigma, Speed, TopSpeed};

    #[test]
    fn validation() {
        let s = ObstacleSource::Scan;
        assert!(Obstacle::circle(s, Vec2::new(f32::NAN, 0.0), 1.0).is_err());
        assert_eq!(
            Obstacle::circle(s, Vec2::zeros(), 0.0),
            Err(ObstacleError::BadSize)
        );
        assert_eq!(
            Obstacle::circle(s, Vec2::new(2.0e4, 0.0), 1.0),
            Err(ObstacleError::NonFinite)
        );
        let o = Obstacle::circle(s, Vec2::zeros(), 1.0).unwrap();
        assert!(o.with_velocity(Vec2::new(0.0, f32::INFINITY)).is_err());
        assert!(Obstacle::segment(s, Vec2::zeros(), Vec2::new(1.0, 0.0), -0.1).is_err());
    }

    #[test]
    fn heartbeat_is_extrapolated() {
        let hb = Heartbeat {
            x: Coord::from_m(1.0).unwrap(),
            y: Coord::from_m(2.0).unwrap(),
            vx: Speed::from_m_s(0.5).unwrap(),
            vy: Speed::from_m_s(0.0).unwrap(),
            role: Role::Independent,
            body: Body::Wheeled,
            radius: Radius::from_m(0.3).unwrap(),
            top_speed: TopSpeed::from_m_s(0.7).unwrap(),
            sigma: Sigma::UNKNOWN,
        };
        let o = Obstacle::from_heartbeat(RobotId(4), &hb, 0.3, Duration::from_millis(400)).unwrap();
        assert_eq!(o.source(), ObstacleSource::Teammate(RobotId(4)));
        let Shape::Circle { centre, radius } = o.shape() else {
            panic!("a circle")
        };
        assert!((centre - Vec2::new(1.2, 2.0)).norm() < 1e-5);
        assert_eq!(radius, 0.3);
        assert_eq!(o.velocity(), Vec2::new(0.5, 0.0));
        // Old news is extrapolated at most one second.
        let o = Obstacle::from_heartbeat(RobotId(4), &hb, 0.3, Duration::from_secs(60)).unwrap();
        assert!((o.core_point(Vec2::zeros()) - Vec2::new(1.5, 2.0)).norm() < 1e-5);
    }

    #[test]
    fn full_store_keeps_the_nearest() {
        let mut obs = Obstacles::new();
        let p = Vec2::zeros();
        for i in 0..MAX_OBSTACLES {
            let o = Obstacle::circle(
                ObstacleSource::Map(i as u16),
                Vec2::new(2.0 + i as f32, 0.0),
                0.5,
            )
            .unwrap();
            obs.push_nearest(o, p).unwrap();
        }
        let near = Obstacle::circle(ObstacleSource::Map(99), Vec2::new(1.0, 0.0), 0.5).unwrap();
        let dropped = obs.push_nearest(near, p).unwrap_err();
        assert_eq!(
            dropped.source(),
            ObstacleSource::Map(MAX_OBSTACLES as u16 - 1)
        );
        let far = Obstacle::circle(ObstacleSource::Map(100), Vec2::new(90.0, 0.0), 0.5).unwrap();
        assert_eq!(obs.push_nearest(far, p).unwrap_err(), far);
        assert_eq!(obs.len(), MAX_OBSTACLES);
    }
}
