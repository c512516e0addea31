//! The dataset's physics against the loop's, action for action: scoops a
//! dataset recorded, each run again on a fresh copy of its terrain once
//! through `ScoopExecutor` along the reference path (what `scoop dataset
//! generate` records) and once through the controller driving the
//! simulated arm (what the rollouts, the nodes and the main job run).
//! Where the two disagree, a model trained on the database learns
//! outcomes the loop does not get, whatever the model: a deployment gap
//! inside the simulator, apart from the one between terrains.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use indicatif::{ProgressBar, ProgressStyle};
use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use scoop_controller::Platform;
use scoop_core::toolpath::scoop_tool_path;
use scoop_core::{Action, ParamFile, ScoopConfig, ScoopStatus, Stiffness};
use scoop_dataset::{Dataset, SimAssets, Split};
use scoop_perception::{start_height, TrayHeightmap};
use scoop_sim::scoop::ScoopExecutor;
use scoop_sim_node::{in_process, SimWorld, TerrainChoice};

use crate::rollout::SimLoop;
use crate::EvalError;

/// What `scoop eval execution-gap` compares.
#[derive(Clone, Debug)]
pub struct GapOptions {
    /// The dataset whose recorded scoops are run again.
    pub data: PathBuf,
    /// Its test split: each scoop acted on a fresh copy of the initial
    /// terrain, so the copy here is the terrain the scoop met.
    pub split: Split,
    /// config/: the simulator's assets, scoop.yaml, sim_node.yaml.
    pub config_dir: PathBuf,
    /// The arm the loop drives (config/platforms/<name>.yaml).
    pub platform: PathBuf,
    /// Recorded scoops drawn per terrain (all where fewer).
    pub scoops_per_terrain: usize,
    /// Executor draws per scoop (its chance: grains, noise).
    pub executor_draws: usize,
    pub seed: u64,
    pub progress: bool,
}

/// One recorded scoop, three ways.
#[derive(Clone, Debug)]
pub struct GapRow {
    pub terrain: String,
    pub action: Action,
    /// As the dataset recorded it (the measured volume, cm^3).
    pub recorded_status: ScoopStatus,
    pub recorded_cm3: f64,
    /// Share of the executor's draws that jammed, and their mean volume
    /// held (cm^3) and mean peak force (N).
    pub executor_jammed: f64,
    pub executor_cm3: f64,
    pub executor_max_force: f64,
    /// Mean deepest tip below the start surface (m).
    pub executor_depth: f64,
    /// The arm's run: the goal's outcome, the physics' volume held (cm^3)
    /// and peak force (N) over its soil contacts, and why it ended.
    pub loop_status: ScoopStatus,
    pub loop_cm3: f64,
    pub loop_max_force: f64,
    pub loop_depth: f64,
    pub loop_reason: String,
}

/// Every scoop run both ways, and how many drawn scoops the arm could not
/// plan from the start height the camera saw (left out).
#[derive(Clone, Debug)]
pub struct GapRun {
    pub rows: Vec<GapRow>,
    pub unplanned: usize,
}

impl GapRun {
    /// The rows whose arm run reached the soil and ended as an
    /// observation (succeeded or jammed); the others (no route from home,
    /// a refused command) say nothing about the physics.
    pub fn executed(&self) -> Vec<&GapRow> {
        self.rows
            .iter()
            .filter(|r| r.loop_status.is_observation())
            .collect()
    }
}

fn data_error(what: &str, e: impl std::fmt::Display) -> EvalError {
    EvalError::Data(format!("{what}: {e}"))
}

