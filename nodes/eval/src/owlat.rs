//! The OWLAT zero-shot experiment (the paper's panel D of its
//! quantitative results): the Barrett WAM platform on terrains of the
//! OWLAT recipe (Comet / Regolith, materials no training terrain has),
//! each method a fixed number of attempts with no B to stop at, compared
//! by the average volume a scoop collects. Runs through
//! `rollouts::run` (`TerrainSource::Recipe`); this module reports it.

use std::fmt::Write as _;
use std::path::Path;

use crate::rollouts::{attempts_csv, write_figures, RolloutRow, Rollouts};
use crate::EvalError;

/// One contender's scoops.
#[derive(Clone, Debug, PartialEq)]
pub struct OwlatSummary {
    pub contender: String,
    pub episodes: usize,
    /// cm^3, over every attempt of every episode.
    pub volume_per_attempt: f64,
    /// cm^3, the mean of attempt k (1-based) over episodes that made it.
    pub by_attempt: Vec<f64>,
}

/// Per contender, in order of first appearance.
pub fn summarize(rows: &[RolloutRow]) -> Vec<OwlatSummary> {
    crate::rollouts::contenders_in_order(rows)
        .into_iter()
        .map(|name| {
            let mine: Vec<&RolloutRow> = rows.iter().filter(|r| r.contender == name).collect();
            let all: Vec<f64> = mine
                .iter()
                .flat_map(|r| r.volumes_cm3.iter().copied())
                .collect();
            let longest = mine.iter().map(|r| r.volumes_cm3.len()).max().unwrap_or(0);
            let by_attempt = (0..longest)
                .map(|k| {
                    let v: Vec<f64> = mine
                        .iter()
                        .filter_map(|r| r.volumes_cm3.get(k).copied())
                        .collect();
                    v.iter().sum::<f64>() / v.len().max(1) as f64
                })
                .collect();
            OwlatSummary {
                contender: name.to_string(),
                episodes: mine.len(),
                volume_per_attempt: all.iter().sum::<f64>() / all.len().max(1) as f64,
                by_attempt,
            }
        })
        .collect()
}

/// The report: volume per attempt, per attempt number, ratios to kCMD,
/// bootstrap intervals over terrains and seeds, every episode.
pub fn markdown(
    rows: &[RolloutRow],
    budget: u32,
    stopped_ground: scoop_planner::StoppedGround,
) -> String {
    let summary = summarize(rows);
    let after_a_jam = crate::rollouts::stopped_ground_sentence(stopped_ground);
    let mut md = format!(
        "# OWLAT zero-shot transfer in simulation\n\n`scoop eval owlat`: the Barrett WAM (config/platforms/owlat_wam.yaml) on terrains of the OWLAT recipe (config/terrains/owlat.yaml: materials no training terrain has), each method {budget} attempts of the adaptive loop on each terrain with no B to stop at; the models are those trained on the UIUC terrains, used as they are. Volumes are what the volume measurement reported (a failed scoop counts 0).{after_a_jam}\n\n| method | episodes | volume per attempt (cm^3) |"
    );
    for k in 1..=budget {
        let _ = write!(md, " attempt {k} |");
    }
    md.push_str("\n|---|---|---|");
    for _ in 1..=budget {
        md.push_str("---|");
    }
    md.push('\n');
    for s in &summary {
        let _ = write!(
            md,
            "| {} | {} | {:.1} |",
            s.contender, s.episodes, s.volume_per_attempt
        );
        for k in 0..budget as usize {
            match s.by_attempt.get(k) {
                Some(v) => {
                    let _ = write!(md, " {v:.1} |");
                }
                None => md.push_str(" - |"),
            }
        }
        md.push('\n');
    }
    if let Some(k) = summary.iter().find(|s| s.contender == "kcmd") {
        md.push_str("\nkCMD's volume per attempt over each other method's:");
        for s in summary.iter().filter(|s| s.contender != "kcmd") {
            let ratio = if s.volume_per_attempt > 0.0 {
                format!("{:.2}x", k.volume_per_attempt / s.volume_per_attempt)
            } else {
                "-".into()
            };
            let _ = write!(md, " {} {ratio};", s.contender);
        }
        md.pop();
        md.push_str(".\n");
    }
    let ci = crate::rollouts::intervals_of(rows, |r| {
        r.volumes_cm3.iter().sum::<f64>() / r.volumes_cm3.len().max(1) as f64
    });
    if let Some(ci) = ci {
        md.push('\n');
        md.push_str(
            &ci.markdown_of(
                "volume per attempt (cm^3)",
                "collects less per attempt than",
                "less",
            )
            .replacen("### ", "## ", 1),
        );
    }
    md.push_str("\n## Episodes\n\n| method | seed | terrain | volumes (cm^3) | each attempt |\n|---|---|---|---|---|\n");
    for r in rows {
        let volumes: Vec<String> = r.volumes_cm3.iter().map(|v| format!("{v:.0}")).collect();
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} |",
            r.contender,
            r.seed,
            r.terrain,
            volumes.join(", "),
            r.statuses.join(", ")
        );
    }
    md
}

