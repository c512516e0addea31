//! Model and training configuration (config/model.yaml).

use std::path::Path;

use scoop_core::config::{check_range, load_yaml_file, ConfigError, Validate};
use serde::{Deserialize, Serialize};

/// Network sizes and input scaling: everything the weights depend on.
/// A checkpoint stores this and loads only into an equal one.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelConfig {
    pub conv_channels: Vec<i64>,
    pub feature_dim: i64,
    pub mean_hidden: Vec<i64>,
    pub kernel_hidden: Vec<i64>,
    pub kernel_dim: i64,
    pub cnp_hidden: Vec<i64>,
    pub cnp_latent: i64,
    pub depth_scale: f64,
    pub action_depth_center: f64,
    pub action_depth_half_range: f64,
    pub volume_scale: f64,
    pub noise_floor: f64,
    /// How far a scoop drags from its start along its yaw (m; the
    /// trajectory's `drag_length` in config/scoop.yaml): where the ground
    /// it sweeps ends, for kcmd-path's kernel. Absent from cards written
    /// before it existed: the value every one of them was collected with.
    #[serde(default = "default_drag_length_m")]
    pub drag_length_m: f64,
}

fn default_drag_length_m() -> f64 {
    0.06
}

/// The training schedule (paper, Model Training) and the baselines' knobs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainConfig {
    pub batch_size: usize,
    pub mean_lr: f64,
    pub kernel_lr: f64,
    pub validation_fraction: f64,
    pub validation_patience: usize,
    pub train_loss_patience: usize,
    pub max_mean_epochs: usize,
    pub max_meta_epochs: usize,
    pub folds: usize,
    pub fold_l2: f64,
    pub hue_jitter_deg: f64,
    pub depth_noise: f64,
    pub cnp_max_context: usize,
    pub imaml_inner_steps: usize,
    pub imaml_inner_lr: f64,
    /// Absent from cards written before it existed: 1e6, i.e. no clipping,
    /// which is what that code did.
    #[serde(default = "no_inner_clip")]
    pub imaml_inner_clip: f64,
    pub imaml_lambda: f64,
    /// iMAML's outer (meta) Adam rate. Absent: `mean_lr`, the paper's one
    /// rate. At 5e-3 the meta-steps diverged on the planned collection
    /// (docs/STUDY.md, "iMAML diverges"); 1e-3 trained every seed there.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub imaml_meta_lr: Option<f64>,
    pub imaml_cg_steps: usize,
    pub imaml_max_support: usize,
    pub imaml_query: usize,
}

fn no_inner_clip() -> f64 {
    1e6
}

