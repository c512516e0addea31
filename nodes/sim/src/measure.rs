//! Measuring the scooped volume from depth, as on the robot: the arm holds
//! the scoop at a fixed pose under the camera, a depth image is taken, and
//! the volume is the integral of the height above the empty scoop's height
//! map (recorded beforehand at the same pose) over the scoop's opening.

use nalgebra::Point3;
use rand::Rng;

use crate::config::SimConfig;
use crate::render::{Camera, GaussianTable, Projector};

/// The scoop's contents as a height field over its opening: a heap of the
/// given volume whose flanks stand at the repose angle, capped a little
/// above the walls, found by bisection on the heap's crest height.
pub fn contents_heights(
    config: &SimConfig,
    volume: f64,
    repose_deg: f64,
    cell: f64,
) -> (usize, usize, Vec<f64>) {
    let (l, w) = (config.scoop.length, config.scoop.width);
    let (nu, nv) = ((l / cell).round() as usize, (w / cell).round() as usize);
    let cap = config.scoop.wall_height + 0.01;
    let slope = repose_deg.to_radians().tan();
    let field = |crest: f64| -> Vec<f64> {
        (0..nv)
            .flat_map(|b| (0..nu).map(move |a| (a, b)))
            .map(|(a, b)| {
                let (du, dv) = (
                    (a as f64 + 0.5) * cell - l / 2.0,
                    (b as f64 + 0.5) * cell - w / 2.0,
                );
                (crest - slope * (du * du + dv * dv).sqrt()).clamp(0.0, cap)
            })
            .collect()
    };
    let vol = |crest: f64| field(crest).iter().sum::<f64>() * cell * cell;
    if volume <= 0.0 {
        return (nu, nv, vec![0.0; nu * nv]);
    }
    let (mut lo, mut hi) = (0.0, cap + slope * (l + w));
    for _ in 0..50 {
        let mid = 0.5 * (lo + hi);
        if vol(mid) < volume {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    (nu, nv, field(hi))
}

/// A depth view of the scoop at the measurement pose: per pixel of the
/// region of interest (`u0, v0` its corner in the camera image, `w x h`
/// its size), depth along the optical axis (NaN where the scoop is not
/// seen). The region depends on the pose only, so views of one pose
/// correspond pixel for pixel.
#[derive(Clone, Debug, PartialEq)]
pub struct ScoopView {
    pub u0: usize,
    pub v0: usize,
    pub w: usize,
    pub h: usize,
    pub depth: Vec<f64>,
}

impl ScoopView {
    /// The view as a whole camera image (row-major, metres), NaN outside
    /// the region and where the scoop is not seen: what a depth camera
    /// looking at the held scoop reports, the background masked.
    pub fn to_image(&self, width: usize, height: usize) -> Vec<f32> {
        let mut image = vec![f32::NAN; width * height];
        for v in 0..self.h.min(height.saturating_sub(self.v0)) {
            for u in 0..self.w.min(width.saturating_sub(self.u0)) {
                image[(self.v0 + v) * width + self.u0 + u] = self.depth[v * self.w + u] as f32;
            }
        }
        image
    }

    /// The same region of a whole camera image (as [`Self::to_image`] lays it out).
    pub fn from_image(like: &ScoopView, image: &[f32], width: usize) -> Option<ScoopView> {
        let mut depth = Vec::with_capacity(like.w * like.h);
        for v in 0..like.h {
            for u in 0..like.w {
                depth.push(*image.get((like.v0 + v) * width + like.u0 + u)? as f64);
            }
        }
        Some(ScoopView { depth, ..*like })
    }
}

fn view_scoop(
    config: &SimConfig,
    camera: &Projector,
    heights: &[f64],
    nu: usize,
    nv: usize,
    cell: f64,
) -> ScoopView {
    let (l, w) = (config.scoop.length, config.scoop.width);
    let [px, py, pz] = config.measurement.pose;
    // Region of interest: the projected scoop opening plus a margin.
    let corners = [
        (-l / 2.0, -w / 2.0),
        (l / 2.0, w / 2.0),
        (-l / 2.0, w / 2.0),
        (l / 2.0, -w / 2.0),
    ];
    let projected: Vec<(f64, f64)> = corners
        .iter()
        .filter_map(|(du, dv)| {
            camera
                .project(&Point3::new(px + du, py + dv, pz))
                .map(|(u, v, _)| (u, v))
        })
        .collect();
    let k = camera.intrinsics();
    let u0 = projected
        .iter()
        .map(|p| p.0)
        .fold(f64::MAX, f64::min)
        .floor()
        .max(0.0) as usize;
    let v0 = projected
        .iter()
        .map(|p| p.1)
        .fold(f64::MAX, f64::min)
        .floor()
        .max(0.0) as usize;
    let u1 = (projected
        .iter()
        .map(|p| p.0)
        .fold(f64::MIN, f64::max)
        .ceil() as usize
        + 1)
    .min(k.width as usize);
    let v1 = (projected
        .iter()
        .map(|p| p.1)
        .fold(f64::MIN, f64::max)
        .ceil() as usize
        + 1)
    .min(k.height as usize);
    let (vw, vh) = (u1.saturating_sub(u0), v1.saturating_sub(v0));
    let mut depth = vec![f64::INFINITY; vw * vh];
    // Splat the contents surface (or the scoop floor) finely enough to cover
    // every pixel of the opening.
    let sub = 3;
    for b in 0..nv * sub {
        for a in 0..nu * sub {
            let (ca, cb) = (a / sub, b / sub);
            let hgt = heights[cb * nu + ca];
            let (du, dv) = (
                (a as f64 + 0.5) * cell / sub as f64 - l / 2.0,
                (b as f64 + 0.5) * cell / sub as f64 - w / 2.0,
            );
            if let Some((u, v, z)) = camera.project(&Point3::new(px + du, py + dv, pz + hgt)) {
                let (iu, iv) = (
                    u.floor() as isize - u0 as isize,
                    v.floor() as isize - v0 as isize,
                );
                if iu >= 0 && iv >= 0 && (iu as usize) < vw && (iv as usize) < vh {
                    let idx = iv as usize * vw + iu as usize;
                    depth[idx] = depth[idx].min(z);
                }
            }
        }
    }
    for d in &mut depth {
        if !d.is_finite() {
            *d = f64::NAN;
        }
    }
    ScoopView {
        u0,
        v0,
        w: vw,
        h: vh,
        depth,
    }
}

/// The empty scoop at the measurement pose, noise-free (the reference a
/// measurement subtracts; on the robot, the average of many frames
/// recorded beforehand).
pub fn empty_scoop_view(config: &SimConfig, camera: &Camera) -> ScoopView {
    let cell = MEASURE_CELL;
    let (nu, nv, empty_h) = contents_heights(config, 0.0, 0.0, cell);
    view_scoop(config, &Projector::new(camera), &empty_h, nu, nv, cell)
}

/// The scoop holding `volume` of a material with repose angle
/// `repose_deg`, as the depth camera measures it: the heap rendered at the
/// measurement pose, with the camera's axial noise and depth quantum.
pub fn scoop_depth_view<R: Rng>(
    config: &SimConfig,
    camera: &Camera,
    volume: f64,
    repose_deg: f64,
    rng: &mut R,
) -> ScoopView {
    let cell = MEASURE_CELL;
    let (nu, nv, full_h) = contents_heights(config, volume, repose_deg, cell);
    let mut view = view_scoop(config, &Projector::new(camera), &full_h, nu, nv, cell);
    let c = &config.camera;
    let table = GaussianTable::new(rng);
    let key: u64 = rng.random();
    for (idx, z) in view.depth.iter_mut().enumerate() {
        if !z.is_finite() {
            continue;
        }
        let dz = *z - c.depth_noise.z0;
        let sd = c.depth_noise.a + c.depth_noise.b * dz * dz;
        let noisy = *z + sd * table.sample(key ^ idx as u64) as f64;
        *z = (noisy / c.depth_quantum).round() * c.depth_quantum;
    }
    view
}

/// The volume (m^3) between a measured view of the loaded scoop and the
/// empty scoop's: back-project both per pixel and integrate the height
/// difference over the pixels' footprints on the scoop floor.
pub fn volume_between(camera: &Camera, empty: &ScoopView, measured: &ScoopView) -> f64 {
    let projector = Projector::new(camera);
    let k = camera.intrinsics;
    let mut total = 0.0;
    for v in 0..empty.h.min(measured.h) {
        for u in 0..empty.w.min(measured.w) {
            let idx = v * empty.w + u;
            let (z_empty, z_full) = (empty.depth[idx], measured.depth[idx]);
            if !z_empty.is_finite() || !z_full.is_finite() {
                continue;
            }
            let (pu, pv) = ((empty.u0 + u) as f64 + 0.5, (empty.v0 + v) as f64 + 0.5);
            let h_empty = projector.unproject(pu, pv, z_empty).z;
            let h_full = projector.unproject(pu, pv, z_full).z;
            // The pixel's footprint on the scoop floor.
            let area = (z_empty / k.fx) * (z_empty / k.fy);
            // Signed: clipping at zero would turn depth noise into volume.
            total += (h_full - h_empty) * area;
        }
    }
    total
}

/// The material the scoop holds most of (by volume), if it holds any.
pub fn dominant_material(contents: &[f64]) -> Option<usize> {
    contents
        .iter()
        .enumerate()
        .filter(|(_, v)| **v > 0.0)
        .max_by(|a, b| a.1.total_cmp(b.1))
        .map(|(m, _)| m)
}

/// The repose angle (deg) the scoop's heap stands at: its dominant
/// material's on this terrain (35 deg when empty).
pub fn contents_repose(terrain: &crate::terrain::Terrain, contents: &[f64]) -> f64 {
    dominant_material(contents).map_or(35.0, |m| terrain.materials[m].repose_deg)
}

/// Grid (m) the contents' height field is rendered on.
const MEASURE_CELL: f64 = 0.002;

/// Measures the volume (m^3) of a scoop holding `volume` of a material with
/// repose angle `repose_deg`, as on the robot: the loaded scoop's depth
/// view ([`scoop_depth_view`]) against the empty scoop's
/// ([`empty_scoop_view`]).
pub fn measure_volume<R: Rng>(
    config: &SimConfig,
    camera: &Camera,
    volume: f64,
    repose_deg: f64,
    rng: &mut R,
) -> f64 {
    let empty = empty_scoop_view(config, camera);
    let measured = scoop_depth_view(config, camera, volume, repose_deg, rng);
    volume_between(camera, &empty, &measured)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::noise::rng;

    #[test]
    fn heap_integrates_to_its_volume() {
        let cfg = SimConfig::shipped().unwrap();
        for v in [1e-6, 30e-6, 120e-6, 250e-6] {
            let (_, _, h) = contents_heights(&cfg, v, 35.0, 0.002);
            let got: f64 = h.iter().sum::<f64>() * 0.002 * 0.002;
            assert!((got - v).abs() < 0.01 * v + 1e-8, "{got} vs {v}");
        }
    }

    #[test]
    fn measured_volume_matches_the_load_within_a_few_percent() {
        let cfg = SimConfig::shipped().unwrap();
        let camera = Camera::from_config(&cfg.camera, &mut rng(3, 1));
        for (i, v) in [0.0, 20e-6, 80e-6, 200e-6].into_iter().enumerate() {
            let m = measure_volume(&cfg, &camera, v, 33.0, &mut rng(i as u64, 9));
            assert!(
                (m - v).abs() < 0.08 * v + 3e-6,
                "true {} cm3, measured {} cm3",
                v * 1e6,
                m * 1e6
            );
        }
    }
}
