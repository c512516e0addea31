//! Distances between task datasets (kCMD's splitting): the debiased
//! Sinkhorn divergence of geomloss (`SamplesLoss("sinkhorn", p=2,
//! blur=0.05, scaling=0.5, debias=True)`, uniform weights) on the paper's
//! per-scoop points: 128-d RGB-D histogram, action, volume, each divided by
//! its dataset-wide largest norm (C1, C2, C3). With that scaling the
//! Euclidean distance between points is exactly the paper's cost d, and
//! the ground cost is geomloss' `d^2 / 2`.
//!
//! Plain f64 Rust in the log domain; after the epsilon-scaling descent the
//! final epsilon is iterated to convergence, so the value is the entropic
//! OT optimum (checked against POT's solver in the test suite).

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

pub const HISTOGRAM_BINS: usize = 32;
/// Histogram range of the depth channel (m, relative to the start surface).
pub const DEPTH_HISTOGRAM_RANGE: (f32, f32) = (-0.08, 0.08);
/// Histogram (128) + action (5) + volume (1).
pub const POINT_DIM: usize = 4 * HISTOGRAM_BINS + 5 + 1;

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SinkhornConfig {
    pub blur: f64,
    pub scaling: f64,
    /// Stop at the final epsilon when no dual potential moves more than this.
    pub tolerance: f64,
    pub max_iterations: usize,
}

impl Default for SinkhornConfig {
    fn default() -> Self {
        Self {
            blur: 0.05,
            scaling: 0.5,
            tolerance: 1e-5,
            max_iterations: 20000,
        }
    }
}

/// A point cloud of `n` points of dimension `dim`, row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct Cloud {
    pub dim: usize,
    pub points: Vec<f64>,
}

impl Cloud {
    pub fn len(&self) -> usize {
        self.points.len() / self.dim
    }
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }
    fn point(&self, i: usize) -> &[f64] {
        &self.points[i * self.dim..(i + 1) * self.dim]
    }
}

/// Per-channel normalised 32-bin histograms of R, G, B (0..256) and depth
/// (DEPTH_HISTOGRAM_RANGE, clamped; unknown depth skipped) of one patch.
pub fn patch_histogram(rgb: &[u8], depth: &[f32]) -> [f64; 4 * HISTOGRAM_BINS] {
    let mut h = [0f64; 4 * HISTOGRAM_BINS];
    for px in rgb.chunks_exact(3) {
        for (c, &v) in px.iter().enumerate() {
            h[c * HISTOGRAM_BINS + v as usize * HISTOGRAM_BINS / 256] += 1.0;
        }
    }
    let (lo, hi) = DEPTH_HISTOGRAM_RANGE;
    for &d in depth.iter().filter(|d| d.is_finite()) {
        let t = ((d - lo) / (hi - lo)).clamp(0.0, 0.999_999);
        h[3 * HISTOGRAM_BINS + (t * HISTOGRAM_BINS as f32) as usize] += 1.0;
    }
    for c in 0..4 {
        let s: f64 = h[c * HISTOGRAM_BINS..(c + 1) * HISTOGRAM_BINS].iter().sum();
        if s > 0.0 {
            h[c * HISTOGRAM_BINS..(c + 1) * HISTOGRAM_BINS]
                .iter_mut()
                .for_each(|v| *v /= s);
        }
    }
    h
}

/// Raw per-scoop features (histogram, action, volume) and the normalisation
/// constants C1, C2, C3 (largest norms across every scoop given).
pub struct TaskFeatures {
    pub histogram: Vec<[f64; 4 * HISTOGRAM_BINS]>,
    pub action: Vec<[f64; 5]>,
    pub volume: Vec<f64>,
}

impl TaskFeatures {
    pub fn new(
        rows: usize,
        cols: usize,
        rgb: &[u8],
        depth: &[f32],
        actions: &[[f32; 5]],
        volume: &[f32],
    ) -> Self {
        let px = rows * cols;
        let histogram = (0..actions.len())
            .map(|i| {
                patch_histogram(
                    &rgb[i * px * 3..(i + 1) * px * 3],
                    &depth[i * px..(i + 1) * px],
                )
            })
            .collect();
        Self {
            histogram,
            action: actions.iter().map(|a| a.map(|v| v as f64)).collect(),
            volume: volume.iter().map(|&v| v as f64).collect(),
        }
    }

