//! Build script shared by every package whose binaries or tests link libtorch.
//!
//! Cargo ignores `LD_LIBRARY_PATH` from `.cargo/config.toml`, so without an
//! rpath a freshly built test binary cannot find `libtorch_cpu.so`. Embedding
//! `$LIBTORCH/lib` makes `cargo test` / `cargo run` work from any shell.
fn main() {
    println!("cargo:rerun-if-env-changed=LIBTORCH");
    if let Ok(libtorch) = std::env::var("LIBTORCH") {
        println!("cargo:rustc-link-arg=-Wl,-rpath,{libtorch}/lib");
    }
}
