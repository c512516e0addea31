//! Conversions between the domain types of scoop_core and their messages.
//! Messages come from outside, so the message-to-domain direction checks
//! what it reads.

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};
use scoop_core::{Action, ActionGrid, ImpedanceGains, ScoopRecord, ScoopStatus, Stiffness};
use scoop_msgs::geometry_msgs::{self, Transform, TransformStamped};
use scoop_msgs::msg;
use scoop_msgs::std_msgs::Header;

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConvertError {
    #[error("ScoopAction.{field} = {value}: {reason}")]
    Action {
        field: &'static str,
        value: String,
        reason: &'static str,
    },
    #[error("ScoopResult.status = {0}: not a known status code")]
    Status(u8),
    #[error("transform {parent} -> {child}: {reason}")]
    Transform {
        parent: String,
        child: String,
        reason: String,
    },
}

/// The tf2 transform `parent -> child` for the pose of `child` in `parent`.
pub fn transform_stamped(
    parent_from_child: &Isometry3<f64>,
    header: Header,
    child: &str,
) -> TransformStamped {
    let t = parent_from_child.translation.vector;
    let q = parent_from_child.rotation.into_inner().coords; // (i, j, k, w)
    TransformStamped {
        header,
        child_frame_id: child.to_string(),
        transform: Transform {
            translation: geometry_msgs::Vector3 {
                x: t.x,
                y: t.y,
                z: t.z,
            },
            rotation: geometry_msgs::Quaternion {
                x: q.x,
                y: q.y,
                z: q.z,
                w: q.w,
            },
        },
    }
}

/// The pose of the child frame in the parent frame; the quaternion must be
/// finite and near unit length (it is renormalised).
pub fn transform_from_msg(m: &TransformStamped) -> Result<Isometry3<f64>, ConvertError> {
    let (t, r) = (m.transform.translation, m.transform.rotation);
    let err = |reason: String| ConvertError::Transform {
        parent: m.header.frame_id.clone(),
        child: m.child_frame_id.clone(),
        reason,
    };
    let q = Quaternion::new(r.w, r.x, r.y, r.z);
    if ![t.x, t.y, t.z, r.x, r.y, r.z, r.w]
        .iter()
        .all(|v| v.is_finite())
    {
        return Err(err("non-finite translation or rotation".into()));
    }
    if (q.norm() - 1.0).abs() > 1e-3 {
        return Err(err(format!("rotation quaternion has norm {:.4}", q.norm())));
    }
    Ok(Isometry3::from_parts(
        Translation3::new(t.x, t.y, t.z),
        UnitQuaternion::from_quaternion(q),
    ))
}

pub fn action_to_msg(action: &Action) -> msg::ScoopAction {
    msg::ScoopAction {
        x: action.x,
        y: action.y,
        yaw: action.yaw,
        depth: action.depth,
        stiffness: action.stiffness.code(),
        linear_stiffness: action.gains.linear,
        torsional_stiffness: action.gains.torsional,
        grid_index: action
            .grid_index
            .and_then(|i| i32::try_from(i).ok())
            .unwrap_or(msg::ScoopAction::OFF_GRID),
    }
}

pub fn action_from_msg(m: &msg::ScoopAction) -> Result<Action, ConvertError> {
    let finite = |field, v: f64| {
        if v.is_finite() {
            Ok(v)
        } else {
            Err(ConvertError::Action {
                field,
                value: v.to_string(),
                reason: "must be finite",
            })
        }
    };
    let positive = |field, v: f64| {
        if v.is_finite() && v > 0.0 {
            Ok(v)
        } else {
            Err(ConvertError::Action {
                field,
                value: v.to_string(),
                reason: "must be positive",
            })
        }
    };
    let stiffness = Stiffness::from_code(m.stiffness).ok_or(ConvertError::Action {
        field: "stiffness",
        value: m.stiffness.to_string(),
        reason: "must be STIFFNESS_SOFT (0) or STIFFNESS_HARD (1)",
    })?;
    let depth = finite("depth", m.depth)?;
    if depth < 0.0 {
        return Err(ConvertError::Action {
            field: "depth",
            value: depth.to_string(),
            reason: "must not be negative",
        });
    }
    let grid_index = match m.grid_index {
        msg::ScoopAction::OFF_GRID => None,
        i => Some(usize::try_from(i).map_err(|_| ConvertError::Action {
            field: "grid_index",
            value: i.to_string(),
            reason: "must be -1 (off grid) or a grid index",
        })?),
    };
    Ok(Action {
        x: finite("x", m.x)?,
        y: finite("y", m.y)?,
        yaw: finite("yaw", m.yaw)?,
        depth,
        stiffness,
        gains: ImpedanceGains {
            linear: positive("linear_stiffness", m.linear_stiffness)?,
            torsional: positive("torsional_stiffness", m.torsional_stiffness)?,
        },
        grid_index,
    })
}

