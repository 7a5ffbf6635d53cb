//! The search of a lost robot with nowhere to go: a square spiral of look-round stations.
//!
//! A lost robot goes back to where it last saw a landmark or a teammate (see [`super::lost`]).
//! One that never saw anything, or is back there and still sees nothing, searches. It cannot
//! plan in the world frame (its belief is what is lost), so the search lives in a frame of its
//! own, dead-reckoned from odometry alone from where the search began: over one search the
//! odometry's drift is small next to the spacing.
//!
//! **The pattern.** Stations lie on a square lattice of spacing s, visited along a square spiral
//! (legs of 1, 1, 2, 2, 3, 3, … lattice steps, each turning left). At each station the robot
//! turns a full circle, so it sees everything within its camera's range R of the station
//! (whatever its field of view). With s = R, every point of the lattice's cells is within
//! s/√2 of a station, and a station counts as reached within s/4 of it, so every point of the
//! plane swept so far was within (1/√2 + 1/4)·s < R of a place where the robot looked round:
//! nothing in range of the spiral is missed, occlusion aside.
//!
//! **Bounded.** A station the robot cannot reach (an obstacle on it, or a stall on the way) is
//! given up after 2·s of travel toward it: the robot looks round where it is and goes on to the
//! next. So every station costs at most 2·s of driving and one turn, and the spiral goes on
//! growing until the robot is found.

use crate::geometry::{Pose, Vec2, norm};
use crate::sensors::OdometryDelta;
use core::f32::consts::TAU;

/// A station counts as reached within this share of the spacing (see the module doc).
const REACHED_SHARE: f32 = 0.25;
/// A station is given up after this many spacings of travel toward it.
const GIVE_UP_SPACINGS: f32 = 2.0;

/// What the search asks of the robot this step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum SearchAim {
    /// Turn in place (at the body's limit), looking round.
    LookRound,
    /// Drive to this point, given in the robot's own frame (x forward, y left), metres.
    Drive(Vec2),
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Phase {
    /// Turning at a station: how far it has turned so far, radians.
    LookRound { turned: f32 },
    /// On the way to the station: how far it has driven toward it, metres.
    Drive { travelled: f32 },
}

/// One search: the dead-reckoned pose, the station aimed at and where the spiral is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Search {
    /// The robot in the search's frame (the pose where the search began is the origin).
    pose: Pose,
    /// The station aimed at, in the search's frame, in lattice steps.
    station: (i16, i16),
    /// The spiral's leg (0-based): 1 + leg/2 steps long, heading leg·90° left of the start.
    leg: u16,
    /// Steps taken along the leg.
    step: u16,
    phase: Phase,
}

impl Search {
    /// A search that begins here: first it looks round.
    pub fn new() -> Self {
        Self {
            pose: Pose::new(0.0, 0.0, 0.0),
            station: (0, 0),
            leg: 0,
            step: 0,
            phase: Phase::LookRound { turned: 0.0 },
        }
    }

    /// Moves the dead-reckoned pose by one step's odometry (non-finite odometry is ignored).
    pub fn advance(&mut self, odometry: &OdometryDelta) {
        if !odometry.is_finite() {
            return;
        }
        let (s, c) = crate::fastmath::sin_cos(self.pose.theta);
        self.pose = Pose::new(
            self.pose.x + c * odometry.dx - s * odometry.dy,
            self.pose.y + s * odometry.dx + c * odometry.dy,
            crate::fastmath::wrap(self.pose.theta + odometry.dtheta),
        );
        match &mut self.phase {
            Phase::LookRound { turned } => *turned += libm::fabsf(odometry.dtheta),
            Phase::Drive { travelled } => *travelled += norm(Vec2::new(odometry.dx, odometry.dy)),
        }
    }

    /// What to do now, with stations `spacing` metres apart (the camera's range).
    pub fn aim(&mut self, spacing: f32) -> SearchAim {
        let spacing = if spacing.is_finite() && spacing > 0.0 {
            spacing
        } else {
            return SearchAim::LookRound; // a camera that sees nothing: nothing to search with
        };
        if let Phase::LookRound { turned } = self.phase {
            if turned < TAU {
                return SearchAim::LookRound;
            }
            self.next_station();
            self.phase = Phase::Drive { travelled: 0.0 };
        }
        let station = Vec2::new(
            f32::from(self.station.0) * spacing,
            f32::from(self.station.1) * spacing,
        );
        let to = station - self.pose.position();
        let travelled = match self.phase {
            Phase::Drive { travelled } => travelled,
            Phase::LookRound { .. } => 0.0,
        };
        if norm(to) <= REACHED_SHARE * spacing || travelled >= GIVE_UP_SPACINGS * spacing {
            self.phase = Phase::LookRound { turned: 0.0 };
            return SearchAim::LookRound;
        }
        let (s, c) = crate::fastmath::sin_cos(self.pose.theta);
        SearchAim::Drive(Vec2::new(c * to.x + s * to.y, -s * to.x + c * to.y))
    }

