//! Angle-of-repose relaxation: slopes steeper than a material's repose
//! angle flow downhill, moving the top material with its identity.
//!
//! Per iteration, each cell in random order passes to every lower
//! 4-neighbour `0.5 * (dh - dx tan psi) / 4` of its top layer, where psi is
//! the repose angle of the material on top (SIM_MODEL.md). Rigid bases and
//! plates do not move.

use rand::seq::SliceRandom;
use rand::Rng;

use crate::material::{MaterialKind, MaterialLibrary};
use crate::terrain::Terrain;

/// Relaxes cells of `window` (i0, j0, i1, j1 exclusive) for up to
/// `iterations` sweeps; stops early once nothing moves. Returns the sweeps run.
pub fn relax_region<R: Rng>(
    terrain: &mut Terrain,
    library: &MaterialLibrary,
    window: (usize, usize, usize, usize),
    iterations: usize,
    rng: &mut R,
) -> usize {
    let (i0, j0) = (window.0, window.1);
    let (i1, j1) = (window.2.min(terrain.nx), window.3.min(terrain.ny));
    let mut order: Vec<(usize, usize)> = (j0..j1).flat_map(|j| (i0..i1).map(move |i| (i, j))).collect();
    let tan_of: Vec<f32> = terrain.materials.iter().map(|m| m.repose_deg.to_radians().tan() as f32).collect();
    let dx = terrain.cell as f32;
    for sweep in 0..iterations {
        order.shuffle(rng);
        let mut moved = 0.0f32;
        for &(i, j) in &order {
            let Some(m) = terrain.top_material(i, j) else { continue };
            if library.get(m).kind != MaterialKind::Granular {
                continue;
            }
            let limit = dx * tan_of[m as usize];
            let h = terrain.surface(i, j);
            let available = terrain.layers(i, j).last().map_or(0.0, |l| l.thickness);
            let neighbours = [
                (i.wrapping_sub(1), j),
                (i + 1, j),
                (i, j.wrapping_sub(1)),
                (i, j + 1),
            ];
            let mut flows = [0.0f32; 4];
            let mut total = 0.0;
            for (n, &(a, b)) in neighbours.iter().enumerate() {
                if a >= terrain.nx || b >= terrain.ny {
                    continue;
                }
                let excess = h - terrain.surface(a, b) - limit;
                if excess > 0.0 {
                    flows[n] = 0.5 * excess / 4.0;
                    total += flows[n];
                }
            }
            if total <= 1e-7 {
                continue;
            }
            let scale = if total > available { available / total } else { 1.0 };
            for (n, &(a, b)) in neighbours.iter().enumerate() {
                let dz = flows[n] * scale;
                if dz > 0.0 {
                    // Deposit exactly what was taken, per material, in case
                    // rounding reached into the layer below.
                    let mut taken = [(0u8, 0.0f32); 2];
                    let mut n_taken = 0;
                    moved += terrain.remove_top(i, j, dz, |mat, t| {
                        if n_taken < 2 {
                            taken[n_taken] = (mat, t);
                            n_taken += 1;
                        } else {
                            taken[1].1 += t;
                        }
                    });
                    for &(mat, t) in &taken[..n_taken] {
                        terrain.deposit(a, b, mat, t);
                    }
                }
            }
        }
        if moved < 1e-6 {
            return sweep + 1;
        }
    }
    iterations
}
