//! The terrain simulator: the embedded stand-in for tray, camera and arm.
//! See docs/SIMULATOR.md for the model and its calibration.

pub mod config;
pub mod fee;
pub mod hidden;
pub mod material;
pub mod measure;
pub mod noise;
pub mod recipe;
pub mod relax;
pub mod render;
pub mod scoop;
pub mod terrain;
pub mod tool_contact;

/// Path of a file in the repository's config/ folder (for tests and tools
/// run from a checkout).
pub fn config_path(name: &str) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../config")
        .join(name)
}
