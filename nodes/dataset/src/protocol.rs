//! Which terrains each split holds, following the paper:
//! - train: 51 terrains of the 8 training materials, 8 Single (one per
//!   material), 25 Partition and 18 Mixture, each a unique combination;
//! - test: 16 terrains, 4 each of Single, Mixture, Partition and Layers,
//!   every one holding a novel material (Rock, Packing Peanuts, Cardboard
//!   Sheet, Bedding), every novel material appearing at least once, and no
//!   Cardboard Sheet in a Mixture (nor under a Layers top);
//! - owlat: the Comet / Regolith terrain.

use rand::seq::IndexedRandom;
use rand::Rng;
use serde::{Deserialize, Serialize};

use scoop_sim::material::{MaterialKind, MaterialLibrary, MaterialSplit};
use scoop_sim::noise::rng;
use scoop_sim::recipe::Composition;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Split {
    Train,
    Test,
    Owlat,
}

impl Split {
    pub const ALL: [Split; 3] = [Split::Train, Split::Test, Split::Owlat];

    pub fn name(self) -> &'static str {
        match self {
            Self::Train => "train",
            Self::Test => "test",
            Self::Owlat => "owlat",
        }
    }

    pub fn parse(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|x| x.name() == s)
    }

    /// Training scoops act on the evolving terrain; test and OWLAT scoops
    /// each start from the initial terrain (see docs/DATASET.md).
    pub fn fresh_terrain_per_scoop(self) -> bool {
        self != Self::Train
    }
}

/// One terrain of a split: which recipe, with which materials, from which seed.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TerrainSpec {
    pub index: usize,
    pub name: String,
    pub recipe: String,
    pub composition: Composition,
    pub materials: Vec<String>,
    pub seed: u64,
}

fn spec(
    index: usize,
    recipe: &str,
    composition: Composition,
    materials: Vec<&str>,
    seed: u64,
) -> TerrainSpec {
    TerrainSpec {
        index,
        name: format!("{}_{}", composition.name(), materials.join("+")),
        recipe: recipe.to_string(),
        composition,
        materials: materials.into_iter().map(String::from).collect(),
        seed,
    }
}

/// Unique 2- or 3-material combinations drawn from `pool`.
fn unique_combos<R: Rng>(
    pool: &[&str],
    count: usize,
    taken: &mut Vec<Vec<String>>,
    r: &mut R,
) -> Vec<Vec<String>> {
    let mut out = Vec::new();
    let mut guard = 0;
    while out.len() < count && guard < 100_000 {
        guard += 1;
        let n = if r.random::<f64>() < 0.6 { 2 } else { 3 };
        let mut pick: Vec<String> = pool.choose_multiple(r, n).map(|s| s.to_string()).collect();
        let mut key = pick.clone();
        key.sort();
        if !taken.contains(&key) {
            taken.push(key);
            // Partition order decides which region holds which material.
            pick.rotate_left(r.random_range(0..n));
            out.push(pick);
        }
    }
    out
}

