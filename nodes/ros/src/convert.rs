//! Conversions between the domain types of scoop_core and their messages.
//! Messages come from outside, so the message-to-domain direction checks
//! what it reads.

use scoop_core::{Action, ActionGrid, ImpedanceGains, ScoopRecord, ScoopStatus, Stiffness};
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
        action: action_to_msg(&record.action),
        volume_cm3: record.volume_cm3,
        status: record.status.code(),
        reason: record.reason.clone(),
    }
}

pub fn record_from_msg(m: &msg::ScoopResult) -> Result<ScoopRecord, ConvertError> {
    Ok(ScoopRecord {
        episode_id: m.episode_id.clone(),
        attempt: m.attempt,
        action: action_from_msg(&m.action)?,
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
