//! Serving a trained model during an episode: predictions for every
//! action of the grid on each new observation, conditioned on the
//! episode's scoop results so far. The model node wraps exactly this; so
//! does the in-process episode.
//!
//! The support set is journaled (one JSON line per result, flushed and
//! synced before `condition` returns), with the patch each result's action
//! was chosen on: a restarted server resumes the episode from the journal
//! alone, whatever observations it has forgotten. Beside the journal the
//! latest observations are spooled (`<journal>.observations/`, written
//! before their predictions are served): a result of one of them that
//! arrives while the server is down can still be conditioned on when it
//! comes back, without the observation's patches (7.4 MB) having to come
//! again over DDS.

use std::collections::VecDeque;
use std::fs::{File, OpenOptions};
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use tch::{Device, Tensor};

use crate::data::{
    action_features, location_tensor, patch_tensor, patch_tensor_of, PatchScratch, ScoopInputs,
};
use crate::model::{ModelError, Prediction, QueryBatch, Support, VolumeModel};
use crate::ModelConfig;

#[derive(Debug, thiserror::Error)]
pub enum ServingError {
    #[error("journal {path}: {reason}")]
    Journal { path: PathBuf, reason: String },
    #[error("observation {0} is not among the recent ones kept")]
    UnknownObservation(u64),
    #[error("observation {id}: {reason}")]
    Observation { id: u64, reason: String },
    #[error("observation {id} carries only the patches changed since observation {base}, which is not among the recent ones kept")]
    UnknownBase { id: u64, base: u64 },
    #[error("attempt {attempt}: volume {volume_cm3} cm^3 is not a measurement")]
    Volume { attempt: u32, volume_cm3: f32 },
    #[error("grid index {index} is off the grid of {actions} actions")]
    GridIndex { index: usize, actions: usize },
    #[error("grid: {locations} patch locations for {patches} patches")]
    GridLocations { locations: usize, patches: usize },
    #[error(transparent)]
    Model(#[from] ModelError),
}

/// The model node's section of config/loop.yaml.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelNodeConfig {
    /// Observations whose patches are kept (a result names one of them).
    pub keep_observations: usize,
}

impl scoop_core::config::Validate for ModelNodeConfig {
    fn validate(&self, s: &str) -> Result<(), scoop_core::config::ConfigError> {
        if !(1..=1000).contains(&self.keep_observations) {
            return Err(scoop_core::config::ConfigError::invalid(
                s,
                "keep_observations",
                self.keep_observations,
                "must be within [1, 1000]",
            ));
        }
        Ok(())
    }
}

/// What the grid looks like to the model: per patch, the (depth,
/// stiffness code) of each action, in grid order.
#[derive(Clone, Debug, PartialEq)]
pub struct GridActions {
    pub depths_m: Vec<f32>,
    /// Stiffness codes (0 soft, 1 hard) per level.
    pub stiffness: Vec<f32>,
    pub patches: usize,
    /// Each patch's pose (tray-frame x, y in m, yaw in rad), in grid order.
    pub locations: Vec<[f32; 3]>,
}

impl GridActions {
    /// The grid's depths and stiffness levels, per patch.
    pub fn from_grid(grid: &scoop_core::ActionGrid) -> Self {
        Self {
            depths_m: grid.depth.iter().map(|&d| d as f32).collect(),
            stiffness: grid.stiffness.iter().map(|s| s.code() as f32).collect(),
            patches: grid.patch_count(),
            locations: (0..grid.patch_count())
                .filter_map(|p| grid.patch_pose(p))
                .map(|(x, y, yaw)| [x as f32, y as f32, yaw as f32])
                .collect(),
        }
    }

    pub fn per_patch(&self) -> usize {
        self.depths_m.len() * self.stiffness.len()
    }

    pub fn len(&self) -> usize {
        self.patches * self.per_patch()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The patch grid action `index` is scooped from.
    fn patch_of(&self, index: usize) -> usize {
        index / self.per_patch()
    }

    /// (depth, stiffness code) of grid action `index` (stiffness fastest).
    fn action(&self, index: usize) -> (f32, f32) {
        let within = index % self.per_patch();
        let ns = self.stiffness.len();
        (self.depths_m[within / ns], self.stiffness[within % ns])
    }
}

/// One result the model is conditioned on, with the patch it was scooped
/// from (rows x cols RGB bytes and depths in m).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SupportEntry {
    pub attempt: u32,
    pub observation_id: u64,
    pub grid_index: usize,
    pub volume_cm3: f32,
    pub patch_rgb: Vec<u8>,
    pub patch_depth: Vec<f32>,
}

#[derive(Serialize, Deserialize)]
struct JournalHeader {
    episode_id: String,
}

