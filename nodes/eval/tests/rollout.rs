//! The adaptive loop in process on the simulator (what the nodes run over
//! DDS): an episode with the shipped kCMD checkpoint reaches B on a
//! training-like terrain, and conditioning is what the model sees.

mod common;

use std::path::PathBuf;
use std::sync::Arc;

use common::root;
use futures::executor::block_on;
use scoop_controller::Platform;
use scoop_core::{ActionGrid, ParamFile, ScoopConfig};
use scoop_dataset::SimAssets;
use scoop_eval::rollout::{predictor_from_checkpoint, LoopConfig, SimLoop};
use scoop_model::serving::GridPredictor;
use scoop_planner::{run_episode, EpisodeGoal, Policy};
use scoop_sim_node::{SimWorld, TerrainChoice};

struct Setup {
    grid: ActionGrid,
    scoop: ScoopConfig,
    config: LoopConfig,
    platform: Arc<Platform>,
}

fn setup() -> Setup {
    let params = ParamFile::load(&root().join("config/scoop.yaml")).unwrap();
    let scoop: ScoopConfig = params.get("/scoop/planner", "scoop").unwrap();
    let grid = ActionGrid::new(&scoop.action_grid, &scoop.stiffness).unwrap();
    Setup {
        grid,
        scoop,
        config: LoopConfig::load(&root().join("config/loop.yaml")).unwrap(),
        platform: Arc::new(
            Platform::load(&root().join("config/platforms/uiuc_ur5e.yaml"), &root()).unwrap(),
        ),
    }
}

fn predictor(grid: &ActionGrid, journal: Option<PathBuf>) -> GridPredictor {
    predictor_from_checkpoint(&root().join("checkpoints/kcmd-seed0"), grid, 8, journal).unwrap()
}

fn world(recipe: &str, materials: &[&str], seed: u64) -> SimWorld {
    let assets = SimAssets::load(&root().join("config")).unwrap();
    let choice = TerrainChoice::Recipe {
        recipe: recipe.into(),
        materials: materials.iter().map(|m| m.to_string()).collect(),
        seed,
    };
    SimWorld::new(assets, &choice).unwrap()
}

/// Eight training-like terrains, B = 40 cm^3, budget 10: deterministic
/// in process (seeded terrain, camera and physics; one thread). Seen with
/// the shipped kCMD (the planned collection's, since 2026-12-25): all
/// eight reach B, in 2-10 attempts (5.4 on average), every miss a jam (on
/// sand 6 nine in a row); the checkpoint trained on every drawn scoop,
/// whose data held three times the jams, needed 1-5 (2.5). The model's choice, not
/// the loop: `scoop eval execution-gap` finds the loop's first scoops
/// jam as the dataset's do. The bound keeps a loop that stops reaching B
/// or conditioning from passing.
#[test]
fn kcmd_reaches_b_on_every_training_like_terrain_in_process() {
    let s = setup();
    let sim = SimLoop::load_sim_params(&root().join("config/sim_node.yaml")).unwrap();
    let terrains = [
        ("sand", 1),
        ("sand", 2),
        ("sand", 3),
        ("gravel", 4),
        ("sand", 5),
        ("sand", 6),
        ("pebbles", 7),
        ("mulch", 8),
    ];
    let mut attempts = vec![];
    for (material, seed) in terrains {
        let mut lp = SimLoop::new(
            world("single", &[material], seed),
            s.platform.clone(),
            &s.grid,
            Some(predictor(&s.grid, None)),
            &sim,
            &s.config,
        )
        .unwrap();
        let goal = EpisodeGoal {
            episode_id: format!("{material}-{seed}"),
            threshold_cm3: 40.0,
            max_attempts: 10,
            policy: Policy::Ucb,
            ucb_gamma: 2.0,
        };
        let o = block_on(run_episode(
            &mut lp,
            &s.platform,
            &s.grid,
            &s.scoop.trajectory,
            &s.config.planner,
            &goal,
        ))
        .unwrap();
        let trace: Vec<String> = o
            .records
            .iter()
            .map(|r| format!("{:?} {:.0}", r.status, r.volume_cm3))
            .collect();
        eprintln!("{material} {seed}: {}", trace.join(", "));
        assert!(o.success, "{material} {seed}: {}", o.message);
        // Every result the model conditions on is in its support set.
        let p = lp.predictor.as_ref().unwrap();
        let observed = o
            .records
            .iter()
            .filter(|r| r.status.is_observation())
            .count();
        assert_eq!(p.support().len(), observed);
        attempts.push(o.records.len());
    }
    let mean = attempts.iter().sum::<usize>() as f64 / attempts.len() as f64;
    assert!(mean <= 6.5, "{attempts:?}");
}

