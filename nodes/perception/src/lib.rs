//! Perception: from an RGB-D frame, its intrinsics and the camera's pose in
//! the tray frame, build the tray-frame colour + height map, and crop the
//! oriented patch of any scoop (x, y, yaw): starting at the scoop location,
//! aligned with the yaw, heights relative to the surface at the start point.
//! The ROS node calls exactly these functions; so do dataset generation and
//! the simulated deployment.

pub mod node_config;
pub mod observation;
pub mod volmax;
pub mod volume;

use std::path::Path;

use nalgebra::Isometry3;
use scoop_core::config::{check_range, load_yaml_file, ConfigError, Validate};
use scoop_core::RgbdFrame;
use serde::{Deserialize, Serialize};

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PatchGeometry {
    pub rows: usize,
    pub cols: usize,
    /// m along the drag direction.
    pub length: f64,
    /// m across.
    pub width: f64,
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HeightmapConfig {
    pub cell: f64,
    pub extent: [f64; 2],
}

/// config/perception.yaml.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PerceptionConfig {
    pub patch: PatchGeometry,
    pub heightmap: HeightmapConfig,
}

impl Validate for PerceptionConfig {
    fn validate(&self, s: &str) -> Result<(), ConfigError> {
        for (field, v) in [
            ("patch.rows", self.patch.rows),
            ("patch.cols", self.patch.cols),
        ] {
            if !(4..=256).contains(&v) {
                return Err(ConfigError::invalid(s, field, v, "must be within [4, 256]"));
            }
        }
        check_range(s, "patch.length", self.patch.length, 0.01, 1.0)?;
        check_range(s, "patch.width", self.patch.width, 0.01, 1.0)?;
        check_range(s, "heightmap.cell", self.heightmap.cell, 0.001, 0.05)?;
        check_range(
            s,
            "heightmap.extent[0]",
            self.heightmap.extent[0],
            0.05,
            5.0,
        )?;
        check_range(
            s,
            "heightmap.extent[1]",
            self.heightmap.extent[1],
            0.05,
            5.0,
        )?;
        Ok(())
    }
}

impl PerceptionConfig {
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        load_yaml_file(path)
    }
}

/// Colour and height over the tray, in the tray frame.
#[derive(Clone, Debug, PartialEq)]
pub struct TrayHeightmap {
    /// m, tray coordinates of the map's corner (0, 0 for the whole tray).
    pub origin: [f64; 2],
    pub nx: usize,
    pub ny: usize,
    pub cell: f64,
    /// m, per cell.
    pub height: Vec<f32>,
    /// RGB per cell.
    pub rgb: Vec<[u8; 3]>,
}

impl TrayHeightmap {
    /// Back-projects every valid depth pixel into the tray frame and bins
    /// it; cells no pixel reached are filled from their neighbours.
    pub fn from_rgbd(
        frame: &RgbdFrame,
        tray_from_camera: &Isometry3<f64>,
        config: &HeightmapConfig,
    ) -> Self {
        Self::from_rgbd_window(
            frame,
            tray_from_camera,
            config,
            (0.0, 0.0, config.extent[0], config.extent[1]),
        )
    }