/// A patch set of one observation, as the server keeps it.
struct Observed {
    id: u64,
    rgb: Vec<u8>,
    depth: Vec<f32>,
    inputs: PatchInputs,
}

/// What the model needs of an observation's patches.
enum PatchInputs {
    /// [P, F] the features of a model with a fixed feature extractor.
    Features(Tensor),
    /// [P, 4, rows, cols] the patches, for a model that adapts its
    /// extractor (iMAML).
    Patches(Tensor),
}

/// The model, the recent observations and the episode's support set.
pub struct GridPredictor {
    model: Box<dyn VolumeModel>,
    grid: GridActions,
    rows: usize,
    cols: usize,
    keep: usize,
    recent: VecDeque<Observed>,
    episode_id: String,
    support: Vec<SupportEntry>,
    journal: Option<PathBuf>,
    device: Device,
    /// The changed patches' tensor, kept between observations.
    scratch: PatchScratch,
}

impl GridPredictor {
    /// `keep` recent observations are remembered (a result names the one
    /// its action was chosen on). With `journal`, the episode in it is
    /// resumed.
    pub fn new(
        model: Box<dyn VolumeModel>,
        grid: GridActions,
        patch: (usize, usize),
        keep: usize,
        journal: Option<PathBuf>,
        device: Device,
    ) -> Result<Self, ServingError> {
        if grid.locations.len() != grid.patches {
            return Err(ServingError::GridLocations {
                locations: grid.locations.len(),
                patches: grid.patches,
            });
        }
        let scratch = PatchScratch::new(patch.0, patch.1, grid.patches);
        let mut p = Self {
            model,
            grid,
            rows: patch.0,
            cols: patch.1,
            keep: keep.max(1),
            recent: VecDeque::new(),
            episode_id: String::new(),
            support: vec![],
            journal,
            device,
            scratch,
        };
        p.warm_up();
        if let Some(path) = p.journal.clone() {
            if path.exists() {
                let (episode, entries) = read_journal(&path)?;
                p.episode_id = episode;
                p.support = entries;
            }
            for (id, rgb, depth) in read_spool(&spool_dir(&path))? {
                match p.remember(id, rgb, depth, None) {
                    Ok(_) => log::info!("observation {id}: resumed from the spool"),
                    Err(e) => log::warn!("spooled observation {id} not resumed: {e}"),
                }
            }
        }
        Ok(p)
    }

    /// Features of zero patches at every batch size the CNN runs at, in
    /// the layout observations come in (channels-last), so that no
    /// decision pays for oneDNN compiling a convolution
    /// (`FeatureExtractor::features`).
    fn warm_up(&self) {
        let started = std::time::Instant::now();
        for n in crate::net::FeatureExtractor::batch_sizes() {
            let zeros = Tensor::zeros(
                [n, self.rows as i64, self.cols as i64, 4],
                (tch::Kind::Float, self.device),
            )
            .permute([0, 3, 1, 2]);
            let _ = self.model.patch_features(&zeros);
        }
        log::debug!(
            "CNN warmed up in {:.1} ms",
            started.elapsed().as_secs_f64() * 1e3
        );
    }

    pub fn model(&self) -> &dyn VolumeModel {
        self.model.as_ref()
    }

    pub fn episode_id(&self) -> &str {
        &self.episode_id
    }

    pub fn support(&self) -> &[SupportEntry] {
        &self.support
    }

    /// The latest observation kept, if any.
    pub fn latest_observation(&self) -> Option<u64> {
        self.recent.back().map(|o| o.id)
    }

    /// Starts `episode_id` with an empty support set (a no-op if it is the
    /// current one, so a restarted server keeps what it journaled).
    pub fn start_episode(&mut self, episode_id: &str) -> Result<bool, ServingError> {
        if episode_id == self.episode_id {
            return Ok(false);
        }
        self.episode_id = episode_id.to_string();
        self.support.clear();
        if let Some(path) = &self.journal {
            let mut f = create(path)?;
            let header = serde_json::to_string(&JournalHeader {
                episode_id: episode_id.to_string(),
            })
            .map_err(|e| journal_error(path, e))?;
            writeln!(f, "{header}").map_err(|e| journal_error(path, e))?;
            f.sync_all().map_err(|e| journal_error(path, e))?;
        }
        Ok(true)
    }

    /// Keeps the patches of observation `id` (`count` patches of the
    /// grid, in grid order) and their features. A patch identical to the
    /// same patch of the latest observation (perception keeps the crop of
    /// ground no scoop touched) keeps its features: only the rest are
    /// converted and go through the CNN. Returns how many did. Not
    /// spooled yet: see [`Self::spool`].
    pub fn observe(
        &mut self,
        id: u64,
        rgb: Vec<u8>,
        depth: Vec<f32>,
    ) -> Result<usize, ServingError> {
        self.remember(id, rgb, depth, None)
    }