pub fn grid_to_msg(grid: &ActionGrid) -> msg::ActionGrid {
    let gains: Vec<ImpedanceGains> = (0..grid.stiffness.len())
        .filter_map(|i| grid.action(i).map(|a| a.gains))
        .collect();
    msg::ActionGrid {
        frame_id: grid.frame_id.clone(),
        x: grid.x.clone(),
        y: grid.y.clone(),
        yaw: grid.yaw.clone(),
        depth: grid.depth.clone(),
        linear_stiffness: gains.iter().map(|g| g.linear).collect(),
        torsional_stiffness: gains.iter().map(|g| g.torsional).collect(),
    }
}

pub fn record_to_msg(record: &ScoopRecord, header: Header) -> msg::ScoopResult {
    msg::ScoopResult {
        header,
        episode_id: record.episode_id.clone(),
        attempt: record.attempt,
        observation_id: record.observation_id,
        action: action_to_msg(&record.action),
        predicted_mean_cm3: record.predicted_mean_cm3,
        predicted_std_cm3: record.predicted_std_cm3,
        volume_cm3: record.volume_cm3,
        status: record.status.code(),
        reason: record.reason.clone(),
    }
}

pub fn record_from_msg(m: &msg::ScoopResult) -> Result<ScoopRecord, ConvertError> {
    Ok(ScoopRecord {
        episode_id: m.episode_id.clone(),
        attempt: m.attempt,
        observation_id: m.observation_id,
        action: action_from_msg(&m.action)?,
        predicted_mean_cm3: m.predicted_mean_cm3,
        predicted_std_cm3: m.predicted_std_cm3,
        volume_cm3: m.volume_cm3,
        status: ScoopStatus::from_code(m.status).ok_or(ConvertError::Status(m.status))?,
        reason: m.reason.clone(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use scoop_core::ScoopConfig;

    fn grid() -> ActionGrid {
        let c = ScoopConfig::paper_defaults();
        ActionGrid::new(&c.action_grid, &c.stiffness).unwrap()
    }

    #[test]
    fn transforms_round_trip_and_bad_quaternions_are_refused() {
        let pose = Isometry3::from_parts(
            Translation3::new(0.45, 0.30, 1.05),
            UnitQuaternion::from_euler_angles(3.1, 0.01, -0.02),
        );
        let m = transform_stamped(&pose, Header::default(), "camera_color_optical_frame");
        let back = transform_from_msg(&m).unwrap();
        assert!((back.to_homogeneous() - pose.to_homogeneous()).norm() < 1e-12);
        let mut bad = m.clone();
        bad.transform.rotation.w = 2.0;
        assert!(transform_from_msg(&bad)
            .unwrap_err()
            .to_string()
            .contains("norm"));
        bad.transform.rotation.w = f64::NAN;
        assert!(transform_from_msg(&bad).is_err());
    }

    #[test]
    fn every_grid_action_round_trips_through_its_message() {
        let grid = grid();
        for a in grid.actions() {
            assert_eq!(action_from_msg(&action_to_msg(&a)).unwrap(), a);
        }
    }

    #[test]
    fn status_codes_match_the_message_constants() {
        use scoop_msgs::msg::scoop_status as s;
        let pairs = [
            (ScoopStatus::Succeeded, s::SUCCEEDED),
            (ScoopStatus::Jammed, s::JAMMED),
            (ScoopStatus::Unreachable, s::UNREACHABLE),
            (ScoopStatus::Timeout, s::TIMEOUT),
            (ScoopStatus::Aborted, s::ABORTED),
            (ScoopStatus::MeasurementFailed, s::MEASUREMENT_FAILED),
        ];
        for (status, code) in pairs {
            assert_eq!(status.code(), code);
        }
        assert_eq!(Stiffness::Soft.code(), msg::ScoopAction::STIFFNESS_SOFT);
        assert_eq!(Stiffness::Hard.code(), msg::ScoopAction::STIFFNESS_HARD);
    }

    #[test]
    fn malformed_actions_name_the_field() {
        let good = action_to_msg(&grid().action(5).unwrap());
        let cases: Vec<(msg::ScoopAction, &str)> = vec![
            (
                msg::ScoopAction {
                    x: f64::NAN,
                    ..good.clone()
                },
                "ScoopAction.x",
            ),
            (
                msg::ScoopAction {
                    depth: -0.01,
                    ..good.clone()
                },
                "ScoopAction.depth",
            ),
            (
                msg::ScoopAction {
                    stiffness: 7,
                    ..good.clone()
                },
                "ScoopAction.stiffness = 7",
            ),
            (
                msg::ScoopAction {
                    linear_stiffness: 0.0,
                    ..good.clone()
                },
                "ScoopAction.linear_stiffness",
            ),
            (
                msg::ScoopAction {
                    grid_index: -5,
                    ..good.clone()
                },
                "ScoopAction.grid_index = -5",
            ),
        ];
        for (m, expected) in cases {
            let err = action_from_msg(&m).unwrap_err().to_string();
            assert!(err.contains(expected), "{err}");
        }
    }

    #[test]
    fn grid_message_lists_gains_per_level() {
        let m = grid_to_msg(&grid());
        assert_eq!(
            (m.x.len(), m.y.len(), m.yaw.len(), m.depth.len()),
            (15, 12, 8, 4)
        );
        assert_eq!(m.linear_stiffness, vec![250.0, 750.0]);
        assert_eq!(m.torsional_stiffness, vec![6.0, 20.0]);
    }
}
