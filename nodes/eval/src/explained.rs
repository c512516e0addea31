//! What the camera explains of a scoop's outcome (#13, part 3): on the
//! repeatability study's anchors (scoop_dataset::repeatability), a
//! model's prediction from the anchor's patch against the mean of the
//! anchor's repeats on fresh copies of the terrain.
//!
//! Per terrain, with A anchors of R repeats each, m the repeat means, p
//! the predictions: a single draw's variance splits into per-scoop
//! chance (the mean variance of repeats) and what stays at a location
//! (Var(m) - chance / R). Of the latter the prediction accounts for
//! Var(m) - Var(m - p); the rest, Var(m - p) - chance / R, is fixed at
//! the location but not seen by the model: hidden structure, or what the
//! model cannot read from the patch. The mean error (m - p) is the
//! terrain-level offset, which a single parameter adapted on the support
//! set would remove. The model is a lower bound on what the camera holds.

use std::fmt::Write as _;

use scoop_dataset::repeatability::{mean, variance, TerrainRepeatability};
use scoop_model::data::{action_features, location_tensor, patch_tensor};
use scoop_model::{QueryBatch, ScoopInputs, Support, VolumeModel};

use crate::EvalError;

/// One terrain's split (cm^6, except `offset_cm3`).
#[derive(Clone, Debug, PartialEq)]
pub struct TerrainExplained {
    pub name: String,
    pub anchors: usize,
    /// A single draw's variance: location + chance.
    pub total: f64,
    pub chance: f64,
    /// What stays at a location: Var(m) - chance / R.
    pub location: f64,
    /// Of it, what the prediction accounts for: Var(m) - Var(m - p).
    pub seen: f64,
    /// Of it, fixed but unseen: Var(m - p) - chance / R.
    pub unseen: f64,
    /// Mean of m - p: the terrain-level offset.
    pub offset_cm3: f64,
}

/// The model's 0-shot predictions for every anchor, then the split per
/// terrain (terrains whose anchors all scooped nothing are left out).
pub fn explain(
    results: &[TerrainRepeatability],
    model: &dyn VolumeModel,
    patch: (usize, usize),
) -> Result<Vec<TerrainExplained>, EvalError> {
    let config = model.config().clone();
    let mut out = vec![];
    for t in results {
        if t.anchors.len() < 2 {
            continue;
        }
        let rgb: Vec<u8> = t.anchors.iter().flat_map(|a| a.patch_rgb.clone()).collect();
        let depth: Vec<f32> = t
            .anchors
            .iter()
            .flat_map(|a| a.patch_depth.clone())
            .collect();
        let (d, s): (Vec<f32>, Vec<f32>) = t
            .anchors
            .iter()
            .map(|a| (a.action[3] as f32, a.action[4] as f32))
            .unzip();
        let inputs = ScoopInputs {
            patches: patch_tensor(patch.0, patch.1, &rgb, &depth, &config)
                .map_err(|e| EvalError::Data(format!("{}: {e}", t.name)))?,
            action: action_features(&d, &s, &config),
            location: location_tensor(
                &t.anchors
                    .iter()
                    .map(|a| [a.action[0] as f32, a.action[1] as f32, a.action[2] as f32])
                    .collect::<Vec<_>>(),
            ),
        };
        let p = model.predict(&QueryBatch::from_inputs(&inputs), &Support::empty(&inputs))?;
        let repeats: Vec<Vec<f64>> = t.anchors.iter().map(|a| a.repeats_cm3.clone()).collect();
        let predicted: Vec<f64> = p.mean_cm3.iter().map(|v| *v as f64).collect();
        out.extend(split(&t.name, &repeats, &predicted));
    }
    Ok(out)
}