    /// Observation `id` from the patches at `index` (grid positions,
    /// ascending) alone: the others are those of observation `base`,
    /// which must be among the recent ones. As [`Self::observe`] after.
    pub fn observe_changed(
        &mut self,
        id: u64,
        base: u64,
        index: &[usize],
        rgb: &[u8],
        depth: &[f32],
    ) -> Result<usize, ServingError> {
        let px = self.rows * self.cols;
        let bad = |reason: String| ServingError::Observation { id, reason };
        if depth.len() != index.len() * px || rgb.len() != depth.len() * 3 {
            return Err(bad(format!(
                "{} depth and {} colour values for {} changed patches of {}x{}",
                depth.len(),
                rgb.len(),
                index.len(),
                self.rows,
                self.cols
            )));
        }
        if let Some(p) = index.iter().find(|&&p| p >= self.grid.patches) {
            return Err(bad(format!(
                "changed patch {p} is off the grid of {} patches",
                self.grid.patches
            )));
        }
        let on = self
            .recent
            .iter()
            .find(|o| o.id == base)
            .ok_or(ServingError::UnknownBase { id, base })?;
        let (mut all_rgb, mut all_depth) = (on.rgb.clone(), on.depth.clone());
        scoop_core::observation::place_patches(
            px,
            index,
            (rgb, depth),
            (&mut all_rgb, &mut all_depth),
        );
        // Against the latest observation only those can differ if it is the base.
        let candidates = (self.latest_observation() == Some(base)).then_some(index);
        self.remember(id, all_rgb, all_depth, candidates)
    }

    /// Spools observation `id` beside the journal (a no-op without one),
    /// so a restarted server can still condition on a result that names
    /// it: done before its predictions go out, as a result can only name
    /// an observation that was predicted.
    pub fn spool(&self, id: u64) -> Result<(), ServingError> {
        self.spool_job(id)?.map_or(Ok(()), SpoolJob::write)
    }

