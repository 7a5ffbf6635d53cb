//! The embedded-hal drivers of `firmware_core::drivers`, against scripted peripherals: every bus
//! transaction and pin change is pinned.

use embedded_hal_mock::eh1::digital::{Mock as PinMock, State, Transaction as Pin};
use embedded_hal_mock::eh1::pwm::{Mock as PwmMock, Transaction as Pwm};
use embedded_hal_mock::eh1::spi::{Mock as SpiMock, Transaction as Spi};
use firmware_core::drivers::*;
use firmware_core::hal::{Camera, Radio};
use firmware_core::sensors::{MarkerKind, SightingTarget};
use hal_mock::scripted::{ScriptedSerial, SerialExpectation};
use protocol::RobotId;

#[test]
fn differential_drive_sets_duty_and_direction_within_limits() {
    let mut left = PwmMock::new(&[
        Pwm::max_duty_cycle(1000),
        Pwm::set_duty_cycle(500),
        Pwm::max_duty_cycle(1000),
        Pwm::set_duty_cycle(1000), // 3 m/s asked, 2 m/s is the most: full duty, no more
        Pwm::max_duty_cycle(1000),
        Pwm::set_duty_cycle(0), // NaN stops the wheel
    ]);
    let mut right = PwmMock::new(&[
        Pwm::max_duty_cycle(1000),
        Pwm::set_duty_cycle(250),
        Pwm::max_duty_cycle(1000),
        Pwm::set_duty_cycle(1000),
        Pwm::max_duty_cycle(1000),
        Pwm::set_duty_cycle(0),
    ]);
    let mut left_dir = PinMock::new(&[
        Pin::set(State::High),
        Pin::set(State::High),
        Pin::set(State::High),
    ]);
    let mut right_dir = PinMock::new(&[
        Pin::set(State::Low),
        Pin::set(State::Low),
        Pin::set(State::High),
    ]);
    let mut drive = PwmDifferentialDrive::new(
        left.clone(),
        right.clone(),
        left_dir.clone(),
        right_dir.clone(),
        2.0,
    )
    .unwrap();
    drive.set_wheel_speeds(1.0, -0.5).unwrap();
    drive.set_wheel_speeds(3.0, -5.0).unwrap(); // both beyond the limit: full duty
    drive.set_wheel_speeds(f32::NAN, 0.0).unwrap();
    for m in [&mut left, &mut right] {
        m.done();
    }
    left_dir.done();
    right_dir.done();
    assert!(PwmDifferentialDrive::new(left, right, left_dir, right_dir, 0.0).is_none());
}

const ADDRESS: [u8; 5] = [0xe7, 0xe7, 0xe7, 0xe7, 0x42];

fn write_register(reg: u8, value: &[u8]) -> Vec<Spi<u8>> {
    vec![
        Spi::transaction_start(),
        Spi::write_vec(vec![0x20 | reg]),
        Spi::write_vec(value.to_vec()),
        Spi::transaction_end(),
    ]
}

fn read_register(reg: u8, value: u8) -> Vec<Spi<u8>> {
    vec![
        Spi::transaction_start(),
        Spi::write_vec(vec![reg]),
        Spi::read_vec(vec![value]),
        Spi::transaction_end(),
    ]
}

fn command(cmd: u8, status: u8) -> Vec<Spi<u8>> {
    vec![
        Spi::transaction_start(),
        Spi::transfer_in_place(vec![cmd], vec![status]),
        Spi::transaction_end(),
    ]
}

fn init_sequence() -> Vec<Spi<u8>> {
    [
        write_register(0x03, &[0b11]),
        read_register(0x03, 0b11),
        write_register(0x01, &[0]),
        write_register(0x04, &[0]),
        write_register(0x02, &[1]),
        write_register(0x05, &[76]),
        write_register(0x06, &[0x0e]),
        write_register(0x0a, &ADDRESS),
        write_register(0x10, &ADDRESS),
        write_register(0x11, &[32]),
        write_register(0x1d, &[1]),
        command(0xe2, 0x0e),
        command(0xe1, 0x0e),
        write_register(0x07, &[0x70]),
        write_register(0x00, &[0x0f]),
    ]
    .concat()
}

