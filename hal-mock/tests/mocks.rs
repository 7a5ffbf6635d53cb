//! The mocks themselves: scripts are enforced, faults are seeded and happen at their rates, and
//! world ports compose motion correctly.

use firmware_core::hal::{Camera, Odometer, Radio};
use firmware_core::sensors::{MarkerKind, OdometryDelta, Sighting, SightingTarget};
use hal_mock::faults::*;
use hal_mock::scripted::*;
use hal_mock::world::*;

#[test]
#[should_panic(expected = "not met")]
fn an_unmet_expectation_fails_done() {
    let radio = ScriptedRadio::new([RadioExpectation::Transmit(FrameCheck::Any)]);
    radio.done();
}

#[test]
#[should_panic(expected = "transmitted frame differs")]
fn a_wrong_frame_fails_at_once() {
    let mut radio =
        ScriptedRadio::new([RadioExpectation::Transmit(FrameCheck::Exactly(vec![1, 2]))]);
    let _ = radio.transmit(&[1, 3]);
}

fn port_with(frames: usize) -> RadioPort {
    let mut port = RadioPort::default();
    for i in 0..frames {
        port.inbox
            .push_back(vec![1, (i % 251) as u8 + 1, (i / 251) as u8 + 1, 0]);
    }
    port
}

fn drain<R: Radio>(radio: &mut R) -> Vec<Vec<u8>> {
    let mut out = Vec::new();
    let mut buf = [0u8; 32];
    // A few extra empty calls let delayed frames come out.
    let mut idle = 0;
    while idle < 50 {
        match radio.receive(&mut buf).unwrap() {
            Some(n) => {
                out.push(buf[..n].to_vec());
                idle = 0;
            }
            None => idle += 1,
        }
    }
    out
}

#[test]
fn independent_loss_happens_at_its_rate_and_replays_from_the_seed() {
    let faults = LinkFaults {
        drop: 0.2,
        ..Default::default()
    };
    let n = 20_000;
    let mut a = FaultyRadio::new(port_with(n), faults, 42);
    let got = drain(&mut a);
    let lost = (n - got.len()) as f64 / n as f64;
    // 3.5 standard deviations of a binomial(20000, 0.2) share: 0.0099.
    assert!((lost - 0.2).abs() < 0.0099, "lost {lost}");
    assert_eq!(a.counts().dropped as usize, n - got.len());
    let mut b = FaultyRadio::new(port_with(n), faults, 42);
    assert_eq!(drain(&mut b), got, "same seed, same faults");
    let mut c = FaultyRadio::new(port_with(n), faults, 43);
    assert_ne!(drain(&mut c), got);
}

#[test]
fn burst_loss_comes_in_runs() {
    let burst = BurstLoss {
        enter: 0.02,
        leave: 0.2,
    };
    let n = 50_000;
    let mut radio = FaultyRadio::new(
        port_with(n),
        LinkFaults {
            burst: Some(burst),
            ..Default::default()
        },
        7,
    );
    let got = drain(&mut radio);
    let lost = (n - got.len()) as f64 / n as f64;
    // Stationary share of the bad state: enter / (enter + leave) = 0.0909.
    assert!((lost - 0.0909).abs() < 0.015, "lost {lost}");
    // Mean run length of consecutive losses is 1 / leave = 5: count runs by gaps in the sequence.
    let ids: Vec<usize> = got
        .iter()
        .map(|f| (f[2] as usize - 1) * 251 + f[1] as usize - 1)
        .collect();
    let runs = ids.windows(2).filter(|w| w[1] > w[0] + 1).count();
    let mean_run = (n - got.len()) as f64 / runs as f64;
    assert!((mean_run - 5.0).abs() < 0.6, "mean burst {mean_run}");
}

#[test]
fn corruption_delay_and_duplication_do_what_they_say() {
    let faults = LinkFaults {
        corrupt: 1.0,
        ..Default::default()
    };
    let mut radio = FaultyRadio::new(port_with(100), faults, 1);
    let got = drain(&mut radio);
    let originals: Vec<Vec<u8>> = port_with(100).inbox.into_iter().collect();
    for (g, o) in got.iter().zip(&originals) {
        let flipped: u32 = g.iter().zip(o).map(|(a, b)| (a ^ b).count_ones()).sum();
        assert_eq!(flipped, 1, "exactly one bit flipped");
    }

    let faults = LinkFaults {
        duplicate: 1.0,
        ..Default::default()
    };
    let got = drain(&mut FaultyRadio::new(port_with(10), faults, 1));
    assert_eq!(got.len(), 20);

    let faults = LinkFaults {
        delay: 0.5,
        max_delay: 4,
        ..Default::default()
    };
    let mut radio = FaultyRadio::new(port_with(1000), faults, 3);
    let got = drain(&mut radio);
    assert_eq!(got.len(), 1000, "delayed, never lost");
    assert!(radio.counts().delayed > 400);
    let mut sorted = got.clone();
    sorted.sort();
    let mut originals: Vec<Vec<u8>> = port_with(1000).inbox.into_iter().collect();
    originals.sort();
    assert_eq!(sorted, originals);
    assert_ne!(
        got,
        port_with(1000).inbox.into_iter().collect::<Vec<_>>(),
        "reordered"
    );
}

