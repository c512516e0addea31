//! One observation of the tray as the loop uses it: the grid's patches and
//! the tray map, from a frame the camera took. The perception node, the
//! in-process episode and the tests call these; the model and planner
//! read back what the node publishes with the inverse functions here.

use std::sync::Arc;

use nalgebra::Isometry3;
use scoop_core::{ActionGrid, RgbdFrame};
use scoop_msgs::msg::PatchBatch;
use scoop_msgs::sensor_msgs::Image;
use scoop_msgs::std_msgs::Header;

use crate::{crop_patches, PatchGeometry, PatchSampler, Patches, PerceptionConfig, TrayHeightmap};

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
    /// Shared with the observer, which crops the next observation into
    /// them in place (copying them first only if this is still held).
    pub patches: Arc<Patches>,
    /// The patches cropped from this frame, ascending, when the rest kept
    /// their crop of the observation before; None when every patch is new.
    pub recropped: Option<Vec<usize>>,
}

impl TrayObservation {
    /// Its PatchBatch: with `base` (the observation the observer's crops
    /// continued from, when the reader has it) and crops kept, only the
    /// patches cropped again, on top of it; else every patch.
    pub fn batch(
        &self,
        poses: &[(f64, f64, f64)],
        header: Header,
        observation_id: u64,
        base: Option<u64>,
    ) -> PatchBatch {
        match (&self.recropped, base) {
            (Some(changed), Some(base)) => {
                crate::to_patch_delta(&self.patches, poses, header, observation_id, base, changed)
            }
            _ => crate::to_patch_batch(&self.patches, poses, header, observation_id),
        }
    }
}

/// Observations of one tray over an episode, cropping again only the
/// patches whose ground moved: a scoop disturbs a few of the 1,440
/// patches, and the rest keep their crop byte for byte, so the model
/// keeps their features too (GridPredictor::observe). Ground that has
/// not moved is the same ground; what a new crop of it would add is
/// sensor noise.
pub struct TrayObserver {
    config: PerceptionConfig,
    poses: Vec<(f64, f64, f64)>,
    change: ChangeThresholds,
    /// Each cell as it was when it last moved (or first seen), and the patches.
    reference: Option<(TrayHeightmap, Arc<Patches>)>,
}

/// When a map cell counts as moved since its reference.
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChangeThresholds {
    /// m of height, signed mean over the window; 0 crops every patch
    /// every time.
    pub height_m: f64,
    /// Colour levels (0-255), the mean over the window of each cell's
    /// largest channel change, after the frame's overall exposure and
    /// white balance are matched to the reference's: disturbed grains
    /// look rearranged.
    pub colour: f64,
    /// Cells (odd) of the square a change is averaged over.
    pub window: usize,
}

/// What one observation cost.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ObserveStats {
    pub patches: usize,
    /// Patches cropped from this frame; the rest kept their earlier crop.
    pub cropped: usize,
}

impl TrayObserver {
    /// `change`: how far a map cell must move before the patches over it
    /// are cropped again.
    pub fn new(
        config: PerceptionConfig,
        poses: Vec<(f64, f64, f64)>,
        change: ChangeThresholds,
    ) -> Self {
        Self {
            config,
            poses,
            change,
            reference: None,
        }
    }

    pub fn poses(&self) -> &[(f64, f64, f64)] {
        &self.poses
    }

    /// Forgets the earlier crops (a new terrain).
    pub fn reset(&mut self) {
        self.reference = None;
    }

    pub fn observe(
        &mut self,
        frame: &RgbdFrame,
        tray_from_camera: &Isometry3<f64>,
    ) -> (TrayObservation, ObserveStats) {
        self.observe_map(self.tray_map(frame, tray_from_camera))
    }

    /// The tray map of a frame, as `observe` builds it (this observer's
    /// height-map config), for a caller that times the map and the crops
    /// apart (`observe_map`).
    pub fn tray_map(&self, frame: &RgbdFrame, tray_from_camera: &Isometry3<f64>) -> TrayHeightmap {
        TrayHeightmap::from_rgbd(frame, tray_from_camera, &self.config.heightmap)
    }

