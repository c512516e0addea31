//! Terrain recipes (config/terrains/*.yaml) and building a terrain from a
//! recipe and a seed. A recipe fixes the composition and the ranges of its
//! features; the seed draws the shape, the hidden material parameters and
//! the instances, so one recipe makes many distinct terrains.

use std::path::Path;

use rand::Rng;
use rand_distr::{Distribution, LogNormal, Normal};
use scoop_core::config::{check_range, load_yaml_file, ConfigError, Validate};
use serde::{Deserialize, Serialize};

use crate::config::SimConfig;
use crate::material::{MaterialId, MaterialKind, MaterialLibrary};
use crate::noise::{in_range, rng, ValueNoise};
use crate::relax::relax_region;
use crate::terrain::{EffectiveMaterial, Plate, Rock, Terrain};

/// How materials are arranged.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Composition {
    /// One material.
    Single,
    /// Materials mixed at the scale of a few centimetres.
    Mixture,
    /// The tray divided into regions of different materials.
    Partition,
    /// A top material hiding a different one below.
    Layers,
}

impl Composition {
    pub fn name(self) -> &'static str {
        match self {
            Self::Single => "single",
            Self::Mixture => "mixture",
            Self::Partition => "partition",
            Self::Layers => "layers",
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FeatureRanges {
    /// Count range and height / radius ranges (m) of Gaussian mounds
    /// (negative heights make hollows).
    pub mounds: [f64; 2],
    pub mound_height: [f64; 2],
    pub mound_radius: [f64; 2],
    /// Straight ridges across the tray.
    pub ridges: [f64; 2],
    pub ridge_height: [f64; 2],
    pub ridge_width: [f64; 2],
    /// deg, tilt of the whole fill.
    pub tilt_deg: [f64; 2],
    /// m, amplitude of fine roughness.
    pub roughness: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RockField {
    pub count: [f64; 2],
    /// m, rock size (longest axis) range.
    pub size: [f64; 2],
    /// Fraction of the height buried.
    pub buried: [f64; 2],
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CometBlock {
    /// Fraction of the tray (along x) the consolidated block covers.
    pub coverage: [f64; 2],
    /// m, height of the block's relief.
    pub height: [f64; 2],
    /// m, amplitude and scale of its rugged relief.
    pub ruggedness: f64,
    pub rugged_scale: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TerrainRecipe {
    pub name: String,
    pub composition: Composition,
    /// Material names; the dataset generator fills them when empty.
    #[serde(default)]
    pub materials: Vec<String>,
    /// m, mean granular fill depth range.
    pub fill: [f64; 2],
    /// m, top-layer thickness range (Layers only).
    #[serde(default = "default_layer")]
    pub top_layer: [f64; 2],
    /// m, scale of the mixture pattern (Mixture only).
    #[serde(default = "default_mix_scale")]
    pub mix_scale: f64,
    pub features: FeatureRanges,
    #[serde(default)]
    pub rocks: Option<RockField>,
    #[serde(default)]
    pub comet: Option<CometBlock>,
}

fn default_layer() -> [f64; 2] {
    [0.02, 0.05]
}

fn default_mix_scale() -> f64 {
    0.02
}

fn check_pair(s: &str, field: &str, v: [f64; 2], lo: f64, hi: f64) -> Result<(), ConfigError> {
    check_range(s, &format!("{field}[0]"), v[0], lo, hi)?;
    check_range(s, &format!("{field}[1]"), v[1], v[0], hi)
}

impl Validate for TerrainRecipe {
    fn validate(&self, s: &str) -> Result<(), ConfigError> {
        check_pair(s, "fill", self.fill, 0.0, 0.2)?;
        check_pair(s, "top_layer", self.top_layer, 0.0, 0.2)?;
        check_range(s, "mix_scale", self.mix_scale, 0.002, 0.5)?;
        let f = &self.features;
        check_pair(s, "features.mounds", f.mounds, 0.0, 50.0)?;
        check_pair(s, "features.mound_height", f.mound_height, -0.2, 0.2)?;
        check_pair(s, "features.mound_radius", f.mound_radius, 0.005, 1.0)?;
        check_pair(s, "features.ridges", f.ridges, 0.0, 20.0)?;
        check_pair(s, "features.ridge_height", f.ridge_height, -0.2, 0.2)?;
        check_pair(s, "features.ridge_width", f.ridge_width, 0.005, 1.0)?;
        check_pair(s, "features.tilt_deg", f.tilt_deg, 0.0, 30.0)?;
        check_range(s, "features.roughness", f.roughness, 0.0, 0.05)?;
        if let Some(r) = &self.rocks {
            check_pair(s, "rocks.count", r.count, 0.0, 200.0)?;
            check_pair(s, "rocks.size", r.size, 0.005, 0.3)?;
            check_pair(s, "rocks.buried", r.buried, 0.0, 0.95)?;
        }
        if let Some(c) = &self.comet {
            check_pair(s, "comet.coverage", c.coverage, 0.0, 1.0)?;
            check_pair(s, "comet.height", c.height, 0.0, 0.2)?;
            check_range(s, "comet.ruggedness", c.ruggedness, 0.0, 0.1)?;
            check_range(s, "comet.rugged_scale", c.rugged_scale, 0.002, 1.0)?;
        }
        Ok(())
    }
}

#[derive(Debug, thiserror::Error)]
pub enum RecipeError {
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error("terrain recipe {recipe}: {reason}")]
    Materials { recipe: String, reason: String },
}

impl TerrainRecipe {
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        load_yaml_file(path)
    }

    /// A shipped recipe by file stem (config/terrains/<name>.yaml).
    pub fn shipped(name: &str) -> Result<Self, ConfigError> {
        Self::load(&crate::config_path(&format!("terrains/{name}.yaml")))
    }

    /// The same recipe with its materials set.
    pub fn with_materials(&self, names: &[&str]) -> Self {
        Self {
            materials: names.iter().map(|s| s.to_string()).collect(),
            ..self.clone()
        }
    }

    fn resolve(&self, library: &MaterialLibrary) -> Result<Vec<MaterialId>, RecipeError> {
        let err = |reason: String| RecipeError::Materials {
            recipe: self.name.clone(),
            reason,
        };
        let ids = self
            .materials
            .iter()
            .map(|n| {
                library
                    .id(n)
                    .ok_or_else(|| err(format!("unknown material {n:?}")))
            })
            .collect::<Result<Vec<_>, _>>()?;
        let needed = match self.composition {
            Composition::Single => 1..=1,
            Composition::Mixture => 2..=3,
            Composition::Partition => 2..=3,
            Composition::Layers => 2..=2,
        };
        if !needed.contains(&ids.len()) {
            return Err(err(format!(
                "{} needs {:?} materials, got {:?}",
                self.composition.name(),
                needed,
                self.materials
            )));
        }
        if self.composition == Composition::Mixture
            && ids.iter().any(|id| library.get(*id).is_rigid())
        {
            return Err(err("a rigid material cannot be mixed".into()));
        }
        if self.composition == Composition::Layers
            && library.get(ids[1]).kind != MaterialKind::Granular
        {
            return Err(err("the lower layer must be granular".into()));
        }
        Ok(ids)
    }
}

/// Draws the hidden per-terrain parameters of every material
/// (SIM_MODEL.md, "Hidden per-terrain variation").
fn hidden_materials<R: Rng>(library: &MaterialLibrary, r: &mut R) -> Vec<EffectiveMaterial> {
    library
        .materials
        .iter()
        .map(|m| {
            let density = m.density * LogNormal::new(0.0, 0.05).expect("valid").sample(r);
            let compaction: f64 = r.random();
            let moisture = if m.moisture_sensitive {
                r.random::<f64>()
            } else {
                0.0
            };
            let friction = (m.friction_deg
                + Normal::<f64>::new(0.0, 1.5)
                    .expect("valid")
                    .sample(r)
                    .clamp(-3.0, 3.0)
                + 4.0 * (compaction - 0.5))
                .clamp(10.0, 60.0);
            let ratio = r.random_range(0.55..0.8);
            let cohesion =
                m.cohesion * LogNormal::new(0.0, 0.7).expect("valid").sample(r) + 400.0 * moisture;
            EffectiveMaterial {
                density,
                friction_deg: friction,
                wall_friction_deg: friction * ratio,
                cohesion,
                repose_deg: (m.repose_deg + 10.0 * moisture).min(85.0),
                intake: (m.intake * r.random_range(0.85..1.1)).min(1.0),
                lift_loss_mean: (m.lift_loss.mean * r.random_range(0.7..1.3)).min(0.95),
                lift_loss_sd: m.lift_loss.sd,
                compaction,
                jam: m.jam,
            }
        })
        .collect()
}

/// Builds the terrain a recipe describes, from `seed`.
pub fn build_terrain(
    recipe: &TerrainRecipe,
    library: &MaterialLibrary,
    config: &SimConfig,
    seed: u64,
) -> Result<Terrain, RecipeError> {
    let ids = recipe.resolve(library)?;
    let mut r = rng(seed, 1);
    let (nx, ny, cell) = (config.nx(), config.ny(), config.tray.cell);
    let (lx, ly) = (config.tray.length, config.tray.width);
    let mut t = Terrain::empty(nx, ny, cell, hidden_materials(library, &mut r), seed);

    // Comet: a consolidated rugged block along one end of the tray.
    let comet_id = library
        .materials
        .iter()
        .position(|m| m.kind == MaterialKind::RigidRelief)
        .map(|i| i as MaterialId);
    let mut comet_x = f64::INFINITY;
    if let (Some(c), Some(cid)) = (&recipe.comet, comet_id) {
        let cover = in_range(&mut r, c.coverage);
        let height = in_range(&mut r, c.height);
        comet_x = lx * (1.0 - cover);
        let rugged = ValueNoise::new(r.random(), c.rugged_scale);
        let fine = ValueNoise::new(r.random(), c.rugged_scale / 3.0);
        for j in 0..ny {
            for i in 0..nx {
                let (x, y) = t.cell_center(i, j);
                if x >= comet_x {
                    let ramp = ((x - comet_x) / 0.04).min(1.0);
                    let h =
                        ramp * (height + c.ruggedness * (rugged.at(x, y) + 0.5 * fine.at(x, y)));
                    let k = t.idx(i, j);
                    t.base[k] = h.max(0.0) as f32;
                    t.base_material[k] = Some(cid);
                }
            }
        }
    }

    // The fill's shape: mean depth, tilt, mounds, ridges, roughness.
    let f = &recipe.features;
    let fill = in_range(&mut r, recipe.fill);
    let tilt = in_range(&mut r, f.tilt_deg).to_radians().tan();
    let tilt_dir: f64 = r.random_range(0.0..std::f64::consts::TAU);
    let mounds: Vec<(f64, f64, f64, f64)> = (0..in_range(&mut r, f.mounds).round() as usize)
        .map(|_| {
            let x = r.random_range(0.0..lx.min(comet_x));
            (
                x,
                r.random_range(0.0..ly),
                in_range(&mut r, f.mound_height),
                in_range(&mut r, f.mound_radius),
            )
        })
        .collect();
    let ridges: Vec<(f64, f64, f64, f64, f64)> = (0..in_range(&mut r, f.ridges).round() as usize)
        .map(|_| {
            let (x, y) = (r.random_range(0.0..lx), r.random_range(0.0..ly));
            let angle: f64 = r.random_range(0.0..std::f64::consts::PI);
            (
                x,
                y,
                angle,
                in_range(&mut r, f.ridge_height),
                in_range(&mut r, f.ridge_width),
            )
        })
        .collect();
    let rough = ValueNoise::new(r.random(), 0.03);
    let shape = |x: f64, y: f64| {
        let mut h =
            fill + tilt * ((x - lx / 2.0) * tilt_dir.cos() + (y - ly / 2.0) * tilt_dir.sin());
        for (mx, my, mh, mr) in &mounds {
            h += mh * (-((x - mx).powi(2) + (y - my).powi(2)) / (2.0 * mr * mr)).exp();
        }
        for (rx, ry, a, rh, rw) in &ridges {
            let d = (x - rx) * (-a.sin()) + (y - ry) * a.cos();
            h += rh * (-(d * d) / (2.0 * rw * rw)).exp();
        }
        h + f.roughness * rough.at(x, y)
    };

    // Which material each cell's fill is.
    // Partition: parallel-ish lines across the tray's x or y axis; a cell's
    // part is how many lines it lies beyond.
    let split_along_y: bool = r.random();
    let axis_angle = if split_along_y {
        std::f64::consts::FRAC_PI_2
    } else {
        0.0
    };
    let partition_lines: Vec<((f64, f64), (f64, f64))> = (0..ids.len().saturating_sub(1))
        .map(|k| {
            let frac = (k as f64 + 1.0) / ids.len() as f64 + r.random_range(-0.08..0.08);
            let point = if split_along_y {
                (lx / 2.0, ly * frac)
            } else {
                (lx * frac, ly / 2.0)
            };
            let angle = axis_angle + r.random_range(-0.4..0.4);
            (point, (angle.cos(), angle.sin()))
        })
        .collect();
    let mix_noise: Vec<ValueNoise> = ids
        .iter()
        .map(|_| ValueNoise::new(r.random(), recipe.mix_scale))
        .collect();
    let mix_bias: Vec<f64> = ids.iter().map(|_| r.random_range(-0.2..0.2)).collect();
    let material_at = |x: f64, y: f64| -> usize {
        match recipe.composition {
            Composition::Single | Composition::Layers => 0,
            Composition::Mixture => (0..ids.len())
                .max_by(|a, b| {
                    let va = mix_noise[*a].at(x, y) + mix_bias[*a];
                    let vb = mix_noise[*b].at(x, y) + mix_bias[*b];
                    va.total_cmp(&vb)
                })
                .unwrap_or(0),
            Composition::Partition => partition_lines
                .iter()
                .filter(|((px, py), (nx, ny))| (x - px) * nx + (y - py) * ny > 0.0)
                .count()
                .min(ids.len() - 1),
        }
    };

    let top_layer = in_range(&mut r, recipe.top_layer);
    let sheet_parts: Vec<usize> = (0..ids.len())
        .filter(|k| library.get(ids[*k]).kind == MaterialKind::RigidPlate)
        .collect();
    // Under a cardboard sheet lies an (unseen) sand-like granular bed.
    let under_sheet = library.id("sand").unwrap_or(0);
    for j in 0..ny {
        for i in 0..nx {
            let (x, y) = t.cell_center(i, j);
            let k = t.idx(i, j);
            let base = t.base[k] as f64;
            let part = material_at(x, y);
            let mut height = shape(x, y).clamp(0.005, config.tray.wall_height - 0.01);
            if x >= comet_x {
                // The consolidated block is bare.
                height = base;
            }
            let thickness = (height - base).max(0.0) as f32;
            if thickness <= 0.0 {
                continue;
            }
            let m = ids[part];
            if sheet_parts.contains(&part) {
                t.deposit(i, j, under_sheet, thickness);
            } else if recipe.composition == Composition::Layers {
                let top = (top_layer as f32).min(thickness);
                t.deposit(i, j, ids[1], thickness - top);
                t.deposit(i, j, ids[0], top);
            } else {
                t.deposit(i, j, m, thickness);
            }
        }
    }
    relax_region(&mut t, library, (0, 0, nx, ny), 60, &mut r);

    // Cardboard sheets: a plate over each cardboard part, resting on its
    // highest point.
    for &part in &sheet_parts {
        let mut top: f64 = 0.0;
        let (mut x0, mut y0, mut x1, mut y1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
        for j in 0..ny {
            for i in 0..nx {
                let (x, y) = t.cell_center(i, j);
                if material_at(x, y) == part {
                    top = top.max(t.surface(i, j) as f64);
                    (x0, y0, x1, y1) = (x0.min(x), y0.min(y), x1.max(x), y1.max(y));
                }
            }
        }
        if x1 > x0 {
            t.plates.push(Plate {
                material: ids[part],
                center: [(x0 + x1) / 2.0, (y0 + y1) / 2.0],
                half_size: [(x1 - x0) / 2.0, (y1 - y0) / 2.0],
                yaw: 0.0,
                top: top + 0.004,
            });
        }
    }

    // Rocks: partly buried ellipsoids of the recipe's rock material.
    if let Some(field) = &recipe.rocks {
        let rock_id = library.id("rock").ok_or_else(|| RecipeError::Materials {
            recipe: recipe.name.clone(),
            reason: "rocks need a material named \"rock\" in the library".into(),
        })?;
        for _ in 0..in_range(&mut r, field.count).round() as usize {
            let size = in_range(&mut r, field.size);
            let radii = [
                size / 2.0,
                size / 2.0 * r.random_range(0.6..1.0),
                size / 2.0 * r.random_range(0.4..0.8),
            ];
            let (x, y) = (
                r.random_range(radii[0]..lx - radii[0]),
                r.random_range(radii[0]..ly - radii[0]),
            );
            let ground = t.surface_at(x, y);
            let buried = in_range(&mut r, field.buried);
            t.rocks.push(Rock {
                material: rock_id,
                center: [x, y, ground + radii[2] * (1.0 - 2.0 * buried)],
                radii,
                yaw: r.random_range(0.0..std::f64::consts::PI),
                density: t.materials[rock_id as usize].density,
            });
        }
    }
    Ok(t)
}