    pub fn normalisers(&self) -> [f64; 3] {
        let norm = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
        let c1 = self.histogram.iter().map(|h| norm(h)).fold(0.0, f64::max);
        let c2 = self.action.iter().map(|a| norm(a)).fold(0.0, f64::max);
        let c3 = self.volume.iter().map(|v| v.abs()).fold(0.0, f64::max);
        [c1, c2, c3].map(|c| if c > 0.0 { c } else { 1.0 })
    }

    /// The scaled point cloud of the scoops `samples`.
    pub fn cloud(&self, samples: &[usize], c: [f64; 3]) -> Cloud {
        let mut points = Vec::with_capacity(samples.len() * POINT_DIM);
        for &i in samples {
            points.extend(self.histogram[i].iter().map(|v| v / c[0]));
            points.extend(self.action[i].iter().map(|v| v / c[1]));
            points.push(self.volume[i] / c[2]);
        }
        Cloud {
            dim: POINT_DIM,
            points,
        }
    }
}

fn half_sq_costs(x: &Cloud, y: &Cloud) -> Vec<f64> {
    let (n, m) = (x.len(), y.len());
    let mut c = vec![0.0; n * m];
    for i in 0..n {
        let xi = x.point(i);
        for j in 0..m {
            c[i * m + j] = 0.5
                * xi.iter()
                    .zip(y.point(j))
                    .map(|(a, b)| (a - b) * (a - b))
                    .sum::<f64>();
        }
    }
    c
}

/// `out_i = -eps log sum_j exp(h_j - C_ij / eps)` (C row-major n x m).
fn softmin(eps: f64, c: &[f64], n: usize, m: usize, h: &[f64], out: &mut [f64]) {
    for i in 0..n {
        let row = &c[i * m..(i + 1) * m];
        let mut mx = f64::NEG_INFINITY;
        for j in 0..m {
            mx = mx.max(h[j] - row[j] / eps);
        }
        let s: f64 = (0..m).map(|j| (h[j] - row[j] / eps - mx).exp()).sum();
        out[i] = -eps * (mx + s.ln());
    }
}

/// Entropic OT value `OT_eps(a, b) = min <P, C> + eps KL(P | a x b)` with
/// uniform weights, C = |x - y|^2 / 2, eps = blur^2 (geomloss' `OT_eps`).
pub fn entropic_ot(x: &Cloud, y: &Cloud, config: &SinkhornConfig) -> f64 {
    let (n, m) = (x.len(), y.len());
    assert!(
        n > 0 && m > 0 && x.dim == y.dim,
        "clouds must be non-empty and of one dimension"
    );
    let cxy = half_sq_costs(x, y);
    let mut cyx = vec![0.0; n * m];
    for i in 0..n {
        for j in 0..m {
            cyx[j * n + i] = cxy[i * m + j];
        }
    }
    let diameter = (2.0 * cxy.iter().fold(0f64, |a, &b| a.max(b)))
        .sqrt()
        .max(config.blur);
    // geomloss' epsilon_schedule for p = 2.
    let mut schedule = vec![diameter * diameter];
    let (start, stop, step) = (
        2.0 * diameter.ln(),
        2.0 * config.blur.ln(),
        2.0 * config.scaling.ln(),
    );
    let mut e = start;
    while e > stop {
        schedule.push(e.exp());
        e += step;
    }
    schedule.push(config.blur * config.blur);
    let a_log = vec![-(n as f64).ln(); n];
    let b_log = vec![-(m as f64).ln(); m];
    let (mut f, mut g) = (vec![0.0; n], vec![0.0; m]);
    softmin(schedule[0], &cxy, n, m, &b_log, &mut f);
    softmin(schedule[0], &cyx, m, n, &a_log, &mut g);
    let (mut ft, mut gt) = (vec![0.0; n], vec![0.0; m]);
    let (mut hb, mut ha) = (vec![0.0; m], vec![0.0; n]);
    let mut anneal = |eps: f64, f: &mut Vec<f64>, g: &mut Vec<f64>| {
        for j in 0..m {
            hb[j] = b_log[j] + g[j] / eps;
        }
        for i in 0..n {
            ha[i] = a_log[i] + f[i] / eps;
        }
        softmin(eps, &cxy, n, m, &hb, &mut ft);
        softmin(eps, &cyx, m, n, &ha, &mut gt);
        // geomloss' symmetric (averaged) updates during the descent.
        for i in 0..n {
            f[i] = 0.5 * (f[i] + ft[i]);
        }
        for j in 0..m {
            g[j] = 0.5 * (g[j] + gt[j]);
        }
    };
    for &eps in &schedule {
        anneal(eps, &mut f, &mut g);
    }
    // At the final epsilon, plain alternating Sinkhorn updates to convergence
    // (they converge about twice as fast as the symmetric averaged ones).
    let eps = *schedule.last().unwrap_or(&(config.blur * config.blur));
    let (mut hb, mut ha) = (vec![0.0; m], vec![0.0; n]);
    let mut f_new = vec![0.0; n];
    let mut iterations = 0;
    while iterations < config.max_iterations {
        iterations += 1;
        for j in 0..m {
            hb[j] = b_log[j] + g[j] / eps;
        }
        softmin(eps, &cxy, n, m, &hb, &mut f_new);
        let change = f
            .iter()
            .zip(&f_new)
            .fold(0f64, |a, (x, y)| a.max((x - y).abs()));
        std::mem::swap(&mut f, &mut f_new);
        for i in 0..n {
            ha[i] = a_log[i] + f[i] / eps;
        }
        softmin(eps, &cyx, m, n, &ha, &mut g);
        if change < config.tolerance {
            break;
        }
    }
    log::trace!(
        "Sinkhorn: {n} x {m} points, {} epsilon steps, {iterations} final iterations",
        schedule.len()
    );
    f.iter().sum::<f64>() / n as f64 + g.iter().sum::<f64>() / m as f64
}

