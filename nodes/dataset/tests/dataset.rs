//! Dataset generation end to end on a small scale: determinism, the
//! on-disk format, and that test patches come from the initial image.

use std::path::PathBuf;

use nalgebra::{Isometry3, Matrix4, Rotation3, Translation3, UnitQuaternion};
use scoop_core::{CameraIntrinsics, RgbdFrame};
use scoop_dataset::{generate, Dataset, GenerateOptions, SimAssets, Split};
use scoop_perception::{crop_patches, TrayHeightmap};

fn assets() -> SimAssets {
    SimAssets::load(&PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../config")).unwrap()
}

/// Terrain `t`'s height map from its stored initial frame.
fn stored_map(a: &SimAssets, split: &scoop_dataset::SplitData, t: usize) -> TrayHeightmap {
    let (w, h) = split.frame_size;
    let k = split.camera_k[t];
    let frame = RgbdFrame {
        intrinsics: CameraIntrinsics {
            width: w as u32,
            height: h as u32,
            fx: k[0],
            fy: k[1],
            cx: k[2],
            cy: k[3],
        },
        rgb: split.frame_rgb[t * w * h * 3..(t + 1) * w * h * 3].to_vec(),
        depth: split.frame_depth[t * w * h..(t + 1) * w * h].to_vec(),
    };
    let m = Matrix4::from_row_slice(&split.tray_from_camera[t]);
    let rot = Rotation3::from_matrix_unchecked(m.fixed_slice::<3, 3>(0, 0).into_owned());
    let pose = Isometry3::from_parts(
        Translation3::new(m[(0, 3)], m[(1, 3)], m[(2, 3)]),
        UnitQuaternion::from_rotation_matrix(&rot),
    );
    TrayHeightmap::from_rgbd(&frame, &pose, &a.perception.heightmap)
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("scoop_ds_{}_{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn small(out: PathBuf, seed: u64) -> GenerateOptions {
    GenerateOptions {
        out,
        seed,
        splits: vec![Split::Test, Split::Owlat],
        scoops_per_terrain: 3,
        fresh_train_terrain: false,
        train_sampling: Default::default(),
        planned_by: None,
        progress: false,
    }
}

#[test]
fn same_seed_gives_byte_identical_datasets() {
    let a = assets();
    let (d1, d2, d3) = (tmp("a"), tmp("b"), tmp("c"));
    generate(&a, &small(d1.clone(), 5)).unwrap();
    generate(&a, &small(d2.clone(), 5)).unwrap();
    generate(&a, &small(d3.clone(), 6)).unwrap();
    for f in ["manifest.json", "test.safetensors", "owlat.safetensors"] {
        let (x, y) = (
            std::fs::read(d1.join(f)).unwrap(),
            std::fs::read(d2.join(f)).unwrap(),
        );
        assert!(x == y, "{f} differs between two runs with the same seed");
    }
    assert_ne!(
        std::fs::read(d1.join("test.safetensors")).unwrap(),
        std::fs::read(d3.join("test.safetensors")).unwrap()
    );
    for d in [d1, d2, d3] {
        std::fs::remove_dir_all(d).unwrap();
    }
}

#[test]
fn format_round_trips_and_test_patches_come_from_the_initial_frame() {
    let a = assets();
    let dir = tmp("fmt");
    let manifest = generate(&a, &small(dir.clone(), 1)).unwrap();
    let ds = Dataset::open(&dir).unwrap();
    assert_eq!(ds.manifest, manifest);
    assert_eq!(ds.manifest.splits["test"].terrains.len(), 16);
    assert!(ds.manifest.splits["test"].fresh_terrain_per_scoop);
    let test = ds.split(Split::Test).unwrap();
    assert_eq!(test.len(), 48);
    let g = ds.manifest.patch;
    assert_eq!(test.patch_rgb.len(), 48 * g.rows * g.cols * 3);
    assert_eq!(test.camera_k.len(), 16);
    assert!(test.volume_cm3.iter().all(|v| v.is_finite() && *v >= 0.0));
    assert!(test
        .actions
        .iter()
        .all(|a| (0.03..=0.08).contains(&a[3]) && (a[4] == 0.0 || a[4] == 1.0)));

    // Re-crop scoop 4's patch from its terrain's stored initial frame.
    let i = 4;
    let map = stored_map(&a, &test, test.terrain[i] as usize);
    let act = test.actions[i];
    let p = crop_patches(&map, &[(act[0] as f64, act[1] as f64, act[2] as f64)], &g);
    let px = g.rows * g.cols;
    assert_eq!(p.rgb, test.patch_rgb[i * px * 3..(i + 1) * px * 3]);
    let max_err = p
        .depth
        .iter()
        .zip(&test.patch_depth[i * px..(i + 1) * px])
        .map(|(x, y)| (x - y).abs())
        .fold(0.0f32, f32::max);
    assert!(max_err < 1e-5, "patch depth differs by {max_err}");
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn the_fresh_train_terrain_ablation_scoops_every_training_scoop_from_the_initial_terrain() {
    let a = assets();
    let (evolving, fresh) = (tmp("train_evolving"), tmp("train_fresh"));
    let options = |out: PathBuf, fresh_train_terrain: bool| GenerateOptions {
        splits: vec![Split::Train],
        scoops_per_terrain: 2,
        fresh_train_terrain,
        ..small(out, 4)
    };
    generate(&a, &options(evolving.clone(), false)).unwrap();
    generate(&a, &options(fresh.clone(), true)).unwrap();
    let (e, f) = (
        Dataset::open(&evolving).unwrap(),
        Dataset::open(&fresh).unwrap(),
    );
    assert!(!e.manifest.splits["train"].fresh_terrain_per_scoop);
    assert!(f.manifest.splits["train"].fresh_terrain_per_scoop);
    let (e, f) = (
        e.split(Split::Train).unwrap(),
        f.split(Split::Train).unwrap(),
    );
    assert_eq!(e.actions, f.actions, "the same actions are drawn");
    let px = 3 * a.perception.patch.rows * a.perception.patch.cols;
    let patch = |d: &scoop_dataset::SplitData, i: usize| d.patch_rgb[i * px..(i + 1) * px].to_vec();
    // A terrain's first scoop sees the initial terrain either way; its
    // second one sees it again only in the ablation (the evolving
    // protocol renders the terrain anew after the first scoop).
    let terrains = e.len() / 2;
    for t in 0..terrains {
        assert_eq!(
            patch(&e, 2 * t),
            patch(&f, 2 * t),
            "terrain {t}, first scoop"
        );
        assert_eq!(e.volume_cm3[2 * t], f.volume_cm3[2 * t]);
    }
    let differ = (0..terrains)
        .filter(|t| patch(&e, 2 * t + 1) != patch(&f, 2 * t + 1))
        .count();
    assert!(
        differ > terrains / 2,
        "second scoops differ on {differ} of {terrains} terrains"
    );
    for d in [evolving, fresh] {
        std::fs::remove_dir_all(d).unwrap();
    }
}

/// The grouped-sampling ablation: each group's scoops share the first's
/// drag direction and start within the spread of it (depth and stiffness
/// their own), the groups are drawn apart, and the manifest says so; the
/// default draws every scoop on its own, as before.
#[test]
fn grouped_training_scoops_sweep_the_same_ground_and_the_manifest_records_it() {
    let a = assets();
    let (independent, grouped) = (tmp("train_independent"), tmp("train_grouped"));
    let spread = 0.02;
    let options = |out: PathBuf, train_sampling| GenerateOptions {
        splits: vec![Split::Train, Split::Owlat],
        scoops_per_terrain: 8,
        fresh_train_terrain: true,
        train_sampling,
        ..small(out, 4)
    };
    let sampling = scoop_dataset::ScoopSampling::grouped(4, spread).unwrap();
    generate(&a, &options(independent.clone(), Default::default())).unwrap();
    generate(&a, &options(grouped.clone(), sampling)).unwrap();
    let (i, g) = (
        Dataset::open(&independent).unwrap(),
        Dataset::open(&grouped).unwrap(),
    );
    assert_eq!(i.manifest.splits["train"].sampling.group, 1);
    assert_eq!(g.manifest.splits["train"].sampling, sampling);
    assert_eq!(
        g.manifest.splits["owlat"].sampling.group, 1,
        "only the training split is grouped"
    );
    let (ia, ga) = (
        &i.split(Split::Train).unwrap().actions,
        &g.split(Split::Train).unwrap().actions,
    );
    assert_eq!(ga.len(), ia.len());
    assert_eq!(ga[0], ia[0], "a terrain's first scoop is drawn as before");
    let (mut depths_differ, mut firsts_apart) = (0, 0);
    for (k, group) in ga.chunks(4).enumerate() {
        let first = group[0];
        for s in &group[1..] {
            assert_eq!(s[2], first[2], "group {k}: one drag direction");
            let (dx, dy) = ((s[0] - first[0]).abs(), (s[1] - first[1]).abs());
            assert!(
                dx <= spread as f32 + 1e-6 && dy <= spread as f32 + 1e-6,
                "group {k}: start {dx} / {dy} m from the first's"
            );
            depths_differ += usize::from(s[3] != first[3]);
        }
        if k % 2 == 1 {
            let other = ga[4 * (k - 1)];
            firsts_apart += usize::from(((first[0] - other[0]).hypot(first[1] - other[1])) > 0.05);
        }
    }
    let groups = ga.len() / 4;
    assert_eq!(depths_differ, 3 * groups, "depths are drawn per scoop");
    assert!(
        firsts_apart > groups / 4,
        "{firsts_apart} of {} pairs of groups apart",
        groups / 2
    );
    assert!(scoop_dataset::ScoopSampling::grouped(0, spread).is_err());
    let e = scoop_dataset::ScoopSampling::grouped(4, 0.5).unwrap_err();
    assert!(e.to_string().contains("0.5"), "{e}");
    for d in [independent, grouped] {
        std::fs::remove_dir_all(d).unwrap();
    }
}

#[test]
fn a_wrong_version_is_refused_with_a_clear_error() {
    let a = assets();
    let dir = tmp("ver");
    generate(
        &a,
        &GenerateOptions {
            splits: vec![Split::Owlat],
            scoops_per_terrain: 1,
            ..small(dir.clone(), 2)
        },
    )
    .unwrap();
    let path = dir.join("manifest.json");
    let text = std::fs::read_to_string(&path)
        .unwrap()
        .replace("\"version\": 1", "\"version\": 99");
    std::fs::write(&path, text).unwrap();
    let err = Dataset::open(&dir).unwrap_err().to_string();
    assert!(
        err.contains("version 99") && err.contains("manifest.json"),
        "{err}"
    );
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn python_reads_the_dataset_with_numpy_and_safetensors() {
    let a = assets();
    let dir = tmp("py");
    generate(
        &a,
        &GenerateOptions {
            splits: vec![Split::Owlat],
            scoops_per_terrain: 4,
            ..small(dir.clone(), 3)
        },
    )
    .unwrap();
    let python = std::env::var_os("SCOOP_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            PathBuf::from(std::env::var("HOME").unwrap()).join(".cache/scoop/venv/bin/python")
        });
    let script =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tests/peers/read_dataset.py");
    let out = std::process::Command::new(&python)
        .arg(&script)
        .arg(&dir)
        .output()
        .expect("python runs (scripts/setup.sh installs it)");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let got: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let owlat = Dataset::open(&dir).unwrap().split(Split::Owlat).unwrap();
    assert_eq!(got["format"], "kcmd-scoop-dataset");
    assert_eq!(got["splits"]["owlat"]["n"], 4);
    assert_eq!(
        got["splits"]["owlat"]["patch_shape"],
        serde_json::json!([32, 32])
    );
    assert_eq!(
        got["splits"]["owlat"]["frame_shape"],
        serde_json::json!([480, 640, 3])
    );
    let sum: f64 = owlat.volume_cm3.iter().map(|v| *v as f64).sum();
    assert!((got["splits"]["owlat"]["volume_sum"].as_f64().unwrap() - sum).abs() < 1e-3);
    assert_eq!(
        got["splits"]["owlat"]["first_action"][3].as_f64().unwrap() as f32,
        owlat.actions[0][3]
    );
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn a_region_render_gives_the_same_patch_as_the_full_frame() {
    use scoop_sim::noise::rng;
    use scoop_sim::render::{render, render_region, Camera};
    let a = assets();
    let specs = scoop_dataset::protocol::terrains(Split::Train, &a.library, 0);
    for (n, spec) in [&specs[3], &specs[20], &specs[45]].into_iter().enumerate() {
        let terrain = a.build(spec).unwrap();
        let camera = Camera::from_config(&a.sim.camera, &mut rng(spec.seed, 2));
        let full = render(&terrain, &a.library, &camera, &a.sim, &mut rng(9, 3));
        let mut r = rng(n as u64, 4);
        for _ in 0..6 {
            let action = scoop_dataset::generate::random_action(&a, &mut r);
            let window = scoop_dataset::generate::patch_window(&a, &action);
            let part = render_region(
                &terrain,
                &a.library,
                &camera,
                &a.sim,
                Some(window),
                &mut rng(9, 3),
            );
            let hm = &a.perception.heightmap;
            let map_full = TrayHeightmap::from_rgbd(&full, &camera.tray_from_camera, hm);
            let map_part =
                TrayHeightmap::from_rgbd_window(&part, &camera.tray_from_camera, hm, window);
            let pose = [(action.x, action.y, action.yaw)];
            let (p, q) = (
                crop_patches(&map_full, &pose, &a.perception.patch),
                crop_patches(&map_part, &pose, &a.perception.patch),
            );
            let rgb_diff = p.rgb.iter().zip(&q.rgb).filter(|(x, y)| x != y).count();
            let depth_err = p
                .depth
                .iter()
                .zip(&q.depth)
                .map(|(x, y)| (x - y).abs())
                .fold(0.0f32, f32::max);
            assert!(
                rgb_diff == 0 && depth_err < 1e-5,
                "{}: {rgb_diff} colour values differ, depth by {depth_err}",
                spec.name
            );
        }
    }
}

/// A planned collection keeps only scoops the arm's planner accepts from
/// the observation they were cropped from, draws the refused ones again
/// and says so in the manifest; the same draws without a planner include
/// scoops the planner refuses (blade paths below the tray floor where the
/// fill is thin).
#[test]
fn a_planned_collection_holds_only_scoops_the_arm_can_plan() {
    let a = assets();
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let platforms = scoop_dataset::SplitPlatforms::new(&root.join("config"), &root).unwrap();
    let lab = platforms.load(Split::Test).unwrap();
    let (planned, plain) = (tmp("planned"), tmp("unplanned"));
    let options = |out: PathBuf, planned_by| GenerateOptions {
        splits: vec![Split::Test],
        scoops_per_terrain: 6,
        planned_by,
        ..small(out, 5)
    };
    generate(&a, &options(planned.clone(), Some(platforms.clone()))).unwrap();
    generate(&a, &options(plain.clone(), None)).unwrap();
    let refused = |dir: &PathBuf| {
        let ds = Dataset::open(dir).unwrap();
        let test = ds.split(Split::Test).unwrap();
        let mut refused = 0;
        for i in 0..test.len() {
            let map = stored_map(&a, &test, test.terrain[i] as usize);
            let action = test.action(i).unwrap();
            if scoop_dataset::generate::plan_check(&lab, &a, &map, &action).is_err() {
                refused += 1;
            }
        }
        (
            ds.manifest.splits["test"].planned_by.clone(),
            refused,
            test.len(),
        )
    };
    let (record, refused_planned, n) = refused(&planned);
    assert_eq!(n, 16 * 6);
    assert_eq!(
        refused_planned, 0,
        "a planned collection holds a refused scoop"
    );
    let record = record.expect("the manifest names the planner");
    assert_eq!(record.platform, lab.config.name);
    let (none, refused_plain, _) = refused(&plain);
    assert!(none.is_none());
    assert!(
        refused_plain > 0,
        "no draw of the plain collection is refused"
    );
    let redrawn: usize = record.refused_draws.values().sum();
    assert!(redrawn > 0, "{record:?}");
    assert!(
        record.refused_draws.contains_key("scoop_below_floor"),
        "{record:?}"
    );
    for d in [planned, plain] {
        std::fs::remove_dir_all(d).unwrap();
    }
}
