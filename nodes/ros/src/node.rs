//! A ROS 2 node of the suite: context from the environment, typed endpoints
//! with the suite's QoS, a spinner task and an orderly shutdown.

use ros2_client::action::{ActionClient, ActionServer};
use ros2_client::dds::rustdds::Topic;
use ros2_client::{
    Client, Context, Name, Node, NodeName, NodeOptions, Publisher, QosProfile, Server, Subscription,
};
use scoop_msgs::{RosAction, RosMessage, RosService};

use crate::context::RosEnvironment;
use crate::qos;

#[derive(Debug, thiserror::Error)]
pub enum RosError {
    #[error("environment variable {variable}={value:?}: {reason}")]
    Environment {
        variable: &'static str,
        value: String,
        reason: String,
    },
    #[error("invalid ROS name {name:?}: {reason}")]
    Name { name: String, reason: String },
    #[error("cannot create {0}")]
    Create(String),
    #[error("publishing on {topic} failed: {reason}")]
    Publish { topic: String, reason: String },
    #[error("receiving on {topic} failed: {reason}")]
    Receive { topic: String, reason: String },
    #[error("{0}")]
    Call(String),
    #[error("timed out after {seconds} s waiting for {what}")]
    Timeout { what: String, seconds: f64 },
}

/// How often a discovery wait re-reads the match table; see
/// [`SuiteNode::wait_for_service`].
pub const DISCOVERY_RECHECK: std::time::Duration = std::time::Duration::from_millis(500);

fn parse_name(name: &str) -> Result<Name, RosError> {
    Name::parse(name).map_err(|e| RosError::Name {
        name: name.to_string(),
        reason: format!("{e:?}"),
    })
}

/// A running node. Drop order matters to DDS (node before context, spinner
/// stopped first, or RustDDS logs a burst of errors), so use
/// [`SuiteNode::shutdown`] at the end of a node's life.
pub struct SuiteNode {
    // Fields drop in declaration order: node before context.
    node: Option<Node>,
    spinner: Option<tokio::task::JoinHandle<()>>,
    context: Option<Context>,
    environment: RosEnvironment,
}

impl SuiteNode {
    /// Creates a node `namespace/name` and starts its spinner on the current
    /// tokio runtime.
    pub fn new(
        environment: &RosEnvironment,
        namespace: &str,
        name: &str,
    ) -> Result<Self, RosError> {
        let context = environment.create_context()?;
        let node_name = NodeName::new(namespace, name).map_err(|e| RosError::Name {
            name: format!("{namespace}/{name}"),
            reason: format!("{e:?}"),
        })?;
        let mut node = context
            .new_node(node_name, NodeOptions::new().enable_rosout(true))
            .map_err(|e| RosError::Create(format!("node {namespace}/{name}: {e:?}")))?;
        let spinner = node
            .spinner()
            .map_err(|e| RosError::Create(format!("spinner: {e:?}")))?;
        let spinner = tokio::spawn(async move {
            if let Err(e) = spinner.spin().await {
                log::error!("node spinner stopped: {e:?}");
            }
        });
        Ok(Self {
            node: Some(node),
            spinner: Some(spinner),
            context: Some(context),
            environment: *environment,
        })
    }

    pub fn environment(&self) -> &RosEnvironment {
        &self.environment
    }

    /// The underlying ros2-client node, for what this wrapper does not cover.
    pub fn node_mut(&mut self) -> &mut Node {
        self.node.as_mut().expect("node lives until shutdown")
    }

    pub fn node(&self) -> &Node {
        self.node.as_ref().expect("node lives until shutdown")
    }

    /// The DDS context, for discovery (the recorder reads every writer's
    /// topic, type and QoS from it).
    pub fn context(&self) -> &Context {
        self.context.as_ref().expect("context lives until shutdown")
    }

    fn topic<T: RosMessage>(&mut self, topic: &str, qos: &QosProfile) -> Result<Topic, RosError> {
        let name = parse_name(topic)?;
        self.node_mut()
            .create_topic(&name, T::message_type_name(), qos)
            .map_err(|e| RosError::Create(format!("topic {topic}: {e:?}")))
    }

    pub fn publisher<T: RosMessage>(
        &mut self,
        topic: &str,
        qos: QosProfile,
    ) -> Result<Publisher<T>, RosError> {
        let dds_topic = self.topic::<T>(topic, &qos)?;
        self.node_mut()
            .create_publisher(&dds_topic, Some(qos))
            .map_err(|e| RosError::Create(format!("publisher {topic}: {e:?}")))
    }