/// The terrains of `split`, deterministic in `seed`.
pub fn terrains(split: Split, library: &MaterialLibrary, seed: u64) -> Vec<TerrainSpec> {
    let mut r = rng(seed, 100 + split as u64);
    let terrain_seed = |r: &mut dyn rand::RngCore| r.next_u64();
    match split {
        Split::Train => {
            let pool = library.names(MaterialSplit::Train);
            let mut specs = Vec::new();
            for m in &pool {
                let s = terrain_seed(&mut r);
                specs.push(spec(specs.len(), "single", Composition::Single, vec![m], s));
            }
            let mut taken = Vec::new();
            for combo in unique_combos(&pool, 25, &mut taken, &mut r) {
                let s = terrain_seed(&mut r);
                specs.push(spec(
                    specs.len(),
                    "partition",
                    Composition::Partition,
                    combo.iter().map(String::as_str).collect(),
                    s,
                ));
            }
            let mut taken = Vec::new();
            for combo in unique_combos(&pool, 18, &mut taken, &mut r) {
                let s = terrain_seed(&mut r);
                specs.push(spec(
                    specs.len(),
                    "mixture",
                    Composition::Mixture,
                    combo.iter().map(String::as_str).collect(),
                    s,
                ));
            }
            specs
        }
        Split::Test => {
            let novel = library.names(MaterialSplit::Test);
            let train = library.names(MaterialSplit::Train);
            let granular_novel: Vec<&str> = novel
                .iter()
                .copied()
                .filter(|n| {
                    library
                        .id(n)
                        .is_some_and(|id| library.get(id).kind == MaterialKind::Granular)
                })
                .collect();
            let mut specs = Vec::new();
            // Single: each novel material once (a rock terrain is a rock field).
            for m in &novel {
                let s = terrain_seed(&mut r);
                let (recipe, mats) = match library.id(m).map(|id| library.get(id).kind) {
                    Some(MaterialKind::RigidPlate) => ("cardboard_sheet", vec![*m]),
                    _ if *m == "rock" => ("rock_field", vec![*m]),
                    _ => ("single", vec![*m]),
                };
                specs.push(spec(specs.len(), recipe, Composition::Single, mats, s));
            }
            // Mixture: a granular novel material with one or two others; never cardboard.
            for k in 0..4 {
                let lead = granular_novel[k % granular_novel.len()];
                let mut mats = vec![lead];
                let others: Vec<&str> = train
                    .iter()
                    .chain(granular_novel.iter())
                    .copied()
                    .filter(|o| *o != lead)
                    .collect();
                let extra = if r.random::<bool>() { 1 } else { 2 };
                mats.extend(others.choose_multiple(&mut r, extra));
                let s = terrain_seed(&mut r);
                specs.push(spec(specs.len(), "mixture", Composition::Mixture, mats, s));
            }
            // Partition: each novel material leads one (cardboard may be a region).
            for lead in &novel {
                let others: Vec<&str> = train
                    .iter()
                    .chain(novel.iter())
                    .copied()
                    .filter(|o| o != lead)
                    .collect();
                let mut mats = vec![*lead];
                let extra = if r.random::<bool>() { 1 } else { 2 };
                mats.extend(others.choose_multiple(&mut r, extra));
                let shift = r.random_range(0..mats.len());
                mats.rotate_left(shift);
                let s = terrain_seed(&mut r);
                specs.push(spec(
                    specs.len(),
                    "partition",
                    Composition::Partition,
                    mats,
                    s,
                ));
            }
            // Layers: a novel top over a training material, or a training top
            // hiding a novel one (the paper's Packing Peanuts over Slates).
            for k in 0..4 {
                let novel_one = granular_novel[k % granular_novel.len()];
                let other = *train.choose(&mut r).expect("training materials");
                let mats = if k % 2 == 0 {
                    vec![novel_one, other]
                } else {
                    vec![other, novel_one]
                };
                let s = terrain_seed(&mut r);
                specs.push(spec(specs.len(), "layers", Composition::Layers, mats, s));
            }
            specs
        }
        Split::Owlat => vec![spec(
            0,
            "owlat",
            Composition::Single,
            vec!["regolith", "comet"],
            terrain_seed(&mut r),
        )],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lib() -> MaterialLibrary {
        MaterialLibrary::load(&scoop_sim::config_path("materials.yaml")).unwrap()
    }

    #[test]
    fn train_split_follows_the_paper() {
        let specs = terrains(Split::Train, &lib(), 0);
        assert_eq!(specs.len(), 51);
        let count = |c| specs.iter().filter(|s| s.composition == c).count();
        assert_eq!(
            (
                count(Composition::Single),
                count(Composition::Partition),
                count(Composition::Mixture)
            ),
            (8, 25, 18)
        );
        let mut keys: Vec<(Composition, Vec<String>)> = specs
            .iter()
            .map(|s| {
                let mut m = s.materials.clone();
                m.sort();
                (s.composition, m)
            })
            .collect();
        let n = keys.len();
        keys.sort_by(|a, b| format!("{a:?}").cmp(&format!("{b:?}")));
        keys.dedup();
        assert_eq!(keys.len(), n, "combinations are unique");
        let train = lib()
            .names(MaterialSplit::Train)
            .into_iter()
            .map(String::from)
            .collect::<Vec<_>>();
        assert!(specs
            .iter()
            .all(|s| s.materials.iter().all(|m| train.contains(m))));
    }

    #[test]
    fn test_split_follows_the_papers_constraints() {
        let l = lib();
        let specs = terrains(Split::Test, &l, 0);
        assert_eq!(specs.len(), 16);
        for c in [
            Composition::Single,
            Composition::Mixture,
            Composition::Partition,
            Composition::Layers,
        ] {
            assert_eq!(specs.iter().filter(|s| s.composition == c).count(), 4);
        }
        let novel = l.names(MaterialSplit::Test);
        assert!(
            specs
                .iter()
                .all(|s| s.materials.iter().any(|m| novel.contains(&m.as_str()))),
            "each holds a novel material"
        );
        for n in &novel {
            assert!(
                specs.iter().any(|s| s.materials.iter().any(|m| m == n)),
                "{n} appears"
            );
        }
        assert!(!specs.iter().any(|s| s.composition == Composition::Mixture
            && s.materials.iter().any(|m| m == "cardboard_sheet")));
        assert!(!specs.iter().any(|s| s.composition == Composition::Layers
            && s.materials.iter().any(|m| m == "cardboard_sheet")));
    }

    #[test]
    fn splits_are_deterministic_in_the_seed() {
        let l = lib();
        assert_eq!(terrains(Split::Test, &l, 3), terrains(Split::Test, &l, 3));
        assert_ne!(terrains(Split::Train, &l, 3), terrains(Split::Train, &l, 4));
    }
}