/// Runs every drawn scoop both ways. Deterministic for a seed.
pub fn run(o: &GapOptions) -> Result<GapRun, EvalError> {
    if o.executor_draws == 0 {
        return Err(EvalError::Data("executor_draws: 0 (at least 1)".into()));
    }
    let dataset = Dataset::open(&o.data).map_err(|e| data_error("dataset", e))?;
    let entry = dataset.manifest.splits.get(o.split.name()).ok_or_else(|| {
        EvalError::Data(format!("{}: no {} split", o.data.display(), o.split.name()))
    })?;
    let terrains: Vec<String> = entry.terrains.iter().map(|t| t.name.clone()).collect();
    let data = dataset
        .split(o.split)
        .map_err(|e| data_error("dataset", e))?;
    let assets = SimAssets::load(&o.config_dir).map_err(|e| data_error("config", e))?;
    let scoop: ScoopConfig = ParamFile::load(&o.config_dir.join("scoop.yaml"))
        .and_then(|p| p.get("/scoop/planner", "scoop"))
        .map_err(|e| data_error("scoop.yaml", e))?;
    let sim = SimLoop::load_sim_params(&o.config_dir.join("sim_node.yaml"))
        .map_err(|e| data_error("sim_node.yaml", e))?;
    let root = o.config_dir.parent().unwrap_or(Path::new("."));
    let platform = Platform::load(&o.platform, root).map_err(|e| data_error("platform", e))?;
    let mut rng = ChaCha8Rng::seed_from_u64(o.seed);
    let mut rows = vec![];
    let mut unplanned = 0;
    let bar = if o.progress {
        ProgressBar::new(terrains.len() as u64)
    } else {
        ProgressBar::hidden()
    };
    bar.set_style(
        ProgressStyle::with_template(
            "execution gap {bar:30} {pos}/{len} terrains [{elapsed} / {eta}]",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    for (t, name) in terrains.iter().enumerate() {
        let choice = TerrainChoice::Dataset {
            split: o.split,
            name: name.clone(),
            dataset_seed: dataset.manifest.seed,
        };
        // Both plan from the start height the camera sees, as the
        // dataset's generator and the loop's planner do: a new world's
        // first frame, the same for every copy of the terrain.
        let mut seen = SimWorld::new(assets.clone(), &choice)
            .map_err(|e| data_error(&format!("terrain {name}"), e))?;
        let map = TrayHeightmap::from_rgbd(
            &seen.capture(),
            &seen.camera().tray_from_camera,
            &assets.perception.heightmap,
        );
        let mut scoops = data.scoops_of(t);
        scoops.shuffle(&mut rng);
        scoops.truncate(o.scoops_per_terrain);
        scoops.sort_unstable();
        for i in scoops {
            let action = data.action(i).map_err(|e| data_error("dataset", e))?;
            let recorded_status = data.scoop_status(i).map_err(|e| data_error("dataset", e))?;
            let start = start_height(&map, action.x, action.y);
            let plan = match platform.timed_trajectory(&action, start, &scoop.trajectory) {
                Ok(p) => p,
                Err(e) => {
                    log::debug!("{name} scoop {i}: the arm cannot plan it: {e}");
                    unplanned += 1;
                    continue;
                }
            };
            let mut world = SimWorld::new(assets.clone(), &choice)
                .map_err(|e| data_error(&format!("terrain {name}"), e))?;
            let path = scoop_tool_path(&action, start, &scoop.trajectory);
            let executor: Vec<_> = (0..o.executor_draws)
                .map(|_| {
                    let mut terrain = world.terrain().clone();
                    ScoopExecutor::new(&assets.sim, &assets.library).execute(
                        &mut terrain,
                        &path,
                        &action.gains,
                        &mut rng,
                    )
                })
                .collect();
            let n = executor.len() as f64;
            let mut robot = SimLoop::robot(&world, &platform, &sim);
            robot.contact.gains = action.gains;
            let run =
                in_process::execute(&platform, &mut world, &mut robot, &plan, |_, _, _, _, _| {});
            rows.push(GapRow {
                terrain: name.clone(),
                action,
                recorded_status,
                recorded_cm3: f64::from(data.volume_cm3[i]),
                executor_jammed: executor
                    .iter()
                    .filter(|e| e.status == ScoopStatus::Jammed)
                    .count() as f64
                    / n,
                executor_cm3: executor.iter().map(|e| e.volume * 1e6).sum::<f64>() / n,
                executor_max_force: executor.iter().map(|e| e.max_force).sum::<f64>() / n,
                executor_depth: executor.iter().map(|e| e.achieved_depth).sum::<f64>() / n,
                loop_status: run.result.outcome,
                loop_cm3: robot.contact.held().iter().sum::<f64>() * 1e6,
                loop_max_force: run.ended.iter().map(|e| e.max_force).fold(0.0, f64::max),
                loop_depth: run
                    .ended
                    .iter()
                    .map(|e| e.achieved_depth)
                    .fold(0.0, f64::max),
                loop_reason: run.result.reason.clone(),
            });
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
    Ok(GapRun { rows, unplanned })
}

/// Rows grouped by stiffness and commanded depth.
fn groups() -> Vec<(Stiffness, f64, f64)> {
    let mut g = vec![];
    for s in [Stiffness::Soft, Stiffness::Hard] {
        for (lo, hi) in [(0.0, 0.045), (0.045, 0.06), (0.06, 1.0)] {
            g.push((s, lo, hi));
        }
    }
    g
}

fn depth_label(lo: f64, hi: f64) -> String {
    match (lo, hi) {
        (l, _) if l == 0.0 => format!("< {:.1} cm", hi * 100.0),
        (_, h) if h >= 1.0 => format!(">= {:.1} cm", lo * 100.0),
        _ => format!("{:.1}-{:.1} cm", lo * 100.0, hi * 100.0),
    }
}

/// The Markdown report (returned) over the executed rows, and
/// execution_gap.csv, one row per scoop run (the others too).
pub fn write_reports(run: &GapRun, o: &GapOptions, out: &Path) -> Result<String, EvalError> {
    let rows = run.executed();
    std::fs::create_dir_all(out).map_err(|e| data_error(&out.display().to_string(), e))?;
    let mut md = String::new();
    let _ = write!(
        md,
        "# The dataset's physics against the loop's\n\n`scoop eval execution-gap`: {} recorded scoops of the {} split of `{}` (up to {} per terrain, seed {}; {} drawn), each run again on a fresh copy of its terrain through `ScoopExecutor` along the reference path ({} draws; what `scoop dataset generate` records) and through the controller driving the simulated arm ({}; what the rollouts and the nodes run). Both plan from the start height a fresh camera frame gives, as the generator and the loop do; the arm starts at home. Left out: {} the arm could not plan from that height, and {} whose arm run did not reach the soil (the transfer from home found no route above the tray, or a command was refused: `loop_status` in the CSV), so the tables hold only scoops both ran. Jammed: the share of scoops that ended jammed; volumes held by the physics (cm^3); depth reached: the deepest tip below the start surface (cm); force: the mean of each scoop's peak tool force (N).\n\n",
        rows.len(),
        o.split.name(),
        o.data.display(),
        o.scoops_per_terrain,
        o.seed,
        run.rows.len() + run.unplanned,
        o.executor_draws,
        o.platform.display(),
        run.unplanned,
        run.rows.len() - rows.len(),
    );
    md.push_str("| stiffness | commanded depth | scoops | jammed: recorded | executor | loop | volume: recorded | executor | loop | depth reached: executor | loop | force: executor | loop |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    let mut all: Vec<(String, String, Vec<&GapRow>)> = groups()
        .into_iter()
        .map(|(s, lo, hi)| {
            let r: Vec<&GapRow> = rows
                .iter()
                .copied()
                .filter(|r| r.action.stiffness == s && r.action.depth >= lo && r.action.depth < hi)
                .collect();
            (s.name().to_string(), depth_label(lo, hi), r)
        })
        .collect();
    all.push(("all".into(), "all".into(), rows.clone()));
    for (s, d, r) in &all {
        if r.is_empty() {
            continue;
        }
        let n = r.len() as f64;
        let mean = |f: &dyn Fn(&GapRow) -> f64| r.iter().map(|x| f(x)).sum::<f64>() / n;
        let _ = writeln!(
            md,
            "| {s} | {d} | {} | {:.2} | {:.2} | {:.2} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {:.0} | {:.0} |",
            r.len(),
            mean(&|x| f64::from(u8::from(x.recorded_status == ScoopStatus::Jammed))),
            mean(&|x| x.executor_jammed),
            mean(&|x| f64::from(u8::from(x.loop_status == ScoopStatus::Jammed))),
            mean(&|x| x.recorded_cm3),
            mean(&|x| x.executor_cm3),
            mean(&|x| x.loop_cm3),
            mean(&|x| x.executor_depth * 100.0),
            mean(&|x| x.loop_depth * 100.0),
            mean(&|x| x.executor_max_force),
            mean(&|x| x.loop_max_force),
        );
    }
    md.push_str("\n### Per terrain\n\n| terrain | scoops | jammed: executor | loop | volume: executor | loop |\n|---|---|---|---|---|---|\n");
    let mut names: Vec<&str> = rows.iter().map(|r| r.terrain.as_str()).collect();
    names.dedup();
    for name in names {
        let r: Vec<&GapRow> = rows.iter().copied().filter(|x| x.terrain == name).collect();
        let n = r.len() as f64;
        let _ = writeln!(
            md,
            "| {name} | {} | {:.2} | {:.2} | {:.1} | {:.1} |",
            r.len(),
            r.iter().map(|x| x.executor_jammed).sum::<f64>() / n,
            r.iter()
                .filter(|x| x.loop_status == ScoopStatus::Jammed)
                .count() as f64
                / n,
            r.iter().map(|x| x.executor_cm3).sum::<f64>() / n,
            r.iter().map(|x| x.loop_cm3).sum::<f64>() / n,
        );
    }
    let mut csv = String::from("terrain,x_m,y_m,yaw_rad,depth_m,stiffness,recorded_status,recorded_cm3,executor_jammed,executor_cm3,executor_max_force_n,executor_depth_m,loop_status,loop_cm3,loop_max_force_n,loop_depth_m,loop_reason\n");
    for r in &run.rows {
        let _ = writeln!(
            csv,
            "{},{:.4},{:.4},{:.4},{:.4},{},{:?},{:.2},{:.3},{:.2},{:.1},{:.4},{:?},{:.2},{:.1},{:.4},\"{}\"",
            r.terrain,
            r.action.x,
            r.action.y,
            r.action.yaw,
            r.action.depth,
            r.action.stiffness.name(),
            r.recorded_status,
            r.recorded_cm3,
            r.executor_jammed,
            r.executor_cm3,
            r.executor_max_force,
            r.executor_depth,
            r.loop_status,
            r.loop_cm3,
            r.loop_max_force,
            r.loop_depth,
            r.loop_reason.replace('"', "\"\""),
        );
    }
    for (file, text) in [("execution_gap.md", &md), ("execution_gap.csv", &csv)] {
        std::fs::write(out.join(file), text).map_err(|e| data_error(file, e))?;
    }
    Ok(md)
}
