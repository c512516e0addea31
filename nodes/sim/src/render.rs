//! RGB-D rendering of the tray by an overhead pinhole camera, with the
//! noise of a consumer depth camera (SIM_MODEL.md, "Rendering RGB-D").
//!
//! Cells (and plate and rock tops) are forward-splatted into a z-buffer
//! with Lambert shading. Albedo comes from per-material procedural
//! textures indexed by world position and the cell's disturbance counter,
//! so scooped areas look rearranged. Depth noise: axial sd
//! `a + b (z - z0)^2`, 1 mm quantisation, dropouts at depth edges and on
//! dark surfaces; colour: exposure and white-balance jitter, shot and read
//! noise from a Gaussian lookup table.

use nalgebra::{Isometry3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};
use rand::Rng;
use rayon::prelude::*;
use scoop_core::{CameraIntrinsics, RgbdFrame};

use crate::config::{CameraConfig, SimConfig};
use crate::material::{MaterialId, MaterialLibrary};
use crate::noise::hash64;
use crate::terrain::{Terrain, Visible};

/// An overhead camera: intrinsics and pose in the tray frame.
#[derive(Clone, Debug, PartialEq)]
pub struct Camera {
    pub intrinsics: CameraIntrinsics,
    pub tray_from_camera: Isometry3<f64>,
}

impl Camera {
    /// The configured camera, looking straight down (image right = tray +x,
    /// image down = tray -y), tilted by up to `tilt_jitter_deg`.
    pub fn from_config<R: Rng>(c: &CameraConfig, rng: &mut R) -> Self {
        let down = Rotation3::from_matrix_unchecked(nalgebra::Matrix3::new(
            1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0,
        ));
        let jitter = c.tilt_jitter_deg.to_radians();
        let tilt = Rotation3::from_euler_angles(
            rng.random_range(-jitter..=jitter),
            rng.random_range(-jitter..=jitter),
            0.0,
        );
        let rotation = UnitQuaternion::from_rotation_matrix(&(tilt * down));
        let translation = Translation3::new(c.position[0], c.position[1], c.position[2]);
        Self {
            intrinsics: c.intrinsics(),
            tray_from_camera: Isometry3::from_parts(translation, rotation),
        }
    }

    /// Pixel (u, v) and depth z of a tray point, if in front of the camera.
    #[inline]
    pub fn project(&self, p: &Point3<f64>) -> Option<(f64, f64, f64)> {
        let c = self.tray_from_camera.inverse_transform_point(p);
        (c.z > 1e-3).then(|| {
            let k = &self.intrinsics;
            (k.fx * c.x / c.z + k.cx, k.fy * c.y / c.z + k.cy, c.z)
        })
    }

    /// The tray point seen at pixel (u, v) with depth z.
    pub fn unproject(&self, u: f64, v: f64, z: f64) -> Point3<f64> {
        let k = &self.intrinsics;
        self.tray_from_camera.transform_point(&Point3::new(
            (u - k.cx) / k.fx * z,
            (v - k.cy) / k.fy * z,
            z,
        ))
    }
}

/// The camera's projection with its rotation as a matrix: what the
/// renderer's hot loop calls per surface element.
pub struct Projector {
    r: nalgebra::Matrix3<f64>,
    t: Vector3<f64>,
    k: CameraIntrinsics,
}

impl Projector {
    pub fn new(camera: &Camera) -> Self {
        Self {
            r: camera
                .tray_from_camera
                .rotation
                .to_rotation_matrix()
                .into_inner()
                .transpose(),
            t: camera.tray_from_camera.translation.vector,
            k: camera.intrinsics,
        }
    }

    #[inline]
    pub fn project(&self, p: &Point3<f64>) -> Option<(f64, f64, f64)> {
        let c = self.r * (p.coords - self.t);
        (c.z > 1e-3).then(|| {
            (
                self.k.fx * c.x / c.z + self.k.cx,
                self.k.fy * c.y / c.z + self.k.cy,
                c.z,
            )
        })
    }

