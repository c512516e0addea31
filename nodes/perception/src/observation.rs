//! One observation of the tray as the loop uses it: the grid's patches and
//! the tray map, from a frame the camera took. The perception node, the
//! in-process episode and the tests call these; the model and planner
//! read back what the node publishes with the inverse functions here.

use nalgebra::Isometry3;
use scoop_core::{ActionGrid, RgbdFrame};
use scoop_msgs::msg::PatchBatch;
use scoop_msgs::sensor_msgs::Image;
use scoop_msgs::std_msgs::Header;

use crate::{crop_patches, PatchGeometry, Patches, PerceptionConfig, TrayHeightmap};

/// Why a frame or a message was not used.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ObservationError {
    #[error(
        "{invalid} of {total} depth pixels are NaN, zero or negative (at most {limit:.0} % may be)"
    )]
    InvalidDepth {
        invalid: usize,
        total: usize,
        limit: f64,
    },
    #[error("frame: {field} has {got} values, {expected} expected for {width}x{height}")]
    FrameSize {
        field: &'static str,
        got: usize,
        expected: usize,
        width: u32,
        height: u32,
    },
    #[error("PatchBatch: {0}")]
    PatchBatch(String),
    #[error("tray map image: {0}")]
    MapImage(String),
}

/// The (x, y, yaw) of every patch of the grid, in grid order: patch `p`
/// belongs to actions `p * actions_per_patch ..`.
pub fn grid_poses(grid: &ActionGrid) -> Vec<(f64, f64, f64)> {
    (0..grid.patch_count())
        .filter_map(|p| grid.patch_pose(p))
        .collect()
}

/// Refuses a frame whose buffers do not match its intrinsics or whose
/// depth is mostly missing (`max_invalid` is the share of pixels that may
/// be NaN or non-positive: a RealSense drops some at edges and on dark
/// material, a covered or unplugged one drops all).
pub fn check_frame(frame: &RgbdFrame, max_invalid: f64) -> Result<(), ObservationError> {
    let k = frame.intrinsics;
    let px = k.width as usize * k.height as usize;
    for (field, got, expected) in [
        ("depth", frame.depth.len(), px),
        ("rgb", frame.rgb.len(), px * 3),
    ] {
        if got != expected || px == 0 {
            return Err(ObservationError::FrameSize {
                field,
                got,
                expected,
                width: k.width,
                height: k.height,
            });
        }
    }
    let invalid = frame
        .depth
        .iter()
        .filter(|d| !d.is_finite() || **d <= 0.0)
        .count();
    if invalid as f64 > max_invalid * px as f64 {
        return Err(ObservationError::InvalidDepth {
            invalid,
            total: px,
            limit: max_invalid * 100.0,
        });
    }
    Ok(())
}

/// What perception makes of one frame: the whole tray's map and the
/// patch of every pose.
pub struct TrayObservation {
    pub map: TrayHeightmap,
    pub patches: Patches,
}

/// Builds the tray map from `frame` and crops a patch at each of `poses`.
pub fn observe(
    frame: &RgbdFrame,
    tray_from_camera: &Isometry3<f64>,
    config: &PerceptionConfig,
    poses: &[(f64, f64, f64)],
) -> TrayObservation {
    let map = TrayHeightmap::from_rgbd(frame, tray_from_camera, &config.heightmap);
    let patches = crop_patches(&map, poses, &config.patch);
    TrayObservation { map, patches }
}

/// The patches of a PatchBatch, checked against its own header fields.
pub fn patches_from_batch(batch: &PatchBatch) -> Result<Patches, ObservationError> {
    let bad = |m: String| ObservationError::PatchBatch(m);
    if batch.encoding != PatchBatch::ENCODING_RGB8_DEPTH16 {
        return Err(bad(format!(
            "encoding {:?}: only {:?} is understood",
            batch.encoding,
            PatchBatch::ENCODING_RGB8_DEPTH16
        )));
    }
    let n = batch.x.len();
    if batch.y.len() != n || batch.yaw.len() != n {
        return Err(bad(format!(
            "x, y, yaw have {}, {}, {} values",
            n,
            batch.y.len(),
            batch.yaw.len()
        )));
    }
    let (rows, cols) = (batch.rows as usize, batch.cols as usize);
    let px = rows * cols;
    if px == 0 || !(batch.depth_scale.is_finite() && batch.depth_scale > 0.0) {
        return Err(bad(format!(
            "rows {rows}, cols {cols}, depth_scale {}: need a non-empty patch and a positive scale",
            batch.depth_scale
        )));
    }
    if batch.data.len() != n * px * 5 {
        return Err(bad(format!(
            "data has {} bytes, {} patches of {rows}x{cols} need {}",
            batch.data.len(),
            n,
            n * px * 5
        )));
    }
    let mut rgb = Vec::with_capacity(n * px * 3);
    let mut depth = Vec::with_capacity(n * px);
    for chunk in batch.data.chunks_exact(px * 5) {
        rgb.extend_from_slice(&chunk[..px * 3]);
        depth.extend(
            chunk[px * 3..]
                .chunks_exact(2)
                .map(|b| i16::from_le_bytes([b[0], b[1]]) as f32 * batch.depth_scale),
        );
    }
    Ok(Patches {
        geometry: Some(PatchGeometry {
            rows,
            cols,
            length: batch.length,
            width: batch.width,
        }),
        count: n,
        rgb,
        depth,
    })
}

