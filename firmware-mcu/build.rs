//! Puts the board's `memory.x` (and, for the mps2-an386, an empty `device.x`) where
//! cortex-m-rt's `link.x` finds them. The board is the cargo feature: `stm32f405`, or the
//! mps2-an386 without it.
use std::{env, fs, path::PathBuf};

fn main() {
    let out = PathBuf::from(env::var_os("OUT_DIR").expect("cargo sets OUT_DIR"));
    let stm32f405 = env::var_os("CARGO_FEATURE_STM32F405").is_some();
    let board = if stm32f405 { "stm32f405" } else { "mps2-an386" };
    let memory = format!("boards/{board}/memory.x");
    fs::copy(&memory, out.join("memory.x")).expect("the board's memory.x is readable");
    if !stm32f405 {
        // cortex-m-rt's `device` feature includes `device.x`, where a PAC gives each interrupt's
        // handler a weak alias; src/chip/vectors.rs names `DefaultHandler` directly, so it is
        // empty. (The STM32F405's PAC brings its own.)
        fs::write(
            out.join("device.x"),
            "/* src/chip/vectors.rs: every vector is DefaultHandler */\n",
        )
        .expect("OUT_DIR is writable");
    }
    println!("cargo:rustc-link-search={}", out.display());
    println!("cargo:rerun-if-changed=boards");
}