/// owlat.md, owlat.csv (one row per scoop), owlat_attempts.csv (each
/// scoop's action, prediction and outcome, as the rollouts'
/// rollout_attempts.csv: which depths a method chooses on terrains it was
/// not trained on) and the figures into `out`.
pub fn write_reports(rollouts: &Rollouts, budget: u32, out: &Path) -> Result<String, EvalError> {
    std::fs::create_dir_all(out).map_err(|error| EvalError::Io {
        path: out.to_path_buf(),
        error,
    })?;
    let mut md = markdown(&rollouts.rows, budget, rollouts.stopped_ground);
    md.push_str(&write_figures(&rollouts.figures, out)?);
    crate::report::write(&out.join("owlat.md"), &md)?;
    let mut csv = String::from("method,seed,terrain,attempt,volume_cm3\n");
    for r in &rollouts.rows {
        for (k, v) in r.volumes_cm3.iter().enumerate() {
            let _ = writeln!(
                csv,
                "{},{},{},{},{v}",
                r.contender,
                r.seed,
                r.terrain,
                k + 1
            );
        }
    }
    crate::report::write(&out.join("owlat.csv"), &csv)?;
    crate::report::write(
        &out.join("owlat_attempts.csv"),
        &attempts_csv(&rollouts.rows),
    )?;
    Ok(md)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(contender: &str, seed: u64, terrain: &str, volumes: &[f64]) -> RolloutRow {
        RolloutRow {
            contender: contender.into(),
            seed,
            terrain: terrain.into(),
            threshold_cm3: f64::INFINITY,
            attempts: volumes.len() as u32,
            success: false,
            best_cm3: volumes.iter().copied().fold(0.0, f64::max),
            volumes_cm3: volumes.to_vec(),
            statuses: vec![],
            message: String::new(),
            records: vec![],
            plan_checks: vec![],
            refusals: vec![],
        }
    }

    #[test]
    fn volume_per_attempt_counts_every_scoop_and_ratios_compare_with_kcmd() {
        let rows = [
            row("kcmd", 0, "owlat_seed0", &[10.0, 30.0]),
            row("kcmd", 0, "owlat_seed1", &[20.0]),
            row("sl", 0, "owlat_seed0", &[5.0, 5.0]),
            row("sl", 0, "owlat_seed1", &[0.0, 20.0]),
        ];
        let s = summarize(&rows);
        assert_eq!(s[0].contender, "kcmd");
        assert_eq!(s[0].volume_per_attempt, 20.0);
        assert_eq!(s[0].by_attempt, vec![15.0, 30.0]);
        assert_eq!(s[1].volume_per_attempt, 7.5);
        let keep = scoop_planner::StoppedGround {
            avoid: false,
            depth_tolerance_m: 0.005,
        };
        let md = markdown(&rows, 2, keep);
        assert!(md.contains("| kcmd | 2 | 20.0 | 15.0 | 30.0 |"), "{md}");
        assert!(md.contains("stay candidates"), "{md}");
        assert!(md.contains("sl 2.67x"), "{md}");
        assert!(md.contains("collects less per attempt than kcmd"), "{md}");
    }
}
