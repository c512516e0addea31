//! Terrain generation and relaxation.

use scoop_sim::config::SimConfig;
use scoop_sim::material::MaterialLibrary;
use scoop_sim::noise::rng;
use scoop_sim::recipe::{build_terrain, TerrainRecipe};
use scoop_sim::relax::relax_region;
use scoop_sim::terrain::Terrain;

fn setup() -> (MaterialLibrary, SimConfig) {
    (
        MaterialLibrary::load(&scoop_sim::config_path("materials.yaml")).unwrap(),
        SimConfig::shipped().unwrap(),
    )
}

fn max_excess_slope(
    t: &Terrain,
    lib: &MaterialLibrary,
    (i0, j0, i1, j1): (usize, usize, usize, usize),
) -> f32 {
    let mut worst = f32::MIN;
    for j in j0..j1 - 1 {
        for i in i0..i1 - 1 {
            let Some(m) = t.top_material(i, j) else {
                continue;
            };
            if lib.get(m).is_rigid() {
                continue;
            }
            let tan = t.materials[m as usize].repose_deg.to_radians().tan() as f32;
            let h = t.surface(i, j);
            for (a, b) in [
                (i + 1, j),
                (i, j + 1),
                (i.wrapping_sub(1), j),
                (i, j.wrapping_sub(1)),
            ] {
                if a >= t.nx || b >= t.ny {
                    continue;
                }
                // Downhill from this cell, where its top material governs.
                let slope = (h - t.surface(a, b)) / t.cell as f32;
                worst = worst.max(slope - tan);
            }
        }
    }
    worst
}

#[test]
fn every_shipped_recipe_builds_deterministically() {
    let (lib, cfg) = setup();
    let cases: Vec<(&str, Vec<&str>)> = vec![
        ("single", vec!["sand"]),
        ("mixture", vec!["corn", "gravel", "mulch"]),
        ("partition", vec!["pebbles", "slates"]),
        ("layers", vec!["packing_peanuts", "slates"]),
        ("rock_field", vec!["sand"]),
        ("cardboard_sheet", vec![]),
        ("owlat", vec![]),
    ];
    for (name, materials) in cases {
        let mut recipe = TerrainRecipe::shipped(name).unwrap();
        if !materials.is_empty() {
            recipe = recipe.with_materials(&materials);
        }
        let a = build_terrain(&recipe, &lib, &cfg, 42).unwrap();
        let b = build_terrain(&recipe, &lib, &cfg, 42).unwrap();
        let c = build_terrain(&recipe, &lib, &cfg, 43).unwrap();
        let heights = |t: &Terrain| {
            (0..t.ny)
                .flat_map(|j| (0..t.nx).map(move |i| (i, j)))
                .map(|(i, j)| t.surface(i, j))
                .collect::<Vec<_>>()
        };
        assert_eq!(heights(&a), heights(&b), "{name}: same seed, same terrain");
        assert_ne!(
            heights(&a),
            heights(&c),
            "{name}: other seed, other terrain"
        );
        let max = heights(&a).into_iter().fold(0.0f32, f32::max);
        assert!(
            max <= cfg.tray.wall_height as f32,
            "{name}: max elevation {max}"
        );
    }
}

#[test]
fn layers_hide_the_lower_material() {
    let (lib, cfg) = setup();
    let recipe = TerrainRecipe::shipped("layers")
        .unwrap()
        .with_materials(&["bedding", "gravel"]);
    let t = build_terrain(&recipe, &lib, &cfg, 5).unwrap();
    let (bedding, gravel) = (lib.id("bedding").unwrap(), lib.id("gravel").unwrap());
    let mut tops = [0usize; 2];
    for j in 0..t.ny {
        for i in 0..t.nx {
            match t.top_material(i, j) {
                Some(m) if m == bedding => tops[0] += 1,
                Some(m) if m == gravel => tops[1] += 1,
                _ => {}
            }
        }
    }
    assert!(
        tops[1] * 100 < tops[0],
        "gravel visible on {} of {} cells",
        tops[1],
        tops[0] + tops[1]
    );
    let v = t.material_volumes(&lib);
    assert!(
        v[gravel as usize] > v[bedding as usize],
        "the lower layer holds most of the fill"
    );
}

#[test]
fn slopes_relax_to_the_angle_of_repose_and_conserve_volume() {
    let (lib, cfg) = setup();
    let recipe = TerrainRecipe::shipped("single")
        .unwrap()
        .with_materials(&["corn"]);
    let mut t = build_terrain(&recipe, &lib, &cfg, 9).unwrap();
    let corn = lib.id("corn").unwrap();
    // Pile a steep column (far above corn's 24 deg) in the middle.
    for j in 140..160 {
        for i in 215..235 {
            t.deposit(i, j, corn, 0.06);
        }
    }
    let before = t.material_volumes(&lib);
    let window = (150, 80, 300, 220);
    assert!(max_excess_slope(&t, &lib, window) > 1.0);
    let mut r = rng(1, 1);
    for _ in 0..30 {
        relax_region(&mut t, &lib, window, 40, &mut r);
    }
    let after = t.material_volumes(&lib);
    for (b, a) in before.iter().zip(&after) {
        assert!(
            (b - a).abs() <= 1e-9 + 1e-6 * b,
            "volume changed: {b} -> {a}"
        );
    }
    let excess = max_excess_slope(&t, &lib, (170, 100, 280, 200));
    assert!(excess < 0.15, "slope still exceeds tan(repose) by {excess}");
}
