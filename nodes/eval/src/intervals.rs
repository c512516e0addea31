//! Confidence intervals for attempt counts: a bootstrap over terrains and
//! seeds, and paired differences between methods on the same terrains.
//!
//! A method's average is over (terrain, training seed) trials. A resample
//! draws the terrains with replacement, then, within each drawn terrain,
//! each method's seeds with replacement, and averages the drawn trials;
//! a difference between two methods uses the same drawn terrains for both
//! (paired by terrain: the terrains are what varies most).
//!
//! Where two methods ran with the same training seeds, their difference
//! is also paired by seed: within a drawn terrain the drawn seeds are
//! taken for both. kCMD and its split variants of a seed share SL's mean
//! network of that seed (theta_f, theta_m are trained the same way), so
//! this pairing leaves the mean's training chance out of their
//! differences and keeps what the adaptation does; between methods that
//! share nothing it is an arbitrary pairing, about as wide as none.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::EvalError;

/// One trial: a method's attempts on one terrain with one training seed.
#[derive(Clone, Debug, PartialEq)]
pub struct Trial {
    pub method: String,
    pub seed: u64,
    pub terrain: String,
    pub attempts: f64,
}

/// An estimate and its 95 % interval (2.5th and 97.5th percentiles).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Interval {
    pub estimate: f64,
    pub low: f64,
    pub high: f64,
}

/// A method's trials per terrain (one value per seed, in seed order).
type ByTerrain = BTreeMap<String, Vec<f64>>;

/// A method's trials per terrain, per seed.
type BySeed = BTreeMap<String, BTreeMap<u64, f64>>;

fn by_method_and_seed(trials: &[Trial]) -> Result<BTreeMap<String, BySeed>, EvalError> {
    let mut out: BTreeMap<String, BySeed> = BTreeMap::new();
    for t in trials {
        let seeds = out
            .entry(t.method.clone())
            .or_default()
            .entry(t.terrain.clone())
            .or_default();
        if seeds.insert(t.seed, t.attempts).is_some() {
            return Err(EvalError::Data(format!(
                "two trials of method {:?} on terrain {:?} with seed {}",
                t.method, t.terrain, t.seed
            )));
        }
    }
    Ok(out)
}

/// The seeds' values per terrain, their seeds forgotten.
fn by_terrain(seeded: &BySeed) -> ByTerrain {
    seeded
        .iter()
        .map(|(terrain, seeds)| (terrain.clone(), seeds.values().copied().collect()))
        .collect()
}

fn percentile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let at = q * (sorted.len() - 1) as f64;
    let (i, f) = (at.floor() as usize, at - at.floor());
    let j = (i + 1).min(sorted.len() - 1);
    sorted[i] + (sorted[j] - sorted[i]) * f
}

/// A difference's interval and the share of its draws below 0.
fn difference(estimate: f64, draws: Vec<f64>) -> (Interval, f64) {
    let below = draws.iter().filter(|d| **d < 0.0).count() as f64 / draws.len().max(1) as f64;
    (interval(estimate, draws), below)
}

fn interval(estimate: f64, mut draws: Vec<f64>) -> Interval {
    draws.sort_by(f64::total_cmp);
    Interval {
        estimate,
        low: percentile(&draws, 0.025),
        high: percentile(&draws, 0.975),
    }
}

/// The mean over a drawn terrain's seeds, drawn with replacement.
fn seed_mean(values: &[f64], rng: &mut ChaCha8Rng) -> f64 {
    let n = values.len();
    (0..n).map(|_| values[rng.random_range(0..n)]).sum::<f64>() / n as f64
}