    /// The same from the tray map of the frame (`tray_map`), so a caller
    /// can time the two apart.
    pub fn observe_map(&mut self, map: TrayHeightmap) -> (TrayObservation, ObserveStats) {
        let sampler = PatchSampler::new(&self.config.patch);
        let total = self.poses.len();
        let earlier = self.reference.take().filter(|(cells, patches)| {
            self.change.height_m > 0.0
                && (cells.nx, cells.ny) == (map.nx, map.ny)
                && patches.count == total
        });
        let Some((mut cells, mut patches)) = earlier else {
            let patches = Arc::new(crop_patches(&map, &self.poses, &self.config.patch));
            self.reference = Some((map.clone(), patches.clone()));
            let stats = ObserveStats {
                patches: total,
                cropped: total,
            };
            let observation = TrayObservation {
                map,
                patches,
                recropped: None,
            };
            return (observation, stats);
        };
        let started = std::time::Instant::now();
        let moved = moved_cells(&map, &cells, &self.change);
        let moved_s = started.elapsed().as_secs_f64();
        if log::log_enabled!(log::Level::Debug) {
            let at: Vec<(usize, usize)> = moved
                .iter()
                .enumerate()
                .filter(|(_, m)| **m)
                .map(|(k, _)| (k % map.nx, k / map.nx))
                .collect();
            let span = |f: fn(&(usize, usize)) -> usize| {
                (
                    at.iter().map(f).min().unwrap_or(0),
                    at.iter().map(f).max().unwrap_or(0),
                )
            };
            log::debug!(
                "moved cells: {} of {}, x cells {:?}, y cells {:?}",
                at.len(),
                moved.len(),
                span(|c| c.0),
                span(|c| c.1)
            );
        }
        // A sample reads its cell and the next one (bilinear), and a moved
        // cell stands for the averaging window around it: a patch is
        // cropped again when a sample is within that reach of one.
        let (nx, ny) = (map.nx, map.ny);
        let reach = self.change.window / 2 + 1;
        let mask: Vec<f64> = moved.iter().map(|&m| m as u8 as f64).collect();
        let sums = CellSums::new(&mask, nx, ny);
        let moved_near = |i0: usize, j0: usize, i1: usize, j1: usize| {
            sums.sum(
                i0.saturating_sub(reach),
                j0.saturating_sub(reach),
                (i1 + reach).min(nx - 1),
                (j1 + reach).min(ny - 1),
            ) > 0.5
        };
        let near: Vec<bool> = (0..nx * ny)
            .map(|k| moved_near(k % nx, k / nx, k % nx, k / nx))
            .collect();
        let crop: Vec<bool> = {
            use rayon::prelude::*;
            self.poses
                .par_iter()
                .map(|&pose| sampler.touches(&map, pose, moved_near, |i, j| near[j * nx + i]))
                .collect()
        };
        let found_s = started.elapsed().as_secs_f64();
        sampler.crop_where(&map, &self.poses, Arc::make_mut(&mut patches), &crop);
        log::debug!(
            "moved cells in {:.1} ms, the patches over them in {:.1} ms, cropped in {:.1} ms",
            moved_s * 1e3,
            (found_s - moved_s) * 1e3,
            (started.elapsed().as_secs_f64() - found_s) * 1e3
        );
        let recropped: Vec<usize> = (0..crop.len()).filter(|&p| crop[p]).collect();
        let cropped = recropped.len();
        for (k, _) in moved.iter().enumerate().filter(|(_, m)| **m) {
            cells.height[k] = map.height[k];
            cells.rgb[k] = map.rgb[k];
        }
        self.reference = Some((cells, patches.clone()));
        let stats = ObserveStats {
            patches: total,
            cropped,
        };
        let observation = TrayObservation {
            map,
            patches,
            recropped: Some(recropped),
        };
        (observation, stats)
    }
}

