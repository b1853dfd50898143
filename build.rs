//! Adds an rpath to libtorch's `lib/` so `cargo run`, `cargo test` and the built binary
//! find `libtorch_cpu.so` without `LD_LIBRARY_PATH` (torch-sys links but sets no rpath).
use std::path::PathBuf;

fn main() {
    println!("cargo:rerun-if-env-changed=LIBTORCH");
    if let Ok(dir) = std::env::var("LIBTORCH") {
        let lib = PathBuf::from(dir).join("lib");
        let lib = lib.canonicalize().unwrap_or(lib);
        println!("cargo:rustc-link-arg=-Wl,-rpath,{}", lib.display());
    }
}
