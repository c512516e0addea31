//! The paper's closed-loop experiment (its physical trials; panel C of the
//! quantitative results) in simulation: every method runs the real loop on
//! each scoopable test terrain, through the same code the nodes call
//! (`SimLoop` + `run_episode`: capture, perception, predictions for all
//! 11,520 grid actions, UCB or greedy, feasibility in score order,
//! execution on the terrain as it evolves, volume from the scoop camera's
//! depth, conditioning), until a scoop holds B or the budget is spent.
//!
//! B is the test database's for the terrain (its 5th largest of 100
//! recorded scoops on the untouched terrain), as in the simulated
//! deployment; unlike there, each scoop changes the terrain the next one
//! is chosen on, and what a scoop holds is measured, not looked up.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use indicatif::{ProgressBar, ProgressStyle};
use scoop_controller::Platform;
use scoop_core::{ActionGrid, ParamFile, ScoopConfig, ScoopStatus};
use scoop_dataset::{SimAssets, Split};
use scoop_model::{Method, ModelFile};
use scoop_planner::{run_episode, EpisodeGoal, Policy};
use scoop_sim_node::{SimWorld, TerrainChoice};
use serde::Serialize;

use crate::experiments::{test_terrains, Acquisition};
use crate::load::load_split;
use crate::rollout::{predictor_from_checkpoint, LoopConfig, SimLoop};
use crate::training::checkpoint_dir;
use crate::EvalError;

/// What chooses the scoops: a trained method (UCB if it adapts, greedy
/// for SL), or a policy without a model.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum Contender {
    Model(Method),
    VolMax,
    Random,
}

impl Contender {
    /// The paper's closed-loop line-up.
    pub const PAPER: [Contender; 9] = [
        Contender::Model(Method::Sl),
        Contender::Model(Method::Kcmd),
        Contender::Model(Method::KcmdRandom),
        Contender::Model(Method::KcmdManual),
        Contender::Model(Method::Dkmt),
        Contender::Model(Method::Cnp),
        Contender::Model(Method::Imaml),
        Contender::VolMax,
        Contender::Random,
    ];

    pub fn name(self) -> String {
        match self {
            Contender::Model(m) => m.name().to_string(),
            Contender::VolMax => "volmax".into(),
            Contender::Random => "random".into(),
        }
    }

    pub fn parse(s: &str) -> Option<Contender> {
        match s {
            "volmax" => Some(Contender::VolMax),
            "random" => Some(Contender::Random),
            other => Method::parse(other).map(Contender::Model),
        }
    }

    pub fn policy(self, acquisition: Acquisition) -> Policy {
        match self {
            Contender::Model(m) => acquisition.policy(m),
            Contender::VolMax => Policy::VolMax,
            Contender::Random => Policy::Random,
        }
    }

    /// Vol-Max has no seed to vary (no model, no draws): one run stands
    /// for all.
    fn varies_with_seed(self) -> bool {
        self != Contender::VolMax
    }
}

pub struct RolloutOptions {
    /// The dataset whose test split gives the terrains and their B.
    pub data: PathBuf,
    /// Checkpoints as `scoop eval` keeps them (`<method>-seed<N>`).
    pub models: PathBuf,
    /// config/: the simulator's assets, scoop.yaml, loop.yaml,
    /// sim_node.yaml, model.yaml.
    pub config_dir: PathBuf,
    /// The arm (config/platforms/uiuc_ur5e.yaml for the paper's).
    pub platform: PathBuf,
    pub contenders: Vec<Contender>,
    pub seeds: Vec<u64>,
    /// Attempts before an episode counts as a failure (the paper's 20).
    pub budget: u32,
    pub acquisition: Acquisition,
    /// Where the terrains come from.
    pub terrains: TerrainSource,
    pub progress: bool,
    /// Trials drawn as the paper's figure of example trials (every
    /// attempt's tray and score map), at the first seed.
    pub figures: FigureTrials,
    /// Whether the loop passes over ground where the arm was stopped
    /// (`scoop_planner::StoppedGround`); None: loop.yaml's.
    pub avoid_stopped_ground: Option<bool>,
}

/// The terrains of a rollout experiment.
#[derive(Clone, Debug, PartialEq)]
pub enum TerrainSource {
    /// The scoopable terrains of the dataset's test split, drawn as the
    /// dataset drew them, B from the test database (the first N when
    /// limited).
    TestSplit { limit: Option<usize> },
    /// A recipe (config/terrains/<recipe>.yaml) at each terrain seed, with
    /// no B: every episode spends its whole budget (the OWLAT zero-shot
    /// experiment, which compares volume per attempt). Named
    /// `<recipe>_seed<N>`.
    Recipe { recipe: String, seeds: Vec<u64> },
}

