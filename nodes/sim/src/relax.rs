//! Angle-of-repose relaxation: slopes steeper than a material's repose
//! angle flow downhill, moving the top material with its identity.
//!
//! Per sweep, each active cell passes to every lower 4-neighbour
//! `0.5 * (dh - dx tan psi) / 4` of its top layer, where psi is the repose
//! angle of the material on top (SIM_MODEL.md). The first sweep visits the
//! whole window in a random order; later sweeps visit only cells next to
//! where material moved, which is what makes local relaxation after a scoop
//! cheap. Rigid bases and plates do not move.

use rand::seq::SliceRandom;
use rand::Rng;

use crate::material::{MaterialKind, MaterialLibrary};
use crate::terrain::Terrain;

/// Below this a cell's outflow (m) is not worth a sweep: 20 um is far
/// below the camera's 1 mm depth quantum.
const MIN_FLOW: f32 = 2e-5;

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
    if i0 >= i1 || j0 >= j1 {
        return 0;
    }
    let (ww, wh) = (i1 - i0, j1 - j0);
    let tan_of: Vec<f32> = terrain
        .materials
        .iter()
        .map(|m| m.repose_deg.to_radians().tan() as f32)
        .collect();
    let granular: Vec<bool> = library
        .materials
        .iter()
        .map(|m| m.kind == MaterialKind::Granular)
        .collect();
    let dx = terrain.cell as f32;
    // Surface heights of the window plus a one-cell border, kept in step
    // with every transfer so a sweep never re-sums layers.
    let (bx0, by0) = (i0.saturating_sub(1), j0.saturating_sub(1));
    let (bx1, by1) = ((i1 + 1).min(terrain.nx), (j1 + 1).min(terrain.ny));
    let bw = bx1 - bx0;
    let mut height: Vec<f32> = (by0..by1)
        .flat_map(|j| (bx0..bx1).map(move |i| (i, j)))
        .map(|(i, j)| terrain.surface(i, j))
        .collect();
    let hidx = |i: usize, j: usize| (j - by0) * bw + (i - bx0);

    let mut active: Vec<(usize, usize)> = (j0..j1)
        .flat_map(|j| (i0..i1).map(move |i| (i, j)))
        .collect();
    active.shuffle(rng);
    let mut flagged = vec![false; ww * wh];
    let mut sweeps = 0;
    while !active.is_empty() && sweeps < iterations {
        sweeps += 1;
        let mut next = Vec::new();
        for &(i, j) in &active {
            let Some(m) = terrain.top_material(i, j) else {
                continue;
            };
            if !granular[m as usize] {
                continue;
            }
            let limit = dx * tan_of[m as usize];
            let h = height[hidx(i, j)];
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
                if a >= terrain.nx || b >= terrain.ny || a < bx0 || b < by0 || a >= bx1 || b >= by1
                {
                    continue;
                }
                let excess = h - height[hidx(a, b)] - limit;
                // A full stack of other materials cannot take this one: the
                // deposit would land elsewhere and the cached heights drift.
                if excess > 0.0 && terrain.can_take(a, b, m) {
                    flows[n] = 0.5 * excess / 4.0;
                    total += flows[n];
                }
            }
            if total <= MIN_FLOW {
                continue;
            }
            let scale = if total > available {
                available / total
            } else {
                1.0
            };
            for (n, &(a, b)) in neighbours.iter().enumerate() {
                let dz = flows[n] * scale;
                if dz <= 0.0 {
                    continue;
                }
                // Deposit exactly what was taken, per material, in case
                // rounding reached into the layer below.
                let mut taken = [(0u8, 0.0f32); 2];
                let mut n_taken = 0;
                let moved = terrain.remove_top(i, j, dz, |mat, t| {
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
                let (hi, ha) = (hidx(i, j), hidx(a, b));
                height[hi] -= moved;
                height[ha] += moved;
                // Both cells and their neighbours may now be unstable.
                for (ci, cj) in [(i, j), (a, b)] {
                    for (x, y) in [
                        (ci, cj),
                        (ci.wrapping_sub(1), cj),
                        (ci + 1, cj),
                        (ci, cj.wrapping_sub(1)),
                        (ci, cj + 1),
                    ] {
                        if x >= i0 && x < i1 && y >= j0 && y < j1 {
                            let f = (y - j0) * ww + (x - i0);
                            if !flagged[f] {
                                flagged[f] = true;
                                next.push((x, y));
                            }
                        }
                    }
                }
            }
        }
        for &(x, y) in &next {
            flagged[(y - j0) * ww + (x - i0)] = false;
        }
        next.shuffle(rng);
        active = next;
    }
    sweeps
}
