//! `scoop bench sim`: throughput of the simulator's parts and the wall time
//! of generating the full dataset, as a Markdown report. Long-running work
//! belongs here, not in timed tests.

use std::fmt::Write as _;
use std::time::Instant;

use indicatif::ProgressBar;
use rand::Rng;

use scoop_core::{scoop_tool_path, ActionGrid};
use scoop_perception::{crop_patches, TrayHeightmap};
use scoop_sim::noise::rng;
use scoop_sim::render::{render, Camera};
use scoop_sim::scoop::ScoopExecutor;

use crate::generate::{
    collect_terrain, generate, random_action, GenerateError, GenerateOptions, SimAssets,
};
use crate::protocol::{terrains, Split};

fn timed<T>(f: impl FnOnce() -> T) -> (T, f64) {
    let t = Instant::now();
    let v = f();
    (v, t.elapsed().as_secs_f64())
}

/// Runs the benchmark; `quick` skips the full dataset.
pub fn run(assets: &SimAssets, quick: bool) -> Result<String, GenerateError> {
    let mut md = String::new();
    let threads = rayon::current_num_threads();
    let _ = writeln!(md, "# Simulator benchmark\n\nMachine: {threads} threads available. Release build. One core unless stated.\n");
    let _ = writeln!(md, "| what | rate | per item |\n|---|---|---|");
    let specs = terrains(Split::Train, &assets.library, 0);
    let spec = &specs[8]; // a partition terrain

    let (terrain, t_build) = timed(|| assets.build(spec));
    let terrain = terrain?;
    let _ = writeln!(
        md,
        "| terrain build (relaxed) | {:.1} /s | {:.1} ms |",
        1.0 / t_build,
        t_build * 1e3
    );

    // Physics only: scoops on fresh copies of one terrain.
    let executor = ScoopExecutor::new(&assets.sim, &assets.library);
    let mut r = rng(1, 1);
    let n = 200;
    let mut total = 0.0;
    let mut work = terrain.clone();
    for k in 0..n {
        let action = random_action(assets, &mut r);
        let path = scoop_tool_path(
            &action,
            work.surface_at(action.x, action.y),
            &assets.scoop.trajectory,
        );
        let (outcome, dt) = timed(|| executor.execute(&mut work, &path, &action.gains, &mut r));
        total += dt;
        if k % 10 == 9 {
            work = terrain.clone();
        }
        let _ = outcome;
    }
    let _ = writeln!(
        md,
        "| scoop physics | {:.0} scoops/s | {:.2} ms |",
        n as f64 / total,
        total / n as f64 * 1e3
    );

    let camera = Camera::from_config(&assets.sim.camera, &mut rng(1, 2));
    let frames = 30;
    let (_, t_render) = timed(|| {
        for k in 0..frames {
            std::hint::black_box(render(
                &terrain,
                &assets.library,
                &camera,
                &assets.sim,
                &mut rng(k, 3),
            ));
        }
    });
    let _ = writeln!(
        md,
        "| RGB-D frame 640x480 with noise | {:.1} frames/s | {:.1} ms |",
        frames as f64 / t_render,
        t_render / frames as f64 * 1e3
    );

    let frame = render(
        &terrain,
        &assets.library,
        &camera,
        &assets.sim,
        &mut rng(9, 3),
    );
    let (map, t_map) = timed(|| {
        TrayHeightmap::from_rgbd(
            &frame,
            &camera.tray_from_camera,
            &assets.perception.heightmap,
        )
    });
    let _ = writeln!(
        md,
        "| height map from RGB-D | {:.0} /s | {:.1} ms |",
        1.0 / t_map,
        t_map * 1e3
    );
    let grid = ActionGrid::new(&assets.scoop.action_grid, &assets.scoop.stiffness)
        .map_err(GenerateError::Config)?;
    let poses: Vec<(f64, f64, f64)> = (0..grid.patch_count())
        .filter_map(|p| grid.patch_pose(p))
        .collect();
    let reps = 10;
    let (_, t_crop) = timed(|| {
        for _ in 0..reps {
            std::hint::black_box(crop_patches(&map, &poses, &assets.perception.patch));
        }
    });
    let _ = writeln!(
        md,
        "| crop all {} grid patches ({}x{}) | {:.0} batches/s | {:.1} ms |",
        poses.len(),
        assets.perception.patch.rows,
        assets.perception.patch.cols,
        reps as f64 / t_crop,
        t_crop / reps as f64 * 1e3
    );

    // One terrain of each collection mode, for the per-scoop cost with observations.
    let (_, t_train) =
        timed(|| collect_terrain(assets, spec, Split::Train, 20, &ProgressBar::hidden()));
    let test_specs = terrains(Split::Test, &assets.library, 0);
    let (_, t_test) = timed(|| {
        collect_terrain(
            assets,
            &test_specs[5],
            Split::Test,
            20,
            &ProgressBar::hidden(),
        )
    });
    let _ = writeln!(md, "| training scoop incl. render + crop + measure (20 on a new terrain) | {:.0} scoops/s | {:.1} ms |", 20.0 / t_train, t_train / 20.0 * 1e3);
    let _ = writeln!(
        md,
        "| test scoop on a fresh copy (20 on a new terrain) | {:.0} scoops/s | {:.1} ms |",
        20.0 / t_test,
        t_test / 20.0 * 1e3
    );

    if !quick {
        let out = std::env::temp_dir().join(format!("scoop_bench_{}", rng(0, 0).random::<u32>()));
        let options = GenerateOptions {
            out: out.clone(),
            seed: 0,
            splits: Split::ALL.to_vec(),
            scoops_per_terrain: 100,
            fresh_train_terrain: false,
            train_sampling: Default::default(),
            planned_by: None,
            progress: false,
        };
        let (manifest, t_full) = timed(|| generate(assets, &options));
        let manifest = manifest?;
        let scoops: usize = manifest.splits.values().map(|s| s.scoops).sum();
        let _ = writeln!(md, "\nFull dataset (train + test + OWLAT, {scoops} scoops with patches and frames) on {threads} threads: **{t_full:.1} s**.");
        let _ = std::fs::remove_dir_all(&out);
    }
    Ok(md)
}
