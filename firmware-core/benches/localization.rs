//! Host benchmark of the particle filter's three loops: predict, update (a static landmark with
//! range and bearing; a teammate with range and bearing; a teammate's ring, range only) and
//! resample, for 64, 128, 256 and 512 particles. Criterion's throughput is particles per
//! second: its reciprocal is the time per particle.
//!
//! `cargo bench -p firmware-core --bench localization`

use criterion::{BatchSize, BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use firmware_core::geometry::{Pose, Vec2};
use firmware_core::localization::{
    Covariance2, FilterConfig, Landmark, LandmarkMap, ParticleFilter, TeammateBelief,
};
use firmware_core::sensors::{MarkerKind, OdometryDelta, Sighting, SightingTarget};
use firmware_core::time::Instant;
use protocol::RobotId;
use std::hint::black_box;

fn filter<const N: usize>() -> ParticleFilter<N> {
    let mut f = ParticleFilter::<N>::new_checked(FilterConfig::DEFAULT, 1).unwrap();
    f.init_pose(Pose::new(0.0, 0.0, 0.3), 0.3, 0.1).unwrap();
    f
}

fn map() -> LandmarkMap {
    let mut m = LandmarkMap::new();
    m.add(Landmark {
        id: 3,
        position: Vec2::new(3.0, 1.0),
        sigma_m: 0.01,
    })
    .unwrap();
    m
}

fn bench_n<const N: usize>(c: &mut Criterion) {
    let odometry = OdometryDelta {
        dx: 0.02,
        dy: 0.001,
        dtheta: 0.01,
    };
    let landmark = Sighting {
        target: SightingTarget::Landmark(3),
        kind: MarkerKind::Landmark,
        range_m: 3.0,
        bearing_rad: Some(0.02),
    };
    let teammate = TeammateBelief::new_checked(
        Vec2::new(2.0, -1.0),
        Covariance2 {
            xx: 0.01,
            xy: 0.002,
            yy: 0.02,
        },
        0.8,
        Instant::ZERO,
    )
    .unwrap();
    let single = Sighting {
        target: SightingTarget::Robot(RobotId(1)),
        kind: MarkerKind::SingleColour,
        range_m: 2.2,
        bearing_rad: Some(-0.75),
    };
    let ring = Sighting {
        kind: MarkerKind::SequencedColour,
        bearing_rad: None,
        ..single
    };
    let map = map();

    let mut g = c.benchmark_group("predict");
    g.throughput(Throughput::Elements(N as u64));
    let mut f = filter::<N>();
    g.bench_function(BenchmarkId::from_parameter(N), |b| {
        b.iter(|| f.predict(black_box(&odometry)).unwrap())
    });
    g.finish();

    for (name, sighting) in [
        ("update_landmark", &landmark),
        ("update_teammate_range_bearing", &single),
        ("update_teammate_range_only", &ring),
    ] {
        let mut g = c.benchmark_group(name);
        g.throughput(Throughput::Elements(N as u64));
        let mut f = filter::<N>();
        g.bench_function(BenchmarkId::from_parameter(N), |b| {
            b.iter(|| {
                let r = match sighting.target {
                    SightingTarget::Landmark(_) => {
                        f.update_landmark(black_box(sighting), &map, Instant::ZERO)
                    }
                    SightingTarget::Robot(_) => {
                        f.update_teammate(black_box(sighting), &teammate, Instant::ZERO)
                    }
                };
                black_box(r.unwrap())
            })
        });
        g.finish();
    }

    // Resampling needs uneven weights: each run starts from a filter just after a sighting.
    let mut g = c.benchmark_group("resample");
    g.throughput(Throughput::Elements(N as u64));
    let mut weighted = filter::<N>();
    weighted
        .update_landmark(&landmark, &map, Instant::ZERO)
        .unwrap();
    weighted
        .update_landmark(&landmark, &map, Instant::ZERO)
        .unwrap();
    assert!(
        weighted.effective_sample_size() < 0.5 * N as f32,
        "needs resampling"
    );
    g.bench_function(BenchmarkId::from_parameter(N), |b| {
        b.iter_batched_ref(
            || weighted.clone(),
            |f| assert!(f.resample_if_needed().resampled),
            BatchSize::SmallInput,
        )
    });
    g.finish();

    let mut g = c.benchmark_group("estimate");
    g.throughput(Throughput::Elements(N as u64));
    let f = filter::<N>();
    g.bench_function(BenchmarkId::from_parameter(N), |b| {
        b.iter(|| black_box(f.estimate()))
    });
    g.finish();
}

fn benches(c: &mut Criterion) {
    bench_n::<64>(c);
    bench_n::<128>(c);
    bench_n::<256>(c);
    bench_n::<512>(c);
}

criterion_group! {
    name = localization;
    config = Criterion::default()
        .warm_up_time(std::time::Duration::from_millis(300))
        .measurement_time(std::time::Duration::from_secs(1));
    targets = benches
}
criterion_main!(localization);
