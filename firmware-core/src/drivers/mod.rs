//! Drivers on embedded-hal 1.0 and embedded-io for the hardware a hetform robot carries.
//!
//! Each driver is generic over the embedded-hal traits only, so it runs on any MCU HAL, and is
//! unit-tested against scripted mocks (`hal-mock`, embedded-hal-mock).
//!
//! | driver | hardware | traits |
//! | --- | --- | --- |
//! | [`PwmDifferentialDrive`] | an H-bridge per wheel: PWM speed, a direction pin | `SetDutyCycle`, `OutputPin` |
//! | [`WheelOdometry`] | quadrature encoder counters (timer peripherals) | counts in, [`OdometryDelta`](crate::sensors::OdometryDelta) out |
//! | [`PixyCamera`] | a Pixy (CMUcam5) class smart camera reporting colour blobs over a UART | `embedded_io::Read` |
//! | [`Nrf24`] | an nRF24L01+ radio: 32-byte payloads | `SpiDevice`, `OutputPin` (CE) |

mod differential_pwm;
mod encoders;
mod nrf24;
mod pixy;

pub use differential_pwm::{DriveError, PwmDifferentialDrive};
pub use encoders::{EncoderConfig, WheelOdometry};
pub use nrf24::{Nrf24, Nrf24Config, Nrf24Error};
pub use pixy::{
    Blob, BlobParser, CameraCalibration, MarkerSignature, PixyCamera, PixyError, blob_to_sighting,
};
