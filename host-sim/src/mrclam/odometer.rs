//! The replay's odometer: the recorded velocity commands integrated exactly, as a HAL would hand
//! them to the filter, and the dead reckoning they give.

use firmware_core::sensors::OdometryDelta;

/// A body-frame motion (dx, dy, dθ): metres, metres, radians.
pub type Motion = (f64, f64, f64);

/// Local motion over `dt` at constant (v, ω): the exact arc, in the frame at its start.
pub fn arc(v: f64, w: f64, dt: f64) -> Motion {
    let th = w * dt;
    if th.abs() < 1e-6 {
        (v * dt, 0.5 * v * dt * th, th)
    } else {
        (v / w * th.sin(), v / w * (1.0 - th.cos()), th)
    }
}

/// Composes `a` then `b` (each a body-frame motion, or `a` a pose).
pub fn compose(a: Motion, b: Motion) -> Motion {
    let (s, c) = a.2.sin_cos();
    (a.0 + c * b.0 - s * b.1, a.1 + s * b.0 + c * b.1, a.2 + b.2)
}

/// A robot's odometer: replays the velocity records exactly (constant v and ω between records,
/// each from its timestamp plus a delay), and accumulates the motion since the last
/// [`Odometer::take`]. It also keeps two dead reckonings of the same motion: one from the start
/// pose, and the oracle's, which the replay restarts from the truth at every sighting the filter
/// uses.
#[derive(Debug, Clone)]
pub struct Odometer<'a> {
    records: &'a [(i64, f64, f64)],
    next: usize,
    v: f64,
    w: f64,
    t: i64,
    pending: Motion,
    /// Dead reckoning from the start pose.
    pub dead_reckoning: Motion,
    /// Dead reckoning from the truth at the last sighting the filter used (see [`Self::restart`]).
    pub oracle: Motion,
    /// Each record takes effect this long after its timestamp, µs.
    delay: i64,
}

impl<'a> Odometer<'a> {
    /// An odometer at `t0`, both dead reckonings at `start`.
    pub fn new(records: &'a [(i64, f64, f64)], t0: i64, start: Motion, delay: i64) -> Self {
        Self {
            records,
            next: 0,
            v: 0.0,
            w: 0.0,
            t: t0,
            pending: (0.0, 0.0, 0.0),
            dead_reckoning: start,
            oracle: start,
            delay,
        }
    }

    /// Integrates the records up to `t`, µs.
    pub fn advance_to(&mut self, t: i64) {
        while self.t < t {
            let next_change = self
                .records
                .get(self.next)
                .map_or(i64::MAX, |r| r.0 + self.delay);
            if next_change <= self.t {
                let r = self.records[self.next];
                self.v = r.1;
                self.w = r.2;
                self.next += 1;
                continue;
            }
            let until = next_change.min(t);
            let step = arc(self.v, self.w, (until - self.t) as f64 * 1e-6);
            self.pending = compose(self.pending, step);
            self.dead_reckoning = compose(self.dead_reckoning, step);
            self.oracle = compose(self.oracle, step);
            self.t = until;
        }
    }

    /// The motion since the last call, as the filter's odometry input.
    pub fn take(&mut self) -> OdometryDelta {
        let (dx, dy, dth) = std::mem::replace(&mut self.pending, (0.0, 0.0, 0.0));
        OdometryDelta {
            dx: dx as f32,
            dy: dy as f32,
            dtheta: dth as f32,
        }
    }

    /// Restarts the oracle's dead reckoning at `pose`.
    pub fn restart(&mut self, pose: Motion) {
        self.oracle = pose;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_odometer_applies_each_record_after_the_delay() {
        // 0.1 m/s from t = 0 to 1 s, then stop; read at 1.1 s.
        let records = [(0, 0.1, 0.0), (1_000_000, 0.0, 0.0)];
        let mut prompt = Odometer::new(&records, 0, (0.0, 0.0, 0.0), 0);
        prompt.advance_to(1_100_000);
        assert!((prompt.take().dx - 0.1).abs() < 1e-6);
        // With 0.2 s of latency the robot has only been moving since 0.2 s, and still is.
        let mut late = Odometer::new(&records, 0, (0.0, 0.0, 0.0), 200_000);
        late.advance_to(1_100_000);
        assert!((late.take().dx - 0.09).abs() < 1e-6);
        late.advance_to(2_000_000);
        assert!((late.take().dx - 0.01).abs() < 1e-6);
    }

    #[test]
    fn an_arc_composed_in_pieces_is_the_whole_arc() {
        let whole = arc(0.2, 0.5, 2.0);
        let half = arc(0.2, 0.5, 1.0);
        let two = compose(half, half);
        assert!((whole.0 - two.0).abs() < 1e-12 && (whole.1 - two.1).abs() < 1e-12);
        assert!((whole.2 - two.2).abs() < 1e-12);
    }
}
