//! Build-time capacities (smoltcp's way): `HETFORM_MAX_ROBOTS` sets [`config::MAX_ROBOTS`], the
//! team size every per-robot table is sized for. Default 64; a chip that flies a small team sets
//! it lower (firmware-mcu builds with 8) and saves the RAM.
//!
//! ```sh
//! HETFORM_MAX_ROBOTS=8 cargo build -p firmware-core --target thumbv7em-none-eabihf
//! ```
use std::{env, fs, path::PathBuf};

/// Ids are `0..MAX_ROBOTS` in a `u8`, and 255 is the protocol's `RobotId::UNASSIGNED`.
const RANGE: core::ops::RangeInclusive<usize> = 1..=254;
const DEFAULT: usize = 64;

fn main() {
    println!("cargo:rerun-if-env-changed=HETFORM_MAX_ROBOTS");
    println!("cargo:rerun-if-changed=build.rs");
    let max_robots = match env::var("HETFORM_MAX_ROBOTS") {
        Ok(v) => match v.trim().parse::<usize>() {
            Ok(n) if RANGE.contains(&n) => n,
            _ => panic!(
                "HETFORM_MAX_ROBOTS = {v:?}: want a team size in {}..={}",
                RANGE.start(),
                RANGE.end()
            ),
        },
        Err(env::VarError::NotPresent) => DEFAULT,
        Err(e) => panic!("HETFORM_MAX_ROBOTS: {e}"),
    };
    let out = PathBuf::from(env::var_os("OUT_DIR").expect("cargo sets OUT_DIR"));
    fs::write(out.join("max_robots.rs"), format!("{max_robots}\n")).expect("OUT_DIR is writable");
}
