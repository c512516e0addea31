//! What the eval integration tests share: the repository root and a small
//! test split drawn as the dataset generator draws it.

use std::path::{Path, PathBuf};

use scoop_dataset::{GenerateOptions, SimAssets, Split, SplitPlatforms};

pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The test split as `scoop dataset generate --splits test` draws it, with
/// `scoops` a terrain, written to `out`; `planned`: only scoops the arm can
/// plan (`--collection planned`), else every drawn scoop.
pub fn test_split(out: &Path, scoops: usize, planned: bool) {
    let planned_by = planned.then(|| SplitPlatforms::new(&root().join("config"), &root()).unwrap());
    scoop_dataset::generate(
        &SimAssets::load(&root().join("config")).unwrap(),
        &GenerateOptions {
            out: out.to_path_buf(),
            seed: 0,
            splits: vec![Split::Test],
            scoops_per_terrain: scoops,
            fresh_train_terrain: false,
            train_sampling: Default::default(),
            planned_by,
            progress: false,
        },
    )
    .unwrap();
}
