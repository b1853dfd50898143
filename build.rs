//! Adds an rpath to libtorch's `lib/` so `cargo run`, `cargo test` and the built binary
//! find `libtorch_cpu.so` without `LD_LIBRARY_PATH` (torch-sys links but sets no rpath),
//! and compiles the small C++ shim that gives the learner torch's Adam with its state
//! (`src/agent/ffi/adam_state.cpp`) against the same libtorch.
use std::path::PathBuf;

fn main() {
    println!("cargo:rerun-if-env-changed=LIBTORCH");
    println!("cargo:rerun-if-env-changed=LIBTORCH_CXX11_ABI");
    println!("cargo:rerun-if-changed=src/agent/ffi/adam_state.cpp");
    let dir = PathBuf::from(
        std::env::var("LIBTORCH")
            .expect("LIBTORCH is unset: run scripts/setup.sh (it links .libtorch, which .cargo/config.toml names)"),
    );
    let lib = dir.join("lib");
    let lib = lib.canonicalize().unwrap_or(lib);
    println!("cargo:rustc-link-arg=-Wl,-rpath,{}", lib.display());
    // torch-sys builds its own C++ with the same flags; the pip wheels use the new ABI.
    let abi = std::env::var("LIBTORCH_CXX11_ABI").unwrap_or_else(|_| "1".into());
    cc::Build::new()
        .cpp(true)
        .file("src/agent/ffi/adam_state.cpp")
        .include(dir.join("include"))
        .include(dir.join("include/torch/csrc/api/include"))
        .flag("-std=c++17")
        .flag(format!("-D_GLIBCXX_USE_CXX11_ABI={abi}"))
        .flag("-DGLOG_USE_GLOG_EXPORT")
        .flag_if_supported("-Wno-unused-parameter")
        .warnings(false)
        .compile("uavroute_adam");
}