/// Which trials get a figure: these contenders on these terrains. A
/// terrain ending in `*` stands for the first scoopable test terrain
/// whose name starts with the rest.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FigureTrials {
    pub contenders: Vec<Contender>,
    pub terrains: Vec<String>,
    /// Only the first N attempts drawn (all when None).
    pub attempts: Option<usize>,
}

impl FigureTrials {
    /// The paper's figure: kCMD and SL on Single Rock and a Layers terrain.
    pub fn paper() -> Self {
        Self {
            contenders: vec![Contender::Model(Method::Kcmd), Contender::Model(Method::Sl)],
            terrains: vec!["single_rock".into(), "layers_*".into()],
            attempts: None,
        }
    }

    /// The terrains meant, of the scoopable `names`.
    fn resolve<'a>(&self, names: &'a [String]) -> Vec<&'a str> {
        self.terrains
            .iter()
            .filter_map(|t| match t.strip_suffix('*') {
                Some(prefix) => names.iter().find(|n| n.starts_with(prefix)),
                None => names.iter().find(|n| *n == t),
            })
            .map(String::as_str)
            .collect()
    }
}

/// One drawn trial.
pub struct TrialFigure {
    pub episode_id: String,
    pub figure: crate::trial_figure::Figure,
    pub caption: String,
}

/// Every episode, and the figures of those asked for.
pub struct Rollouts {
    pub rows: Vec<RolloutRow>,
    pub figures: Vec<TrialFigure>,
    /// How the adaptive methods chose.
    pub acquisition: Acquisition,
    /// m the scoop drags (config/scoop.yaml): how far apart two scoops may
    /// start and still sweep the same ground (`Ground`).
    pub drag_length_m: f64,
    /// The loop's rule for ground where the arm was stopped.
    pub stopped_ground: scoop_planner::StoppedGround,
}

/// What an attempt's scoop sweeps, against its episode's earlier scoops.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Ground {
    /// Ground no earlier scoop of the episode swept.
    Fresh,
    /// Ground an earlier scoop cut, heaped or left a berm on: the two
    /// drags' midpoints within a drag length.
    Swept,
    /// The same grid action as an earlier attempt.
    Repeated,
}

impl Ground {
    pub const ALL: [Ground; 3] = [Ground::Fresh, Ground::Swept, Ground::Repeated];

    pub fn name(self) -> &'static str {
        match self {
            Ground::Fresh => "fresh",
            Ground::Swept => "swept before",
            Ground::Repeated => "same action again",
        }
    }
}

/// The ground attempt `k` (0-based) of `records` sweeps.
pub fn ground_of(records: &[scoop_core::ScoopRecord], k: usize, drag_length_m: f64) -> Ground {
    let a = &records[k].action;
    let earlier = &records[..k];
    if earlier
        .iter()
        .any(|e| e.action.grid_index.is_some() && e.action.grid_index == a.grid_index)
    {
        Ground::Repeated
    } else if earlier
        .iter()
        .any(|e| scoop_core::toolpath::sweep_the_same_ground(&e.action, a, drag_length_m))
    {
        Ground::Swept
    } else {
        Ground::Fresh
    }
}

/// Per contender, the attempts after the first by the ground they swept:
/// how many, and the share that jammed.
fn ground_section(rows: &[RolloutRow], drag_length_m: f64) -> String {
    let mut md = format!(
        "\n### Jams by the ground a scoop sweeps\n\nEvery attempt after an episode's first, by what it sweeps against the episode's earlier scoops: fresh ground, ground one swept before (the two drags' midpoints within a drag length, {:.0} cm), or the same grid action again. Jammed: the share that ended jammed. First attempts, all on the untouched terrain, for comparison.\n\n| method | first attempts | jammed |",
        drag_length_m * 100.0
    );
    for g in Ground::ALL {
        md.push_str(&format!(" {} | jammed |", g.name()));
    }
    md.push_str(&format!(
        "\n|---|---|---|{}\n",
        "---|---|".repeat(Ground::ALL.len())
    ));
    let share = |(n, j): (usize, usize)| {
        if n == 0 {
            "-".to_string()
        } else {
            format!("{:.2}", j as f64 / n as f64)
        }
    };
    for name in contenders_in_order(rows) {
        // (attempts, jammed): first attempts, then by `Ground::ALL`.
        let mut first = (0, 0);
        let mut by = [(0, 0); Ground::ALL.len()];
        for r in rows.iter().filter(|r| r.contender == name) {
            for (k, rec) in r.records.iter().enumerate() {
                let cell = if k == 0 {
                    &mut first
                } else {
                    // `Ground::ALL` lists the variants in declaration order.
                    &mut by[ground_of(&r.records, k, drag_length_m) as usize]
                };
                cell.0 += 1;
                cell.1 += usize::from(rec.status == ScoopStatus::Jammed);
            }
        }
        md.push_str(&format!("| {name} | {} | {} |", first.0, share(first)));
        for cell in by {
            md.push_str(&format!(" {} | {} |", cell.0, share(cell)));
        }
        md.push('\n');
    }
    md
}