/// `scoop eval rollouts` on one test terrain: Vol-Max once (it has no
/// seed) and random per seed, B the test database's, the reports written;
/// a method without its checkpoint is refused by name.
#[test]
fn rollouts_run_the_loop_on_test_terrains_and_report_them() {
    use scoop_eval::rollouts::{run, write_reports, Contender, FigureTrials, RolloutOptions};
    let out = std::env::temp_dir().join(format!("scoop_rollouts_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    // The test split as `scoop dataset generate --splits test` draws it (5
    // scoops a terrain: B is their smallest here), so the terrains are the
    // protocol's whatever data/ holds.
    let data = out.join("data");
    common::test_split(&data, 5, false);
    let mut options = RolloutOptions {
        data,
        models: out.join("no-models"),
        config_dir: root().join("config"),
        platform: root().join("config/platforms/uiuc_ur5e.yaml"),
        contenders: vec![Contender::VolMax, Contender::Random],
        seeds: vec![0, 1],
        budget: 2,
        acquisition: scoop_eval::experiments::Acquisition::PAPER,
        terrains: scoop_eval::rollouts::TerrainSource::TestSplit { limit: Some(1) },
        progress: false,
        // Vol-Max's trial drawn, on the first terrain.
        figures: FigureTrials {
            contenders: vec![Contender::VolMax],
            terrains: vec!["*".into()],
            attempts: None,
        },
        avoid_stopped_ground: None,
    };
    let rollouts = run(&options).unwrap();
    let rows = &rollouts.rows;
    let runs: Vec<(String, u64)> = rows.iter().map(|r| (r.contender.clone(), r.seed)).collect();
    assert_eq!(
        runs,
        vec![
            ("volmax".into(), 0),
            ("random".into(), 0),
            ("random".into(), 1)
        ]
    );
    for r in rows {
        assert!(r.attempts >= 1 && r.attempts <= 2, "{r:?}");
        assert_eq!(r.volumes_cm3.len() as u32, r.attempts);
        // A success is the last attempt's.
        let last = r.volumes_cm3.last().unwrap();
        assert!(!r.success || *last >= r.threshold_cm3, "{r:?}");
        assert!(r.threshold_cm3.is_finite() && r.terrain == rows[0].terrain);
    }
    let md = write_reports(&rollouts, 2, &out).unwrap();
    assert!(md.contains("| volmax |"), "{md}");
    for f in ["rollouts.md", "rollouts.csv", "rollouts.png"] {
        assert!(out.join(f).exists(), "{f}");
    }
    // The drawn trial: a figure file and a caption row per attempt.
    assert_eq!(rollouts.figures.len(), 1);
    let trial = format!("rollout-volmax-seed0-{}", rows[0].terrain);
    assert_eq!(rollouts.figures[0].episode_id, trial);
    assert!(out.join(format!("rollout_trials/{trial}.png")).exists());
    let section = md
        .split("## Example trials")
        .nth(1)
        .expect("the trials' section");
    let caption_rows = section
        .lines()
        .filter(|l| l.starts_with("| ") && !l.starts_with("| attempt"))
        .count();
    assert_eq!(caption_rows as u32, rows[0].attempts, "{section}");
    let f = &rollouts.figures[0].figure;
    assert_eq!(f.rgb.len(), f.width * f.height * 3);
    options.contenders = vec![Contender::Model(scoop_model::Method::Sl)];
    let e = run(&options).err().expect("no checkpoint").to_string();
    assert!(e.contains("no checkpoint of sl seed 0"), "{e}");
    std::fs::remove_dir_all(&out).unwrap();
}

/// `scoop eval owlat`'s path: terrains drawn from a recipe at terrain
/// seeds, with no B, so every episode spends its whole budget; the report
/// counts every scoop.
#[test]
fn owlat_terrains_from_a_recipe_spend_every_attempt_and_are_reported() {
    use scoop_eval::rollouts::{run, Contender, FigureTrials, RolloutOptions, TerrainSource};
    let out = std::env::temp_dir().join(format!("scoop_owlat_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let options = RolloutOptions {
        data: out.join("no-data"),
        models: out.join("no-models"),
        config_dir: root().join("config"),
        platform: root().join("config/platforms/owlat_wam.yaml"),
        contenders: vec![Contender::VolMax, Contender::Random],
        seeds: vec![0],
        budget: 2,
        acquisition: scoop_eval::experiments::Acquisition::PAPER,
        terrains: TerrainSource::Recipe {
            recipe: "owlat".into(),
            seeds: vec![3],
        },
        progress: false,
        figures: FigureTrials {
            contenders: vec![Contender::Random],
            terrains: vec!["owlat_seed3".into()],
            attempts: Some(1),
        },
        avoid_stopped_ground: None,
    };
    let rollouts = run(&options).unwrap();
    assert_eq!(rollouts.rows.len(), 2);
    for r in &rollouts.rows {
        assert_eq!(r.terrain, "owlat_seed3");
        assert!(!r.success && r.threshold_cm3.is_infinite(), "{r:?}");
        assert_eq!(r.volumes_cm3.len(), 2, "{r:?}");
        assert_eq!(r.statuses.len(), 2, "{r:?}");
    }
    let md = scoop_eval::owlat::write_reports(&rollouts, 2, &out).unwrap();
    assert!(
        md.contains("| volmax | 1 |") && md.contains("| random | 1 |"),
        "{md}"
    );
    let csv = std::fs::read_to_string(out.join("owlat.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 4, "{csv}");
    // Each scoop's action beside its outcome: the depths chosen off the
    // training terrains.
    let attempts = std::fs::read_to_string(out.join("owlat_attempts.csv")).unwrap();
    assert_eq!(attempts.lines().count(), 1 + 4, "{attempts}");
    assert!(
        attempts.starts_with("method,seed,terrain,attempt,grid_index,x_m,y_m,yaw_rad,depth_m"),
        "{attempts}"
    );
    // The figure keeps only the first attempt.
    assert_eq!(rollouts.figures.len(), 1);
    assert!(out
        .join("rollout_trials/rollout-random-seed0-owlat_seed3.png")
        .exists());
    std::fs::remove_dir_all(&out).unwrap();
}
