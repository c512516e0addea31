//! What a camera cannot see of a granular bed but a scoop meets: clusters
//! of coarse grains buried at fixed places. On real ground the
//! arrangement of particles beneath the surface is set when the bed is
//! poured and stays until something disturbs it, so the same scoop on the
//! same undisturbed spot meets the same clusters, and a scoop a grain's
//! width away meets others. (The paper: outcomes vary because "the
//! arrangement and geometry of the particles beneath the surface" is not
//! observable.) A fresh random draw per physics step, as the simulator
//! had before, makes two scoops of one spot as different as two scoops of
//! different spots, which no bed does.
//!
//! The clusters are a Poisson point process in the tray, fixed by the
//! terrain's seed and the material: a lattice of cubes of side
//! `2 radius`, each holding a Poisson number of cluster centres at hashed
//! places. The blade's tip meets a cluster when its path passes within
//! `radius` of the centre, so the expected number met per metre of path
//! (`per_metre`, the material's jam rate) does not depend on the drag's
//! direction: a tube of radius r swept over a length L holds on average
//! density * pi r^2 L centres.

use nalgebra::Vector3;

use crate::material::MaterialId;
use crate::noise::{hash64, hash_unit};

/// One buried cluster: where it is, and uniforms in [0, 1) that fix its
/// size, grain count, height, extra resistance and the inclination of the
/// face the blade meets.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BuriedCluster {
    /// Which cluster it is (a scoop meets each once).
    pub key: u64,
    pub centre: Vector3<f64>,
    pub draws: [f64; 5],
}

/// The buried clusters of one material in one terrain.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BuriedClusters {
    seed: u64,
    /// m: the reach within which the blade's tip meets a centre.
    pub radius: f64,
    /// Expected centres per lattice cube.
    mean_per_cell: f64,
}

impl BuriedClusters {
    /// `per_metre`: clusters met per metre of blade path on average;
    /// `grain_size` (m) sets their reach (half a grain, 3 mm to 2 cm).
    pub fn new(terrain_seed: u64, material: MaterialId, grain_size: f64, per_metre: f64) -> Self {
        let radius = (grain_size / 2.0).clamp(0.003, 0.02);
        let side = 2.0 * radius;
        Self {
            seed: hash64(terrain_seed ^ hash64(0xB0_11ED ^ material as u64)),
            radius,
            // density = per_metre / (pi r^2); a cube holds density * side^3.
            mean_per_cell: per_metre.max(0.0) * side.powi(3)
                / (std::f64::consts::PI * radius * radius),
        }
    }

    fn side(&self) -> f64 {
        2.0 * self.radius
    }

    /// The centres in lattice cube (i, j, k).
    fn in_cell(&self, i: i64, j: i64, k: i64) -> impl Iterator<Item = BuriedCluster> + '_ {
        let cell = hash64(lattice_key(self.seed, [i, j, k]));
        // Poisson count by inversion of its CDF.
        let u = hash_unit(cell);
        let (mut n, mut p) = (0u64, (-self.mean_per_cell).exp());
        let mut cdf = p;
        while u > cdf && n < 64 {
            n += 1;
            p *= self.mean_per_cell / n as f64;
            cdf += p;
        }
        let side = self.side();
        (0..n).map(move |c| {
            let key = hash64(cell ^ c.wrapping_mul(0xA24B_AED4_963E_E407));
            let at = |s: u64| hash_unit(key ^ s);
            BuriedCluster {
                key,
                centre: Vector3::new(
                    (i as f64 + at(1)) * side,
                    (j as f64 + at(2)) * side,
                    (k as f64 + at(3)) * side,
                ),
                draws: [at(4), at(5), at(6), at(7), at(8)],
            }
        })
    }

    /// Clusters whose centre lies within `radius` of the segment from
    /// `from` to `to`, nearest to `from` first.
    pub fn along(&self, from: Vector3<f64>, to: Vector3<f64>) -> Vec<BuriedCluster> {
        if self.mean_per_cell <= 0.0 {
            return vec![];
        }
        let side = self.side();
        let r = self.radius;
        let lo = from.inf(&to).add_scalar(-r) / side;
        let hi = from.sup(&to).add_scalar(r) / side;
        let seg = to - from;
        let len2 = seg.norm_squared();
        let mut met: Vec<(f64, BuriedCluster)> = vec![];
        for i in lo.x.floor() as i64..=hi.x.floor() as i64 {
            for j in lo.y.floor() as i64..=hi.y.floor() as i64 {
                for k in lo.z.floor() as i64..=hi.z.floor() as i64 {
                    for c in self.in_cell(i, j, k) {
                        let t = if len2 > 0.0 {
                            ((c.centre - from).dot(&seg) / len2).clamp(0.0, 1.0)
                        } else {
                            0.0
                        };
                        if (from + seg * t - c.centre).norm() < r {
                            met.push((t, c));
                        }
                    }
                }
            }
        }
        met.sort_by(|a, b| a.0.total_cmp(&b.0));
        met.into_iter().map(|(_, c)| c).collect()
    }
}

/// The resistance of a granular bed varies with which grains the blade
/// meets: a unit-variance normal value per cube of side `spacing`
/// (the grain size, at least 5 mm), fixed by the terrain and material,
/// that the soil force's log-normal factor takes at the tip.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GrainForceField {
    seed: u64,
    spacing: f64,
}

