//! How much of a simulated scoop's outcome is fixed by the terrain at its
//! location and how much is per-scoop chance (#13, part 3): the same
//! action on fresh copies of a test terrain, and actions moved a growing
//! distance from it, each on a fresh copy. On real ground a location's
//! hidden arrangement of particles stays put until disturbed, so two
//! scoops of one spot differ only by chance (the robot's repeatability,
//! force noise, spill, measurement), and scoops of nearby spots share
//! what is buried there. A few scoops can teach a model only what is
//! fixed.
//!
//! For each terrain: `total` is the variance of one draw of each anchor
//! action; `chance` the mean variance of repeats of one anchor; the
//! semivariogram gamma(d) = E[(v(a) - v(a moved by d))^2] / 2 over
//! single draws, with gamma(0) from pairs of repeats. If outcomes were
//! spatially coherent, gamma would rise from `chance` toward `total`
//! over the distance hidden structure spans.

use std::fmt::Write as _;
use std::path::Path;

use indicatif::ProgressBar;
use rand::Rng;
use rayon::prelude::*;
use scoop_core::Action;
use scoop_perception::TrayHeightmap;
use scoop_sim::noise::rng;
use scoop_sim::render::{render, Camera};

use crate::format::DatasetError;
use crate::generate::{random_action, scoop_from_observation, GenerateError, SimAssets};
use crate::protocol::{terrains, Split, TerrainSpec};

/// What the study draws (config in the command's flags; seeds fixed).
#[derive(Clone, Debug, PartialEq)]
pub struct RepeatabilityOptions {
    /// Random actions per terrain (the dataset's distribution).
    pub anchors: usize,
    /// Fresh-copy repeats of each anchor (>= 2).
    pub repeats: usize,
    /// m: how far each anchor is moved, same yaw, depth, stiffness.
    pub distances_m: Vec<f64>,
    /// The test split's dataset seed (its terrains).
    pub dataset_seed: u64,
    /// The study's own draws (anchors, directions, physics).
    pub seed: u64,
}

impl RepeatabilityOptions {
    pub fn check(&self) -> Result<(), GenerateError> {
        let bad = |field: &str, value: String, why: &str| {
            Err(GenerateError::Other(format!(
                "repeatability: {field} = {value}: {why}"
            )))
        };
        if self.repeats < 2 {
            return bad(
                "repeats",
                self.repeats.to_string(),
                "at least 2 are needed for a variance",
            );
        }
        if self.anchors < 2 {
            return bad(
                "anchors",
                self.anchors.to_string(),
                "at least 2 are needed for a variance",
            );
        }
        if let Some(d) = self
            .distances_m
            .iter()
            .find(|d| !(d.is_finite() && **d > 0.0))
        {
            return bad(
                "distances_m",
                d.to_string(),
                "distances must be positive and finite",
            );
        }
        Ok(())
    }
}

