//! Do a terrain's scoops tell a model the right thing about each other?
//! (#13, part 3: "how well the kernel's correlations match the
//! correlations actually present between residuals".)
//!
//! On every scoopable terrain of a split, each recorded scoop's residual
//! against the model's 0-shot mean, e = y - mu0, standardised per
//! terrain, and for every pair of scoops on the terrain:
//! - what the model believes: observe scoop i one prior sd above its
//!   0-shot mean and see how far scoop j's mean moves, in j's prior sds.
//!   For a GP that is k_ij / sqrt(v_i v_j), the correlation of the two
//!   noisy observations (v = k + noise); for any other adaptive model it
//!   is the same question asked of its update;
//! - what is there: the pooled (uncentred, as a zero-mean GP prior sees
//!   it) correlation of the pairs' residuals, with the terrain's mean
//!   residual kept (what an offset explains too) and removed (what can
//!   reorder the terrain's scoops), and the latter for pairs with the same
//!   yaw and stiffness and depths within 1 cm (only the place differs).
//!
//! Binned by how far apart the scoops start on the tray and by the
//! model's own implied correlation; close and far pairs also by how their
//! actions differ. An adapted ranking can only improve
//! where the within-terrain residuals of the pairs the model links are
//! correlated as strongly as it believes.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use scoop_dataset::{protocol, SimAssets, Split};
use scoop_model::{Method, ModelConfig, Support, VolumeModel};
use scoop_sim::terrain::Terrain;
use tch::{Device, Tensor};

use crate::experiments::{test_terrains, TestTerrain};
use crate::load::load_split;
use crate::training::load_checkpoint;
use crate::EvalError;

/// Bin edges of the distance between two scoops' start points (cm).
pub const DISTANCE_EDGES_CM: [f64; 7] = [0.0, 2.0, 4.0, 7.0, 12.0, 20.0, f64::INFINITY];
/// Bin edges of the model's implied correlation.
pub const IMPLIED_EDGES: [f64; 5] = [f64::NEG_INFINITY, 0.2, 0.5, 0.8, f64::INFINITY];
/// "The same action but the place": depths within this (m).
pub const SAME_DEPTH_M: f64 = 0.01;

/// One recorded scoop: where and how it was made, what it gave, what the
/// model said before any shot.
#[derive(Clone, Debug, PartialEq)]
pub struct StudiedScoop {
    /// Tray-frame start point (m).
    pub xy_m: [f64; 2],
    pub yaw_rad: f64,
    pub depth_m: f64,
    pub stiffness: f64,
    /// The material the camera sees halfway along the ground the scoop
    /// sweeps, on the terrain built again as the dataset built it (-1: bare floor, or a terrain
    /// that cannot be rebuilt).
    pub material: i32,
    pub volume_cm3: f64,
    pub mean0_cm3: f64,
    pub sd0_cm3: f64,
    /// Whether the arm's protective stop ended it (`TerrainPairs::with_outcomes`).
    pub jammed: bool,
    /// How far the ground its blade sweeps rises above its start point
    /// (mm; `scoop_dataset::swept_ground`), where known.
    pub rise_mm: Option<f64>,
}

impl StudiedScoop {
    fn distance_cm(&self, other: &StudiedScoop) -> f64 {
        let dx = self.xy_m[0] - other.xy_m[0];
        let dy = self.xy_m[1] - other.xy_m[1];
        100.0 * (dx * dx + dy * dy).sqrt()
    }

    fn same_action(&self, other: &StudiedScoop) -> bool {
        self.action_difference(other) == ActionDifference::None
    }

    fn same_yaw(&self, other: &StudiedScoop) -> bool {
        (self.yaw_rad - other.yaw_rad).abs() < 1e-3
    }

    fn action_difference(&self, other: &StudiedScoop) -> ActionDifference {
        let yaw = !self.same_yaw(other);
        let stiffness = (self.stiffness - other.stiffness).abs() >= 0.5;
        let depth = (self.depth_m - other.depth_m).abs() > SAME_DEPTH_M + 1e-9;
        match (yaw, depth, stiffness) {
            (false, false, false) => ActionDifference::None,
            (false, true, false) => ActionDifference::Depth,
            (true, false, false) => ActionDifference::Yaw,
            (false, false, true) => ActionDifference::Stiffness,
            _ => ActionDifference::Several,
        }
    }
}

/// Pairs closer than this (cm) are also split by how their actions differ.
pub const CLOSE_CM: f64 = 4.0;
/// And pairs farther than this (cm), whose swept ground cannot overlap:
/// the mouth (8 cm wide) travels at most 14 cm from its start (8 cm of
/// penetration at 45 degrees, then the 6 cm drag), so every point it
/// sweeps lies within 18 cm of the start. Such pairs share no hidden
/// arrangement; what their residuals share within a terrain is how its
/// materials behave unlike how they look, or answer an action: what an
/// adapted model could carry across the tray.
pub const FAR_CM: f64 = 36.0;

/// The rows of `ResidualStudy::far_by_yaw`.
pub const FAR_YAW_LABELS: [&str; 2] = [
    "the same yaw (depth, stiffness any)",
    "another yaw (depth, stiffness any)",
];

/// The rows of `ResidualStudy::far_by_material`.
pub const FAR_MATERIAL_LABELS: [&str; 2] = [
    "the same material, on terrains of several",
    "another material",
];

/// How two scoops' actions differ (yaw, stiffness, depth beyond
/// `SAME_DEPTH_M`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ActionDifference {
    None,
    Depth,
    Yaw,
    Stiffness,
    Several,
}

impl ActionDifference {
    pub const ALL: [ActionDifference; 5] = [
        ActionDifference::None,
        ActionDifference::Depth,
        ActionDifference::Yaw,
        ActionDifference::Stiffness,
        ActionDifference::Several,
    ];

    pub fn label(self) -> &'static str {
        match self {
            ActionDifference::None => "the same action",
            ActionDifference::Depth => "depth only",
            ActionDifference::Yaw => "yaw only",
            ActionDifference::Stiffness => "stiffness only",
            ActionDifference::Several => "two or more",
        }
    }
}

/// A terrain's scoops and, for an adaptive model, `implied[i][j]`: the
/// move of j's mean (in j's prior sd) after observing i one prior sd
/// above its mean.
#[derive(Clone, Debug)]
pub struct TerrainPairs {
    pub name: String,
    pub scoops: Vec<StudiedScoop>,
    pub implied: Option<Vec<Vec<f64>>>,
}

