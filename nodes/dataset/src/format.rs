//! The on-disk dataset format (version 1; docs/DATASET.md):
//!
//! ```text
//! <dir>/manifest.json        format, version, seed, config hash, patch geometry,
//!                            per split: file name, terrains, scoop count, reasons
//! <dir>/<split>.safetensors  tensors of the split (below)
//! ```
//! Per scoop (N): `actions` f32 [N, 5] (x, y, yaw, depth, stiffness 0 soft /
//! 1 hard), `volume_cm3` f32 [N], `true_volume_cm3` f32 [N], `status` u8 [N]
//! (scoop_msgs STATUS_* codes), `terrain` i32 [N], `dominant_material` i32
//! [N] (-1 when empty), `patch_rgb` u8 [N, rows, cols, 3], `patch_depth` f32
//! [N, rows, cols] (m, relative to the start surface). Per terrain (T):
//! `frame_rgb` u8 [T, H, W, 3], `frame_depth` f32 [T, H, W] (m, NaN =
//! invalid), `camera_k` f64 [T, 4] (fx, fy, cx, cy), `tray_from_camera` f64
//! [T, 4, 4]. Python: `safetensors.numpy.load_file(path)`.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use safetensors::tensor::{Dtype, TensorView};
use safetensors::SafeTensors;
use serde::{Deserialize, Serialize};

use scoop_core::{Action, ScoopStatus, Stiffness};
use scoop_perception::PatchGeometry;

use crate::protocol::{Split, TerrainSpec};

pub const FORMAT_NAME: &str = "kcmd-scoop-dataset";
pub const FORMAT_VERSION: u32 = 1;

#[derive(Debug, thiserror::Error)]
pub enum DatasetError {
    #[error("{path}: {error}")]
    Io {
        path: PathBuf,
        error: std::io::Error,
    },
    #[error("{path}: not a valid manifest: {error}")]
    Manifest {
        path: PathBuf,
        error: serde_json::Error,
    },
    #[error("{path}: format {found:?} version {version}, expected {FORMAT_NAME:?} version {FORMAT_VERSION}")]
    Version {
        path: PathBuf,
        found: String,
        version: u32,
    },
    #[error("{path}: {reason}")]
    Tensors { path: PathBuf, reason: String },
    #[error("split {0:?} is not in this dataset")]
    MissingSplit(String),
    #[error("scoop {scoop}: {field} {value} is not a code the format knows")]
    Code {
        scoop: usize,
        field: &'static str,
        value: String,
    },
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SplitEntry {
    pub file: String,
    pub scoops: usize,
    pub terrains: Vec<TerrainSpec>,
    /// Per scoop, why it ended as it did (empty for plain successes).
    pub reasons: Vec<String>,
    /// Whether each scoop started from the initial terrain.
    pub fresh_terrain_per_scoop: bool,
    /// How the scoops were drawn (absent in manifests from before: each
    /// on its own).
    #[serde(default)]
    pub sampling: crate::generate::ScoopSampling,
    /// Whose planner the scoops had to pass (absent: none, every drawn
    /// scoop was run).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub planned_by: Option<PlannedCollection>,
}

/// A split collected only from scoops an arm's planner accepts.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PlannedCollection {
    /// The platform's name (config/platforms/).
    pub platform: String,
    /// Draws refused and drawn again, by cause.
    pub refused_draws: BTreeMap<String, usize>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    pub format: String,
    pub version: u32,
    pub seed: u64,
    /// sha256 over the config files that shaped the data.
    pub config_hash: String,
    pub scoops_per_terrain: usize,
    pub patch: PatchGeometry,
    pub material_names: Vec<String>,
    pub splits: BTreeMap<String, SplitEntry>,
}

/// The tensors of one split, in memory.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SplitData {
    pub actions: Vec<[f32; 5]>,
    pub volume_cm3: Vec<f32>,
    pub true_volume_cm3: Vec<f32>,
    pub status: Vec<u8>,
    pub terrain: Vec<i32>,
    pub dominant_material: Vec<i32>,
    pub patch_rgb: Vec<u8>,
    pub patch_depth: Vec<f32>,
    pub frame_rgb: Vec<u8>,
    pub frame_depth: Vec<f32>,
    pub camera_k: Vec<[f64; 4]>,
    pub tray_from_camera: Vec<[f64; 16]>,
    pub frame_size: (usize, usize),
}

impl SplitData {
    pub fn len(&self) -> usize {
        self.volume_cm3.len()
    }

    pub fn is_empty(&self) -> bool {
        self.volume_cm3.is_empty()
    }

    /// Indices of the scoops on terrain `t`.
    pub fn scoops_of(&self, t: usize) -> Vec<usize> {
        (0..self.len())
            .filter(|&i| self.terrain[i] as usize == t)
            .collect()
    }

