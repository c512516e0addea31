//! `scoop eval execution-gap`: recorded scoops run again through the
//! dataset's executor and through the controller driving the simulated arm.

mod common;

use common::root;
use scoop_dataset::Split;
use scoop_eval::execution_gap::{run, write_reports, GapOptions};

/// Four scoops of each test terrain, both ways: every drawn scoop is
/// accounted for, a run is deterministic, the executed ones agree in the
/// aggregate (seen on 220 scoops of the full test split: jams 0.06 and
/// 0.06, 33.4 and 36.4 cm^3; here about 30 scoops, so the bounds are wide
/// but a loop that lost half its take, or jammed on every hard scoop,
/// fails them), and the reports hold every row.
#[test]
fn recorded_scoops_run_both_ways_agree_and_are_reported() {
    let out = std::env::temp_dir().join(format!("scoop_execution_gap_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let data = out.join("data");
    // As `scoop dataset generate` collects: scoops the arm can plan.
    common::test_split(&data, 5, true);
    let options = GapOptions {
        data,
        split: Split::Test,
        config_dir: root().join("config"),
        platform: root().join("config/platforms/uiuc_ur5e.yaml"),
        scoops_per_terrain: 4,
        executor_draws: 2,
        seed: 3,
        progress: false,
    };
    let first = run(&options).unwrap();
    assert_eq!(first.rows.len() + first.unplanned, 16 * 4);
    let again = run(&options).unwrap();
    let key = |r: &scoop_eval::execution_gap::GapRow| {
        (
            r.terrain.clone(),
            r.action.x,
            r.loop_status,
            r.loop_cm3,
            r.executor_cm3,
        )
    };
    assert_eq!(
        first.rows.iter().map(key).collect::<Vec<_>>(),
        again.rows.iter().map(key).collect::<Vec<_>>()
    );
    let executed = first.executed();
    assert!(
        executed.len() >= 15,
        "{} of {} reached the soil",
        executed.len(),
        first.rows.len()
    );
    let n = executed.len() as f64;
    let executor: f64 = executed.iter().map(|r| r.executor_cm3).sum::<f64>() / n;
    let over_the_loop: f64 = executed.iter().map(|r| r.loop_cm3).sum::<f64>() / n;
    assert!(
        (over_the_loop - executor).abs() < 0.5 * executor,
        "executor {executor:.1} cm^3, loop {over_the_loop:.1} cm^3"
    );
    let jammed = |f: &dyn Fn(&&scoop_eval::execution_gap::GapRow) -> f64| {
        executed.iter().map(f).sum::<f64>() / n
    };
    let (executor_jams, loop_jams) = (
        jammed(&|r| r.executor_jammed),
        jammed(&|r| f64::from(u8::from(r.loop_status == scoop_core::ScoopStatus::Jammed))),
    );
    assert!(
        (executor_jams - loop_jams).abs() < 0.25,
        "jammed: executor {executor_jams:.2}, loop {loop_jams:.2}"
    );

    let reports = out.join("reports");
    let md = write_reports(&first, &options, &reports).unwrap();
    assert!(md.contains("| all | all | "), "{md}");
    let csv = std::fs::read_to_string(reports.join("execution_gap.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + first.rows.len());

    // Bad input is refused by name.
    let none = GapOptions {
        executor_draws: 0,
        ..options
    };
    let e = run(&none).unwrap_err().to_string();
    assert!(e.contains("executor_draws"), "{e}");
    let _ = std::fs::remove_dir_all(&out);
}