/// The model's 0-shot predictions of every scoop of `terrain` (actions
/// as the dataset records them: x, y, yaw, depth, stiffness; the material
/// under each, `materials_under`) and, if it adapts, its implied correlations: one
/// single-scoop support set per scoop.
pub fn terrain_pairs(
    model: &dyn VolumeModel,
    terrain: &TestTerrain,
    actions: &[[f32; 5]],
    materials: &[i32],
) -> Result<TerrainPairs, EvalError> {
    let n = terrain.volume_cm3.len();
    for (what, len) in [("actions", actions.len()), ("materials", materials.len())] {
        if len != n {
            return Err(EvalError::Data(format!(
                "{}: {len} {what} for {n} scoops",
                terrain.name
            )));
        }
    }
    // The terrain's patches through the CNN once for all N + 1 predictions
    // (a model whose features adapt, iMAML, takes the patches each time).
    let mut query = scoop_model::QueryBatch::from_inputs(&terrain.inputs);
    query.features = model.patch_features(&terrain.inputs.patches);
    let prior = model.predict(&query, &Support::empty(&terrain.inputs))?;
    let sd0: Vec<f64> = prior.std_cm3().iter().map(|&s| s as f64).collect();
    let scoops: Vec<StudiedScoop> = (0..n)
        .map(|i| {
            let a = actions[i];
            StudiedScoop {
                xy_m: [a[0] as f64, a[1] as f64],
                yaw_rad: a[2] as f64,
                depth_m: a[3] as f64,
                stiffness: a[4] as f64,
                material: materials[i],
                volume_cm3: terrain.volume_cm3[i] as f64,
                mean0_cm3: prior.mean_cm3[i] as f64,
                sd0_cm3: sd0[i],
                jammed: false,
                rise_mm: None,
            }
        })
        .collect();
    let implied = if model.method().adapts() && sd0.iter().all(|s| *s > 0.0) {
        let mut rows = Vec::with_capacity(n);
        for (i, s) in scoops.iter().enumerate() {
            let one = Tensor::from_slice(&[i as i64]).to_device(terrain.inputs.patches.device());
            let support = Support {
                inputs: terrain.inputs.select(&one),
                volume_cm3: vec![(s.mean0_cm3 + s.sd0_cm3) as f32],
            };
            let p = model.predict(&query, &support)?;
            rows.push(
                scoops
                    .iter()
                    .zip(&p.mean_cm3)
                    .map(|(q, &m)| (m as f64 - q.mean0_cm3) / q.sd0_cm3)
                    .collect(),
            );
        }
        Some(rows)
    } else {
        None
    };
    Ok(TerrainPairs {
        name: terrain.name.clone(),
        scoops,
        implied,
    })
}

impl TerrainPairs {
    /// The scoops' recorded jams and the rise of the ground each swept, in
    /// the scoops' order.
    pub fn with_outcomes(
        mut self,
        jammed: &[bool],
        rise_mm: &[Option<f64>],
    ) -> Result<Self, EvalError> {
        let n = self.scoops.len();
        if jammed.len() != n || rise_mm.len() != n {
            return Err(EvalError::Data(format!(
                "{}: {} jams and {} rises for {n} scoops",
                self.name,
                jammed.len(),
                rise_mm.len()
            )));
        }
        for ((s, &j), &r) in self.scoops.iter_mut().zip(jammed).zip(rise_mm) {
            s.jammed = j;
            s.rise_mm = r;
        }
        Ok(self)
    }
}

/// Scoops ranked first by a 0-shot mean, per terrain.
pub const TOP_OF_RANKING: usize = 10;

/// A running mean.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct MeanOf {
    sum: f64,
    n: usize,
}

impl MeanOf {
    fn add(&mut self, v: f64) {
        self.sum += v;
        self.n += 1;
    }

    fn merge(&mut self, o: &MeanOf) {
        self.sum += o.sum;
        self.n += o.n;
    }

    /// NaN when empty.
    fn value(&self) -> f64 {
        self.sum / self.n as f64
    }
}

/// What the top of a model's 0-shot ranking digs into, pooled over
/// terrains: how often its scoops jam against scoops of the same terrain,
/// stiffness and depth (within `SAME_DEPTH_M`), how far their swept ground
/// rises, and how many of the terrain's scoops that reach B (its 5th
/// largest volume) it holds.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RankingTop {
    pub terrains: usize,
    /// Per top scoop: jammed (1) or not (0).
    top_jammed: MeanOf,
    /// Per top scoop: the jammed share of its matched scoops.
    matched_jammed: MeanOf,
    /// Per scoop of the terrains: jammed or not.
    jammed: MeanOf,
    top_rise_mm: MeanOf,
    rise_mm: MeanOf,
    pub reaching_b: usize,
    pub reaching_b_in_top: usize,
}

impl RankingTop {
    pub fn add(&mut self, scoops: &[StudiedScoop]) {
        let n = scoops.len();
        if n < TOP_OF_RANKING.max(5) {
            return;
        }
        self.terrains += 1;
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by(|&a, &b| {
            scoops[b]
                .mean0_cm3
                .total_cmp(&scoops[a].mean0_cm3)
                .then(a.cmp(&b))
        });
        let mut volumes: Vec<f64> = scoops.iter().map(|s| s.volume_cm3).collect();
        volumes.sort_by(|a, b| b.total_cmp(a));
        let b = volumes[4];
        self.reaching_b += scoops.iter().filter(|s| s.volume_cm3 >= b).count();
        for s in scoops {
            self.jammed.add(f64::from(u8::from(s.jammed)));
            if let Some(r) = s.rise_mm {
                self.rise_mm.add(r);
            }
        }
        for &i in &order[..TOP_OF_RANKING] {
            let s = &scoops[i];
            self.top_jammed.add(f64::from(u8::from(s.jammed)));
            self.reaching_b_in_top += usize::from(s.volume_cm3 >= b);
            if let Some(r) = s.rise_mm {
                self.top_rise_mm.add(r);
            }
            let mut matched = MeanOf::default();
            for (_, o) in scoops.iter().enumerate().filter(|&(j, o)| {
                j != i
                    && (o.stiffness - s.stiffness).abs() < 0.5
                    && (o.depth_m - s.depth_m).abs() < SAME_DEPTH_M
            }) {
                matched.add(f64::from(u8::from(o.jammed)));
            }
            if matched.n > 0 {
                self.matched_jammed.add(matched.value());
            }
        }
    }

