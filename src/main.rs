//! Thin binary: parse, run, print the whole error chain, map to an exit code
//! (2 for usage and config errors, 1 for everything else).

/// mimalloc, built with `override`, also replaces the C `malloc` that libtorch calls:
/// every small-tensor op allocates and frees, and at minibatch sizes glibc's allocator
/// was ~8 % of a training run (docs/performance.md).
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() {
    let code = match uavroute::cli::run() {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("error: {e}");
            for cause in e.chain().skip(1) {
                eprintln!("  caused by: {cause}");
            }
            uavroute::cli::exit_code(&e)
        }
    };
    std::process::exit(code);
}