/// One closed-loop episode.
#[derive(Clone, Debug, Serialize)]
pub struct RolloutRow {
    pub contender: String,
    pub seed: u64,
    pub terrain: String,
    pub threshold_cm3: f64,
    /// Attempts made: to the first that reached B, else the whole budget
    /// (or fewer where no feasible scoop was left).
    pub attempts: u32,
    pub success: bool,
    pub best_cm3: f64,
    pub volumes_cm3: Vec<f64>,
    /// Each attempt's status (succeeded, jammed, ...), in order.
    pub statuses: Vec<String>,
    pub message: String,
    /// Each attempt as the planner recorded it: the action, what the model
    /// predicted for it when it was chosen, what it collected.
    pub records: Vec<scoop_core::ScoopRecord>,
    /// Per attempt, the candidates the planner checked in score order
    /// before one could be planned (1: the best-scored one).
    pub plan_checks: Vec<usize>,
    /// Per attempt, the better-scored candidates passed over, by why.
    pub refusals: Vec<scoop_planner::RefusalCounts>,
}

/// Runs every contender x seed x terrain; a contender whose checkpoint is
/// missing is an error naming it (`scoop eval all` trains them).
pub fn run(o: &RolloutOptions) -> Result<Rollouts, EvalError> {
    let config_error =
        |what: &str, e: &dyn std::fmt::Display| EvalError::Data(format!("{what}: {e}"));
    let model_file = ModelFile::load(&o.config_dir.join("model.yaml"))
        .map_err(|e| config_error("model.yaml", &e))?;
    // (name, B, how the simulator draws it)
    let terrains: Vec<(String, f64, TerrainChoice)> = match &o.terrains {
        TerrainSource::TestSplit { limit } => {
            let split = load_split(&o.data, Split::Test, &model_file.model)?;
            let dataset_seed = split.provenance.seed;
            let mut t: Vec<_> = test_terrains(&split, tch::Device::Cpu)?
                .into_iter()
                .filter(|t| t.scoopable)
                .map(|t| {
                    let choice = TerrainChoice::Dataset {
                        split: Split::Test,
                        name: t.name.clone(),
                        dataset_seed,
                    };
                    (t.name, t.threshold_cm3 as f64, choice)
                })
                .collect();
            if let Some(n) = limit {
                t.truncate(*n);
            }
            t
        }
        TerrainSource::Recipe { recipe, seeds } => seeds
            .iter()
            .map(|&seed| {
                let choice = TerrainChoice::Recipe {
                    recipe: recipe.clone(),
                    materials: vec![],
                    seed,
                };
                (format!("{recipe}_seed{seed}"), f64::INFINITY, choice)
            })
            .collect(),
    };
    let scoop: ScoopConfig = ParamFile::load(&o.config_dir.join("scoop.yaml"))
        .and_then(|p| p.get("/scoop/planner", "scoop"))
        .map_err(|e| config_error("scoop.yaml", &e))?;
    let grid = ActionGrid::new(&scoop.action_grid, &scoop.stiffness)
        .map_err(|e| config_error("scoop.yaml", &e))?;
    let mut config = LoopConfig::load(&o.config_dir.join("loop.yaml"))
        .map_err(|e| config_error("loop.yaml", &e))?;
    if let Some(avoid) = o.avoid_stopped_ground {
        config.planner.stopped_ground.avoid = avoid;
    }
    let sim = SimLoop::load_sim_params(&o.config_dir.join("sim_node.yaml"))
        .map_err(|e| config_error("sim_node.yaml", &e))?;
    let root = o.config_dir.parent().unwrap_or(Path::new("."));
    let platform =
        Arc::new(Platform::load(&o.platform, root).map_err(|e| config_error("platform", &e))?);
    let mut runs: Vec<(Contender, u64)> = vec![];
    for &c in &o.contenders {
        let seeds = if c.varies_with_seed() {
            o.seeds.clone()
        } else {
            o.seeds.iter().take(1).copied().collect()
        };
        for seed in seeds {
            if let Contender::Model(m) = c {
                let dir = checkpoint_dir(&o.models, m, seed);
                if !dir.join("model.json").exists() {
                    return Err(EvalError::Data(format!(
                        "{}: no checkpoint of {m} seed {seed} (scoop eval all --seeds {seed} trains it)",
                        dir.display()
                    )));
                }
            }
            runs.push((c, seed));
        }
    }
    let bar = if o.progress {
        ProgressBar::new((runs.len() * terrains.len()) as u64)
    } else {
        ProgressBar::hidden()
    };
    bar.set_style(
        ProgressStyle::with_template("rollouts {bar:30} {pos}/{len} {msg} [{elapsed} / {eta}]")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let names: Vec<String> = terrains.iter().map(|t| t.0.clone()).collect();
    let drawn_terrains = o.figures.resolve(&names);
    let mut rows = vec![];
    let mut figures = vec![];
    for &(contender, seed) in &runs {
        for (terrain, threshold_cm3, choice) in &terrains {
            bar.set_message(format!("{} seed {seed} on {terrain}", contender.name()));
            let assets =
                SimAssets::load(&o.config_dir).map_err(|e| config_error("simulator assets", &e))?;
            let world = SimWorld::new(assets, choice)
                .map_err(|e| config_error(&format!("terrain {terrain}"), &e))?;
            let predictor = match contender {
                Contender::Model(m) => Some(
                    predictor_from_checkpoint(
                        &checkpoint_dir(&o.models, m, seed),
                        &grid,
                        config.model.keep_observations,
                        None,
                    )
                    .map_err(|e| config_error(&m.to_string(), &e))?,
                ),
                _ => None,
            };
            let mut lp = SimLoop::new(world, platform.clone(), &grid, predictor, &sim, &config)
                .map_err(|e| config_error(terrain, &e))?;
            let drawn = o.seeds.first() == Some(&seed)
                && o.figures.contenders.contains(&contender)
                && drawn_terrains.contains(&terrain.as_str());
            if drawn {
                lp.pictures = Some(vec![]);
            }
            let goal = EpisodeGoal {
                // The random policy's draws follow the episode id.
                episode_id: format!("rollout-{}-seed{seed}-{terrain}", contender.name()),
                threshold_cm3: *threshold_cm3,
                max_attempts: o.budget,
                policy: contender.policy(o.acquisition),
                ucb_gamma: o.acquisition.gamma,
            };
            let outcome = futures::executor::block_on(run_episode(
                &mut lp,
                &platform,
                &grid,
                &scoop.trajectory,
                &config.planner,
                &goal,
            ))
            .map_err(|e| EvalError::Data(format!("{}: {e}", goal.episode_id)))?;
            let volumes_cm3: Vec<f64> = outcome.records.iter().map(|r| r.volume_cm3).collect();
            let statuses: Vec<String> = outcome
                .records
                .iter()
                .map(|r| format!("{:?}", r.status))
                .collect();
            log::info!(
                "{}: {} in {} attempts ({:?} cm^3, B = {threshold_cm3:.1})",
                goal.episode_id,
                if outcome.success {
                    "reached B"
                } else {
                    "failed"
                },
                volumes_cm3.len(),
                volumes_cm3
            );
            if let Some(mut pictures) = lp.pictures.take() {
                pictures.truncate(o.figures.attempts.unwrap_or(usize::MAX));
                figures.push(TrialFigure {
                    episode_id: goal.episode_id.clone(),
                    figure: crate::trial_figure::trial_figure(&grid, &pictures),
                    caption: crate::trial_figure::caption(&pictures),
                });
            }
            rows.push(RolloutRow {
                contender: contender.name(),
                seed,
                terrain: terrain.clone(),
                threshold_cm3: *threshold_cm3,
                attempts: outcome.records.len() as u32,
                success: outcome.success,
                best_cm3: outcome.best_volume_cm3(),
                volumes_cm3,
                statuses,
                message: outcome.message,
                plan_checks: outcome.timings.iter().map(|t| t.plan_checks).collect(),
                refusals: outcome.timings.iter().map(|t| t.refusals).collect(),
                records: outcome.records,
            });
            bar.inc(1);
        }
    }
    bar.finish_and_clear();
    Ok(Rollouts {
        rows,
        figures,
        acquisition: o.acquisition,
        drag_length_m: scoop.trajectory.drag_length,
        stopped_ground: config.planner.stopped_ground,
    })
}

/// Per contender: episodes, average and max attempts (a failure counts as
/// the whole budget and is marked, as the paper marks them), failures.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RolloutSummary {
    pub contender: String,
    pub episodes: usize,
    pub average_attempts: f64,
    pub max_attempts: u32,
    pub failures: usize,
}

