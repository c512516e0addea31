//! Markdown, CSV and PNG reports of the experiments.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use plotters::prelude::*;
use scoop_model::Method;

use crate::suite::SuiteResults;
use crate::EvalError;

fn mean(v: &[f64]) -> f64 {
    if v.is_empty() {
        f64::NAN
    } else {
        v.iter().sum::<f64>() / v.len() as f64
    }
}

fn std_dev(v: &[f64]) -> f64 {
    if v.len() < 2 {
        return 0.0;
    }
    let m = mean(v);
    (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len() - 1) as f64).sqrt()
}

/// Per method: mean attempts over all (terrain, seed) trials, the largest
/// single trial, and the spread of the per-seed averages.
#[derive(Debug, Clone, PartialEq)]
pub struct AttemptSummary {
    pub method: Method,
    pub average: f64,
    pub max: usize,
    pub seed_std: f64,
    pub trials: usize,
}

pub fn attempt_summary(r: &SuiteResults) -> Vec<AttemptSummary> {
    let mut by: BTreeMap<Method, Vec<&crate::suite::DeploymentRow>> = BTreeMap::new();
    for row in &r.deployment {
        by.entry(row.method).or_default().push(row);
    }
    by.into_iter()
        .map(|(method, rows)| {
            let all: Vec<f64> = rows.iter().map(|r| r.attempts as f64).collect();
            let mut per_seed: BTreeMap<u64, Vec<f64>> = BTreeMap::new();
            for row in &rows {
                per_seed
                    .entry(row.seed)
                    .or_default()
                    .push(row.attempts as f64);
            }
            let seed_means: Vec<f64> = per_seed.values().map(|v| mean(v)).collect();
            AttemptSummary {
                method,
                average: mean(&all),
                max: rows.iter().map(|r| r.attempts).max().unwrap_or(0),
                seed_std: std_dev(&seed_means),
                trials: rows.len(),
            }
        })
        .collect()
}

/// Per method and shot count: MAE over terrains and seeds, and the spread
/// of per-seed means.
pub fn mae_summary(r: &SuiteResults) -> BTreeMap<Method, Vec<(usize, f64, f64)>> {
    let mut by: BTreeMap<(Method, usize), BTreeMap<u64, Vec<f64>>> = BTreeMap::new();
    for row in &r.accuracy {
        by.entry((row.method, row.shots))
            .or_default()
            .entry(row.seed)
            .or_default()
            .push(row.mae_cm3);
    }
    let mut out: BTreeMap<Method, Vec<(usize, f64, f64)>> = BTreeMap::new();
    for ((method, shots), seeds) in by {
        let all: Vec<f64> = seeds.values().flatten().copied().collect();
        let seed_means: Vec<f64> = seeds.values().map(|v| mean(v)).collect();
        out.entry(method)
            .or_default()
            .push((shots, mean(&all), std_dev(&seed_means)));
    }
    out
}

/// Mean predictive NLL and interval coverage at one shot count, over the
/// terrains and seeds of a method.
#[derive(Debug, Clone, PartialEq)]
pub struct CalibrationSummary {
    pub shots: usize,
    pub nll: f64,
    pub within_1sd: f64,
    pub within_2sd: f64,
}

/// Per method with a predictive variance, per shot count.
pub fn calibration_summary(r: &SuiteResults) -> BTreeMap<Method, Vec<CalibrationSummary>> {
    let mut by: BTreeMap<(Method, usize), Vec<[f64; 3]>> = BTreeMap::new();
    for row in &r.accuracy {
        if let (Some(n), Some(c1), Some(c2)) = (row.nll, row.within_1sd, row.within_2sd) {
            by.entry((row.method, row.shots))
                .or_default()
                .push([n, c1, c2]);
        }
    }
    let mut out: BTreeMap<Method, Vec<CalibrationSummary>> = BTreeMap::new();
    for ((method, shots), rows) in by {
        let col = |k: usize| mean(&rows.iter().map(|r| r[k]).collect::<Vec<_>>());
        out.entry(method).or_default().push(CalibrationSummary {
            shots,
            nll: col(0),
            within_1sd: col(1),
            within_2sd: col(2),
        });
    }
    out
}

