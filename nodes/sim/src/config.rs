//! Simulator settings (config/sim.yaml).

use std::path::Path;

use scoop_core::config::{check_range, load_yaml_file, ConfigError, Validate};
use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrayConfig {
    pub length: f64,
    pub width: f64,
    pub wall_height: f64,
    pub cell: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScoopGeometry {
    pub width: f64,
    pub length: f64,
    pub wall_height: f64,
    pub edge_thickness: f64,
    pub swell: f64,
    pub intake_scale: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PhysicsConfig {
    pub gravity: f64,
    pub rake_deg: f64,
    pub substep: f64,
    pub control_period: f64,
    pub jam_lag: f64,
    pub force_limit: f64,
    pub repeatability: f64,
    pub relax_iterations: usize,
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DepthNoise {
    pub a: f64,
    pub b: f64,
    pub z0: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraConfig {
    pub width: u32,
    pub height: u32,
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    pub position: [f64; 3],
    pub tilt_jitter_deg: f64,
    pub depth_noise: DepthNoise,
    pub depth_quantum: f64,
    pub dark_dropout: f64,
    pub edge_dropout: f64,
    pub exposure_jitter: f64,
    pub white_balance_jitter: f64,
    pub read_noise: f64,
    pub shot_noise: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MeasurementConfig {
    pub pose: [f64; 3],
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimConfig {
    pub tray: TrayConfig,
    pub scoop: ScoopGeometry,
    pub physics: PhysicsConfig,
    pub camera: CameraConfig,
    pub measurement: MeasurementConfig,
}

impl CameraConfig {
    /// The pinhole part of the camera, as frames carry it.
    pub fn intrinsics(&self) -> scoop_core::CameraIntrinsics {
        scoop_core::CameraIntrinsics {
            width: self.width,
            height: self.height,
            fx: self.fx,
            fy: self.fy,
            cx: self.cx,
            cy: self.cy,
        }
    }
}

impl SimConfig {
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        load_yaml_file(path)
    }

    /// The shipped config/sim.yaml (for tests and tools in a checkout).
    pub fn shipped() -> Result<Self, ConfigError> {
        Self::load(&crate::config_path("sim.yaml"))
    }

    pub fn nx(&self) -> usize {
        (self.tray.length / self.tray.cell).round() as usize
    }

    pub fn ny(&self) -> usize {
        (self.tray.width / self.tray.cell).round() as usize
    }
}

impl Validate for SimConfig {
    fn validate(&self, s: &str) -> Result<(), ConfigError> {
        let t = &self.tray;
        check_range(s, "tray.length", t.length, 0.1, 5.0)?;
        check_range(s, "tray.width", t.width, 0.1, 5.0)?;
        check_range(s, "tray.wall_height", t.wall_height, 0.01, 1.0)?;
        check_range(s, "tray.cell", t.cell, 0.0005, 0.02)?;
        let g = &self.scoop;
        check_range(s, "scoop.width", g.width, 0.01, 0.5)?;
        check_range(s, "scoop.length", g.length, 0.01, 0.5)?;
        check_range(s, "scoop.wall_height", g.wall_height, 0.005, 0.3)?;
        check_range(s, "scoop.edge_thickness", g.edge_thickness, 0.0005, 0.02)?;
        check_range(s, "scoop.swell", g.swell, 1.0, 2.0)?;
        check_range(s, "scoop.intake_scale", g.intake_scale, 0.0, 1.0)?;
        let p = &self.physics;
        check_range(s, "physics.gravity", p.gravity, 0.1, 30.0)?;
        check_range(s, "physics.rake_deg", p.rake_deg, 10.0, 80.0)?;
        check_range(s, "physics.substep", p.substep, 1e-4, 0.01)?;
        check_range(s, "physics.control_period", p.control_period, 1e-4, 0.05)?;
        check_range(s, "physics.jam_lag", p.jam_lag, 0.001, 0.2)?;
        check_range(s, "physics.force_limit", p.force_limit, 1.0, 1000.0)?;
        check_range(s, "physics.repeatability", p.repeatability, 0.0, 0.01)?;
        let c = &self.camera;
        if c.width == 0 || c.height == 0 || c.width > 4096 || c.height > 4096 {
            return Err(ConfigError::invalid(
                s,
                "camera.width",
                format!("{}x{}", c.width, c.height),
                "must be 1..4096 each",
            ));
        }
        check_range(s, "camera.fx", c.fx, 10.0, 10_000.0)?;
        check_range(s, "camera.fy", c.fy, 10.0, 10_000.0)?;
        check_range(
            s,
            "camera.position[2]",
            c.position[2],
            t.wall_height + 0.05,
            5.0,
        )?;
        check_range(s, "camera.dark_dropout", c.dark_dropout, 0.0, 1.0)?;
        check_range(s, "camera.edge_dropout", c.edge_dropout, 0.0, 1.0)?;
        check_range(
            s,
            "measurement.pose[2]",
            self.measurement.pose[2],
            t.wall_height,
            c.position[2] - 0.2,
        )?;
        Ok(())
    }
}