    /// Scoop `i`'s action as it was drawn (the paper's gains for its
    /// stiffness), read back from `actions`.
    pub fn action(&self, i: usize) -> Result<Action, DatasetError> {
        let [x, y, yaw, depth, code] = self.actions[i];
        let stiffness = Some(code)
            .filter(|c| c.fract() == 0.0 && (0.0..=255.0).contains(c))
            .and_then(|c| Stiffness::from_code(c as u8))
            .ok_or(DatasetError::Code {
                scoop: i,
                field: "actions[4] (stiffness)",
                value: code.to_string(),
            })?;
        let [x, y, yaw, depth] = [x, y, yaw, depth].map(f64::from);
        Ok(Action::with_paper_gains(x, y, yaw, depth, stiffness))
    }

    /// How scoop `i` ended, read back from `status`.
    pub fn scoop_status(&self, i: usize) -> Result<ScoopStatus, DatasetError> {
        ScoopStatus::from_code(self.status[i]).ok_or(DatasetError::Code {
            scoop: i,
            field: "status",
            value: self.status[i].to_string(),
        })
    }
}

fn bytes_of<T: Copy>(v: &[T]) -> &[u8] {
    // Plain old data of primitive numeric types, little-endian on every
    // platform the suite targets (x86-64, aarch64).
    unsafe { std::slice::from_raw_parts(v.as_ptr() as *const u8, std::mem::size_of_val(v)) }
}

fn from_bytes<T: Copy + Default>(b: &[u8]) -> Vec<T> {
    let n = b.len() / std::mem::size_of::<T>();
    let mut out = vec![T::default(); n];
    // Copy instead of casting in place: safetensors data need not be aligned.
    unsafe {
        std::ptr::copy_nonoverlapping(
            b.as_ptr(),
            out.as_mut_ptr() as *mut u8,
            n * std::mem::size_of::<T>(),
        )
    };
    out
}

pub fn write_split(
    path: &Path,
    data: &SplitData,
    patch: &PatchGeometry,
) -> Result<(), DatasetError> {
    let err = |reason: String| DatasetError::Tensors {
        path: path.to_path_buf(),
        reason,
    };
    let n = data.len();
    let t = data.camera_k.len();
    let (fw, fh) = data.frame_size;
    let flat_actions: Vec<f32> = data.actions.iter().flatten().copied().collect();
    let flat_k: Vec<f64> = data.camera_k.iter().flatten().copied().collect();
    let flat_pose: Vec<f64> = data.tray_from_camera.iter().flatten().copied().collect();
    let views: Vec<(&str, Dtype, Vec<usize>, &[u8])> = vec![
        ("actions", Dtype::F32, vec![n, 5], bytes_of(&flat_actions)),
        (
            "volume_cm3",
            Dtype::F32,
            vec![n],
            bytes_of(&data.volume_cm3),
        ),
        (
            "true_volume_cm3",
            Dtype::F32,
            vec![n],
            bytes_of(&data.true_volume_cm3),
        ),
        ("status", Dtype::U8, vec![n], &data.status),
        ("terrain", Dtype::I32, vec![n], bytes_of(&data.terrain)),
        (
            "dominant_material",
            Dtype::I32,
            vec![n],
            bytes_of(&data.dominant_material),
        ),
        (
            "patch_rgb",
            Dtype::U8,
            vec![n, patch.rows, patch.cols, 3],
            &data.patch_rgb,
        ),
        (
            "patch_depth",
            Dtype::F32,
            vec![n, patch.rows, patch.cols],
            bytes_of(&data.patch_depth),
        ),
        ("frame_rgb", Dtype::U8, vec![t, fh, fw, 3], &data.frame_rgb),
        (
            "frame_depth",
            Dtype::F32,
            vec![t, fh, fw],
            bytes_of(&data.frame_depth),
        ),
        ("camera_k", Dtype::F64, vec![t, 4], bytes_of(&flat_k)),
        (
            "tray_from_camera",
            Dtype::F64,
            vec![t, 4, 4],
            bytes_of(&flat_pose),
        ),
    ];
    let tensors = views
        .into_iter()
        .map(|(name, dtype, shape, bytes)| {
            TensorView::new(dtype, shape, bytes)
                .map(|v| (name, v))
                .map_err(|e| err(format!("{name}: {e}")))
        })
        .collect::<Result<Vec<_>, _>>()?;
    safetensors::serialize_to_file(tensors, None, path).map_err(|e| err(e.to_string()))
}