/// Per method and attempt, means over every (terrain, seed) trial of how
/// the scores ranked the scoops left (`RankingStep`).
fn ranking_markdown(r: &SuiteResults) -> String {
    if r.ranking.is_empty() {
        return String::new();
    }
    let mut by: BTreeMap<(Method, usize), Vec<&crate::experiments::RankingStep>> = BTreeMap::new();
    for x in &r.ranking {
        by.entry((x.method, x.step.attempt))
            .or_default()
            .push(&x.step);
    }
    let mut md = format!(
        "\n### How the scores rank the scoops left\n\nAt each of the first {} attempts of every deployment (continued past B for this, on all {} trials a method has), over the scoops not yet tried: Spearman correlation of the recorded volumes with the predicted mean and with the policy's score (UCB, Reach or greedy), the share of them the chosen scoop's volume reaches (1: the best left), and how many of the 5 best are among the 5 best-scored. Means over trials; attempt 1 is the 0-shot prediction.\n\n| method | attempt | rho(mean) | rho(score) | chosen quantile | top-5 hits |\n|---|---|---|---|---|---|\n",
        crate::experiments::RANKED_ATTEMPTS,
        by.values().next().map_or(0, Vec::len)
    );
    let finite_mean = |v: Vec<f64>| {
        let f: Vec<f64> = v.into_iter().filter(|x| x.is_finite()).collect();
        mean(&f)
    };
    for ((method, attempt), steps) in &by {
        let _ = writeln!(
            md,
            "| {method} | {attempt} | {:.3} | {:.3} | {:.3} | {:.2} |",
            finite_mean(steps.iter().map(|s| s.mean_rho).collect()),
            finite_mean(steps.iter().map(|s| s.score_rho).collect()),
            mean(&steps.iter().map(|s| s.chosen_quantile).collect::<Vec<_>>()),
            mean(&steps.iter().map(|s| s.top5_hits as f64).collect::<Vec<_>>()),
        );
    }
    md
}

pub(crate) fn write(path: &Path, text: &str) -> Result<(), EvalError> {
    std::fs::write(path, text).map_err(|error| EvalError::Io {
        path: path.to_path_buf(),
        error,
    })
}