    /// The same as a job another thread can do while this one predicts.
    pub fn spool_job(&self, id: u64) -> Result<Option<SpoolJob<'_>>, ServingError> {
        let Some(journal) = &self.journal else {
            return Ok(None);
        };
        let o = self
            .recent
            .iter()
            .find(|o| o.id == id)
            .ok_or(ServingError::UnknownObservation(id))?;
        Ok(Some(SpoolJob {
            dir: spool_dir(journal),
            id,
            patch: (self.rows, self.cols),
            rgb: &o.rgb,
            depth: &o.depth,
        }))
    }

    /// `candidates`: the only patches that may differ from the latest
    /// observation's (None: any).
    fn remember(
        &mut self,
        id: u64,
        rgb: Vec<u8>,
        depth: Vec<f32>,
        candidates: Option<&[usize]>,
    ) -> Result<usize, ServingError> {
        let px = self.rows * self.cols;
        if depth.len() != self.grid.patches * px || rgb.len() != depth.len() * 3 {
            return Err(ServingError::Observation {
                id,
                reason: format!(
                    "{} depth and {} colour values: the grid's {} patches of {}x{} need {} and {}",
                    depth.len(),
                    rgb.len(),
                    self.grid.patches,
                    self.rows,
                    self.cols,
                    self.grid.patches * px,
                    self.grid.patches * px * 3
                ),
            });
        }
        let all: Vec<usize> = (0..self.grid.patches).collect();
        let config = self.model.config();
        // The lengths are checked above.
        let convert = |which: &[usize]| {
            patch_tensor_of(self.rows, self.cols, &rgb, &depth, which, config)
                .to_device(self.device)
        };
        let (inputs, computed) = match self.recent.back() {
            // A model with fixed features: only the changed patches' are new.
            Some(Observed {
                rgb: old_rgb,
                depth: old_depth,
                inputs: PatchInputs::Features(f),
                ..
            }) => {
                let changed: Vec<usize> = candidates
                    .unwrap_or(&all)
                    .iter()
                    .copied()
                    .filter(|&p| {
                        rgb[p * px * 3..(p + 1) * px * 3] != old_rgb[p * px * 3..(p + 1) * px * 3]
                            || depth[p * px..(p + 1) * px]
                                .iter()
                                .zip(&old_depth[p * px..(p + 1) * px])
                                .any(|(a, b)| a.to_bits() != b.to_bits())
                    })
                    .collect();
                if changed.is_empty() {
                    (PatchInputs::Features(f.shallow_clone()), 0)
                } else {
                    let started = std::time::Instant::now();
                    let (model, device) = (&self.model, self.device);
                    let fresh = self.scratch.with((&rgb, &depth), &changed, config, |t| {
                        model.patch_features(&t.to_device(device))
                    });
                    log::debug!(
                        "{} changed patches: tensors and CNN features in {:.1} ms",
                        changed.len(),
                        started.elapsed().as_secs_f64() * 1e3
                    );
                    let fresh = fresh.ok_or_else(|| ServingError::Observation {
                        id,
                        reason: "the model gave features before and none now".into(),
                    })?;
                    let index =
                        Tensor::from_slice(&changed.iter().map(|&p| p as i64).collect::<Vec<_>>())
                            .to_device(self.device);
                    (
                        PatchInputs::Features(f.copy().index_copy(0, &index, &fresh)),
                        changed.len(),
                    )
                }
            }
            _ => {
                let tensor = convert(&all);
                match self.model.patch_features(&tensor) {
                    Some(f) => (PatchInputs::Features(f), all.len()),
                    None => (PatchInputs::Patches(tensor), 0),
                }
            }
        };
        self.recent.retain(|o| o.id != id);
        self.recent.push_back(Observed {
            id,
            rgb,
            depth,
            inputs,
        });
        while self.recent.len() > self.keep {
            self.recent.pop_front();
        }
        Ok(computed)
    }

    /// Mean and variance of every grid action on observation `id`, given
    /// the support set.
    pub fn predict(&self, id: u64) -> Result<Prediction, ServingError> {
        let o = self
            .recent
            .iter()
            .find(|o| o.id == id)
            .ok_or(ServingError::UnknownObservation(id))?;
        let (d, s, config) = (
            &self.grid.depths_m,
            &self.grid.stiffness,
            self.model.config(),
        );
        let at = location_tensor(&self.grid.locations);
        let query = match &o.inputs {
            PatchInputs::Features(f) => {
                QueryBatch::for_grid_features(f.shallow_clone(), at, d, s, config)
            }
            PatchInputs::Patches(p) => QueryBatch::for_grid(p.shallow_clone(), at, d, s, config),
        };
        Ok(self.model.predict(&query, &self.support_set()?)?)
    }

    /// Adds one result of the current episode (attempt numbers are unique:
    /// a result seen again is ignored, as after a restart). Journaled
    /// before it returns. Returns whether the support set grew.
    pub fn condition(
        &mut self,
        attempt: u32,
        observation_id: u64,
        grid_index: usize,
        volume_cm3: f32,
    ) -> Result<bool, ServingError> {
        if self.support.iter().any(|e| e.attempt == attempt) {
            return Ok(false);
        }
        if !volume_cm3.is_finite() {
            return Err(ServingError::Volume {
                attempt,
                volume_cm3,
            });
        }
        if grid_index >= self.grid.len() {
            return Err(ServingError::GridIndex {
                index: grid_index,
                actions: self.grid.len(),
            });
        }
        let o = self
            .recent
            .iter()
            .find(|o| o.id == observation_id)
            .ok_or(ServingError::UnknownObservation(observation_id))?;
        let px = self.rows * self.cols;
        let p = self.grid.patch_of(grid_index);
        let entry = SupportEntry {
            attempt,
            observation_id,
            grid_index,
            volume_cm3,
            patch_rgb: o.rgb[p * px * 3..(p + 1) * px * 3].to_vec(),
            patch_depth: o.depth[p * px..(p + 1) * px].to_vec(),
        };
        if let Some(path) = &self.journal {
            let line = serde_json::to_string(&entry).map_err(|e| journal_error(path, e))?;
            let mut f = OpenOptions::new()
                .append(true)
                .open(path)
                .map_err(|e| journal_error(path, e))?;
            writeln!(f, "{line}").map_err(|e| journal_error(path, e))?;
            f.sync_all().map_err(|e| journal_error(path, e))?;
        }
        self.support.push(entry);
        Ok(true)
    }

    fn support_set(&self) -> Result<Support, ServingError> {
        let config: &ModelConfig = self.model.config();
        let rgb: Vec<u8> = self
            .support
            .iter()
            .flat_map(|e| e.patch_rgb.clone())
            .collect();
        let depth: Vec<f32> = self
            .support
            .iter()
            .flat_map(|e| e.patch_depth.clone())
            .collect();
        let (d, s): (Vec<f32>, Vec<f32>) = self
            .support
            .iter()
            .map(|e| self.grid.action(e.grid_index))
            .unzip();
        let patches = if self.support.is_empty() {
            Tensor::zeros(
                [0, 4, self.rows as i64, self.cols as i64],
                (tch::Kind::Float, self.device),
            )
        } else {
            patch_tensor(self.rows, self.cols, &rgb, &depth, config)
                .map_err(|e| ModelError::Support(e.to_string()))?
                .to_device(self.device)
        };
        let action = if self.support.is_empty() {
            Tensor::zeros([0, 2], (tch::Kind::Float, self.device))
        } else {
            action_features(&d, &s, config).to_device(self.device)
        };
        let places: Vec<[f32; 3]> = self
            .support
            .iter()
            .map(|e| self.grid.locations[self.grid.patch_of(e.grid_index)])
            .collect();
        let location = location_tensor(&places).to_device(self.device);
        Ok(Support {
            inputs: ScoopInputs {
                patches,
                action,
                location,
            },
            volume_cm3: self.support.iter().map(|e| e.volume_cm3).collect(),
        })
    }
}