    pub fn intrinsics(&self) -> CameraIntrinsics {
        self.k
    }

    /// The tray point seen at pixel (u, v) with depth z.
    #[inline]
    pub fn unproject(&self, u: f64, v: f64, z: f64) -> Point3<f64> {
        let c = Vector3::new(
            (u - self.k.cx) / self.k.fx * z,
            (v - self.k.cy) / self.k.fy * z,
            z,
        );
        Point3::from(self.r.transpose() * c + self.t)
    }
}

/// Standard normal samples, looked up by a cheap per-pixel hash: per-pixel
/// Box-Muller costs about four times as much.
pub struct GaussianTable {
    values: Vec<f32>,
}

impl GaussianTable {
    pub fn new<R: Rng>(rng: &mut R) -> Self {
        let values = (0..1 << 14)
            .map(|_| {
                let u1: f64 = rng.random::<f64>().max(1e-12);
                let u2: f64 = rng.random();
                ((-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()) as f32
            })
            .collect();
        Self { values }
    }

    #[inline]
    pub fn sample(&self, key: u64) -> f32 {
        self.at(hash64(key) as usize)
    }

    /// The entry selected by the low 14 bits of `bits`.
    #[inline]
    pub fn at(&self, bits: usize) -> f32 {
        self.values[bits & ((1 << 14) - 1)]
    }
}

const TRAY_WALL_RGB: [f64; 3] = [90.0, 95.0, 105.0];
const FLOOR_RGB: [f64; 3] = [150.0, 150.0, 150.0];
const TRAY_FLOOR_RGB: [f64; 3] = [70.0, 72.0, 78.0];

fn albedo(
    library: &MaterialLibrary,
    terrain: &Terrain,
    table: &GaussianTable,
    material: MaterialId,
    x: f64,
    y: f64,
    disturbance: u16,
) -> [f64; 3] {
    let m = library.get(material);
    let s = m.texture_scale;
    let (gx, gy) = ((x / s).floor() as i64 as u64, (y / s).floor() as i64 as u64);
    let key = terrain.seed
        ^ (material as u64) << 56
        ^ gx.wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ gy.wrapping_mul(0xC2B2_AE3D_27D4_EB4F)
        ^ (disturbance as u64) << 40;
    let grain = table.sample(key) as f64;
    let tint = table.sample(key ^ 0x5555) as f64;
    let sd = m.color.sd;
    [
        m.color.rgb[0] as f64 + sd * (grain + 0.3 * tint),
        m.color.rgb[1] as f64 + sd * grain,
        m.color.rgb[2] as f64 + sd * (grain - 0.3 * tint),
    ]
}

/// Writes one shaded surface element into a z-buffer.
#[allow(clippy::too_many_arguments)]
#[inline]
fn splat(
    camera: &Projector,
    zbuf: &mut [f32],
    color: &mut [[f32; 3]],
    p: Point3<f64>,
    rgb: [f64; 3],
    normal: Vector3<f64>,
    footprint_m: f64,
    light: &Vector3<f64>,
) {
    let k = camera.k;
    let (w, h) = (k.width as usize, k.height as usize);
    let Some((u, v, z)) = camera.project(&p) else {
        return;
    };
    let shade = 0.35 + 0.65 * normal.dot(light).max(0.0);
    // Wide enough to overlap the neighbouring elements (no holes), no wider.
    let half = (footprint_m * k.fx / z * 0.5 + 0.25).max(0.5);
    let (u0, u1) = (
        (u - half).floor().max(0.0) as usize,
        ((u + half).ceil().max(0.0) as usize).min(w),
    );
    let (v0, v1) = (
        (v - half).floor().max(0.0) as usize,
        ((v + half).ceil().max(0.0) as usize).min(h),
    );
    let zf = z as f32;
    let c = [
        (rgb[0] * shade) as f32,
        (rgb[1] * shade) as f32,
        (rgb[2] * shade) as f32,
    ];
    for pv in v0..v1 {
        for pu in u0..u1 {
            let idx = pv * w + pu;
            if zf < zbuf[idx] {
                zbuf[idx] = zf;
                color[idx] = c;
            }
        }
    }
}

/// Visible height and what is seen, per cell: the surface, then plates and
/// rocks rasterised over their own bounding boxes only.
fn visible_heights(terrain: &Terrain) -> (Vec<f64>, Vec<Visible>) {
    let (nx, ny) = (terrain.nx, terrain.ny);
    let mut top: Vec<f64> = (0..ny)
        .flat_map(|j| (0..nx).map(move |i| (i, j)))
        .map(|(i, j)| terrain.surface(i, j) as f64)
        .collect();
    let mut what = vec![Visible::Surface; nx * ny];
    let mut raster =
        |x0: f64, y0: f64, x1: f64, y1: f64, f: &dyn Fn(f64, f64) -> Option<f64>, v: Visible| {
            let c = terrain.cell;
            let (i0, j0) = (
                (x0 / c).floor().max(0.0) as usize,
                (y0 / c).floor().max(0.0) as usize,
            );
            let (i1, j1) = (
                ((x1 / c).ceil().max(0.0) as usize).min(nx),
                ((y1 / c).ceil().max(0.0) as usize).min(ny),
            );
            for j in j0..j1 {
                for i in i0..i1 {
                    let (x, y) = terrain.cell_center(i, j);
                    if let Some(h) = f(x, y) {
                        if h > top[j * nx + i] {
                            top[j * nx + i] = h;
                            what[j * nx + i] = v;
                        }
                    }
                }
            }
        };
    for (n, p) in terrain.plates.iter().enumerate() {
        let r = p.half_size[0].hypot(p.half_size[1]);
        raster(
            p.center[0] - r,
            p.center[1] - r,
            p.center[0] + r,
            p.center[1] + r,
            &|x, y| p.contains(x, y).then_some(p.top),
            Visible::Plate(n),
        );
    }
    for (n, rock) in terrain.rocks.iter().enumerate() {
        let r = rock.radii[0].max(rock.radii[1]);
        raster(
            rock.center[0] - r,
            rock.center[1] - r,
            rock.center[0] + r,
            rock.center[1] + r,
            &|x, y| rock.top_at(x, y),
            Visible::Rock(n),
        );
    }
    (top, what)
}

/// Renders the terrain as the camera sees it, with sensor noise from `rng`.
pub fn render<R: Rng>(
    terrain: &Terrain,
    library: &MaterialLibrary,
    camera: &Camera,
    config: &SimConfig,
    rng: &mut R,
) -> RgbdFrame {
    render_region(terrain, library, camera, config, None, rng)
}

/// A tray-frame box (x0, y0, x1, y1), m.
pub type TrayBox = (f64, f64, f64, f64);

/// The pixels that can see a tray box: its corners projected at the floor
/// and at the tray's wall height, with a pixel of margin.
fn pixel_box(
    projector: &Projector,
    b: TrayBox,
    wall: f64,
    w: usize,
    h: usize,
) -> (usize, usize, usize, usize) {
    let mut us = Vec::new();
    let mut vs = Vec::new();
    for (x, y) in [(b.0, b.1), (b.2, b.1), (b.0, b.3), (b.2, b.3)] {
        for z in [0.0, wall] {
            if let Some((u, v, _)) = projector.project(&Point3::new(x, y, z)) {
                us.push(u);
                vs.push(v);
            }
        }
    }
    let lo = |v: &[f64]| v.iter().copied().fold(f64::MAX, f64::min).floor() - 1.0;
    let hi = |v: &[f64]| v.iter().copied().fold(f64::MIN, f64::max).ceil() + 2.0;
    (
        lo(&us).max(0.0) as usize,
        lo(&vs).max(0.0) as usize,
        (hi(&us).max(0.0) as usize).min(w),
        (hi(&vs).max(0.0) as usize).min(h),
    )
}

/// Renders only what is needed to see `region` (a tray box): pixels that
/// can see it are exactly those of the full frame (same noise draws, and
/// every cell that can project into them is splatted); all other pixels
/// are left black with invalid depth. `None` renders the whole frame. A
/// training observation only needs its patch, so dataset generation renders
/// that region.
pub fn render_region<R: Rng>(
    terrain: &Terrain,
    library: &MaterialLibrary,
    camera: &Camera,
    config: &SimConfig,
    region: Option<TrayBox>,
    rng: &mut R,
) -> RgbdFrame {
    render_clean(terrain, library, camera, config, region).with_noise(&config.camera, rng)
}

/// What the camera would see without sensor noise: depth along the
/// optical axis and linear colour per pixel, and the pixel box they fill.
/// It changes only with the terrain (and camera), so a node that renders
/// frame after frame of a still terrain keeps it and draws noise alone.
#[derive(Clone, Debug, PartialEq)]
pub struct CleanImage {
    zbuf: Vec<f32>,
    color: Vec<[f32; 3]>,
    width: usize,
    height: usize,
    roi: (usize, usize, usize, usize),
}

impl CleanImage {
    /// A frame of it with fresh sensor noise (exposure, white balance,
    /// shot and read noise, axial depth noise, dropouts) from `rng`.
    pub fn with_noise<R: Rng>(&self, c: &CameraConfig, rng: &mut R) -> RgbdFrame {
        apply_noise(
            &self.zbuf,
            &self.color,
            self.width,
            self.height,
            self.roi,
            c,
            rng,
        )
    }
}

/// The noise-free image of the terrain (or of `region` of it) as `camera`
/// sees it.
pub fn render_clean(
    terrain: &Terrain,
    library: &MaterialLibrary,
    camera: &Camera,
    config: &SimConfig,
    region: Option<TrayBox>,
) -> CleanImage {
    let k = camera.intrinsics;
    let (w, h) = (k.width as usize, k.height as usize);
    let light = Vector3::new(0.3, 0.2, 1.0).normalize();
    // Texture noise is a function of the terrain (its seed), not of the
    // frame: the same grains look the same in every frame.
    let texture = GaussianTable::new(&mut crate::noise::rng(terrain.seed, 77));

    // Visible height of every cell once (rocks and plates included).
    let (nx, ny) = (terrain.nx, terrain.ny);
    let (top, what) = visible_heights(terrain);
    let cell = terrain.cell;
    let projector = Projector::new(camera);
    // The tallest thing in view bounds the parallax (berms can outgrow the walls).
    let wall = top.iter().copied().fold(config.tray.wall_height, f64::max);
    let roi = region.map_or((0, 0, w, h), |b| pixel_box(&projector, b, wall, w, h));
    // Cells that can project into the ROI: a point at height z appears
    // displaced from its floor position by r z / (H - z), r its distance
    // from the nadir; grow the box by the largest such shift.
    let (ci0, cj0, ci1, cj1) = match region {
        None => (0, 0, nx, ny),
        Some(b) => {
            let cam = camera.tray_from_camera.translation.vector;
            let r = [(b.0, b.1), (b.2, b.1), (b.0, b.3), (b.2, b.3)]
                .iter()
                .map(|(x, y)| (x - cam.x).hypot(y - cam.y))
                .fold(0.0, f64::max);
            let m = r * wall / (cam.z - wall).max(0.05) + 2.0 * cell;
            let c = |v: f64, n: usize| ((v / cell).floor().max(0.0) as usize).min(n);
            (
                c(b.0 - m, nx),
                c(b.1 - m, ny),
                (c(b.2 + m, nx) + 1).min(nx),
                (c(b.3 + m, ny) + 1).min(ny),
            )
        }
    };
    // Splat the terrain in row bands on all cores, each into its own
    // z-buffer, then merge: same result as one pass, in any thread count.
    // Inside a parallel caller (dataset generation runs terrains on every
    // core) extra bands only cost buffers: render in one band there.
    let bands = if rayon::current_thread_index().is_some() {
        1
    } else {
        rayon::current_num_threads().clamp(1, 8)
    };
    let band_rows = (cj1 - cj0).div_ceil(bands);
    let partial: Vec<(Vec<f32>, Vec<[f32; 3]>)> = (0..bands)
        .into_par_iter()
        .map(|b| {
            let mut zb = vec![f32::INFINITY; w * h];
            let mut cb = vec![[0f32; 3]; w * h];
            for j in cj0 + b * band_rows..(cj0 + (b + 1) * band_rows).min(cj1) {
                for i in ci0..ci1 {
                    let idx = j * nx + i;
                    let (x, y) = terrain.cell_center(i, j);
                    let hz = |a: usize, b: usize| top[b.min(ny - 1) * nx + a.min(nx - 1)];
                    let dhdx = (hz(i + 1, j) - hz(i.saturating_sub(1), j)) / (2.0 * cell);
                    let dhdy = (hz(i, j + 1) - hz(i, j.saturating_sub(1))) / (2.0 * cell);
                    let normal = Vector3::new(-dhdx, -dhdy, 1.0).normalize();
                    let rgb = match what[idx] {
                        Visible::Surface => match terrain.top_material(i, j) {
                            Some(m) => albedo(
                                library,
                                terrain,
                                &texture,
                                m,
                                x,
                                y,
                                terrain.disturbance[idx],
                            ),
                            None => match terrain.base_material[idx] {
                                Some(m) => albedo(library, terrain, &texture, m, x, y, 0),
                                None => TRAY_FLOOR_RGB,
                            },
                        },
                        Visible::Plate(n) => albedo(
                            library,
                            terrain,
                            &texture,
                            terrain.plates[n].material,
                            x,
                            y,
                            0,
                        ),
                        Visible::Rock(n) => albedo(
                            library,
                            terrain,
                            &texture,
                            terrain.rocks[n].material,
                            x + n as f64,
                            y,
                            0,
                        ),
                    };
                    splat(
                        &projector,
                        &mut zb,
                        &mut cb,
                        Point3::new(x, y, top[idx]),
                        rgb,
                        normal,
                        cell * 1.05,
                        &light,
                    );
                }
            }
            (zb, cb)
        })
        .collect();
    let mut partial = partial.into_iter();
    let (mut zbuf, mut color) = partial
        .next()
        .unwrap_or_else(|| (vec![f32::INFINITY; w * h], vec![[0f32; 3]; w * h]));
    for (zb, cb) in partial {
        for k in 0..w * h {
            if zb[k] < zbuf[k] {
                zbuf[k] = zb[k];
                color[k] = cb[k];
            }
        }
    }
    let mut splat_rim = |p: Point3<f64>, rgb: [f64; 3], normal: Vector3<f64>, footprint: f64| {
        splat(
            &projector, &mut zbuf, &mut color, p, rgb, normal, footprint, &light,
        )
    };
    // Tray walls: a 1 cm rim at wall height around the tray.
    let (lx, ly) = (nx as f64 * cell, ny as f64 * cell);
    let wall = config.tray.wall_height;
    let rim = 0.01;
    let step = cell * 1.5;
    let mut s = -rim;
    while s < lx + rim {
        for (x, y) in [(s, -rim / 2.0), (s, ly + rim / 2.0)] {
            splat_rim(
                Point3::new(x, y, wall),
                TRAY_WALL_RGB,
                Vector3::z(),
                step * 1.2,
            );
        }
        s += step;
    }
    let mut s = -rim;
    while s < ly + rim {
        for (x, y) in [(-rim / 2.0, s), (lx + rim / 2.0, s)] {
            splat_rim(
                Point3::new(x, y, wall),
                TRAY_WALL_RGB,
                Vector3::z(),
                step * 1.2,
            );
        }
        s += step;
    }

    // Background: the lab floor 5 cm below the tray's base.
    let floor_z = -0.05;
    let cam_origin = camera.tray_from_camera.translation.vector;
    for v in roi.1..roi.3 {
        for u in roi.0..roi.2 {
            let idx = v * w + u;
            if zbuf[idx].is_finite() {
                continue;
            }
            let ray = projector.unproject(u as f64, v as f64, 1.0).coords - cam_origin;
            if ray.z < -1e-6 {
                let t = (floor_z - cam_origin.z) / ray.z;
                zbuf[idx] = t as f32; // depth along the optical axis is t for unit-z rays
                color[idx] = [
                    FLOOR_RGB[0] as f32,
                    FLOOR_RGB[1] as f32,
                    FLOOR_RGB[2] as f32,
                ];
            }
        }
    }

    CleanImage {
        zbuf,
        color,
        width: w,
        height: h,
        roi,
    }
}

fn apply_noise<R: Rng>(
    zbuf: &[f32],
    color: &[[f32; 3]],
    w: usize,
    h: usize,
    roi: (usize, usize, usize, usize),
    c: &CameraConfig,
    rng: &mut R,
) -> RgbdFrame {
    let table = GaussianTable::new(rng);
    let frame_key: u64 = rng.random();
    let gain = 1.0 + c.exposure_jitter as f32 * table.sample(frame_key ^ 1);
    let balance: [f32; 3] = [0, 1, 2]
        .map(|ch| 1.0 + c.white_balance_jitter as f32 * table.sample(frame_key ^ (10 + ch)));
    let mut rgb = vec![0u8; w * h * 3];
    let mut depth = vec![f32::NAN; w * h];
    let quantum = c.depth_quantum as f32;
    // Rows in parallel; every draw is keyed by the pixel, so the frame is
    // the same whatever the thread count.
    rgb.par_chunks_mut(w * 3)
        .zip(depth.par_chunks_mut(w))
        .enumerate()
        .for_each(|(v, (rgb_row, depth_row))| {
            if v < roi.1 || v >= roi.3 {
                return;
            }
            for u in roi.0..roi.2 {
                let idx = v * w + u;
                // One hash per pixel; its bit fields index the Gaussian table
                // for the three colour channels and the depth, and give the
                // dropout draw.
                let bits = hash64(frame_key ^ ((idx as u64) << 8));
                let z = zbuf[idx];
                let luminance = 0.3 * color[idx][0] + 0.59 * color[idx][1] + 0.11 * color[idx][2];
                for ch in 0..3 {
                    let dn = (color[idx][ch] * gain * balance[ch]).max(0.0);
                    let sd = c.read_noise as f32 + c.shot_noise as f32 * dn.sqrt();
                    let noisy = dn + sd * table.at((bits >> (14 * ch)) as usize);
                    // +0.5 then truncate: round-half-up without a libm call.
                    rgb_row[u * 3 + ch] = (noisy.clamp(0.0, 255.0) + 0.5) as u8;
                }
                if !z.is_finite() {
                    continue;
                }
                // Dropouts on dark surfaces and at depth edges.
                let u01 = (bits >> 56) as f32 / 256.0;
                let edge = [
                    (u.wrapping_sub(1), v),
                    (u + 1, v),
                    (u, v.wrapping_sub(1)),
                    (u, v + 1),
                ]
                .iter()
                .any(|&(a, b)| a < w && b < h && (zbuf[b * w + a] - z).abs() > 0.02);
                if (luminance < 60.0 && u01 < c.dark_dropout as f32)
                    || (edge && u01 < c.edge_dropout as f32)
                {
                    continue;
                }
                let dz = z - c.depth_noise.z0 as f32;
                let sd = c.depth_noise.a as f32 + c.depth_noise.b as f32 * dz * dz;
                let noisy = z + sd * table.at((bits >> 42) as usize);
                depth_row[u] = ((noisy / quantum + 0.5) as i32) as f32 * quantum;
            }
        });
    RgbdFrame {
        intrinsics: c.intrinsics(),
        rgb,
        depth,
    }
}
