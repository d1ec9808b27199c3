//! Puts `memory.x` on the linker's path and the recording named by `SOFTCATCH_REPLAY` (written
//! by `mcu-replay`) into `OUT_DIR`, where `main.rs` embeds it. Without it (a plain `cargo
//! build` or `cargo clippy`) the recording is empty and the firmware reports that it has none.

use std::path::PathBuf;

fn main() {
    let out = PathBuf::from(std::env::var_os("OUT_DIR").expect("cargo sets OUT_DIR"));
    std::fs::copy("memory.x", out.join("memory.x")).expect("memory.x is readable");
    println!("cargo:rustc-link-search={}", out.display());
    println!("cargo:rerun-if-changed=memory.x");
    println!("cargo:rerun-if-env-changed=SOFTCATCH_REPLAY");
    let Some(recording) = std::env::var_os("SOFTCATCH_REPLAY") else {
        println!(
            "cargo:warning=SOFTCATCH_REPLAY is not set: the firmware embeds no recording \
             (`cargo run -p softcatch-benches --bin mcu-replay` writes one and sets it)"
        );
        std::fs::write(out.join("recording.bin"), []).expect("OUT_DIR is writable");
        return;
    };
    let recording = PathBuf::from(recording);
    println!("cargo:rerun-if-changed={}", recording.display());
    std::fs::copy(&recording, out.join("recording.bin"))
        .unwrap_or_else(|e| panic!("SOFTCATCH_REPLAY={}: {e}", recording.display()));
}
