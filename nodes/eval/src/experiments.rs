//! Simulated deployment and k-shot prediction accuracy (paper, Results:
//! Simulated Experiments) on the static test database.

use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use scoop_core::{Action, ScoopStatus};
use scoop_model::{Method, QueryBatch, ScoopInputs, Support, VolumeModel};
use scoop_planner::scoring::{model_score, Policy};
use scoop_planner::StoppedGround;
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
    /// Each scoop's action and whether the arm's protective stop ended it,
    /// as recorded (what a replay of the stopped-ground rule reads).
    pub actions: Vec<Action>,
    pub jammed: Vec<bool>,
    /// B: the 5th largest reward of the terrain.
    pub threshold_cm3: f32,
    /// Scoops with reward >= B (5 unless tied).
    pub successes: usize,
    /// False for Single Cardboard Sheet, which the deployment experiment skips.
    pub scoopable: bool,
}

pub fn test_terrains(split: &LoadedSplit, device: Device) -> Result<Vec<TestTerrain>, EvalError> {
    split
        .samples
        .tasks
        .iter()
        .enumerate()
        .map(|(t, task)| {
            let (inputs, _) = split.samples.task(t);
            let actions = task
                .samples
                .iter()
                .map(|&i| split.raw.action(i as usize))
                .collect::<Result<Vec<Action>, _>>()?;
            let jammed = task
                .samples
                .iter()
                .map(|&i| Ok(split.raw.scoop_status(i as usize)? == ScoopStatus::Jammed))
                .collect::<Result<Vec<bool>, EvalError>>()?;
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
            Ok(TestTerrain {
                name: task.name.clone(),
                scoopable: !(composition == "single" && spec.materials == ["cardboard_sheet"]),
                composition,
                inputs: inputs.to_device(device),
                successes: volume_cm3.iter().filter(|&&v| v >= threshold_cm3).count(),
                volume_cm3,
                actions,
                jammed,
                threshold_cm3,
            })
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
    /// How the scores ranked the untried scoops at each of the first
    /// `RANKED_ATTEMPTS` attempts (the deployment goes on that far for it
    /// even after B; `attempts` and `chosen` stop at B).
    pub ranking: Vec<RankingStep>,
}

/// Attempts whose ranking a deployment records: every terrain, solved or
/// not, contributes to each, so they compare methods on the same trials.
pub const RANKED_ATTEMPTS: usize = 5;

/// How well one attempt's predictions ranked the scoops not yet tried
/// (the diagnosis of #13: does conditioning improve the top of the
/// ranking, or only the average fit?).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RankingStep {
    /// 1-based; the support holds attempt - 1 results.
    pub attempt: usize,
    /// Spearman correlation over the untried scoops of the recorded
    /// volume with the predicted mean, and with the policy's score.
    pub mean_rho: f64,
    pub score_rho: f64,
    /// Share of the untried scoops whose recorded volume the chosen one
    /// reaches (1: the best left).
    pub chosen_quantile: f64,
    /// How many of the 5 best untried scoops (recorded) are among the 5
    /// best-scored.
    pub top5_hits: usize,
}

/// Ranks with ties averaged (1-based).
fn ranks(v: &[f64]) -> Vec<f64> {
    let mut order: Vec<usize> = (0..v.len()).collect();
    order.sort_by(|&a, &b| v[a].total_cmp(&v[b]));
    let mut r = vec![0.0; v.len()];
    let mut i = 0;
    while i < order.len() {
        let mut j = i;
        while j + 1 < order.len() && v[order[j + 1]] == v[order[i]] {
            j += 1;
        }
        let rank = (i + j) as f64 / 2.0 + 1.0;
        for &k in &order[i..=j] {
            r[k] = rank;
        }
        i = j + 1;
    }
    r
}

/// Spearman's rank correlation; NaN where either side is constant.
pub fn spearman(a: &[f64], b: &[f64]) -> f64 {
    let (ra, rb) = (ranks(a), ranks(b));
    let n = ra.len() as f64;
    let (ma, mb) = (ra.iter().sum::<f64>() / n, rb.iter().sum::<f64>() / n);
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (x, y) in ra.iter().zip(&rb) {
        sab += (x - ma) * (y - mb);
        saa += (x - ma).powi(2);
        sbb += (y - mb).powi(2);
    }
    sab / (saa * sbb).sqrt()
}

/// The ranking of the untried scoops at one attempt.
fn ranking_step(
    attempt: usize,
    untried: &[usize],
    mean: &[f32],
    score: &[f64],
    truth: &[f32],
    chosen: usize,
) -> RankingStep {
    let t: Vec<f64> = untried.iter().map(|&i| truth[i] as f64).collect();
    let m: Vec<f64> = untried.iter().map(|&i| mean[i] as f64).collect();
    let s: Vec<f64> = untried.iter().map(|&i| score[i]).collect();
    let best_by = |v: &[f64]| {
        let mut order: Vec<usize> = (0..v.len()).collect();
        order.sort_by(|&a, &b| v[b].total_cmp(&v[a]));
        order.truncate(5);
        order
    };
    let (true_top, scored_top) = (best_by(&t), best_by(&s));
    let reached = truth[chosen] as f64;
    RankingStep {
        attempt,
        mean_rho: spearman(&m, &t),
        score_rho: spearman(&s, &t),
        chosen_quantile: t.iter().filter(|&&v| v <= reached).count() as f64 / t.len() as f64,
        top5_hits: scored_top.iter().filter(|i| true_top.contains(i)).count(),
    }
}

/// How a deployment scores: `adaptive` (UCB, the paper's, or Reach) with
/// `gamma` for the methods that adapt, greedy for SL.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Acquisition {
    pub adaptive: Policy,
    pub gamma: f64,
}

