#![cfg_attr(not(test), no_std)]
#![deny(missing_docs)]
#![deny(unsafe_code)]
//! One hetform robot's firmware, sans-IO.

pub use protocol;