/// Cells of `map` that moved from `reference` by more than `change`, as
/// averages over the `change.window` square around each cell: a scoop
/// moves a patch of ground many cells wide, depth noise moves single
/// cells (averaging 5x5 cells divides its spread by 5).
fn moved_cells(
    map: &TrayHeightmap,
    reference: &TrayHeightmap,
    change: &ChangeThresholds,
) -> Vec<bool> {
    let mean = |cells: &[[u8; 3]], ch: usize| {
        cells.iter().map(|c| c[ch] as f64).sum::<f64>() / cells.len().max(1) as f64
    };
    // Exposure and white balance: one gain per channel over the frame,
    // within what a camera's drift between two frames of one scene gives
    // (a bigger shift is another scene, which a free gain would absorb).
    let gain: [f64; 3] = std::array::from_fn(|ch| {
        (mean(&map.rgb, ch) / mean(&reference.rgb, ch).max(1.0)).clamp(0.8, 1.25)
    });
    // Height signed (dug or piled), colour as the largest channel change
    // (rearranged grains average out in a signed mean).
    let height: Vec<f64> = map
        .height
        .iter()
        .zip(&reference.height)
        .map(|(h, r)| (h - r) as f64)
        .collect();
    let colour: Vec<f64> = map
        .rgb
        .iter()
        .zip(&reference.rgb)
        .map(|(c, r)| {
            (0..3)
                .map(|ch| (c[ch] as f64 - gain[ch] * r[ch] as f64).abs())
                .fold(0.0, f64::max)
        })
        .collect();
    let (nx, ny) = (map.nx, map.ny);
    let (height, colour) = (
        CellSums::new(&height, nx, ny),
        CellSums::new(&colour, nx, ny),
    );
    let r = change.window / 2;
    (0..nx * ny)
        .map(|k| {
            let (i, j) = (k % nx, k / nx);
            let (i0, j0, i1, j1) = (
                i.saturating_sub(r),
                j.saturating_sub(r),
                (i + r).min(nx - 1),
                (j + r).min(ny - 1),
            );
            let n = ((i1 - i0 + 1) * (j1 - j0 + 1)) as f64;
            (height.sum(i0, j0, i1, j1) / n).abs() > change.height_m
                || colour.sum(i0, j0, i1, j1) / n > change.colour
        })
        .collect()
}

/// Summed-area table of per-cell values: the sum over a box in O(1).
struct CellSums {
    nx: usize,
    sums: Vec<f64>,
}

impl CellSums {
    fn new(values: &[f64], nx: usize, ny: usize) -> Self {
        let w = nx + 1;
        let mut sums = vec![0.0; w * (ny + 1)];
        for j in 0..ny {
            for i in 0..nx {
                sums[(j + 1) * w + i + 1] =
                    values[j * nx + i] + sums[j * w + i + 1] + sums[(j + 1) * w + i]
                        - sums[j * w + i];
            }
        }
        Self { nx, sums }
    }

    /// Over cells i0..=i1, j0..=j1.
    fn sum(&self, i0: usize, j0: usize, i1: usize, j1: usize) -> f64 {
        let w = self.nx + 1;
        let at = |i: usize, j: usize| self.sums[j * w + i];
        at(i1 + 1, j1 + 1) + at(i0, j0) - at(i0, j1 + 1) - at(i1 + 1, j0)
    }
}

/// A batch of changed patches: where each goes in the grid, and the
/// observation the others are the patches of.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct PatchDelta {
    pub base: u64,
    /// Grid position of each patch of the batch, ascending.
    pub index: Vec<usize>,
}

/// A PatchBatch decoded: its patches, and for a batch of changed patches
/// where they go.
#[derive(Clone, Debug, PartialEq)]
pub struct DecodedPatches {
    pub patches: Patches,
    pub delta: Option<PatchDelta>,
}

