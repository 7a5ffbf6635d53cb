//! Puts `memory.x` (and an empty `device.x`) where cortex-m-rt's `link.x` finds them.
use std::{env, fs, path::PathBuf};

fn main() {
    let out = PathBuf::from(env::var_os("OUT_DIR").expect("cargo sets OUT_DIR"));
    fs::copy("memory.x", out.join("memory.x")).expect("memory.x is readable");
    // cortex-m-rt's `device` feature includes `device.x`, where a PAC gives each interrupt's
    // handler a weak alias; src/vectors.rs names `DefaultHandler` directly, so it is empty.
    fs::write(
        out.join("device.x"),
        "/* src/vectors.rs: every vector is DefaultHandler */\n",
    )
    .expect("OUT_DIR is writable");
    println!("cargo:rustc-link-search={}", out.display());
    println!("cargo:rerun-if-changed=memory.x");
}
