//! How long a broadcast belief's error persists: the measurement behind
//! [`FilterConfig::teammate_error_time_s`]'s default.
//!
//! Eq. 4 uses a teammate's broadcast belief as a moving landmark. Its error is not new at each
//! sighting: a filter's mean is off by much the same offset for as long as it goes without a
//! fix. The filter counts repeated sightings of one teammate with the weight `τ / (τ + Δt)` of
//! a sighting Δt old, so τ is how long that error persists. It is measured here on what the
//! replay's independent robots (1 and 2) broadcast, against Vicon: their error vectors
//! e = (mean − truth) at every broadcast of the first half of the run (where choices are made),
//! correlated with themselves Δt later, by lag bin, uncentred
//! (`Σ e(t)·e(t+Δt) / √(Σ|e(t)|² Σ|e(t+Δt)|²)`, so that a lasting offset counts as the repeat it
//! is), pooled over both robots, every seed and both modes' runs (the independent robots
//! broadcast alike in either); then the model `ρ τ / (τ + Δt)` is fitted by least squares,
//! weighted by pairs (`residuals::fit_hyperbolic`, as for the cameras). The independent robots
//! see no teammates, so what they broadcast does not depend on τ: the measurement is not
//! circular. `host-sim mrclam --seeds 12 --json-out host-sim/expected/mrclam.json` writes it
//! (`teammate_error_time`), and the default is its τ, rounded to whole seconds
//! (`tests/tests/mrclam.rs` compares them).
//!
//! [`FilterConfig::teammate_error_time_s`]: firmware_core::localization::FilterConfig::teammate_error_time_s

/// The lag bins, seconds: from the broadcast period to a minute.
pub const LAG_BINS_S: [(f64, f64); 5] = [
    (0.0, 2.0),
    (2.0, 6.0),
    (6.0, 15.0),
    (15.0, 30.0),
    (30.0, 60.0),
];

/// The longest τ the fit considers, seconds.
const MAX_TAU_S: f64 = 300.0;

/// One robot's broadcast errors: (t µs, eₓ, e_y) in time order.
pub type ErrorSeries = Vec<(i64, f64, f64)>;

/// Sums of one lag bin, to pool over robots and seeds: Σ e(t)·e(t+Δt), Σ|e(t)|², Σ|e(t+Δt)|²,
/// pairs.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct LagSums {
    ab: f64,
    aa: f64,
    bb: f64,
    pairs: usize,
}

impl LagSums {
    /// Adds `other`'s sums.
    pub fn add(&mut self, other: &LagSums) {
        self.ab += other.ab;
        self.aa += other.aa;
        self.bb += other.bb;
        self.pairs += other.pairs;
    }

    /// The uncentred correlation, NaN without pairs.
    pub fn correlation(&self) -> f64 {
        if self.pairs == 0 {
            return f64::NAN;
        }
        self.ab / (self.aa * self.bb).sqrt().max(1e-300)
    }

    /// Pairs in the bin.
    pub fn pairs(&self) -> usize {
        self.pairs
    }
}

/// The sums of every lag bin over one series.
pub fn lag_sums(series: &[(i64, f64, f64)]) -> [LagSums; LAG_BINS_S.len()] {
    let mut sums = [LagSums::default(); LAG_BINS_S.len()];
    let longest = LAG_BINS_S[LAG_BINS_S.len() - 1].1;
    for (i, a) in series.iter().enumerate() {
        for b in &series[i + 1..] {
            let lag = (b.0 - a.0) as f64 * 1e-6;
            if lag >= longest {
                break;
            }
            if let Some(k) = LAG_BINS_S
                .iter()
                .position(|&(lo, hi)| lag >= lo && lag < hi)
            {
                let s = &mut sums[k];
                s.ab += a.1 * b.1 + a.2 * b.2;
                s.aa += a.1 * a.1 + a.2 * a.2;
                s.bb += b.1 * b.1 + b.2 * b.2;
                s.pairs += 1;
            }
        }
    }
    sums
}

/// (ρ, τ s) of the model fitted to pooled sums (see the module doc).
pub fn fit(sums: &[LagSums; LAG_BINS_S.len()]) -> (f64, f64) {
    let points: Vec<(f64, f64, f64)> = LAG_BINS_S
        .iter()
        .zip(sums)
        .filter(|(_, s)| s.pairs > 0 && s.correlation().is_finite())
        .map(|(&(lo, hi), s)| (0.5 * (lo + hi), s.correlation(), s.pairs as f64))
        .collect();
    super::residuals::fit_hyperbolic(&points, MAX_TAU_S)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A series whose error is a sum of offsets that each last an exponential time: its
    /// correlation falls with the lag, and the fitted τ grows with the offsets' lifetime.
    fn series(lifetime_s: f64, seed: u64) -> ErrorSeries {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let (mut ex, mut ey) = (0.0, 0.0);
        let dt = 0.5;
        let keep = (-dt / lifetime_s).exp();
        let fresh = (1.0 - keep * keep).sqrt();
        (0..4000)
            .map(|k| {
                ex = keep * ex + fresh * (rng.random::<f64>() - 0.5);
                ey = keep * ey + fresh * (rng.random::<f64>() - 0.5);
                ((k as f64 * dt * 1e6) as i64, ex, ey)
            })
            .collect()
    }

    #[test]
    fn the_fitted_time_grows_with_how_long_errors_last() {
        for seed in 1..=4 {
            let taus: Vec<f64> = [3.0, 10.0, 30.0]
                .iter()
                .map(|&life| fit(&lag_sums(&series(life, seed))).1)
                .collect();
            assert!(
                taus[0] < taus[1] && taus[1] < taus[2],
                "seed {seed}: {taus:?}"
            );
        }
    }

    #[test]
    fn a_lasting_offset_is_fully_correlated() {
        let s: ErrorSeries = (0..500).map(|k| (k * 500_000, 0.3, -0.2)).collect();
        for b in lag_sums(&s) {
            assert!((b.correlation() - 1.0).abs() < 1e-12);
        }
        let (rho, tau) = fit(&lag_sums(&s));
        assert!(rho > 0.99 && tau >= MAX_TAU_S - 1e-9, "{rho} {tau}");
    }

    #[test]
    fn an_empty_series_has_no_pairs() {
        assert!(
            lag_sums(&[])
                .iter()
                .all(|b| b.pairs() == 0 && b.correlation().is_nan())
        );
    }
}
