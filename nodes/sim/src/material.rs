//! Materials are data (config/materials.yaml): the physics reads every
//! property from here, so a new material needs no rebuild.

use std::path::Path;

use scoop_core::config::{check_range, load_yaml_file, ConfigError, Validate};
use serde::{Deserialize, Serialize};

/// How the physics treats a material.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MaterialKind {
    /// Cut, carried, spilled and relaxed to its angle of repose.
    Granular,
    /// An uncuttable sheet on the surface (the cardboard sheet).
    RigidPlate,
    /// Consolidated, uncuttable relief (the OWLAT Comet block).
    RigidRelief,
}

/// Which dataset split a material belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MaterialSplit {
    Train,
    Test,
    Owlat,
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LiftLoss {
    pub mean: f64,
    pub sd: f64,
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaterialColor {
    /// sRGB albedo.
    pub rgb: [u8; 3],
    /// Per-grain standard deviation of each channel.
    pub sd: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Material {
    pub name: String,
    pub split: MaterialSplit,
    pub kind: MaterialKind,
    /// m, median grain size (sets force noise, quantisation, texture).
    pub grain_size: f64,
    /// kg/m^3, bulk density.
    pub density: f64,
    /// deg, internal friction angle phi.
    pub friction_deg: f64,
    /// deg, soil-tool friction angle delta.
    pub wall_friction_deg: f64,
    /// Pa.
    pub cohesion: f64,
    /// deg, angle of repose psi.
    pub repose_deg: f64,
    /// Fraction of cut material that enters the scoop's mouth (eta_in).
    pub intake: f64,
    pub lift_loss: LiftLoss,
    /// 0..1, propensity of grains to wedge the scoop.
    pub jam: f64,
    pub color: MaterialColor,
    /// m, size of the texture's grain pattern.
    pub texture_scale: f64,
    /// Moisture raises cohesion and repose angle (sand, mulch, regolith).
    pub moisture_sensitive: bool,
}

impl Material {
    pub fn is_rigid(&self) -> bool {
        self.kind != MaterialKind::Granular
    }

    fn validate_at(&self, source: &str, field: &str) -> Result<(), ConfigError> {
        let f = |name: &str| format!("{field}.{name}");
        if self.name.trim().is_empty()
            || !self
                .name
                .chars()
                .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_')
        {
            return Err(ConfigError::invalid(
                source,
                &f("name"),
                format!("{:?}", self.name),
                "must be lower_snake_case",
            ));
        }
        check_range(source, &f("grain_size"), self.grain_size, 1e-6, 0.5)?;
        check_range(source, &f("density"), self.density, 0.1, 20_000.0)?;
        check_range(source, &f("friction_deg"), self.friction_deg, 0.0, 80.0)?;
        check_range(
            source,
            &f("wall_friction_deg"),
            self.wall_friction_deg,
            0.0,
            self.friction_deg.max(0.0),
        )?;
        check_range(source, &f("cohesion"), self.cohesion, 0.0, 1e6)?;
        check_range(source, &f("repose_deg"), self.repose_deg, 1.0, 90.0)?;
        check_range(source, &f("intake"), self.intake, 0.0, 1.0)?;
        check_range(source, &f("lift_loss.mean"), self.lift_loss.mean, 0.0, 1.0)?;
        check_range(source, &f("lift_loss.sd"), self.lift_loss.sd, 0.0, 0.5)?;
        check_range(source, &f("jam"), self.jam, 0.0, 1.0)?;
        check_range(source, &f("color.sd"), self.color.sd, 0.0, 128.0)?;
        check_range(source, &f("texture_scale"), self.texture_scale, 1e-4, 1.0)?;
        if self.kind == MaterialKind::Granular && self.repose_deg >= 89.0 {
            return Err(ConfigError::invalid(
                source,
                &f("repose_deg"),
                self.repose_deg,
                "a granular material must flow (< 89 deg)",
            ));
        }
        Ok(())
    }
}

/// Index of a material in its library.
pub type MaterialId = u8;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaterialLibrary {
    pub materials: Vec<Material>,
}

impl Validate for MaterialLibrary {
    fn validate(&self, source: &str) -> Result<(), ConfigError> {
        if self.materials.is_empty() || self.materials.len() > 250 {
            return Err(ConfigError::invalid(
                source,
                "materials",
                self.materials.len(),
                "must list 1 to 250 materials",
            ));
        }
        for (i, m) in self.materials.iter().enumerate() {
            let field = format!("materials[{i}]");
            m.validate_at(source, &field)?;
            if self.materials[..i].iter().any(|o| o.name == m.name) {
                return Err(ConfigError::invalid(
                    source,
                    &format!("{field}.name"),
                    &m.name,
                    "listed twice",
                ));
            }
        }
        Ok(())
    }
}

impl MaterialLibrary {
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        load_yaml_file(path)
    }

    pub fn id(&self, name: &str) -> Option<MaterialId> {
        self.materials
            .iter()
            .position(|m| m.name == name)
            .map(|i| i as MaterialId)
    }

    pub fn get(&self, id: MaterialId) -> &Material {
        &self.materials[id as usize]
    }

    pub fn names(&self, split: MaterialSplit) -> Vec<&str> {
        self.materials
            .iter()
            .filter(|m| m.split == split)
            .map(|m| m.name.as_str())
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    pub(crate) fn shipped() -> MaterialLibrary {
        MaterialLibrary::load(&crate::config_path("materials.yaml")).unwrap()
    }

    #[test]
    fn shipped_library_has_the_papers_14_materials() {
        let lib = shipped();
        assert_eq!(lib.materials.len(), 14);
        assert_eq!(lib.names(MaterialSplit::Train).len(), 8);
        assert_eq!(
            lib.names(MaterialSplit::Test),
            ["rock", "packing_peanuts", "cardboard_sheet", "bedding"]
        );
        assert_eq!(lib.names(MaterialSplit::Owlat), ["regolith", "comet"]);
    }

    #[test]
    fn malformed_material_file_names_file_field_and_value() {
        let text = std::fs::read_to_string(crate::config_path("materials.yaml")).unwrap();
        let dir = std::env::temp_dir().join(format!("scoop_mat_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let cases = [
            (
                text.replacen("density: 1500,", "density: -3,", 1),
                "materials[0].density",
                "-3",
            ),
            (
                text.replacen("repose_deg: 32,", "repose_deg: steep,", 1),
                "materials[1].repose_deg",
                "steep",
            ),
            (
                text.replacen("intake: 0.7,", "intake: 1.7,", 1),
                "materials[2].intake",
                "1.7",
            ),
            (
                text.replacen(
                    "kind: granular, grain_size: 0.0003",
                    "kind: gooey, grain_size: 0.0003",
                    1,
                ),
                "materials[0].kind",
                "gooey",
            ),
            (
                text.replacen("jam: 0.0,", "jam: 0.0, jam_factor: 2,", 1),
                "materials[0]",
                "jam_factor",
            ),
        ];
        for (i, (bad, field, value)) in cases.iter().enumerate() {
            assert_ne!(bad, &text, "case {i} must change the file");
            let path = dir.join(format!("bad{i}.yaml"));
            std::fs::write(&path, bad).unwrap();
            let err = match MaterialLibrary::load(&path) {
                Ok(_) => panic!("case {i} ({field}) was accepted"),
                Err(e) => e.to_string(),
            };
            assert!(
                err.contains(&format!("bad{i}.yaml")) && err.contains(field) && err.contains(value),
                "case {i}: {err}"
            );
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
