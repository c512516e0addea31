//! The discrete action grid of the paper: 15 x by 12 y by 8 yaw by 4 depths
//! by 2 stiffness levels = 11,520 candidate scoops.
//!
//! Index order is row-major with stiffness fastest (scoop_msgs/ActionGrid
//! documents the same order on the wire):
//! `index = (((ix * n_y + iy) * n_yaw + iyaw) * n_depth + idepth) * n_stiffness + istiff`.
//! Because depth and stiffness vary fastest, the `n_depth * n_stiffness`
//! actions sharing one (x, y, yaw) are contiguous and share one image patch:
//! `patch_index = index / (n_depth * n_stiffness)`.

use serde::{Deserialize, Serialize};

use crate::action::{Action, Stiffness, StiffnessConfig};
use crate::config::{check_range, ConfigError, Validate};

/// Evenly spaced values from `start` to `stop` inclusive.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AxisSpec {
    pub start: f64,
    pub stop: f64,
    pub count: usize,
}

impl AxisSpec {
    pub fn values(&self) -> Vec<f64> {
        if self.count == 1 {
            return vec![self.start];
        }
        let step = (self.stop - self.start) / (self.count - 1) as f64;
        (0..self.count)
            .map(|i| self.start + step * i as f64)
            .collect()
    }

    fn validate(
        &self,
        source_name: &str,
        field: &str,
        lo: f64,
        hi: f64,
    ) -> Result<(), ConfigError> {
        if self.count == 0 || self.count > 10_000 {
            return Err(ConfigError::invalid(
                source_name,
                &format!("{field}.count"),
                self.count,
                "must be within [1, 10000]",
            ));
        }
        check_range(source_name, &format!("{field}.start"), self.start, lo, hi)?;
        check_range(source_name, &format!("{field}.stop"), self.stop, lo, hi)?;
        if self.stop < self.start || (self.count == 1 && self.stop != self.start) {
            return Err(ConfigError::invalid(
                source_name,
                &format!("{field}.stop"),
                self.stop,
                format!(
                    "must be >= start ({}), and equal to it when count is 1",
                    self.start
                ),
            ));
        }
        Ok(())
    }
}

/// The grid as configured (config/scoop.yaml, `action_grid`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActionGridConfig {
    /// Frame of x, y and yaw: the tray frame (origin at a tray corner on the
    /// floor, x along the 0.9 m side, y along the 0.6 m side, z up).
    pub frame_id: String,
    /// m.
    pub x: AxisSpec,
    /// m.
    pub y: AxisSpec,
    /// Degrees, converted to radians in the grid.
    pub yaw_deg: AxisSpec,
    /// m below the surface.
    pub depth: AxisSpec,
    /// Stiffness levels in index order; gains come from `stiffness.levels`.
    pub stiffness_levels: Vec<Stiffness>,
}

impl ActionGridConfig {
    /// The paper's grid, centred in the 0.9 m x 0.6 m tray: x every 3 cm,
    /// y every 2 cm, yaw every 45 deg, depth 3 to 8 cm, soft and hard.
    pub fn paper_defaults() -> Self {
        Self {
            frame_id: "tray".to_string(),
            x: AxisSpec {
                start: 0.24,
                stop: 0.66,
                count: 15,
            },
            y: AxisSpec {
                start: 0.19,
                stop: 0.41,
                count: 12,
            },
            yaw_deg: AxisSpec {
                start: 0.0,
                stop: 315.0,
                count: 8,
            },
            depth: AxisSpec {
                start: 0.03,
                stop: 0.08,
                count: 4,
            },
            stiffness_levels: vec![Stiffness::Soft, Stiffness::Hard],
        }
    }
}

impl Validate for ActionGridConfig {
    fn validate(&self, source_name: &str) -> Result<(), ConfigError> {
        if self.frame_id.trim().is_empty() {
            return Err(ConfigError::invalid(
                source_name,
                "frame_id",
                "\"\"",
                "must name a frame",
            ));
        }
        self.x.validate(source_name, "x", -10.0, 10.0)?;
        self.y.validate(source_name, "y", -10.0, 10.0)?;
        self.yaw_deg
            .validate(source_name, "yaw_deg", -360.0, 360.0)?;
        self.depth.validate(source_name, "depth", 0.0, 0.5)?;
        if self.stiffness_levels.is_empty() {
            return Err(ConfigError::invalid(
                source_name,
                "stiffness_levels",
                "[]",
                "needs at least one level",
            ));
        }
        Ok(())
    }
}

/// Position of one action along each grid axis.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct GridIndex {
    pub ix: usize,
    pub iy: usize,
    pub iyaw: usize,
    pub idepth: usize,
    pub istiff: usize,
}

/// The expanded grid: axis values plus index arithmetic.
#[derive(Clone, Debug, PartialEq)]
pub struct ActionGrid {
    pub frame_id: String,
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    /// rad.
    pub yaw: Vec<f64>,
    pub depth: Vec<f64>,
    pub stiffness: Vec<Stiffness>,
    gains: Vec<crate::action::ImpedanceGains>,
}

