//! The paper's figure of example trials: per attempt, the tray as the
//! camera saw it before the scoop, with the chosen scoop drawn on it as an
//! arrow along its drag, and the same tray under the scores the planner
//! chose it from (per scoop location the best over its yaws, depths and
//! stiffnesses, infeasible actions left out: `scoop_planner::score_map`).
//! Attempts are stacked top to bottom.

use std::path::Path;

use scoop_core::{ActionGrid, ScoopRecord};
use scoop_perception::TrayHeightmap;
use scoop_planner::episode::AttemptReport;
use scoop_planner::score_map::location_colours;

use crate::EvalError;

/// What one attempt showed and chose, kept for the figure.
#[derive(Clone, Debug)]
pub struct AttemptPicture {
    pub record: ScoopRecord,
    pub scores: Vec<f64>,
    /// Actions planning refused this attempt.
    pub excluded: Vec<usize>,
    pub chosen: Option<usize>,
    pub map: TrayHeightmap,
}

impl AttemptPicture {
    /// `seen`: the tray map the attempt was chosen on, in colour.
    pub fn of(report: &AttemptReport<'_>, seen: TrayHeightmap) -> Self {
        Self {
            record: report.record.clone(),
            scores: report.scores.to_vec(),
            excluded: report.excluded(),
            chosen: report.planned.map(|p| p.index),
            map: seen,
        }
    }
}

/// Pixels per tray-map cell in the figure.
const TRAY_SCALE: usize = 2;
/// White between panels and rows.
const GAP: usize = 6;
/// m drawn for the chosen scoop's arrow along its yaw.
const ARROW_M: f64 = 0.08;

/// The figure as RGB rows of `width` pixels.
pub struct Figure {
    pub width: usize,
    pub height: usize,
    pub rgb: Vec<u8>,
}

impl Figure {
    fn blank(width: usize, height: usize) -> Self {
        Self {
            width,
            height,
            rgb: vec![255; width * height * 3],
        }
    }

    fn put(&mut self, x: usize, y: usize, c: [u8; 3]) {
        if x < self.width && y < self.height {
            let o = (y * self.width + x) * 3;
            self.rgb[o..o + 3].copy_from_slice(&c);
        }
    }

    fn paste(&mut self, x0: usize, y0: usize, other: &Figure) {
        for y in 0..other.height {
            for x in 0..other.width {
                let o = (y * other.width + x) * 3;
                self.put(
                    x0 + x,
                    y0 + y,
                    [other.rgb[o], other.rgb[o + 1], other.rgb[o + 2]],
                );
            }
        }
    }

    pub fn save_png(&self, path: &Path) -> Result<(), EvalError> {
        image::save_buffer(
            path,
            &self.rgb,
            self.width as u32,
            self.height as u32,
            image::ColorType::Rgb8,
        )
        .map_err(|e| EvalError::Data(format!("{}: {e}", path.display())))
    }
}

/// Opacity of the scores over the tray.
const SCORE_ALPHA: f64 = 0.7;