fn journal_error(path: &Path, e: impl std::fmt::Display) -> ServingError {
    ServingError::Journal {
        path: path.to_path_buf(),
        reason: e.to_string(),
    }
}

fn create(path: &Path) -> Result<File, ServingError> {
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(|e| journal_error(path, e))?;
    }
    File::create(path).map_err(|e| journal_error(path, e))
}

/// Observations spooled beside a journal: a result names the observation
/// its action was chosen on, the latest or, if the next capture came
/// first, the one before.
pub const SPOOLED_OBSERVATIONS: usize = 2;

const SPOOL_MAGIC: &[u8; 8] = b"SCOOPOB1";

/// One observation to spool ([`GridPredictor::spool_job`]).
pub struct SpoolJob<'a> {
    dir: PathBuf,
    id: u64,
    patch: (usize, usize),
    rgb: &'a [u8],
    depth: &'a [f32],
}

impl SpoolJob<'_> {
    pub fn write(self) -> Result<(), ServingError> {
        spool(&self.dir, self.id, self.patch, self.rgb, self.depth)
    }
}

/// Where the observations of `journal` are spooled.
pub fn spool_dir(journal: &Path) -> PathBuf {
    let mut name = journal.file_name().unwrap_or_default().to_os_string();
    name.push(".observations");
    journal.with_file_name(name)
}

/// Spools observation `id` as the newest (written whole, then renamed in:
/// a crash leaves the previous file set) and drops all but the newest
/// [`SPOOLED_OBSERVATIONS`]. Not synced: it outlives the process, which is
/// what a restart needs, not the machine.
fn spool(
    dir: &Path,
    id: u64,
    (rows, cols): (usize, usize),
    rgb: &[u8],
    depth: &[f32],
) -> Result<(), ServingError> {
    let err = |e: std::io::Error| journal_error(dir, e);
    std::fs::create_dir_all(dir).map_err(err)?;
    let mut names = spool_files(dir)?;
    let next = names
        .last()
        .and_then(|n| n.split('-').nth(1).and_then(|s| s.parse::<u64>().ok()))
        .map_or(0, |n| n + 1);
    let mut header = Vec::with_capacity(32);
    header.extend_from_slice(SPOOL_MAGIC);
    header.extend_from_slice(&id.to_le_bytes());
    header.extend_from_slice(&(rows as u32).to_le_bytes());
    header.extend_from_slice(&(cols as u32).to_le_bytes());
    header.extend_from_slice(&(depth.len() as u64).to_le_bytes());
    let name = format!("obs-{next:012}-{id}.bin");
    let partial = dir.join(format!(".{name}.partial"));
    {
        // Straight from the slices (10 MB: no second copy of it in memory).
        let mut f = File::create(&partial).map_err(err)?;
        f.write_all(&header).map_err(err)?;
        f.write_all(rgb).map_err(err)?;
        let mut chunk = Vec::with_capacity(1 << 16);
        for part in depth.chunks(1 << 14) {
            chunk.clear();
            chunk.extend(part.iter().flat_map(|d| d.to_le_bytes()));
            f.write_all(&chunk).map_err(err)?;
        }
    }
    std::fs::rename(&partial, dir.join(&name)).map_err(err)?;
    names.push(name);
    // An observation spooled again (the same id) keeps only its newest file.
    let tail = format!("-{id}.bin");
    let keep: Vec<&String> = names
        .iter()
        .rev()
        .filter(|n| n.ends_with(&tail))
        .take(1)
        .chain(names.iter().rev().filter(|n| !n.ends_with(&tail)))
        .take(SPOOLED_OBSERVATIONS)
        .collect();
    for n in &names {
        if !keep.contains(&n) {
            std::fs::remove_file(dir.join(n)).map_err(err)?;
        }
    }
    Ok(())
}

/// The spool's file names, oldest first.
fn spool_files(dir: &Path) -> Result<Vec<String>, ServingError> {
    if !dir.exists() {
        return Ok(vec![]);
    }
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .map_err(|e| journal_error(dir, e))?
        .filter_map(|e| e.ok()?.file_name().into_string().ok())
        .filter(|n| n.starts_with("obs-") && n.ends_with(".bin"))
        .collect();
    names.sort();
    Ok(names)
}