impl TrainConfig {
    /// The rate of iMAML's outer Adam: `imaml_meta_lr`, else `mean_lr`.
    pub fn imaml_outer_lr(&self) -> f64 {
        self.imaml_meta_lr.unwrap_or(self.mean_lr)
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelFile {
    pub model: ModelConfig,
    pub training: TrainConfig,
}

impl ModelFile {
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        load_yaml_file(path)
    }
}

fn check_widths(
    source: &str,
    field: &str,
    widths: &[i64],
    allow_empty: bool,
) -> Result<(), ConfigError> {
    if widths.is_empty() && !allow_empty {
        return Err(ConfigError::invalid(
            source,
            field,
            "[]",
            "needs at least one layer",
        ));
    }
    for (i, w) in widths.iter().enumerate() {
        if !(1..=4096).contains(w) {
            return Err(ConfigError::invalid(
                source,
                &format!("{field}[{i}]"),
                w,
                "must be within [1, 4096]",
            ));
        }
    }
    Ok(())
}

impl Validate for ModelConfig {
    fn validate(&self, s: &str) -> Result<(), ConfigError> {
        check_widths(s, "model.conv_channels", &self.conv_channels, false)?;
        check_widths(s, "model.mean_hidden", &self.mean_hidden, true)?;
        check_widths(s, "model.kernel_hidden", &self.kernel_hidden, true)?;
        check_widths(s, "model.cnp_hidden", &self.cnp_hidden, false)?;
        for (field, v) in [
            ("model.feature_dim", self.feature_dim),
            ("model.kernel_dim", self.kernel_dim),
            ("model.cnp_latent", self.cnp_latent),
        ] {
            check_widths(s, field, &[v], false)?;
        }
        check_range(s, "model.depth_scale", self.depth_scale, 1e-4, 10.0)?;
        check_range(
            s,
            "model.action_depth_center",
            self.action_depth_center,
            0.0,
            1.0,
        )?;
        check_range(
            s,
            "model.action_depth_half_range",
            self.action_depth_half_range,
            1e-4,
            1.0,
        )?;
        check_range(s, "model.volume_scale", self.volume_scale, 1e-3, 1e6)?;
        check_range(s, "model.noise_floor", self.noise_floor, 1e-9, 1.0)?;
        check_range(s, "model.drag_length_m", self.drag_length_m, 0.0, 1.0)?;
        Ok(())
    }
}

impl Validate for TrainConfig {
    fn validate(&self, s: &str) -> Result<(), ConfigError> {
        let positive = [
            ("training.batch_size", self.batch_size),
            ("training.validation_patience", self.validation_patience),
            ("training.train_loss_patience", self.train_loss_patience),
            ("training.max_mean_epochs", self.max_mean_epochs),
            ("training.max_meta_epochs", self.max_meta_epochs),
            ("training.folds", self.folds),
            ("training.imaml_max_support", self.imaml_max_support),
            ("training.imaml_query", self.imaml_query),
        ];
        for (field, v) in positive {
            if v == 0 {
                return Err(ConfigError::invalid(s, field, v, "must be at least 1"));
            }
        }
        check_range(s, "training.mean_lr", self.mean_lr, 1e-7, 1.0)?;
        check_range(s, "training.kernel_lr", self.kernel_lr, 1e-7, 1.0)?;
        check_range(
            s,
            "training.validation_fraction",
            self.validation_fraction,
            0.01,
            0.5,
        )?;
        check_range(s, "training.fold_l2", self.fold_l2, 0.0, 1e6)?;
        check_range(
            s,
            "training.hue_jitter_deg",
            self.hue_jitter_deg,
            0.0,
            180.0,
        )?;
        check_range(s, "training.depth_noise", self.depth_noise, 0.0, 0.1)?;
        check_range(
            s,
            "training.imaml_inner_lr",
            self.imaml_inner_lr,
            1e-6,
            10.0,
        )?;
        check_range(
            s,
            "training.imaml_inner_clip",
            self.imaml_inner_clip,
            1e-6,
            1e6,
        )?;
        check_range(s, "training.imaml_lambda", self.imaml_lambda, 1e-6, 1e6)?;
        if let Some(lr) = self.imaml_meta_lr {
            check_range(s, "training.imaml_meta_lr", lr, 1e-7, 1.0)?;
        }
        Ok(())
    }
}

impl Validate for ModelFile {
    fn validate(&self, s: &str) -> Result<(), ConfigError> {
        self.model.validate(s)?;
        self.training.validate(s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn repo_file() -> std::path::PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/model.yaml")
    }

    #[test]
    fn shipped_config_loads() {
        let f = ModelFile::load(&repo_file()).unwrap();
        assert_eq!(f.training.folds, 10);
        assert_eq!(f.training.mean_lr, 5e-3);
    }

    /// iMAML's outer rate is mean_lr unless imaml_meta_lr sets it (the
    /// shipped file sets 1e-3: at mean_lr iMAML diverged), and a rate out
    /// of range is refused by name.
    #[test]
    fn imaml_outer_rate_defaults_to_the_mean_rate() {
        let text = std::fs::read_to_string(repo_file()).unwrap();
        let shipped = ModelFile::load(&repo_file()).unwrap();
        assert_eq!(shipped.training.imaml_meta_lr, Some(1e-3));
        assert_eq!(shipped.training.imaml_outer_lr(), 1e-3);
        let line = text
            .lines()
            .find(|l| l.trim_start().starts_with("imaml_meta_lr:"))
            .expect("config/model.yaml sets imaml_meta_lr");
        let dir = std::env::temp_dir().join(format!("scoop_model_meta_lr_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let with = |replacement: &str| {
            let path = dir.join("model.yaml");
            let t = text.replace(line, replacement);
            assert_ne!(t, text);
            std::fs::write(&path, t).unwrap();
            ModelFile::load(&path)
        };
        let absent = with("").unwrap();
        assert_eq!(absent.training.imaml_meta_lr, None);
        assert_eq!(absent.training.imaml_outer_lr(), absent.training.mean_lr);
        let err = with("  imaml_meta_lr: 0.0").unwrap_err().to_string();
        assert!(err.contains("training.imaml_meta_lr"), "{err}");
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn bad_values_name_field_and_value() {
        let text = std::fs::read_to_string(repo_file())
            .unwrap()
            .replace("kernel_dim: 16", "kernel_dim: 0");
        let dir = std::env::temp_dir().join(format!("scoop_model_cfg_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("model.yaml");
        std::fs::write(&path, text).unwrap();
        let err = ModelFile::load(&path).unwrap_err().to_string();
        assert!(
            err.contains("model.kernel_dim") && err.contains("= 0"),
            "{err}"
        );
    }
}