    /// The same for a tray-frame window (x0, y0, x1, y1) only, clipped to
    /// the tray and snapped to whole cells: what one scoop's patch needs.
    /// Its cells equal the whole-tray map's wherever their pixels are seen.
    pub fn from_rgbd_window(
        frame: &RgbdFrame,
        tray_from_camera: &Isometry3<f64>,
        config: &HeightmapConfig,
        window: (f64, f64, f64, f64),
    ) -> Self {
        let snap = |v: f64, hi: f64| ((v.clamp(0.0, hi) / config.cell).floor()) * config.cell;
        let origin = [
            snap(window.0, config.extent[0]),
            snap(window.1, config.extent[1]),
        ];
        let nx = (((window.2.min(config.extent[0]) - origin[0]) / config.cell)
            .ceil()
            .max(1.0)) as usize;
        let ny = (((window.3.min(config.extent[1]) - origin[1]) / config.cell)
            .ceil()
            .max(1.0)) as usize;
        let k = frame.intrinsics;
        let (w, h) = (k.width as usize, k.height as usize);
        let r = tray_from_camera.rotation.to_rotation_matrix();
        let m = r.matrix();
        let t = tray_from_camera.translation.vector;
        let inv_cell = 1.0 / config.cell;
        // Rows in a fixed number of bands, summed band by band in order:
        // the same sums on any number of threads.
        const BANDS: usize = 4;
        let band_rows = h.div_ceil(BANDS).max(1);
        // Each column's normalised x, taken once: the same bits per pixel.
        let xn: Vec<f64> = (0..w).map(|u| (u as f64 - k.cx) / k.fx).collect();
        let band = |rows: std::ops::Range<usize>| {
            let mut sum_h = vec![0f32; nx * ny];
            let mut sum_c = vec![[0f32; 3]; nx * ny];
            let mut count = vec![0u16; nx * ny];
            for v in rows {
                let yn = (v as f64 - k.cy) / k.fy;
                for (u, &xn) in xn.iter().enumerate() {
                    let z = frame.depth[v * w + u];
                    if !z.is_finite() || z <= 0.0 {
                        continue;
                    }
                    let z = z as f64;
                    let (xc, yc) = (xn * z, yn * z);
                    let px = m[(0, 0)] * xc + m[(0, 1)] * yc + m[(0, 2)] * z + t.x;
                    let py = m[(1, 0)] * xc + m[(1, 1)] * yc + m[(1, 2)] * z + t.y;
                    let pz = m[(2, 0)] * xc + m[(2, 1)] * yc + m[(2, 2)] * z + t.z;
                    let (px, py) = (px - origin[0], py - origin[1]);
                    if px < 0.0 || py < 0.0 {
                        continue;
                    }
                    let (i, j) = ((px * inv_cell) as usize, (py * inv_cell) as usize);
                    if i >= nx || j >= ny {
                        continue;
                    }
                    let c = j * nx + i;
                    sum_h[c] += pz as f32;
                    let p = (v * w + u) * 3;
                    for ch in 0..3 {
                        sum_c[c][ch] += frame.rgb[p + ch] as f32;
                    }
                    count[c] = count[c].saturating_add(1);
                }
            }
            (sum_h, sum_c, count)
        };
        let bands: Vec<_> = {
            use rayon::prelude::*;
            (0..BANDS)
                .into_par_iter()
                .map(|b| band(b * band_rows..((b + 1) * band_rows).min(h)))
                .collect()
        };
        let mut sum_h = vec![0f32; nx * ny];
        let mut sum_c = vec![[0f32; 3]; nx * ny];
        let mut count = vec![0u16; nx * ny];
        for (bh, bc, bn) in &bands {
            for c in 0..nx * ny {
                sum_h[c] += bh[c];
                for ch in 0..3 {
                    sum_c[c][ch] += bc[c][ch];
                }
                count[c] = count[c].saturating_add(bn[c]);
            }
        }
        let mut height = vec![f32::NAN; nx * ny];
        let mut rgb = vec![[0u8; 3]; nx * ny];
        for c in 0..nx * ny {
            if count[c] > 0 {
                let n = count[c] as f32;
                height[c] = sum_h[c] / n;
                rgb[c] = sum_c[c].map(|s| (s / n).round() as u8);
            }
        }
        let mut map = Self {
            origin,
            nx,
            ny,
            cell: config.cell,
            height,
            rgb,
        };
        map.fill_holes();
        map
    }