/// The spooled observations, oldest first, as (id, rgb, depth); a file
/// that does not read back whole is skipped with a warning (the journal,
/// not the spool, is what the server acknowledged).
pub fn read_spool(dir: &Path) -> Result<Vec<(u64, Vec<u8>, Vec<f32>)>, ServingError> {
    let mut out = vec![];
    for name in spool_files(dir)? {
        let path = dir.join(&name);
        let bytes = std::fs::read(&path).map_err(|e| journal_error(&path, e))?;
        match parse_spooled(&bytes) {
            Some(o) => out.push(o),
            None => log::warn!(
                "{}: not a whole spooled observation; skipped",
                path.display()
            ),
        }
    }
    Ok(out)
}

fn parse_spooled(b: &[u8]) -> Option<(u64, Vec<u8>, Vec<f32>)> {
    let word = |at: usize, n: usize| b.get(at..at + n);
    if word(0, 8)? != SPOOL_MAGIC {
        return None;
    }
    let id = u64::from_le_bytes(word(8, 8)?.try_into().ok()?);
    let n = usize::try_from(u64::from_le_bytes(word(24, 8)?.try_into().ok()?)).ok()?;
    let rgb = word(32, n.checked_mul(3)?)?.to_vec();
    let depth_bytes = b.get(32 + 3 * n..)?;
    if depth_bytes.len() != n.checked_mul(4)? {
        return None;
    }
    let depth = depth_bytes
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect();
    Some((id, rgb, depth))
}