/// Bootstrap intervals of `value` per episode (over terrains and seeds),
/// against kCMD where it ran.
pub(crate) fn intervals_of(
    rows: &[RolloutRow],
    value: impl Fn(&RolloutRow) -> f64,
) -> Option<crate::intervals::Intervals> {
    let trials: Vec<crate::intervals::Trial> = rows
        .iter()
        .map(|r| crate::intervals::Trial {
            method: r.contender.clone(),
            seed: r.seed,
            terrain: r.terrain.clone(),
            attempts: value(r),
        })
        .collect();
    crate::intervals::reference_of(&trials).and_then(|reference| {
        crate::intervals::intervals(&trials, &reference, crate::intervals::RESAMPLES, 0).ok()
    })
}

/// The contenders of `rows`, in order of first appearance.
pub(crate) fn contenders_in_order(rows: &[RolloutRow]) -> Vec<&str> {
    let mut names: Vec<&str> = vec![];
    for r in rows {
        if !names.contains(&r.contender.as_str()) {
            names.push(&r.contender);
        }
    }
    names
}

pub fn summarize(rows: &[RolloutRow], budget: u32) -> Vec<RolloutSummary> {
    contenders_in_order(rows)
        .into_iter()
        .map(|name| {
            let mine: Vec<&RolloutRow> = rows.iter().filter(|r| r.contender == name).collect();
            let counted: Vec<u32> = mine
                .iter()
                .map(|r| if r.success { r.attempts } else { budget })
                .collect();
            RolloutSummary {
                contender: name.to_string(),
                episodes: mine.len(),
                average_attempts: counted.iter().map(|&a| a as f64).sum::<f64>()
                    / counted.len().max(1) as f64,
                max_attempts: counted.iter().copied().max().unwrap_or(0),
                failures: mine.iter().filter(|r| !r.success).count(),
            }
        })
        .collect()
}