impl ActionGrid {
    /// Expands a validated grid config; fails if a stiffness level has no gains.
    pub fn new(
        config: &ActionGridConfig,
        stiffness: &StiffnessConfig,
    ) -> Result<Self, ConfigError> {
        let gains = config
            .stiffness_levels
            .iter()
            .enumerate()
            .map(|(i, s)| {
                stiffness.gains(*s).ok_or_else(|| {
                    ConfigError::invalid(
                        "action grid",
                        &format!("stiffness_levels[{i}]"),
                        s.name(),
                        "has no gains in stiffness.levels",
                    )
                })
            })
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Self {
            frame_id: config.frame_id.clone(),
            x: config.x.values(),
            y: config.y.values(),
            yaw: config
                .yaw_deg
                .values()
                .into_iter()
                .map(f64::to_radians)
                .collect(),
            depth: config.depth.values(),
            stiffness: config.stiffness_levels.clone(),
            gains,
        })
    }

    /// Number of actions.
    pub fn len(&self) -> usize {
        self.patch_count() * self.actions_per_patch()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Number of distinct (x, y, yaw), i.e. image patches per observation.
    pub fn patch_count(&self) -> usize {
        self.x.len() * self.y.len() * self.yaw.len()
    }

    /// Actions sharing one patch (depth x stiffness).
    pub fn actions_per_patch(&self) -> usize {
        self.depth.len() * self.stiffness.len()
    }

    pub fn index_of(&self, g: GridIndex) -> Option<usize> {
        if g.ix >= self.x.len()
            || g.iy >= self.y.len()
            || g.iyaw >= self.yaw.len()
            || g.idepth >= self.depth.len()
            || g.istiff >= self.stiffness.len()
        {
            return None;
        }
        Some(
            (((g.ix * self.y.len() + g.iy) * self.yaw.len() + g.iyaw) * self.depth.len()
                + g.idepth)
                * self.stiffness.len()
                + g.istiff,
        )
    }

    pub fn grid_index(&self, index: usize) -> Option<GridIndex> {
        if index >= self.len() {
            return None;
        }
        let mut rest = index;
        let istiff = rest % self.stiffness.len();
        rest /= self.stiffness.len();
        let idepth = rest % self.depth.len();
        rest /= self.depth.len();
        let iyaw = rest % self.yaw.len();
        rest /= self.yaw.len();
        let iy = rest % self.y.len();
        let ix = rest / self.y.len();
        Some(GridIndex {
            ix,
            iy,
            iyaw,
            idepth,
            istiff,
        })
    }

    /// The action at `index`, or None past the end.
    pub fn action(&self, index: usize) -> Option<Action> {
        let g = self.grid_index(index)?;
        Some(Action {
            x: self.x[g.ix],
            y: self.y[g.iy],
            yaw: self.yaw[g.iyaw],
            depth: self.depth[g.idepth],
            stiffness: self.stiffness[g.istiff],
            gains: self.gains[g.istiff],
            grid_index: Some(index),
        })
    }

    /// The patch an action's observation comes from.
    pub fn patch_index(&self, index: usize) -> usize {
        index / self.actions_per_patch()
    }

    /// (x, y, yaw) of a patch.
    pub fn patch_pose(&self, patch: usize) -> Option<(f64, f64, f64)> {
        let a = self.action(patch.checked_mul(self.actions_per_patch())?)?;
        Some((a.x, a.y, a.yaw))
    }

    pub fn actions(&self) -> impl Iterator<Item = Action> + '_ {
        (0..self.len()).filter_map(|i| self.action(i))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn paper_grid() -> ActionGrid {
        ActionGrid::new(
            &ActionGridConfig::paper_defaults(),
            &StiffnessConfig::paper_defaults(),
        )
        .unwrap()
    }

    #[test]
    fn paper_grid_has_11520_actions_and_1440_patches() {
        let grid = paper_grid();
        assert_eq!(grid.len(), 11_520);
        assert_eq!(grid.patch_count(), 1_440);
        assert_eq!(grid.actions_per_patch(), 8);
    }

    #[test]
    fn paper_grid_spacing_matches_the_paper() {
        let grid = paper_grid();
        let steps = |v: &[f64]| v.windows(2).map(|w| w[1] - w[0]).collect::<Vec<_>>();
        assert!(steps(&grid.x).iter().all(|s| (s - 0.03).abs() < 1e-12));
        assert!(steps(&grid.y).iter().all(|s| (s - 0.02).abs() < 1e-12));
        assert!(steps(&grid.yaw)
            .iter()
            .all(|s| (s - std::f64::consts::FRAC_PI_4).abs() < 1e-12));
        assert_eq!(grid.depth.first(), Some(&0.03));
        assert!((grid.depth[3] - 0.08).abs() < 1e-12);
    }

    #[test]
    fn index_round_trips_and_is_stiffness_fastest() {
        let grid = paper_grid();
        for index in [0, 1, 7, 8, 1234, 11_519] {
            let g = grid.grid_index(index).unwrap();
            assert_eq!(grid.index_of(g), Some(index));
        }
        let a0 = grid.action(0).unwrap();
        let a1 = grid.action(1).unwrap();
        assert_eq!(
            (a0.stiffness, a1.stiffness),
            (Stiffness::Soft, Stiffness::Hard)
        );
        assert_eq!(a1.gains.linear, 750.0);
        assert_eq!(grid.action(11_520), None);
        assert_eq!(grid.grid_index(11_520), None);
    }

    #[test]
    fn actions_sharing_a_patch_share_x_y_yaw() {
        let grid = paper_grid();
        for index in 0..grid.len() {
            let a = grid.action(index).unwrap();
            let (x, y, yaw) = grid.patch_pose(grid.patch_index(index)).unwrap();
            assert_eq!((a.x, a.y, a.yaw), (x, y, yaw));
        }
    }

    #[test]
    fn bad_axis_names_field_and_value() {
        let mut config = ActionGridConfig::paper_defaults();
        config.depth.stop = 0.01;
        let err = config
            .validate("scoop.yaml")
            .unwrap_err()
            .within("action_grid")
            .to_string();
        assert!(err.contains("scoop.yaml"), "{err}");
        assert!(err.contains("action_grid.depth.stop"), "{err}");
        assert!(err.contains("0.01"), "{err}");
    }
}
