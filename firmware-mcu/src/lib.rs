//! What the firmware binaries share: instruction counting, stack painting, semihosting output.
#![no_std]

pub mod measure;