    pub fn merge(&mut self, o: &RankingTop) {
        self.terrains += o.terrains;
        for (a, b) in [
            (&mut self.top_jammed, &o.top_jammed),
            (&mut self.matched_jammed, &o.matched_jammed),
            (&mut self.jammed, &o.jammed),
            (&mut self.top_rise_mm, &o.top_rise_mm),
            (&mut self.rise_mm, &o.rise_mm),
        ] {
            a.merge(b);
        }
        self.reaching_b += o.reaching_b;
        self.reaching_b_in_top += o.reaching_b_in_top;
    }

    /// Scoops in the tops.
    pub fn top(&self) -> usize {
        self.top_jammed.n
    }

    pub fn top_jammed_share(&self) -> f64 {
        self.top_jammed.value()
    }

    /// The jammed share the top's stiffness and depth would give on its
    /// terrain.
    pub fn matched_jammed_share(&self) -> f64 {
        self.matched_jammed.value()
    }

    pub fn jammed_share(&self) -> f64 {
        self.jammed.value()
    }

    pub fn top_rise_mm(&self) -> f64 {
        self.top_rise_mm.value()
    }

    pub fn rise_mm(&self) -> f64 {
        self.rise_mm.value()
    }

    fn markdown(&self) -> String {
        let f = |v: f64, d: usize| {
            if v.is_finite() {
                format!("{v:.d$}")
            } else {
                "-".into()
            }
        };
        format!(
            "\n| top {TOP_OF_RANKING} by the 0-shot mean, per terrain | scoops | jammed | jammed, same terrain, stiffness and depth | jammed, all scoops | swept ground's rise (mm): top | all | reaching B: in the top | all |\n|---|---|---|---|---|---|---|---|---|\n| {} terrains | {} | {} | {} | {} | {} | {} | {} | {} |\n",
            self.terrains,
            self.top(),
            f(self.top_jammed_share(), 2),
            f(self.matched_jammed_share(), 2),
            f(self.jammed_share(), 2),
            f(self.top_rise_mm(), 1),
            f(self.rise_mm(), 1),
            self.reaching_b_in_top,
            self.reaching_b,
        )
    }
}

/// A pooled uncentred correlation: sum(a b) / sqrt(sum(a^2) sum(b^2)).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PooledCorrelation {
    pub pairs: usize,
    sab: f64,
    saa: f64,
    sbb: f64,
}

impl PooledCorrelation {
    fn add(&mut self, a: f64, b: f64) {
        self.pairs += 1;
        self.sab += a * b;
        self.saa += a * a;
        self.sbb += b * b;
    }

    fn merge(&mut self, o: &PooledCorrelation) {
        self.pairs += o.pairs;
        self.sab += o.sab;
        self.saa += o.saa;
        self.sbb += o.sbb;
    }

    /// NaN without pairs (or without variation).
    pub fn value(&self) -> f64 {
        let d = (self.saa * self.sbb).sqrt();
        if self.pairs == 0 || d <= 0.0 {
            f64::NAN
        } else {
            self.sab / d
        }
    }
}

/// One bin of pairs.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PairBin {
    pub lo: f64,
    pub hi: f64,
    /// Mean of the model's implied correlation (both directions) over the
    /// bin's pairs; NaN for a model that does not adapt.
    implied_sum: f64,
    implied_n: usize,
    /// Residuals with the terrain's mean kept.
    pub residual: PooledCorrelation,
    /// Residuals with the terrain's mean removed.
    pub within: PooledCorrelation,
    /// The same, pairs with the same action but the place.
    pub within_same_action: PooledCorrelation,
}

impl PairBin {
    fn new(lo: f64, hi: f64) -> Self {
        Self {
            lo,
            hi,
            ..Default::default()
        }
    }

    pub fn implied(&self) -> f64 {
        if self.implied_n == 0 {
            f64::NAN
        } else {
            self.implied_sum / self.implied_n as f64
        }
    }

    pub fn pairs(&self) -> usize {
        self.residual.pairs
    }

    fn merge(&mut self, o: &PairBin) {
        self.implied_sum += o.implied_sum;
        self.implied_n += o.implied_n;
        self.residual.merge(&o.residual);
        self.within.merge(&o.within);
        self.within_same_action.merge(&o.within_same_action);
    }
}

/// The pairs of any number of terrains (and checkpoints), binned.
#[derive(Clone, Debug, PartialEq)]
pub struct ResidualStudy {
    pub terrains: usize,
    pub by_distance: Vec<PairBin>,
    pub by_implied: Vec<PairBin>,
    /// Pairs closer than `CLOSE_CM`, by `ActionDifference::ALL`.
    pub close_by_difference: Vec<PairBin>,
    /// Pairs farther than `FAR_CM`, by `ActionDifference::ALL`.
    pub far_by_difference: Vec<PairBin>,
    /// Pairs farther than `FAR_CM` with the same yaw and with another
    /// (depth and stiffness either way).
    pub far_by_yaw: [PairBin; 2],
    /// Pairs farther than `FAR_CM` on terrains whose scoops lie on more
    /// than one material: the same material under both, and another.
    pub far_by_material: [PairBin; 2],
    /// Per terrain of several materials (one entry per checkpoint): the
    /// share of its within-terrain residual variance that lies between
    /// the materials' mean residuals (what a model that told the
    /// materials apart could learn from a few shots and carry across the
    /// tray).
    pub material_share: Vec<(String, f64)>,
    pub ranking_top: RankingTop,
}

fn bins(edges: &[f64]) -> Vec<PairBin> {
    edges.windows(2).map(|w| PairBin::new(w[0], w[1])).collect()
}

fn bin_of(bins: &mut [PairBin], v: f64) -> Option<&mut PairBin> {
    bins.iter_mut().find(|b| v >= b.lo && v < b.hi)
}

