//! A platform: which arm, where it stands relative to the tray, and how it
//! is commanded (config/platforms/*.yaml). Actions live in the tray frame,
//! so swapping the arm is a change of this file only.

use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Rotation3, Translation3, UnitQuaternion, Vector3};
use scoop_core::config::{check_range, load_yaml_file, ConfigError, Validate};
use serde::Deserialize;

use crate::kinematics::{ArmKinematics, KinematicsError};

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseConfig {
    pub xyz: [f64; 3],
    pub rpy_deg: [f64; 3],
}

impl PoseConfig {
    pub fn isometry(&self) -> Isometry3<f64> {
        let [r, p, y] = self.rpy_deg.map(f64::to_radians);
        Isometry3::from_parts(
            Translation3::new(self.xyz[0], self.xyz[1], self.xyz[2]),
            UnitQuaternion::from_euler_angles(r, p, y),
        )
    }
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrayConfig {
    /// m: x, y extent and wall height.
    pub size: [f64; 3],
    /// m the scoop and arm keep from the walls.
    pub wall_clearance: f64,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MeasurementPose {
    pub xyz: [f64; 3],
    pub scoop_angle_deg: f64,
    pub yaw_deg: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CommandInterface {
    /// trajectory_msgs/JointTrajectory to a joint_trajectory_controller.
    JointTrajectory,
    /// std_msgs/Float64MultiArray to a forward_position_controller.
    ForwardPosition,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerConfig {
    pub joint_states_topic: String,
    pub wrench_topic: String,
    pub joint_trajectory_topic: String,
    pub forward_position_topic: String,
    pub command_interface: CommandInterface,
    /// Hz of the impedance loop (one joint command per period).
    pub rate_hz: f64,
    /// m the tip may trail its reference in soil before the scoop counts as jammed.
    pub jam_lag: f64,
    /// rad: the arm has arrived when every joint is this close to the last command.
    pub settle_tolerance: f64,
    /// s the arm may take to arrive after the last command before the scoop times out.
    pub settle_timeout: f64,
    /// Where the arm's driver reports a protective stop (std_msgs/String,
    /// the reason): the scoop then ends as jammed. The simulator publishes
    /// it when the blade jams; for a real arm, bridge the driver's safety
    /// mode (ur_robot_driver: io_and_status_controller/safety_mode) to it.
    pub protective_stop_topic: String,
}

impl ControllerConfig {
    /// The topic joint commands go to under `command_interface`.
    pub fn command_topic(&self) -> &str {
        match self.command_interface {
            CommandInterface::JointTrajectory => &self.joint_trajectory_topic,
            CommandInterface::ForwardPosition => &self.forward_position_topic,
        }
    }
}

/// Limits the controller enforces on its own.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorkspaceBox {
    pub min: [f64; 3],
    pub max: [f64; 3],
}

impl WorkspaceBox {
    pub fn contains(&self, p: &nalgebra::Point3<f64>) -> bool {
        (0..3).all(|i| p[i] >= self.min[i] && p[i] <= self.max[i])
    }

    /// How far `p` can move in any direction and stay in the box (m;
    /// negative outside): 1-Lipschitz in `p`, as the clearance slack.
    pub fn slack(&self, p: &nalgebra::Point3<f64>) -> f64 {
        (0..3)
            .map(|i| (p[i] - self.min[i]).min(self.max[i] - p[i]))
            .fold(f64::INFINITY, f64::min)
    }
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SafetyConfig {
    /// s without a joint state before the scoop is stopped.
    pub joint_state_timeout: f64,
    /// The box (tray frame) every point of the scoop stays in.
    pub workspace: WorkspaceBox,
    /// N of tool force magnitude that stops the scoop.
    pub force_limit: f64,
    /// rad a joint may stand past its limit and still be planned from (see
    /// `Platform::start_state`).
    pub start_bounds_tolerance: f64,
    /// m an arm may stand past the workspace and clearance rules (pushed
    /// there while compliant, before its protective stop held it) and be
    /// moved back by moves that never take it deeper, as a UR's recovery
    /// mode allows (see `Platform::guard_command`).
    pub recovery_tolerance: f64,
}

/// The simple geometry the clearance checks use (see `collision`).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CollisionConfig {
    /// URDF links the scoop is the polyline of, flange side first, lip last.
    pub scoop_links: Vec<String>,
    /// m: the arm's links as a tube of this radius around their frames' polyline.
    pub arm_radius: f64,
    /// m added to the radius when a scoop's compliant path is planned
    /// (not when commands are guarded): room for the arm to yield.
    pub planning_padding: f64,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlatformConfig {
    pub name: String,
    /// Relative to the repository root (or absolute).
    pub urdf: PathBuf,
    pub tip_link: String,
    pub base_in_tray: PoseConfig,
    pub home: Vec<f64>,
    pub tray: TrayConfig,
    pub nominal_surface: f64,
    pub measurement_pose: MeasurementPose,
    pub controller: ControllerConfig,
    pub safety: SafetyConfig,
    pub collision: CollisionConfig,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
struct PlatformFile {
    platform: PlatformConfig,
}

impl Validate for PlatformFile {
    fn validate(&self, s: &str) -> Result<(), ConfigError> {
        let p = &self.platform;
        for (i, v) in p
            .base_in_tray
            .xyz
            .iter()
            .chain(&p.base_in_tray.rpy_deg)
            .enumerate()
        {
            check_range(s, &format!("platform.base_in_tray[{i}]"), *v, -1e3, 1e3)?;
        }
        for (i, v) in p.tray.size.iter().enumerate() {
            check_range(s, &format!("platform.tray.size[{i}]"), *v, 0.01, 10.0)?;
        }
        check_range(
            s,
            "platform.tray.wall_clearance",
            p.tray.wall_clearance,
            0.0,
            0.5,
        )?;
        check_range(
            s,
            "platform.nominal_surface",
            p.nominal_surface,
            0.0,
            p.tray.size[2],
        )?;
        check_range(
            s,
            "platform.safety.joint_state_timeout",
            p.safety.joint_state_timeout,
            1e-3,
            10.0,
        )?;
        check_range(
            s,
            "platform.safety.force_limit",
            p.safety.force_limit,
            1.0,
            1e4,
        )?;
        check_range(
            s,
            "platform.safety.start_bounds_tolerance",
            p.safety.start_bounds_tolerance,
            0.0,
            0.2,
        )?;
        check_range(
            s,
            "platform.safety.recovery_tolerance",
            p.safety.recovery_tolerance,
            0.0,
            0.05,
        )?;
        check_range(
            s,
            "platform.collision.arm_radius",
            p.collision.arm_radius,
            0.0,
            0.5,
        )?;
        check_range(
            s,
            "platform.collision.planning_padding",
            p.collision.planning_padding,
            0.0,
            0.2,
        )?;
        if p.home.iter().any(|v| !v.is_finite()) {
            return Err(ConfigError::invalid(
                s,
                "platform.home",
                format!("{:?}", p.home),
                "must be finite",
            ));
        }
        Ok(())
    }
}

#[derive(Debug, thiserror::Error)]
pub enum PlatformError {
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error(transparent)]
    Kinematics(#[from] KinematicsError),
    #[error("{file}: field `platform.home` has {got} joints, the arm has {expected}")]
    Home {
        file: String,
        got: usize,
        expected: usize,
    },
    #[error("{file}: field `platform.home` = {value}: outside the limits of joint `{joint}`")]
    HomeLimits {
        file: String,
        joint: String,
        value: f64,
    },
    #[error("{file}: field `platform.collision.scoop_links` = {links:?}: {reason}")]
    ScoopLinks {
        file: String,
        links: Vec<String>,
        reason: String,
    },
}

/// A loaded platform: config, kinematics and the base pose.
pub struct Platform {
    pub config: PlatformConfig,
    pub arm: ArmKinematics,
    /// Arm base in the tray frame.
    pub tray_from_base: Isometry3<f64>,
    /// IK seeds tried after `home` for a scoop's first pose: a fixed,
    /// seeded sample of the joint space (deterministic verdicts).
    pub extra_seeds: Vec<Vec<f64>>,
    /// Indices into `ArmKinematics::link_poses` of the scoop's polyline
    /// and of the arm's (root to the scoop's first link).
    pub scoop_links: Vec<usize>,
    pub arm_links: Vec<usize>,
    /// Each scoop link's pose in the tip link's frame, when no joint moves
    /// between them (the scoop is bolted to the flange): the scoop's
    /// points then follow from a tip pose alone, before any IK.
    pub scoop_in_tip: Option<Vec<Isometry3<f64>>>,
}

impl Platform {
    /// Loads `path`; the URDF path is taken relative to `root`.
    pub fn load(path: &Path, root: &Path) -> Result<Self, PlatformError> {
        let file: PlatformFile = load_yaml_file(path)?;
        let config = file.platform;
        let urdf = if config.urdf.is_absolute() {
            config.urdf.clone()
        } else {
            root.join(&config.urdf)
        };
        let arm = ArmKinematics::from_urdf_file(&urdf, &config.tip_link)?;
        let name = path.display().to_string();
        if config.home.len() != arm.dof() {
            return Err(PlatformError::Home {
                file: name,
                got: config.home.len(),
                expected: arm.dof(),
            });
        }
        for ((v, l), j) in config.home.iter().zip(arm.limits()).zip(arm.joint_names()) {
            if *v < l.lower || *v > l.upper {
                return Err(PlatformError::HomeLimits {
                    file: name,
                    joint: j.clone(),
                    value: *v,
                });
            }
        }
        let links = &config.collision.scoop_links;
        let bad = |reason: &str| PlatformError::ScoopLinks {
            file: name.clone(),
            links: links.clone(),
            reason: reason.into(),
        };
        let scoop_links = links
            .iter()
            .map(|l| {
                arm.link_names().iter().position(|n| n == l).ok_or_else(|| {
                    bad(&format!(
                        "`{l}` is not a link of the chain to `{}`",
                        config.tip_link
                    ))
                })
            })
            .collect::<Result<Vec<usize>, _>>()?;
        if scoop_links.len() < 2 || scoop_links.windows(2).any(|w| w[0] >= w[1]) {
            return Err(bad("needs two or more links in chain order"));
        }
        // The scoop is checked as a tool rigid on its first link; a joint
        // past it would also void the bound `check_joint_move` relies on.
        if let Some(j) = arm.joint_links().iter().position(|&n| n > scoop_links[0]) {
            return Err(bad(&format!(
                "joint `{}` moves the scoop's links; every joint must come before `{}`",
                arm.joint_names()[j],
                links[0]
            )));
        }
        let arm_links = (0..=scoop_links[0]).collect();
        let extra_seeds = seed_set(&arm, EXTRA_SEEDS);
        let scoop_in_tip = rigid_in_tip(&arm, &config.home, &scoop_links);
        Ok(Self {
            tray_from_base: config.base_in_tray.isometry(),
            config,
            arm,
            extra_seeds,
            scoop_links,
            arm_links,
            scoop_in_tip,
        })
    }
}

impl Platform {
    /// IK seeds for a pose with no nearby solution known: home, then the
    /// fixed sample of the joint space.
    pub fn ik_seeds(&self) -> impl Iterator<Item = &Vec<f64>> {
        std::iter::once(&self.config.home).chain(self.extra_seeds.iter())
    }
}

/// The poses of `links` in the tip's frame if they are the same at two
/// distinct configurations (no joint between them and the tip), else None.
fn rigid_in_tip(arm: &ArmKinematics, home: &[f64], links: &[usize]) -> Option<Vec<Isometry3<f64>>> {
    let in_tip = |q: &[f64]| -> Option<Vec<Isometry3<f64>>> {
        let tip = arm.fk(q).ok()?.inverse();
        let poses = arm.link_poses(q).ok()?;
        links
            .iter()
            .map(|&i| poses.get(i).map(|p| tip * p))
            .collect()
    };
    let moved: Vec<f64> = home
        .iter()
        .zip(arm.limits())
        .map(|(v, l)| (v + 0.3).min(l.upper).max(l.lower))
        .collect();
    let (a, b) = (in_tip(home)?, in_tip(&moved)?);
    a.iter()
        .zip(&b)
        .all(|(a, b)| {
            (a.inverse() * b).translation.vector.norm() < 1e-9
                && (a.inverse() * b).rotation.angle() < 1e-9
        })
        .then_some(a)
}

/// How many extra IK seeds a platform keeps.
pub const EXTRA_SEEDS: usize = 24;

/// A low-discrepancy (golden-ratio) sample of each joint's range, clipped to
/// +-pi where the range is wider: no RNG, the same seeds on every run.
fn seed_set(arm: &ArmKinematics, n: usize) -> Vec<Vec<f64>> {
    let phi = 0.618_033_988_749_895_f64;
    (1..=n)
        .map(|k| {
            arm.limits()
                .iter()
                .enumerate()
                .map(|(j, l)| {
                    let (lo, hi) = (
                        l.lower.max(-std::f64::consts::PI),
                        l.upper.min(std::f64::consts::PI),
                    );
                    let t = (k as f64 * phi * (j as f64 + 1.0).sqrt()).fract();
                    lo + (hi - lo) * t
                })
                .collect()
        })
        .collect()
}

/// Orientation of the scoop tip frame for a tool pose: z along the blade,
/// which points along the drag direction tilted down by (180 - angle) deg,
/// x horizontal and lateral (roll 0: the scoop stays in its vertical plane).
pub fn scoop_orientation(yaw: f64, scoop_angle_deg: f64) -> UnitQuaternion<f64> {
    let u = Vector3::new(yaw.cos(), yaw.sin(), 0.0);
    let descent = (180.0 - scoop_angle_deg).to_radians();
    let z = (u * descent.cos() - Vector3::z() * descent.sin()).normalize();
    let x = u.cross(&Vector3::z()).normalize();
    let y = z.cross(&x);
    UnitQuaternion::from_rotation_matrix(&Rotation3::from_basis_unchecked(&[x, y, z]))
}

/// Yaw (rad, drag direction about tray z) and scoop angle (deg) of a tool
/// orientation: the inverse of [`scoop_orientation`] for an arm that keeps
/// the scoop's lateral axis horizontal (read from the blade's axis only,
/// so a small roll does not change them).
pub fn scoop_angles(r: &UnitQuaternion<f64>) -> (f64, f64) {
    let (x, z) = (r * Vector3::x(), r * Vector3::z());
    let yaw = x.x.atan2(-x.y);
    let u = Vector3::new(yaw.cos(), yaw.sin(), 0.0);
    let descent = (-z.z).atan2(z.dot(&u));
    (yaw, 180.0 - descent.to_degrees())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scoop_angles_invert_scoop_orientation() {
        for yaw_deg in [-170.0f64, -90.0, 0.0, 45.0, 135.0, 180.0] {
            for angle in [135.0, 160.0, 190.0, 200.0] {
                let (yaw, a) = scoop_angles(&scoop_orientation(yaw_deg.to_radians(), angle));
                let dyaw = (yaw - yaw_deg.to_radians() + std::f64::consts::PI)
                    .rem_euclid(std::f64::consts::TAU)
                    - std::f64::consts::PI;
                assert!(
                    dyaw.abs() < 1e-9 && (a - angle).abs() < 1e-9,
                    "{yaw_deg} {angle}: {yaw} {a}"
                );
            }
        }
    }
}
