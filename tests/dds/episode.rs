//! The whole suite as separate processes (simulator, controller,
//! perception, model, volume, planner), as launch_scripts/suite.sh starts
//! it: an episode reaches B on a training-like terrain; the DDS nodes and
//! the in-process pipeline predict the same and choose the same action;
//! the model node killed (SIGKILL) and restarted mid-episode loses
//! nothing; an rclpy tool runs an episode and a Cyclone DDS peer hears the
//! chosen actions. The nodes one at a time: tests/dds/loop_nodes.rs.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use scoop_controller::Platform;
use scoop_core::{ActionGrid, ParamFile, ScoopConfig};
use scoop_model::checkpoint;
use scoop_model::serving::{read_journal, GridActions, GridPredictor};
use scoop_msgs::msg::{PatchBatch, ScoopAction, ScoopPredictions};
use scoop_msgs::sensor_msgs::Image;
use scoop_msgs::srv::{
    CaptureObservation, CaptureObservationRequest, MeasureVolume, MeasureVolumeRequest,
};
use scoop_perception::observation::heightmap_from_image;
use scoop_planner::scoring::{episode_rng, plan_best, scores, ScoreInputs};
use scoop_planner::{PlannerConfig, Policy};
use scoop_ros::names::{services, topics};
use scoop_ros::{qos, DiscoveryRange, RosEnvironment, SuiteNode};
use scoop_system_tests::controller::{PlatformFile, UR5E};
use scoop_system_tests::{self as support, ChildGuard};

const CHECKPOINT: &str = "checkpoints/kcmd-seed0";

/// The six nodes on one domain, their files in a folder of their own.
struct Suite {
    dir: PathBuf,
    domain: u16,
    file: PlatformFile,
    sim: Option<ChildGuard>,
    nodes: Vec<ChildGuard>,
    model: Option<ChildGuard>,
}