impl Default for ResidualStudy {
    fn default() -> Self {
        Self {
            terrains: 0,
            by_distance: bins(&DISTANCE_EDGES_CM),
            by_implied: bins(&IMPLIED_EDGES),
            close_by_difference: ActionDifference::ALL
                .iter()
                .map(|_| PairBin::new(0.0, CLOSE_CM))
                .collect(),
            far_by_difference: ActionDifference::ALL
                .iter()
                .map(|_| PairBin::new(FAR_CM, f64::INFINITY))
                .collect(),
            far_by_yaw: std::array::from_fn(|_| PairBin::new(FAR_CM, f64::INFINITY)),
            far_by_material: std::array::from_fn(|_| PairBin::new(FAR_CM, f64::INFINITY)),
            material_share: vec![],
            ranking_top: RankingTop::default(),
        }
    }
}

impl ResidualStudy {
    /// Adds one terrain's pairs; a terrain whose residuals do not vary is
    /// left out.
    pub fn add(&mut self, t: &TerrainPairs) {
        let e: Vec<f64> = t
            .scoops
            .iter()
            .map(|s| s.volume_cm3 - s.mean0_cm3)
            .collect();
        let n = e.len();
        if n < 2 {
            return;
        }
        self.ranking_top.add(&t.scoops);
        let mean = e.iter().sum::<f64>() / n as f64;
        let rms = (e.iter().map(|v| v * v).sum::<f64>() / n as f64).sqrt();
        let sd = (e.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n as f64).sqrt();
        if !(rms > 0.0 && sd > 0.0) {
            return;
        }
        self.terrains += 1;
        let mixed = t.scoops.iter().any(|s| s.material != t.scoops[0].material);
        if mixed {
            let mut by_material = std::collections::BTreeMap::<i32, (f64, usize)>::new();
            for (s, e) in t.scoops.iter().zip(&e) {
                let m = by_material.entry(s.material).or_default();
                m.0 += e;
                m.1 += 1;
            }
            let between: f64 = by_material
                .values()
                .map(|(sum, k)| *k as f64 * (sum / *k as f64 - mean).powi(2))
                .sum();
            self.material_share
                .push((t.name.clone(), between / (n as f64 * sd * sd)));
        }
        for i in 0..n {
            for j in i + 1..n {
                let (a, b) = (&t.scoops[i], &t.scoops[j]);
                let implied = t.implied.as_ref().map(|m| 0.5 * (m[i][j] + m[j][i]));
                let raw = (e[i] / rms, e[j] / rms);
                let within = ((e[i] - mean) / sd, (e[j] - mean) / sd);
                let same = a.same_action(b);
                let record = |bin: &mut PairBin| {
                    if let Some(r) = implied {
                        bin.implied_sum += r;
                        bin.implied_n += 1;
                    }
                    bin.residual.add(raw.0, raw.1);
                    bin.within.add(within.0, within.1);
                    if same {
                        bin.within_same_action.add(within.0, within.1);
                    }
                };
                let apart = a.distance_cm(b);
                if let Some(bin) = bin_of(&mut self.by_distance, apart) {
                    record(bin);
                }
                let by_difference = if apart < CLOSE_CM {
                    Some(&mut self.close_by_difference)
                } else if apart > FAR_CM {
                    record(&mut self.far_by_yaw[usize::from(!a.same_yaw(b))]);
                    if mixed {
                        record(&mut self.far_by_material[usize::from(a.material != b.material)]);
                    }
                    Some(&mut self.far_by_difference)
                } else {
                    None
                };
                if let Some(bins) = by_difference {
                    let d = a.action_difference(b);
                    if let Some(k) = ActionDifference::ALL.iter().position(|&x| x == d) {
                        record(&mut bins[k]);
                    }
                }
                if let Some(r) = implied {
                    if let Some(bin) = bin_of(&mut self.by_implied, r) {
                        record(bin);
                    }
                }
            }
        }
    }

    pub fn merge(&mut self, o: &ResidualStudy) {
        self.terrains += o.terrains;
        self.ranking_top.merge(&o.ranking_top);
        self.material_share.extend(o.material_share.iter().cloned());
        for (a, b) in self.by_distance.iter_mut().zip(&o.by_distance) {
            a.merge(b);
        }
        for (a, b) in self.by_implied.iter_mut().zip(&o.by_implied) {
            a.merge(b);
        }
        for (a, b) in self
            .close_by_difference
            .iter_mut()
            .chain(self.far_by_difference.iter_mut())
            .chain(self.far_by_yaw.iter_mut())
            .chain(self.far_by_material.iter_mut())
            .zip(
                o.close_by_difference
                    .iter()
                    .chain(&o.far_by_difference)
                    .chain(&o.far_by_yaw)
                    .chain(&o.far_by_material),
            )
        {
            a.merge(b);
        }
    }

    /// Tables by distance, by implied correlation (where the model
    /// adapts), and of close pairs by how their actions differ.
    pub fn markdown(&self, title: &str) -> String {
        let f = |v: f64| {
            if v.is_finite() {
                format!("{v:+.3}")
            } else {
                "-".into()
            }
        };
        let edge = |v: f64| {
            if v.is_finite() {
                format!("{v}")
            } else if v > 0.0 {
                "inf".into()
            } else {
                "-inf".into()
            }
        };
        let mut md = format!("### {title} ({} terrains)\n\n", self.terrains);
        let rows = |md: &mut String, head: &str, bins: &[PairBin]| {
            md.push_str(&format!("| {head} | pairs | mean implied | residuals | within the terrain | same action, within | same-action pairs |\n|---|---|---|---|---|---|---|\n"));
            for b in bins {
                let _ = writeln!(
                    md,
                    "| {} - {} | {} | {} | {} | {} | {} | {} |",
                    edge(b.lo),
                    edge(b.hi),
                    b.pairs(),
                    f(b.implied()),
                    f(b.residual.value()),
                    f(b.within.value()),
                    f(b.within_same_action.value()),
                    b.within_same_action.pairs
                );
            }
        };
        rows(&mut md, "apart (cm)", &self.by_distance);
        if self.by_implied.iter().any(|b| b.pairs() > 0) {
            md.push('\n');
            rows(&mut md, "implied correlation", &self.by_implied);
        }
        let by_difference = |md: &mut String, head: String, rows: Vec<(&str, &PairBin)>| {
            md.push_str(&format!("\n| {head} | pairs | mean implied | residuals | within the terrain |\n|---|---|---|---|---|\n"));
            for (label, b) in rows {
                let _ = writeln!(
                    md,
                    "| {label} | {} | {} | {} | {} |",
                    b.pairs(),
                    f(b.implied()),
                    f(b.residual.value()),
                    f(b.within.value()),
                );
            }
        };
        fn labelled(bins: &[PairBin]) -> Vec<(&'static str, &PairBin)> {
            ActionDifference::ALL
                .iter()
                .map(|d| d.label())
                .zip(bins)
                .collect()
        }
        by_difference(
            &mut md,
            format!("closer than {CLOSE_CM} cm, differing in"),
            labelled(&self.close_by_difference),
        );
        let mut far = labelled(&self.far_by_difference);
        far.extend(FAR_YAW_LABELS.into_iter().zip(&self.far_by_yaw));
        far.extend(FAR_MATERIAL_LABELS.into_iter().zip(&self.far_by_material));
        by_difference(
            &mut md,
            format!("farther than {FAR_CM} cm, differing in"),
            far,
        );
        let shares = self.material_shares();
        if !shares.is_empty() {
            md.push_str("\n| terrain of several materials | checkpoints | between the materials' means, share of the within-terrain residual variance |\n|---|---|---|\n");
            for (name, n, share) in shares {
                let _ = writeln!(md, "| {name} | {n} | {share:.3} |");
            }
        }
        if self.ranking_top.terrains > 0 {
            md.push_str(&self.ranking_top.markdown());
        }
        md
    }