/// Writes deployment.{md,csv}, accuracy.{md,csv}, ablation.md, attempts.png,
/// mae.png (those with data) under `out`; returns the Markdown summary.
pub fn write_reports(r: &SuiteResults, out: &Path) -> Result<String, EvalError> {
    std::fs::create_dir_all(out).map_err(|error| EvalError::Io {
        path: out.to_path_buf(),
        error,
    })?;
    let seeds = r
        .seeds
        .iter()
        .map(|s| s.to_string())
        .collect::<Vec<_>>()
        .join(", ");
    let mut summary = String::new();
    let attempts = attempt_summary(r);
    if !attempts.is_empty() {
        let mut md = format!(
            "## Simulated deployment\n\nAttempts until the recorded reward reaches B (each test terrain's 5th-largest reward), choosing only among the terrain's {} dataset scoops; {} for adaptive methods, greedy for SL.{} {} scoopable test terrains of `{}` (Single Cardboard Sheet excluded), seeds {seeds}.\n\n",
            r.scoops_per_terrain,
            r.acquisition,
            stopped_ground_replayed(r.stopped_ground),
            r.reference.len(),
            r.test_data.display()
        );
        md += "| method | average attempts | max attempts | std of seed averages | trials |\n|---|---|---|---|---|\n";
        for a in &attempts {
            let _ = writeln!(
                md,
                "| {} | {:.2} | {} | {:.2} | {} |",
                a.method, a.average, a.max, a.seed_std, a.trials
            );
        }
        let random: Vec<f64> = r
            .reference
            .iter()
            .map(|x| x.random_policy_attempts)
            .collect();
        let _ = writeln!(
            md,
            "| random policy (expected, (N+1)/(n_success+1)) | {:.2} | {:.2} | - | - |",
            mean(&random),
            random.iter().copied().fold(0.0, f64::max)
        );
        md += "| oracle | 1.00 | 1 | - | - |\n";
        // Per terrain, mean over seeds.
        let methods: Vec<Method> = attempts.iter().map(|a| a.method).collect();
        md += "\n### Per terrain (mean attempts over seeds)\n\n| terrain | B (cm^3) | random |";
        for m in &methods {
            let _ = write!(md, " {m} |");
        }
        md += "\n|---|---|---|";
        md += &"---|".repeat(methods.len());
        md += "\n";
        for refrow in &r.reference {
            let _ = write!(
                md,
                "| {} | {:.1} | {:.1} |",
                refrow.terrain, refrow.threshold_cm3, refrow.random_policy_attempts
            );
            for m in &methods {
                let v: Vec<f64> = r
                    .deployment
                    .iter()
                    .filter(|d| d.method == *m && d.terrain == refrow.terrain)
                    .map(|d| d.attempts as f64)
                    .collect();
                let _ = write!(md, " {:.1} |", mean(&v));
            }
            md += "\n";
        }
        let trials: Vec<crate::intervals::Trial> = r
            .deployment
            .iter()
            .map(|d| crate::intervals::Trial {
                method: d.method.to_string(),
                seed: d.seed,
                terrain: d.terrain.clone(),
                attempts: d.attempts as f64,
            })
            .collect();
        if let Some(reference) = crate::intervals::reference_of(&trials) {
            let ci =
                crate::intervals::intervals(&trials, &reference, crate::intervals::RESAMPLES, 0)?;
            md += "\n";
            md += &ci.markdown();
        }
        md += &ranking_markdown(r);
        write(&out.join("deployment.md"), &md)?;
        let mut csv = String::from(
            "method,seed,terrain,attempt,mean_rho,score_rho,chosen_quantile,top5_hits\n",
        );
        for x in &r.ranking {
            let s = &x.step;
            let _ = writeln!(
                csv,
                "{},{},{},{},{:.4},{:.4},{:.4},{}",
                x.method,
                x.seed,
                x.terrain,
                s.attempt,
                s.mean_rho,
                s.score_rho,
                s.chosen_quantile,
                s.top5_hits
            );
        }
        write(&out.join("ranking.csv"), &csv)?;
        let mut csv = String::from("method,seed,terrain,attempts,threshold_cm3\n");
        for d in &r.deployment {
            let _ = writeln!(
                csv,
                "{},{},{},{},{}",
                d.method, d.seed, d.terrain, d.attempts, d.threshold_cm3
            );
        }
        write(&out.join("deployment.csv"), &csv)?;
        plot_attempts(&attempts, mean(&random), &out.join("attempts.png"))?;
        summary += &md;
    }
    let maes = mae_summary(r);
    if !maes.is_empty() {
        let mut md = format!(
            "\n## Prediction accuracy\n\nMAE (cm^3) on {} query scoops per test terrain, conditioned on k support scoops drawn from the other {}; {} draws per terrain and model, all {} test terrains of `{}`, seeds {seeds}. In brackets: std of the per-seed means.\n\n| method |",
            r.query_size,
            r.scoops_per_terrain.saturating_sub(r.query_size),
            r.draws,
            r.accuracy
                .iter()
                .map(|a| a.terrain.as_str())
                .collect::<std::collections::BTreeSet<_>>()
                .len(),
            r.test_data.display()
        );
        for s in &r.shots {
            let _ = write!(md, " {s}-shot |");
        }
        md += "\n|---|";
        md += &"---|".repeat(r.shots.len());
        md += "\n";
        for (m, rows) in &maes {
            let _ = write!(md, "| {m} |");
            for (_, v, s) in rows {
                let _ = write!(md, " {v:.2} ({s:.2}) |");
            }
            md += "\n";
        }
        let calibration = calibration_summary(r);
        if !calibration.is_empty() {
            md += "\n## Predictive calibration\n\nOn the same draws: mean negative log-likelihood of the measured volumes under each method's Gaussian predictive (nats per scoop, volumes in cm^3; lower is better), and the shares of query scoops within 1 and 2 predicted sd (a calibrated predictive: 0.683 and 0.954). SL and iMAML predict a point estimate and have no entry.\n\n| method | shots | NLL | within 1 sd | within 2 sd |\n|---|---|---|---|---|\n";
            for (m, rows) in &calibration {
                for c in rows {
                    let _ = writeln!(
                        md,
                        "| {m} | {} | {:.3} | {:.3} | {:.3} |",
                        c.shots, c.nll, c.within_1sd, c.within_2sd
                    );
                }
            }
        }
        write(&out.join("accuracy.md"), &md)?;
        let mut csv = String::from("method,seed,terrain,shots,mae_cm3,nll,within_1sd,within_2sd\n");
        let opt = |v: Option<f64>| v.map_or(String::new(), |v| format!("{v:.4}"));
        for a in &r.accuracy {
            let _ = writeln!(
                csv,
                "{},{},{},{},{:.4},{},{},{}",
                a.method,
                a.seed,
                a.terrain,
                a.shots,
                a.mae_cm3,
                opt(a.nll),
                opt(a.within_1sd),
                opt(a.within_2sd)
            );
        }
        write(&out.join("accuracy.csv"), &csv)?;
        plot_mae(&maes, &out.join("mae.png"))?;
        summary += &md;
    }
    let ablation = [Method::Kcmd, Method::KcmdRandom, Method::KcmdManual];
    if ablation
        .iter()
        .filter(|m| attempts.iter().any(|a| a.method == **m) || maes.contains_key(m))
        .count()
        >= 2
    {
        let mut md = format!("\n## Split ablation (OT vs Random vs Manual), seeds {seeds}\n\n");
        if r.stopped_ground.is_some_and(|g| g.rule.avoid) {
            md += "Deployment attempts with the closed loop's stopped-ground rule replayed (deployment.md).\n\n";
        }
        md += "| split | average attempts | max attempts |";
        for s in &r.shots {
            let _ = write!(md, " MAE {s}-shot |");
        }
        md += "\n|---|---|---|";
        md += &"---|".repeat(r.shots.len());
        md += "\n";
        for m in ablation {
            let label = match m {
                Method::Kcmd => "OT (kcmd)",
                Method::KcmdRandom => "Random (kcmd-random)",
                _ => "Manual, by material (kcmd-manual)",
            };
            let _ = write!(md, "| {label} |");
            match attempts.iter().find(|a| a.method == m) {
                Some(a) => {
                    let _ = write!(md, " {:.2} | {} |", a.average, a.max);
                }
                None => md += " - | - |",
            }
            for (i, _) in r.shots.iter().enumerate() {
                match maes.get(&m).and_then(|v| v.get(i)) {
                    Some((_, v, _)) => {
                        let _ = write!(md, " {v:.2} |");
                    }
                    None => md += " - |",
                }
            }
            md += "\n";
        }
        write(&out.join("ablation.md"), &md)?;
        summary += &md;
    }
    if !r.train_seconds.is_empty() {
        let mut by: BTreeMap<Method, Vec<f64>> = BTreeMap::new();
        for (m, _, t) in &r.train_seconds {
            by.entry(*m).or_default().push(*t);
        }
        summary += "\n## Training time per model (this machine, as recorded in the model cards)\n\n| method | mean s |\n|---|---|\n";
        for (m, t) in by {
            let _ = writeln!(summary, "| {m} | {:.0} |", mean(&t));
        }
    }
    write(
        &out.join("results.md"),
        &format!("# Simulated experiments\n\n{summary}"),
    )?;
    Ok(summary)
}