/// One anchor action's outcomes (measured cm^3 as the dataset records
/// them, and the true held volume).
#[derive(Clone, Debug, PartialEq)]
pub struct AnchorOutcomes {
    pub action: [f64; 5],
    pub repeats_cm3: Vec<f64>,
    pub repeats_true_cm3: Vec<f64>,
    /// Per distance (the options' order): the moved action's outcome, None
    /// where no direction kept it in the action area.
    pub moved_cm3: Vec<Option<f64>>,
    /// The patch the camera gives the anchor on the untouched terrain
    /// (as the dataset records it): what a model sees of the location.
    pub patch_rgb: Vec<u8>,
    pub patch_depth: Vec<f32>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct TerrainRepeatability {
    pub name: String,
    pub anchors: Vec<AnchorOutcomes>,
}

/// Per terrain: the variance split and the semivariogram.
#[derive(Clone, Debug, PartialEq)]
pub struct RepeatabilitySummary {
    pub name: String,
    pub mean_cm3: f64,
    /// cm^6: variance of one draw of each anchor.
    pub total: f64,
    /// cm^6: mean variance of an anchor's repeats (measured volume).
    pub chance: f64,
    /// cm^6: the same for the true held volume (no measurement noise).
    pub chance_true: f64,
    /// cm^6, gamma(0) then gamma(d) per distance (NaN where no pairs).
    pub gamma: Vec<f64>,
}

impl RepeatabilitySummary {
    /// The share of the outcome's variance that is per-scoop chance.
    pub fn chance_share(&self) -> f64 {
        if self.total > 0.0 {
            (self.chance / self.total).min(1.0)
        } else {
            f64::NAN
        }
    }
}

/// The study on the test split's terrains (all of them but those whose
/// scoops are all empty), one terrain per rayon task.
pub fn study(
    assets: &SimAssets,
    options: &RepeatabilityOptions,
    progress: &ProgressBar,
) -> Result<Vec<TerrainRepeatability>, GenerateError> {
    options.check()?;
    let specs = terrains(Split::Test, &assets.library, options.dataset_seed);
    progress.set_length(specs.len() as u64);
    specs
        .par_iter()
        .map(|spec| {
            let t = study_terrain(assets, spec, options);
            progress.inc(1);
            t
        })
        .collect()
}

fn study_terrain(
    assets: &SimAssets,
    spec: &TerrainSpec,
    options: &RepeatabilityOptions,
) -> Result<TerrainRepeatability, GenerateError> {
    let mut terrain = assets.build(spec)?;
    let initial = terrain.clone();
    // The camera and the frame as the test split has them.
    let camera = Camera::from_config(&assets.sim.camera, &mut rng(spec.seed, 2));
    let frame = render(
        &terrain,
        &assets.library,
        &camera,
        &assets.sim,
        &mut rng(spec.seed, 3),
    );
    let map = TrayHeightmap::from_rgbd(
        &frame,
        &camera.tray_from_camera,
        &assets.perception.heightmap,
    );
    let study_seed = spec.seed ^ options.seed.wrapping_mul(0x9e37_79b9_7f4a_7c15);
    let mut r_action = rng(study_seed, 40);
    let (xr, yr) = assets.action_area();
    let mut scoop = |action: &Action, stream: u64| {
        let (row, outcome) = scoop_from_observation(
            assets,
            &mut terrain,
            &map,
            &camera,
            action,
            &mut rng(study_seed, stream),
        );
        terrain.restore_window(&initial, outcome.window);
        (
            row.volume_cm3 as f64,
            row.true_volume_cm3 as f64,
            row.patch_rgb,
            row.patch_depth,
        )
    };
    let mut anchors = Vec::with_capacity(options.anchors);
    for a in 0..options.anchors {
        let action = random_action(assets, &mut r_action);
        let stream = |k: usize| 1000 + (a * 1000 + k) as u64;
        let draws: Vec<_> = (0..options.repeats)
            .map(|k| scoop(&action, stream(k)))
            .collect();
        let (repeats_cm3, repeats_true_cm3): (Vec<f64>, Vec<f64>) =
            draws.iter().map(|d| (d.0, d.1)).unzip();
        let (_, _, patch_rgb, patch_depth) = draws.into_iter().next().unwrap_or_default();
        let mut moved_cm3 = Vec::with_capacity(options.distances_m.len());
        for (i, d) in options.distances_m.iter().enumerate() {
            let inside = (0..16).find_map(|_| {
                let theta = r_action.random_range(0.0..std::f64::consts::TAU);
                let (x, y) = (action.x + d * theta.cos(), action.y + d * theta.sin());
                (x >= xr[0] && x <= xr[1] && y >= yr[0] && y <= yr[1]).then_some((x, y))
            });
            moved_cm3.push(inside.map(|(x, y)| {
                let moved = Action { x, y, ..action };
                scoop(&moved, stream(options.repeats + i)).0
            }));
        }
        anchors.push(AnchorOutcomes {
            action: [
                action.x,
                action.y,
                action.yaw,
                action.depth,
                action.stiffness.code() as f64,
            ],
            repeats_cm3,
            repeats_true_cm3,
            moved_cm3,
            patch_rgb,
            patch_depth,
        });
    }
    Ok(TerrainRepeatability {
        name: spec.name.clone(),
        anchors,
    })
}

/// Mean (0 values: 0).
pub fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len().max(1) as f64
}

/// Sample variance (n - 1).
pub fn variance(v: &[f64]) -> f64 {
    if v.len() < 2 {
        return f64::NAN;
    }
    let m = mean(v);
    v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len() - 1) as f64
}