/// The tray map as two images in the tray frame, one pixel per map cell
/// (column = x, row = y, from the tray corner): heights in metres
/// (32FC1) and colour (rgb8). For rviz, and for the planner, which plans
/// trajectories on the heights the model's patches came from.
pub fn tray_map_images(map: &TrayHeightmap, header: Header) -> (Image, Image) {
    let (w, h) = (map.nx as u32, map.ny as u32);
    let heights = Image {
        header: header.clone(),
        height: h,
        width: w,
        encoding: "32FC1".into(),
        is_bigendian: 0,
        step: w * 4,
        data: map.height.iter().flat_map(|v| v.to_le_bytes()).collect(),
    };
    let colour = Image {
        header,
        height: h,
        width: w,
        encoding: "rgb8".into(),
        is_bigendian: 0,
        step: w * 3,
        data: map.rgb.iter().flatten().copied().collect(),
    };
    (heights, colour)
}

/// The height map back from its 32FC1 image (`cell` from the shared
/// perception config; the map covers the tray from its corner).
pub fn heightmap_from_image(heights: &Image, cell: f64) -> Result<TrayHeightmap, ObservationError> {
    let bad = |m: String| ObservationError::MapImage(m);
    if heights.encoding != "32FC1" || heights.is_bigendian != 0 {
        return Err(bad(format!(
            "encoding {:?} (big-endian {}): 32FC1 little-endian expected",
            heights.encoding, heights.is_bigendian
        )));
    }
    let (nx, ny) = (heights.width as usize, heights.height as usize);
    if nx == 0 || ny == 0 || heights.step as usize != nx * 4 || heights.data.len() != nx * ny * 4 {
        return Err(bad(format!(
            "{nx}x{ny}, step {}, {} bytes",
            heights.step,
            heights.data.len()
        )));
    }
    let height: Vec<f32> = heights
        .data
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect();
    if let Some(i) = height.iter().position(|v| !v.is_finite()) {
        return Err(bad(format!("cell {i} is {}", height[i])));
    }
    Ok(TrayHeightmap {
        origin: [0.0, 0.0],
        nx,
        ny,
        cell,
        height,
        rgb: vec![[0, 0, 0]; nx * ny],
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::to_patch_batch;
    use scoop_core::CameraIntrinsics;

    fn frame(depth: f32) -> RgbdFrame {
        let k = CameraIntrinsics {
            width: 8,
            height: 4,
            fx: 10.0,
            fy: 10.0,
            cx: 3.5,
            cy: 1.5,
        };
        RgbdFrame {
            intrinsics: k,
            rgb: vec![0; 8 * 4 * 3],
            depth: vec![depth; 32],
        }
    }

    #[test]
    fn frames_without_depth_or_of_the_wrong_size_are_refused_with_the_reason() {
        assert!(check_frame(&frame(1.0), 0.5).is_ok());
        let e = check_frame(&frame(f32::NAN), 0.5).unwrap_err().to_string();
        assert!(
            e.contains("32 of 32 depth pixels") && e.contains("50 %"),
            "{e}"
        );
        let e = check_frame(&frame(0.0), 0.5).unwrap_err().to_string();
        assert!(e.contains("32 of 32"), "{e}");
        let mut short = frame(1.0);
        short.rgb.pop();
        let e = check_frame(&short, 0.5).unwrap_err().to_string();
        assert!(e.contains("rgb has 95 values, 96 expected for 8x4"), "{e}");
    }

    #[test]
    fn patch_batches_and_map_images_read_back() {
        let patches = Patches {
            geometry: Some(PatchGeometry {
                rows: 2,
                cols: 3,
                length: 0.1,
                width: 0.05,
            }),
            count: 2,
            rgb: (0..36).map(|v| v as u8).collect(),
            depth: (0..12).map(|v| v as f32 * 1e-3 - 0.004).collect(),
        };
        let poses = [(0.1, 0.2, 0.0), (0.3, 0.4, 1.0)];
        let msg = to_patch_batch(&patches, &poses, Header::default(), 3);
        let back = patches_from_batch(&msg).unwrap();
        assert_eq!(
            (back.count, &back.rgb, back.geometry),
            (2, &patches.rgb, patches.geometry)
        );
        for (a, b) in back.depth.iter().zip(&patches.depth) {
            assert!((a - b).abs() <= 0.5e-4, "{a} vs {b}");
        }
        let mut cut = msg.clone();
        cut.data.pop();
        let e = patches_from_batch(&cut).unwrap_err().to_string();
        assert!(e.contains("59 bytes") && e.contains("need 60"), "{e}");
        let mut other = msg.clone();
        other.encoding = "bgr8".into();
        assert!(patches_from_batch(&other)
            .unwrap_err()
            .to_string()
            .contains("bgr8"));

        let map = TrayHeightmap {
            origin: [0.0, 0.0],
            nx: 3,
            ny: 2,
            cell: 0.1,
            height: vec![0.1, 0.2, 0.3, 0.4, 0.5, 0.6],
            rgb: vec![[1, 2, 3]; 6],
        };
        let (h, c) = tray_map_images(&map, Header::default());
        assert_eq!((c.width, c.height, c.data.len()), (3, 2, 18));
        let back = heightmap_from_image(&h, 0.1).unwrap();
        assert_eq!(back.height, map.height);
        assert_eq!(back.height_at(0.25, 0.15), map.height_at(0.25, 0.15));
        let mut bad = h.clone();
        bad.encoding = "16UC1".into();
        assert!(heightmap_from_image(&bad, 0.1).is_err());
    }
}