fn plot_err(path: &Path) -> impl Fn(String) -> EvalError + '_ {
    move |reason| EvalError::Plot {
        path: PathBuf::from(path),
        reason,
    }
}

fn plot_attempts(rows: &[AttemptSummary], random: f64, path: &Path) -> Result<(), EvalError> {
    let bars: Vec<(String, f64, f64)> = rows
        .iter()
        .map(|r| (r.method.to_string(), r.average, r.max as f64))
        .collect();
    plot_attempt_bars(
        &bars,
        "Simulated deployment: attempts until reward >= B",
        (
            random,
            &format!("random policy, expected average {random:.1}"),
        ),
        path,
    )
}

/// Average and max attempts per method (name, average, max) as pairs of
/// bars, with a reference line (value, legend).
pub fn plot_attempt_bars(
    rows: &[(String, f64, f64)],
    caption: &str,
    (reference, reference_label): (f64, &str),
    path: &Path,
) -> Result<(), EvalError> {
    let err = plot_err(path);
    scoop_dataset::stats::register_font().map_err(&err)?;
    let root = BitMapBackend::new(path, (900, 500)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
    let random = reference;
    let top = rows.iter().map(|r| r.2).fold(random, f64::max) * 1.25;
    let n = rows.len();
    let mut chart = ChartBuilder::on(&root)
        .caption(caption, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(50)
        .build_cartesian_2d(0f64..n as f64, 0f64..top)
        .map_err(|e| err(e.to_string()))?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(0)
        .y_desc("attempts")
        .draw()
        .map_err(|e| err(e.to_string()))?;
    for (i, (name, average, max)) in rows.iter().enumerate() {
        let x = i as f64;
        chart
            .draw_series([
                Rectangle::new([(x + 0.1, 0.0), (x + 0.45, *average)], BLUE.filled()),
                Rectangle::new([(x + 0.5, 0.0), (x + 0.85, *max)], RED.mix(0.6).filled()),
            ])
            .map_err(|e| err(e.to_string()))?;
        // Method names above each pair of bars (axis labels would skip some).
        chart
            .draw_series([Text::new(
                name.clone(),
                (x + 0.1, *max + top * 0.02),
                ("sans-serif", 15),
            )])
            .map_err(|e| err(e.to_string()))?;
    }
    chart
        .draw_series(LineSeries::new(
            [(0.0, random), (n as f64, random)],
            BLACK.stroke_width(1),
        ))
        .map_err(|e| err(e.to_string()))?
        .label(reference_label.to_string())
        .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], BLACK));
    chart
        .draw_series([Rectangle::new([(0.0, 0.0), (0.0, 0.0)], BLUE.filled())])
        .map_err(|e| err(e.to_string()))?
        .label("average")
        .legend(|(x, y)| Rectangle::new([(x, y - 5), (x + 15, y + 5)], BLUE.filled()));
    chart
        .draw_series([Rectangle::new(
            [(0.0, 0.0), (0.0, 0.0)],
            RED.mix(0.6).filled(),
        )])
        .map_err(|e| err(e.to_string()))?
        .label("max")
        .legend(|(x, y)| Rectangle::new([(x, y - 5), (x + 15, y + 5)], RED.mix(0.6).filled()));
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(|e| err(e.to_string()))?;
    root.present().map_err(|e| err(e.to_string()))
}