/// What the loop made of ground where the arm was stopped, for a
/// report's opening paragraph (with a leading space).
pub fn stopped_ground_sentence(rule: scoop_planner::StoppedGround) -> String {
    if rule.avoid {
        format!(" After a jam (the arm's protective stop) the episode passes over scoops that sweep the same ground at least as deep, less {:.0} mm (config/loop.yaml's `stopped_ground`).", rule.depth_tolerance_m * 1000.0)
    } else {
        " Scoops over ground where the arm was stopped stay candidates (`stopped_ground.avoid: false`).".to_string()
    }
}

/// reports/eval/rollouts.md: the summary laid out like deployment.md, then
/// every episode.
pub fn markdown(
    rows: &[RolloutRow],
    budget: u32,
    acquisition: Acquisition,
    stopped_ground: scoop_planner::StoppedGround,
) -> String {
    let after_a_jam = stopped_ground_sentence(stopped_ground);
    let mut md = format!(
        "# Closed-loop rollouts in simulation\n\n`scoop eval rollouts`: each method runs the adaptive loop (capture, perception, predictions for all 11,520 grid actions, {acquisition} for the adaptive methods or greedy for SL, feasibility in score order on the UIUC UR5e, execution on the evolving terrain, volume measured from depth, conditioning) on each scoopable test terrain until a scoop holds B (the test database's, 5th largest of the untouched terrain's 100 scoops) or {budget} attempts are spent.{after_a_jam} A failure counts as {budget} attempts and is marked *.\n\n| method | average attempts | max attempts | episodes | failures |\n|---|---|---|---|---|\n"
    );
    for s in summarize(rows, budget) {
        let star = if s.failures > 0 { "*" } else { "" };
        md.push_str(&format!(
            "| {} | {:.2}{star} | {}{star} | {} | {} |\n",
            s.contender, s.average_attempts, s.max_attempts, s.episodes, s.failures
        ));
    }
    let ci = intervals_of(rows, |r| {
        (if r.success { r.attempts } else { budget }) as f64
    });
    if let Some(ci) = ci {
        md.push('\n');
        md.push_str(&ci.markdown().replacen("### ", "## ", 1));
    }
    md.push_str("\n## Episodes\n\n| method | seed | terrain | B (cm^3) | attempts | best (cm^3) | volumes (cm^3) | how it ended |\n|---|---|---|---|---|---|---|---|\n");
    for r in rows {
        let volumes: Vec<String> = r.volumes_cm3.iter().map(|v| format!("{v:.0}")).collect();
        md.push_str(&format!(
            "| {} | {} | {} | {:.1} | {}{} | {:.1} | {} | {} |\n",
            r.contender,
            r.seed,
            r.terrain,
            r.threshold_cm3,
            r.attempts,
            if r.success { "" } else { "*" },
            r.best_cm3,
            volumes.join(" "),
            r.message.replace('|', "/")
        ));
    }
    md
}

