//! One episode: capture, predict, score, plan, execute, measure, record,
//! until a scoop reaches B or the budget runs out. The steps that touch
//! the world are a `ScoopLoop`: over DDS in the planner node (services,
//! actions, topics), on the simulator in process for the experiments.

use rand_chacha::ChaCha8Rng;
use scoop_controller::Platform;
use scoop_core::{ActionGrid, ScoopRecord, ScoopStatus, ScoopTrajectoryParams};
use scoop_perception::TrayHeightmap;

use crate::config::PlannerConfig;
use crate::scoring::{
    episode_rng, plan_best, scores, PlanError, PlannedScoop, Policy, ScoreInputs,
};

/// Something the loop could not do at all (transport, a node missing);
/// a scoop that fails is a result, not an error.
#[derive(Debug, thiserror::Error)]
pub enum LoopError {
    #[error("{step}: {reason}")]
    Step { step: &'static str, reason: String },
    #[error(transparent)]
    Plan(#[from] PlanError),
    #[error("cancelled")]
    Cancelled,
}

impl LoopError {
    pub fn step(step: &'static str, reason: impl std::fmt::Display) -> Self {
        Self::Step {
            step,
            reason: reason.to_string(),
        }
    }
}

/// An observation as the planner needs it: its id (the model's patches
/// carry the same) and the tray's height map.
pub struct Observed {
    pub observation_id: u64,
    pub map: TrayHeightmap,
    /// s of the capture spent before the frame existed (rendering it in
    /// process; over DDS the wait for a frame stamped after the request):
    /// the camera's, not the decision's.
    pub frame_s: f64,
}

/// The model's predictive distribution over the grid.
pub struct Predicted {
    pub mean: Vec<f32>,
    pub std: Vec<f32>,
}

/// The world side of an episode.
#[allow(async_fn_in_trait)]
pub trait ScoopLoop {
    /// A new episode (`goal.episode_id`): the model's support set starts
    /// empty.
    async fn start(&mut self, goal: &EpisodeGoal) -> Result<(), LoopError>;
    /// A fresh observation for `attempt`, taken with the arm out of the
    /// camera's view. `complete`: the model must be sent every patch, not
    /// only those changed since the last observation (it missed that one).
    async fn capture(&mut self, attempt: u32, complete: bool) -> Result<Observed, LoopError>;
    /// Predictions for `observation_id` conditioned on exactly
    /// `support_size` results of `episode_id`; `None` if none came within
    /// the loop's wait (a model node that was down when the observation
    /// was published never predicts it: the episode captures anew).
    async fn predict(
        &mut self,
        episode_id: &str,
        observation_id: u64,
        support_size: usize,
    ) -> Result<Option<Predicted>, LoopError>;
    /// The arm's joints now (the controller plans its transfer from them),
    /// if known.
    async fn arm_joints(&mut self) -> Result<Option<Vec<f64>>, LoopError>;
    /// Executes the planned scoop; how it ended and why.
    async fn execute(&mut self, planned: &PlannedScoop)
        -> Result<(ScoopStatus, String), LoopError>;
    /// cm^3 the scoop holds, or why it could not be measured.
    async fn measure(
        &mut self,
        episode_id: &str,
        attempt: u32,
    ) -> Result<Result<f64, String>, LoopError>;
    /// The attempt's result, for the model (and anyone listening).
    async fn record(&mut self, record: &ScoopRecord) -> Result<(), LoopError>;
    /// Called after every attempt with what was decided and why (feedback,
    /// score maps, reports).
    async fn attempted(&mut self, _report: &AttemptReport<'_>) {}
}

/// What an episode is asked to do.
#[derive(Clone, Debug, PartialEq)]
pub struct EpisodeGoal {
    pub episode_id: String,
    pub threshold_cm3: f64,
    pub max_attempts: u32,
    pub policy: Policy,
    pub ucb_gamma: f64,
}

/// One attempt as it happened, for feedback, maps and reports.
pub struct AttemptReport<'a> {
    pub record: &'a ScoopRecord,
    pub scores: &'a [f64],
    pub planned: Option<&'a PlannedScoop>,
    pub map: &'a TrayHeightmap,
    pub timings: &'a AttemptTimings,
}

impl AttemptReport<'_> {
    /// Better-scoring actions the arm could not carry out this attempt.
    pub fn excluded(&self) -> Vec<usize> {
        self.planned
            .map(|p| p.rejected.iter().map(|(i, _)| *i).collect())
            .unwrap_or_default()
    }

    /// The attempt's score map as the planner publishes it: infeasible
    /// actions left out, the chosen one ringed.
    pub fn score_map(&self, grid: &ActionGrid) -> crate::score_map::ScoreMap {
        crate::score_map::score_map(
            grid,
            self.scores,
            &self.excluded(),
            self.planned.map(|p| p.index),
            crate::score_map::SCALE,
        )
    }
}

/// Seconds each step of an attempt took (wall clock). Capture to the end
/// of planning is the decision latency: frame to chosen action.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct AttemptTimings {
    /// Until the fresh frame existed (see `Observed::frame_s`).
    pub frame_s: f64,
    /// From the frame to the observation: tray map, patches (and, over
    /// DDS, the service reply and the height map's delivery).
    pub capture_s: f64,
    /// The predictions (over DDS: the PatchBatch to the model node, its
    /// grid prediction, the predictions back).
    pub predict_s: f64,
    /// Scores and feasibility in score order.
    pub plan_s: f64,
    pub execute_s: f64,
    pub measure_s: f64,
    /// Candidates checked before one passed.
    pub plan_checks: usize,
    /// The better-scoring candidates passed over, by why.
    pub refusals: crate::scoring::RefusalCounts,
}