    /// Per terrain (first seen first): checkpoints and the mean share of
    /// `material_share`.
    pub fn material_shares(&self) -> Vec<(String, usize, f64)> {
        let mut out: Vec<(String, usize, f64)> = vec![];
        for (name, share) in &self.material_share {
            match out.iter_mut().find(|(n, _, _)| n == name) {
                Some((_, k, sum)) => {
                    *k += 1;
                    *sum += share;
                }
                None => out.push((name.clone(), 1, *share)),
            }
        }
        for (_, k, sum) in &mut out {
            *sum /= *k as f64;
        }
        out
    }

    /// CSV rows: kind (distance / implied), lo, hi, pairs, implied,
    /// residual, within, within_same_action, same_action_pairs.
    pub fn csv_rows(&self, label: &str) -> String {
        let mut out = String::new();
        let mut row = |kind: &str, b: &PairBin| {
            let _ = writeln!(
                out,
                "{label},{kind},{},{},{},{},{},{},{},{}",
                b.lo,
                b.hi,
                b.pairs(),
                b.implied(),
                b.residual.value(),
                b.within.value(),
                b.within_same_action.value(),
                b.within_same_action.pairs
            );
        };
        for b in &self.by_distance {
            row("distance_cm", b);
        }
        for b in &self.by_implied {
            row("implied", b);
        }
        for (d, b) in ActionDifference::ALL.iter().zip(&self.close_by_difference) {
            row(&format!("close differing in {}", d.label()), b);
        }
        for (d, b) in ActionDifference::ALL.iter().zip(&self.far_by_difference) {
            row(&format!("far differing in {}", d.label()), b);
        }
        for (label, b) in FAR_YAW_LABELS
            .into_iter()
            .zip(&self.far_by_yaw)
            .chain(FAR_MATERIAL_LABELS.into_iter().zip(&self.far_by_material))
        {
            row(&format!("far, {label}"), b);
        }
        // A terrain's material share in the `within` column.
        for (name, n, share) in self.material_shares() {
            let _ = writeln!(out, "{label},material share {name},,,{n},,,{share},,");
        }
        out
    }
}

/// The material the camera sees halfway along the ground each scoop
/// sweeps (x, y, yaw, depth as the dataset records them; at the paper's
/// 135 degree attack the tip travels as far forward as it goes down, then
/// `drag_length_m`), -1 where none.
pub fn materials_under(terrain: &Terrain, actions: &[[f32; 5]], drag_length_m: f64) -> Vec<i32> {
    actions
        .iter()
        .map(|a| {
            let (x, y, yaw, depth) = (a[0] as f64, a[1] as f64, a[2] as f64, a[3] as f64);
            let half = 0.5 * (depth + drag_length_m);
            terrain
                .visible_material_at(x + half * yaw.cos(), y + half * yaw.sin())
                .map_or(-1, i32::from)
        })
        .collect()
}

/// What `scoop eval residuals` studies.
pub struct StudyOptions {
    /// Dataset folder and which split's terrains to pair.
    pub data: PathBuf,
    pub split: Split,
    /// The simulator's assets (config/): each terrain is built again, as
    /// the dataset's generator built it, for the material under a scoop.
    pub assets_dir: PathBuf,
    /// Checkpoints, one folder per <method>-seed<seed>.
    pub models: PathBuf,
    pub config: ModelConfig,
    pub methods: Vec<Method>,
    pub seeds: Vec<u64>,
    pub device: Device,
    pub progress: bool,
    /// Keep every studied scoop (`StudyResults::scoops`, scoops.csv).
    pub keep_scoops: bool,
}

/// What `study` found: per method (its seeds pooled, in the order asked)
/// the binned pairs, and every scoop it studied, for analyses of one's own
/// (scoops.csv).
#[derive(Clone, Debug, Default)]
pub struct StudyResults {
    pub by_method: Vec<(Method, ResidualStudy)>,
    pub scoops: Vec<StudiedScoopOf>,
}

/// A studied scoop with the checkpoint and the terrain it came from.
#[derive(Clone, Debug, PartialEq)]
pub struct StudiedScoopOf {
    pub method: Method,
    pub seed: u64,
    pub terrain: String,
    pub scoop: StudiedScoop,
}

pub const SCOOPS_CSV_HEADER: &str =
    "method,seed,terrain,x_m,y_m,yaw_rad,depth_m,stiffness,material,volume_cm3,mean0_cm3,sd0_cm3,jammed,rise_mm";

impl StudiedScoopOf {
    fn csv_row(&self) -> String {
        let s = &self.scoop;
        format!(
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            self.method.name(),
            self.seed,
            self.terrain,
            s.xy_m[0],
            s.xy_m[1],
            s.yaw_rad,
            s.depth_m,
            s.stiffness,
            s.material,
            s.volume_cm3,
            s.mean0_cm3,
            s.sd0_cm3,
            u8::from(s.jammed),
            s.rise_mm.map_or(String::new(), |r| format!("{r:.2}"))
        )
    }
}