/// `other - base` paired by terrain and by seed, with the share of
/// resamples below 0; None unless both have trials on some common terrain
/// and the same seeds on every terrain they share.
fn same_seed_difference(
    other: &BySeed,
    base: &BySeed,
    resamples: usize,
    rng: &mut ChaCha8Rng,
) -> Option<(Interval, f64)> {
    let mut shared: Vec<Vec<f64>> = vec![];
    for (terrain, o) in other {
        let Some(b) = base.get(terrain) else { continue };
        if o.keys().ne(b.keys()) {
            return None;
        }
        shared.push(o.iter().map(|(seed, v)| v - b[seed]).collect());
    }
    if shared.is_empty() {
        return None;
    }
    let n = shared.len();
    let estimate = shared
        .iter()
        .map(|d| d.iter().sum::<f64>() / d.len() as f64)
        .sum::<f64>()
        / n as f64;
    let draws: Vec<f64> = (0..resamples)
        .map(|_| {
            (0..n)
                .map(|_| seed_mean(&shared[rng.random_range(0..n)], rng))
                .sum::<f64>()
                / n as f64
        })
        .collect();
    Some(difference(estimate, draws))
}

fn mean_of(t: &ByTerrain) -> f64 {
    let all: Vec<f64> = t.values().flatten().copied().collect();
    all.iter().sum::<f64>() / all.len().max(1) as f64
}

/// Per method, in name order: its average over every trial, with the
/// interval; and per other method its difference from `reference`
/// (other minus reference) over the terrains both have, with the
/// interval and the share of resamples in which the other needs fewer
/// attempts; and the same difference paired by seed as well, where the
/// two ran with the same seeds.
#[derive(Debug)]
pub struct Intervals {
    pub average: BTreeMap<String, Interval>,
    pub minus_reference: BTreeMap<String, (Interval, f64)>,
    pub minus_reference_same_seed: BTreeMap<String, (Interval, f64)>,
    pub reference: String,
    pub resamples: usize,
    pub seed: u64,
}

pub fn intervals(
    trials: &[Trial],
    reference: &str,
    resamples: usize,
    seed: u64,
) -> Result<Intervals, EvalError> {
    let seeded = by_method_and_seed(trials)?;
    let methods: BTreeMap<&String, ByTerrain> =
        seeded.iter().map(|(m, t)| (m, by_terrain(t))).collect();
    let base = methods.get(&reference.to_string()).ok_or_else(|| {
        EvalError::Data(format!(
            "reference method {reference:?} has no trials (methods: {:?})",
            methods.keys().collect::<Vec<_>>()
        ))
    })?;
    let mut average = BTreeMap::new();
    let mut minus_reference = BTreeMap::new();
    let mut minus_reference_same_seed = BTreeMap::new();
    for (k, (name, t)) in methods.iter().enumerate() {
        // One stream per method, so adding a method changes no other's draws.
        let mut rng =
            ChaCha8Rng::seed_from_u64(seed ^ (k as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15));
        let terrains: Vec<&Vec<f64>> = t.values().collect();
        let draws = (0..resamples)
            .map(|_| {
                let n = terrains.len();
                (0..n)
                    .map(|_| seed_mean(terrains[rng.random_range(0..n)], &mut rng))
                    .sum::<f64>()
                    / n as f64
            })
            .collect();
        average.insert((*name).clone(), interval(mean_of(t), draws));
        if *name == reference {
            continue;
        }
        let shared: Vec<(&Vec<f64>, &Vec<f64>)> = t
            .iter()
            .filter_map(|(terrain, v)| base.get(terrain).map(|b| (v, b)))
            .collect();
        if shared.is_empty() {
            continue;
        }
        let n = shared.len();
        let estimate = shared
            .iter()
            .map(|(v, b)| {
                v.iter().sum::<f64>() / v.len() as f64 - b.iter().sum::<f64>() / b.len() as f64
            })
            .sum::<f64>()
            / n as f64;
        let draws: Vec<f64> = (0..resamples)
            .map(|_| {
                (0..n)
                    .map(|_| {
                        let (v, b) = shared[rng.random_range(0..n)];
                        seed_mean(v, &mut rng) - seed_mean(b, &mut rng)
                    })
                    .sum::<f64>()
                    / n as f64
            })
            .collect();
        minus_reference.insert((*name).clone(), difference(estimate, draws));
        // Its own stream, so the unpaired draws stay as they were.
        let mut rng =
            ChaCha8Rng::seed_from_u64(seed ^ (k as u64 + 1).wrapping_mul(0xD1B5_4A32_D192_ED03));
        if let Some(d) =
            same_seed_difference(&seeded[*name], &seeded[reference], resamples, &mut rng)
        {
            minus_reference_same_seed.insert((*name).clone(), d);
        }
    }
    Ok(Intervals {
        average,
        minus_reference,
        minus_reference_same_seed,
        reference: reference.to_string(),
        resamples,
        seed,
    })
}