pub fn csv(rows: &[RolloutRow]) -> String {
    let mut out = String::from(
        "method,seed,terrain,threshold_cm3,attempts,success,best_cm3,volumes_cm3,message\n",
    );
    for r in rows {
        let volumes: Vec<String> = r.volumes_cm3.iter().map(|v| format!("{v:.2}")).collect();
        out.push_str(&format!(
            "{},{},{},{:.2},{},{},{:.2},{},\"{}\"\n",
            r.contender,
            r.seed,
            r.terrain,
            r.threshold_cm3,
            r.attempts,
            r.success,
            r.best_cm3,
            volumes.join(";"),
            r.message.replace('"', "'")
        ));
    }
    out
}

/// One line per attempt of every episode: which scoop was chosen, how
/// many candidates the planner checked to reach it (1: the best-scored
/// one could be planned), what the model predicted for it (mean and sd,
/// cm^3; empty for a policy without a model), what it collected, and the
/// better-scored candidates passed over by cause (`refused_<cause>`) and
/// why the attempt ended as it did (`reason`, quoted), for analyses of
/// where a method's choices go wrong (rollouts.csv keeps one line per
/// episode).
pub fn attempts_csv(rows: &[RolloutRow]) -> String {
    use scoop_planner::RefusalCause;
    let mut out = String::from(
        "method,seed,terrain,attempt,grid_index,x_m,y_m,yaw_rad,depth_m,stiffness,plan_checks,predicted_mean_cm3,predicted_std_cm3,volume_cm3,status",
    );
    for cause in RefusalCause::ALL {
        out.push_str(&format!(",refused_{}", cause.name()));
    }
    out.push_str(",reason\n");
    let number = |v: f64| {
        if v.is_finite() {
            format!("{v:.2}")
        } else {
            String::new()
        }
    };
    for r in rows {
        for (k, a) in r.records.iter().enumerate() {
            let checks = r
                .plan_checks
                .get(k)
                .map_or(String::new(), |c| c.to_string());
            out.push_str(&format!(
                "{},{},{},{},{},{:.4},{:.4},{:.4},{:.4},{},{},{},{},{:.2},{:?}",
                r.contender,
                r.seed,
                r.terrain,
                a.attempt,
                a.action.grid_index.map_or(String::new(), |i| i.to_string()),
                a.action.x,
                a.action.y,
                a.action.yaw,
                a.action.depth,
                a.action.stiffness.name(),
                checks,
                number(a.predicted_mean_cm3),
                number(a.predicted_std_cm3),
                a.volume_cm3,
                a.status
            ));
            for cause in RefusalCause::ALL {
                out.push(',');
                if let Some(counts) = r.refusals.get(k) {
                    out.push_str(&counts.get(cause).to_string());
                }
            }
            out.push_str(&format!(",\"{}\"\n", a.reason.replace('"', "\"\"")));
        }
    }
    out
}

/// Writes rollouts.md, rollouts.csv, rollout_attempts.csv and
/// rollouts.png under `out`; returns the Markdown.
pub fn write_reports(rollouts: &Rollouts, budget: u32, out: &Path) -> Result<String, EvalError> {
    let rows = &rollouts.rows;
    std::fs::create_dir_all(out).map_err(|error| EvalError::Io {
        path: out.to_path_buf(),
        error,
    })?;
    let mut md = markdown(rows, budget, rollouts.acquisition, rollouts.stopped_ground);
    md.push_str(&ground_section(rows, rollouts.drag_length_m));
    md.push_str(&write_figures(&rollouts.figures, out)?);
    crate::report::write(&out.join("rollouts.md"), &md)?;
    crate::report::write(&out.join("rollouts.csv"), &csv(rows))?;
    crate::report::write(&out.join("rollout_attempts.csv"), &attempts_csv(rows))?;
    let bars: Vec<(String, f64, f64)> = summarize(rows, budget)
        .into_iter()
        .map(|s| (s.contender, s.average_attempts, s.max_attempts as f64))
        .collect();
    crate::report::plot_attempt_bars(
        &bars,
        "Closed-loop rollouts: attempts until a scoop holds B",
        (
            budget as f64,
            &format!("budget ({budget}): a failure counts as this"),
        ),
        &out.join("rollouts.png"),
    )?;
    Ok(md)
}