impl GrainForceField {
    pub fn new(terrain_seed: u64, material: MaterialId, grain_size: f64) -> Self {
        Self {
            seed: hash64(terrain_seed ^ hash64(0xF0_4CE ^ material as u64)),
            spacing: grain_size.max(0.005),
        }
    }

    /// Standard normal at `p` (Box-Muller on two hashed uniforms).
    pub fn at(&self, p: Vector3<f64>) -> f64 {
        let c = p / self.spacing;
        let cell = hash64(lattice_key(
            self.seed,
            [c.x.floor() as i64, c.y.floor() as i64, c.z.floor() as i64],
        ));
        let u1 = hash_unit(cell).max(1e-300);
        let u2 = hash_unit(cell ^ 0x5DEE_CE66);
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

/// In [0, 1): a value fixed by a rock (its place, to 1 mm) and the
/// direction (one of 8) the blade meets it from: which of its faces, and
/// how steep, is part of the rock, not of the scoop.
pub fn rock_face_draw(terrain_seed: u64, centre: [f64; 3], yaw: f64) -> f64 {
    let q = |v: f64| (v * 1000.0).round() as i64;
    let sector =
        ((yaw.rem_euclid(std::f64::consts::TAU)) / std::f64::consts::FRAC_PI_4).round() as u64 % 8;
    hash_unit(
        lattice_key(hash64(terrain_seed ^ 0x0F_ACE), centre.map(q))
            ^ sector.wrapping_mul(0xA24B_AED4_963E_E407),
    )
}

/// `seed` mixed with a 3-D lattice cell's indices: the key of one cell of
/// a field fixed in the tray (hash it before use).
fn lattice_key(seed: u64, [i, j, k]: [i64; 3]) -> u64 {
    seed ^ (i as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ (j as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F)
        ^ (k as u64).wrapping_mul(0x1656_67B1_9E37_79F9)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_path_meets_the_material_rate_whatever_its_direction() {
        for (grain, per_metre) in [(0.007, 1.4), (0.075, 40.0)] {
            let clusters = BuriedClusters::new(11, 3, grain, per_metre);
            for yaw in [0.0f64, 0.3, std::f64::consts::FRAC_PI_4] {
                let dir = Vector3::new(yaw.cos(), yaw.sin(), -0.1).normalize();
                let (mut met, mut length) = (0usize, 0.0);
                for line in 0..400 {
                    let from = Vector3::new(0.1, 0.05 + 0.0013 * line as f64, 0.05);
                    let to = from + dir * 0.5;
                    met += clusters.along(from, to).len();
                    length += 0.5;
                }
                let rate = met as f64 / length;
                assert!(
                    (rate / per_metre - 1.0).abs() < 0.15,
                    "grain {grain}, yaw {yaw}: {rate:.2} per m, {per_metre} expected"
                );
            }
        }
    }

    #[test]
    fn clusters_are_fixed_by_the_terrain_and_material() {
        let a = BuriedClusters::new(5, 1, 0.03, 10.0);
        let (from, to) = (Vector3::new(0.2, 0.2, 0.04), Vector3::new(0.5, 0.25, 0.03));
        let first = a.along(from, to);
        assert!(!first.is_empty());
        assert_eq!(first, BuriedClusters::new(5, 1, 0.03, 10.0).along(from, to));
        // Split in two, the path meets the same clusters.
        let mid = (from + to) / 2.0;
        let mut halves = a.along(from, mid);
        let second: Vec<BuriedCluster> = a
            .along(mid, to)
            .into_iter()
            .filter(|c| !halves.contains(c))
            .collect();
        halves.extend(second);
        assert_eq!(halves, first);
        assert_ne!(BuriedClusters::new(6, 1, 0.03, 10.0).along(from, to), first);
        assert_ne!(BuriedClusters::new(5, 2, 0.03, 10.0).along(from, to), first);
        assert!(BuriedClusters::new(5, 1, 0.03, 0.0)
            .along(from, to)
            .is_empty());
    }

    #[test]
    fn the_grain_force_field_is_standard_normal_and_fixed_in_place() {
        let f = GrainForceField::new(3, 2, 0.01);
        let values: Vec<f64> = (0..20_000)
            .map(|k| f.at(Vector3::new(0.0137 * k as f64, 0.3, 0.04)))
            .collect();
        let mean = values.iter().sum::<f64>() / values.len() as f64;
        let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / values.len() as f64;
        assert!(
            mean.abs() < 0.03 && (var - 1.0).abs() < 0.05,
            "{mean} {var}"
        );
        let p = Vector3::new(0.21, 0.33, 0.05);
        assert_eq!(f.at(p), f.at(p + Vector3::repeat(0.001)));
        assert_eq!(f.at(p), GrainForceField::new(3, 2, 0.01).at(p));
        assert_ne!(f.at(p), GrainForceField::new(4, 2, 0.01).at(p));
    }

    #[test]
    fn a_rock_shows_the_same_face_to_the_same_approach() {
        let c = [0.3, 0.2, 0.05];
        let d = rock_face_draw(1, c, 0.1);
        assert_eq!(d, rock_face_draw(1, c, 0.1 + 1e-3));
        assert_ne!(d, rock_face_draw(1, c, 0.1 + std::f64::consts::PI));
        assert_ne!(d, rock_face_draw(1, [0.33, 0.2, 0.05], 0.1));
    }
}