    /// Fills unknown cells with the mean of known 8-neighbours, growing
    /// inward; what stays unknown gets the map's mean height.
    fn fill_holes(&mut self) {
        for _ in 0..32 {
            let mut changed = false;
            let snapshot = self.height.clone();
            let colors = self.rgb.clone();
            for j in 0..self.ny {
                for i in 0..self.nx {
                    let c = j * self.nx + i;
                    if snapshot[c].is_finite() {
                        continue;
                    }
                    let (mut s, mut n, mut col) = (0f32, 0f32, [0f32; 3]);
                    for dj in -1i64..=1 {
                        for di in -1i64..=1 {
                            let (a, b) = (i as i64 + di, j as i64 + dj);
                            if a < 0 || b < 0 || a as usize >= self.nx || b as usize >= self.ny {
                                continue;
                            }
                            let q = b as usize * self.nx + a as usize;
                            if snapshot[q].is_finite() {
                                s += snapshot[q];
                                n += 1.0;
                                for ch in 0..3 {
                                    col[ch] += colors[q][ch] as f32;
                                }
                            }
                        }
                    }
                    if n > 0.0 {
                        self.height[c] = s / n;
                        self.rgb[c] = col.map(|v| (v / n).round() as u8);
                        changed = true;
                    }
                }
            }
            if !changed {
                break;
            }
        }
        let known: Vec<f32> = self
            .height
            .iter()
            .copied()
            .filter(|h| h.is_finite())
            .collect();
        let mean = if known.is_empty() {
            0.0
        } else {
            known.iter().sum::<f32>() / known.len() as f32
        };
        for h in &mut self.height {
            if !h.is_finite() {
                *h = mean;
            }
        }
    }

    /// The four cells a bilinear sample at a tray point reads, with their
    /// weights (clamped to the map).
    #[inline]
    fn bilinear(&self, x: f64, y: f64) -> [(usize, f32); 4] {
        let (x, y) = (x - self.origin[0], y - self.origin[1]);
        let u = (x / self.cell - 0.5).clamp(0.0, (self.nx - 1) as f64);
        let v = (y / self.cell - 0.5).clamp(0.0, (self.ny - 1) as f64);
        let (i, j) = (u as usize, v as usize);
        let (i1, j1) = ((i + 1).min(self.nx - 1), (j + 1).min(self.ny - 1));
        let (fu, fv) = ((u - i as f64) as f32, (v - j as f64) as f32);
        [
            (j * self.nx + i, (1.0 - fu) * (1.0 - fv)),
            (j * self.nx + i1, fu * (1.0 - fv)),
            (j1 * self.nx + i, (1.0 - fu) * fv),
            (j1 * self.nx + i1, fu * fv),
        ]
    }

    /// The bilinear blend of `cells` (height and colour side by side) at
    /// cell coordinates `(u, v)`, already clamped to the map as
    /// `bilinear` clamps them: its weights, in its order, bit for bit.
    #[inline]
    fn blend(&self, cells: &[[f32; 4]], u: f64, v: f64) -> [f32; 4] {
        let (i, j) = (u as usize, v as usize);
        let (i1, j1) = ((i + 1).min(self.nx - 1), (j + 1).min(self.ny - 1));
        let (fu, fv) = ((u - i as f64) as f32, (v - j as f64) as f32);
        let (below, above) = (&cells[j * self.nx..], &cells[j1 * self.nx..]);
        let taps = [
            (&below[i], (1.0 - fu) * (1.0 - fv)),
            (&below[i1], fu * (1.0 - fv)),
            (&above[i], (1.0 - fu) * fv),
            (&above[i1], fu * fv),
        ];
        let mut s = [0.0f32; 4];
        for (cell, w) in taps {
            for ch in 0..4 {
                s[ch] += cell[ch] * w;
            }
        }
        s
    }

    /// Height and colour at a tray point, bilinear with one set of weights.
    #[inline]
    pub fn sample_all(&self, x: f64, y: f64) -> (f32, [f32; 3]) {
        let mut h = 0.0;
        let mut c = [0.0f32; 3];
        for (k, w) in self.bilinear(x, y) {
            h += self.height[k] * w;
            let rgb = self.rgb[k];
            for ch in 0..3 {
                c[ch] += rgb[ch] as f32 * w;
            }
        }
        (h, c)
    }