/// The figures into `out`/rollout_trials, and their section of a report
/// (empty without figures).
pub fn write_figures(figures: &[TrialFigure], out: &Path) -> Result<String, EvalError> {
    let mut md = String::new();
    if !figures.is_empty() {
        let dir = out.join("rollout_trials");
        std::fs::create_dir_all(&dir).map_err(|error| EvalError::Io {
            path: dir.clone(),
            error,
        })?;
        md.push_str("\n## Example trials\n\nAs the paper's figure of example physical trials: one row per attempt, top to bottom (the first few where the figure is cut short: the whole episode is in the Episodes table); left the tray as the camera saw it before the scoop (the chosen scoop ringed at its start, its drag drawn red), right the same tray under the scores it was chosen from (per scoop location, over the ground half a grid spacing around it, the best score over yaws, depths and stiffnesses, viridis from low to high, actions planning refused left out, grey where none is left); x to the right, y up.\n");
        for f in figures {
            let name = format!("{}.png", f.episode_id);
            f.figure.save_png(&dir.join(&name))?;
            md.push_str(&format!(
                "\n### {}\n\n![{}](rollout_trials/{name})\n\n{}",
                f.episode_id, f.episode_id, f.caption
            ));
        }
    }
    Ok(md)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(contender: &str, attempts: u32, success: bool) -> RolloutRow {
        RolloutRow {
            contender: contender.into(),
            seed: 0,
            terrain: "t".into(),
            threshold_cm3: 50.0,
            attempts,
            success,
            best_cm3: 0.0,
            volumes_cm3: vec![],
            statuses: vec![],
            message: String::new(),
            records: vec![],
            plan_checks: vec![],
            refusals: vec![],
        }
    }

    /// The same grid action again, a drag starting 3 cm further along
    /// the same line, one 15 cm away and one dragged back over the first
    /// from its far end: repeated, swept, fresh, swept; the section counts
    /// them by method.
    #[test]
    fn attempts_are_told_apart_by_the_ground_they_sweep() {
        use scoop_core::{Action, ScoopRecord, Stiffness};
        let record = |attempt: u32, x: f64, yaw: f64, grid: usize, status: ScoopStatus| {
            let mut action = Action::with_paper_gains(x, 0.3, yaw, 0.05, Stiffness::Hard);
            action.grid_index = Some(grid);
            ScoopRecord {
                episode_id: "e".into(),
                attempt,
                observation_id: attempt as u64,
                action,
                predicted_mean_cm3: 50.0,
                predicted_std_cm3: 5.0,
                volume_cm3: 0.0,
                status,
                reason: String::new(),
            }
        };
        let records = vec![
            record(1, 0.40, 0.0, 7, ScoopStatus::Jammed),
            record(2, 0.40, 0.0, 7, ScoopStatus::Jammed),
            record(3, 0.43, 0.0, 8, ScoopStatus::Jammed),
            record(4, 0.58, 0.0, 9, ScoopStatus::Succeeded),
            record(5, 0.46, std::f64::consts::PI, 10, ScoopStatus::Succeeded),
        ];
        let grounds: Vec<Ground> = (1..5).map(|k| ground_of(&records, k, 0.06)).collect();
        assert_eq!(
            grounds,
            [
                Ground::Repeated,
                Ground::Swept,
                Ground::Fresh,
                Ground::Swept
            ]
        );
        let mut kcmd = row("kcmd", 5, true);
        kcmd.records = records;
        let md = ground_section(&[kcmd, row("sl", 0, false)], 0.06);
        assert!(
            md.contains("| kcmd | 1 | 1.00 | 1 | 0.00 | 2 | 0.50 | 1 | 1.00 |"),
            "{md}"
        );
        assert!(
            md.contains("| sl | 0 | - | 0 | - | 0 | - | 0 | - |"),
            "{md}"
        );
    }

    #[test]
    fn every_attempt_gets_a_line_with_its_action_prediction_and_outcome() {
        use scoop_core::{Action, ScoopRecord, ScoopStatus, Stiffness};
        let record = |attempt: u32, mean: f64, volume: f64, status: ScoopStatus| {
            let mut action = Action::with_paper_gains(0.4, 0.3, 0.7854, 0.07, Stiffness::Hard);
            action.grid_index = Some(100 + attempt as usize);
            ScoopRecord {
                episode_id: "e".into(),
                attempt,
                observation_id: attempt as u64,
                action,
                predicted_mean_cm3: mean,
                predicted_std_cm3: if mean.is_nan() { f64::NAN } else { 9.5 },
                volume_cm3: volume,
                status,
                reason: match status {
                    ScoopStatus::Jammed => "force 61 N exceeded the \"60 N\" limit, hard".into(),
                    _ => String::new(),
                },
            }
        };
        let mut kcmd = row("kcmd", 2, true);
        kcmd.records = vec![
            record(1, 120.0, 0.0, ScoopStatus::Jammed),
            record(2, 80.25, 99.5, ScoopStatus::Succeeded),
        ];
        kcmd.plan_checks = vec![1, 37];
        let floor = scoop_controller::collision::Clearance::ScoopBelowFloor {
            x: 0.4,
            y: 0.3,
            z: -0.01,
        };
        let below_floor =
            scoop_planner::Refusal::Path(scoop_controller::Infeasible::TrayCollision {
                waypoint: 3,
                phase: scoop_core::Phase::Drag,
                what: floor,
            });
        let mut passed_over = vec![below_floor; 20];
        passed_over.extend(vec![scoop_planner::Refusal::SamePath { first: 8 }; 16]);
        kcmd.refusals = vec![
            Default::default(),
            scoop_planner::RefusalCounts::of(&passed_over),
        ];
        let mut random = row("random", 1, false);
        random.records = vec![record(1, f64::NAN, 12.0, ScoopStatus::Succeeded)];
        let csv = attempts_csv(&[kcmd, random, row("sl", 0, false)]);
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(lines.len(), 4, "{csv}");
        assert!(lines[0].starts_with("method,seed,terrain,attempt,grid_index,"));
        assert!(
            lines[0].ends_with(",status,refused_scoop_below_floor,refused_scoop_outside_tray,refused_arm_near_wall,refused_arm_near_floor,refused_unreachable,refused_outside_workspace,refused_route,refused_same_path,reason"),
            "{}",
            lines[0]
        );
        assert_eq!(
            lines[1],
            "kcmd,0,t,1,101,0.4000,0.3000,0.7854,0.0700,hard,1,120.00,9.50,0.00,Jammed,0,0,0,0,0,0,0,0,\"force 61 N exceeded the \"\"60 N\"\" limit, hard\""
        );
        assert_eq!(
            lines[2],
            "kcmd,0,t,2,102,0.4000,0.3000,0.7854,0.0700,hard,37,80.25,9.50,99.50,Succeeded,20,0,0,0,0,0,0,16,\"\""
        );
        // No model: no prediction, not NaN (and no checks recorded here).
        assert_eq!(
            lines[3],
            "random,0,t,1,101,0.4000,0.3000,0.7854,0.0700,hard,,,,12.00,Succeeded,,,,,,,,,\"\""
        );
    }

    #[test]
    fn a_failure_counts_as_the_budget_and_is_marked() {
        let rows = [
            row("kcmd", 2, true),
            row("kcmd", 7, false),
            row("sl", 4, true),
        ];
        let s = summarize(&rows, 20);
        assert_eq!(s[0].average_attempts, 11.0);
        assert_eq!((s[0].max_attempts, s[0].failures), (20, 1));
        assert_eq!((s[1].average_attempts, s[1].failures), (4.0, 0));
        let rule = scoop_planner::StoppedGround {
            avoid: true,
            depth_tolerance_m: 0.005,
        };
        let md = markdown(&rows, 20, Acquisition::PAPER, rule);
        assert!(md.contains("less 5 mm"), "{md}");
        assert!(md.contains("| kcmd | 11.00* | 20* | 2 | 1 |"), "{md}");
        assert!(md.contains("| sl | 4.00 | 4 | 1 | 0 |"), "{md}");
        assert_eq!(
            Contender::parse("kcmd-random"),
            Some(Contender::Model(Method::KcmdRandom))
        );
        let reach = Acquisition {
            adaptive: Policy::Reach,
            gamma: 2.0,
        };
        assert_eq!(Contender::Model(Method::Sl).policy(reach), Policy::Greedy);
        assert_eq!(Contender::Model(Method::Kcmd).policy(reach), Policy::Reach);
        assert_eq!(
            Contender::Model(Method::Cnp).policy(Acquisition::PAPER),
            Policy::Ucb
        );
        assert_eq!(Contender::parse("nope"), None);
    }
}