pub fn summarize(t: &TerrainRepeatability, distances: usize) -> RepeatabilitySummary {
    let first: Vec<f64> = t.anchors.iter().map(|a| a.repeats_cm3[0]).collect();
    let chance = mean(
        &t.anchors
            .iter()
            .map(|a| variance(&a.repeats_cm3))
            .collect::<Vec<_>>(),
    );
    let chance_true = mean(
        &t.anchors
            .iter()
            .map(|a| variance(&a.repeats_true_cm3))
            .collect::<Vec<_>>(),
    );
    let half_sq = |pairs: Vec<(f64, f64)>| {
        if pairs.is_empty() {
            f64::NAN
        } else {
            pairs.iter().map(|(a, b)| (a - b).powi(2)).sum::<f64>() / (2.0 * pairs.len() as f64)
        }
    };
    let mut gamma = vec![half_sq(
        t.anchors
            .iter()
            .map(|a| (a.repeats_cm3[0], a.repeats_cm3[1]))
            .collect(),
    )];
    for i in 0..distances {
        gamma.push(half_sq(
            t.anchors
                .iter()
                .filter_map(|a| {
                    a.moved_cm3
                        .get(i)
                        .copied()
                        .flatten()
                        .map(|m| (a.repeats_cm3[0], m))
                })
                .collect(),
        ));
    }
    RepeatabilitySummary {
        name: t.name.clone(),
        mean_cm3: mean(&first),
        total: variance(&first),
        chance,
        chance_true,
        gamma,
    }
}

/// The report: per terrain the split of the variance and gamma(d) as a
/// share of the total, then the pooled shares.
pub fn markdown(summaries: &[RepeatabilitySummary], options: &RepeatabilityOptions) -> String {
    let mut md = String::new();
    let _ = writeln!(
        md,
        "# How repeatable a simulated scoop is\n\n`scoop dataset repeatability`: on each test terrain (dataset seed {}), {} random actions, each scooped {} times on fresh copies of the terrain (only the physics' draws differ: the robot's repeatability offset, force noise, coarse-grain wedging, spill, the volume measurement) and once moved by each distance (same yaw, depth, stiffness; a fresh copy each). Study seed {}.\n",
        options.dataset_seed, options.anchors, options.repeats, options.seed
    );
    let _ = writeln!(
        md,
        "Chance share: the mean variance of repeats of one action over the variance across actions (one draw each); 1 means an action's outcome is no more predictable from where it is than a fresh draw. gamma(d) / total: the semivariogram of outcomes d apart as a share of the total; spatially fixed hidden structure would show as gamma rising from the chance share at d = 0 toward 1 at the distance it spans.\n"
    );
    let mut head = String::from("| terrain | mean (cm^3) | total sd (cm^3) | chance sd | chance sd, true volume | chance share | gamma(0)");
    let mut rule = String::from("|---|---|---|---|---|---|---");
    for d in &options.distances_m {
        let _ = write!(head, " | {:.0} cm", d * 100.0);
        rule.push_str("|---");
    }
    let _ = writeln!(md, "{head} |\n{rule}|");
    for s in summaries {
        let mut row = format!(
            "| {} | {:.1} | {:.1} | {:.1} | {:.1} | {:.2}",
            s.name,
            s.mean_cm3,
            s.total.sqrt(),
            s.chance.sqrt(),
            s.chance_true.sqrt(),
            s.chance_share()
        );
        for g in &s.gamma {
            let _ = write!(row, " | {:.2}", g / s.total);
        }
        let _ = writeln!(md, "{row} |");
    }
    let pooled: Vec<&RepeatabilitySummary> = summaries.iter().filter(|s| s.total > 1.0).collect();
    let share = |f: &dyn Fn(&RepeatabilitySummary) -> f64| {
        mean(
            &pooled
                .iter()
                .map(|s| f(s))
                .filter(|v| v.is_finite())
                .collect::<Vec<_>>(),
        )
    };
    let _ = writeln!(
        md,
        "\nOver the {} terrains whose outcomes vary (total sd > 1 cm^3): mean chance share {:.2} (true volume: {:.2}); gamma / total at 0 {}.\n",
        pooled.len(),
        share(&|s| s.chance_share()),
        share(&|s| (s.chance_true / s.total).min(1.0)),
        std::iter::once(0.0)
            .chain(options.distances_m.iter().copied())
            .enumerate()
            .map(|(i, d)| format!(
                "{}{:.2}",
                if i == 0 { String::new() } else { format!(", {:.0} cm ", d * 100.0) },
                share(&|s| s.gamma[i] / s.total)
            ))
            .collect::<String>()
    );
    md
}

