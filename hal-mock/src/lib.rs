//! Mocked devices for hetform's firmware, for unit tests and the host simulator.
//!
//! - [`scripted`]: each device trait of `firmware_core::hal`, and an `embedded-io` serial port,
//!   driven by a script of expected calls and canned answers, with a `done()` check that every
//!   expectation was met (in the manner of embedded-hal-mock, whose SPI, pin and PWM mocks are
//!   re-exported as [`eh1`]).
//! - [`world`]: the same traits as *ports* that a simulated world fills and drains between
//!   control steps: plain data, `Send`, so a simulator can step thousands of robots in parallel.
//! - [`faults`]: seeded fault injection around any device: frames dropped, corrupted, delayed,
//!   duplicated, in bursts; sensors dropping out, noisy, biased, stuck.
//! - [`clock`]: a mock clock that tests advance by hand.
//!
//! hal-mock may allocate; the firmware core may not.

pub mod clock;
pub mod faults;
pub mod scripted;
pub mod world;

pub use embedded_hal_mock::eh1;
