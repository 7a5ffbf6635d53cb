//! What the firmware binaries share: the chip (its start-up and report line), the board's devices
//! (ports of an on-chip world), the team they fly, instruction counting and stack painting, and
//! one-line JSON reports.
#![no_std]

pub mod board;
pub mod chip;
pub mod measure;
pub mod report;
pub mod team;
pub mod world;
