//! A robot without a laser keeps heartbeat-only teammates at both robots' uncertainty (issue
//! 20, item 2): the teammate's disc grows by k·√(σ_me² + σ_them²), not by a cap meant for
//! robots whose laser takes over. With a laser the cap holds. A property over random own and
//! teammate σ, distances and bearings: whatever the beliefs say, the gap they leave covers k σ of
//! their error.

use firmware_core::avoidance::ObstacleSource;
use firmware_core::controller::{
    Controller, ControllerConfig, Inputs, Localization, RadioPayload, TeammateAvoidance,
};
use firmware_core::geometry::{Pose, Vec2};
use firmware_core::sensors::{OdometryDelta, RangeScan};
use firmware_core::time::Instant;
use proptest::prelude::*;
use protocol::*;

const KEY: TeamKey = TeamKey(*b"uncertainty key!");

/// An Aibo (dependent, legged) at the origin on its filter, started with spread `sigma_me`,
/// driving to a goal 5 m ahead, in a team of two.
fn aibo(sigma_me: f32) -> Controller<64> {
    let protocol =
        firmware_core::formation::ProtocolConfig::new(RobotId(0), Role::Dependent, Body::Legged)
            .with_period_slots(2);
    let config = ControllerConfig::new(RobotId(0), Role::Dependent, Body::Legged, KEY)
        .with_protocol(protocol)
        .with_localization(Localization::Filter {
            start: Some((Pose::new(0.0, 0.0, 0.0), sigma_me, 0.05)),
        });
    let mut c = Controller::<64>::new(config).unwrap();
    c.set_goal(Vec2::new(5.0, 0.0));
    c
}

/// Teammate 1's heartbeat: an Aibo at `at`, still, with position σ `sigma`.
fn heartbeat(at: Vec2, sigma: f32) -> (RadioPayload, f32) {
    let sigma = Sigma::from_m(sigma).unwrap();
    let hb = Message::Heartbeat(Heartbeat {
        x: Coord::from_m(at.x).unwrap(),
        y: Coord::from_m(at.y).unwrap(),
        vx: Speed::ZERO,
        vy: Speed::ZERO,
        role: Role::Dependent,
        body: Body::Legged,
        radius: Radius::from_m(0.15).unwrap(),
        top_speed: TopSpeed::from_m_s(0.2).unwrap(),
        sigma,
    });
    let mut link = Link::<8>::new(&KEY, RobotId(1));
    let mut buf = [0u8; MAX_FRAME_LEN];
    let frame = RadioPayload::new(link.encode(Slot(0), &hb, &mut buf).unwrap()).unwrap();
    (frame, sigma.m())
}

/// A scan that sees nothing (every beam at its maximum range).
fn empty_scan() -> RangeScan {
    let mut scan = RangeScan::new(
        -core::f32::consts::FRAC_PI_2,
        core::f32::consts::PI / 180.0,
        8.0,
    );
    for _ in 0..181 {
        let _ = scan.ranges.push(8.0);
    }
    scan
}

/// One step with the heartbeat (and a scan, for a robot with a laser); the teammate's disc
/// radius and the uncertainty term k·√(σ_me² + σ_them²) this robot's own σ gives.
fn disc(sigma_me: f32, sigma_them: f32, at: Vec2, laser: bool) -> (f32, f32) {
    let mut c = aibo(sigma_me);
    let (frame, sigma_them) = heartbeat(at, sigma_them);
    let frames = [frame];
    let scan = empty_scan();
    let now = Instant::from_micros(50_000);
    let inputs = Inputs {
        odometry: Some(OdometryDelta::ZERO),
        frames: &frames,
        scan: laser.then_some(&scan),
        ..Inputs::default()
    };
    c.step(now, &inputs);
    let cov = c.filter().summary(now).covariance;
    let own = cov.xx.max(cov.yy).sqrt();
    let k = TeammateAvoidance::DEFAULT.sigma_k;
    let term = k * (own * own + sigma_them * sigma_them).sqrt();
    let size = c
        .obstacles()
        .as_slice()
        .iter()
        .find(|o| o.source() == ObstacleSource::Teammate(RobotId(1)))
        .map(|o| o.size())
        .expect("the teammate is an obstacle");
    (size, term)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn without_a_laser_a_heartbeat_only_teammate_is_kept_at_both_uncertainties(
        sigma_me in 0.05f32..1.0,
        sigma_them in 0.05f32..1.5,
        distance in 1.0f32..4.0,
        bearing in -3.1f32..3.1,
    ) {
        let at = Vec2::new(distance * bearing.cos(), distance * bearing.sin());
        let (size, term) = disc(sigma_me, sigma_them, at, false);
        // The body's radius (rounded up on the wire) plus the whole term; 2 % for the wire's
        // and the covariance's quantization.
        prop_assert!(size >= 0.15 + 0.98 * term, "disc {size} m against 0.15 + {term} m");
    }

    #[test]
    fn with_a_laser_the_inflation_stays_within_its_cap(
        sigma_me in 0.05f32..1.0,
        sigma_them in 0.05f32..1.5,
        distance in 1.0f32..4.0,
        bearing in -1.5f32..1.5,
    ) {
        let at = Vec2::new(distance * bearing.cos(), distance * bearing.sin());
        let (size, _) = disc(sigma_me, sigma_them, at, true);
        let cap = TeammateAvoidance::DEFAULT.inflation_cap_m;
        prop_assert!(size <= 0.16 + cap + 1e-3, "disc {size} m");
    }
}
