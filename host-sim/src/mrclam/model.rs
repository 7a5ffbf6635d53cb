//! The filter configuration the replay runs: the noise model of MRCLAM's robots and cameras.

#[allow(unused_imports)] // for the doc links
use super::data::depth_to_range;
#[allow(unused_imports)]
use super::replay::{RANGE_SCALE_RATE, ReplayConfig};
use firmware_core::localization::{Bounds, FilterConfig, MotionNoise, SensorNoise};

/// The filter configuration used on MRCLAM, for both roles and every particle count.
///
/// Where the numbers come from (residuals of this dataset against its ground truth, then a
/// few factors chosen on the replay's own figures, seeds 1 to 12, each measured alone against
/// the previous configuration; so they are fitted to it.
/// No per-robot value, and no bias is corrected from the truth):
/// - Odometry is the *commanded* velocity. Over 1 s windows its heading error grows about
///   linearly with the angle turned (≈ 0.016 rad²/rad) plus ≈ 0.003 rad²/m travelled, and its
///   along-track error is ≈ 7·10⁻⁴ m²/m. The heading terms here are those inflated about 1.5×,
///   the along-track term about 3× (0.002 m²/m: with 512 particles, 0.001 left robot 2 at
///   0.159 m over seeds 1 to 12, 0.002 at 0.156 m); no squared (Thrun) terms, so the noise does
///   not depend on the predict rate.
/// - Recorded range error grows with range (robust σ ≈ 0.07 m at 1-2 m, ≈ 0.2 m at 4-6 m),
///   mostly because it is a depth ([`depth_to_range`]). After that correction, what is left
///   is each camera's scale (below) and about 1 % of the range (standard deviation of measured
///   over true range, robots 1 and 2: 1.1 % and 0.8 %). σ_range = 0.05 + 0.03 r (0.08 to
///   0.23 m over 1 to 6 m) is looser than that, a choice on the figures: a model near the
///   residuals (0.03 + 0.015 r, with 0.02 rad of bearing) moves every column by less than the
///   seed-to-seed spread (seeds 1 to 12, 512 particles: robots 1 and 2 0.136 and 0.152 m,
///   dependent means 0.447 and 0.334 m). Bearing error is 0.012 to 0.019 rad against Vicon;
///   σ_bearing = 0.04 rad is again a choice on the figures (robot 1, seeds 1 to 12, 512
///   particles, only this changed: 0.150 m at 0.02 rad, 0.143 m at 0.04). The heavy tails are
///   left to the robust likelihood, with an outlier floor of 0.005.
/// - Teammates move at up to 0.1 m/s between their broadcasts (the fastest command in the
///   dataset is 0.086 m/s).
/// - A broadcast adds 0.15 m in quadrature to the particles' spread: the independent robots'
///   spread is a few centimetres while their error is 0.1 to 0.2 m (landmark gaps of up to
///   50 s, range errors that depend on where the barcode is in the image), and a teammate must
///   not trust them more than that.
/// - Each camera reads ranges a few percent long (after [`depth_to_range`], against Vicon:
///   robot 1 +2.9 %, robot 2 +5.3 %, alike for every landmark, while bearings are unbiased to
///   0.005 rad). With [`ReplayConfig::learn_range_scale`] the filters learn that scale online
///   from the landmarks they see, not from the truth ([`RANGE_SCALE_RATE`]; they learn from
///   landmarks beyond 3 m only, since the broadcast's 0.15 m floor is also the error the
///   learning assumes, see `ParticleFilter::range_scale`). `host-sim mrclam` learns it by
///   default (`--range-scale fixed` turns it off): over seeds 1 to 12, with 512 particles, it
///   is better in every column (robot 1 0.145 → 0.133 m, robot 2 0.213 → 0.151 m; dependent
///   mean, paper mode 0.478 → 0.456 m, every teammate 0.356 → 0.328 m). The dependent robots,
///   which see no landmarks, keep their own cameras' bias.
/// - Recovery injects only on a deep collapse (w_fast < 0.1 w_slow): on this data the milder
///   AMCL trigger replaced good particles of dependent robots after a few poor sightings.
///
/// The same configuration serves every particle count, and more particles are better on this
/// data (seeds 1 to 12, robots 1 and 2, dependent mean paper and every-teammate mode): 64
/// particles 0.147, 0.177, 0.516, 0.358 m; 128: 0.141, 0.165, 0.462, 0.363 m; 256: 0.140,
/// 0.156, 0.464, 0.345 m; 512: 0.133, 0.151, 0.456, 0.328 m. Hence `host-sim mrclam` runs 512
/// by default; the firmware-mcu budgets use 128.
pub fn filter_config(bounds: Bounds) -> FilterConfig {
    let camera = SensorNoise {
        range_sigma_m: 0.05,
        range_sigma_rel: 0.03,
        bearing_sigma_rad: 0.04,
        max_range_m: 10.0,
    };
    FilterConfig {
        motion: MotionNoise {
            rot_rot: 0.0,
            rot_trans: 0.0,
            trans_trans: 0.0,
            trans_rot: 0.0,
            strafe_trans: 0.0,
            trans_walk: 0.002,
            rot_walk: 0.004,
            turn_walk: 0.025,
        },
        landmark: camera,
        single_colour: camera,
        sequenced_colour: camera,
        likelihood_floor: 0.005,
        teammate_speed_m_s: 0.1,
        summary_sigma_floor_m: 0.15,
        recovery_alpha_slow: 0.001,
        recovery_trigger: 0.9,
        bounds,
        ..FilterConfig::DEFAULT
    }
}