impl DecodedPatches {
    /// Every patch of the observation, given every patch of the one a
    /// batch of changed patches is on top of (ignored for a complete one).
    pub fn on_top_of(self, base: &Patches) -> Result<Patches, ObservationError> {
        let Some(delta) = self.delta else {
            return Ok(self.patches);
        };
        let bad = |m: String| ObservationError::PatchBatch(m);
        let (g, b) = (self.patches.geometry, base.geometry);
        if g.map(|g| (g.rows, g.cols)) != b.map(|b| (b.rows, b.cols)) {
            return Err(bad(format!(
                "patches of {:?} on top of observation {} whose patches are {:?}",
                g, delta.base, b
            )));
        }
        let px = g.map_or(0, |g| g.rows * g.cols);
        if let Some(p) = delta.index.iter().find(|&&p| p >= base.count) {
            return Err(bad(format!(
                "changed patch {p} on top of observation {} of {} patches",
                delta.base, base.count
            )));
        }
        let mut all = base.clone();
        scoop_core::observation::place_patches(
            px,
            &delta.index,
            (&self.patches.rgb, &self.patches.depth),
            (&mut all.rgb, &mut all.depth),
        );
        Ok(all)
    }
}

/// The patches of a PatchBatch, checked against its own header fields.
pub fn patches_from_batch(batch: &PatchBatch) -> Result<DecodedPatches, ObservationError> {
    let bad = |m: String| ObservationError::PatchBatch(m);
    let delta = match batch.base_observation_id {
        0 if batch.patch_index.is_empty() => None,
        0 => {
            return Err(bad(format!(
                "patch_index has {} entries but base_observation_id is 0 (a batch of every patch has none)",
                batch.patch_index.len()
            )))
        }
        base if base == batch.observation_id => {
            return Err(bad(format!(
                "base_observation_id {base} is the batch's own observation"
            )))
        }
        base => {
            if batch.patch_index.len() != batch.x.len() {
                return Err(bad(format!(
                    "patch_index has {} entries for {} patches",
                    batch.patch_index.len(),
                    batch.x.len()
                )));
            }
            if batch.patch_index.windows(2).any(|w| w[0] >= w[1]) {
                return Err(bad("patch_index is not strictly ascending".into()));
            }
            Some(PatchDelta {
                base,
                index: batch.patch_index.iter().map(|&p| p as usize).collect(),
            })
        }
    };
    Ok(DecodedPatches {
        patches: batch_patches(batch)?,
        delta,
    })
}

