//! Vol-Max, the paper's heuristic baseline (after Yang et al. 2021, in the
//! excavation literature): score an action by the volume where the
//! scoop's swept volume intersects the terrain, from the height map alone,
//! and take the largest. It does not adapt and ignores what the material
//! is; it rewards prominent features.
//!
//! The swept volume is the blade's path (the shared tool path: penetrate
//! along the attack line, then drag) extruded across the scoop's width;
//! at each point of that footprint the scoop takes what lies above the
//! lowest pass of the blade there, up to the scoop's wall height.

use scoop_core::toolpath::{drag_direction, scoop_tool_path, Phase};
use scoop_core::{Action, ScoopTrajectoryParams};
use serde::Deserialize;

use crate::{start_height, TrayHeightmap};

/// The scoop's cross-section as it sweeps.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScoopShape {
    /// m, mouth width.
    pub width: f64,
    /// m, how much soil above the blade one pass can take (wall height).
    pub height: f64,
}

/// m^3 of terrain inside the swept volume of `action` on `map`.
pub fn swept_intersection(
    map: &TrayHeightmap,
    action: &Action,
    params: &ScoopTrajectoryParams,
    shape: &ScoopShape,
) -> f64 {
    let surface = start_height(map, action.x, action.y);
    let path = scoop_tool_path(action, surface, params);
    let dir = drag_direction(action.yaw);
    let lateral = nalgebra::Vector3::new(-dir.y, dir.x, 0.0);
    let step = map.cell / 2.0;
    let across = (shape.width / step).ceil() as usize + 1;
    let cutting: Vec<_> = path
        .windows(2)
        .filter(|seg| matches!(seg[1].phase, Phase::Penetrate | Phase::Drag))
        .collect();
    // Deepest cut per map cell (a cell passed over twice counts once), in
    // the box of cells the blade can reach: its path, half the width
    // either side.
    if cutting.is_empty() {
        return 0.0;
    }
    let cell_of = |v: f64, origin: f64| ((v - origin) / map.cell).floor() as i64;
    let reach = shape.width / 2.0 + map.cell;
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for p in cutting
        .iter()
        .flat_map(|seg| [&seg[0].position, &seg[1].position])
    {
        lo = [lo[0].min(p.x), lo[1].min(p.y)];
        hi = [hi[0].max(p.x), hi[1].max(p.y)];
    }
    let i0 = cell_of(lo[0] - reach, map.origin[0]).max(0);
    let j0 = cell_of(lo[1] - reach, map.origin[1]).max(0);
    let i1 = cell_of(hi[0] + reach, map.origin[0]).min(map.nx as i64 - 1);
    let j1 = cell_of(hi[1] + reach, map.origin[1]).min(map.ny as i64 - 1);
    if i1 < i0 || j1 < j0 {
        return 0.0;
    }
    let (bw, bh) = ((i1 - i0 + 1) as usize, (j1 - j0 + 1) as usize);
    let mut cut = vec![0.0f64; bw * bh];
    for seg in cutting {
        let (a, b) = (&seg[0], &seg[1]);
        let delta = b.position - a.position;
        let along = (delta.x * delta.x + delta.y * delta.y).sqrt();
        let samples = (along / step).ceil() as usize + 1;
        for k in 0..samples {
            let f = k as f64 / (samples - 1).max(1) as f64;
            let tip = a.position + delta * f;
            for l in 0..across {
                let offset = -shape.width / 2.0 + shape.width * l as f64 / (across - 1) as f64;
                let p = tip + lateral * offset;
                let (ci, cj) = (cell_of(p.x, map.origin[0]), cell_of(p.y, map.origin[1]));
                if ci < i0 || cj < j0 || ci > i1 || cj > j1 {
                    // Off the map (the box is clamped to it).
                    continue;
                }
                let depth = (map.height_at(p.x, p.y) as f64 - tip.z).clamp(0.0, shape.height);
                let best = &mut cut[(cj - j0) as usize * bw + (ci - i0) as usize];
                *best = best.max(depth);
            }
        }
    }
    cut.iter().sum::<f64>() * map.cell * map.cell
}

