//! Obstacles of the simulated world and the geometric queries the sensors and collisions need.
//! The world computes in f64: it is the ground truth the f32 firmware is measured against.

/// An angle wrapped into [-π, π): the host's one angle wrap.
pub fn wrap(a: f64) -> f64 {
    (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
}

/// A point or vector in the world, metres.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct P2 {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
}

impl P2 {
    /// A point.
    pub const fn new(x: f64, y: f64) -> Self {
        Self { x, y }
    }
    /// Scaled.
    pub fn scale(self, k: f64) -> P2 {
        P2::new(self.x * k, self.y * k)
    }
    /// Dot product.
    pub fn dot(self, o: P2) -> f64 {
        self.x * o.x + self.y * o.y
    }
    /// Length (`hypot` guards against overflow the world never reaches, and is several times
    /// slower).
    pub fn norm(self) -> f64 {
        (self.x * self.x + self.y * self.y).sqrt()
    }
    /// Distance.
    pub fn dist(self, o: P2) -> f64 {
        (self - o).norm()
    }
}

impl std::ops::Sub for P2 {
    type Output = P2;
    fn sub(self, o: P2) -> P2 {
        P2::new(self.x - o.x, self.y - o.y)
    }
}

impl std::ops::Add for P2 {
    type Output = P2;
    fn add(self, o: P2) -> P2 {
        P2::new(self.x + o.x, self.y + o.y)
    }
}

/// A static obstacle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Obstacle {
    /// A disc (a pillar, a box, a bin).
    Circle {
        /// Centre.
        centre: P2,
        /// Radius, metres.
        radius: f64,
    },
    /// A wall: a segment of zero thickness.
    Wall {
        /// One end.
        a: P2,
        /// The other end.
        b: P2,
    },
}

impl Obstacle {
    /// The point of the obstacle's surface nearest `p` (a circle's centre for `p` at it).
    pub fn closest_point(&self, p: P2) -> P2 {
        match *self {
            Obstacle::Circle { centre, radius } => {
                let d = p.dist(centre);
                if d < 1e-12 {
                    centre
                } else {
                    centre + (p - centre).scale(radius / d)
                }
            }
            Obstacle::Wall { a, b } => closest_on_segment(a, b, p),
        }
    }

    /// Distance from `p` to the obstacle's surface (negative inside a circle).
    pub fn distance(&self, p: P2) -> f64 {
        match *self {
            Obstacle::Circle { centre, radius } => p.dist(centre) - radius,
            Obstacle::Wall { a, b } => p.dist(closest_on_segment(a, b, p)),
        }
    }

    /// Where a ray from `origin` along the unit vector `dir` first meets the obstacle, as the
    /// distance along the ray, if it does.
    pub fn ray_hit(&self, origin: P2, dir: P2) -> Option<f64> {
        match *self {
            Obstacle::Circle { centre, radius } => ray_circle(origin, dir, centre, radius),
            Obstacle::Wall { a, b } => ray_segment(origin, dir, a, b),
        }
    }

    /// The obstacle's bounding box: (min, max).
    pub fn bounds(&self) -> (P2, P2) {
        match *self {
            Obstacle::Circle { centre, radius } => (
                P2::new(centre.x - radius, centre.y - radius),
                P2::new(centre.x + radius, centre.y + radius),
            ),
            Obstacle::Wall { a, b } => (
                P2::new(a.x.min(b.x), a.y.min(b.y)),
                P2::new(a.x.max(b.x), a.y.max(b.y)),
            ),
        }
    }
}

/// The point of segment ab closest to p.
pub fn closest_on_segment(a: P2, b: P2, p: P2) -> P2 {
    let ab = b - a;
    let len2 = ab.dot(ab);
    if len2 == 0.0 {
        return a;
    }
    let t = ((p - a).dot(ab) / len2).clamp(0.0, 1.0);
    a + ab.scale(t)
}

/// First non-negative distance along the ray at which it enters the circle (0 if it starts inside).
pub fn ray_circle(origin: P2, dir: P2, centre: P2, radius: f64) -> Option<f64> {
    let oc = origin - centre;
    let b = oc.dot(dir);
    let c = oc.dot(oc) - radius * radius;
    if c <= 0.0 {
        return Some(0.0);
    }
    let disc = b * b - c;
    if disc < 0.0 {
        return None;
    }
    let t = -b - disc.sqrt();
    (t >= 0.0).then_some(t)
}

/// Distance along the ray to the segment ab, if the ray crosses it.
pub fn ray_segment(origin: P2, dir: P2, a: P2, b: P2) -> Option<f64> {
    let e = b - a;
    let denom = dir.x * e.y - dir.y * e.x;
    if denom.abs() < 1e-12 {
        return None; // parallel
    }
    let ao = a - origin;
    let t = (ao.x * e.y - ao.y * e.x) / denom;
    let u = (ao.x * dir.y - ao.y * dir.x) / denom;
    (t >= 0.0 && (0.0..=1.0).contains(&u)).then_some(t)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rays_hit_what_they_should() {
        let o = P2::new(0.0, 0.0);
        let east = P2::new(1.0, 0.0);
        assert!((ray_circle(o, east, P2::new(5.0, 0.0), 1.0).unwrap() - 4.0).abs() < 1e-12);
        assert_eq!(ray_circle(o, east, P2::new(5.0, 2.0), 1.0), None);
        assert_eq!(ray_circle(o, east, P2::new(-5.0, 0.0), 1.0), None, "behind");
        let wall = Obstacle::Wall {
            a: P2::new(3.0, -1.0),
            b: P2::new(3.0, 1.0),
        };
        assert!((wall.ray_hit(o, east).unwrap() - 3.0).abs() < 1e-12);
        assert_eq!(wall.ray_hit(o, P2::new(0.0, 1.0)), None);
        assert!(
            (wall.distance(P2::new(0.0, 5.0)) - 5.0).abs() < 1e-12,
            "nearest end (3, 1)"
        );
    }
}