    pub fn subscription<T: RosMessage>(
        &mut self,
        topic: &str,
        qos: QosProfile,
    ) -> Result<Subscription<T>, RosError> {
        let dds_topic = self.topic::<T>(topic, &qos)?;
        self.node_mut()
            .create_subscription(&dds_topic, Some(qos))
            .map_err(|e| RosError::Create(format!("subscription {topic}: {e:?}")))
    }

    pub fn service_server<S: RosService>(
        &mut self,
        service: &str,
    ) -> Result<Server<S::Request, S::Response>, RosError> {
        let name = parse_name(service)?;
        let mapping = self.environment.service_mapping.mapping();
        self.node_mut()
            .create_server(
                mapping,
                &name,
                &S::service_type_name(),
                qos::services_qos(),
                qos::services_qos(),
            )
            .map_err(|e| RosError::Create(format!("service server {service}: {e:?}")))
    }

    pub fn service_client<S: RosService>(
        &mut self,
        service: &str,
    ) -> Result<Client<S::Request, S::Response>, RosError> {
        let name = parse_name(service)?;
        let mapping = self.environment.service_mapping.mapping();
        self.node_mut()
            .create_client(
                mapping,
                &name,
                &S::service_type_name(),
                qos::services_qos(),
                qos::services_qos(),
            )
            .map_err(|e| RosError::Create(format!("service client {service}: {e:?}")))
    }

    pub fn action_server<A: RosAction>(
        &mut self,
        action: &str,
    ) -> Result<ActionServer<A::Goal, A::Result, A::Feedback>, RosError> {
        let name = parse_name(action)?;
        let mapping = self.environment.service_mapping.mapping();
        self.node_mut()
            .create_action_server(
                mapping,
                &name,
                &A::action_type_name(),
                qos::action_server_qos(),
            )
            .map_err(|e| RosError::Create(format!("action server {action}: {e:?}")))
    }

    pub fn action_client<A: RosAction>(
        &mut self,
        action: &str,
    ) -> Result<ActionClient<A::Goal, A::Result, A::Feedback>, RosError> {
        let name = parse_name(action)?;
        let mapping = self.environment.service_mapping.mapping();
        self.node_mut()
            .create_action_client(
                mapping,
                &name,
                &A::action_type_name(),
                qos::action_client_qos(),
            )
            .map_err(|e| RosError::Create(format!("action client {action}: {e:?}")))
    }

    /// Resolves once `client`'s service has a server matched.
    ///
    /// ros2-client's own wait checks the match table once, then re-checks
    /// only on discovery events, each delivered through a channel of eight
    /// that drops on overflow. When a server's endpoints are discovered in a
    /// burst (a busy two-core machine, a peer with many endpoints), the one
    /// event the wait needs can be dropped, and it then waits forever for a
    /// service that is matched. Re-arming the wait re-reads the table, so a
    /// lost event costs at most [`DISCOVERY_RECHECK`].
    pub async fn wait_for_service<Q, P>(&self, client: &Client<Q, P>)
    where
        Q: ros2_client::Message + 'static,
        P: ros2_client::Message + 'static,
    {
        while tokio::time::timeout(DISCOVERY_RECHECK, client.wait_for_service(self.node()))
            .await
            .is_err()
        {
            log::debug!("service not matched yet: re-arming the discovery wait");
        }
    }

    /// Resolves once an action server answers all three of `client`'s
    /// services (goal, result, cancel); see [`SuiteNode::wait_for_service`].
    pub async fn wait_for_action_server<G, R, F>(&self, client: &ActionClient<G, R, F>)
    where
        G: ros2_client::Message + Clone + 'static,
        R: ros2_client::Message + Clone + 'static,
        F: ros2_client::Message,
    {
        futures::join!(
            self.wait_for_service(client.goal_client()),
            self.wait_for_service(client.result_client()),
            self.wait_for_service(client.cancel_client()),
        );
    }

    /// Stops the spinner, waits for it, then drops the context, in the
    /// order DDS needs to announce our departure without error bursts.
    /// Dropping the ros2-client node is what signals its spinner to stop
    /// (an explicit `stop_spinner` before the drop makes the drop's own
    /// signal hit a closed channel and log an error). Drop publishers and
    /// subscriptions of this node before calling it.
    pub async fn shutdown(mut self) {
        drop(self.node.take());
        if let Some(spinner) = self.spinner.take() {
            if tokio::time::timeout(std::time::Duration::from_secs(2), spinner)
                .await
                .is_err()
            {
                log::warn!("node spinner did not stop within 2 s");
            }
        }
        drop(self.context.take());
    }
}
