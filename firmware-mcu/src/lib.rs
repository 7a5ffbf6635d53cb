//! What the firmware binaries share: the board's devices (ports of an on-chip world), the team
//! they fly, instruction counting and stack painting, and one-line JSON reports over semihosting.
#![no_std]

pub mod board;
pub mod measure;
pub mod report;
pub mod team;
pub mod vectors;
pub mod world;