fn plot_mae(maes: &BTreeMap<Method, Vec<(usize, f64, f64)>>, path: &Path) -> Result<(), EvalError> {
    let err = plot_err(path);
    scoop_dataset::stats::register_font().map_err(&err)?;
    let root = BitMapBackend::new(path, (900, 500)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
    let max_shots = maes.values().flatten().map(|r| r.0).max().unwrap_or(10) as f64;
    let top = maes.values().flatten().map(|r| r.1).fold(0.0, f64::max) * 1.15;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            "Prediction accuracy on the test terrains",
            ("sans-serif", 22),
        )
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(50)
        .build_cartesian_2d(0f64..max_shots, 0f64..top)
        .map_err(|e| err(e.to_string()))?;
    chart
        .configure_mesh()
        .x_desc("support shots")
        .y_desc("MAE (cm^3)")
        .draw()
        .map_err(|e| err(e.to_string()))?;
    for (i, (m, rows)) in maes.iter().enumerate() {
        let color = Palette99::pick(i).to_rgba();
        chart
            .draw_series(LineSeries::new(
                rows.iter().map(|r| (r.0 as f64, r.1)),
                color.stroke_width(2),
            ))
            .map_err(|e| err(e.to_string()))?
            .label(m.to_string())
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], color.stroke_width(2)));
        chart
            .draw_series(
                rows.iter()
                    .map(|r| Circle::new((r.0 as f64, r.1), 4, color.filled())),
            )
            .map_err(|e| err(e.to_string()))?;
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(|e| err(e.to_string()))?;
    root.present().map_err(|e| err(e.to_string()))
}

