//! kCMD's task splits: a mean split and a kernel split per fold.

use rand::seq::SliceRandom;
use rand::Rng;
use serde::{Deserialize, Serialize};

/// How the tasks of a fold are divided.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum SplitRule {
    /// Paper: a random reference task; the half of all tasks nearest to it
    /// in Sinkhorn divergence (ties by index; the reference itself at
    /// distance 0) form the mean split, the farther half the kernel split.
    OptimalTransport,
    /// Ablation: a random half of the tasks forms the mean split.
    Random,
    /// Ablation ("Manual Split", by material): a random half of the
    /// training materials are the fold's mean materials; a task goes to the
    /// mean split when its primary material (first listed) is one of them,
    /// otherwise to the kernel split, so the two splits' terrains are led
    /// by different materials.
    Material,
}

#[derive(Debug, Clone, PartialEq)]
pub struct TaskSplit {
    pub reference: usize,
    pub mean: Vec<usize>,
    pub kernel: Vec<usize>,
}

/// Splits tasks `0..n` by distance to `reference` (row of `distances`).
pub fn split_by_distance(distances: &[Vec<f64>], reference: usize) -> TaskSplit {
    let n = distances.len();
    let mut order: Vec<usize> = (0..n).collect();
    // Stable sort: equal distances keep index order; the reference (0) first.
    order.sort_by(|&a, &b| {
        let (da, db) = (
            if a == reference {
                -1.0
            } else {
                distances[reference][a]
            },
            if b == reference {
                -1.0
            } else {
                distances[reference][b]
            },
        );
        da.total_cmp(&db)
    });
    let half = n.div_ceil(2);
    let mut mean = order[..half].to_vec();
    let mut kernel = order[half..].to_vec();
    mean.sort_unstable();
    kernel.sort_unstable();
    TaskSplit {
        reference,
        mean,
        kernel,
    }
}

/// One fold's split under `rule`. `materials[t]` lists task t's materials,
/// primary first.
pub fn draw_split(
    rule: SplitRule,
    distances: Option<&[Vec<f64>]>,
    materials: &[Vec<String>],
    rng: &mut impl Rng,
) -> Option<TaskSplit> {
    let n = materials.len();
    if n < 2 {
        return None;
    }
    match rule {
        SplitRule::OptimalTransport => Some(split_by_distance(distances?, rng.random_range(0..n))),
        SplitRule::Random => {
            let mut order: Vec<usize> = (0..n).collect();
            order.shuffle(rng);
            let half = n.div_ceil(2);
            let (mut mean, mut kernel) = (order[..half].to_vec(), order[half..].to_vec());
            let reference = mean[0];
            mean.sort_unstable();
            kernel.sort_unstable();
            Some(TaskSplit {
                reference,
                mean,
                kernel,
            })
        }
        SplitRule::Material => {
            let mut all: Vec<&String> = materials.iter().flatten().collect();
            all.sort();
            all.dedup();
            // A few draws: a random half of materials can leave one side empty.
            for _ in 0..100 {
                let mut shuffled = all.clone();
                shuffled.shuffle(rng);
                let chosen = &shuffled[..all.len().div_ceil(2)];
                let (mean, kernel): (Vec<usize>, Vec<usize>) = (0..n)
                    .partition(|&t| materials[t].first().is_some_and(|m| chosen.contains(&m)));
                if !mean.is_empty() && !kernel.is_empty() {
                    let reference = mean[rng.random_range(0..mean.len())];
                    return Some(TaskSplit {
                        reference,
                        mean,
                        kernel,
                    });
                }
            }
            None
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn distance_split_puts_the_nearest_half_with_the_reference() {
        // Tasks on a line: distance = |i - j|.
        let d: Vec<Vec<f64>> = (0..7)
            .map(|i| (0..7).map(|j| (i as f64 - j as f64).abs()).collect())
            .collect();
        let s = split_by_distance(&d, 0);
        assert_eq!(s.mean, vec![0, 1, 2, 3]);
        assert_eq!(s.kernel, vec![4, 5, 6]);
        let s = split_by_distance(&d, 3);
        assert!(s.mean.contains(&3) && s.kernel.contains(&0) && s.kernel.contains(&6));
    }

    #[test]
    fn material_split_separates_primary_materials() {
        let m: Vec<Vec<String>> = ["sand", "corn", "sand", "mulch", "gravel", "corn"]
            .iter()
            .map(|s| vec![s.to_string(), "pebbles".to_string()])
            .collect();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        for _ in 0..20 {
            let s = draw_split(SplitRule::Material, None, &m, &mut rng).unwrap();
            let primary = |ts: &[usize]| {
                ts.iter()
                    .map(|&t| m[t][0].clone())
                    .collect::<std::collections::BTreeSet<_>>()
            };
            assert!(primary(&s.mean).is_disjoint(&primary(&s.kernel)));
            assert_eq!(s.mean.len() + s.kernel.len(), 6);
        }
    }
}