/// `swept_intersection` of every action, on every thread of rayon's pool
/// (each action's own sum: the same values on any number of threads).
pub fn swept_intersections(
    map: &TrayHeightmap,
    actions: &[Action],
    params: &ScoopTrajectoryParams,
    shape: &ScoopShape,
) -> Vec<f64> {
    use rayon::prelude::*;
    actions
        .par_iter()
        .map(|a| swept_intersection(map, a, params, shape))
        .collect()
}

/// The index (into `actions`) Vol-Max picks: the largest intersection,
/// the first of equals.
pub fn vol_max_choice(
    map: &TrayHeightmap,
    actions: &[Action],
    params: &ScoopTrajectoryParams,
    shape: &ScoopShape,
) -> Option<usize> {
    let mut best: Option<(usize, f64)> = None;
    for (i, v) in swept_intersections(map, actions, params, shape)
        .into_iter()
        .enumerate()
    {
        if best.is_none_or(|(_, b)| v > b) {
            best = Some((i, v));
        }
    }
    best.map(|(i, _)| i)
}

#[cfg(test)]
mod tests {
    use super::*;
    use scoop_core::Stiffness;

    const SHAPE: ScoopShape = ScoopShape {
        width: 0.08,
        height: 0.035,
    };

    /// A flat map at `z`, with `bump` (x0, x1, y0, y1, dz) raised.
    fn map(z: f32, bump: Option<(f64, f64, f64, f64, f32)>) -> TrayHeightmap {
        let cell = 0.004;
        let (nx, ny) = (225, 150);
        let mut height = vec![z; nx * ny];
        if let Some((x0, x1, y0, y1, dz)) = bump {
            for j in 0..ny {
                for i in 0..nx {
                    let (x, y) = ((i as f64 + 0.5) * cell, (j as f64 + 0.5) * cell);
                    if (x0..x1).contains(&x) && (y0..y1).contains(&y) {
                        height[j * nx + i] += dz;
                    }
                }
            }
        }
        TrayHeightmap {
            origin: [0.0, 0.0],
            nx,
            ny,
            cell,
            height,
            rgb: vec![[0; 3]; nx * ny],
        }
    }

    /// The intersection as first written (the deepest cut per cell kept
    /// in a map of cells, whatever their place): the oracle for the
    /// bounded grid `swept_intersection` keeps instead.
    fn intersection_by_cell_map(
        map: &TrayHeightmap,
        action: &Action,
        params: &ScoopTrajectoryParams,
        shape: &ScoopShape,
    ) -> f64 {
        let surface = start_height(map, action.x, action.y);
        let path = scoop_tool_path(action, surface, params);
        let dir = drag_direction(action.yaw);
        let lateral = nalgebra::Vector3::new(-dir.y, dir.x, 0.0);
        let step = map.cell / 2.0;
        let across = (shape.width / step).ceil() as usize + 1;
        let mut cut = std::collections::BTreeMap::new();
        for seg in path.windows(2) {
            let (a, b) = (&seg[0], &seg[1]);
            if !matches!(b.phase, Phase::Penetrate | Phase::Drag) {
                continue;
            }
            let delta = b.position - a.position;
            let along = (delta.x * delta.x + delta.y * delta.y).sqrt();
            let samples = (along / step).ceil() as usize + 1;
            for k in 0..samples {
                let f = k as f64 / (samples - 1).max(1) as f64;
                let tip = a.position + delta * f;
                for l in 0..across {
                    let offset = -shape.width / 2.0 + shape.width * l as f64 / (across - 1) as f64;
                    let p = tip + lateral * offset;
                    let cell = (
                        ((p.x - map.origin[0]) / map.cell).floor() as i64,
                        ((p.y - map.origin[1]) / map.cell).floor() as i64,
                    );
                    if cell.0 < 0
                        || cell.1 < 0
                        || cell.0 >= map.nx as i64
                        || cell.1 >= map.ny as i64
                    {
                        continue;
                    }
                    let depth = (map.height_at(p.x, p.y) as f64 - tip.z).clamp(0.0, shape.height);
                    let best = cut.entry(cell).or_insert(0.0f64);
                    *best = best.max(depth);
                }
            }
        }
        cut.values().sum::<f64>() * map.cell * map.cell
    }

