//! The simulated world in process: the shipped parameters, terrain
//! choices, resets, and the camera frames against the dataset's.

use std::path::{Path, PathBuf};

use scoop_dataset::protocol::terrains;
use scoop_dataset::{SimAssets, Split};
use scoop_sim::noise::rng;
use scoop_sim::render::{render, Camera};
use scoop_sim_node::{SimNodeParams, SimWorld, TerrainChoice, WorldError};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn assets() -> SimAssets {
    SimAssets::load(&root().join("config")).unwrap()
}

#[test]
fn the_shipped_parameters_name_an_out_of_distribution_test_terrain() {
    let params =
        SimNodeParams::load(&root().join("config/sim_node.yaml"), "/sim/simulator").unwrap();
    let world = SimWorld::new(assets(), &params.terrain.choice().unwrap()).unwrap();
    assert_eq!(world.terrain_name(), params.terrain.name);
    assert_eq!(params.terrain.split, "test");
}

#[test]
fn the_first_frame_on_a_dataset_terrain_is_the_datasets_initial_frame() {
    let a = assets();
    let spec = terrains(Split::Test, &a.library, 0).remove(3);
    let choice = TerrainChoice::Dataset {
        split: Split::Test,
        name: spec.name.clone(),
        dataset_seed: 0,
    };
    let mut world = SimWorld::new(a.clone(), &choice).unwrap();
    // As scoop_dataset::generate::collect_terrain draws them.
    let terrain = a.build(&spec).unwrap();
    let camera = Camera::from_config(&a.sim.camera, &mut rng(spec.seed, 2));
    let frame = render(
        &terrain,
        &a.library,
        &camera,
        &a.sim,
        &mut rng(spec.seed, 3),
    );
    assert_eq!(world.camera(), &camera);
    // Bit for bit (NaN marks dropouts, and NaN != NaN).
    let bits = |f: &scoop_core::RgbdFrame| f.depth.iter().map(|d| d.to_bits()).collect::<Vec<_>>();
    let first = world.capture();
    assert!(
        first.rgb == frame.rgb && bits(&first) == bits(&frame),
        "first frame differs"
    );
    // Later frames carry fresh noise.
    assert!(
        bits(&world.capture()) != bits(&frame),
        "second frame repeats the noise"
    );
}

#[test]
fn bad_terrain_choices_are_refused_and_the_world_keeps_its_terrain() {
    let a = assets();
    let names: Vec<String> = terrains(Split::Test, &a.library, 0)
        .into_iter()
        .map(|s| s.name)
        .collect();
    let mut world = SimWorld::new(
        a,
        &TerrainChoice::Dataset {
            split: Split::Test,
            name: names[0].clone(),
            dataset_seed: 0,
        },
    )
    .unwrap();
    let unknown_material = TerrainChoice::Recipe {
        recipe: "single".into(),
        materials: vec!["moon_dust".into()],
        seed: 1,
    };
    let err = world.reset(&unknown_material).unwrap_err().to_string();
    assert!(err.contains("moon_dust"), "{err}");
    let err = world
        .reset(&TerrainChoice::Dataset {
            split: Split::Test,
            name: "no_such_terrain".into(),
            dataset_seed: 0,
        })
        .unwrap_err();
    assert!(matches!(err, WorldError::UnknownTerrain { .. }));
    assert!(
        err.to_string().contains(&names[1]),
        "lists the split's terrains: {err}"
    );
    let err = world
        .reset(&TerrainChoice::Recipe {
            recipe: "../sim".into(),
            materials: vec![],
            seed: 1,
        })
        .unwrap_err();
    assert!(err.to_string().contains("not a recipe name"), "{err}");
    assert!(TerrainChoice::from_fields("moon", "", 0, "", &[], 0).is_err());
    assert_eq!(
        world.terrain_name(),
        names[0],
        "a refused reset keeps the terrain"
    );

    // A good reset takes the recipe's terrain.
    world
        .reset(&TerrainChoice::Recipe {
            recipe: "single".into(),
            materials: vec!["sand".into()],
            seed: 7,
        })
        .unwrap();
    assert_eq!(world.terrain_name(), "single_sand");
}

#[test]
fn bad_parameters_name_the_field_and_value() {
    let text = std::fs::read_to_string(root().join("config/sim_node.yaml")).unwrap();
    let dir = std::env::temp_dir().join(format!("sim_node_params_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for (from, to, expect) in [
        (
            "camera_rate_hz: 10.0",
            "camera_rate_hz: 0.0",
            "camera_rate_hz",
        ),
        ("depth_encoding: 16UC1", "depth_encoding: 8UC1", "8UC1"),
        (
            "real_time_factor: 1.0",
            "real_time_factor: -2.0",
            "real_time_factor",
        ),
        (
            "speed_tolerance: 2.0",
            "speed_tolerance: 0.5",
            "arm.speed_tolerance",
        ),
        (
            "rigid_stiffness: 5000.0",
            "rigid_stiffness: 5.0",
            "arm.contact.rigid_stiffness",
        ),
        (
            "default_stiffness: hard",
            "default_stiffness: medium",
            "medium",
        ),
    ] {
        assert!(text.contains(from));
        let path = dir.join("p.yaml");
        std::fs::write(&path, text.replace(from, to)).unwrap();
        let err = SimNodeParams::load(&path, "/sim/simulator")
            .unwrap_err()
            .to_string();
        assert!(err.contains(expect) && err.contains("p.yaml"), "{err}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