impl std::fmt::Display for Acquisition {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.adaptive {
            Policy::Ucb => write!(f, "UCB gamma = {}", self.gamma),
            Policy::Reach => f.write_str("Reach (the chance of reaching B under the predictive)"),
            other => f.write_str(other.name()),
        }
    }
}

impl Default for Acquisition {
    fn default() -> Self {
        Self::PAPER
    }
}

impl Acquisition {
    /// The paper's: UCB with gamma 2.
    pub const PAPER: Acquisition = Acquisition {
        adaptive: Policy::Ucb,
        gamma: 2.0,
    };

    /// The policy `method` deploys with.
    pub fn policy(self, method: Method) -> Policy {
        if method.adapts() {
            self.adaptive
        } else {
            Policy::Greedy
        }
    }
}

/// Acquisition scores as the planner computes them (`model_score`) for
/// a terrain whose threshold is `threshold_cm3`.
pub fn scores(
    method: Method,
    mean: &[f32],
    std: &[f32],
    acquisition: Acquisition,
    threshold_cm3: f64,
) -> Vec<f64> {
    let policy = acquisition.policy(method);
    mean.iter()
        .zip(std)
        .map(|(&m, &s)| {
            model_score(policy, acquisition.gamma, threshold_cm3, m, s).unwrap_or(f64::NAN)
        })
        .collect()
}

/// The closed loop's stopped-ground rule (config/loop.yaml's
/// `planner.stopped_ground`) replayed on a test database: after a recorded
/// jam, the untried scoops that would meet again what stopped the arm are
/// passed over while any other is left.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct StoppedGroundReplay {
    pub rule: StoppedGround,
    /// The drag's length (config/scoop.yaml): how far a scoop's ground reaches.
    pub drag_length_m: f64,
}

impl StoppedGroundReplay {
    /// The rule of `config_dir`/loop.yaml (`planner.stopped_ground`, its
    /// `avoid` set to `avoid`) and the drag of its scoop.yaml, as the
    /// closed loop reads them.
    pub fn load(config_dir: &std::path::Path, avoid: bool) -> Result<Self, EvalError> {
        let error = |what: &str, e: &dyn std::fmt::Display| {
            EvalError::Data(format!("{}: {e}", config_dir.join(what).display()))
        };
        let config = crate::rollout::LoopConfig::load(&config_dir.join("loop.yaml"))
            .map_err(|e| error("loop.yaml", &e))?;
        let scoop: scoop_core::ScoopConfig =
            scoop_core::ParamFile::load(&config_dir.join("scoop.yaml"))
                .and_then(|p| p.get("/scoop/planner", "scoop"))
                .map_err(|e| error("scoop.yaml", &e))?;
        Ok(Self {
            rule: StoppedGround {
                avoid,
                ..config.planner.stopped_ground
            },
            drag_length_m: scoop.trajectory.drag_length,
        })
    }

    /// The untried scoops left after passing over those any of `stopped`
    /// would stop again; all of them where nothing else is left.
    fn candidates(
        &self,
        terrain: &TestTerrain,
        untried: &[usize],
        stopped: &[usize],
    ) -> Vec<usize> {
        let clear: Vec<usize> = untried
            .iter()
            .copied()
            .filter(|&i| {
                !stopped.iter().any(|&j| {
                    self.rule.meets_again(
                        &terrain.actions[j],
                        &terrain.actions[i],
                        self.drag_length_m,
                    )
                })
            })
            .collect();
        if clear.is_empty() {
            untried.to_vec()
        } else {
            clear
        }
    }
}