    /// The cell whose centre is the nearest below and left of a tray
    /// point (the first of the four a bilinear sample reads), clamped to
    /// the map.
    pub fn cell_of(&self, x: f64, y: f64) -> (usize, usize) {
        let cell = |v: f64, origin: f64, n: usize| {
            ((v - origin) / self.cell - 0.5)
                .floor()
                .clamp(0.0, (n - 1) as f64) as usize
        };
        (
            cell(x, self.origin[0], self.nx),
            cell(y, self.origin[1], self.ny),
        )
    }

    /// Height at a tray point, bilinear, clamped to the map:
    /// `sample_all`'s height, bit for bit, without the colour.
    pub fn height_at(&self, x: f64, y: f64) -> f32 {
        let mut h = 0.0;
        for (k, w) in self.bilinear(x, y) {
            h += self.height[k] * w;
        }
        h
    }

    pub fn rgb_at(&self, x: f64, y: f64) -> [f32; 3] {
        self.sample_all(x, y).1
    }
}

/// Patches of many scoops, back to back: `rgb` is rows*cols*3 bytes per
/// patch (row-major, interleaved), `depth` rows*cols metres per patch,
/// relative to the surface at each patch's start point.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Patches {
    pub geometry: Option<PatchGeometry>,
    pub count: usize,
    pub rgb: Vec<u8>,
    pub depth: Vec<f32>,
}

/// Crops the patch of every (x, y, yaw) in `poses`.
pub fn crop_patches(
    map: &TrayHeightmap,
    poses: &[(f64, f64, f64)],
    geometry: &PatchGeometry,
) -> Patches {
    let px = geometry.rows * geometry.cols;
    let mut patches = Patches {
        geometry: Some(*geometry),
        count: poses.len(),
        rgb: vec![0; poses.len() * px * 3],
        depth: vec![0.0; poses.len() * px],
    };
    PatchSampler::new(geometry).crop_where(map, poses, &mut patches, &vec![true; poses.len()]);
    patches
}

/// The sample offsets of a patch, in its own frame (rows along the drag,
/// columns to the left of it).
pub(crate) struct PatchSampler {
    along: Vec<f64>,
    across: Vec<f64>,
}

impl PatchSampler {
    pub(crate) fn new(geometry: &PatchGeometry) -> Self {
        Self {
            along: (0..geometry.rows)
                .map(|r| (r as f64 + 0.5) * geometry.length / geometry.rows as f64)
                .collect(),
            across: (0..geometry.cols)
                .map(|c| {
                    (c as f64 + 0.5) * geometry.width / geometry.cols as f64 - geometry.width / 2.0
                })
                .collect(),
        }
    }