#[test]
fn odometry_increments_compose_into_the_chord_of_the_arc() {
    // Driving a quarter circle of radius 2 in 1000 small steps.
    let mut port = OdometerPort::default();
    let n = 1000;
    let dtheta = std::f32::consts::FRAC_PI_2 / n as f32;
    let ds = 2.0 * dtheta;
    for _ in 0..n {
        port.accumulate(OdometryDelta {
            dx: ds,
            dy: 0.0,
            dtheta,
        });
    }
    let d = port.read().unwrap();
    assert!(
        (d.dx - 2.0).abs() < 2e-3 && (d.dy - 2.0).abs() < 2e-3,
        "{d:?}"
    );
    assert!((d.dtheta - std::f32::consts::FRAC_PI_2).abs() < 1e-4);
    assert_eq!(
        port.read().unwrap(),
        OdometryDelta::ZERO,
        "a read takes what was pending"
    );
    port.failed = true;
    assert_eq!(port.read(), Err(PortError));
}

fn sighting(range: f32) -> Sighting {
    Sighting {
        target: SightingTarget::Landmark(3),
        kind: MarkerKind::Landmark,
        range_m: range,
        bearing_rad: Some(0.1),
    }
}

#[test]
fn a_biased_camera_reads_long_a_dead_one_fails_a_stuck_one_repeats() {
    let inner = ScriptedCamera::new([
        Ok(Some(vec![sighting(2.0)])),
        Ok(Some(vec![sighting(3.0)])),
        Ok(None),
        Ok(None),
    ]);
    let mut camera = FaultySensor::new(
        inner.clone(),
        SensorFaults {
            bias: 0.25,
            ..Default::default()
        },
        9,
    );
    let mut out = heapless::Vec::new();
    assert!(camera.read(&mut out).unwrap());
    assert!((out[0].range_m - 2.5).abs() < 1e-6, "25 % too long");
    camera.set_faults(SensorFaults {
        stuck: true,
        ..Default::default()
    });
    assert!(camera.read(&mut out).unwrap());
    assert!(
        (out[0].range_m - 2.5).abs() < 1e-6,
        "stuck on the last frame, not the new one"
    );
    camera.set_faults(SensorFaults {
        dead: true,
        ..Default::default()
    });
    assert_eq!(camera.read(&mut out), Err(FaultError::Injected));
    assert!(out.is_empty());
    camera.set_faults(SensorFaults::default());
    assert!(!camera.read(&mut out).unwrap());
    inner.done();
}

#[test]
fn a_noisy_odometer_is_unbiased_and_a_biased_one_is_not() {
    let step = OdometryDelta {
        dx: 0.1,
        dy: 0.0,
        dtheta: 0.01,
    };
    let n = 20_000;
    let inner = ScriptedOdometer::new(std::iter::repeat_n(Ok(step), n));
    let faults = SensorFaults {
        relative_noise: 0.1,
        dropout: 0.1,
        ..Default::default()
    };
    let mut odo = FaultySensor::new(inner.clone(), faults, 5);
    let (mut sum, mut ok) = (0.0f64, 0usize);
    for _ in 0..n {
        if let Ok(d) = odo.read() {
            sum += d.dx as f64;
            ok += 1;
        }
    }
    let drop_share = 1.0 - ok as f64 / n as f64;
    assert!((drop_share - 0.1).abs() < 0.008, "dropout {drop_share}");
    assert!((sum / ok as f64 - 0.1).abs() < 0.0005, "noise is zero-mean");
    inner.done();

    let inner = ScriptedOdometer::new([Ok(step)]);
    let mut odo = FaultySensor::new(
        inner,
        SensorFaults {
            bias: 0.1,
            ..Default::default()
        },
        5,
    );
    assert!((odo.read().unwrap().dx - 0.11).abs() < 1e-6);
}
