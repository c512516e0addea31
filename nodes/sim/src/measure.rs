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
/// region of interest, depth (NaN where the scoop is not seen).
/// Both views of one pose share the region of interest (it depends on the
/// pose only), so pixels correspond one to one.
struct ScoopView {
    u0: usize,
    v0: usize,
    w: usize,
    h: usize,
    depth: Vec<f64>,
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

/// Measures the volume (m^3) of a scoop holding `volume` of a material with
/// repose angle `repose_deg`: renders the empty scoop (averaged, as
/// recorded beforehand) and the loaded one with depth noise, back-projects
/// both and integrates the height difference over the opening.
pub fn measure_volume<R: Rng>(
    config: &SimConfig,
    camera: &Camera,
    volume: f64,
    repose_deg: f64,
    rng: &mut R,
) -> f64 {
    let cell = 0.002;
    let (nu, nv, empty_h) = contents_heights(config, 0.0, repose_deg, cell);
    let (_, _, full_h) = contents_heights(config, volume, repose_deg, cell);
    let projector = Projector::new(camera);
    let empty = view_scoop(config, &projector, &empty_h, nu, nv, cell);
    let full = view_scoop(config, &projector, &full_h, nu, nv, cell);
    let c = &config.camera;
    let table = GaussianTable::new(rng);
    let key: u64 = rng.random();
    let k = camera.intrinsics;
    let mut total = 0.0;
    for v in 0..empty.h {
        for u in 0..empty.w {
            let idx = v * empty.w + u;
            let (z_empty, z_full) = (empty.depth[idx], full.depth[idx]);
            if !z_empty.is_finite() || !z_full.is_finite() {
                continue;
            }
            let dz = z_full - c.depth_noise.z0;
            let sd = c.depth_noise.a + c.depth_noise.b * dz * dz;
            let noisy = z_full + sd * table.sample(key ^ idx as u64) as f64;
            let measured = (noisy / c.depth_quantum).round() * c.depth_quantum;
            let (pu, pv) = ((empty.u0 + u) as f64 + 0.5, (empty.v0 + v) as f64 + 0.5);
            let h_empty = projector.unproject(pu, pv, z_empty).z;
            let h_full = projector.unproject(pu, pv, measured).z;
            // The pixel's footprint on the scoop floor.
            let area = (z_empty / k.fx) * (z_empty / k.fy);
            // Signed: clipping at zero would turn depth noise into volume.
            total += (h_full - h_empty) * area;
        }
    }
    total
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
