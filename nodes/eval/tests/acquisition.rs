//! The deployment's acquisition: UCB and Reach choose differently where
//! they should, SL stays greedy, a policy without a model is refused, and
//! the replayed stopped-ground rule passes over a jam's ground.

use scoop_core::{Action, Stiffness};
use scoop_eval::experiments::{deploy, Acquisition, StoppedGroundReplay, TestTerrain};
use scoop_model::data::ScoopInputs;
use scoop_model::{Method, ModelConfig, ModelFile, Prediction, QueryBatch, Support, VolumeModel};
use scoop_planner::Policy;
use tch::{nn, Device, Kind, Tensor};

/// The same mean and std per scoop whatever the support.
struct Table {
    method: Method,
    config: ModelConfig,
    vs: nn::VarStore,
    mean: Vec<f32>,
    std: Vec<f32>,
}

impl VolumeModel for Table {
    fn method(&self) -> Method {
        self.method
    }
    scoop_model::store_accessors!();
    fn predict(
        &self,
        _: &QueryBatch,
        _: &Support,
    ) -> Result<Prediction, scoop_model::model::ModelError> {
        Ok(Prediction {
            mean_cm3: self.mean.clone(),
            variance_cm6: self.std.iter().map(|s| s * s).collect(),
        })
    }
    fn patch_features(&self, _: &Tensor) -> Option<Tensor> {
        None
    }
}

fn table(method: Method) -> Table {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/model.yaml");
    Table {
        method,
        config: ModelFile::load(&root).unwrap().model,
        vs: nn::VarStore::new(Device::Cpu),
        // Scoop 0: probably short of B = 100 but may overshoot it; scoop 1:
        // surely just over it; scoop 2: nothing.
        mean: vec![80.0, 110.0, 10.0],
        std: vec![30.0, 1.0, 1.0],
    }
}

/// Inputs of `n` scoops; the tables ignore them.
fn blank_inputs(n: i64) -> ScoopInputs {
    let zeros = |shape: &[i64]| Tensor::zeros(shape, (Kind::Float, Device::Cpu));
    ScoopInputs {
        patches: zeros(&[n, 4, 2, 2]),
        action: zeros(&[n, 2]),
        location: zeros(&[n, 3]),
    }
}

fn terrain() -> TestTerrain {
    TestTerrain {
        name: "two ways".into(),
        composition: "single".into(),
        inputs: blank_inputs(3),
        volume_cm3: vec![50.0, 120.0, 0.0],
        actions: vec![],
        jammed: vec![],
        threshold_cm3: 100.0,
        successes: 1,
        scoopable: true,
    }
}

#[test]
fn reach_takes_the_sure_scoop_over_b_where_ucb_takes_the_hopeful_one() {
    let t = terrain();
    let reach = Acquisition {
        adaptive: Policy::Reach,
        gamma: 2.0,
    };
    // UCB: 80 + 2 x 30 = 140 beats 112, so it tries scoop 0 first.
    let ucb = deploy(&table(Method::Kcmd), &t, Acquisition::PAPER, None).unwrap();
    assert_eq!((ucb.attempts, &ucb.chosen[..]), (2, &[0, 1][..]));
    // Reach: scoop 1 is over B with near certainty.
    let r = deploy(&table(Method::Kcmd), &t, reach, None).unwrap();
    assert_eq!((r.attempts, &r.chosen[..]), (1, &[1][..]));
    // SL stays greedy on the mean whatever the acquisition.
    let sl = deploy(&table(Method::Sl), &t, reach, None).unwrap();
    assert_eq!(sl.chosen[..], [1]);
    let e = deploy(
        &table(Method::Kcmd),
        &t,
        Acquisition {
            adaptive: Policy::VolMax,
            gamma: 2.0,
        },
        None,
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("policy volmax does not score with a model"),
        "{e}"
    );
}

/// SL's table over four scoops: 0 jams, 1 sweeps its ground as deep, 2 the
/// same ground 3 cm shallower, 3 elsewhere reaches B.
fn jamming_terrain() -> (Table, TestTerrain) {
    let mut sl = table(Method::Sl);
    sl.mean = vec![100.0, 90.0, 80.0, 70.0];
    sl.std = vec![0.0; 4];
    let at = |x: f64, depth: f64| Action::with_paper_gains(x, 0.3, 0.0, depth, Stiffness::Hard);
    let t = TestTerrain {
        name: "a jam".into(),
        composition: "single".into(),
        inputs: blank_inputs(4),
        volume_cm3: vec![0.0, 0.0, 10.0, 120.0],
        actions: vec![
            at(0.40, 0.06),
            at(0.41, 0.06),
            at(0.40, 0.03),
            at(0.70, 0.06),
        ],
        jammed: vec![true, true, false, false],
        threshold_cm3: 100.0,
        successes: 1,
        scoopable: true,
    };
    (sl, t)
}

fn replay(avoid: bool) -> StoppedGroundReplay {
    let config = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config");
    StoppedGroundReplay::load(&config, avoid).unwrap()
}

#[test]
fn the_replayed_rule_passes_over_a_jams_ground_at_least_as_deep() {
    let (sl, t) = jamming_terrain();
    let paper = deploy(&sl, &t, Acquisition::PAPER, None).unwrap();
    assert_eq!(paper.chosen, [0, 1, 2, 3]);
    // The config's rule: the drag of scoop.yaml, 5 mm of depth tolerance.
    let rule = replay(true);
    assert_eq!(
        (rule.drag_length_m, rule.rule.depth_tolerance_m),
        (0.06, 0.005)
    );
    let avoided = deploy(&sl, &t, Acquisition::PAPER, Some(rule)).unwrap();
    assert_eq!((avoided.attempts, &avoided.chosen[..]), (3, &[0, 2, 3][..]));
    // A rule that keeps the ground is the paper's protocol.
    let kept = deploy(&sl, &t, Acquisition::PAPER, Some(replay(false))).unwrap();
    assert_eq!(kept.chosen, paper.chosen);
    let md = scoop_eval::report::stopped_ground_replayed(Some(rule));
    assert!(
        md.contains("within 6 cm") && md.contains("less 5 mm"),
        "{md}"
    );
    assert!(scoop_eval::report::stopped_ground_replayed(Some(replay(false))).is_empty());
}

#[test]
fn with_nothing_else_left_the_stopped_ground_is_tried_again() {
    let (mut sl, mut t) = jamming_terrain();
    // Only the jam and the scoop over its ground; the second reaches B.
    t.volume_cm3 = vec![0.0, 120.0];
    t.actions.truncate(2);
    t.jammed.truncate(2);
    t.inputs = blank_inputs(2);
    sl.mean.truncate(2);
    sl.std.truncate(2);
    let d = deploy(&sl, &t, Acquisition::PAPER, Some(replay(true))).unwrap();
    assert_eq!(d.chosen, [0, 1]);
    // A terrain without its scoops' actions cannot replay the rule.
    t.actions.clear();
    let e = deploy(&sl, &t, Acquisition::PAPER, Some(replay(true)))
        .unwrap_err()
        .to_string();
    assert!(e.contains("0 actions and 2 jams for 2 scoops"), "{e}");
}