    /// The tray points the patch at `(x, y, yaw)` samples, row by row.
    fn points(&self, (x, y, yaw): (f64, f64, f64)) -> impl Iterator<Item = (f64, f64)> + '_ {
        let (cy, sy) = (yaw.cos(), yaw.sin());
        self.along.iter().flat_map(move |a| {
            self.across
                .iter()
                .map(move |b| (x + a * cy - b * sy, y + a * sy + b * cy))
        })
    }

    /// The map cells (i0, j0, i1, j1) that hold every sample of the patch
    /// and its start point: the cells of the corner samples bound the rest,
    /// the samples being an affine grid and the cell index monotone.
    fn cell_bounds(
        &self,
        map: &TrayHeightmap,
        pose: (f64, f64, f64),
    ) -> (usize, usize, usize, usize) {
        let (x, y, yaw) = pose;
        let (cy, sy) = (yaw.cos(), yaw.sin());
        let ends = |v: &[f64]| {
            [
                v.first().copied().unwrap_or(0.0),
                v.last().copied().unwrap_or(0.0),
            ]
        };
        let mut bounds = {
            let (i, j) = map.cell_of(x, y);
            (i, j, i, j)
        };
        for a in ends(&self.along) {
            for b in ends(&self.across) {
                let (i, j) = map.cell_of(x + a * cy - b * sy, y + a * sy + b * cy);
                bounds = (
                    bounds.0.min(i),
                    bounds.1.min(j),
                    bounds.2.max(i),
                    bounds.3.max(j),
                );
            }
        }
        bounds
    }

    /// Whether any sample of the patch at `pose` (or its start point)
    /// falls in a map cell where `set(i, j)` holds (the cell below and
    /// left of the sample, so `set` should cover the bilinear neighbour
    /// too). `any_in(i0, j0, i1, j1)` says whether the box of cells may
    /// hold one, so a patch far from every set cell is ruled out at once.
    pub(crate) fn touches(
        &self,
        map: &TrayHeightmap,
        pose: (f64, f64, f64),
        any_in: impl Fn(usize, usize, usize, usize) -> bool,
        set: impl Fn(usize, usize) -> bool,
    ) -> bool {
        let (i0, j0, i1, j1) = self.cell_bounds(map, pose);
        if !any_in(i0, j0, i1, j1) {
            return false;
        }
        let (i, j) = map.cell_of(pose.0, pose.1);
        set(i, j)
            || self.points(pose).any(|(qx, qy)| {
                let (i, j) = map.cell_of(qx, qy);
                set(i, j)
            })
    }

    /// Crops the patch at `pose` into one patch's slices: the samples of
    /// `points` weighted as `TrayHeightmap::sample_all` weighs them, bit
    /// for bit, read from `cells` (height and colour of each cell side by
    /// side, one cache line for the four a sample reads on a row).
    fn crop_one(
        &self,
        map: &TrayHeightmap,
        cells: &[[f32; 4]],
        pose: (f64, f64, f64),
        rgb: &mut [u8],
        depth: &mut [f32],
    ) {
        let origin = map.height_at(pose.0, pose.1);
        let (x, y, yaw) = pose;
        let (cy, sy) = (yaw.cos(), yaw.sin());
        // The products `points` takes, each computed once: the same bits.
        let across: Vec<(f64, f64)> = self.across.iter().map(|b| (b * sy, b * cy)).collect();
        let n = across.len();
        // One row's cell coordinates first, as `bilinear` computes them
        // (the same operations in the same order: the same bits), in
        // plain arrays the compiler can vectorise (the divisions are
        // most of a sample's arithmetic).
        let (mut u, mut v) = (vec![0.0f64; n], vec![0.0f64; n]);
        let (ox, oy, cell) = (map.origin[0], map.origin[1], map.cell);
        let (umax, vmax) = ((map.nx - 1) as f64, (map.ny - 1) as f64);
        for (row, a) in self.along.iter().enumerate() {
            let (row_x, row_y) = (x + a * cy, y + a * sy);
            for ((u, v), &(b_sy, b_cy)) in u.iter_mut().zip(v.iter_mut()).zip(&across) {
                *u = ((row_x - b_sy - ox) / cell - 0.5).clamp(0.0, umax);
                *v = ((row_y + b_cy - oy) / cell - 0.5).clamp(0.0, vmax);
            }
            let rgb = &mut rgb[row * n * 3..(row + 1) * n * 3];
            let depth = &mut depth[row * n..(row + 1) * n];
            for (((&u, &v), rgb), depth) in u
                .iter()
                .zip(&v)
                .zip(rgb.chunks_exact_mut(3))
                .zip(depth.iter_mut())
            {
                let s = map.blend(cells, u, v);
                for ch in 0..3 {
                    rgb[ch] = (s[ch + 1].clamp(0.0, 255.0) + 0.5) as u8;
                }
                *depth = s[0] - origin;
            }
        }
    }

    /// Crops the patch of `poses[n]` into slot `n` of `patches` wherever
    /// `crop[n]`, on every thread of rayon's pool (patches are independent).
    pub(crate) fn crop_where(
        &self,
        map: &TrayHeightmap,
        poses: &[(f64, f64, f64)],
        patches: &mut Patches,
        crop: &[bool],
    ) {
        use rayon::prelude::*;
        let px = self.along.len() * self.across.len();
        let cells: Vec<[f32; 4]> = map
            .height
            .iter()
            .zip(&map.rgb)
            .map(|(h, c)| [*h, c[0] as f32, c[1] as f32, c[2] as f32])
            .collect();
        patches
            .rgb
            .par_chunks_mut(px * 3)
            .zip(patches.depth.par_chunks_mut(px))
            .zip(poses.par_iter().zip(crop.par_iter()))
            .for_each(|((rgb, depth), (&pose, &crop))| {
                if crop {
                    self.crop_one(map, &cells, pose, rgb, depth);
                }
            });
    }
}