impl Intervals {
    pub fn markdown(&self) -> String {
        self.markdown_of("average attempts", "needs fewer attempts than", "fewer")
    }

    /// The same for another quantity in a trial's `attempts` field:
    /// `what` names the column, `below` says what a smaller value means
    /// ("needs fewer attempts than"), `short` heads its column.
    pub fn markdown_of(&self, what: &str, below: &str, short: &str) -> String {
        let mut md = format!(
            "### Confidence intervals\n\n95 % intervals from {} bootstrap resamples (seed {}): the terrains drawn with replacement, then each method's seeds within each drawn terrain. Differences are paired by terrain (the same drawn terrains for both methods); \"{short}\" is the share of resamples in which the method {below} {}. \"Same seeds\": the difference paired by seed as well (each drawn seed taken for both methods; only where both ran the same seeds). kCMD and its split variants of a seed share SL's mean network of that seed, so between them this leaves out the mean's training chance.\n\n| method | {what} | 95 % interval | minus {} | 95 % interval | {short} | same seeds: 95 % interval | {short} |\n|---|---|---|---|---|---|---|---|\n",
            self.resamples, self.seed, self.reference, self.reference
        );
        for (name, a) in &self.average {
            let _ = write!(
                md,
                "| {name} | {:.2} | [{:.2}, {:.2}] |",
                a.estimate, a.low, a.high
            );
            match self.minus_reference.get(name) {
                Some((d, below)) => {
                    let _ = write!(
                        md,
                        " {:+.2} | [{:+.2}, {:+.2}] | {:.3} |",
                        d.estimate, d.low, d.high, below
                    );
                }
                None => md += " - | - | - |",
            }
            match self.minus_reference_same_seed.get(name) {
                Some((d, below)) => {
                    let _ = writeln!(md, " [{:+.2}, {:+.2}] | {:.3} |", d.low, d.high, below);
                }
                None => md += " - | - |\n",
            }
        }
        md
    }
}

/// Resamples the reports use.
pub const RESAMPLES: usize = 10_000;

/// What the reports compare against: kCMD if it ran, else the first
/// method by name.
pub fn reference_of(trials: &[Trial]) -> Option<String> {
    let names: std::collections::BTreeSet<&str> =
        trials.iter().map(|t| t.method.as_str()).collect();
    names
        .contains("kcmd")
        .then(|| "kcmd".to_string())
        .or_else(|| names.iter().next().map(|n| n.to_string()))
}