impl Suite {
    fn start(domain: u16, recipe: &str, material: &str, seed: u64) -> Self {
        let dir =
            std::env::temp_dir().join(format!("scoop_episode_{}_{domain}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let shipped =
            std::fs::read_to_string(support::repo_root().join("config/sim_node.yaml")).unwrap();
        let start = shipped.find("      terrain:\n").unwrap();
        let end = start + shipped[start..].find("      # Simulated seconds").unwrap();
        let mut params = shipped.clone();
        params.replace_range(
            start..end,
            &format!("      terrain:\n        recipe: {recipe}\n        materials: [{material}]\n        seed: {seed}\n"),
        );
        std::fs::write(dir.join("sim_node.yaml"), params).unwrap();
        let file = PlatformFile::new(UR5E, domain, &[]);
        let sim = file.spawn(
            "scoop_sim_node",
            domain,
            &["--params", dir.join("sim_node.yaml").to_str().unwrap()],
        );
        let mut suite = Self {
            domain,
            sim: Some(sim),
            nodes: vec![
                file.spawn("scoop_controller", domain, &[]),
                support::spawn_node("scoop_perception_node", domain, Vec::<String>::new()),
                file.spawn(
                    "scoop_planner",
                    domain,
                    &["--out-dir", dir.join("episodes").to_str().unwrap()],
                ),
            ],
            model: None,
            file,
            dir,
        };
        suite.start_model();
        let calibration = suite.dir.join("empty_scoop.json");
        let (ok, text) = suite.scoop(&[
            "volume",
            "calibrate",
            "--platform",
            suite.file.path.to_str().unwrap(),
            "--out",
            calibration.to_str().unwrap(),
            "--timeout",
            "60",
        ]);
        assert!(ok && text.contains("empty scoop: "), "{text}");
        suite.nodes.push(support::spawn_node(
            "scoop_volume_node",
            domain,
            ["--calibration", calibration.to_str().unwrap()],
        ));
        suite
    }

    fn journal(&self) -> PathBuf {
        self.dir.join("model_journal.jsonl")
    }

    fn start_model(&mut self) {
        self.model = Some(support::spawn_node(
            "scoop_model_node",
            self.domain,
            [
                "--checkpoint",
                CHECKPOINT,
                "--journal",
                self.journal().to_str().unwrap(),
            ],
        ));
    }

    fn scoop_command(&self, args: &[&str]) -> Command {
        let mut c = Command::new(support::workspace_bin("scoop"));
        c.current_dir(support::repo_root())
            .args(args)
            .env("ROS_DOMAIN_ID", self.domain.to_string())
            .env("ROS_LOCALHOST_ONLY", "1")
            .env("RUST_LOG", "error");
        c
    }

    /// `scoop <args>` running beside the test, stopped (SIGTERM) when dropped.
    fn scoop_beside(&self, args: &[&str]) -> ChildGuard {
        ChildGuard(self.scoop_command(args).spawn().unwrap())
    }

    fn scoop(&self, args: &[&str]) -> (bool, String) {
        let out = self.scoop_command(args).output().unwrap();
        (
            out.status.success(),
            String::from_utf8_lossy(&out.stdout).to_string()
                + &String::from_utf8_lossy(&out.stderr),
        )
    }
}

impl Drop for Suite {
    fn drop(&mut self) {
        self.nodes.clear();
        self.model = None;
        self.sim = None;
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

fn grid_and_config() -> (ActionGrid, ScoopConfig, PlannerConfig) {
    let root = support::repo_root();
    let scoop: ScoopConfig = ParamFile::load(&root.join("config/scoop.yaml"))
        .unwrap()
        .get("/scoop/test", "scoop")
        .unwrap();
    let grid = ActionGrid::new(&scoop.action_grid, &scoop.stiffness).unwrap();
    let planner =
        scoop_core::config::load_yaml_section(&root.join("config/loop.yaml"), "planner").unwrap();
    (grid, scoop, planner)
}

/// Rows of a per-attempt table: (attempt, status column).
fn table_rows(text: &str) -> Vec<(u32, String)> {
    text.lines()
        .filter(|l| l.starts_with("| ") && !l.starts_with("| attempt"))
        .filter_map(|l| {
            let cells: Vec<&str> = l.split('|').map(str::trim).collect();
            Some((cells.get(1)?.parse().ok()?, cells.get(9)?.to_string()))
        })
        .collect()
}

fn is_observation(status: &str) -> bool {
    status.starts_with("Succeeded") || status.starts_with("Jammed")
}

/// The model's journal is of `episode` and holds exactly the attempts of
/// `rows` the model conditions on; returns its support set.
fn journal_holds_the_observations(
    journal: &Path,
    episode: &str,
    rows: &[(u32, String)],
    text: &str,
) -> Vec<scoop_model::serving::SupportEntry> {
    let (id, support_set) = read_journal(journal).unwrap();
    assert_eq!(id, episode);
    let observed: Vec<u32> = rows
        .iter()
        .filter(|(_, s)| is_observation(s))
        .map(|(a, _)| *a)
        .collect();
    assert_eq!(
        support_set.iter().map(|e| e.attempt).collect::<Vec<_>>(),
        observed,
        "{text}"
    );
    support_set
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_episode_over_the_six_nodes_reaches_b_and_matches_the_in_process_pipeline() {
    support::require_private_network();
    support::init_logging();
    let _alone = support::timing_sensitive();
    let suite = Suite::start(95, "single", "gravel", 4);
    let summary = suite.dir.join("summary.md");
    // An independent DDS (Cyclone, as under rmw_cyclonedds) listens for the
    // chosen actions; its reader is volatile, so the first it hears is attempt 1's.
    let mut cyclone = scoop_system_tests::peer::cyclone_peer(&[
        "receive-action",
        "--domain",
        "95",
        "--topic",
        topics::CHOSEN_ACTION,
        "--seconds",
        "600",
    ]);
    let env = RosEnvironment {
        domain_id: suite.domain,
        discovery: DiscoveryRange::Localhost,
        ..Default::default()
    };
    let mut node = SuiteNode::new(&env, "/test", "episode_check").unwrap();
    // Heard live from before the episode: see support::Heard.
    // Every batch of the episode: the last may carry only what changed.
    let patches = support::Heard::<PatchBatch>::listen(&mut node, topics::PATCHES, 64);
    // The episode recorded as the main job records it (camera streams and
    // patch batches left out: the tray maps are the observations).
    let bag_dir = suite.dir.join("episode_bag");
    let recorder = suite.scoop_beside(&[
        "bag",
        "record",
        "-o",
        bag_dir.to_str().unwrap(),
        "--exclude",
        &EPISODE_BAG_EXCLUDES.join(","),
    ]);
    // The Foxglove view, recording only, as `demo.sh --view` runs it.
    let view_dir = suite.dir.join("view");
    let viewer = suite.scoop_beside(&[
        "view",
        "--no-server",
        "--mcap-dir",
        view_dir.to_str().unwrap(),
    ]);
    tokio::time::sleep(Duration::from_secs(2)).await;
    let (ok, text) = suite.scoop(&[
        "episode",
        "--episode-id",
        "gravel-4",
        // Seen on this gravel: 70-103 cm^3 from scoops that work, some
        // jam (0) or skim (1 cm^3); B = 40 is what one that works holds.
        "--threshold",
        "40",
        "--max-attempts",
        "10",
        "--summary",
        summary.to_str().unwrap(),
        "--timeout",
        "400",
    ]);
    assert!(ok && text.contains("success: attempt"), "{text}");
    let rows = table_rows(&std::fs::read_to_string(&summary).unwrap());
    assert!(!rows.is_empty() && rows.len() <= 10, "{text}");
    assert!(rows.last().unwrap().1.starts_with("Succeeded"), "{text}");
    // The planner's own report of the episode, and a score map per attempt.
    let episode_dir = suite.dir.join("episodes/gravel-4");
    assert!(std::fs::read_to_string(episode_dir.join("summary.md"))
        .unwrap()
        .contains("scooped"));
    for (attempt, _) in &rows {
        assert!(episode_dir
            .join(format!("score_map_{attempt:02}.png"))
            .exists());
    }
    // The journal holds every result the model conditions on.
    let support_set = journal_holds_the_observations(&suite.journal(), "gravel-4", &rows, &text);

    // The same observation and support set in process: the same
    // predictions, and the same choice for the last attempt.
    let last = support_set.last().expect("a result").clone();
    let batch: PatchBatch = patches
        .find(|b| b.observation_id == last.observation_id)
        .await
        .expect("the last observation's patches");
    // The predictions the last attempt was chosen on: its observation on
    // the results before it (the latest published: a result of the
    // latest observation is not predicted again, the next capture is).
    let served: ScoopPredictions = {
        let sub = node
            .subscription::<ScoopPredictions>(topics::PREDICTIONS, qos::latched_qos())
            .unwrap();
        tokio::time::timeout(support::DELIVERY_TIMEOUT, async {
            loop {
                if let Ok((p, _)) = sub.async_take().await {
                    if p.observation_id == last.observation_id
                        && p.support_size as usize + 1 == support_set.len()
                    {
                        return p;
                    }
                }
            }
        })
        .await
        .expect("predictions of the last observation")
    };
    let heights: Vec<Image> = support::latched(&mut node, topics::TRAY_HEIGHT_MAP, 1).await;
    let chosen: Vec<ScoopAction> = support::latched(&mut node, topics::CHOSEN_ACTION, 1).await;
    let arm_now: Vec<f64> = {
        let sub = node
            .subscription::<scoop_msgs::sensor_msgs::JointState>(
                &suite.file.platform.config.controller.joint_states_topic,
                qos::sensor_data_qos(),
            )
            .unwrap();
        let (m, _) = tokio::time::timeout(support::DELIVERY_TIMEOUT, sub.async_take())
            .await
            .expect("joint states")
            .unwrap();
        scoop_controller::interfaces::joints_in_order(&suite.file.platform, &m).unwrap()
    };
    let results: Vec<scoop_msgs::msg::ScoopResult> =
        support::latched(&mut node, topics::RESULT, rows.len()).await;
    assert_eq!(
        results.len(),
        rows.len(),
        "every result on {} (latched)",
        topics::RESULT
    );
    node.shutdown().await;
    // SIGTERM: the recorder finishes its bag.
    drop(recorder);
    the_recorded_episode_reads_back(&bag_dir, &results);
    // SIGTERM: the view closes the episode's MCAP file.
    drop(viewer);
    let view = support::peer::foxglove_mcap(&view_dir.join("gravel-4/view.mcap"));
    assert_eq!(
        support::view::topics_and_schemas(&view["channels"]),
        support::view::expected_channels()
    );
    support::view::check_view(&view, rows.len() as u64);
    // The file holds /tf_static's frames. (It opens with them when the
    // view heard them before the episode began; over DDS on a loaded
    // machine the latched sample may arrive after the episode's start,
    // and is written then.)
    let pairs = &view["frame_pairs"];
    for pair in [["world", "tray"], ["tray", "base_link"]] {
        assert!(
            pairs.as_array().unwrap().contains(&serde_json::json!(pair)),
            "{pair:?} in the view's /tf: {pairs}"
        );
    }
    let first = results
        .iter()
        .find(|r| r.attempt == 1)
        .expect("attempt 1's result");
    let heard = cyclone.expect("grid_index").await;
    assert_eq!(
        (
            heard["grid_index"].as_i64(),
            heard["x"].as_f64(),
            heard["depth"].as_f64()
        ),
        (
            Some(first.action.grid_index as i64),
            Some(first.action.x),
            Some(first.action.depth)
        ),
        "the Cyclone peer's /scoop/chosen_action"
    );
    let (grid, scoop, planner) = grid_and_config();
    let (model, card) = checkpoint::load(
        &support::repo_root().join(CHECKPOINT),
        None,
        tch::Device::Cpu,
    )
    .unwrap();
    let actions = GridActions::from_grid(&grid);
    let local_journal = suite.dir.join("local.jsonl");
    let mut local = GridPredictor::new(
        model,
        actions,
        (card.patch.rows as usize, card.patch.cols as usize),
        64,
        Some(local_journal),
        tch::Device::Cpu,
    )
    .unwrap();
    local.start_episode("gravel-4").unwrap();
    // The last attempt was chosen on its observation with the results before it.
    for e in &support_set[..support_set.len() - 1] {
        let rgb = e.patch_rgb.clone();
        let depth = e.patch_depth.clone();
        // Earlier observations are gone; their patches travel in the journal.
        local
            .observe(
                e.observation_id,
                tile(&rgb, grid.patch_count()),
                tile(&depth, grid.patch_count()),
            )
            .unwrap();
        local
            .condition(e.attempt, e.observation_id, e.grid_index, e.volume_cm3)
            .unwrap();
    }
    // (find took the last one out of those kept.)
    let heard = [patches.kept(), vec![batch.clone()]].concat();
    let patches = support::complete_patches(&heard, batch.observation_id).unwrap();
    local
        .observe(batch.observation_id, patches.rgb, patches.depth)
        .unwrap();
    let before = local.predict(last.observation_id).unwrap();
    let map = heightmap_from_image(&heights[0], 0.004).unwrap();
    let mut rng = episode_rng(planner.random_seed, "gravel-4");
    let std = before.std_cm3();
    let s = scores(
        Policy::Ucb,
        planner.ucb_gamma,
        &ScoreInputs::Model {
            mean: &before.mean_cm3,
            std: &std,
            // The episode's B (UCB does not look at it).
            threshold_cm3: 40.0,
        },
        &grid,
        &scoop.trajectory,
        &planner.scoop_shape,
        &mut rng,
    )
    .unwrap();
    let platform = Platform::load(&suite.file.path, &support::repo_root()).unwrap();
    // What the controller could not carry out earlier was passed over.
    let excluded: std::collections::BTreeSet<usize> = results
        .iter()
        .filter(|r| {
            r.status == scoop_msgs::msg::scoop_status::UNREACHABLE && r.attempt < last.attempt
        })
        .map(|r| r.action.grid_index as usize)
        .collect();
    // The planner checked feasibility from the arm's joints then: at the
    // measurement pose, where the calibration left it before the first
    // attempt and a scoop that succeeded leaves it (and where it is now).
    // After a jam the arm was elsewhere: then only the predictions are
    // compared.
    let previous = rows.iter().find(|(a, _)| *a + 1 == last.attempt);
    let start = match previous {
        None => Some(arm_now.clone()),
        Some((_, status)) if status.starts_with("Succeeded") => Some(arm_now.clone()),
        Some(_) => None,
    };
    if let Some(start) = start {
        let planned = plan_best(
            &platform,
            &grid,
            &s,
            &excluded,
            &map,
            &scoop.trajectory,
            planner.max_plan_checks,
            Some(&start),
        )
        .unwrap();
        assert_eq!(
            chosen[0].grid_index as usize, planned.index,
            "the DDS planner chose {}, in process {}",
            chosen[0].grid_index, planned.index
        );
        assert_eq!(planned.index, last.grid_index);
    }
    let worst = before
        .mean_cm3
        .iter()
        .zip(&served.mean)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0f32, f32::max);
    let worst_std = before
        .std_cm3()
        .iter()
        .zip(&served.std)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0f32, f32::max);
    assert!(
        worst < 1e-3 && worst_std < 1e-3,
        "mean differs by {worst} cm^3, std by {worst_std}"
    );

    // Bad requests: a volume measurement away from the measurement pose
    // says why. (The arm is there after the last scoop; move it away by
    // asking perception for a capture only: the volume node must still
    // answer, and a capture succeeds.)
    let mut node = SuiteNode::new(&env, "/test", "episode_requests").unwrap();
    let capture = node
        .service_client::<CaptureObservation>(services::CAPTURE_OBSERVATION)
        .unwrap();
    let measure = node
        .service_client::<MeasureVolume>(services::MEASURE_VOLUME)
        .unwrap();
    let r = scoop_ros::runner::call(
        &node,
        &capture,
        CaptureObservationRequest::default(),
        support::DELIVERY_TIMEOUT,
        "capture",
    )
    .await
    .unwrap();
    assert!(r.success && r.observation_id > last.observation_id, "{r:?}");
    let m = scoop_ros::runner::call(
        &node,
        &measure,
        MeasureVolumeRequest {
            episode_id: "x".into(),
            attempt: 1,
        },
        support::DELIVERY_TIMEOUT,
        "measure",
    )
    .await
    .unwrap();
    // Still at the measurement pose, holding the last scoop: it measures.
    assert!(
        m.success && (m.volume_cm3 - rows_volume(&summary)).abs() < 0.1 * m.volume_cm3 + 5.0,
        "{m:?}"
    );
    drop((capture, measure));
    node.shutdown().await;
}

/// What the main job leaves out of its episode bag (launch_scripts/demo.sh).
const EPISODE_BAG_EXCLUDES: [&str; 3] = [topics::COLOR_IMAGE, topics::DEPTH_IMAGE, topics::PATCHES];

/// The recorded episode read by rosbags (tests/peers/bag_peer.py: types
/// from the bag's schemas, hashes checked, every message decoded and
/// serialized again to the same bytes) and here: its results are the
/// episode's, its chosen actions and tray maps one per attempt or more.
fn the_recorded_episode_reads_back(bag_dir: &Path, results: &[scoop_msgs::msg::ScoopResult]) {
    use std::ops::ControlFlow;
    let out = Command::new(support::peer_python())
        .arg(support::repo_root().join("tests/peers/bag_peer.py"))
        .args(["read", "--bag", bag_dir.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let lines: Vec<serde_json::Value> = String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let messages: Vec<&serde_json::Value> =
        lines.iter().filter(|l| l.get("sha256").is_some()).collect();
    for m in &messages {
        assert_eq!(
            m["sha256"], m["reserialized_sha256"],
            "rosbags re-encoded {m}"
        );
    }
    let on = |topic: &str| messages.iter().filter(|m| m["topic"] == topic).count();
    let attempts: Vec<u64> = messages
        .iter()
        .filter(|m| m["topic"] == topics::RESULT)
        .map(|m| m["fields"]["attempt"].as_u64().unwrap())
        .collect();
    let mut want: Vec<u64> = results.iter().map(|r| r.attempt as u64).collect();
    want.sort();
    assert_eq!(
        attempts, want,
        "the results in the bag, as rosbags reads them"
    );
    assert!(
        on(topics::CHOSEN_ACTION) >= results.len(),
        "{} chosen actions",
        on(topics::CHOSEN_ACTION)
    );
    assert!(on(topics::TRAY_HEIGHT_MAP) >= results.len());
    for excluded in EPISODE_BAG_EXCLUDES {
        assert_eq!(on(excluded), 0, "{excluded} left out");
    }
    let bag = scoop_bag::Bag::open(bag_dir).unwrap();
    let mut recorded = vec![];
    bag.for_each(&scoop_bag::TopicFilter::only([topics::RESULT]), |m| {
        recorded.push(scoop_bag::cdr::decode::<scoop_msgs::msg::ScoopResult>(m.data).unwrap());
        ControlFlow::Continue(())
    })
    .unwrap();
    let mut results = results.to_vec();
    results.sort_by_key(|r| r.attempt);
    assert_eq!(recorded, results, "the recorded results, value for value");
    the_recorded_episode_becomes_a_dataset(bag_dir, &results);
}

/// `scoop dataset from-bag`'s library on the recorded episode: one terrain
/// whose frame is the first observation's, and per measured scoop what the
/// simulator's dataset writer makes of the same scoop on the same
/// observation (generate::scoop_patch on the map of the observation's
/// frame), with the measured volume of its result and the true volume of
/// the simulator's truth; read back through the dataset loader.
fn the_recorded_episode_becomes_a_dataset(
    bag_dir: &Path,
    results: &[scoop_msgs::msg::ScoopResult],
) {
    use scoop_msgs::msg::scoop_status;
    use scoop_msgs::sensor_msgs::CameraInfo;
    use std::ops::ControlFlow;
    let root = support::repo_root();
    let assets = scoop_dataset::SimAssets::load(&root.join("config")).unwrap();
    let out = bag_dir.with_file_name("episode_dataset");
    let options = scoop_dataset::sessions::SessionOptions {
        split: "test".into(),
        composition: scoop_sim::recipe::Composition::Single,
        materials: vec!["gravel".into()],
    };
    let (_, terrains) = scoop_dataset::sessions::dataset_from_bags(
        &[bag_dir.to_path_buf()],
        &out,
        &assets,
        &options,
    )
    .unwrap();
    assert_eq!(terrains.len(), 1);
    let executed: Vec<&scoop_msgs::msg::ScoopResult> = results
        .iter()
        .filter(|r| r.status == scoop_status::SUCCEEDED || r.status == scoop_status::JAMMED)
        .collect();
    assert!(!executed.is_empty());
    let split = scoop_dataset::Dataset::open(&out)
        .unwrap()
        .split(scoop_dataset::Split::Test)
        .unwrap();
    assert_eq!(split.len(), executed.len());
    // The observation frames and the truths, straight from the bag.
    let bag = scoop_bag::Bag::open(bag_dir).unwrap();
    let mut frames: std::collections::HashMap<
        i64,
        (Option<Image>, Option<Image>, Option<CameraInfo>),
    > = Default::default();
    let mut truths = vec![];
    let mut pose = None;
    let filter = scoop_bag::TopicFilter::only([
        topics::OBSERVATION_COLOR,
        topics::OBSERVATION_DEPTH,
        topics::OBSERVATION_CAMERA_INFO,
        topics::SCOOP_TRUTH,
        topics::TF_STATIC,
    ]);
    bag.for_each(&filter, |m| {
        use scoop_bag::cdr::decode;
        match m.topic {
            t if t == topics::SCOOP_TRUTH => {
                truths.push(decode::<scoop_msgs::msg::ScoopTruth>(m.data).unwrap())
            }
            t if t == topics::TF_STATIC => {
                let tf: scoop_msgs::tf2_msgs::TfMessage = decode(m.data).unwrap();
                if let Some(t) = tf
                    .transforms
                    .iter()
                    .find(|t| t.child_frame_id == "camera_color_optical_frame")
                {
                    pose = Some(scoop_ros::convert::transform_from_msg(t).unwrap());
                }
            }
            t if t == topics::OBSERVATION_CAMERA_INFO => {
                let i: CameraInfo = decode(m.data).unwrap();
                let at = i.header.stamp.as_nanos();
                frames.entry(at).or_default().2 = Some(i);
            }
            t => {
                let i: Image = decode(m.data).unwrap();
                let at = i.header.stamp.as_nanos();
                let f = frames.entry(at).or_default();
                if t == topics::OBSERVATION_COLOR {
                    f.0 = Some(i);
                } else {
                    f.1 = Some(i);
                }
            }
        }
        ControlFlow::Continue(())
    })
    .unwrap();
    let pose = pose.expect("the camera on /tf_static");
    let frame_of = |id: u64| {
        let (c, d, i) = frames
            .get(&(id as i64))
            .unwrap_or_else(|| panic!("observation {id}'s frame in the bag"));
        scoop_ros::camera::frame_from_messages(
            c.as_ref().unwrap(),
            d.as_ref().unwrap(),
            i.as_ref().unwrap(),
        )
        .unwrap()
    };
    let first = frame_of(results[0].observation_id);
    assert_eq!(
        split.frame_rgb, first.rgb,
        "the terrain's frame is the first observation's"
    );
    assert_eq!(split.frame_depth.len(), first.depth.len());
    let patch = assets.perception.patch;
    let px = patch.rows * patch.cols;
    for (row, r) in executed.iter().enumerate() {
        let frame = frame_of(r.observation_id);
        let map =
            scoop_perception::TrayHeightmap::from_rgbd(&frame, &pose, &assets.perception.heightmap);
        let a = &r.action;
        let written = scoop_dataset::generate::scoop_patch(&map, (a.x, a.y, a.yaw), &patch);
        assert_eq!(
            &split.patch_rgb[row * px * 3..(row + 1) * px * 3],
            &written.rgb[..],
            "attempt {}: patch colour",
            r.attempt
        );
        assert_eq!(
            &split.patch_depth[row * px..(row + 1) * px],
            &written.depth[..],
            "attempt {}: patch depth",
            r.attempt
        );
        assert_eq!(
            split.actions[row],
            [
                a.x as f32,
                a.y as f32,
                a.yaw as f32,
                a.depth as f32,
                a.stiffness as f32
            ]
        );
        assert_eq!(split.volume_cm3[row], r.volume_cm3 as f32);
        assert_eq!(split.status[row], r.status);
    }
    // Every executed scoop has its truth, in order. The simulator reports
    // every tool motion it ran; after a jam the controller's retreat can be
    // one more, which collects nothing and is no scoop's truth. It starts
    // where the blade stopped, at times still in the soil (seen under load:
    // a 40-63 mm depth, the scoop never closed), so only what it holds says
    // it is no scoop.
    let mut row = 0;
    for t in &truths {
        if row < split.len() && split.true_volume_cm3[row] == t.volume_cm3 as f32 {
            row += 1;
        } else {
            assert!(
                t.volume_cm3 == 0.0,
                "a truth that is no executed scoop's collected something: {t:?}"
            );
        }
    }
    assert_eq!(row, split.len(), "every executed scoop's truth, in order");
    let _ = std::fs::remove_dir_all(&out);
}

/// The measured volume of the last row of a summary table.
fn rows_volume(summary: &Path) -> f64 {
    let text = std::fs::read_to_string(summary).unwrap();
    let line = text
        .lines()
        .rfind(|l| l.starts_with("| ") && !l.starts_with("| attempt"))
        .unwrap();
    line.split('|')
        .map(str::trim)
        .nth(8)
        .unwrap()
        .parse()
        .unwrap()
}

/// One patch repeated `n` times: an observation whose every patch is it.
fn tile<T: Clone>(one: &[T], n: usize) -> Vec<T> {
    let mut v = Vec::with_capacity(one.len() * n);
    for _ in 0..n {
        v.extend_from_slice(one);
    }
    v
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_model_node_killed_and_restarted_mid_episode_loses_nothing() {
    support::require_private_network();
    support::init_logging();
    let _alone = support::timing_sensitive();
    let mut suite = Suite::start(96, "single", "gravel", 4);
    // B out of reach: the episode runs its whole budget of 3.
    let episode = suite
        .scoop_command(&[
            "episode",
            "--episode-id",
            "kill-1",
            "--threshold",
            "10000",
            "--max-attempts",
            "3",
            "--timeout",
            "400",
        ])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Once the first result is journaled, kill the model node outright.
    let deadline = Instant::now() + Duration::from_secs(200);
    loop {
        assert!(Instant::now() < deadline, "no result journaled");
        if read_journal(&suite.journal()).is_ok_and(|(e, s)| e == "kill-1" && !s.is_empty()) {
            break;
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    let mut model = suite.model.take().unwrap();
    let _ = Command::new("kill")
        .args(["-KILL", &model.0.id().to_string()])
        .status();
    let _ = model.0.wait();
    std::mem::forget(model);
    std::thread::sleep(Duration::from_secs(1));
    suite.start_model();
    let out = episode.wait_with_output().unwrap();
    let text =
        String::from_utf8_lossy(&out.stdout).to_string() + &String::from_utf8_lossy(&out.stderr);
    assert!(text.contains("3 attempts without reaching B"), "{text}");
    let rows = table_rows(&text);
    assert_eq!(
        rows.iter().map(|(a, _)| *a).collect::<Vec<_>>(),
        vec![1, 2, 3],
        "{text}"
    );
    journal_holds_the_observations(&suite.journal(), "kill-1", &rows, &text);
}

/// An rclpy tool on the real Jazzy stack runs an episode through
/// RunEpisode, follows its feedback and receives the loop's topics.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_rclpy_tool_runs_an_episode_and_sees_the_loop() {
    support::require_private_network();
    support::init_logging();
    let _alone = support::timing_sensitive();
    let suite = Suite::start(98, "single", "gravel", 4);
    let mut peer = scoop_system_tests::rclpy::rclpy_peer(
        suite.domain,
        &[
            "episode",
            "--episode-id",
            "rclpy-1",
            "--threshold",
            "40",
            "--max-attempts",
            "10",
        ],
    );
    let deadline = Instant::now() + Duration::from_secs(420);
    let mut lines = vec![];
    let episode = loop {
        assert!(
            Instant::now() < deadline,
            "no episode result; lines: {lines:?}"
        );
        let Some(line) = peer.next_within(Duration::from_secs(30)).await else {
            continue;
        };
        assert!(line.get("error").is_none(), "{line}; lines: {lines:?}");
        if let Some(e) = line.get("episode") {
            break e.clone();
        }
        lines.push(line);
    };
    assert_eq!(episode["success"], true, "{episode}");
    let attempts = episode["attempts"].as_u64().unwrap();
    let results = episode["results"].as_array().unwrap();
    assert_eq!(results.len() as u64, attempts);
    let of = |key: &str| {
        lines
            .iter()
            .filter_map(|l| l.get(key))
            .cloned()
            .collect::<Vec<_>>()
    };
    // Feedback after every attempt, matching the result table.
    let feedback = of("feedback");
    assert!(!feedback.is_empty(), "{lines:?}");
    for f in &feedback {
        let a = f["attempt"].as_u64().unwrap();
        assert!((1..=attempts).contains(&a));
        assert_eq!(f["grid_index"], results[a as usize - 1]["grid_index"]);
    }
    // The chosen action of the last attempt, predictions for every action,
    // each result of the episode.
    let chosen = of("chosen_action");
    assert_eq!(
        chosen.last().unwrap()["grid_index"],
        results.last().unwrap()["grid_index"]
    );
    let predictions = of("predictions");
    assert!(
        predictions
            .iter()
            .any(|p| p["episode_id"] == "rclpy-1" && p["n"] == 11520 && p["n_std"] == 11520),
        "{predictions:?}"
    );
    let scoop_results: Vec<_> = of("scoop_result")
        .into_iter()
        .filter(|r| r["episode_id"] == "rclpy-1")
        .collect();
    let seen: Vec<u64> = scoop_results
        .iter()
        .map(|r| r["attempt"].as_u64().unwrap())
        .collect();
    assert_eq!(
        seen,
        (1..=attempts).collect::<Vec<_>>(),
        "{scoop_results:?}"
    );
}