/// The surface height under a scoop's start point, as the robot measures
/// it before scooping.
pub fn start_height(map: &TrayHeightmap, x: f64, y: f64) -> f64 {
    map.height_at(x, y) as f64
}

/// Packs every patch into a scoop_msgs/PatchBatch (rgb8_depth16, 0.1 mm
/// units), in grid order.
pub fn to_patch_batch(
    patches: &Patches,
    poses: &[(f64, f64, f64)],
    header: scoop_msgs::std_msgs::Header,
    observation_id: u64,
) -> scoop_msgs::msg::PatchBatch {
    encode_patches(patches, poses, header, observation_id, None)
}

/// Packs only the patches at `changed` (grid positions, ascending): the
/// others are those of observation `base`, byte for byte (a scoop moves
/// the ground under about half of them; the batch halves with it).
pub fn to_patch_delta(
    patches: &Patches,
    poses: &[(f64, f64, f64)],
    header: scoop_msgs::std_msgs::Header,
    observation_id: u64,
    base: u64,
    changed: &[usize],
) -> scoop_msgs::msg::PatchBatch {
    encode_patches(
        patches,
        poses,
        header,
        observation_id,
        Some((base, changed)),
    )
}

fn encode_patches(
    patches: &Patches,
    poses: &[(f64, f64, f64)],
    header: scoop_msgs::std_msgs::Header,
    observation_id: u64,
    delta: Option<(u64, &[usize])>,
) -> scoop_msgs::msg::PatchBatch {
    const DEPTH_SCALE: f32 = 1e-4;
    let g = patches.geometry.unwrap_or(PatchGeometry {
        rows: 0,
        cols: 0,
        length: 0.0,
        width: 0.0,
    });
    let px = g.rows * g.cols;
    let all: Vec<usize>;
    let which: &[usize] = match delta {
        Some((_, changed)) => changed,
        None => {
            all = (0..patches.count).collect();
            &all
        }
    };
    let mut data = vec![0u8; which.len() * px * 5];
    {
        use rayon::prelude::*;
        data.par_chunks_exact_mut((px * 5).max(1))
            .zip(which.par_iter())
            .for_each(|(out, &p)| {
                let (rgb_out, depth_out) = out.split_at_mut(px * 3);
                rgb_out.copy_from_slice(&patches.rgb[p * px * 3..(p + 1) * px * 3]);
                for (o, d) in depth_out
                    .chunks_exact_mut(2)
                    .zip(&patches.depth[p * px..(p + 1) * px])
                {
                    let q = (d / DEPTH_SCALE)
                        .round()
                        .clamp(i16::MIN as f32, i16::MAX as f32) as i16;
                    o.copy_from_slice(&q.to_le_bytes());
                }
            });
    }
    scoop_msgs::msg::PatchBatch {
        header,
        observation_id,
        base_observation_id: delta.map_or(0, |d| d.0),
        patch_index: delta.map_or(vec![], |d| d.1.iter().map(|&p| p as u32).collect()),
        x: which.iter().map(|&p| poses[p].0).collect(),
        y: which.iter().map(|&p| poses[p].1).collect(),
        yaw: which.iter().map(|&p| poses[p].2).collect(),
        rows: g.rows as u32,
        cols: g.cols as u32,
        length: g.length,
        width: g.width,
        encoding: scoop_msgs::msg::PatchBatch::ENCODING_RGB8_DEPTH16.to_string(),
        depth_scale: DEPTH_SCALE,
        data,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix3, Rotation3, Translation3, UnitQuaternion};
    use scoop_core::CameraIntrinsics;

    /// A synthetic frame of a plane z = 0.05 + 0.1 x with colour = f(x), seen
    /// by a straight-down camera at 1 m.
    fn synthetic() -> (RgbdFrame, Isometry3<f64>) {
        let k = CameraIntrinsics {
            width: 640,
            height: 480,
            fx: 600.0,
            fy: 600.0,
            cx: 319.5,
            cy: 239.5,
        };
        let down = Rotation3::from_matrix_unchecked(Matrix3::new(
            1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0,
        ));
        let pose = Isometry3::from_parts(
            Translation3::new(0.45, 0.3, 1.0),
            UnitQuaternion::from_rotation_matrix(&down),
        );
        let mut rgb = vec![0u8; 640 * 480 * 3];
        let mut depth = vec![f32::NAN; 640 * 480];
        for v in 0..480 {
            for u in 0..640 {
                let xn = (u as f64 - k.cx) / k.fx;
                // Tray: x = 0.45 + xn z, height = 1 - z.
                // 1 - z = 0.05 + 0.1 (0.45 + xn z)  =>  z = 0.905 / (1 + 0.1 xn)
                let z = 0.905 / (1.0 + 0.1 * xn);
                let x = 0.45 + xn * z;
                depth[v * 640 + u] = z as f32;
                let c = (x * 255.0 / 0.9).clamp(0.0, 255.0) as u8;
                rgb[(v * 640 + u) * 3..(v * 640 + u) * 3 + 3].copy_from_slice(&[c, 100, 255 - c]);
            }
        }
        // Some dropouts that hole filling must cover.
        for v in 200..210 {
            for u in 300..330 {
                depth[v * 640 + u] = f32::NAN;
            }
        }
        (
            RgbdFrame {
                intrinsics: k,
                rgb,
                depth,
            },
            pose,
        )
    }

    fn config() -> PerceptionConfig {
        PerceptionConfig::load(
            &Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/perception.yaml"),
        )
        .unwrap()
    }

    #[test]
    fn heightmap_recovers_the_plane() {
        let (frame, pose) = synthetic();
        let map = TrayHeightmap::from_rgbd(&frame, &pose, &config().heightmap);
        for (x, y) in [(0.1, 0.1), (0.45, 0.3), (0.8, 0.5), (0.47, 0.33)] {
            let expected = 0.05 + 0.1 * x;
            assert!(
                (map.height_at(x, y) as f64 - expected).abs() < 1e-3,
                "at ({x}, {y}): {}",
                map.height_at(x, y)
            );
        }
    }

    #[test]
    fn crops_read_the_map_as_sample_all_does_bit_for_bit() {
        let (nx, ny) = (40, 30);
        let map = TrayHeightmap {
            origin: [0.01, -0.02],
            nx,
            ny,
            cell: 0.004,
            height: (0..nx * ny)
                .map(|k| ((k * 7919) % 1000) as f32 * 1e-4)
                .collect(),
            rgb: (0..nx * ny)
                .map(|k| [(k % 251) as u8, (k * 3 % 256) as u8, (k * 7 % 253) as u8])
                .collect(),
        };
        let geometry = PatchGeometry {
            rows: 8,
            cols: 6,
            length: 0.05,
            width: 0.03,
        };
        // Inside, across the edges (clamped) and at odd yaws.
        let poses = [
            (0.05, 0.03, 0.0),
            (0.0, -0.05, 2.3),
            (0.16, 0.1, -0.7),
            (0.3, 0.2, 3.9),
        ];
        let patches = crop_patches(&map, &poses, &geometry);
        let sampler = PatchSampler::new(&geometry);
        let px = geometry.rows * geometry.cols;
        for (n, &pose) in poses.iter().enumerate() {
            let origin = map.height_at(pose.0, pose.1);
            for (k, (qx, qy)) in sampler.points(pose).enumerate() {
                let (h, c) = map.sample_all(qx, qy);
                let at = n * px + k;
                assert_eq!(
                    patches.depth[at].to_bits(),
                    (h - origin).to_bits(),
                    "pose {n} sample {k}"
                );
                for ch in 0..3 {
                    assert_eq!(
                        patches.rgb[at * 3 + ch],
                        (c[ch].clamp(0.0, 255.0) + 0.5) as u8
                    );
                }
            }
        }
    }

    #[test]
    fn patches_start_at_the_scoop_and_follow_the_yaw() {
        let (frame, pose) = synthetic();
        let cfg = config();
        let map = TrayHeightmap::from_rgbd(&frame, &pose, &cfg.heightmap);
        let g = cfg.patch;
        let poses = [
            (0.4, 0.3, 0.0),
            (0.4, 0.3, std::f64::consts::PI),
            (0.4, 0.3, std::f64::consts::FRAC_PI_2),
        ];
        let p = crop_patches(&map, &poses, &g);
        let px = g.rows * g.cols;
        assert_eq!(
            (p.count, p.rgb.len(), p.depth.len()),
            (3, 3 * px * 3, 3 * px)
        );
        // Along +x the plane rises 0.1 per metre: the last row is ~0.1 * length higher.
        let last_row = (g.rows - 1) * g.cols + g.cols / 2;
        let expected = 0.1 * (g.length * (g.rows as f64 - 0.5) / g.rows as f64);
        assert!(
            (p.depth[last_row] as f64 - expected).abs() < 1e-3,
            "{}",
            p.depth[last_row]
        );
        // Facing -x it falls by the same amount; across +y it stays level.
        assert!((p.depth[px + last_row] as f64 + expected).abs() < 1e-3);
        assert!((p.depth[2 * px + last_row]).abs() < 1e-3);
        // Relative depth is zero at the start.
        assert!(p.depth[g.cols / 2].abs() < 2e-3);
        let msg = to_patch_batch(&p, &poses, Default::default(), 7);
        assert_eq!(msg.data.len(), 3 * px * 5);
        assert_eq!(
            (msg.rows as usize, msg.cols as usize, msg.observation_id),
            (g.rows, g.cols, 7)
        );
    }

    #[test]
    fn maps_patches_and_batches_do_not_depend_on_the_thread_count() {
        let (frame, pose) = synthetic();
        let cfg = config();
        let poses: Vec<(f64, f64, f64)> = (0..40)
            .map(|i| {
                (
                    0.1 + 0.018 * i as f64,
                    0.15 + 0.007 * i as f64,
                    0.4 * i as f64,
                )
            })
            .collect();
        let run = |threads: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| {
                    let map = TrayHeightmap::from_rgbd(&frame, &pose, &cfg.heightmap);
                    let patches = crop_patches(&map, &poses, &cfg.patch);
                    let batch = to_patch_batch(&patches, &poses, Default::default(), 1);
                    (map.height, map.rgb, patches, batch.data)
                })
        };
        let one = run(1);
        assert!(one == run(3), "one thread and three disagree");
        // Each slot holds its own pose's crop, as a crop of that pose alone.
        let alone = crop_patches(
            &TrayHeightmap::from_rgbd(&frame, &pose, &cfg.heightmap),
            &poses[17..18],
            &cfg.patch,
        );
        let px = cfg.patch.rows * cfg.patch.cols;
        assert_eq!(&one.2.depth[17 * px..18 * px], &alone.depth[..]);
    }

    #[test]
    fn bad_config_names_field() {
        let text = std::fs::read_to_string(
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/perception.yaml"),
        )
        .unwrap();
        let dir = std::env::temp_dir().join(format!("scoop_perc_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("p.yaml");
        std::fs::write(&path, text.replace("rows: 32", "rows: 2")).unwrap();
        let err = PerceptionConfig::load(&path).unwrap_err().to_string();
        assert!(err.contains("patch.rows") && err.contains("= 2"), "{err}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
