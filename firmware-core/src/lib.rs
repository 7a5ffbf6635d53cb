#![cfg_attr(not(test), no_std)]
#![deny(missing_docs)]
#![deny(unsafe_code)]
#![cfg_attr(test, allow(clippy::disallowed_methods))]
#![doc = include_str!("../README.md")]
//!
//! Time comes in as integer microseconds ([`time::Instant`]), randomness from the core's own
//! seeded [`rng::Rng`], sensor readings and radio frames as arguments: nothing in here reads a
//! clock, a device or a random source, so every run replays bit for bit.

pub mod avoidance;
pub mod config;
pub mod controller;
pub mod drivers;
pub mod fastmath;
pub mod formation;
pub mod geometry;
pub mod hal;
mod inplace;
pub mod localization;
pub mod motion;
pub mod rng;
pub mod sensors;
pub mod time;

pub use protocol;
