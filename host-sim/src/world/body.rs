//! Robot bodies: kinematics and the physical limits the world enforces, whatever the firmware asks.

use super::geometry::P2;

/// The two bodies of the paper.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum BodyKind {
    /// Differential drive (Pioneer 2DX-like).
    Wheeled,
    /// Legged (Aibo-like): slower, steps sideways.
    Legged,
}

/// What a body can physically do.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodySpec {
    /// Which body.
    pub kind: BodyKind,
    /// Footprint radius, metres.
    pub radius: f64,
    /// Top forward speed, m/s.
    pub max_speed: f64,
    /// Top sideways speed, m/s (0 for wheeled bodies).
    pub max_lateral: f64,
    /// Top turn rate, rad/s.
    pub max_turn_rate: f64,
}

impl BodySpec {
    /// A Pioneer 2DX-like robot: 0.25 m radius, 0.75 m/s, 100°/s.
    pub const PIONEER: Self = Self {
        kind: BodyKind::Wheeled,
        radius: 0.25,
        max_speed: 0.75,
        max_lateral: 0.0,
        max_turn_rate: 1.75,
    };
    /// An Aibo-like robot: 0.15 m radius, 0.2 m/s forward, 0.1 m/s sideways, 60°/s.
    pub const AIBO: Self = Self {
        kind: BodyKind::Legged,
        radius: 0.15,
        max_speed: 0.2,
        max_lateral: 0.1,
        max_turn_rate: 1.05,
    };
}

/// What the firmware commands, in the body frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Actuation {
    /// Forward, m/s.
    pub vx: f64,
    /// Left, m/s (legged only).
    pub vy: f64,
    /// Counter-clockwise, rad/s.
    pub omega: f64,
}

/// A body in the world.
#[derive(Debug, Clone, PartialEq)]
pub struct Body {
    /// What it can do.
    pub spec: BodySpec,
    /// Position.
    pub position: P2,
    /// Heading, radians.
    pub theta: f64,
    /// World-frame velocity over the last step.
    pub velocity: P2,
    /// Dead robots stay where they are, as obstacles.
    pub alive: bool,
    /// Steps in which the firmware asked for more than the body can do (clamped).
    pub limit_violations: u64,
}

/// The motion of one step in the body frame at its start: what a perfect odometer would report.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Increment {
    /// Forward, metres.
    pub dx: f64,
    /// Left, metres.
    pub dy: f64,
    /// Rotation, radians.
    pub dtheta: f64,
}

impl Body {
    /// A body at rest.
    pub fn new(spec: BodySpec, position: P2, theta: f64) -> Self {
        Self {
            spec,
            position,
            theta,
            velocity: P2::default(),
            alive: true,
            limit_violations: 0,
        }
    }

    /// The actuation the body can follow: clamped to its limits (counted when clamped).
    pub fn limit(&mut self, a: Actuation) -> Actuation {
        let finite = |v: f64| if v.is_finite() { v } else { 0.0 };
        let lateral = if self.spec.kind == BodyKind::Legged {
            self.spec.max_lateral
        } else {
            0.0
        };
        let limited = Actuation {
            vx: finite(a.vx).clamp(-self.spec.max_speed, self.spec.max_speed),
            vy: finite(a.vy).clamp(-lateral, lateral),
            omega: finite(a.omega).clamp(-self.spec.max_turn_rate, self.spec.max_turn_rate),
        };
        let tolerance = 1e-6;
        if (limited.vx - a.vx).abs() > tolerance
            || (limited.vy - a.vy).abs() > tolerance
            || (limited.omega - a.omega).abs() > tolerance
        {
            self.limit_violations += 1;
        }
        limited
    }

    /// The increment `a` produces over `dt` (exact for constant body-frame velocity).
    pub fn increment(a: Actuation, dt: f64) -> Increment {
        let dtheta = a.omega * dt;
        // Integrating a constant body-frame velocity while the frame rotates at omega.
        let (s, c) = if dtheta.abs() < 1e-9 {
            (1.0 - dtheta * dtheta / 6.0, -dtheta / 2.0)
        } else {
            (dtheta.sin() / dtheta, (dtheta.cos() - 1.0) / dtheta)
        };
        Increment {
            dx: (a.vx * s + a.vy * c) * dt,
            dy: (a.vy * s - a.vx * c) * dt,
            dtheta,
        }
    }

    /// Where the body would be after `inc`.
    pub fn after(&self, inc: Increment) -> (P2, f64) {
        let (s, c) = self.theta.sin_cos();
        let p = P2::new(
            self.position.x + c * inc.dx - s * inc.dy,
            self.position.y + s * inc.dx + c * inc.dy,
        );
        let mut theta = self.theta + inc.dtheta;
        theta =
            (theta + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
        (p, theta)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_constant_turn_traces_a_circle() {
        let a = Actuation {
            vx: 1.0,
            vy: 0.0,
            omega: 0.5,
        }; // radius 2
        let mut body = Body::new(
            BodySpec {
                max_speed: 5.0,
                ..BodySpec::PIONEER
            },
            P2::default(),
            0.0,
        );
        let quarter = std::f64::consts::FRAC_PI_2 / 0.5;
        let n = 7;
        for _ in 0..n {
            let inc = Body::increment(a, quarter / n as f64);
            (body.position, body.theta) = body.after(inc);
        }
        assert!(
            (body.position.x - 2.0).abs() < 1e-9 && (body.position.y - 2.0).abs() < 1e-9,
            "{:?}",
            body.position
        );
    }

    #[test]
    fn limits_are_enforced_and_counted() {
        let mut body = Body::new(BodySpec::AIBO, P2::default(), 0.0);
        let a = body.limit(Actuation {
            vx: 1.0,
            vy: -1.0,
            omega: f64::NAN,
        });
        assert_eq!(
            a,
            Actuation {
                vx: 0.2,
                vy: -0.1,
                omega: 0.0
            }
        );
        assert_eq!(body.limit_violations, 1);
        let mut wheeled = Body::new(BodySpec::PIONEER, P2::default(), 0.0);
        assert_eq!(
            wheeled
                .limit(Actuation {
                    vx: 0.5,
                    vy: 0.3,
                    omega: 0.0
                })
                .vy,
            0.0,
            "no sideways wheels"
        );
    }
}
