//! The DDS context from the standard ROS 2 environment.
//!
//! ros2-client always joins domain 0 on every interface. rclpy users set
//! `ROS_DOMAIN_ID`, and `ROS_LOCALHOST_ONLY=1` (Humble) or
//! `ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST` (Jazzy) to stay on loopback;
//! we honour the same variables so our nodes meet theirs.

use std::net::Ipv4Addr;

use ros2_client::dds::rustdds::DomainParticipantBuilder;
use ros2_client::{Context, ServiceMapping};

use crate::node::RosError;

/// How far discovery reaches (`ROS_AUTOMATIC_DISCOVERY_RANGE`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DiscoveryRange {
    /// Only this host, over loopback.
    Localhost,
    /// The local subnet (ROS 2's default).
    Subnet,
}

/// Which service request/reply mapping the peer RMW speaks.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ServiceMappingChoice {
    /// rmw_fastrtps (Jazzy's default): request id in the sample.
    FastDds,
    /// rmw_cyclonedds: request id in a header of its own.
    Cyclone,
}

impl ServiceMappingChoice {
    pub fn mapping(self) -> ServiceMapping {
        match self {
            Self::FastDds => ServiceMapping::Enhanced,
            Self::Cyclone => ServiceMapping::Cyclone,
        }
    }

    /// From `RMW_IMPLEMENTATION`, as ROS 2 selects its middleware.
    pub fn from_rmw(rmw: Option<&str>) -> Result<Self, RosError> {
        match rmw.map(str::trim) {
            None | Some("") | Some("rmw_fastrtps_cpp") | Some("rmw_fastrtps_dynamic_cpp") => {
                Ok(Self::FastDds)
            }
            Some("rmw_cyclonedds_cpp") => Ok(Self::Cyclone),
            Some(other) => Err(RosError::Environment {
                variable: "RMW_IMPLEMENTATION",
                value: other.to_string(),
                reason: "expected rmw_fastrtps_cpp or rmw_cyclonedds_cpp".into(),
            }),
        }
    }
}

/// The ROS environment a node runs in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RosEnvironment {
    pub domain_id: u16,
    pub discovery: DiscoveryRange,
    pub service_mapping: ServiceMappingChoice,
}

impl Default for RosEnvironment {
    fn default() -> Self {
        Self {
            domain_id: 0,
            discovery: DiscoveryRange::Subnet,
            service_mapping: ServiceMappingChoice::FastDds,
        }
    }
}

impl RosEnvironment {
    /// Reads the process environment.
    pub fn from_env() -> Result<Self, RosError> {
        Self::from_lookup(|name| std::env::var(name).ok())
    }

    /// Reads variables through `lookup`, so tests need not touch the process
    /// environment.
    pub fn from_lookup(lookup: impl Fn(&str) -> Option<String>) -> Result<Self, RosError> {
        let domain_id = match lookup("ROS_DOMAIN_ID").filter(|v| !v.trim().is_empty()) {
            None => 0,
            Some(v) => v
                .trim()
                .parse::<u16>()
                .ok()
                // DDS port arithmetic allows domains 0..=232 on the default port base.
                .filter(|d| *d <= 232)
                .ok_or_else(|| RosError::Environment {
                    variable: "ROS_DOMAIN_ID",
                    value: v.clone(),
                    reason: "expected an integer in 0..=232".into(),
                })?,
        };
        let localhost_only = match lookup("ROS_LOCALHOST_ONLY").as_deref().map(str::trim) {
            None | Some("") | Some("0") => false,
            Some("1") => true,
            Some(other) => {
                return Err(RosError::Environment {
                    variable: "ROS_LOCALHOST_ONLY",
                    value: other.to_string(),
                    reason: "expected 0 or 1".into(),
                })
            }
        };
        let range = match lookup("ROS_AUTOMATIC_DISCOVERY_RANGE")
            .as_deref()
            .map(str::trim)
        {
            None | Some("") | Some("SYSTEM_DEFAULT") | Some("SUBNET") => DiscoveryRange::Subnet,
            Some("LOCALHOST") => DiscoveryRange::Localhost,
            Some(other) => {
                return Err(RosError::Environment {
                    variable: "ROS_AUTOMATIC_DISCOVERY_RANGE",
                    value: other.to_string(),
                    reason: "expected LOCALHOST, SUBNET or SYSTEM_DEFAULT (OFF is not supported)"
                        .into(),
                })
            }
        };
        let discovery = if localhost_only {
            DiscoveryRange::Localhost
        } else {
            range
        };
        let service_mapping =
            ServiceMappingChoice::from_rmw(lookup("RMW_IMPLEMENTATION").as_deref())?;
        Ok(Self {
            domain_id,
            discovery,
            service_mapping,
        })
    }

