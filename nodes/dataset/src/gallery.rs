//! `scoop sim gallery`: PNGs of rendered colour and depth for a sample
//! terrain of every composition, before and after a few scoops, so a person
//! can look at what the simulator makes.

use std::path::{Path, PathBuf};

use image::{Rgb, RgbImage};

use scoop_core::{scoop_tool_path, Action, Stiffness};
use scoop_sim::noise::rng;
use scoop_sim::recipe::Composition;
use scoop_sim::render::{render, Camera};
use scoop_sim::scoop::ScoopExecutor;

use crate::generate::{GenerateError, SimAssets};
use crate::protocol::TerrainSpec;

/// Depth as a colour ramp (near = warm, far = cool), invalid pixels black.
pub fn depth_to_image(depth: &[f32], width: u32, height: u32) -> RgbImage {
    let valid: Vec<f32> = depth.iter().copied().filter(|d| d.is_finite()).collect();
    let (lo, hi) = valid
        .iter()
        .fold((f32::MAX, f32::MIN), |(a, b), d| (a.min(*d), b.max(*d)));
    let span = (hi - lo).max(1e-6);
    RgbImage::from_fn(width, height, |u, v| {
        let d = depth[(v * width + u) as usize];
        if !d.is_finite() {
            return Rgb([0, 0, 0]);
        }
        let t = 1.0 - (d - lo) / span; // 1 = nearest
        let r = (255.0 * (1.5 * t - 0.25).clamp(0.0, 1.0)) as u8;
        let g = (255.0 * (1.0 - (2.0 * t - 1.0).abs()).clamp(0.0, 1.0)) as u8;
        let b = (255.0 * (1.25 - 1.5 * t).clamp(0.0, 1.0)) as u8;
        Rgb([r, g, b])
    })
}

fn samples() -> Vec<(&'static str, &'static str, Composition, Vec<&'static str>)> {
    vec![
        ("single_sand", "single", Composition::Single, vec!["sand"]),
        (
            "mixture_corn_gravel_mulch",
            "mixture",
            Composition::Mixture,
            vec!["corn", "gravel", "mulch"],
        ),
        (
            "partition_pebbles_slates_paper",
            "partition",
            Composition::Partition,
            vec!["pebbles", "slates", "paper_balls"],
        ),
        (
            "layers_peanuts_over_slates",
            "layers",
            Composition::Layers,
            vec!["packing_peanuts", "slates"],
        ),
        (
            "rock_field",
            "rock_field",
            Composition::Single,
            vec!["rock"],
        ),
        (
            "cardboard_sheet",
            "cardboard_sheet",
            Composition::Single,
            vec!["cardboard_sheet"],
        ),
        (
            "owlat_comet_regolith",
            "owlat",
            Composition::Single,
            vec!["regolith"],
        ),
    ]
}

/// Writes the gallery into `out`; returns the files written.
pub fn write_gallery(
    assets: &SimAssets,
    out: &Path,
    seed: u64,
) -> Result<Vec<PathBuf>, GenerateError> {
    std::fs::create_dir_all(out)
        .map_err(|e| GenerateError::Other(format!("{}: {e}", out.display())))?;
    let mut files = Vec::new();
    let executor = ScoopExecutor::new(&assets.sim, &assets.library);
    for (k, (name, recipe, composition, materials)) in samples().into_iter().enumerate() {
        let spec = TerrainSpec {
            index: k,
            name: name.to_string(),
            recipe: recipe.to_string(),
            composition,
            materials: materials.iter().map(|m| m.to_string()).collect(),
            seed: seed.wrapping_add(k as u64 * 7919),
        };
        let mut terrain = assets.build(&spec)?;
        let camera = Camera::from_config(&assets.sim.camera, &mut rng(spec.seed, 2));
        let mut save =
            |tag: &str, terrain: &scoop_sim::terrain::Terrain| -> Result<(), GenerateError> {
                let frame = render(
                    terrain,
                    &assets.library,
                    &camera,
                    &assets.sim,
                    &mut rng(spec.seed, 3),
                );
                let (w, h) = (frame.intrinsics.width, frame.intrinsics.height);
                let rgb = RgbImage::from_raw(w, h, frame.rgb.clone())
                    .ok_or_else(|| GenerateError::Other("frame size".into()))?;
                for (suffix, img) in [("rgb", rgb), ("depth", depth_to_image(&frame.depth, w, h))] {
                    let path = out.join(format!("{name}_{tag}_{suffix}.png"));
                    img.save(&path)
                        .map_err(|e| GenerateError::Other(format!("{}: {e}", path.display())))?;
                    files.push(path);
                }
                Ok(())
            };
        save("before", &terrain)?;
        // Three deep hard scoops across the middle of the tray.
        let mut r = rng(spec.seed, 6);
        for (n, (x, y, yaw)) in [
            (0.30, 0.30, 0.0),
            (0.45, 0.22, std::f64::consts::FRAC_PI_2),
            (0.55, 0.36, std::f64::consts::PI * 1.25),
        ]
        .into_iter()
        .enumerate()
        {
            let gains = assets
                .scoop
                .stiffness
                .gains(Stiffness::Hard)
                .expect("hard level configured");
            let action = Action {
                x,
                y,
                yaw,
                depth: 0.07,
                stiffness: Stiffness::Hard,
                gains,
                grid_index: None,
            };
            let path = scoop_tool_path(&action, terrain.surface_at(x, y), &assets.scoop.trajectory);
            let outcome = executor.execute(&mut terrain, &path, &gains, &mut r);
            log::info!(
                "{name} scoop {}: {:.1} cm^3, {:?} {}",
                n + 1,
                outcome.volume * 1e6,
                outcome.status,
                outcome.reason
            );
        }
        save("after", &terrain)?;
    }
    Ok(files)
}