/// The pairs of every scoopable terrain of the split, per method (its
/// seeds pooled), in the order asked.
pub fn study(o: &StudyOptions) -> Result<StudyResults, EvalError> {
    let split = load_split(&o.data, o.split, &o.config)?;
    let terrains = test_terrains(&split, o.device)?;
    let assets = SimAssets::load(&o.assets_dir)
        .map_err(|e| EvalError::Data(format!("{}: {e}", o.assets_dir.display())))?;
    let specs = protocol::terrains(o.split, &assets.library, split.provenance.seed);
    // Terrains a user generated from recipes of their own are not the
    // protocol's: their scoops get no material (-1).
    let mut materials = vec![];
    for (t, terrain) in terrains.iter().enumerate() {
        let samples = &split.samples.tasks[t].samples;
        let actions: Vec<[f32; 5]> = samples
            .iter()
            .map(|&i| split.raw.actions[i as usize])
            .collect();
        let built = match specs.iter().find(|s| s.name == terrain.name) {
            Some(spec) if terrain.scoopable => Some(
                assets
                    .build(spec)
                    .map_err(|e| EvalError::Data(format!("{}: {e}", spec.name)))?,
            ),
            Some(_) => None,
            None => {
                log::warn!(
                    "{}: not a terrain of the protocol at dataset seed {}; its scoops get no material",
                    terrain.name,
                    split.provenance.seed
                );
                None
            }
        };
        materials.push(match built {
            Some(built) => materials_under(&built, &actions, o.config.drag_length_m),
            None => vec![-1; actions.len()],
        });
    }
    // Each scoop's jam and the rise of the ground its blade swept, from
    // its patch as recorded.
    let swept = scoop_dataset::swept_ground::SweptGround::of(&assets);
    let geometry = &split.patch;
    let per_patch = geometry.rows * geometry.cols;
    let outcomes: Vec<(Vec<bool>, Vec<Option<f64>>)> = split
        .samples
        .tasks
        .iter()
        .map(|task| {
            task.samples
                .iter()
                .map(|&i| {
                    let i = i as usize;
                    let patch = split
                        .raw
                        .patch_depth
                        .get(i * per_patch..(i + 1) * per_patch);
                    (
                        split.raw.status[i] == 1,
                        patch.and_then(|p| swept.rise_mm(p, geometry)),
                    )
                })
                .unzip()
        })
        .collect();
    let pb = crate::suite::bar(o.progress, (o.methods.len() * o.seeds.len()) as u64);
    let mut out = StudyResults::default();
    for &method in &o.methods {
        let mut pooled = ResidualStudy::default();
        for &seed in &o.seeds {
            pb.set_message(format!("{method} seed {seed}"));
            let (model, _) = load_checkpoint(&o.models, method, seed, &o.config, o.device)?;
            for (t, terrain) in terrains.iter().enumerate().filter(|(_, t)| t.scoopable) {
                let actions: Vec<[f32; 5]> = split.samples.tasks[t]
                    .samples
                    .iter()
                    .map(|&i| split.raw.actions[i as usize])
                    .collect();
                let pairs = terrain_pairs(model.as_ref(), terrain, &actions, &materials[t])?
                    .with_outcomes(&outcomes[t].0, &outcomes[t].1)?;
                pooled.add(&pairs);
                if !o.keep_scoops {
                    continue;
                }
                out.scoops
                    .extend(pairs.scoops.into_iter().map(|scoop| StudiedScoopOf {
                        method,
                        seed,
                        terrain: pairs.name.clone(),
                        scoop,
                    }));
            }
            pb.inc(1);
        }
        out.by_method.push((method, pooled));
    }
    pb.finish_and_clear();
    Ok(out)
}

/// residuals.md, residuals.csv and, where the scoops were kept,
/// scoops.csv under `out`; returns the Markdown.
pub fn write_reports(
    results: &StudyResults,
    o: &StudyOptions,
    out: &Path,
) -> Result<String, EvalError> {
    std::fs::create_dir_all(out).map_err(|error| EvalError::Io {
        path: out.to_path_buf(),
        error,
    })?;
    let seeds: Vec<String> = o.seeds.iter().map(u64::to_string).collect();
    let mut md = format!(
        "# Do a terrain's scoops say the right thing about each other?\n\nThe {} split of `{}`, its scoopable terrains; checkpoints of seeds {} pooled. For every pair of recorded scoops on a terrain: the model's implied correlation (observe one scoop a prior sd above its 0-shot mean: how many prior sds the other's mean moves; for a GP the correlation of the two noisy observations), and the pooled uncentred correlation of their residuals against the 0-shot mean, standardised per terrain: with the terrain's mean residual kept (\"residuals\", what an offset also explains), removed (\"within the terrain\", what can reorder the terrain's scoops), and the latter for pairs with the same yaw and stiffness and depths within {} cm (\"same action\"). A model ranks better after a scoop only where the within-terrain correlation of the pairs it links is as strong as it believes. Pairs are binned by how far apart the scoops start, then by the implied correlation; pairs closer than {CLOSE_CM} cm and farther than {FAR_CM} cm (whose swept ground cannot overlap: what they share within a terrain is how its materials behave unlike how they look, or answer an action) also by how their actions differ.\n\n",
        o.split.name(),
        o.data.display(),
        seeds.join(", "),
        100.0 * SAME_DEPTH_M
    );
    let mut csv = format!("{CSV_HEADER}\n");
    for (method, s) in &results.by_method {
        md.push_str(&s.markdown(method.name()));
        md.push('\n');
        csv.push_str(&s.csv_rows(method.name()));
    }
    let mut files = vec![("residuals.md", md.clone()), ("residuals.csv", csv)];
    if !results.scoops.is_empty() {
        let mut scoops = format!("{SCOOPS_CSV_HEADER}\n");
        for s in &results.scoops {
            scoops.push_str(&s.csv_row());
            scoops.push('\n');
        }
        files.push(("scoops.csv", scoops));
    }
    for (name, text) in files {
        let path = out.join(name);
        std::fs::write(&path, text).map_err(|error| EvalError::Io { path, error })?;
    }
    Ok(md)
}

pub const CSV_HEADER: &str =
    "model,bin,lo,hi,pairs,implied,residual,within,within_same_action,same_action_pairs";