const CONFIG: Nrf24Config = Nrf24Config {
    channel: 76,
    address: ADDRESS,
    rf_setup: 0x0e,
};

#[test]
fn nrf24_configures_broadcast_transmits_and_receives() {
    let frame = [0x11u8, 0x22, 0x00];
    let mut padded = vec![0u8; 32];
    padded[..3].copy_from_slice(&frame);
    let received: Vec<u8> = (1..=32).collect();
    let spi_script = [
        init_sequence(),
        // transmit: to TX mode, load a no-ack payload padded to 32 bytes, CE high.
        write_register(0x00, &[0x0e]),
        vec![
            Spi::transaction_start(),
            Spi::write_vec(vec![0xb0]),
            Spi::write_vec(padded),
            Spi::transaction_end(),
        ],
        // poll while sending: TX_DS not yet set.
        command(0xff, 0x0e),
        // poll: TX_DS set -> clear it, back to RX; a payload waits.
        command(0xff, 0x2e),
        write_register(0x07, &[0x30]),
        write_register(0x00, &[0x0f]),
        read_register(0x17, 0x00),
        vec![
            Spi::transaction_start(),
            Spi::write_vec(vec![0x61]),
            Spi::read_vec(received.clone()),
            Spi::transaction_end(),
        ],
        write_register(0x07, &[0x40]),
        // poll: nothing waiting.
        command(0xff, 0x0e),
        read_register(0x17, 0x01),
    ]
    .concat();
    let mut spi = SpiMock::new(&spi_script);
    let mut ce = PinMock::new(&[
        Pin::set(State::Low),
        Pin::set(State::High), // listening after init
        Pin::set(State::Low),
        Pin::set(State::High), // transmitting
        Pin::set(State::High), // listening again
    ]);
    let mut radio = Nrf24::new(spi.clone(), ce.clone(), &CONFIG).unwrap();
    Radio::transmit(&mut radio, &frame).unwrap();
    let mut buf = [0u8; 32];
    assert_eq!(radio.receive(&mut buf).unwrap(), None);
    assert_eq!(radio.receive(&mut buf).unwrap(), Some(32));
    assert_eq!(buf.to_vec(), received);
    assert_eq!(radio.receive(&mut buf).unwrap(), None);
    spi.done();
    ce.done();
}

#[test]
fn nrf24_reports_a_missing_chip_and_bad_arguments() {
    let mut spi =
        SpiMock::new(&[write_register(0x03, &[0b11]), read_register(0x03, 0xff)].concat());
    let mut ce = PinMock::new(&[Pin::set(State::Low)]);
    assert!(matches!(
        Nrf24::new(spi.clone(), ce.clone(), &CONFIG),
        Err(Nrf24Error::NotFound)
    ));
    spi.done();
    ce.done();
    let mut spi = SpiMock::new(&[]);
    let mut ce = PinMock::new(&[]);
    let bad = Nrf24Config {
        channel: 126,
        ..CONFIG
    };
    assert!(matches!(
        Nrf24::new(spi.clone(), ce.clone(), &bad),
        Err(Nrf24Error::InvalidArgument)
    ));
    spi.done();
    ce.done();
}

fn words(ws: &[u16]) -> Vec<u8> {
    ws.iter().flat_map(|w| w.to_le_bytes()).collect()
}

fn block(colour_code: bool, data: &[u16]) -> Vec<u16> {
    let sum = data.iter().fold(0u16, |s, &w| s.wrapping_add(w));
    let mut b = vec![if colour_code { 0xaa56 } else { 0xaa55 }, sum];
    b.extend_from_slice(data);
    b
}

fn calibration() -> CameraCalibration {
    let markers = [
        MarkerSignature {
            signature: 1,
            colour_code: false,
            target: SightingTarget::Robot(RobotId(1)),
            height_m: 0.10,
        },
        MarkerSignature {
            signature: 0o12,
            colour_code: true,
            target: SightingTarget::Robot(RobotId(2)),
            height_m: 0.20,
        },
    ];
    CameraCalibration::new(
        320,
        75f32.to_radians(),
        1.5,
        6.0,
        markers.into_iter().collect(),
    )
    .unwrap()
}