/// The split of one terrain from each anchor's repeats and prediction;
/// None where nothing varies.
pub fn split(name: &str, repeats: &[Vec<f64>], predicted: &[f64]) -> Option<TerrainExplained> {
    let m: Vec<f64> = repeats.iter().map(|r| mean(r)).collect();
    let r = repeats.iter().map(Vec::len).min().unwrap_or(1).max(1) as f64;
    let chance = mean(&repeats.iter().map(|r| variance(r)).collect::<Vec<_>>());
    let err: Vec<f64> = m.iter().zip(predicted).map(|(m, p)| m - p).collect();
    let (var_m, var_err) = (variance(&m), variance(&err));
    if !(var_m + chance > 0.0) {
        return None;
    }
    let location = var_m - chance / r;
    Some(TerrainExplained {
        name: name.to_string(),
        anchors: m.len(),
        total: location + chance,
        chance,
        location,
        seen: var_m - var_err,
        unseen: var_err - chance / r,
        offset_cm3: mean(&err),
    })
}

/// Shares of each terrain's single-draw variance, and their means over
/// terrains.
pub fn markdown(rows: &[TerrainExplained], model: &str) -> String {
    let mut md = format!(
        "## What the camera explains\n\nThe anchors' patches (the untouched terrain's camera frame, as the dataset crops them) through `{model}` with no support set, against each anchor's mean over its repeats. Shares of a single draw's variance: per-scoop chance; fixed at the location and accounted for by the prediction (\"seen\"); fixed at the location but not accounted for (\"unseen\": hidden structure, or what this model cannot read from the patch; the model is a lower bound on what the camera holds). A share can fall below 0 where the prediction varies against the outcome. Offset: the mean of outcome minus prediction over the terrain's anchors (cm^3), what one adapted parameter would remove.\n\n| terrain | anchors | total (cm^6) | chance | seen | unseen | offset (cm^3) |\n|---|---|---|---|---|---|---|\n"
    );
    let share = |v: f64, t: &TerrainExplained| v / t.total;
    for t in rows {
        let _ = writeln!(
            md,
            "| {} | {} | {:.0} | {:.2} | {:.2} | {:.2} | {:+.1} |",
            t.name,
            t.anchors,
            t.total,
            share(t.chance, t),
            share(t.seen, t),
            share(t.unseen, t),
            t.offset_cm3
        );
    }
    let avg = |f: &dyn Fn(&TerrainExplained) -> f64| mean(&rows.iter().map(f).collect::<Vec<_>>());
    let _ = writeln!(
        md,
        "| mean over terrains | | {:.0} | {:.2} | {:.2} | {:.2} | {:+.1} (mean abs {:.1}) |",
        avg(&|t| t.total),
        avg(&|t| share(t.chance, t)),
        avg(&|t| share(t.seen, t)),
        avg(&|t| share(t.unseen, t)),
        avg(&|t| t.offset_cm3),
        avg(&|t| t.offset_cm3.abs())
    );
    md
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_perfect_prediction_sees_everything_fixed_and_an_offset_is_apart() {
        let repeats = vec![
            vec![9.0, 11.0],
            vec![19.0, 21.0],
            vec![39.0, 41.0],
            vec![59.0, 61.0],
        ];
        let exact = split("t", &repeats, &[10.0, 20.0, 40.0, 60.0]).unwrap();
        assert!((exact.chance - 2.0).abs() < 1e-12);
        assert!((exact.seen - exact.location - exact.chance / 2.0).abs() < 1e-9);
        assert!((exact.unseen + exact.chance / 2.0).abs() < 1e-9);
        assert!((exact.total - exact.location - exact.chance).abs() < 1e-9);
        // The same shape 5 cm^3 too low: only the offset changes.
        let low = split("t", &repeats, &[5.0, 15.0, 35.0, 55.0]).unwrap();
        assert_eq!((low.seen, low.unseen), (exact.seen, exact.unseen));
        assert!((low.offset_cm3 - 5.0).abs() < 1e-12);
        // A flat prediction sees nothing.
        let flat = split("t", &repeats, &[30.0; 4]).unwrap();
        assert!(flat.seen.abs() < 1e-9 && (flat.unseen - flat.location).abs() < 1e-9);
        assert!(split("t", &[vec![0.0, 0.0], vec![0.0, 0.0]], &[1.0, 2.0]).is_none());
        assert!(markdown(&[exact], "sl").contains("| t | 4 |"));
    }
}
