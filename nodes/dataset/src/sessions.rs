//! Datasets from recorded sessions (`scoop dataset from-bag`): the scoops
//! of episodes recorded in a bag, on a simulator or a real arm, in the
//! dataset format, so kCMD trains and is evaluated on them like on the
//! simulator's. Each episode is a terrain: its frame is the first
//! observation's camera frame (/scoop/observation/*, or the camera streams
//! where the bag has them), each scoop a ScoopResult whose patch is cropped
//! from its observation's tray map (/scoop/tray_map/*) by the perception
//! library, as the dataset writer crops it (`generate::scoop_patch`). The
//! simulator's truth (/sim/scoop_truth) gives the true volume and the
//! dominant material where the bag has it; on a real arm they are NaN and
//! -1. Scoops that did not happen (unreachable, aborted, timed out) or
//! were not measured are left out and counted.

use std::collections::{BTreeMap, HashMap};
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};

use nalgebra::Isometry3;
use scoop_bag::{cdr, Bag, BagError, TopicFilter};
use scoop_core::ScoopStatus;
use scoop_msgs::msg::{scoop_status, ScoopResult, ScoopTruth};
use scoop_msgs::sensor_msgs::{CameraInfo, Image};
use scoop_msgs::tf2_msgs::TfMessage;
use scoop_msgs::RosMessage;
use scoop_perception::observation::tray_map_from_images;
use scoop_sim::recipe::Composition;
use scoop_sim::render::Camera;

use crate::format::Manifest;
use crate::generate::{
    empty_manifest, scoop_patch, write_manifest, write_terrains, GenerateError, ScoopRow,
    SimAssets, TerrainData,
};
use crate::protocol::TerrainSpec;

/// The topics a session is read from.
mod topics {
    pub use scoop_ros::names::frames::CAMERA_COLOR_OPTICAL as CAMERA_FRAME;
    pub use scoop_ros::names::topics::{
        COLOR_CAMERA_INFO, COLOR_IMAGE, DEPTH_IMAGE, OBSERVATION_CAMERA_INFO, OBSERVATION_COLOR,
        OBSERVATION_DEPTH, RESULT, SCOOP_TRUTH, TF_STATIC, TRAY_COLOR_MAP, TRAY_HEIGHT_MAP,
    };
}