/// The deployment report's sentence on the stopped-ground rule, where a
/// run replayed it.
pub fn stopped_ground_replayed(replay: Option<crate::experiments::StoppedGroundReplay>) -> String {
    match replay {
        Some(r) if r.rule.avoid => format!(
            " After a recorded jam the pick passes over the untried scoops that sweep the same ground (drag midpoints within {:.0} cm) at least as deep, less {:.0} mm, while any other is left: the closed loop's stopped-ground rule (`--stopped-ground avoid`).",
            100.0 * r.drag_length_m,
            1000.0 * r.rule.depth_tolerance_m
        ),
        _ => String::new(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiments::StoppedGroundReplay;
    use crate::suite::{DeploymentRow, ReferenceRow};

    fn results(stopped_ground: Option<StoppedGroundReplay>) -> SuiteResults {
        let row = |method, attempts| DeploymentRow {
            method,
            seed: 0,
            terrain: "single_sand".into(),
            attempts,
            threshold_cm3: 100.0,
        };
        SuiteResults {
            scoops_per_terrain: 100,
            deployment: vec![row(Method::Kcmd, 2), row(Method::KcmdRandom, 3)],
            reference: vec![ReferenceRow {
                terrain: "single_sand".into(),
                threshold_cm3: 100.0,
                successes: 5,
                random_policy_attempts: 101.0 / 6.0,
            }],
            stopped_ground,
            seeds: vec![0],
            ..Default::default()
        }
    }

    #[test]
    fn a_replayed_stopped_ground_rule_is_stated_in_the_deployment_and_ablation() {
        let config = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config");
        let out = std::env::temp_dir().join(format!("scoop_report_rule_{}", std::process::id()));
        let read = |name: &str| std::fs::read_to_string(out.join(name)).unwrap();
        let replay = |avoid| Some(StoppedGroundReplay::load(&config, avoid).unwrap());
        for (stopped_ground, stated) in
            [(None, false), (replay(false), false), (replay(true), true)]
        {
            write_reports(&results(stopped_ground), &out).unwrap();
            let (deployment, ablation) = (read("deployment.md"), read("ablation.md"));
            assert!(deployment.contains("| kcmd | 2.00 |"), "{deployment}");
            assert_eq!(
                deployment.contains("stopped-ground rule (`--stopped-ground avoid`)"),
                stated,
                "{deployment}"
            );
            assert!(ablation.contains("| OT (kcmd) | 2.00 | 2 |"), "{ablation}");
            assert_eq!(
                ablation.contains("stopped-ground rule replayed"),
                stated,
                "{ablation}"
            );
        }
        std::fs::remove_dir_all(&out).unwrap();
    }
}