/// One simulated deployment: pick the best-scoring untried scoop, receive
/// its recorded reward, add it to the support set, until reward >= B. With
/// `stopped_ground` (and its rule's `avoid`), the pick passes over scoops
/// that would meet a recorded jam's ground again.
pub fn deploy(
    model: &dyn VolumeModel,
    terrain: &TestTerrain,
    acquisition: Acquisition,
    stopped_ground: Option<StoppedGroundReplay>,
) -> Result<DeploymentTrace, EvalError> {
    let stopped_ground = stopped_ground.filter(|s| s.rule.avoid);
    let policy = acquisition.policy(model.method());
    if !policy.uses_model() {
        return Err(EvalError::Data(format!(
            "acquisition: policy {policy} does not score with a model (ucb, greedy or reach)"
        )));
    }
    let n = terrain.volume_cm3.len();
    if stopped_ground.is_some() && (terrain.actions.len() != n || terrain.jammed.len() != n) {
        return Err(EvalError::Data(format!(
            "{}: the stopped-ground rule needs every scoop's action and jam: {} actions and {} jams for {n} scoops",
            terrain.name,
            terrain.actions.len(),
            terrain.jammed.len()
        )));
    }
    let query = QueryBatch::from_inputs(&terrain.inputs);
    let mut stopped: Vec<usize> = Vec::new();
    let mut tried = vec![false; n];
    let mut chosen: Vec<usize> = Vec::new();
    let mut rewards = Vec::new();
    let mut ranking = Vec::new();
    let mut reached: Option<usize> = None;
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
        let s = scores(
            model.method(),
            &pred.mean_cm3,
            &pred.std_cm3(),
            acquisition,
            terrain.threshold_cm3 as f64,
        );
        let untried: Vec<usize> = (0..n).filter(|&i| !tried[i]).collect();
        let candidates = match stopped_ground {
            Some(rule) => rule.candidates(terrain, &untried, &stopped),
            None => untried.clone(),
        };
        let best = candidates
            .iter()
            .copied()
            .max_by(|&a, &b| s[a].total_cmp(&s[b]).then(b.cmp(&a)))
            .ok_or_else(|| EvalError::Data(format!("{}: no untried scoop left", terrain.name)))?;
        if attempt <= RANKED_ATTEMPTS {
            ranking.push(ranking_step(
                attempt,
                &untried,
                &pred.mean_cm3,
                &s,
                &terrain.volume_cm3,
                best,
            ));
        }
        tried[best] = true;
        chosen.push(best);
        if stopped_ground.is_some() && terrain.jammed[best] {
            stopped.push(best);
        }
        let r = terrain.volume_cm3[best];
        rewards.push(r);
        if reached.is_none() && r >= terrain.threshold_cm3 {
            reached = Some(attempt);
        }
        if reached.is_some() && attempt >= RANKED_ATTEMPTS {
            break;
        }
    }
    let attempts = reached.ok_or_else(|| {
        EvalError::Data(format!(
            "{}: no scoop reached B = {}",
            terrain.name, terrain.threshold_cm3
        ))
    })?;
    chosen.truncate(attempts);
    rewards.truncate(attempts);
    Ok(DeploymentTrace {
        attempts,
        chosen,
        rewards_cm3: rewards,
        ranking,
    })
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spearman_sees_order_only_and_averages_ties() {
        let a = [1.0, 2.0, 3.0, 4.0];
        assert!((spearman(&a, &[10.0, 20.0, 35.0, 1000.0]) - 1.0).abs() < 1e-12);
        assert!((spearman(&a, &[4.0, 3.0, 2.0, 1.0]) + 1.0).abs() < 1e-12);
        assert_eq!(ranks(&[5.0, 1.0, 5.0, 2.0]), vec![3.5, 1.0, 3.5, 2.0]);
        assert!(spearman(&a, &[1.0; 4]).is_nan());
    }

    #[test]
    fn a_ranking_step_counts_the_best_left_and_the_chosen() {
        // Scoops 0..8, scoop 0 tried; truth rises with the index, the score
        // falls with it but for scoop 7.
        let truth: Vec<f32> = (0..8).map(|i| i as f32).collect();
        let mean: Vec<f32> = (0..8).map(|i| -(i as f32)).collect();
        let mut score: Vec<f64> = mean.iter().map(|&m| m as f64).collect();
        score[7] = 100.0;
        let untried: Vec<usize> = (1..8).collect();
        let step = ranking_step(2, &untried, &mean, &score, &truth, 7);
        assert!((step.mean_rho + 1.0).abs() < 1e-12);
        assert_eq!(step.chosen_quantile, 1.0, "the best left was chosen");
        // True top 5: 3..7; scored top 5: 7, 1, 2, 3, 4.
        assert_eq!(step.top5_hits, 3);
        let worst = ranking_step(2, &untried, &mean, &score, &truth, 1);
        assert!((worst.chosen_quantile - 1.0 / 7.0).abs() < 1e-12);
    }
}
