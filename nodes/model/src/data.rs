//! Scoop samples as model-ready tensors, grouped into tasks (terrains).
//!
//! The model sees an RGB-D patch (RGB in [-0.5, 0.5], depth relative to the
//! start surface divided by `depth_scale`, unknown depth as 0) and, after the
//! CNN, the scooping depth and stiffness. x, y and yaw enter the network
//! only through the patch, which is cropped at (x, y) and aligned with yaw;
//! the scoop's pose (x, y, yaw) is kept beside it for kernels that also
//! ask where two scoops are and which ground they sweep (kcmd-spatial,
//! kcmd-place, kcmd-path).

use tch::{Device, Kind, Tensor};

use crate::config::ModelConfig;

#[derive(Debug, thiserror::Error)]
pub enum DataError {
    #[error("field `{field}` has {got} values, expected {expected}")]
    Length {
        field: &'static str,
        got: usize,
        expected: usize,
    },
    #[error("field `{field}` = {value}: {reason}")]
    Invalid {
        field: &'static str,
        value: String,
        reason: String,
    },
}

/// Borrowed scoop records as a dataset stores them (see docs/DATASET.md):
/// patch bytes are rows x cols x 3 per scoop, depth rows x cols metres.
pub struct SampleSource<'a> {
    pub rows: usize,
    pub cols: usize,
    pub patch_rgb: &'a [u8],
    pub patch_depth: &'a [f32],
    /// x, y, yaw (rad), depth (m), stiffness (0 soft, 1 hard).
    pub actions: &'a [[f32; 5]],
    pub volume_cm3: &'a [f32],
    /// Index of each scoop's task (terrain).
    pub task: &'a [i32],
    /// Per task: name and materials.
    pub tasks: Vec<(String, Vec<String>)>,
}

#[derive(Debug, Clone)]
pub struct TaskInfo {
    pub name: String,
    pub materials: Vec<String>,
    /// Sample indices of this task.
    pub samples: Vec<i64>,
}

/// Model inputs for a batch of scoops.
#[derive(Debug)]
pub struct ScoopInputs {
    /// [N, 4, rows, cols] f32.
    pub patches: Tensor,
    /// [N, 2] f32: normalised scooping depth, stiffness as -1 (soft) / +1 (hard).
    pub action: Tensor,
    /// [N, 3] f32: where each scoop starts and which way it drags: x, y
    /// in the tray frame (m) and yaw (rad).
    pub location: Tensor,
}

