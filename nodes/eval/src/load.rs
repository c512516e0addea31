//! Dataset splits as model samples.

use std::path::Path;

use scoop_dataset::{Dataset, Split, SplitData, TerrainSpec};
use scoop_model::checkpoint::DatasetProvenance;
use scoop_model::{ModelConfig, SampleSource, ScoopSamples};

use crate::EvalError;

/// One split: the model's tensors, the raw records and the terrains.
pub struct LoadedSplit {
    pub samples: ScoopSamples,
    pub raw: SplitData,
    pub terrains: Vec<TerrainSpec>,
    pub provenance: DatasetProvenance,
    /// The manifest's patch geometry (how `raw`'s patches are laid out).
    pub patch: scoop_perception::PatchGeometry,
}

pub fn load_split(
    dir: &Path,
    split: Split,
    config: &ModelConfig,
) -> Result<LoadedSplit, EvalError> {
    let dataset = Dataset::open(dir)?;
    let raw = dataset.split(split)?;
    let entry = dataset.manifest.splits.get(split.name()).ok_or_else(|| {
        EvalError::Data(format!(
            "{}: no `{}` split in the manifest",
            dir.display(),
            split.name()
        ))
    })?;
    let g = &dataset.manifest.patch;
    let src = SampleSource {
        rows: g.rows,
        cols: g.cols,
        patch_rgb: &raw.patch_rgb,
        patch_depth: &raw.patch_depth,
        actions: &raw.actions,
        volume_cm3: &raw.volume_cm3,
        task: &raw.terrain,
        tasks: entry
            .terrains
            .iter()
            .map(|t| (t.name.clone(), t.materials.clone()))
            .collect(),
    };
    let samples = ScoopSamples::new(&src, config)
        .map_err(|e| EvalError::Data(format!("{} {}: {e}", dir.display(), split.name())))?;
    let provenance = DatasetProvenance {
        path: dir.display().to_string(),
        config_hash: dataset.manifest.config_hash.clone(),
        seed: dataset.manifest.seed,
        scoops: raw.actions.len(),
        tasks: entry.terrains.len(),
    };
    Ok(LoadedSplit {
        samples,
        terrains: entry.terrains.clone(),
        raw,
        provenance,
        patch: *g,
    })
}