fn batch_patches(batch: &PatchBatch) -> Result<Patches, ObservationError> {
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

/// The tray map back from both its images ([`tray_map_images`]): heights
/// and colour, as the patches were cropped from.
pub fn tray_map_from_images(
    heights: &Image,
    colour: &Image,
    cell: f64,
) -> Result<TrayHeightmap, ObservationError> {
    let mut map = heightmap_from_image(heights, cell)?;
    let (nx, ny) = (map.nx, map.ny);
    if colour.encoding != "rgb8"
        || (colour.width as usize, colour.height as usize) != (nx, ny)
        || colour.step as usize != nx * 3
        || colour.data.len() != nx * ny * 3
    {
        return Err(ObservationError::MapImage(format!(
            "colour map {:?} {}x{} step {} ({} bytes) for a {nx}x{ny} height map: rgb8 of the same size expected",
            colour.encoding,
            colour.width,
            colour.height,
            colour.step,
            colour.data.len()
        )));
    }
    map.rgb = colour
        .data
        .chunks_exact(3)
        .map(|c| [c[0], c[1], c[2]])
        .collect();
    Ok(map)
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

    /// A straight-down camera 1 m over the tray centre seeing heights
    /// `h(x, y)` and colours `c(x, y)`.
    fn tray_frame(
        h: impl Fn(f64, f64) -> f64,
        c: impl Fn(f64, f64) -> [u8; 3],
    ) -> (RgbdFrame, Isometry3<f64>) {
        use nalgebra::{Matrix3, Rotation3, Translation3, UnitQuaternion};
        let k = CameraIntrinsics {
            width: 320,
            height: 240,
            fx: 300.0,
            fy: 300.0,
            cx: 159.5,
            cy: 119.5,
        };
        let down = Rotation3::from_matrix_unchecked(Matrix3::new(
            1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0,
        ));
        let pose = Isometry3::from_parts(
            Translation3::new(0.45, 0.3, 1.0),
            UnitQuaternion::from_rotation_matrix(&down),
        );
        let (mut rgb, mut depth) = (vec![], vec![]);
        for v in 0..k.height {
            for u in 0..k.width {
                let (xn, yn) = ((u as f64 - k.cx) / k.fx, (v as f64 - k.cy) / k.fy);
                let mut z = 0.95;
                for _ in 0..20 {
                    z = 1.0 - h(0.45 + xn * z, 0.3 - yn * z);
                }
                depth.push(z as f32);
                rgb.extend(c(0.45 + xn * z, 0.3 - yn * z));
            }
        }
        let frame = RgbdFrame {
            intrinsics: k,
            rgb,
            depth,
        };
        (frame, pose)
    }

    #[test]
    fn only_patches_over_moved_ground_are_cropped_again() {
        let config = PerceptionConfig::load(
            &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/perception.yaml"),
        )
        .unwrap();
        let poses: Vec<_> = (1..8)
            .flat_map(|i| (1..5).map(move |j| (i as f64 * 0.1, j as f64 * 0.1)))
            .flat_map(|(x, y)| [(x, y, 0.0), (x, y, 2.0)])
            .collect();
        let change = ChangeThresholds {
            height_m: 0.003,
            colour: 30.0,
            window: 5,
        };
        let ground = |x: f64, y: f64| 0.05 + 0.01 * (20.0 * x).sin() * (15.0 * y).cos();
        let sand = |x: f64, y: f64| {
            [
                (150.0 + 60.0 * (40.0 * x).sin()) as u8,
                120,
                (90.0 + 30.0 * y) as u8,
            ]
        };
        let mut observer = TrayObserver::new(config, poses.clone(), change);
        let (frame, pose) = tray_frame(ground, sand);
        let (first, stats) = observer.observe(&frame, &pose);
        assert_eq!((stats.patches, stats.cropped), (56, 56));
        assert_eq!(first.recropped, None);
        let (again, stats) = observer.observe(&frame, &pose);
        assert_eq!(stats.cropped, 0);
        assert_eq!(again.recropped, Some(vec![]));
        assert_eq!(again.patches, first.patches);

        // Brighter exposure over the whole frame: the same ground.
        let mut bright = frame.clone();
        bright
            .rgb
            .iter_mut()
            .for_each(|c| *c = (*c as f32 * 1.1).min(255.0) as u8);
        assert_eq!(observer.observe(&bright, &pose).1.cropped, 0);

        // A scoop dug 2 cm out around (0.3, 0.2).
        let dug = |x: f64, y: f64| {
            let inside = (x - 0.3).abs() < 0.04 && (y - 0.2).abs() < 0.03;
            ground(x, y) - if inside { 0.02 } else { 0.0 }
        };
        let (frame, pose) = tray_frame(dug, sand);
        let (after, stats) = observer.observe(&frame, &pose);
        assert!(stats.cropped > 0 && stats.cropped < 30, "{stats:?}");
        let fresh = crop_patches(&after.map, &poses, &config.patch);
        let px = config.patch.rows * config.patch.cols;
        let patch = |p: &Patches, n: usize| p.depth[n * px..(n + 1) * px].to_vec();
        for n in 0..poses.len() {
            let (x, y, _) = poses[n];
            let near = (x - 0.3).abs() < 0.25 && (y - 0.2).abs() < 0.25;
            if patch(&after.patches, n) == patch(&first.patches, n) {
                assert!(
                    !((x - 0.3).abs() < 0.01 && (y - 0.2).abs() < 0.01),
                    "patch {n} on the hole kept"
                );
            } else {
                assert!(
                    near,
                    "patch {n} at {:?} far from the hole cropped again",
                    poses[n]
                );
                assert_eq!(patch(&after.patches, n), patch(&fresh, n));
            }
        }
        // What a batch of the changed patches carries: every patch not in
        // it is the one before, byte for byte.
        let recropped = after.recropped.clone().unwrap();
        assert_eq!(recropped.len(), stats.cropped);
        for n in (0..poses.len()).filter(|n| !recropped.contains(n)) {
            assert_eq!(patch(&after.patches, n), patch(&first.patches, n));
        }
        let delta = after.batch(&poses, Header::default(), 9, Some(8));
        let index: Vec<u32> = recropped.iter().map(|&p| p as u32).collect();
        assert_eq!((delta.base_observation_id, &delta.patch_index), (8, &index));
        let whole = after.batch(&poses, Header::default(), 9, None);
        assert_eq!((whole.base_observation_id, whole.x.len()), (0, poses.len()));
        let fresh_batch = first.batch(&poses, Header::default(), 7, Some(6));
        assert_eq!(
            fresh_batch.base_observation_id, 0,
            "every patch new: no base"
        );

        // A new terrain of the same height that looks different.
        let gravel = |_: f64, y: f64| [60, (200.0 - 100.0 * y) as u8, 200];
        let (frame, pose) = tray_frame(dug, gravel);
        assert_eq!(observer.observe(&frame, &pose).1.cropped, 56);

        // Height threshold 0: every patch every time.
        let mut always = TrayObserver::new(
            config,
            poses,
            ChangeThresholds {
                height_m: 0.0,
                ..change
            },
        );
        always.observe(&frame, &pose);
        assert_eq!(always.observe(&frame, &pose).1.cropped, 56);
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
        let decoded = patches_from_batch(&msg).unwrap();
        assert_eq!(decoded.delta, None);
        let back = decoded.patches;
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

        // Only patch 1 changed since observation 2.
        let delta = crate::to_patch_delta(&patches, &poses, Header::default(), 3, 2, &[1]);
        assert_eq!((delta.x.clone(), delta.yaw.clone()), (vec![0.3], vec![1.0]));
        assert_eq!(delta.data[..], msg.data[30..]);
        let back = patches_from_batch(&delta).unwrap();
        assert_eq!(
            back.delta,
            Some(PatchDelta {
                base: 2,
                index: vec![1]
            })
        );
        assert_eq!(back.patches.rgb[..], patches.rgb[18..]);
        let full = patches_from_batch(&msg).unwrap().patches;
        let mut before = full.clone();
        before.rgb[18..].fill(0);
        before.depth[6..].fill(0.0);
        assert_eq!(back.clone().on_top_of(&before).unwrap(), full);
        let mut fewer = before.clone();
        fewer.count = 1;
        assert!(back
            .on_top_of(&fewer)
            .unwrap_err()
            .to_string()
            .contains("changed patch 1"));
        let refused = |m: &PatchBatch| patches_from_batch(m).unwrap_err().to_string();
        let mut own = delta.clone();
        own.base_observation_id = 3;
        assert!(refused(&own).contains("base_observation_id 3"));
        let mut unplaced = msg.clone();
        unplaced.patch_index = vec![0, 1];
        assert!(
            refused(&unplaced).contains("patch_index has 2 entries but base_observation_id is 0")
        );
        let mut short = delta.clone();
        short.patch_index.push(5);
        assert!(refused(&short).contains("2 entries for 1 patches"));
        let mut both = crate::to_patch_delta(&patches, &poses, Header::default(), 3, 2, &[0, 1]);
        both.patch_index = vec![1, 1];
        assert!(refused(&both).contains("not strictly ascending"));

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
        assert_eq!(tray_map_from_images(&h, &c, 0.1).unwrap(), map);
        let mut small = c.clone();
        small.data.pop();
        assert!(tray_map_from_images(&h, &small, 0.1)
            .unwrap_err()
            .to_string()
            .contains("colour map"));
    }
}