    /// Creates the DDS context this environment asks for.
    pub fn create_context(&self) -> Result<Context, RosError> {
        warn_if_receive_buffers_are_small();
        let mut builder = DomainParticipantBuilder::new(self.domain_id);
        if self.discovery == DiscoveryRange::Localhost {
            builder = builder.with_only_networks([Ipv4Addr::LOCALHOST]);
        }
        let participant = builder
            .build()
            .map_err(|e| RosError::Create(format!("DDS participant: {e:?}")))?;
        Context::from_domain_participant(participant)
            .map_err(|e| RosError::Create(format!("ROS context: {e:?}")))
    }
}

/// Bytes one socket must queue for the suite's largest sample to arrive in
/// one burst: a PatchBatch (1,440 RGB-D patches, 7.4 MB) goes out as ~29,000
/// 256-byte fragments, and what the receive buffer drops is repaired at
/// most 256 fragments a heartbeat (seconds to tens of seconds). RustDDS
/// asks 8 MiB; Linux grants at most net.core.rmem_max, doubled.
const LARGEST_BURST_BYTES: u64 = 8 << 20;

/// Warns (once per process) where the kernel caps receive buffers below
/// [`LARGEST_BURST_BYTES`]: measured here, with 2 MiB buffers the model node
/// never receives a whole PatchBatch.
fn warn_if_receive_buffers_are_small() {
    static CHECKED: std::sync::Once = std::sync::Once::new();
    CHECKED.call_once(|| {
        let Ok(text) = std::fs::read_to_string("/proc/sys/net/core/rmem_max") else {
            return;
        };
        if let Ok(max) = text.trim().parse::<u64>() {
            if max.saturating_mul(2) < LARGEST_BURST_BYTES {
                log::warn!(
                    "net.core.rmem_max is {max} bytes: DDS sockets get {} of the {} a PatchBatch needs to arrive whole, and the loop will stall; raise it: sysctl -w net.core.rmem_max={}",
                    max * 2,
                    LARGEST_BURST_BYTES,
                    LARGEST_BURST_BYTES / 2
                );
            }
        }
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    fn env(vars: &[(&str, &str)]) -> Result<RosEnvironment, RosError> {
        let vars: Vec<(String, String)> = vars
            .iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect();
        RosEnvironment::from_lookup(|name| {
            vars.iter().find(|(k, _)| k == name).map(|(_, v)| v.clone())
        })
    }

    #[test]
    fn defaults_match_ros() {
        assert_eq!(env(&[]).unwrap(), RosEnvironment::default());
    }

    #[test]
    fn domain_and_localhost_are_honoured() {
        let e = env(&[("ROS_DOMAIN_ID", "42"), ("ROS_LOCALHOST_ONLY", "1")]).unwrap();
        assert_eq!((e.domain_id, e.discovery), (42, DiscoveryRange::Localhost));
        let e = env(&[("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")]).unwrap();
        assert_eq!(e.discovery, DiscoveryRange::Localhost);
        let e = env(&[("RMW_IMPLEMENTATION", "rmw_cyclonedds_cpp")]).unwrap();
        assert_eq!(e.service_mapping, ServiceMappingChoice::Cyclone);
    }

    #[test]
    fn bad_values_name_variable_and_value() {
        for (var, val) in [
            ("ROS_DOMAIN_ID", "abc"),
            ("ROS_DOMAIN_ID", "300"),
            ("ROS_LOCALHOST_ONLY", "yes"),
            ("ROS_AUTOMATIC_DISCOVERY_RANGE", "MOON"),
            ("RMW_IMPLEMENTATION", "rmw_zenoh_cpp"),
        ] {
            let msg = env(&[(var, val)]).unwrap_err().to_string();
            assert!(msg.contains(var) && msg.contains(val), "{msg}");
        }
    }
}