#[derive(Debug, thiserror::Error)]
pub enum SessionError {
    #[error(transparent)]
    Bag(#[from] BagError),
    #[error(transparent)]
    Write(#[from] GenerateError),
    #[error("{}: {reason}", path.display())]
    Missing { path: PathBuf, reason: String },
}

/// What the user knows of the recorded terrains (the bag cannot say).
#[derive(Clone, Debug)]
pub struct SessionOptions {
    /// The split's name in the dataset (`test`: evaluate on it; `train`).
    pub split: String,
    pub composition: Composition,
    /// Material names, for the manifest.
    pub materials: Vec<String>,
}

/// One recorded episode as a dataset terrain, and how many of its
/// results were left out.
#[derive(Clone, Debug)]
pub struct SessionTerrain {
    pub episode_id: String,
    pub data: TerrainData,
    pub left_out: usize,
}

#[derive(Default)]
struct Frame {
    colour: Option<Image>,
    depth: Option<Image>,
    info: Option<CameraInfo>,
}

#[derive(Default)]
struct Read {
    maps: HashMap<i64, (Option<Image>, Option<Image>)>,
    observed: HashMap<i64, Frame>,
    streamed: HashMap<i64, Frame>,
    camera_pose: Option<Isometry3<f64>>,
    results: Vec<(u64, ScoopResult)>,
    truths: Vec<(u64, ScoopTruth)>,
}

fn decoded<T: RosMessage>(path: &Path, m: &scoop_bag::BagMessage<'_>) -> Result<T, SessionError> {
    cdr::decode::<T>(m.data).map_err(|e| m.error(path, e).into())
}

fn read(bag: &Bag) -> Result<Read, SessionError> {
    use topics::*;
    bag.require_topics(&[RESULT, TRAY_HEIGHT_MAP, TRAY_COLOR_MAP, TF_STATIC])?;
    for t in [RESULT, TRAY_HEIGHT_MAP, TRAY_COLOR_MAP, TF_STATIC] {
        bag.check_schema(t)?;
    }
    let path = bag.path().to_path_buf();
    let filter = TopicFilter::only([
        RESULT,
        TRAY_HEIGHT_MAP,
        TRAY_COLOR_MAP,
        OBSERVATION_COLOR,
        OBSERVATION_DEPTH,
        OBSERVATION_CAMERA_INFO,
        COLOR_IMAGE,
        DEPTH_IMAGE,
        COLOR_CAMERA_INFO,
        TF_STATIC,
        SCOOP_TRUTH,
    ]);
    let mut r = Read::default();
    let mut failed = None;
    bag.for_each(&filter, |m| {
        let mut step = || -> Result<(), SessionError> {
            let stamp = |h: &scoop_msgs::std_msgs::Header| h.stamp.as_nanos();
            match m.topic {
                RESULT => r.results.push((m.log_time_ns, decoded(&path, &m)?)),
                SCOOP_TRUTH => r.truths.push((m.log_time_ns, decoded(&path, &m)?)),
                TF_STATIC => {
                    let tf: TfMessage = decoded(&path, &m)?;
                    for t in tf
                        .transforms
                        .iter()
                        .filter(|t| t.child_frame_id == CAMERA_FRAME)
                    {
                        let pose = scoop_ros::convert::transform_from_msg(t)
                            .map_err(|e| SessionError::from(m.error(&path, e)))?;
                        r.camera_pose = Some(pose);
                    }
                }
                TRAY_HEIGHT_MAP | TRAY_COLOR_MAP => {
                    let image: Image = decoded(&path, &m)?;
                    let at = stamp(&image.header);
                    let entry = r.maps.entry(at).or_default();
                    if m.topic == TRAY_HEIGHT_MAP {
                        entry.0 = Some(image);
                    } else {
                        entry.1 = Some(image);
                    }
                }
                topic => {
                    let observed = matches!(
                        topic,
                        OBSERVATION_COLOR | OBSERVATION_DEPTH | OBSERVATION_CAMERA_INFO
                    );
                    let frames = if observed {
                        &mut r.observed
                    } else {
                        &mut r.streamed
                    };
                    if matches!(topic, OBSERVATION_CAMERA_INFO | COLOR_CAMERA_INFO) {
                        let info: CameraInfo = decoded(&path, &m)?;
                        let at = stamp(&info.header);
                        frames.entry(at).or_default().info = Some(info);
                    } else {
                        let image: Image = decoded(&path, &m)?;
                        let at = stamp(&image.header);
                        let f = frames.entry(at).or_default();
                        if matches!(topic, OBSERVATION_COLOR | COLOR_IMAGE) {
                            f.colour = Some(image);
                        } else {
                            f.depth = Some(image);
                        }
                    }
                }
            }
            Ok(())
        };
        match step() {
            Ok(()) => ControlFlow::Continue(()),
            Err(e) => {
                failed = Some(e);
                ControlFlow::Break(())
            }
        }
    })?;
    match failed {
        Some(e) => Err(e),
        None => Ok(r),
    }
}

/// The index in `truths` (in recorded order) of the simulator's truth of
/// a scoop whose result has `status`: the earliest not yet `taken`, of
/// the same status, recorded after the episode's result before it
/// (`since`) and before `until`. A recorder stamps a message when it takes
/// it, not when it was sent, so a truth can be recorded just after its own
/// result; it cannot be after the result of the next scoop, which ends
/// later. Marks it taken.
fn truth_of<'a>(
    truths: &'a [(u64, ScoopTruth)],
    taken: &mut [bool],
    status: u8,
    since: u64,
    until: u64,
) -> Option<&'a ScoopTruth> {
    let open = |i: usize| !taken[i] && truths[i].0 > since && truths[i].0 < until;
    let i = (0..truths.len())
        .find(|&i| open(i) && truths[i].1.status == status)
        // A jam the controller called (the tip lagging its reference)
        // while the simulator's scoop ran on: the simulator reports that
        // scoop, cut short, with its own verdict when the next goal
        // starts. Left untaken, the next scoop of that verdict would take
        // it for its own.
        .or_else(|| {
            (status == scoop_status::JAMMED)
                .then(|| (0..truths.len()).find(|&i| open(i)))
                .flatten()
        })?;
    taken[i] = true;
    Some(&truths[i].1)
}

/// Whether a result is a scoop that happened and was measured.
fn executed(status: u8) -> bool {
    status == scoop_status::SUCCEEDED || status == scoop_status::JAMMED
}

