//! On a bare-metal target, hands the memory layout to cortex-m-rt's
//! `link.x`: the STM32F405's (`memory.x`), or with the `qemu` feature the
//! one QEMU's netduinoplus2 maps (`memory-qemu.x`). On the host there is
//! nothing to link specially.
use std::{env, fs, path::PathBuf};

fn main() {
    println!("cargo:rerun-if-changed=memory.x");
    println!("cargo:rerun-if-changed=memory-qemu.x");
    println!("cargo:rerun-if-changed=build.rs");
    let target = env::var("TARGET").unwrap_or_default();
    if target.starts_with("thumb") {
        let layout = if env::var_os("CARGO_FEATURE_QEMU").is_some() {
            "memory-qemu.x"
        } else {
            "memory.x"
        };
        let out = PathBuf::from(env::var_os("OUT_DIR").expect("cargo sets OUT_DIR"));
        fs::copy(layout, out.join("memory.x")).expect("the memory layout is readable");
        println!("cargo:rustc-link-search={}", out.display());
        println!("cargo:rustc-link-arg-bins=-Tlink.x");
    }
}
