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

use std::collections::HashMap;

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
    // Deepest cut per map cell: a cell passed over twice counts once.
    let mut cut: HashMap<(i64, i64), f64> = HashMap::new();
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
                if cell.0 < 0 || cell.1 < 0 || cell.0 >= map.nx as i64 || cell.1 >= map.ny as i64 {
                    continue;
                }
                let depth = (map.height_at(p.x, p.y) as f64 - tip.z).clamp(0.0, shape.height);
                let best = cut.entry(cell).or_insert(0.0);
                *best = best.max(depth);
            }
        }
    }
    cut.values().sum::<f64>() * map.cell * map.cell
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
    for (i, a) in actions.iter().enumerate() {
        let v = swept_intersection(map, a, params, shape);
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