/// Every episode of `bag`, in the order their first results were recorded.
pub fn terrains_from_bag(
    bag: &Bag,
    assets: &SimAssets,
) -> Result<Vec<SessionTerrain>, SessionError> {
    let path = bag.path().to_path_buf();
    let missing = |reason: String| SessionError::Missing {
        path: path.clone(),
        reason,
    };
    let r = read(bag)?;
    let camera_pose = r.camera_pose.ok_or_else(|| {
        missing(format!(
            "no transform to {} on {}",
            topics::CAMERA_FRAME,
            topics::TF_STATIC
        ))
    })?;
    let mut episodes: Vec<(String, BTreeMap<u32, (u64, &ScoopResult)>)> = vec![];
    for (t, result) in &r.results {
        let at = match episodes.iter().position(|(id, _)| *id == result.episode_id) {
            Some(i) => i,
            None => {
                episodes.push((result.episode_id.clone(), BTreeMap::new()));
                episodes.len() - 1
            }
        };
        // A result heard twice (latched, after a restart) counts once.
        episodes[at].1.entry(result.attempt).or_insert((*t, result));
    }
    let cell = assets.perception.heightmap.cell;
    let names: Vec<&str> = assets
        .library
        .materials
        .iter()
        .map(|m| m.name.as_str())
        .collect();
    let mut out = vec![];
    let mut taken = vec![false; r.truths.len()];
    for (episode_id, results) in episodes {
        let first = results
            .values()
            .next()
            .map(|(_, r)| r.observation_id as i64)
            .unwrap_or(0);
        let frames = [&r.observed, &r.streamed];
        let frame = frames
            .iter()
            .find_map(|f| f.get(&first).filter(|f| f.colour.is_some() && f.depth.is_some() && f.info.is_some()))
            .ok_or_else(|| {
                missing(format!(
                    "episode {episode_id}: no camera frame of its first observation {first} ({}, or the camera streams, with camera info)",
                    topics::OBSERVATION_COLOR
                ))
            })?;
        let (colour, depth, info) = (
            frame.colour.as_ref().unwrap(),
            frame.depth.as_ref().unwrap(),
            frame.info.as_ref().unwrap(),
        );
        let frame = scoop_ros::camera::frame_from_messages(colour, depth, info)
            .map_err(|e| missing(format!("episode {episode_id}: observation {first}: {e}")))?;
        let camera = Camera {
            intrinsics: frame.intrinsics,
            tray_from_camera: camera_pose,
        };
        let mut scoops = vec![];
        let mut left_out = 0;
        let mut previous_t = 0u64;
        let ordered: Vec<(u64, &ScoopResult)> = results.values().copied().collect();
        for (k, (attempt, (t, result))) in results.iter().enumerate() {
            // Before the first attempt: the bag's result before it, if any.
            let since = if k == 0 {
                r.results
                    .iter()
                    .map(|(u, _)| *u)
                    .filter(|u| u < t)
                    .max()
                    .unwrap_or(0)
            } else {
                previous_t
            };
            previous_t = *t;
            if !executed(result.status) {
                left_out += 1;
                continue;
            }
            let (heights, colours) = r
                .maps
                .get(&(result.observation_id as i64))
                .and_then(|(h, c)| h.as_ref().zip(c.as_ref()))
                .ok_or_else(|| {
                    missing(format!(
                        "episode {episode_id} attempt {attempt}: no tray map of observation {} on {} and {}",
                        result.observation_id,
                        topics::TRAY_HEIGHT_MAP,
                        topics::TRAY_COLOR_MAP
                    ))
                })?;
            let map = tray_map_from_images(heights, colours, cell)
                .map_err(|e| missing(format!("episode {episode_id} attempt {attempt}: {e}")))?;
            let a = &result.action;
            let patch = scoop_patch(&map, (a.x, a.y, a.yaw), &assets.perception.patch);
            // Recorded before the next scoop of this episode could end (its
            // next result), or before whatever the bag holds next.
            let until = ordered[k + 1..]
                .iter()
                .find(|(_, r)| executed(r.status))
                .map(|(t, _)| *t)
                .or_else(|| r.results.iter().map(|(t, _)| *t).filter(|u| u > t).min())
                .unwrap_or(u64::MAX);
            let truth = truth_of(&r.truths, &mut taken, result.status, since, until);
            let dominant = truth
                .and_then(|tr| {
                    tr.contents_cm3
                        .iter()
                        .zip(&tr.materials)
                        .filter(|(v, _)| **v > 0.0)
                        .max_by(|a, b| a.0.total_cmp(b.0))
                        .and_then(|(_, name)| names.iter().position(|n| n == name))
                })
                .map_or(-1, |i| i as i32);
            scoops.push(ScoopRow {
                action: [
                    a.x as f32,
                    a.y as f32,
                    a.yaw as f32,
                    a.depth as f32,
                    a.stiffness as f32,
                ],
                volume_cm3: result.volume_cm3 as f32,
                true_volume_cm3: truth.map_or(f32::NAN, |tr| tr.volume_cm3 as f32),
                // `executed` let only these two through; any other code,
                // known or not, is left out above.
                status: if result.status == scoop_status::JAMMED {
                    ScoopStatus::Jammed
                } else {
                    ScoopStatus::Succeeded
                },
                reason: result.reason.clone(),
                dominant_material: dominant,
                patch_rgb: patch.rgb,
                patch_depth: patch.depth,
            });
        }
        out.push(SessionTerrain {
            episode_id,
            data: TerrainData {
                frame,
                camera,
                scoops,
                refused_draws: Default::default(),
            },
            left_out,
        });
    }
    if out.is_empty() {
        return Err(missing(format!("no results on {}", topics::RESULT)));
    }
    Ok(out)
}

