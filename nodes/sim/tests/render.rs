//! Rendering: geometry of the projection, noise levels, speed-insensitive checks.

use nalgebra::Point3;
use scoop_sim::config::SimConfig;
use scoop_sim::material::MaterialLibrary;
use scoop_sim::noise::rng;
use scoop_sim::recipe::{build_terrain, TerrainRecipe};
use scoop_sim::render::{render, Camera};

#[test]
fn rendered_depth_matches_the_terrain_within_noise() {
    let lib = MaterialLibrary::load(&scoop_sim::config_path("materials.yaml")).unwrap();
    let cfg = SimConfig::shipped().unwrap();
    let recipe = TerrainRecipe::shipped("partition")
        .unwrap()
        .with_materials(&["corn", "slates"]);
    let t = build_terrain(&recipe, &lib, &cfg, 1).unwrap();
    let camera = Camera::from_config(&cfg.camera, &mut rng(1, 2));
    let frame = render(&t, &lib, &camera, &cfg, &mut rng(1, 3));
    assert_eq!(
        (frame.rgb.len(), frame.depth.len()),
        (640 * 480 * 3, 640 * 480)
    );
    if let Ok(dir) = std::env::var("SCOOP_RENDER_DUMP") {
        let img = image::RgbImage::from_raw(640, 480, frame.rgb.clone()).unwrap();
        img.save(format!("{dir}/render_test.png")).unwrap();
    }
    // Back-project valid pixels over the tray interior: heights agree with
    // the terrain to within a few noise sd.
    let (mut n, mut err2, mut valid) = (0usize, 0.0f64, 0usize);
    for v in (20..460).step_by(7) {
        for u in (20..620).step_by(7) {
            let z = frame.depth[v * 640 + u];
            if !z.is_finite() {
                continue;
            }
            valid += 1;
            let p: Point3<f64> = camera.unproject(u as f64, v as f64, z as f64);
            if p.x < 0.02 || p.y < 0.02 || p.x > 0.88 || p.y > 0.58 {
                continue;
            }
            let (i, j) = t.cell_of(p.x, p.y).unwrap();
            let (h, _) = t.visible_height_at_cell(i, j);
            err2 += (p.z - h).powi(2);
            n += 1;
        }
    }
    let rms = (err2 / n as f64).sqrt();
    assert!(n > 3000, "{n} tray samples");
    assert!(rms < 0.004, "height rms error {rms} m");
    assert!(valid > 5000);
}