    #[test]
    fn the_bounded_grid_keeps_every_cell_the_blade_reaches() {
        let params = ScoopTrajectoryParams::paper_defaults();
        let mut m = map(0.10, Some((0.42, 0.48, 0.26, 0.34, 0.015)));
        for (k, h) in m.height.iter_mut().enumerate() {
            *h += ((k * 7919 % 1000) as f32) * 2e-5;
        }
        let mut actions = vec![];
        // Inside, at odd yaws, and running off every edge of the map.
        for (x, y) in [(0.40, 0.30), (0.02, 0.30), (0.88, 0.58), (0.45, 0.01)] {
            for yaw in [0.0, 0.7, 2.3, 3.9, 5.5] {
                for depth in [0.02, 0.05] {
                    actions.push(Action::with_paper_gains(x, y, yaw, depth, Stiffness::Soft));
                }
            }
        }
        let all = swept_intersections(&m, &actions, &params, &SHAPE);
        for (a, v) in actions.iter().zip(&all) {
            let want = intersection_by_cell_map(&m, a, &params, &SHAPE);
            assert!(
                (v - want).abs() <= 1e-12 * want.abs().max(1e-9),
                "{a:?}: {v} vs {want}"
            );
            assert_eq!(*v, swept_intersection(&m, a, &params, &SHAPE));
        }
        assert!(all.iter().any(|&v| v > 0.0));
    }

    #[test]
    fn on_flat_ground_the_intersection_is_the_trench_the_path_cuts() {
        let params = ScoopTrajectoryParams::paper_defaults();
        let m = map(0.10, None);
        for depth in [0.02, 0.03] {
            let a = Action::with_paper_gains(0.40, 0.30, 0.0, depth, Stiffness::Hard);
            let v = swept_intersection(&m, &a, &params, &SHAPE);
            // Penetration at 45 deg: a wedge d^2 / 2 per width; the drag, d x l.
            let expected = SHAPE.width * (depth * depth / 2.0 + depth * params.drag_length);
            assert!(
                (v - expected).abs() < 0.08 * expected,
                "depth {depth}: {} cm^3 vs {} cm^3",
                v * 1e6,
                expected * 1e6
            );
        }
        // Deeper than the walls: one pass takes at most the wall height.
        let deep = Action::with_paper_gains(0.40, 0.30, 0.0, 0.06, Stiffness::Hard);
        let v = swept_intersection(&m, &deep, &params, &SHAPE);
        assert!(v < SHAPE.width * SHAPE.height * (0.06 + params.drag_length) * 1.05);
    }

    #[test]
    fn a_mound_in_the_drag_path_draws_vol_max() {
        let params = ScoopTrajectoryParams::paper_defaults();
        // A 1.5 cm mound ahead of (0.40, 0.30) along +x, none along -x.
        let m = map(0.10, Some((0.42, 0.48, 0.26, 0.34, 0.015)));
        let toward = Action::with_paper_gains(0.40, 0.30, 0.0, 0.02, Stiffness::Soft);
        let away =
            Action::with_paper_gains(0.40, 0.30, std::f64::consts::PI, 0.02, Stiffness::Soft);
        let (a, b) = (
            swept_intersection(&m, &toward, &params, &SHAPE),
            swept_intersection(&m, &away, &params, &SHAPE),
        );
        assert!(
            a > b * 1.3,
            "toward {} cm^3, away {} cm^3",
            a * 1e6,
            b * 1e6
        );
        assert_eq!(
            vol_max_choice(&m, &[away, toward], &params, &SHAPE),
            Some(1)
        );
        assert_eq!(vol_max_choice(&m, &[], &params, &SHAPE), None);
    }
}
