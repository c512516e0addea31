//! RGB-D observations of the terrain.

use nalgebra::Isometry3;

/// Pinhole intrinsics (no distortion: the sim renders without, and real
/// RealSense colour streams are published rectified).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraIntrinsics {
    pub width: u32,
    pub height: u32,
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
}

/// One aligned colour + depth frame.
#[derive(Clone, Debug, PartialEq)]
pub struct RgbdFrame {
    pub intrinsics: CameraIntrinsics,
    /// Row-major interleaved RGB, width * height * 3 bytes.
    pub rgb: Vec<u8>,
    /// Row-major depth along the optical axis in metres; NaN where invalid.
    pub depth: Vec<f32>,
}

/// A frame with where it was taken from and when.
#[derive(Clone, Debug, PartialEq)]
pub struct Observation {
    pub id: u64,
    /// Nanoseconds on the suite's clock (wall or /clock).
    pub stamp_ns: i64,
    pub frame: RgbdFrame,
    /// Pose of the camera optical frame in the tray frame.
    pub tray_from_camera: Isometry3<f64>,
}

/// Puts patches in their places: patch `k` of `rgb` / `depth` (`px`
/// pixels each, RGB interleaved) becomes patch `index[k]` of `all_rgb` /
/// `all_depth`, the layout of a PatchBatch and of every patch set here.
/// The caller has checked the sizes and that every index is in range.
pub fn place_patches(
    px: usize,
    index: &[usize],
    (rgb, depth): (&[u8], &[f32]),
    (all_rgb, all_depth): (&mut [u8], &mut [f32]),
) {
    for (k, &p) in index.iter().enumerate() {
        all_rgb[p * px * 3..(p + 1) * px * 3].copy_from_slice(&rgb[k * px * 3..(k + 1) * px * 3]);
        all_depth[p * px..(p + 1) * px].copy_from_slice(&depth[k * px..(k + 1) * px]);
    }
}
