//! Simulated deployment and k-shot prediction accuracy (paper, Results:
//! Simulated Experiments) on the static test database.

use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use scoop_model::{Method, QueryBatch, ScoopInputs, Support, VolumeModel};
use serde::Serialize;
use tch::{Device, Tensor};

use crate::load::LoadedSplit;
use crate::EvalError;

/// A test terrain's 100 recorded scoops, all from its one initial image.
pub struct TestTerrain {
    pub name: String,
    pub composition: String,
    pub inputs: ScoopInputs,
    pub volume_cm3: Vec<f32>,
    /// B: the 5th largest reward of the terrain.
    pub threshold_cm3: f32,
    /// Scoops with reward >= B (5 unless tied).
    pub successes: usize,
    /// False for Single Cardboard Sheet, which the deployment experiment skips.
    pub scoopable: bool,
}

pub fn test_terrains(split: &LoadedSplit, device: Device) -> Vec<TestTerrain> {
    split
        .samples
        .tasks
        .iter()
        .enumerate()
        .map(|(t, task)| {
            let (inputs, _) = split.samples.task(t);
            let volume_cm3: Vec<f32> = task
                .samples
                .iter()
                .map(|&i| split.samples.volume_cm3[i as usize])
                .collect();
            let mut sorted = volume_cm3.clone();
            sorted.sort_by(|a, b| b.total_cmp(a));
            let threshold_cm3 = sorted.get(4).copied().unwrap_or(f32::INFINITY);
            let spec = &split.terrains[t];
            let composition = spec.composition.name().to_string();
            TestTerrain {
                name: task.name.clone(),
                scoopable: !(composition == "single" && spec.materials == ["cardboard_sheet"]),
                composition,
                inputs: inputs.to_device(device),
                successes: volume_cm3.iter().filter(|&&v| v >= threshold_cm3).count(),
                volume_cm3,
                threshold_cm3,
            }
        })
        .collect()
}

/// Expected attempts of a policy drawing untried scoops uniformly at random
/// until one of the `successes` good ones: (N + 1) / (successes + 1).
pub fn random_policy_attempts(terrain: &TestTerrain) -> f64 {
    (terrain.volume_cm3.len() as f64 + 1.0) / (terrain.successes as f64 + 1.0)
}

#[derive(Debug, Clone, Serialize)]
pub struct DeploymentTrace {
    pub attempts: usize,
    pub chosen: Vec<usize>,
    pub rewards_cm3: Vec<f32>,
}

/// Acquisition score: UCB `mean + gamma std` for adaptive methods, the mean
/// (greedy) for SL.
pub fn scores(method: Method, mean: &[f32], std: &[f32], gamma: f64) -> Vec<f64> {
    mean.iter()
        .zip(std)
        .map(|(&m, &s)| {
            if method.adapts() {
                m as f64 + gamma * s as f64
            } else {
                m as f64
            }
        })
        .collect()
}

/// One simulated deployment: pick the best-scoring untried scoop, receive
/// its recorded reward, add it to the support set, until reward >= B.
pub fn deploy(
    model: &dyn VolumeModel,
    terrain: &TestTerrain,
    gamma: f64,
) -> Result<DeploymentTrace, EvalError> {
    let n = terrain.volume_cm3.len();
    let query = QueryBatch::from_inputs(&terrain.inputs);
    let mut tried = vec![false; n];
    let mut chosen: Vec<usize> = Vec::new();
    let mut rewards = Vec::new();
    for attempt in 1..=n {
        let support = if chosen.is_empty() {
            Support::empty(&terrain.inputs)
        } else {
            let idx: Vec<i64> = chosen.iter().map(|&i| i as i64).collect();
            let idx = Tensor::from_slice(&idx).to_device(terrain.inputs.patches.device());
            Support {
                inputs: terrain.inputs.select(&idx),
                volume_cm3: rewards.clone(),
            }
        };
        let pred = model.predict(&query, &support)?;
        let s = scores(model.method(), &pred.mean_cm3, &pred.std_cm3(), gamma);
        let best = (0..n)
            .filter(|&i| !tried[i])
            .max_by(|&a, &b| s[a].total_cmp(&s[b]).then(b.cmp(&a)))
            .ok_or_else(|| EvalError::Data(format!("{}: no untried scoop left", terrain.name)))?;
        tried[best] = true;
        chosen.push(best);
        let r = terrain.volume_cm3[best];
        rewards.push(r);
        if r >= terrain.threshold_cm3 {
            return Ok(DeploymentTrace {
                attempts: attempt,
                chosen,
                rewards_cm3: rewards,
            });
        }
    }
    Err(EvalError::Data(format!(
        "{}: no scoop reached B = {}",
        terrain.name, terrain.threshold_cm3
    )))
}