impl ScoopInputs {
    pub fn len(&self) -> i64 {
        self.action.size()[0]
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    pub fn select(&self, index: &Tensor) -> ScoopInputs {
        ScoopInputs {
            patches: self.patches.index_select(0, index),
            action: self.action.index_select(0, index),
            location: self.location.index_select(0, index),
        }
    }

    pub fn to_device(&self, device: Device) -> ScoopInputs {
        ScoopInputs {
            patches: self.patches.to_device(device),
            action: self.action.to_device(device),
            location: self.location.to_device(device),
        }
    }

    pub fn shallow_clone(&self) -> ScoopInputs {
        ScoopInputs {
            patches: self.patches.shallow_clone(),
            action: self.action.shallow_clone(),
            location: self.location.shallow_clone(),
        }
    }
}

/// Scoop poses [N, 3] (tray-frame x, y in m, yaw in rad) as the location tensor.
pub fn location_tensor(poses: &[[f32; 3]]) -> Tensor {
    let flat: Vec<f32> = poses.iter().flatten().copied().collect();
    Tensor::from_slice(&flat).view([poses.len() as i64, 3])
}

/// Action features the heads see, from scooping depth (m) and stiffness (0/1).
pub fn action_features(depth_m: &[f32], stiffness: &[f32], config: &ModelConfig) -> Tensor {
    let mut v = Vec::with_capacity(depth_m.len() * 2);
    for (d, s) in depth_m.iter().zip(stiffness) {
        v.push(((*d as f64 - config.action_depth_center) / config.action_depth_half_range) as f32);
        v.push(if *s >= 0.5 { 1.0 } else { -1.0 });
    }
    Tensor::from_slice(&v).view([depth_m.len() as i64, 2])
}

/// Patch tensor [N, 4, rows, cols] from interleaved RGB bytes and depth.
pub fn patch_tensor(
    rows: usize,
    cols: usize,
    rgb: &[u8],
    depth: &[f32],
    config: &ModelConfig,
) -> Result<Tensor, DataError> {
    let px = rows * cols;
    if px == 0 {
        return Err(DataError::Invalid {
            field: "rows x cols",
            value: format!("{rows} x {cols}"),
            reason: "empty patch".into(),
        });
    }
    let n = depth.len() / px;
    if depth.len() != n * px {
        return Err(DataError::Length {
            field: "patch_depth",
            got: depth.len(),
            expected: n * px,
        });
    }
    if rgb.len() != n * px * 3 {
        return Err(DataError::Length {
            field: "patch_rgb",
            got: rgb.len(),
            expected: n * px * 3,
        });
    }
    let all: Vec<usize> = (0..n).collect();
    // Contiguous channel-first, as checkpoints were trained on: the same
    // values, and training's sums in the order they were.
    Ok(patch_tensor_of(rows, cols, rgb, depth, &all, config).contiguous())
}

/// The same for patches `which` (indices, each below the patch count) of
/// a checked patch array: the model node converts only the patches a
/// scoop moved. The tensor is [N, 4, rows, cols] in channels-last memory
/// (each pixel's four channels side by side, as the patches interleave
/// colour): libtorch's CPU convolutions run these small patches about a
/// fifth faster in it, and one pass here builds it with no copy in between.
/// Values are the same bits either way (colour / 255 - 0.5, depth times
/// the f32 inverse of its scale, unseen depth 0).
pub(crate) fn patch_tensor_of(
    rows: usize,
    cols: usize,
    rgb: &[u8],
    depth: &[f32],
    which: &[usize],
    config: &ModelConfig,
) -> Tensor {
    let mut scratch = PatchScratch::new(rows, cols, which.len());
    scratch.fill(rgb, depth, which, config);
    scratch.tensor.permute([0, 3, 1, 2])
}

/// A channels-last patch tensor kept from one observation to the next: a
/// fresh 16 MB tensor for 1,000 changed patches pays its page faults on
/// every fill (filling it took 7-8 ms on this VM, against 1.5 ms for a
/// kept one).
pub(crate) struct PatchScratch {
    /// [capacity, rows, cols, 4] f32, contiguous.
    tensor: Tensor,
    rows: usize,
    cols: usize,
}

impl PatchScratch {
    pub(crate) fn new(rows: usize, cols: usize, capacity: usize) -> Self {
        let tensor = Tensor::empty(
            [capacity as i64, rows as i64, cols as i64, 4],
            (tch::Kind::Float, tch::Device::Cpu),
        );
        Self { tensor, rows, cols }
    }

    /// `f` of patches `which` as `patch_tensor_of` gives them. The tensor
    /// `f` sees is a view of this scratch, valid only during the call:
    /// what `f` returns must not be it or a view of it.
    pub(crate) fn with<T>(
        &mut self,
        (rgb, depth): (&[u8], &[f32]),
        which: &[usize],
        config: &ModelConfig,
        f: impl FnOnce(&Tensor) -> T,
    ) -> T {
        if which.len() as i64 > self.tensor.size()[0] {
            *self = Self::new(self.rows, self.cols, which.len());
        }
        self.fill(rgb, depth, which, config);
        let view = self
            .tensor
            .narrow(0, 0, which.len() as i64)
            .permute([0, 3, 1, 2]);
        f(&view)
    }