impl AttemptTimings {
    /// Camera frame to chosen action.
    pub fn decision_s(&self) -> f64 {
        self.capture_s + self.predict_s + self.plan_s
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct EpisodeOutcome {
    pub success: bool,
    pub records: Vec<ScoopRecord>,
    /// Per attempt, in the order of `records`.
    pub timings: Vec<AttemptTimings>,
    pub message: String,
}

impl EpisodeOutcome {
    pub fn best_volume_cm3(&self) -> f64 {
        self.records
            .iter()
            .map(|r| r.volume_cm3)
            .fold(0.0, f64::max)
    }
}

/// Results the model conditions on.
pub fn support_size(records: &[ScoopRecord]) -> usize {
    records.iter().filter(|r| r.status.is_observation()).count()
}

/// The grid actions that would meet again what stopped `jammed`.
pub fn stopped_by(
    grid: &ActionGrid,
    jammed: &scoop_core::Action,
    params: &ScoopTrajectoryParams,
    rule: &crate::config::StoppedGround,
) -> Vec<usize> {
    (0..grid.len())
        .filter(|&i| {
            grid.action(i)
                .is_some_and(|a| rule.meets_again(jammed, &a, params.drag_length))
        })
        .collect()
}

/// Runs `goal` to its end over `world`.
pub async fn run_episode<L: ScoopLoop>(
    world: &mut L,
    platform: &Platform,
    grid: &ActionGrid,
    params: &ScoopTrajectoryParams,
    config: &PlannerConfig,
    goal: &EpisodeGoal,
) -> Result<EpisodeOutcome, LoopError> {
    let mut rng: ChaCha8Rng = episode_rng(config.random_seed, &goal.episode_id);
    world.start(goal).await?;
    let mut records: Vec<ScoopRecord> = Vec::new();
    // What the controller could not carry out from where the arm was:
    // choosing it again would fail the same way.
    let mut unreachable = std::collections::BTreeSet::new();
    // Grid actions that would meet again what stopped an earlier scoop
    // (`PlannerConfig::stopped_ground`).
    let mut stopped_ground = std::collections::BTreeSet::new();
    let mut timings: Vec<AttemptTimings> = Vec::new();
    for attempt in 1..=goal.max_attempts {
        let mut t = AttemptTimings::default();
        let mut captures = 0;
        let (observed, predicted) = loop {
            captures += 1;
            let clock = std::time::Instant::now();
            let observed = world.capture(attempt, captures > 1).await?;
            t.frame_s = observed.frame_s;
            t.capture_s = (clock.elapsed().as_secs_f64() - observed.frame_s).max(0.0);
            if !goal.policy.uses_model() {
                break (observed, None);
            }
            let clock = std::time::Instant::now();
            let predicted = world
                .predict(
                    &goal.episode_id,
                    observed.observation_id,
                    support_size(&records),
                )
                .await?;
            t.predict_s += clock.elapsed().as_secs_f64();
            match predicted {
                Some(p) => break (observed, Some(p)),
                None if captures < config.prediction_captures => log::warn!(
                    "attempt {attempt}: no predictions for observation {}; capturing anew",
                    observed.observation_id
                ),
                None => {
                    return Err(LoopError::step(
                        "predict",
                        format!(
                            "no predictions on {} results of {:?} for {captures} observations in a row: is the model node running?",
                            support_size(&records),
                            goal.episode_id
                        ),
                    ))
                }
            }
        };
        let clock = std::time::Instant::now();
        let inputs = match (&predicted, goal.policy) {
            (Some(p), _) => ScoreInputs::Model {
                mean: &p.mean,
                std: &p.std,
                threshold_cm3: goal.threshold_cm3,
            },
            (None, Policy::VolMax) => ScoreInputs::Map(&observed.map),
            (None, _) => ScoreInputs::None,
        };
        let s = scores(
            goal.policy,
            goal.ucb_gamma,
            &inputs,
            grid,
            params,
            &config.scoop_shape,
            &mut rng,
        )?;
        let joints = world.arm_joints().await?;
        let plan = |excluded: &std::collections::BTreeSet<usize>| {
            plan_best(
                platform,
                grid,
                &s,
                excluded,
                &observed.map,
                params,
                config.max_plan_checks,
                joints.as_deref(),
            )
        };
        let planned = match plan(&unreachable.union(&stopped_ground).copied().collect()) {
            Err(PlanError::NothingFeasible { .. }) if !stopped_ground.is_empty() => {
                log::warn!(
                    "attempt {attempt}: nothing to plan off the ground earlier scoops were stopped on; trying it again"
                );
                plan(&unreachable)
            }
            other => other,
        };
        let planned = match planned {
            Ok(p) => p,
            Err(e) => {
                // The same terrain and scores would fail the same way again.
                return Ok(EpisodeOutcome {
                    success: false,
                    records,
                    timings,
                    message: format!("attempt {attempt}: {e}"),
                });
            }
        };
        t.plan_s = clock.elapsed().as_secs_f64();
        t.plan_checks = planned.checks;
        t.refusals = crate::scoring::RefusalCounts::of(planned.rejected.iter().map(|(_, r)| r));
        let clock = std::time::Instant::now();
        let (status, reason) = world.execute(&planned).await?;
        t.execute_s = clock.elapsed().as_secs_f64();
        let clock = std::time::Instant::now();
        if status == ScoopStatus::Unreachable {
            unreachable.insert(planned.index);
        }
        if status == ScoopStatus::Jammed && config.stopped_ground.avoid {
            stopped_ground.extend(stopped_by(
                grid,
                &planned.action,
                params,
                &config.stopped_ground,
            ));
        }
        let (status, volume_cm3, reason) = match status {
            ScoopStatus::Succeeded => match world.measure(&goal.episode_id, attempt).await? {
                Ok(v) => (ScoopStatus::Succeeded, v, reason),
                Err(why) => (ScoopStatus::MeasurementFailed, 0.0, why),
            },
            // A jammed blade lifted nothing; the rest scooped nothing.
            other => (other, 0.0, reason),
        };
        t.measure_s = clock.elapsed().as_secs_f64();
        let (mean, std) = match &predicted {
            Some(p) => (p.mean[planned.index] as f64, p.std[planned.index] as f64),
            None => (f64::NAN, f64::NAN),
        };
        let record = ScoopRecord {
            episode_id: goal.episode_id.clone(),
            attempt,
            observation_id: observed.observation_id,
            action: planned.action.clone(),
            predicted_mean_cm3: mean,
            predicted_std_cm3: std,
            volume_cm3,
            status,
            reason,
        };
        world.record(&record).await?;
        world
            .attempted(&AttemptReport {
                record: &record,
                scores: &s,
                planned: Some(&planned),
                map: &observed.map,
                timings: &t,
            })
            .await;
        timings.push(t);
        let reached = status == ScoopStatus::Succeeded && volume_cm3 >= goal.threshold_cm3;
        records.push(record);
        if reached {
            return Ok(EpisodeOutcome {
                success: true,
                timings,
                message: format!(
                    "attempt {attempt} scooped {volume_cm3:.1} cm^3 >= B = {:.1} cm^3",
                    goal.threshold_cm3
                ),
                records,
            });
        }
    }
    let best = records.iter().map(|r| r.volume_cm3).fold(0.0, f64::max);
    Ok(EpisodeOutcome {
        success: false,
        timings,
        message: format!(
            "{} attempts without reaching B = {:.1} cm^3 (best {best:.1} cm^3)",
            records.len(),
            goal.threshold_cm3
        ),
        records,
    })
}

/// Where each attempt's time went, as Markdown (ms).
pub fn timings_markdown(timings: &[AttemptTimings]) -> String {
    let mut s = String::from(
        "| attempt | frame (ms) | capture (ms) | predict (ms) | plan (ms) | checks | decision (ms) | execute (s) | measure (ms) |\n|---|---|---|---|---|---|---|---|---|\n",
    );
    for (i, t) in timings.iter().enumerate() {
        s.push_str(&format!(
            "| {} | {:.0} | {:.0} | {:.0} | {:.0} | {} | {:.0} | {:.1} | {:.0} |\n",
            i + 1,
            1e3 * t.frame_s,
            1e3 * t.capture_s,
            1e3 * t.predict_s,
            1e3 * t.plan_s,
            t.plan_checks,
            1e3 * t.decision_s(),
            t.execute_s,
            1e3 * t.measure_s
        ));
    }
    s
}

/// The per-attempt table, as Markdown.
pub fn attempts_markdown(records: &[ScoopRecord]) -> String {
    let mut s = String::from(
        "| attempt | x (m) | y (m) | yaw (deg) | depth (m) | stiffness | predicted (cm^3) | measured (cm^3) | status |\n|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in records {
        let a = &r.action;
        let predicted = if r.predicted_mean_cm3.is_finite() {
            format!("{:.1} +- {:.1}", r.predicted_mean_cm3, r.predicted_std_cm3)
        } else {
            "-".into()
        };
        let status = if r.reason.is_empty() {
            format!("{:?}", r.status)
        } else {
            format!("{:?}: {}", r.status, r.reason)
        };
        s.push_str(&format!(
            "| {} | {:.2} | {:.2} | {:.0} | {:.3} | {} | {} | {:.1} | {} |\n",
            r.attempt,
            a.x,
            a.y,
            a.yaw.to_degrees(),
            a.depth,
            a.stiffness.name(),
            predicted,
            r.volume_cm3,
            status
        ));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use scoop_core::config::load_yaml_section;
    use scoop_core::ScoopConfig;

    /// A flat tray whose model answers only some observations.
    struct Flaky {
        answered: Box<dyn Fn(u64) -> bool>,
        next_observation: u64,
        captured: Vec<(u32, u64)>,
        complete: Vec<bool>,
        recorded: Vec<(u32, u64)>,
        actions: usize,
        /// How every scoop ends.
        ends: ScoopStatus,
    }

    impl ScoopLoop for Flaky {
        async fn start(&mut self, _: &EpisodeGoal) -> Result<(), LoopError> {
            Ok(())
        }
        async fn capture(&mut self, attempt: u32, complete: bool) -> Result<Observed, LoopError> {
            self.complete.push(complete);
            self.next_observation += 1;
            self.captured.push((attempt, self.next_observation));
            Ok(Observed {
                observation_id: self.next_observation,
                map: crate::scoring::flat_tray_map(0.1),
                frame_s: 0.0,
            })
        }
        async fn predict(
            &mut self,
            _: &str,
            observation_id: u64,
            _: usize,
        ) -> Result<Option<Predicted>, LoopError> {
            Ok((self.answered)(observation_id).then(|| Predicted {
                mean: vec![10.0; self.actions],
                std: vec![1.0; self.actions],
            }))
        }
        async fn arm_joints(&mut self) -> Result<Option<Vec<f64>>, LoopError> {
            Ok(None)
        }
        async fn execute(&mut self, _: &PlannedScoop) -> Result<(ScoopStatus, String), LoopError> {
            Ok((self.ends, String::new()))
        }
        async fn measure(&mut self, _: &str, _: u32) -> Result<Result<f64, String>, LoopError> {
            Ok(Ok(5.0))
        }
        async fn record(&mut self, r: &ScoopRecord) -> Result<(), LoopError> {
            self.recorded.push((r.attempt, r.observation_id));
            Ok(())
        }
    }

    fn run(answered: impl Fn(u64) -> bool + 'static) -> (Result<EpisodeOutcome, LoopError>, Flaky) {
        run_with(answered, ScoopStatus::Succeeded, 2, |_| {})
    }

    fn run_with(
        answered: impl Fn(u64) -> bool + 'static,
        ends: ScoopStatus,
        max_attempts: u32,
        configure: impl Fn(&mut PlannerConfig),
    ) -> (Result<EpisodeOutcome, LoopError>, Flaky) {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let platform =
            Platform::load(&root.join("config/platforms/uiuc_ur5e.yaml"), &root).unwrap();
        let scoop = ScoopConfig::paper_defaults();
        let grid = ActionGrid::new(&scoop.action_grid, &scoop.stiffness).unwrap();
        let mut config: PlannerConfig =
            load_yaml_section(&root.join("config/loop.yaml"), "planner").unwrap();
        assert_eq!(config.prediction_captures, 3);
        configure(&mut config);
        let mut world = Flaky {
            answered: Box::new(answered),
            next_observation: 0,
            captured: vec![],
            complete: vec![],
            recorded: vec![],
            actions: grid.len(),
            ends,
        };
        let goal = EpisodeGoal {
            episode_id: "flaky".into(),
            threshold_cm3: 100.0,
            max_attempts,
            policy: Policy::Ucb,
            ucb_gamma: 2.0,
        };
        let outcome = futures::executor::block_on(run_episode(
            &mut world,
            &platform,
            &grid,
            &scoop.trajectory,
            &config,
            &goal,
        ));
        (outcome, world)
    }

    #[test]
    fn an_observation_the_model_never_predicts_is_captured_anew_within_the_budget() {
        // Observations 1 and 2 go unanswered (a model node restarting).
        let (outcome, world) = run(|id| id > 2);
        let outcome = outcome.unwrap();
        assert_eq!(outcome.records.len(), 2, "{}", outcome.message);
        assert_eq!(world.captured, vec![(1, 1), (1, 2), (1, 3), (2, 4)]);
        // A capture after an unanswered one asks for every patch.
        assert_eq!(world.complete, vec![false, true, true, false]);
        // Each result names the observation its action was chosen on.
        assert_eq!(world.recorded, vec![(1, 3), (2, 4)]);

        // Never answered: the attempt gives up after three captures.
        let (outcome, world) = run(|_| false);
        let e = outcome
            .err()
            .expect("no predictions is an error")
            .to_string();
        assert!(e.contains("for 3 observations in a row"), "{e}");
        assert_eq!(world.captured.len(), 3);
        assert!(world.recorded.is_empty());
    }

    #[test]
    fn after_a_jam_the_episode_passes_over_the_ground_that_stopped_the_arm() {
        let scoop = ScoopConfig::paper_defaults();
        let drag = scoop.trajectory.drag_length;
        let tolerance = 0.005;
        // The rule as its doc states it, written out here to check the
        // code against: the same ground, at least as deep less the tolerance.
        let meets_again = |jammed: &scoop_core::Action, a: &scoop_core::Action| {
            a.depth >= jammed.depth - tolerance
                && scoop_core::toolpath::sweep_the_same_ground(jammed, a, drag)
        };
        // Every scoop jams and every action scores alike: without the rule
        // the loop chooses the same action again and again.
        let (kept, _) = run_with(
            |_| true,
            ScoopStatus::Jammed,
            3,
            |c| c.stopped_ground.avoid = false,
        );
        let kept = kept.unwrap();
        let first = &kept.records[0].action;
        assert!(kept
            .records
            .iter()
            .all(|r| r.action.grid_index == first.grid_index));
        let (avoided, _) = run_with(
            |_| true,
            ScoopStatus::Jammed,
            3,
            |c| {
                assert!(
                    c.stopped_ground.avoid,
                    "config/loop.yaml avoids stopped ground"
                );
                c.stopped_ground.depth_tolerance_m = tolerance;
            },
        );
        let records = avoided.unwrap().records;
        assert_eq!(records.len(), 3);
        assert_eq!(records[0].action, *first);
        for (k, r) in records.iter().enumerate() {
            for earlier in &records[..k] {
                let (e, a) = (&earlier.action, &r.action);
                assert!(
                    !meets_again(e, a),
                    "attempt {} meets again what stopped attempt {}: {a:?} after {e:?}",
                    r.attempt,
                    earlier.attempt
                );
            }
        }
        // What the rule passes over: the same ground at least as deep,
        // not shallower scoops there nor the same depth elsewhere.
        let grid = ActionGrid::new(&scoop.action_grid, &scoop.stiffness).unwrap();
        let rule = crate::StoppedGround {
            avoid: true,
            depth_tolerance_m: tolerance,
        };
        let stopped: std::collections::BTreeSet<usize> =
            stopped_by(&grid, first, &scoop.trajectory, &rule)
                .into_iter()
                .collect();
        assert!(stopped.contains(&first.grid_index.unwrap()));
        for i in 0..grid.len() {
            let a = grid.action(i).unwrap();
            assert_eq!(stopped.contains(&i), meets_again(first, &a), "{a:?}");
        }
        assert!(
            stopped.len() < grid.len() / 4,
            "{} of {}",
            stopped.len(),
            grid.len()
        );
    }
}
