//! `scoop execute`: plan one grid action on a platform and send it to the
//! controller node as an ExecuteScoop goal, printing feedback and result
//! (what the planner node will do for every attempt).

use std::path::PathBuf;
use std::time::Duration;

use anyhow::{Context, Result};
use futures::StreamExt;
use scoop_controller::{interfaces, Platform};
use scoop_msgs::action::{ExecuteScoop, ExecuteScoopGoal};
use scoop_msgs::builtin_interfaces::Time;
use scoop_msgs::std_msgs::Header;
use scoop_ros::names::{actions, frames};
use scoop_ros::{convert, RosEnvironment, ShutdownSignal, SuiteNode};

use crate::ConfigArgs;

#[derive(clap::Args, Debug)]
pub struct ExecuteArgs {
    #[command(flatten)]
    config: ConfigArgs,
    /// Platform file: the trajectory is planned for this arm and placement.
    #[arg(long, default_value = "config/platforms/uiuc_ur5e.yaml")]
    platform: PathBuf,
    /// Grid index of the action (`scoop grid` lists them).
    #[arg(long)]
    index: usize,
    /// Surface height under the action's start point, tray frame (m);
    /// default: the platform's nominal surface.
    #[arg(long)]
    surface: Option<f64>,
    /// Give up after this many seconds.
    #[arg(long, default_value_t = 120.0)]
    timeout: f64,
    /// ExecuteScoop action name.
    #[arg(long, default_value = actions::EXECUTE_SCOOP)]
    action: String,
}

pub fn execute(args: ExecuteArgs) -> Result<()> {
    let (scoop, grid) = args.config.load()?;
    let platform = Platform::load(&args.platform, std::path::Path::new("."))?;
    let action = grid.action(args.index).with_context(|| {
        format!(
            "--index {}: the grid has {} actions",
            args.index,
            grid.len()
        )
    })?;
    let surface = args.surface.unwrap_or(platform.config.nominal_surface);
    let planned = platform
        .timed_trajectory(&action, surface, &scoop.trajectory)
        .with_context(|| {
            format!(
                "action {} is not feasible on {}",
                args.index, platform.config.name
            )
        })?;
    println!(
        "action {}: x {:.3} y {:.3} yaw {:.0} deg depth {:.3} m, {} poses over {:.1} s on {}",
        args.index,
        action.x,
        action.y,
        action.yaw.to_degrees(),
        action.depth,
        planned.poses.len(),
        planned.duration(),
        platform.config.name
    );
    let goal = ExecuteScoopGoal {
        trajectory: interfaces::trajectory_msg(
            &planned,
            &convert::action_to_msg(&action),
            Header::new(Time::now(), frames::TRAY),
        ),
    };
    crate::runtime()?.block_on(async move {
        let env = RosEnvironment::from_env()?;
        let mut node = SuiteNode::new(&env, "/scoop", &format!("execute_{}", std::process::id()))?;
        let client = node.action_client::<ExecuteScoop>(&args.action)?;
        let shutdown = ShutdownSignal::from_os_signals()?;
        let run = async {
            node.wait_for_action_server(&client).await;
            let (goal_id, response) = client.async_send_goal(goal).await.map_err(|e| anyhow::anyhow!("sending the goal: {e:?}"))?;
            anyhow::ensure!(response.accepted, "the controller rejected the goal");
            let feedback = client.feedback_stream(goal_id);
            let result = client.async_request_result(goal_id);
            futures::pin_mut!(feedback, result);
            let mut last_decile = -1;
            loop {
                tokio::select! {
                    r = &mut result => {
                        let (_, r) = r.map_err(|e| anyhow::anyhow!("result: {e:?}"))?;
                        return Ok(r);
                    }
                    Some(Ok(f)) = feedback.next() => {
                        let decile = (f.progress * 10.0).floor() as i32;
                        if decile > last_decile {
                            last_decile = decile;
                            let p = f.tip_pose.position;
                            println!("  {:3.0} %  force {:5.1} N  tip ({:.3}, {:.3}, {:.3}) m", 100.0 * f.progress, f.force, p.x, p.y, p.z);
                        }
                    }
                }
            }
        };
        let limit = Duration::from_secs_f64(args.timeout.max(0.0));
        let outcome = tokio::select! {
            r = run => r,
            _ = shutdown.requested() => Err(anyhow::anyhow!("interrupted")),
            _ = tokio::time::sleep(limit) => Err(anyhow::anyhow!("no result within {limit:?}: is scoop_controller running on this ROS domain?")),
        };
        drop(client);
        node.shutdown().await;
        let r = outcome?;
        println!("status {}: {} (max force {:.1} N, depth reached {:.1} mm)", r.status, r.reason, r.max_force, 1e3 * r.achieved_depth);
        anyhow::ensure!(r.status == scoop_msgs::msg::scoop_status::SUCCEEDED, "the scoop did not succeed");
        Ok(())
    })
}