/// The tray from above (x to the right, y up) at `TRAY_SCALE` pixels a
/// cell, with the chosen scoop's start ringed and its drag drawn red;
/// with `grid`, each scoop location's score laid over the ground around it
/// (half a grid spacing either way).
fn tray_panel(p: &AttemptPicture, grid: Option<&ActionGrid>) -> Figure {
    let m = &p.map;
    let (w, h) = (m.nx * TRAY_SCALE, m.ny * TRAY_SCALE);
    let mut panel = Figure::blank(w, h);
    // Per pixel column (row), the grid location whose square (half the
    // spacing around it, and a pixel's slack so neighbours meet) holds
    // its centre.
    let squares = |axis: &[f64], origin: f64, pixels: usize, flip: bool| -> Vec<Option<usize>> {
        let half = axis
            .windows(2)
            .map(|s| (s[1] - s[0]).abs())
            .fold(f64::INFINITY, f64::min)
            .min(1.0)
            / 2.0;
        let slack = m.cell / TRAY_SCALE as f64;
        (0..pixels)
            .map(|k| {
                let k = if flip { pixels - 1 - k } else { k };
                let v = origin + (k as f64 + 0.5) / TRAY_SCALE as f64 * m.cell;
                axis.iter().position(|&a| (v - a).abs() <= half + slack)
            })
            .collect()
    };
    let overlay = grid.map(|g| {
        (
            g,
            location_colours(g, &p.scores, &p.excluded),
            squares(&g.x, m.origin[0], w, false),
            squares(&g.y, m.origin[1], h, true),
        )
    });
    for py in 0..h {
        for px in 0..w {
            let (i, j) = (px / TRAY_SCALE, m.ny - 1 - py / TRAY_SCALE);
            let mut c = m.rgb[j * m.nx + i];
            if let Some((g, colours, columns, rows)) = &overlay {
                if let (Some(ix), Some(iy)) = (columns[px], rows[py]) {
                    let s = colours[ix * g.y.len() + iy];
                    for k in 0..3 {
                        c[k] = (SCORE_ALPHA * s[k] as f64 + (1.0 - SCORE_ALPHA) * c[k] as f64)
                            .round() as u8;
                    }
                }
            }
            panel.put(px, py, c);
        }
    }
    let a = &p.record.action;
    let to_px = |x: f64, y: f64| {
        (
            (x - m.origin[0]) / m.cell * TRAY_SCALE as f64,
            h as f64 - (y - m.origin[1]) / m.cell * TRAY_SCALE as f64,
        )
    };
    let (x0, y0) = to_px(a.x, a.y);
    let (x1, y1) = to_px(a.x + ARROW_M * a.yaw.cos(), a.y + ARROW_M * a.yaw.sin());
    let red = [230, 20, 20];
    let steps = ((x1 - x0).hypot(y1 - y0).ceil() as usize).max(1);
    for s in 0..=steps {
        let t = s as f64 / steps as f64;
        let (x, y) = (x0 + t * (x1 - x0), y0 + t * (y1 - y0));
        for (dx, dy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
            panel.put(
                (x as isize + dx).max(0) as usize,
                (y as isize + dy).max(0) as usize,
                red,
            );
        }
    }
    let r = 3.0 * TRAY_SCALE as f64;
    for k in 0..64 {
        let th = k as f64 / 64.0 * std::f64::consts::TAU;
        let (x, y) = (x0 + r * th.cos(), y0 + r * th.sin());
        if x >= 0.0 && y >= 0.0 {
            panel.put(x as usize, y as usize, red);
        }
    }
    panel
}

/// Every attempt of one trial, a row each: the tray, then the tray under
/// the scores.
pub fn trial_figure(grid: &ActionGrid, pictures: &[AttemptPicture]) -> Figure {
    let rows: Vec<_> = pictures
        .iter()
        .map(|p| (tray_panel(p, None), tray_panel(p, Some(grid))))
        .collect();
    let width = rows
        .iter()
        .map(|(t, s)| GAP + t.width + GAP + s.width + GAP)
        .max()
        .unwrap_or(GAP);
    let height = GAP
        + rows
            .iter()
            .map(|(t, s)| t.height.max(s.height) + GAP)
            .sum::<usize>();
    let mut figure = Figure::blank(width, height);
    let mut y = GAP;
    for (tray, scored) in &rows {
        figure.paste(GAP, y, tray);
        figure.paste(GAP + tray.width + GAP, y, scored);
        y += tray.height.max(scored.height) + GAP;
    }
    figure
}

/// Per attempt: action, prediction, outcome (the figure's caption: the
/// episode's own per-attempt table).
pub fn caption(pictures: &[AttemptPicture]) -> String {
    let records: Vec<ScoopRecord> = pictures.iter().map(|p| p.record.clone()).collect();
    scoop_planner::episode::attempts_markdown(&records)
}