/// How well k-shot predictions fit the query scoops, averaged over draws.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PredictionScores {
    /// cm^3, mean absolute error of the predicted mean.
    pub mae_cm3: f64,
    /// Mean negative log-likelihood (nats per scoop, volumes in cm^3) of the
    /// measured volumes under the Gaussian predictive; None for a point
    /// estimate (zero predicted variance).
    pub nll: Option<f64>,
    /// Share of query scoops within 1 and 2 predicted standard deviations
    /// of the mean (a calibrated Gaussian: 0.683 and 0.954).
    pub within_1sd: Option<f64>,
    pub within_2sd: Option<f64>,
}

/// k-shot accuracy: `draws` random splits into `query_size` query scoops
/// and a pool of the rest; the k-shot support is the pool's first k.
/// Returns the scores on the query set per entry of `shots`.
pub fn prediction_scores(
    model: &dyn VolumeModel,
    terrain: &TestTerrain,
    shots: &[usize],
    query_size: usize,
    draws: usize,
    seed: u64,
) -> Result<Vec<PredictionScores>, EvalError> {
    let n = terrain.volume_cm3.len();
    if query_size + shots.iter().copied().max().unwrap_or(0) > n {
        return Err(EvalError::Data(format!(
            "{}: {n} scoops cannot hold {query_size} queries and {shots:?} shots",
            terrain.name
        )));
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let dev = terrain.inputs.patches.device();
    // Sums over draws: MAE, NLL, in 1 sd, in 2 sd; and whether every draw
    // had a variance to score.
    let mut sums = vec![[0.0f64; 4]; shots.len()];
    let mut probabilistic = vec![true; shots.len()];
    for _ in 0..draws {
        let mut order: Vec<i64> = (0..n as i64).collect();
        order.shuffle(&mut rng);
        let (query_idx, pool) = order.split_at(query_size);
        let query_inputs = terrain
            .inputs
            .select(&Tensor::from_slice(query_idx).to_device(dev));
        let query = QueryBatch::from_inputs(&query_inputs);
        for (slot, &k) in shots.iter().enumerate() {
            let support_idx = &pool[..k];
            let support = Support {
                inputs: terrain
                    .inputs
                    .select(&Tensor::from_slice(support_idx).to_device(dev)),
                volume_cm3: support_idx
                    .iter()
                    .map(|&i| terrain.volume_cm3[i as usize])
                    .collect(),
            };
            let pred = model.predict(&query, &support)?;
            // Per-draw sums over the queries, then means.
            let mut draw = [0.0f64; 4];
            for ((&i, &m), &var) in query_idx.iter().zip(&pred.mean_cm3).zip(&pred.variance_cm6) {
                let err = (terrain.volume_cm3[i as usize] - m) as f64;
                draw[0] += err.abs();
                let var = var as f64;
                if var > 0.0 && var.is_finite() {
                    draw[1] +=
                        0.5 * (2.0 * std::f64::consts::PI * var).ln() + err * err / (2.0 * var);
                    let z = err.abs() / var.sqrt();
                    draw[2] += f64::from(u8::from(z <= 1.0));
                    draw[3] += f64::from(u8::from(z <= 2.0));
                } else {
                    probabilistic[slot] = false;
                }
            }
            for (total, d) in sums[slot].iter_mut().zip(draw) {
                *total += d / query_size as f64 / draws as f64;
            }
        }
    }
    Ok(sums
        .into_iter()
        .zip(probabilistic)
        .map(|(t, p)| PredictionScores {
            mae_cm3: t[0],
            nll: p.then_some(t[1]),
            within_1sd: p.then_some(t[2]),
            within_2sd: p.then_some(t[3]),
        })
        .collect())
}
