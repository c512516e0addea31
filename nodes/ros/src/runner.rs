//! What every node of the suite does the same way: start (environment,
//! signals, the node, its clock), answer a service, call one, take an
//! action goal and send its result, run one as a client, read a static
//! transform, stop in order. A node's main wires its topics to
//! library calls between `NodeRuntime::start` and `finish`.

use std::time::Duration;

use nalgebra::Isometry3;
use ros2_client::action::{AsyncActionServer, ExecutingGoalHandle, GoalEndStatus};
use ros2_client::service::{Client, Server};
use ros2_client::Subscription;
use scoop_msgs::tf2_msgs::TfMessage;

use crate::clock::SuiteClock;
use crate::{convert, RosEnvironment, RosError, ShutdownSignal, SuiteNode};

/// A started node: its handle, the shutdown signal (SIGINT / SIGTERM) and
/// its clock (wall, or /clock under use_sim_time).
pub struct NodeRuntime {
    pub node: SuiteNode,
    pub shutdown: ShutdownSignal,
    pub clock: SuiteClock,
}

impl NodeRuntime {
    pub fn start(namespace: &str, name: &str, use_sim_time: bool) -> Result<Self, RosError> {
        let env = RosEnvironment::from_env()?;
        let shutdown = ShutdownSignal::from_os_signals()
            .map_err(|e| RosError::Create(format!("signal handlers: {e}")))?;
        let mut node = SuiteNode::new(&env, namespace, name)?;
        let clock = SuiteClock::new(&mut node, use_sim_time, &shutdown)?;
        Ok(Self {
            node,
            shutdown,
            clock,
        })
    }

    /// Requests shutdown `seconds` from now, if given (a command's
    /// `--duration`); call on the runtime's tokio runtime.
    pub fn stop_after(&self, seconds: Option<f64>) {
        if let Some(s) = seconds {
            let stop = self.shutdown.clone();
            tokio::spawn(async move {
                tokio::time::sleep(Duration::from_secs_f64(s.max(0.0))).await;
                stop.request();
            });
        }
    }

    /// Stops the node; drop its endpoints first.
    pub async fn finish(self) {
        self.shutdown.request();
        self.node.shutdown().await;
    }
}

/// The next request of `server`, or None at shutdown. Unreadable requests
/// are logged and skipped.
pub async fn next_request<Q, P>(
    server: &Server<Q, P>,
    shutdown: &ShutdownSignal,
) -> Option<(ros2_client::service::RmwRequestId, Q)>
where
    Q: ros2_client::Message + 'static,
    P: ros2_client::Message + 'static,
{
    loop {
        tokio::select! {
            _ = shutdown.requested() => return None,
            r = server.async_receive_request() => match r {
                Ok(request) => return Some(request),
                Err(e) => log::warn!("unreadable service request: {e:?}"),
            },
        }
    }
}

/// Answers a request; a lost client is logged, not fatal.
pub async fn respond<Q, P>(
    server: &Server<Q, P>,
    id: ros2_client::service::RmwRequestId,
    response: P,
) where
    Q: ros2_client::Message + 'static,
    P: ros2_client::Message + 'static,
{
    if let Err(e) = server.async_send_response(id, response).await {
        log::warn!("service response not sent: {e:?}");
    }
}

/// Calls a service once it is matched, within `timeout` (discovery
/// included).
pub async fn call<Q, P>(
    node: &SuiteNode,
    client: &Client<Q, P>,
    request: Q,
    timeout: Duration,
    what: &str,
) -> Result<P, RosError>
where
    Q: ros2_client::Message + 'static,
    P: ros2_client::Message + 'static,
{
    let exchange = async {
        node.wait_for_service(client).await;
        let id = client
            .async_send_request(request)
            .await
            .map_err(|e| RosError::Call(format!("{what}: sending: {e:?}")))?;
        client
            .async_receive_response(id)
            .await
            .map_err(|e| RosError::Call(format!("{what}: response: {e:?}")))
    };
    tokio::time::timeout(timeout, exchange)
        .await
        .map_err(|_| RosError::Call(format!("{what}: no response within {timeout:?}")))?
}

/// Sends `goal` once the action server is matched, hands each feedback to
/// `on_feedback`, and returns the result (no timeout: wrap the call).
pub async fn run_action<G, R, F>(
    node: &SuiteNode,
    client: &ros2_client::action::ActionClient<G, R, F>,
    goal: G,
    mut on_feedback: impl FnMut(F),
) -> Result<R, RosError>
where
    G: ros2_client::Message + Clone + 'static,
    R: ros2_client::Message + Clone + 'static,
    F: ros2_client::Message + 'static,
{
    use futures::StreamExt;
    node.wait_for_action_server(client).await;
    let (goal_id, response) = client
        .async_send_goal(goal)
        .await
        .map_err(|e| RosError::Call(format!("sending the goal: {e:?}")))?;
    if !response.accepted {
        return Err(RosError::Call("the goal was rejected".into()));
    }
    let feedback = client.feedback_stream(goal_id);
    let result = client.async_request_result(goal_id);
    futures::pin_mut!(feedback, result);
    loop {
        tokio::select! {
            r = &mut result => {
                let (_, r) = r.map_err(|e| RosError::Call(format!("result: {e:?}")))?;
                return Ok(r);
            }
            Some(Ok(f)) = feedback.next() => on_feedback(f),
        }
    }
}