/// Debiased Sinkhorn divergence `OT(a,b) - OT(a,a)/2 - OT(b,b)/2`.
pub fn sinkhorn_divergence(x: &Cloud, y: &Cloud, config: &SinkhornConfig) -> f64 {
    entropic_ot(x, y, config) - 0.5 * entropic_ot(x, x, config) - 0.5 * entropic_ot(y, y, config)
}

/// Symmetric matrix of Sinkhorn divergences between every pair of clouds
/// (zero diagonal), computed in parallel.
pub fn pairwise_divergences(clouds: &[Cloud], config: &SinkhornConfig) -> Vec<Vec<f64>> {
    let k = clouds.len();
    let selves: Vec<f64> = clouds
        .par_iter()
        .map(|c| entropic_ot(c, c, config))
        .collect();
    let pairs: Vec<(usize, usize)> = (0..k)
        .flat_map(|i| (i + 1..k).map(move |j| (i, j)))
        .collect();
    let values: Vec<f64> = pairs
        .par_iter()
        .map(|&(i, j)| entropic_ot(&clouds[i], &clouds[j], config) - 0.5 * (selves[i] + selves[j]))
        .collect();
    let mut d = vec![vec![0.0; k]; k];
    for (&(i, j), v) in pairs.iter().zip(values) {
        d[i][j] = v;
        d[j][i] = v;
    }
    d
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cloud(seed: u64, n: usize, shift: f64) -> Cloud {
        let mut s = seed;
        let mut next = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        Cloud {
            dim: 3,
            points: (0..n * 3).map(|_| next() * 0.5 + shift).collect(),
        }
    }

    #[test]
    fn divergence_is_zero_on_itself_and_grows_with_shift() {
        let cfg = SinkhornConfig::default();
        let a = cloud(1, 40, 0.0);
        assert!(sinkhorn_divergence(&a, &a, &cfg).abs() < 1e-9);
        let near = sinkhorn_divergence(&a, &cloud(2, 40, 0.1), &cfg);
        let far = sinkhorn_divergence(&a, &cloud(2, 40, 0.5), &cfg);
        assert!(near > 0.0 && far > near, "{near} {far}");
        // A pure translation t: the divergence tends to |t|^2 / 2 per unit mass as blur -> 0.
        assert!((far - 0.5 * 3.0 * 0.25).abs() < 0.1, "{far}");
    }

    #[test]
    fn histogram_channels_sum_to_one_and_skip_unknown_depth() {
        let rgb = [0u8, 128, 255, 10, 10, 10];
        let h = patch_histogram(&rgb, &[0.0, f32::NAN]);
        for c in 0..4 {
            let s: f64 = h[c * 32..(c + 1) * 32].iter().sum();
            assert!((s - 1.0).abs() < 1e-12);
        }
        assert_eq!(h[3 * 32 + 16], 1.0);
        assert_eq!(h[2 * 32 + 31], 0.5);
    }
}
