//! The paper's score heatmaps: per scoop location, the best score over
//! its yaws, depths and stiffnesses, over the tray, with actions the arm
//! could not carry out left out and the chosen location ringed.

use scoop_core::ActionGrid;

/// Pixels per grid location of the published score map (/scoop/score_map,
/// the PNGs, the Foxglove view).
pub const SCALE: u32 = 20;

/// An RGB image of the grid's scores, `scale` pixels per grid cell; x to
/// the right, y up (as the tray is drawn from above).
pub struct ScoreMap {
    pub width: u32,
    pub height: u32,
    pub rgb: Vec<u8>,
}

/// `excluded` actions (infeasible) do not count toward their location;
/// a location with none left is grey.
pub fn score_map(
    grid: &ActionGrid,
    scores: &[f64],
    excluded: &[usize],
    chosen: Option<usize>,
    scale: u32,
) -> ScoreMap {
    let (nx, ny) = (grid.x.len(), grid.y.len());
    let block = grid.yaw.len() * grid.depth.len() * grid.stiffness.len();
    let colours = location_colours(grid, scores, excluded);
    let chosen_cell = chosen.map(|i| i / block);
    let (w, h) = (nx as u32 * scale, ny as u32 * scale);
    let mut rgb = vec![0u8; (w * h * 3) as usize];
    for py in 0..h {
        for px in 0..w {
            let (ix, iy) = ((px / scale) as usize, ny - 1 - (py / scale) as usize);
            let cell = ix * ny + iy;
            let colour = colours[cell];
            let (cx, cy) = (px % scale, py % scale);
            let ring = chosen_cell == Some(cell)
                && (cx < 2 || cy < 2 || cx >= scale - 2 || cy >= scale - 2);
            let o = ((py * w + px) * 3) as usize;
            rgb[o..o + 3].copy_from_slice(&if ring { [255, 0, 0] } else { colour });
        }
    }
    ScoreMap {
        width: w,
        height: h,
        rgb,
    }
}

/// Per scoop location (x-major, as the grid), the best score over its
/// yaws, depths and stiffnesses that are not `excluded` (None where none
/// is left).
pub fn location_scores(grid: &ActionGrid, scores: &[f64], excluded: &[usize]) -> Vec<Option<f64>> {
    let (nx, ny) = (grid.x.len(), grid.y.len());
    let block = grid.yaw.len() * grid.depth.len() * grid.stiffness.len();
    let mut skip = vec![false; scores.len()];
    for &i in excluded {
        if let Some(s) = skip.get_mut(i) {
            *s = true;
        }
    }
    (0..nx * ny)
        .map(|cell| {
            (cell * block..((cell + 1) * block).min(scores.len()))
                .filter(|&i| !skip[i] && scores[i].is_finite())
                .map(|i| scores[i])
                .reduce(f64::max)
        })
        .collect()
}

/// `location_scores` as colours: viridis from the lowest to the highest,
/// grey where no action is left.
pub fn location_colours(grid: &ActionGrid, scores: &[f64], excluded: &[usize]) -> Vec<[u8; 3]> {
    let best = location_scores(grid, scores, excluded);
    let known: Vec<f64> = best.iter().flatten().copied().collect();
    let lo = known.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = known.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    best.iter()
        .map(|b| match b {
            Some(v) => viridis(if hi > lo { (v - lo) / (hi - lo) } else { 0.5 }),
            None => [128, 128, 128],
        })
        .collect()
}

impl ScoreMap {
    pub fn save_png(&self, path: &std::path::Path) -> Result<(), image::ImageError> {
        image::save_buffer(
            path,
            &self.rgb,
            self.width,
            self.height,
            image::ColorType::Rgb8,
        )
    }
}

/// A few stops of matplotlib's viridis, linearly blended.
fn viridis(t: f64) -> [u8; 3] {
    const STOPS: [[f64; 3]; 5] = [
        [68.0, 1.0, 84.0],
        [59.0, 82.0, 139.0],
        [33.0, 145.0, 140.0],
        [94.0, 201.0, 98.0],
        [253.0, 231.0, 37.0],
    ];
    let t = t.clamp(0.0, 1.0) * (STOPS.len() - 1) as f64;
    let i = (t.floor() as usize).min(STOPS.len() - 2);
    let f = t - i as f64;
    let mut c = [0u8; 3];
    for k in 0..3 {
        c[k] = (STOPS[i][k] * (1.0 - f) + STOPS[i + 1][k] * f).round() as u8;
    }
    c
}

#[cfg(test)]
mod tests {
    use super::*;
    use scoop_core::ScoopConfig;

    #[test]
    fn the_best_location_is_brightest_excluded_ones_grey_and_the_choice_ringed() {
        let c = ScoopConfig::paper_defaults();
        let g = ActionGrid::new(&c.action_grid, &c.stiffness).unwrap();
        let block = 64;
        let mut s = vec![0.0; g.len()];
        s[3 * block + 5] = 10.0; // location (ix 0, iy 3)
        let excluded: Vec<usize> = (block..2 * block).collect(); // location (0, 1): all out
        let m = score_map(&g, &s, &excluded, Some(3 * block + 5), 10);
        assert_eq!((m.width, m.height), (150, 120));
        let at = |ix: u32, iy: u32| {
            let (px, py) = (ix * 10 + 5, (11 - iy) * 10 + 5);
            let o = ((py * m.width + px) * 3) as usize;
            [m.rgb[o], m.rgb[o + 1], m.rgb[o + 2]]
        };
        assert_eq!(at(0, 3), [253, 231, 37]);
        assert_eq!(at(0, 1), [128, 128, 128]);
        assert_eq!(at(5, 5), [68, 1, 84]);
        let ring = ((((11 - 3) * 10) * m.width) * 3) as usize;
        assert_eq!(&m.rgb[ring..ring + 3], &[255, 0, 0]);
    }
}