pub fn read_split(path: &Path) -> Result<SplitData, DatasetError> {
    let bytes = std::fs::read(path).map_err(|error| DatasetError::Io {
        path: path.to_path_buf(),
        error,
    })?;
    let err = |reason: String| DatasetError::Tensors {
        path: path.to_path_buf(),
        reason,
    };
    let st = SafeTensors::deserialize(&bytes).map_err(|e| err(e.to_string()))?;
    let get = |name: &str, dtype: Dtype| {
        let t = st.tensor(name).map_err(|e| err(format!("{name}: {e}")))?;
        if t.dtype() != dtype {
            return Err(err(format!(
                "{name}: dtype {:?}, expected {dtype:?}",
                t.dtype()
            )));
        }
        Ok((t.shape().to_vec(), t.data().to_vec()))
    };
    let (shape, actions) = get("actions", Dtype::F32)?;
    let n = shape[0];
    let actions: Vec<f32> = from_bytes(&actions);
    let (fshape, frame_rgb) = get("frame_rgb", Dtype::U8)?;
    let data = SplitData {
        actions: actions
            .chunks_exact(5)
            .map(|c| [c[0], c[1], c[2], c[3], c[4]])
            .collect(),
        volume_cm3: from_bytes(&get("volume_cm3", Dtype::F32)?.1),
        true_volume_cm3: from_bytes(&get("true_volume_cm3", Dtype::F32)?.1),
        status: get("status", Dtype::U8)?.1,
        terrain: from_bytes(&get("terrain", Dtype::I32)?.1),
        dominant_material: from_bytes(&get("dominant_material", Dtype::I32)?.1),
        patch_rgb: get("patch_rgb", Dtype::U8)?.1,
        patch_depth: from_bytes(&get("patch_depth", Dtype::F32)?.1),
        frame_rgb,
        frame_depth: from_bytes(&get("frame_depth", Dtype::F32)?.1),
        camera_k: from_bytes::<f64>(&get("camera_k", Dtype::F64)?.1)
            .chunks_exact(4)
            .map(|c| [c[0], c[1], c[2], c[3]])
            .collect(),
        tray_from_camera: from_bytes::<f64>(&get("tray_from_camera", Dtype::F64)?.1)
            .chunks_exact(16)
            .map(|c| c.try_into().expect("16 values"))
            .collect(),
        frame_size: (
            fshape.get(2).copied().unwrap_or(0),
            fshape.get(1).copied().unwrap_or(0),
        ),
    };
    if data.volume_cm3.len() != n || data.status.len() != n || data.terrain.len() != n {
        return Err(err(format!("per-scoop tensors disagree on N ({n})")));
    }
    Ok(data)
}

/// A dataset on disk: its manifest and the splits read so far.
#[derive(Clone, Debug)]
pub struct Dataset {
    pub dir: PathBuf,
    pub manifest: Manifest,
}

impl Dataset {
    pub fn open(dir: &Path) -> Result<Self, DatasetError> {
        let path = dir.join("manifest.json");
        let text = std::fs::read_to_string(&path).map_err(|error| DatasetError::Io {
            path: path.clone(),
            error,
        })?;
        let manifest: Manifest =
            serde_json::from_str(&text).map_err(|error| DatasetError::Manifest {
                path: path.clone(),
                error,
            })?;
        if manifest.format != FORMAT_NAME || manifest.version != FORMAT_VERSION {
            return Err(DatasetError::Version {
                path,
                found: manifest.format,
                version: manifest.version,
            });
        }
        Ok(Self {
            dir: dir.to_path_buf(),
            manifest,
        })
    }

    pub fn split(&self, split: Split) -> Result<SplitData, DatasetError> {
        let entry = self
            .manifest
            .splits
            .get(split.name())
            .ok_or_else(|| DatasetError::MissingSplit(split.name().into()))?;
        read_split(&self.dir.join(&entry.file))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A stored scoop reads back as the action drawn (the paper's gains
    /// of its stiffness) and its status; a code the format does not know is
    /// refused with the scoop and field named.
    #[test]
    fn a_scoop_reads_back_as_drawn_and_unknown_codes_are_named() {
        let drawn = Action::with_paper_gains(0.4, 0.3, 0.5, 0.05, Stiffness::Hard);
        let code = |s: Stiffness| f32::from(s.code());
        let data = SplitData {
            actions: vec![
                [0.4, 0.3, 0.5, 0.05, code(Stiffness::Hard)],
                [0.4, 0.3, 0.5, 0.05, code(Stiffness::Soft)],
                [0.4, 0.3, 0.5, 0.05, 0.5],
            ],
            status: vec![ScoopStatus::Jammed.code(), 0, 9],
            ..Default::default()
        };
        let back = data.action(0).unwrap();
        assert_eq!(back.stiffness, Stiffness::Hard);
        assert_eq!(back.gains, drawn.gains);
        assert!((back.depth - 0.05).abs() < 1e-7 && (back.yaw - 0.5).abs() < 1e-7);
        assert_eq!(data.action(1).unwrap().stiffness, Stiffness::Soft);
        let e = data.action(2).unwrap_err().to_string();
        assert!(
            e.contains("scoop 2") && e.contains("stiffness") && e.contains("0.5"),
            "{e}"
        );
        assert_eq!(data.scoop_status(0).unwrap(), ScoopStatus::Jammed);
        let e = data.scoop_status(2).unwrap_err().to_string();
        assert!(e.contains("scoop 2") && e.contains("status 9"), "{e}");
    }
}