#[test]
fn pixy_blobs_become_sightings_whatever_the_chunking() {
    let cal = calibration();
    let f = cal.focal_px();
    // Frame 1: a single-colour marker of R1 left of centre, a colour code of R2, an untrained blob.
    let mut stream = vec![0x55u8]; // a stray byte: the parser must resync
    let mut frame1 = vec![0xaa55];
    frame1.extend(block(false, &[1, 100, 100, 20, 40])); // height 40 px
    frame1.extend(block(true, &[0o12, 200, 90, 30, 25, 45u16]));
    frame1.extend(block(false, &[5, 10, 10, 4, 4]));
    let mut frame2 = vec![0xaa55];
    frame2.extend(block(false, &[1, 160, 100, 20, 80]));
    stream.extend(words(&frame1));
    stream.extend(words(&frame2));
    stream.extend(words(&[0xaa55, 0xaa55])); // the start of frame 3 completes frame 2

    for chunk in [1usize, 3, 7, 64] {
        let script: Vec<_> = stream
            .chunks(chunk)
            .map(|c| SerialExpectation::Read(c.to_vec()))
            .collect();
        let serial = ScriptedSerial::new(script);
        let mut camera = PixyCamera::new(serial.clone(), cal.clone());
        let mut out = heapless::Vec::new();
        assert!(
            camera.read(&mut out).unwrap(),
            "chunk {chunk}: a frame completes"
        );
        // Only frame 2 is reported: frame 1 was superseded before this read.
        assert_eq!(out.len(), 1);
        let s = out[0];
        assert_eq!(s.target, SightingTarget::Robot(RobotId(1)));
        assert_eq!(s.kind, MarkerKind::SingleColour);
        assert!((s.range_m - f * 0.10 / 80.0).abs() < 1e-5);
        assert!(
            s.bearing_rad.unwrap().abs() < 1e-6,
            "centred blob, zero bearing"
        );
        serial.done();
        assert!(!camera.read(&mut out).unwrap());
    }

    // One read per frame: frame 1's sightings.
    let mut serial_bytes = vec![0x55u8];
    serial_bytes.extend(words(&frame1));
    serial_bytes.extend(words(&[0xaa55, 0xaa55]));
    let mut camera = PixyCamera::new(
        ScriptedSerial::new([SerialExpectation::Read(serial_bytes)]),
        cal.clone(),
    );
    let mut out = heapless::Vec::new();
    assert!(camera.read(&mut out).unwrap());
    assert_eq!(out.len(), 2, "untrained signature dropped: {out:?}");
    let single = out[0];
    assert!((single.range_m - f * 0.10 / 40.0).abs() < 1e-5);
    let expected_bearing = ((160.0 - 100.0) / f).atan();
    assert!((single.bearing_rad.unwrap() - expected_bearing).abs() < 1e-6);
    let cc = out[1];
    assert_eq!(cc.kind, MarkerKind::SequencedColour);
    assert_eq!(
        cc.bearing_rad, None,
        "sequenced-colour markers give range only"
    );
    assert!((cc.range_m - f * 0.20 / 25.0).abs() < 1e-5);
}

#[test]
fn pixy_drops_bad_checksums_and_far_single_colour_markers() {
    let cal = calibration();
    let mut frame = vec![0xaa55];
    let mut bad = block(false, &[1, 100, 100, 20, 40]);
    bad[1] ^= 1;
    frame.extend(bad);
    frame.extend(block(false, &[1, 100, 100, 2, 5])); // 5 px tall: beyond 1.5 m
    frame.extend([0xaa55, 0xaa55]);
    let serial = ScriptedSerial::new([SerialExpectation::Read(words(&frame))]);
    let mut camera = PixyCamera::new(serial, cal);
    let mut out = heapless::Vec::new();
    assert!(camera.read(&mut out).unwrap());
    assert!(out.is_empty());
    assert_eq!(camera.checksum_errors(), 1);
}