    /// One lattice step along the spiral.
    fn next_station(&mut self) {
        let (dx, dy) = match self.leg % 4 {
            0 => (1, 0),
            1 => (0, 1),
            2 => (-1, 0),
            _ => (0, -1),
        };
        self.station = (
            self.station.0.saturating_add(dx),
            self.station.1.saturating_add(dy),
        );
        self.step += 1;
        // Leg k is 1 + k/2 steps long.
        if self.step > self.leg / 2 {
            self.step = 0;
            self.leg = self.leg.saturating_add(1);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn turn(search: &mut Search, rad: f32) {
        let n = 64;
        for _ in 0..n {
            search.advance(&OdometryDelta {
                dx: 0.0,
                dy: 0.0,
                dtheta: rad / n as f32,
            });
        }
    }

    /// Drives straight to the aim in small steps (turning onto it first) until it looks round.
    fn drive(search: &mut Search, spacing: f32) -> usize {
        let mut steps = 0;
        while let SearchAim::Drive(to) = search.aim(spacing) {
            let heading = libm::atan2f(to.y, to.x);
            let step = norm(to).min(0.05);
            search.advance(&OdometryDelta {
                dx: 0.0,
                dy: 0.0,
                dtheta: heading,
            });
            search.advance(&OdometryDelta {
                dx: step,
                dy: 0.0,
                dtheta: 0.0,
            });
            steps += 1;
            assert!(steps < 10_000, "never reached");
        }
        steps
    }

    /// The look-round points of a search driven ideally, with stations `spacing` apart.
    fn stations(n: usize, spacing: f32) -> Vec<Vec2> {
        let mut search = Search::new();
        let mut points = Vec::new();
        for _ in 0..n {
            assert_eq!(search.aim(spacing), SearchAim::LookRound);
            points.push(search.pose.position());
            turn(&mut search, TAU + 0.01);
            drive(&mut search, spacing);
        }
        points
    }

    #[test]
    fn the_stations_walk_a_square_spiral() {
        let p = stations(9, 1.0);
        let want = [
            (0, 0),
            (1, 0),
            (1, 1),
            (0, 1),
            (-1, 1),
            (-1, 0),
            (-1, -1),
            (0, -1),
            (1, -1),
        ];
        for (got, (x, y)) in p.iter().zip(want) {
            let d = norm(*got - Vec2::new(x as f32, y as f32));
            assert!(d <= REACHED_SHARE + 1e-3, "{got:?} vs ({x}, {y})");
        }
    }

    #[test]
    fn every_point_swept_is_within_the_spacing_of_a_look_round() {
        // After the first (2k+1)² stations the square of half-side k·s is covered; check a
        // grid of points in it, for several spacings and start headings.
        for spacing in [0.7f32, 2.0, 8.0] {
            let k = 3;
            let points = stations((2 * k + 1) * (2 * k + 1), spacing);
            let half = k as f32 * spacing;
            let n = 40;
            for i in 0..=n {
                for j in 0..=n {
                    let q = Vec2::new(
                        -half + 2.0 * half * i as f32 / n as f32,
                        -half + 2.0 * half * j as f32 / n as f32,
                    );
                    let nearest = points
                        .iter()
                        .map(|p| norm(*p - q))
                        .fold(f32::INFINITY, f32::min);
                    assert!(nearest < spacing, "{q:?}: {nearest} (s = {spacing})");
                }
            }
        }
    }

    #[test]
    fn a_station_it_cannot_reach_is_given_up_after_twice_the_spacing() {
        let mut search = Search::new();
        turn(&mut search, TAU + 0.01);
        let SearchAim::Drive(_) = search.aim(1.0) else {
            panic!("should drive to the first station");
        };
        // Pushed sideways, never nearer: it gives up once it has driven 2 s.
        let mut driven = 0.0;
        while let SearchAim::Drive(_) = search.aim(1.0) {
            search.advance(&OdometryDelta {
                dx: 0.0,
                dy: 0.1,
                dtheta: 0.0,
            });
            driven += 0.1;
            assert!(driven < 2.5, "never gave up");
        }
        assert!(driven >= 2.0 - 1e-3, "{driven}");
    }

    #[test]
    fn the_aim_is_in_the_robots_own_frame() {
        let mut search = Search::new();
        // Facing left (+y of the search frame) when it starts to drive to (1, 0).
        turn(&mut search, TAU + core::f32::consts::FRAC_PI_2);
        let SearchAim::Drive(to) = search.aim(1.0) else {
            panic!("should drive");
        };
        // The station is on its right.
        assert!(norm(to - Vec2::new(0.0, -1.0)) < 1e-3, "{to:?}");
    }

    #[test]
    fn bad_odometry_and_spacing_are_refused() {
        let mut search = Search::new();
        search.advance(&OdometryDelta {
            dx: f32::NAN,
            dy: 0.0,
            dtheta: 0.0,
        });
        assert_eq!(search.pose, Pose::new(0.0, 0.0, 0.0));
        for bad in [0.0, -1.0, f32::NAN, f32::INFINITY] {
            assert_eq!(search.aim(bad), SearchAim::LookRound);
        }
    }
}