/// One row per scoop: terrain, anchor, kind (repeat k or moved d), the
/// action, measured and true volume.
pub fn csv(results: &[TerrainRepeatability], options: &RepeatabilityOptions) -> String {
    let mut out = String::from(
        "terrain,anchor,kind,x,y,yaw,depth,stiffness,distance_m,volume_cm3,true_volume_cm3\n",
    );
    for t in results {
        for (a, anchor) in t.anchors.iter().enumerate() {
            let [x, y, yaw, depth, stiff] = anchor.action;
            for (k, (v, tv)) in anchor
                .repeats_cm3
                .iter()
                .zip(&anchor.repeats_true_cm3)
                .enumerate()
            {
                let _ = writeln!(
                    out,
                    "{},{a},repeat{k},{x:.4},{y:.4},{yaw:.4},{depth:.4},{stiff},0,{v:.2},{tv:.2}",
                    t.name
                );
            }
            for (d, m) in options.distances_m.iter().zip(&anchor.moved_cm3) {
                if let Some(m) = m {
                    let _ = writeln!(
                        out,
                        "{},{a},moved,{x:.4},{y:.4},{yaw:.4},{depth:.4},{stiff},{d},{m:.2},",
                        t.name
                    );
                }
            }
        }
    }
    out
}

/// Writes repeatability.md and repeatability.csv into `out`; returns the
/// Markdown.
pub fn write_reports(
    results: &[TerrainRepeatability],
    options: &RepeatabilityOptions,
    out: &Path,
) -> Result<String, DatasetError> {
    std::fs::create_dir_all(out).map_err(|error| DatasetError::Io {
        path: out.to_path_buf(),
        error,
    })?;
    let summaries: Vec<RepeatabilitySummary> = results
        .iter()
        .map(|t| summarize(t, options.distances_m.len()))
        .collect();
    let md = markdown(&summaries, options);
    for (name, text) in [
        ("repeatability.md", &md),
        ("repeatability.csv", &csv(results, options)),
    ] {
        let path = out.join(name);
        std::fs::write(&path, text).map_err(|error| DatasetError::Io { path, error })?;
    }
    Ok(md)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn anchor(repeats: &[f64], moved: &[Option<f64>]) -> AnchorOutcomes {
        AnchorOutcomes {
            action: [0.0; 5],
            repeats_cm3: repeats.to_vec(),
            repeats_true_cm3: repeats.to_vec(),
            moved_cm3: moved.to_vec(),
            patch_rgb: vec![],
            patch_depth: vec![],
        }
    }

    #[test]
    fn the_summary_splits_chance_from_what_stays_at_a_location() {
        // Two locations, 10 and 50 cm^3, each repeated within +-1; moved
        // 1 cm an action keeps its value, moved far it takes the other's.
        let t = TerrainRepeatability {
            name: "t".into(),
            anchors: vec![
                anchor(&[11.0, 9.0], &[Some(11.0), Some(50.0)]),
                anchor(&[51.0, 49.0], &[Some(51.0), Some(10.0)]),
            ],
        };
        let s = summarize(&t, 2);
        assert!((s.chance - 2.0).abs() < 1e-9, "{}", s.chance);
        assert!((s.total - 800.0).abs() < 1e-9, "{}", s.total);
        assert!((s.gamma[0] - 2.0).abs() < 1e-9);
        assert_eq!(s.gamma[1], 0.0);
        assert!((s.gamma[2] - (39.0f64.powi(2) + 41.0f64.powi(2)) / 4.0).abs() < 1e-9);
        assert!(s.chance_share() < 0.01);
        let md = markdown(
            &[s],
            &RepeatabilityOptions {
                anchors: 2,
                repeats: 2,
                distances_m: vec![0.01, 0.2],
                dataset_seed: 0,
                seed: 0,
            },
        );
        assert!(
            md.contains("| t | 31.0 | 28.3 | 1.4 | 1.4 | 0.00 | 0.00 | 0.00 | 1.00 |"),
            "{md}"
        );
    }

    #[test]
    fn bad_options_name_the_field() {
        let mut o = RepeatabilityOptions {
            anchors: 4,
            repeats: 1,
            distances_m: vec![0.01],
            dataset_seed: 0,
            seed: 0,
        };
        assert!(o.check().unwrap_err().to_string().contains("repeats = 1"));
        o.repeats = 3;
        o.distances_m = vec![-0.1];
        assert!(o
            .check()
            .unwrap_err()
            .to_string()
            .contains("distances_m = -0.1"));
    }
}
