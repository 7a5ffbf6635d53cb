//! What the replay measures: each robot's position error against Vicon at every control tick,
//! over the whole run and over each half, beside two dead reckonings.

use super::odometer::Motion;

/// The spans a replay is scored over.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Span {
    /// From the replay's start to the last odometry record.
    Whole,
    /// The first half of that time: where choices are made.
    FirstHalf,
    /// The second half: held out, where they are reported.
    SecondHalf,
}

impl Span {
    /// Every span, in the order results list them.
    pub const ALL: [Span; 3] = [Span::Whole, Span::FirstHalf, Span::SecondHalf];

    /// The span's name in JSON and tables.
    pub fn name(self) -> &'static str {
        match self {
            Span::Whole => "whole",
            Span::FirstHalf => "first_half",
            Span::SecondHalf => "second_half",
        }
    }
}

/// One robot's figures over one span.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Figures {
    /// Position RMSE of the filter's mean, metres.
    pub rmse_m: f64,
    /// Position RMSE of dead reckoning from the start pose, metres.
    pub dead_reckoning_rmse_m: f64,
    /// Position RMSE of the oracle, metres: dead reckoning restarted from the true pose at every
    /// sighting the filter used, so zero just after each and growing through each gap between
    /// them. What the odometry alone loses in the gaps, were every sighting a perfect fix.
    pub oracle_rmse_m: f64,
    /// Ticks scored.
    pub samples: usize,
}

/// Squared errors summed over one span.
#[derive(Debug, Clone, Copy, Default)]
struct Sums {
    filter: f64,
    dead_reckoning: f64,
    oracle: f64,
    samples: usize,
}

/// A robot's running score: squared errors summed per span.
#[derive(Debug, Clone)]
pub struct Score {
    half_us: i64,
    whole: Sums,
    first: Sums,
    second: Sums,
}

/// Squared position error of `estimate` against `truth`.
fn err2(estimate: (f64, f64), truth: (f64, f64)) -> f64 {
    (estimate.0 - truth.0).powi(2) + (estimate.1 - truth.1).powi(2)
}

impl Score {
    /// A score for a run of `t_end_us`, split at its middle.
    pub fn new(t_end_us: i64) -> Self {
        Self {
            half_us: t_end_us / 2,
            whole: Sums::default(),
            first: Sums::default(),
            second: Sums::default(),
        }
    }

    /// Whether `t` (µs) falls in the first half of the run, where choices are made.
    pub fn in_first_half(&self, t: i64) -> bool {
        t < self.half_us
    }

    /// Scores one tick at `t` (µs): the filter's mean position and both dead reckonings against
    /// the true position.
    pub fn add(
        &mut self,
        t: i64,
        filter: (f64, f64),
        dead_reckoning: Motion,
        oracle: Motion,
        truth: (f64, f64),
    ) {
        let (f, d, o) = (
            err2(filter, truth),
            err2((dead_reckoning.0, dead_reckoning.1), truth),
            err2((oracle.0, oracle.1), truth),
        );
        let half = if self.in_first_half(t) {
            &mut self.first
        } else {
            &mut self.second
        };
        for s in [&mut self.whole, half] {
            s.filter += f;
            s.dead_reckoning += d;
            s.oracle += o;
            s.samples += 1;
        }
    }

    /// The figures over `span`.
    pub fn figures(&self, span: Span) -> Figures {
        let s = match span {
            Span::Whole => &self.whole,
            Span::FirstHalf => &self.first,
            Span::SecondHalf => &self.second,
        };
        let n = s.samples.max(1) as f64;
        Figures {
            rmse_m: (s.filter / n).sqrt(),
            dead_reckoning_rmse_m: (s.dead_reckoning / n).sqrt(),
            oracle_rmse_m: (s.oracle / n).sqrt(),
            samples: s.samples,
        }
    }
}