#[cfg(test)]
mod tests {
    use super::*;

    fn scoop(x: f64, volume: f64, mean0: f64) -> StudiedScoop {
        StudiedScoop {
            xy_m: [x, 0.0],
            yaw_rad: 0.0,
            depth_m: 0.03,
            stiffness: 0.0,
            material: 0,
            volume_cm3: volume,
            mean0_cm3: mean0,
            sd0_cm3: 10.0,
            jammed: false,
            rise_mm: None,
        }
    }

    #[test]
    fn near_pairs_that_share_their_residual_correlate_and_far_ones_do_not() {
        // Four places 1 cm apart in pairs, the pairs 30 cm apart; each
        // pair shares its residual (+10 or -10 against a flat mean), so
        // the terrain's mean residual is 0: near pairs correlate at +1,
        // far ones at -1. The model believes near pairs correlate at 0.9
        // and far ones at 0.
        let scoops = vec![
            scoop(0.00, 40.0, 30.0),
            scoop(0.01, 40.0, 30.0),
            scoop(0.30, 20.0, 30.0),
            scoop(0.31, 20.0, 30.0),
        ];
        let near = |i: usize, j: usize| (i / 2 == j / 2) as u8 as f64 * 0.9;
        let implied = (0..4)
            .map(|i| (0..4).map(|j| near(i, j)).collect())
            .collect();
        let t = TerrainPairs {
            name: "t".into(),
            scoops,
            implied: Some(implied),
        };
        let mut s = ResidualStudy::default();
        s.add(&t);
        assert_eq!(s.terrains, 1);
        let first = &s.by_distance[0];
        assert_eq!(first.pairs(), 2);
        assert!((first.within.value() - 1.0).abs() < 1e-12);
        assert!((first.within_same_action.value() - 1.0).abs() < 1e-12);
        assert!((first.implied() - 0.9).abs() < 1e-12);
        // Both near pairs share their action.
        assert_eq!(s.close_by_difference[0].pairs(), 2);
        assert!(s.close_by_difference[1..].iter().all(|b| b.pairs() == 0));
        let far = s.by_distance.last().unwrap();
        assert_eq!(far.pairs(), 4);
        // The cross pairs (29 to 31 cm apart) have opposite residuals.
        assert!((far.within.value() + 1.0).abs() < 1e-12);
        assert!(far.implied().abs() < 1e-12);
        // By implied correlation: the 0.9 bin holds the near pairs.
        assert_eq!(s.by_implied[3].pairs(), 2);
        assert_eq!(s.by_implied[0].pairs(), 4);
        let md = s.markdown("kcmd");
        assert!(
            md.contains("| 0 - 2 | 2 | +0.900 | +1.000 | +1.000 | +1.000 | 2 |"),
            "{md}"
        );
        // A terrain whose residuals do not vary is left out.
        let flat = TerrainPairs {
            name: "flat".into(),
            scoops: vec![scoop(0.0, 30.0, 30.0), scoop(0.1, 30.0, 30.0)],
            implied: None,
        };
        s.add(&flat);
        assert_eq!(s.terrains, 1);
        let mut twice = s.clone();
        twice.merge(&s);
        assert_eq!(twice.by_distance[0].pairs(), 4);
        assert!((twice.by_distance[0].within.value() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn close_pairs_are_told_apart_by_how_their_actions_differ() {
        let base = scoop(0.10, 40.0, 30.0);
        let deeper = StudiedScoop {
            depth_m: 0.05,
            xy_m: [0.11, 0.0],
            ..base.clone()
        };
        let turned = StudiedScoop {
            yaw_rad: 0.5,
            ..base.clone()
        };
        let stiff = StudiedScoop {
            stiffness: 1.0,
            ..base.clone()
        };
        let both = StudiedScoop {
            stiffness: 1.0,
            ..deeper.clone()
        };
        assert_eq!(base.action_difference(&base), ActionDifference::None);
        assert_eq!(base.action_difference(&deeper), ActionDifference::Depth);
        assert_eq!(base.action_difference(&turned), ActionDifference::Yaw);
        assert_eq!(base.action_difference(&stiff), ActionDifference::Stiffness);
        assert_eq!(base.action_difference(&both), ActionDifference::Several);
        // Within SAME_DEPTH_M the depth counts as the same.
        let close_depth = StudiedScoop {
            depth_m: 0.035,
            ..base.clone()
        };
        assert_eq!(base.action_difference(&close_depth), ActionDifference::None);
        let far = StudiedScoop {
            xy_m: [0.5, 0.0],
            ..deeper.clone()
        };
        let mut s = ResidualStudy::default();
        s.add(&TerrainPairs {
            name: "t".into(),
            scoops: vec![base, deeper, scoop(0.2, 10.0, 30.0), far],
            implied: None,
        });
        // Only (base, deeper) is close: 1 cm apart, depth only.
        let counts: Vec<usize> = s.close_by_difference.iter().map(PairBin::pairs).collect();
        assert_eq!(counts, [0, 1, 0, 0, 0]);
        let md = s.markdown("sl");
        assert!(md.contains("| depth only | 1 |"), "{md}");
        // Farther than FAR_CM: base against `far` differs in depth,
        // `deeper` and `far` only in place; both share the yaw. The 0.2
        // scoop is 30 cm from `far`: not far enough.
        let far: Vec<usize> = s.far_by_difference.iter().map(PairBin::pairs).collect();
        assert_eq!(far, [1, 1, 0, 0, 0]);
        assert_eq!(s.far_by_yaw.each_ref().map(PairBin::pairs), [2, 0]);
        assert!(
            md.contains("| the same yaw (depth, stiffness any) | 2 |"),
            "{md}"
        );
        assert!(s
            .csv_rows("sl")
            .contains("sl,far differing in depth only,36,inf,1,"));
    }

    #[test]
    fn far_pairs_on_one_material_share_what_that_material_does() {
        // Two materials, scoops 40 cm apart, each material with its own residual
        // (+10, -10): within the terrain, far pairs on one material
        // correlate at +1, pairs across the two at -1.
        // Scoops 40 cm apart, the first two on material 0, the others on 1.
        let two_materials = |name: &str, volumes: [f64; 4]| TerrainPairs {
            name: name.into(),
            scoops: volumes
                .iter()
                .enumerate()
                .map(|(k, &v)| StudiedScoop {
                    material: (k / 2) as i32,
                    ..scoop(0.4 * k as f64, v, 30.0)
                })
                .collect(),
            implied: None,
        };
        let mut s = ResidualStudy::default();
        s.add(&two_materials("partition", [40.0, 40.0, 20.0, 20.0]));
        let [same, other] = &s.far_by_material;
        assert_eq!((same.pairs(), other.pairs()), (2, 4));
        // The materials' means (+10, -10) are all of the variance.
        assert_eq!(s.material_shares().len(), 1);
        assert!((s.material_shares()[0].2 - 1.0).abs() < 1e-12);
        assert!((same.within.value() - 1.0).abs() < 1e-12);
        assert!((other.within.value() + 1.0).abs() < 1e-12);
        // A terrain of one material says nothing about materials.
        let single = TerrainPairs {
            name: "single".into(),
            scoops: vec![scoop(0.0, 40.0, 30.0), scoop(0.5, 20.0, 30.0)],
            implied: None,
        };
        s.add(&single);
        assert_eq!(s.terrains, 2);
        assert_eq!(s.far_by_material.each_ref().map(PairBin::pairs), [2, 4]);
        assert_eq!(s.far_by_yaw.each_ref().map(PairBin::pairs), [7, 0]);
        let md = s.markdown("sl");
        assert!(md.contains("| the same material, on terrains of several | 2 | - | "));
        assert!(md.contains("| partition | 1 | 1.000 |"), "{md}");
        assert!(!md.contains("| single |"), "{md}");
        // Half of a terrain's variance between its materials: +-1 around
        // material means of +-1.
        let mut half = ResidualStudy::default();
        half.add(&two_materials("half", [32.0, 30.0, 30.0, 28.0]));
        half.merge(&s);
        let shares = half.material_shares();
        assert_eq!(shares[0].0, "half");
        assert!((shares[0].2 - 0.5).abs() < 1e-12, "{shares:?}");
        assert_eq!(shares.len(), 2);
    }

    #[test]
    fn a_kept_scoop_is_a_row_under_the_header() {
        let kept = StudiedScoopOf {
            method: Method::Kcmd,
            seed: 2,
            terrain: "single_rock".into(),
            scoop: StudiedScoop {
                material: 7,
                ..scoop(0.25, 40.5, 30.0)
            },
        };
        let row = kept.csv_row();
        let fields: Vec<&str> = row.split(',').collect();
        let header: Vec<&str> = SCOOPS_CSV_HEADER.split(',').collect();
        assert_eq!(fields.len(), header.len());
        let at = |name: &str| fields[header.iter().position(|h| *h == name).unwrap()];
        assert_eq!(
            (at("method"), at("seed"), at("terrain")),
            ("kcmd", "2", "single_rock")
        );
        assert_eq!((at("x_m"), at("material")), ("0.25", "7"));
        assert_eq!(
            (at("volume_cm3"), at("mean0_cm3"), at("sd0_cm3")),
            ("40.5", "30", "10")
        );
    }

    #[test]
    fn an_offset_is_in_the_residuals_but_not_within_the_terrain() {
        // Every scoop 10 below its mean, plus +-1 alternating: the raw
        // residuals correlate strongly everywhere, the within part does
        // not.
        let scoops: Vec<_> = (0..20)
            .map(|i| {
                scoop(
                    0.05 * i as f64,
                    20.0 + if i % 2 == 0 { 1.0 } else { -1.0 },
                    30.0,
                )
            })
            .collect();
        let mut s = ResidualStudy::default();
        s.add(&TerrainPairs {
            name: "t".into(),
            scoops,
            implied: None,
        });
        let all: Vec<&PairBin> = s.by_distance.iter().filter(|b| b.pairs() > 0).collect();
        assert!(all.iter().all(|b| b.residual.value() > 0.9));
        assert!(all.iter().all(|b| b.implied().is_nan()));
        assert!(s.by_implied.iter().all(|b| b.pairs() == 0));
        assert!(!s.markdown("sl").contains("| implied correlation |"));
        assert!(s.csv_rows("sl").starts_with("sl,distance_cm,0,2,"));
    }

    #[test]
    fn the_top_of_a_ranking_is_told_against_scoops_that_dig_alike() {
        // 20 scoops of one stiffness and depth: the 10 ranked first rise
        // 8 mm and 4 of them jam; the 10 others lie level and 1 jams; the
        // 5 largest volumes lie in the top.
        let scoops: Vec<StudiedScoop> = (0..20)
            .map(|i| {
                let top = i < 10;
                let jammed = if top { i < 4 } else { i == 19 };
                StudiedScoop {
                    jammed,
                    rise_mm: Some(if top { 8.0 } else { 0.0 }),
                    ..scoop(
                        0.01 * i as f64,
                        if jammed { 0.0 } else { 100.0 - i as f64 },
                        200.0 - i as f64,
                    )
                }
            })
            .collect();
        let mut top = RankingTop::default();
        top.add(&scoops);
        assert_eq!((top.terrains, top.top()), (1, 10));
        assert!((top.top_jammed_share() - 0.4).abs() < 1e-12);
        // Each top scoop's 19 others: 5 jams less its own for the first 4.
        let matched = (4.0 * 4.0 / 19.0 + 6.0 * 5.0 / 19.0) / 10.0;
        assert!((top.matched_jammed_share() - matched).abs() < 1e-12);
        assert!((top.jammed_share() - 0.25).abs() < 1e-12);
        assert_eq!((top.top_rise_mm(), top.rise_mm()), (8.0, 4.0));
        assert_eq!((top.reaching_b_in_top, top.reaching_b), (5, 5));
        let mut twice = top;
        twice.merge(&top);
        assert_eq!(twice.top(), 20);
        assert!((twice.top_jammed_share() - 0.4).abs() < 1e-12);
        assert!((twice.matched_jammed_share() - matched).abs() < 1e-12);
        let mut study = ResidualStudy::default();
        study.add(&TerrainPairs {
            name: "t".into(),
            scoops,
            implied: None,
        });
        assert!(
            study
                .markdown("sl")
                .contains("| 1 terrains | 10 | 0.40 | 0.24 | 0.25 | 8.0 | 4.0 | 5 | 5 |"),
            "{}",
            study.markdown("sl")
        );
    }
}