/// The episode and support set of a journal; a torn last line (the writer
/// killed mid-write, before the sync that acknowledges it) is dropped.
pub fn read_journal(path: &Path) -> Result<(String, Vec<SupportEntry>), ServingError> {
    let f = File::open(path).map_err(|e| journal_error(path, e))?;
    let mut lines = BufReader::new(f).lines();
    let header: JournalHeader = match lines.next() {
        Some(line) => {
            let line = line.map_err(|e| journal_error(path, e))?;
            serde_json::from_str(&line).map_err(|e| journal_error(path, format!("line 1: {e}")))?
        }
        None => return Ok((String::new(), vec![])),
    };
    let mut entries = vec![];
    let lines: Vec<String> = lines
        .collect::<Result<_, _>>()
        .map_err(|e| journal_error(path, e))?;
    for (i, line) in lines.iter().enumerate() {
        match serde_json::from_str::<SupportEntry>(line) {
            Ok(e) => entries.push(e),
            Err(_) if i + 1 == lines.len() => {
                log::warn!("{}: dropping a torn last line", path.display())
            }
            Err(e) => return Err(journal_error(path, format!("line {}: {e}", i + 2))),
        }
    }
    Ok((header.episode_id, entries))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::checkpoint::{build_model, PatchSize};
    use crate::model::Method;
    use crate::ModelFile;

    const N: usize = 3;

    fn predictor(journal: Option<PathBuf>) -> GridPredictor {
        let locations = (0..N).map(|p| [0.01 * p as f32, 0.0, 0.0]).collect();
        predictor_at(Method::Kcmd, locations, journal).unwrap()
    }

    fn predictor_at(
        method: Method,
        locations: Vec<[f32; 3]>,
        journal: Option<PathBuf>,
    ) -> Result<GridPredictor, ServingError> {
        let file =
            ModelFile::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/model.yaml"))
                .unwrap();
        // The seed is global to the process and tests run in parallel, and
        // the crate's other tests draw from libtorch's generator on other
        // threads between a seed and a build, so two builds of one seed can
        // differ (a fresh clone's CI saw a restarted predictor disagree with
        // a live one that way): every predictor of a method takes the
        // weights of its first build, made under this lock.
        type Weights = Vec<(String, tch::Tensor)>;
        static FIRST_WEIGHTS: std::sync::Mutex<Vec<(Method, Weights)>> =
            std::sync::Mutex::new(Vec::new());
        let mut first = FIRST_WEIGHTS.lock().unwrap_or_else(|e| e.into_inner());
        tch::manual_seed(3);
        let mut model = build_model(
            method,
            &file.model,
            &file.training,
            &PatchSize { rows: 32, cols: 32 },
            Device::Cpu,
        );
        match first.iter().find(|(m, _)| *m == method) {
            Some((_, weights)) => tch::no_grad(|| {
                for (name, mut t) in model.var_store_mut().variables() {
                    let (_, w) = weights.iter().find(|(n, _)| *n == name).unwrap();
                    t.copy_(w);
                }
            }),
            None => first.push((
                method,
                model
                    .var_store()
                    .variables()
                    .into_iter()
                    .map(|(n, t)| (n, t.detach().copy()))
                    .collect(),
            )),
        }
        drop(first);
        let grid = GridActions {
            depths_m: vec![0.03, 0.06],
            stiffness: vec![0.0, 1.0],
            patches: N,
            locations,
        };
        GridPredictor::new(model, grid, (32, 32), 2, journal, Device::Cpu)
    }

    #[test]
    fn a_result_is_placed_where_its_patch_is_on_the_grid() {
        let far = vec![[0.0, 0.0, 0.0], [0.2, 0.1, 0.5], [3.0, 0.0, 0.0]];
        let e = predictor_at(Method::KcmdSpatial, far[..2].to_vec(), None)
            .err()
            .map(|e| e.to_string());
        assert_eq!(e.as_deref(), Some("grid: 2 patch locations for 3 patches"));
        let mut p = predictor_at(Method::KcmdSpatial, far, None).unwrap();
        p.start_episode("e1").unwrap();
        let (rgb, depth) = patches(7);
        p.observe(10, rgb, depth).unwrap();
        // Action 5 uses patch 1 (4 actions per patch).
        assert!(p.condition(1, 10, 5, 42.0).unwrap());
        let support = p.support_set().unwrap();
        let at: Vec<f32> = Vec::try_from(support.inputs.location.flatten(0, -1)).unwrap();
        assert_eq!(at, vec![0.2, 0.1, 0.5]);
    }

    fn patches(seed: u8) -> (Vec<u8>, Vec<f32>) {
        let px = 32 * 32;
        let rgb = (0..N * px * 3)
            .map(|i| (i as u8).wrapping_mul(seed))
            .collect();
        let depth = (0..N * px)
            .map(|i| ((i * seed as usize) % 97) as f32 * 1e-4)
            .collect();
        (rgb, depth)
    }

    #[test]
    fn a_result_that_arrives_while_the_server_is_down_is_conditioned_on_the_spooled_observation() {
        let dir = std::env::temp_dir().join(format!("scoop_spool_{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let journal = dir.join("support.jsonl");
        let spooled = spool_dir(&journal);
        let mut p = predictor(Some(journal.clone()));
        p.start_episode("e1").unwrap();
        for (id, seed) in [(10, 3), (11, 5), (12, 7)] {
            let (rgb, depth) = patches(seed);
            p.observe(id, rgb, depth).unwrap();
            p.spool(id).unwrap();
        }
        // Observing 11 again keeps one file of it, the newest.
        let (rgb, depth) = patches(5);
        p.observe(11, rgb, depth).unwrap();
        p.spool(11).unwrap();
        let ids: Vec<u64> = read_spool(&spooled).unwrap().iter().map(|o| o.0).collect();
        assert_eq!(
            ids,
            vec![12, 11],
            "the newest {SPOOLED_OBSERVATIONS}, oldest first"
        );
        let expected = {
            let mut live = predictor(None);
            live.start_episode("e1").unwrap();
            let (rgb, depth) = patches(7);
            live.observe(12, rgb, depth).unwrap();
            live.condition(1, 12, 5, 42.0).unwrap();
            live.predict(12).unwrap()
        };
        drop(p);
        // Restarted: the result of observation 12 comes in now.
        let mut q = predictor(Some(journal.clone()));
        assert_eq!(q.latest_observation(), Some(11));
        assert!(q.condition(1, 12, 5, 42.0).unwrap());
        assert_eq!(q.predict(12).unwrap(), expected);
        // A file that does not read back whole is skipped, not fatal.
        let names = spool_files(&spooled).unwrap();
        let first = spooled.join(&names[0]);
        let bytes = std::fs::read(&first).unwrap();
        std::fs::write(&first, &bytes[..bytes.len() - 1]).unwrap();
        let ids: Vec<u64> = read_spool(&spooled).unwrap().iter().map(|o| o.0).collect();
        assert_eq!(ids, vec![11]);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn unchanged_patches_keep_their_features_and_the_predictions_are_the_same() {
        let mut p = predictor(None);
        let (rgb, depth) = patches(7);
        assert_eq!(p.observe(1, rgb.clone(), depth.clone()).unwrap(), N);
        // The scoop disturbed patch 1 only.
        let (mut rgb2, mut depth2) = (rgb.clone(), depth.clone());
        let px = 32 * 32;
        rgb2[px * 3 + 5] ^= 0x55;
        depth2[px + 17] += 0.01;
        assert_eq!(p.observe(2, rgb2.clone(), depth2.clone()).unwrap(), 1);
        assert_eq!(p.observe(3, rgb2.clone(), depth2.clone()).unwrap(), 0);
        // The same observation from a batch of its changed patches alone.
        let px3 = px * 3;
        let mut delta = predictor(None);
        delta.observe(1, rgb.clone(), depth.clone()).unwrap();
        let changed = |from: &[usize]| {
            let rgb: Vec<u8> = from
                .iter()
                .flat_map(|&k| rgb2[k * px3..(k + 1) * px3].to_vec())
                .collect();
            let depth: Vec<f32> = from
                .iter()
                .flat_map(|&k| depth2[k * px..(k + 1) * px].to_vec())
                .collect();
            (rgb, depth)
        };
        let (r, d) = changed(&[1]);
        assert_eq!(delta.observe_changed(2, 1, &[1], &r, &d).unwrap(), 1);
        // On the latest: patches sent again unchanged keep their features.
        let (r, d) = changed(&[1, 2]);
        assert_eq!(delta.observe_changed(4, 2, &[1, 2], &r, &d).unwrap(), 0);
        assert!(matches!(
            delta.observe_changed(5, 99, &[1], &r[..px3], &d[..px]),
            Err(ServingError::UnknownBase { id: 5, base: 99 })
        ));
        assert!(delta
            .observe_changed(5, 1, &[N], &r[..px3], &d[..px])
            .unwrap_err()
            .to_string()
            .contains("off the grid"));
        assert!(delta
            .observe_changed(5, 1, &[1, 2], &r[..px3], &d[..px])
            .unwrap_err()
            .to_string()
            .contains("for 2 changed patches"));
        let mut fresh = predictor(None);
        assert_eq!(fresh.observe(2, rgb2.clone(), depth2.clone()).unwrap(), N);
        let b = fresh.predict(2).unwrap();
        // The CNN over fewer patches at a time: float tolerance.
        let close = |a: &Prediction| {
            for (x, y) in a
                .mean_cm3
                .iter()
                .zip(&b.mean_cm3)
                .chain(a.variance_cm6.iter().zip(&b.variance_cm6))
            {
                assert!((x - y).abs() <= 1e-4 * (1.0 + y.abs()), "{x} vs {y}");
            }
        };
        let a = p.predict(2).unwrap();
        close(&a);
        close(&delta.predict(2).unwrap());
        assert_eq!(delta.predict(4).unwrap(), delta.predict(2).unwrap());
        assert_eq!(p.predict(3).unwrap(), a);
    }

    #[test]
    fn conditioning_is_journaled_and_a_restarted_predictor_resumes_it() {
        let dir = std::env::temp_dir().join(format!("scoop_serving_{}", std::process::id()));
        let journal = dir.join("support.jsonl");
        let mut p = predictor(Some(journal.clone()));
        assert!(p.start_episode("e1").unwrap());
        let (rgb, depth) = patches(7);
        p.observe(10, rgb, depth).unwrap();
        p.spool(10).unwrap();
        let prior = p.predict(10).unwrap();
        assert_eq!(prior.mean_cm3.len(), N * 4);
        assert!(p.condition(1, 10, 5, 42.0).unwrap());
        assert!(
            !p.condition(1, 10, 5, 42.0).unwrap(),
            "a repeated attempt is ignored"
        );
        let posterior = p.predict(10).unwrap();
        assert_ne!(prior, posterior);
        // Action 5 uses patch 1 (4 actions per patch): its prediction moved toward 42.
        assert!((posterior.mean_cm3[5] - 42.0).abs() < (prior.mean_cm3[5] - 42.0).abs());

        // A new process: the journal and the spooled observation survive.
        let mut q = predictor(Some(journal.clone()));
        assert_eq!((q.episode_id(), q.support().len()), ("e1", 1));
        assert_eq!(q.predict(10).unwrap(), posterior);
        let (rgb, depth) = patches(7);
        q.observe(10, rgb, depth).unwrap();
        assert_eq!(q.predict(10).unwrap(), posterior);
        assert!(!q.start_episode("e1").unwrap(), "the same episode goes on");
        // A torn last line is what a kill mid-write leaves: dropped.
        let mut f = OpenOptions::new().append(true).open(&journal).unwrap();
        write!(f, "{{\"attempt\": 2, \"observ").unwrap();
        drop(f);
        assert_eq!(read_journal(&journal).unwrap().1.len(), 1);
        // A new episode starts empty.
        assert!(q.start_episode("e2").unwrap());
        assert_eq!(q.predict(10).unwrap(), prior);
        assert_eq!(read_journal(&journal).unwrap(), ("e2".to_string(), vec![]));
        // Errors name what is wrong.
        assert!(matches!(
            q.condition(1, 99, 5, 1.0),
            Err(ServingError::UnknownObservation(99))
        ));
        assert!(matches!(
            q.condition(1, 10, 5, f32::NAN),
            Err(ServingError::Volume { attempt: 1, .. })
        ));
        assert!(matches!(
            q.condition(1, 10, 12, 1.0),
            Err(ServingError::GridIndex {
                index: 12,
                actions: 12
            })
        ));
        let e = q
            .observe(11, vec![0; 3], vec![0.0; 1])
            .unwrap_err()
            .to_string();
        assert!(e.contains("observation 11"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
