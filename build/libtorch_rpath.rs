//! Build script shared by every package whose binaries or tests link libtorch.
//!
//! Cargo ignores `LD_LIBRARY_PATH` from `.cargo/config.toml`, so without an
//! rpath a freshly built test binary cannot find `libtorch_cpu.so`. Embedding
//! `$LIBTORCH/lib` makes `cargo test` / `cargo run` work from any shell.
//!
//! With a package's `cuda` feature, torch_cuda is linked explicitly: nothing
//! in our code references its symbols, so `--as-needed` would drop it and
//! libtorch would then report no CUDA device.
fn main() {
    println!("cargo:rerun-if-env-changed=LIBTORCH");
    if let Ok(libtorch) = std::env::var("LIBTORCH") {
        println!("cargo:rustc-link-arg=-Wl,-rpath,{libtorch}/lib");
    }
    if std::env::var_os("CARGO_FEATURE_CUDA").is_some() {
        println!("cargo:rustc-link-arg=-Wl,--no-as-needed,-ltorch_cuda,--as-needed");
    }
}