/// The trials of a CSV with `method`, `seed`, `terrain` and `attempts`
/// columns (deployment.csv, rollouts.csv), any order, others ignored.
/// With `failure_attempts`, a row whose `success` column is false counts
/// as that many attempts (rollouts.csv: the budget).
pub fn read_trials(path: &Path, failure_attempts: Option<f64>) -> Result<Vec<Trial>, EvalError> {
    let text = std::fs::read_to_string(path).map_err(|error| EvalError::Io {
        path: path.to_path_buf(),
        error,
    })?;
    let bad =
        |line: usize, what: String| EvalError::Data(format!("{}:{line}: {what}", path.display()));
    let mut lines = text.lines();
    let header: Vec<&str> = lines
        .next()
        .unwrap_or("")
        .split(',')
        .map(str::trim)
        .collect();
    let column = |name: &str| {
        header
            .iter()
            .position(|h| *h == name)
            .ok_or_else(|| bad(1, format!("no `{name}` column in {header:?}")))
    };
    let (m, s, t, a) = (
        column("method")?,
        column("seed")?,
        column("terrain")?,
        column("attempts")?,
    );
    let success = match failure_attempts {
        Some(n) => Some((column("success")?, n)),
        None => None,
    };
    let mut out = vec![];
    for (i, line) in lines.enumerate().filter(|(_, l)| !l.trim().is_empty()) {
        let f: Vec<&str> = line.split(',').map(str::trim).collect();
        let field = |k: usize, name: &str| {
            f.get(k)
                .copied()
                .ok_or_else(|| bad(i + 2, format!("no `{name}` field")))
        };
        let seed = field(s, "seed")?;
        let attempts = match success {
            Some((k, n)) if field(k, "success")? == "false" => format!("{n}"),
            _ => field(a, "attempts")?.to_string(),
        };
        out.push(Trial {
            method: field(m, "method")?.to_string(),
            seed: seed
                .parse()
                .map_err(|_| bad(i + 2, format!("seed {seed:?} is not a number")))?,
            terrain: field(t, "terrain")?.to_string(),
            attempts: attempts
                .parse()
                .map_err(|_| bad(i + 2, format!("attempts {attempts:?} is not a number")))?,
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn trial(method: &str, seed: u64, terrain: &str, attempts: f64) -> Trial {
        Trial {
            method: method.into(),
            seed,
            terrain: terrain.into(),
            attempts,
        }
    }

    #[test]
    fn a_method_better_on_every_terrain_is_better_in_every_resample() {
        let mut trials = vec![];
        for (k, terrain) in ["a", "b", "c", "d", "e"].iter().enumerate() {
            for seed in 0..3 {
                // Seeds agree within a terrain; terrains differ.
                let hard = 2.0 + 3.0 * k as f64;
                trials.push(trial("ref", seed, terrain, hard + 2.0));
                trials.push(trial("new", seed, terrain, hard));
                // Same average as ref, but noisy: its interval straddles 0.
                trials.push(trial(
                    "noisy",
                    seed,
                    terrain,
                    hard + 2.0 + if k % 2 == 0 { 4.0 } else { -4.0 },
                ));
            }
        }
        let r = intervals(&trials, "ref", 2000, 0).unwrap();
        let (d, fewer) = r.minus_reference["new"];
        assert!((d.estimate + 2.0).abs() < 1e-12);
        assert!(
            (d.low + 2.0).abs() < 1e-12 && (d.high + 2.0).abs() < 1e-12,
            "{d:?}"
        );
        assert_eq!(fewer, 1.0);
        let (n, _) = r.minus_reference["noisy"];
        assert!(n.low < 0.0 && n.high > 0.0, "{n:?}");
        let a = r.average["ref"];
        assert!(a.low < a.estimate && a.estimate < a.high, "{a:?}");
        assert!(!r.minus_reference.contains_key("ref"));
        // Deterministic for a seed.
        let again = intervals(&trials, "ref", 2000, 0).unwrap();
        assert_eq!(again.average, r.average);
        assert!(r.markdown().contains("| new | "));
        assert!(intervals(&trials, "absent", 10, 0).is_err());
    }

    #[test]
    fn pairing_by_seed_leaves_out_what_a_seed_gives_both_methods() {
        // A seed's shared part (its mean network) swings both methods by
        // +-6 attempts; the adapted one is 1 attempt better at every seed.
        let mut trials = vec![];
        for (k, terrain) in ["a", "b", "c", "d", "e", "f"].iter().enumerate() {
            for seed in 0..4u64 {
                let shared = 8.0 + k as f64 + [6.0, -6.0, 3.0, -3.0][seed as usize];
                trials.push(trial("sl", seed, terrain, shared));
                trials.push(trial("kcmd", seed, terrain, shared - 1.0));
                if seed == 0 {
                    trials.push(trial("volmax", 0, terrain, 10.0));
                }
            }
        }
        let r = intervals(&trials, "kcmd", 4000, 3).unwrap();
        let (unpaired, _) = r.minus_reference["sl"];
        let (paired, fewer) = r.minus_reference_same_seed["sl"];
        assert!((unpaired.estimate - 1.0).abs() < 1e-12);
        assert!((paired.estimate - 1.0).abs() < 1e-12);
        assert!(
            unpaired.low < 0.0,
            "the seeds' swing hides it: {unpaired:?}"
        );
        assert!(
            (paired.low - 1.0).abs() < 1e-12 && (paired.high - 1.0).abs() < 1e-12,
            "{paired:?}"
        );
        assert_eq!(fewer, 0.0);
        // Vol-Max ran one seed, kCMD four: no pairing by seed.
        assert!(r.minus_reference.contains_key("volmax"));
        assert!(!r.minus_reference_same_seed.contains_key("volmax"));
        let md = r.markdown();
        assert!(
            md.contains("| sl | ") && md.contains("[+1.00, +1.00] | 0.000 |"),
            "{md}"
        );
        let volmax = md.lines().find(|l| l.starts_with("| volmax | ")).unwrap();
        assert!(
            volmax.ends_with("| - | - |") && volmax.matches(" - ").count() == 2,
            "{volmax}"
        );
        // The same trial twice is a broken CSV, not a weight.
        trials.push(trial("sl", 0, "a", 3.0));
        let e = intervals(&trials, "kcmd", 10, 0).unwrap_err().to_string();
        assert!(
            e.contains("\"sl\"") && e.contains("\"a\"") && e.contains("seed 0"),
            "{e}"
        );
    }

    #[test]
    fn trials_read_from_a_report_csv_and_bad_rows_name_the_line() {
        let dir = std::env::temp_dir().join(format!("scoop_intervals_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let good = dir.join("good.csv");
        std::fs::write(&good, "method,seed,terrain,attempts,threshold_cm3\nkcmd,0,single_rock,25,85.4\nsl,1,single_rock,3,85.4\n").unwrap();
        let t = read_trials(&good, None).unwrap();
        assert_eq!(t[0], trial("kcmd", 0, "single_rock", 25.0));
        assert_eq!(t.len(), 2);
        let rollouts = dir.join("rollouts.csv");
        std::fs::write(&rollouts, "method,seed,terrain,threshold_cm3,attempts,success,best_cm3,volumes_cm3,message\nsl,0,single_rock,85.40,12,false,60.00,1;2,\"out of budget, none held B\"\nsl,1,single_rock,85.40,3,true,90.00,1;90,\"ok\"\n").unwrap();
        let t = read_trials(&rollouts, Some(20.0)).unwrap();
        assert_eq!((t[0].attempts, t[1].attempts), (20.0, 3.0));
        assert!(read_trials(&good, Some(20.0))
            .unwrap_err()
            .to_string()
            .contains("no `success` column"));
        let bad = dir.join("bad.csv");
        std::fs::write(
            &bad,
            "method,seed,terrain,attempts\nkcmd,zero,single_rock,25\n",
        )
        .unwrap();
        let e = read_trials(&bad, None).unwrap_err().to_string();
        assert!(
            e.contains("bad.csv:2") && e.contains("seed \"zero\""),
            "{e}"
        );
        std::fs::write(&bad, "method,terrain,attempts\n").unwrap();
        assert!(read_trials(&bad, None)
            .unwrap_err()
            .to_string()
            .contains("no `seed` column"));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