/// Writes the episodes of `bags` as split `options.split` of a dataset in
/// `out` (manifest.json + <split>.safetensors). Returns the manifest and
/// the terrains.
pub fn dataset_from_bags(
    bags: &[PathBuf],
    out: &Path,
    assets: &SimAssets,
    options: &SessionOptions,
) -> Result<(Manifest, Vec<SessionTerrain>), SessionError> {
    let mut terrains = vec![];
    for b in bags {
        terrains.extend(terrains_from_bag(&Bag::open(b)?, assets)?);
    }
    std::fs::create_dir_all(out).map_err(|error| {
        GenerateError::from(crate::DatasetError::Io {
            path: out.to_path_buf(),
            error,
        })
    })?;
    let most = terrains
        .iter()
        .map(|t| t.data.scoops.len())
        .max()
        .unwrap_or(0);
    let mut manifest = empty_manifest(assets, 0, most);
    let specs: Vec<TerrainSpec> = terrains
        .iter()
        .enumerate()
        .map(|(index, t)| TerrainSpec {
            index,
            name: t.episode_id.clone(),
            recipe: "recorded session".into(),
            composition: options.composition,
            materials: options.materials.clone(),
            seed: 0,
        })
        .collect();
    let datas: Vec<TerrainData> = terrains.iter().map(|t| t.data.clone()).collect();
    // A session's scoops each saw the terrain its earlier scoops left.
    // A session's scoops are the operator's, drawn by no grouping.
    write_terrains(
        out,
        &mut manifest,
        &options.split,
        specs,
        &datas,
        false,
        crate::generate::ScoopSampling::INDEPENDENT,
        None,
    )?;
    write_manifest(out, &manifest)?;
    Ok((manifest, terrains))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn truth(status: u8, volume_cm3: f64) -> ScoopTruth {
        ScoopTruth {
            status,
            volume_cm3,
            ..Default::default()
        }
    }

    #[test]
    fn a_truth_recorded_just_after_its_result_is_still_its_own() {
        const OK: u8 = scoop_status::SUCCEEDED;
        // Results at 10, 20, 30; the second scoop's truth was taken by the
        // recorder at 21, after its result.
        let truths = vec![
            (9, truth(OK, 1.0)),
            (21, truth(OK, 2.0)),
            (29, truth(scoop_status::JAMMED, 0.0)),
            (40, truth(OK, 4.0)),
        ];
        let mut taken = vec![false; truths.len()];
        let mut next = |status, since, until| {
            truth_of(&truths, &mut taken, status, since, until).map(|t| t.volume_cm3)
        };
        assert_eq!(next(OK, 0, 20), Some(1.0));
        assert_eq!(next(OK, 10, 30), Some(2.0));
        assert_eq!(next(scoop_status::JAMMED, 20, 35), Some(0.0));
        // Nothing of this status before the bound: no truth, not a later one.
        assert_eq!(next(OK, 30, 35), None);
        assert_eq!(next(OK, 30, u64::MAX), Some(4.0));
        assert_eq!(next(OK, 0, u64::MAX), None, "each truth is taken once");
    }

    #[test]
    fn a_jam_the_controller_called_takes_the_simulators_cut_short_scoop() {
        const OK: u8 = scoop_status::SUCCEEDED;
        // Results at 10 (jammed: the tip lagged), 20 (succeeded). The
        // simulator's first scoop ran on until the second goal began, at
        // 11, and it called it a success that collected nothing.
        let truths = vec![(11, truth(OK, 0.0)), (18, truth(OK, 91.6))];
        let mut taken = vec![false; truths.len()];
        let mut next = |status, since, until| {
            truth_of(&truths, &mut taken, status, since, until).map(|t| t.volume_cm3)
        };
        assert_eq!(next(scoop_status::JAMMED, 0, 20), Some(0.0));
        assert_eq!(next(OK, 10, 30), Some(91.6));
    }
}