    /// Writes patches `which` into the first slots.
    fn fill(&mut self, rgb: &[u8], depth: &[f32], which: &[usize], config: &ModelConfig) {
        use rayon::prelude::*;
        let px = self.rows * self.cols;
        let inv = (1.0 / config.depth_scale) as f32;
        let len = which.len() * px * 4;
        assert!(self.tensor.is_contiguous() && self.tensor.numel() >= len);
        // SAFETY: the tensor is a contiguous f32 array of at least `len`
        // elements that only this struct holds (views of it live only
        // during `with`'s call, which has `&mut self`), so nothing reads
        // or writes it while this slice lives.
        let values: &mut [f32] = if len == 0 {
            &mut []
        } else {
            unsafe { std::slice::from_raw_parts_mut(self.tensor.data_ptr() as *mut f32, len) }
        };
        values
            .par_chunks_mut(px * 4)
            .zip(which.par_iter())
            .for_each(|(out, &s)| {
                let (colour, heights) = (
                    &rgb[s * px * 3..(s + 1) * px * 3],
                    &depth[s * px..(s + 1) * px],
                );
                for ((o, c), &d) in out
                    .chunks_exact_mut(4)
                    .zip(colour.chunks_exact(3))
                    .zip(heights)
                {
                    for ch in 0..3 {
                        o[ch] = c[ch] as f32 / 255.0 - 0.5;
                    }
                    o[3] = if d.is_finite() { d * inv } else { 0.0 };
                }
            });
    }
}

/// Every sample of a split as tensors, with its task grouping.
#[derive(Debug)]
pub struct ScoopSamples {
    pub inputs: ScoopInputs,
    /// [N] f32: volume / volume_scale.
    pub target: Tensor,
    pub volume_cm3: Vec<f32>,
    pub actions: Vec<[f32; 5]>,
    pub task_of: Vec<usize>,
    pub tasks: Vec<TaskInfo>,
}

impl ScoopSamples {
    pub fn new(src: &SampleSource<'_>, config: &ModelConfig) -> Result<Self, DataError> {
        let n = src.actions.len();
        for (field, got) in [
            ("volume_cm3", src.volume_cm3.len()),
            ("task", src.task.len()),
        ] {
            if got != n {
                return Err(DataError::Length {
                    field,
                    got,
                    expected: n,
                });
            }
        }
        let patches = patch_tensor(src.rows, src.cols, src.patch_rgb, src.patch_depth, config)?;
        if patches.size()[0] as usize != n {
            return Err(DataError::Length {
                field: "patches",
                got: patches.size()[0] as usize,
                expected: n,
            });
        }
        let depth: Vec<f32> = src.actions.iter().map(|a| a[3]).collect();
        let stiff: Vec<f32> = src.actions.iter().map(|a| a[4]).collect();
        let mut tasks: Vec<TaskInfo> = src
            .tasks
            .iter()
            .map(|(name, materials)| TaskInfo {
                name: name.clone(),
                materials: materials.clone(),
                samples: vec![],
            })
            .collect();
        let mut task_of = Vec::with_capacity(n);
        for (i, &t) in src.task.iter().enumerate() {
            let Some(task) = usize::try_from(t).ok().and_then(|t| tasks.get_mut(t)) else {
                return Err(DataError::Invalid {
                    field: "task",
                    value: t.to_string(),
                    reason: format!("no such task (have {})", src.tasks.len()),
                });
            };
            task.samples.push(i as i64);
            task_of.push(t as usize);
        }
        for (i, v) in src.volume_cm3.iter().enumerate() {
            if !v.is_finite() {
                return Err(DataError::Invalid {
                    field: "volume_cm3",
                    value: format!("{v} (scoop {i})"),
                    reason: "not finite".into(),
                });
            }
        }
        let target = Tensor::from_slice(src.volume_cm3) / config.volume_scale;
        Ok(Self {
            inputs: ScoopInputs {
                patches,
                action: action_features(&depth, &stiff, config),
                location: location_tensor(
                    &src.actions
                        .iter()
                        .map(|a| [a[0], a[1], a[2]])
                        .collect::<Vec<_>>(),
                ),
            },
            target: target.to_kind(Kind::Float),
            volume_cm3: src.volume_cm3.to_vec(),
            actions: src.actions.to_vec(),
            task_of,
            tasks,
        })
    }

    pub fn to_device(&self, device: Device) -> ScoopSamples {
        ScoopSamples {
            inputs: self.inputs.to_device(device),
            target: self.target.to_device(device),
            volume_cm3: self.volume_cm3.clone(),
            actions: self.actions.clone(),
            task_of: self.task_of.clone(),
            tasks: self.tasks.clone(),
        }
    }

    pub fn len(&self) -> usize {
        self.actions.len()
    }

    pub fn is_empty(&self) -> bool {
        self.actions.is_empty()
    }