/// The next goal of an action server, accepted and started, as `check`
/// makes it into the node's own form; None at shutdown. `check` may
/// refuse a goal with a reason (logged, the goal rejected). Failures of
/// the goal protocol are logged and the next goal is waited for.
pub async fn next_goal<G, R, F, T>(
    server: &AsyncActionServer<G, R, F>,
    shutdown: &ShutdownSignal,
    mut check: impl FnMut(G) -> Result<T, String>,
) -> Option<(T, ExecutingGoalHandle<G>)>
where
    G: ros2_client::Message + Clone + 'static,
    R: ros2_client::Message + Clone + 'static,
    F: ros2_client::Message + 'static,
{
    loop {
        let handle = tokio::select! {
            _ = shutdown.requested() => return None,
            h = server.receive_new_goal() => match h {
                Ok(h) => h,
                Err(e) => {
                    log::warn!("receiving a goal failed: {e:?}");
                    continue;
                }
            },
        };
        let Some(goal) = server.get_new_goal(handle.clone()) else {
            continue;
        };
        let goal = match check(goal) {
            Ok(g) => g,
            Err(why) => {
                log::warn!("rejecting goal {:?}: {why}", handle.goal_id());
                if let Err(e) = server.reject_goal(handle).await {
                    log::warn!("rejecting a goal failed: {e:?}");
                }
                continue;
            }
        };
        let accepted = match server.accept_goal(handle).await {
            Ok(a) => a,
            Err(e) => {
                log::warn!("accepting a goal failed: {e:?}");
                continue;
            }
        };
        match server.start_executing_goal(accepted).await {
            Ok(executing) => return Some((goal, executing)),
            Err(e) => log::warn!("starting a goal failed: {e:?}"),
        }
    }
}

/// Sends a goal's result when its client asks, waiting at most
/// `RESULT_WAIT` for a client that never does.
pub async fn send_result<G, R, F>(
    server: &AsyncActionServer<G, R, F>,
    handle: ExecutingGoalHandle<G>,
    status: GoalEndStatus,
    result: R,
) where
    G: ros2_client::Message + Clone + 'static,
    R: ros2_client::Message + Clone + 'static,
    F: ros2_client::Message + 'static,
{
    let sending = server.send_result_response(handle, status, result);
    match tokio::time::timeout(RESULT_WAIT, sending).await {
        Ok(Ok(())) => {}
        Ok(Err(e)) => log::warn!("sending the result failed: {e:?}"),
        Err(_) => log::warn!("no client asked for the result within {RESULT_WAIT:?}"),
    }
}

/// How long a finished goal's result waits for its client to ask.
pub const RESULT_WAIT: Duration = Duration::from_secs(30);

/// One static transform, read from /tf_static the first time it is asked
/// for and kept (the camera on its mount).
pub struct StaticPose {
    statics: Subscription<TfMessage>,
    parent: &'static str,
    child: &'static str,
    pose: Option<Isometry3<f64>>,
}

impl StaticPose {
    pub fn new(
        statics: Subscription<TfMessage>,
        parent: &'static str,
        child: &'static str,
    ) -> Self {
        Self {
            statics,
            parent,
            child,
            pose: None,
        }
    }

    /// The transform, waiting up to `timeout` for it the first time.
    pub async fn get(&mut self, timeout: Duration) -> Result<Isometry3<f64>, RosError> {
        if let Some(p) = self.pose {
            return Ok(p);
        }
        let p = static_transform(&self.statics, self.parent, self.child, timeout).await?;
        self.pose = Some(p);
        Ok(p)
    }
}

/// The transform `parent` -> `child` from a /tf_static subscription
/// (latched), within `timeout`.
pub async fn static_transform(
    statics: &Subscription<TfMessage>,
    parent: &str,
    child: &str,
    timeout: Duration,
) -> Result<Isometry3<f64>, RosError> {
    let find = async {
        loop {
            match statics.async_take().await {
                Ok((m, _)) => {
                    if let Some(t) = m
                        .transforms
                        .iter()
                        .find(|t| t.header.frame_id == parent && t.child_frame_id == child)
                    {
                        return convert::transform_from_msg(t).map_err(|e| {
                            RosError::Call(format!("/tf_static {parent} -> {child}: {e}"))
                        });
                    }
                }
                Err(e) => log::warn!("/tf_static unreadable: {e:?}"),
            }
        }
    };
    tokio::time::timeout(timeout, find).await.map_err(|_| {
        RosError::Call(format!(
            "no transform {parent} -> {child} on /tf_static within {timeout:?}"
        ))
    })?
}