    /// The samples of one task as inputs + scaled targets.
    pub fn task(&self, t: usize) -> (ScoopInputs, Tensor) {
        let idx = Tensor::from_slice(&self.tasks[t].samples);
        (self.inputs.select(&idx), self.target.index_select(0, &idx))
    }
}

/// Mirror across the drag line (flip the columns): the paper's "vertical
/// flip", which cannot change the scooped volume. `mask` [N] bool.
pub fn flip_where(patches: &Tensor, mask: &Tensor) -> Tensor {
    let m = mask.view([-1, 1, 1, 1]);
    patches.flip([3]).where_self(&m, patches)
}

/// Random hue rotation (about the grey axis, per sample, +-max_deg) and
/// Gaussian depth noise (`depth_sigma` in model units): the mean's
/// augmentation besides flips.
pub fn jitter(patches: &Tensor, max_deg: f64, depth_sigma: f64) -> Tensor {
    let n = patches.size()[0];
    let dev = patches.device();
    let rgb = patches.narrow(1, 0, 3);
    let depth = patches.narrow(1, 3, 1);
    let angle = (Tensor::rand([n], (Kind::Float, dev)) * 2.0 - 1.0) * max_deg.to_radians();
    let (c, s) = (angle.cos().view([n, 1, 1]), angle.sin().view([n, 1, 1]));
    // Rodrigues' rotation about u = (1,1,1)/sqrt 3: R = cI + s[u]x + (1-c) u u^T.
    let k = 1.0 / 3f64.sqrt();
    let eye = Tensor::eye(3, (Kind::Float, dev)).unsqueeze(0);
    let cross = Tensor::from_slice(&[0.0f32, -1.0, 1.0, 1.0, 0.0, -1.0, -1.0, 1.0, 0.0])
        .view([1, 3, 3])
        .to_device(dev)
        * k;
    let uu = Tensor::full([1, 3, 3], 1.0 / 3.0, (Kind::Float, dev));
    let r: Tensor = &c * &eye + &s * cross + (-&c + 1.0) * uu;
    let (h, w) = (patches.size()[2], patches.size()[3]);
    let rotated = r.bmm(&rgb.reshape([n, 3, h * w])).view([n, 3, h, w]);
    let noisy = &depth + Tensor::randn_like(&depth) * depth_sigma;
    Tensor::cat(&[rotated, noisy], 1)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    fn config() -> ModelConfig {
        crate::ModelFile::load(
            &Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/model.yaml"),
        )
        .unwrap()
        .model
    }

    #[test]
    fn a_subset_of_patches_converts_as_the_whole_array_does() {
        let config = config();
        let (rows, cols, n) = (3, 2, 4);
        let px = rows * cols;
        let rgb: Vec<u8> = (0..n * px * 3).map(|i| (i * 37 % 256) as u8).collect();
        let mut depth: Vec<f32> = (0..n * px).map(|i| i as f32 * 1e-3 - 0.01).collect();
        depth[px + 1] = f32::NAN;
        depth[2 * px] = f32::INFINITY;
        let all = patch_tensor(rows, cols, &rgb, &depth, &config).unwrap();
        assert_eq!(all.size(), [n as i64, 4, rows as i64, cols as i64]);
        // Channel-first, colour centred, depth scaled, unseen depth 0.
        let at = |t: &Tensor, s: i64, c: i64, p: i64| {
            t.double_value(&[s, c, p / cols as i64, p % cols as i64]) as f32
        };
        let inv = (1.0 / config.depth_scale) as f32;
        for s in 0..n {
            for p in 0..px {
                for c in 0..3 {
                    let want = rgb[(s * px + p) * 3 + c] as f32 / 255.0 - 0.5;
                    assert_eq!(at(&all, s as i64, c as i64, p as i64), want);
                }
                let d = depth[s * px + p];
                let want = if d.is_finite() { d * inv } else { 0.0 };
                assert_eq!(
                    at(&all, s as i64, 3, p as i64),
                    want,
                    "patch {s}, pixel {p}"
                );
            }
        }
        assert!(all.is_contiguous());
        // A kept scratch gives the same tensors, fill after fill, and grows.
        let mut scratch = PatchScratch::new(rows, cols, 2);
        for which in [&[2usize, 0][..], &[1], &[3, 1, 0]] {
            let want = patch_tensor_of(rows, cols, &rgb, &depth, which, &config);
            let got = scratch.with((&rgb, &depth), which, &config, |t| t.copy());
            assert!(got.equal(&want), "patches {which:?}");
        }
        let some = patch_tensor_of(rows, cols, &rgb, &depth, &[2, 0], &config);
        assert!(some.get(0).equal(&all.get(2)) && some.get(1).equal(&all.get(0)));
        // Channels-last: a pixel's four channels side by side.
        assert_eq!(some.stride(), [(px * 4) as i64, 1, (cols * 4) as i64, 4]);
        assert_eq!(
            patch_tensor_of(rows, cols, &rgb, &depth, &[], &config).size()[0],
            0
        );
    }
}
