//! A test double of an arm and its driver, in the spirit of ros2_control's
//! mock_components: the joints follow the last command with a first-order
//! lag, and the scoop feels a simple soil (a spring on the depth below a
//! flat surface, pushing up and against the horizontal motion). It is what
//! the controller node is tested against over DDS, and a stand-in arm for
//! trying the suite without one; the terrain simulator is the physical one.

use nalgebra::Vector3;
use serde::Deserialize;

use crate::platform::Platform;

/// A flat soil surface under the whole tray.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
pub struct SoilContact {
    /// m, surface height in the tray frame.
    pub surface_z: f64,
    /// N per m of tip depth, both upward and against the horizontal motion.
    pub stiffness: f64,
}

pub struct MockArm {
    q: Vec<f64>,
    target: Vec<f64>,
    velocity: Vec<f64>,
    /// s of the first-order lag.
    pub time_constant: f64,
    pub soil: Option<SoilContact>,
    last_tip: Option<Vector3<f64>>,
    tip_velocity: Vector3<f64>,
}

impl MockArm {
    pub fn new(start: Vec<f64>, time_constant: f64, soil: Option<SoilContact>) -> Self {
        let n = start.len();
        Self {
            target: start.clone(),
            q: start,
            velocity: vec![0.0; n],
            time_constant,
            soil,
            last_tip: None,
            tip_velocity: Vector3::zeros(),
        }
    }

    pub fn joints(&self) -> &[f64] {
        &self.q
    }

    pub fn velocities(&self) -> &[f64] {
        &self.velocity
    }

    /// Takes a joint command; a command of the wrong size or with a
    /// non-finite value is ignored, as a driver would refuse it.
    pub fn command(&mut self, q: &[f64]) -> bool {
        if q.len() != self.q.len() || q.iter().any(|v| !v.is_finite()) {
            return false;
        }
        self.target = q.to_vec();
        true
    }

    /// Advances `dt` seconds (exact first-order response to the held target).
    pub fn step(&mut self, platform: &Platform, dt: f64) {
        let a = if self.time_constant > 0.0 {
            1.0 - (-dt / self.time_constant).exp()
        } else {
            1.0
        };
        for ((q, t), v) in self
            .q
            .iter_mut()
            .zip(&self.target)
            .zip(self.velocity.iter_mut())
        {
            let dq = (t - *q) * a;
            *q += dq;
            *v = if dt > 0.0 { dq / dt } else { 0.0 };
        }
        if let Ok(pose) = platform.arm.fk(&self.q) {
            let tip = (platform.tray_from_base * pose).translation.vector;
            if let (Some(last), true) = (self.last_tip, dt > 0.0) {
                self.tip_velocity = (tip - last) / dt;
            }
            self.last_tip = Some(tip);
        }
    }

    /// The soil's force (N) and torque (N m) on the scoop, tray frame.
    pub fn wrench(&self) -> (Vector3<f64>, Vector3<f64>) {
        let (Some(soil), Some(tip)) = (self.soil, self.last_tip) else {
            return (Vector3::zeros(), Vector3::zeros());
        };
        let depth = soil.surface_z - tip.z;
        if depth <= 0.0 {
            return (Vector3::zeros(), Vector3::zeros());
        }
        let horizontal = Vector3::new(self.tip_velocity.x, self.tip_velocity.y, 0.0);
        let against = if horizontal.norm() > 1e-6 {
            -horizontal.normalize()
        } else {
            Vector3::zeros()
        };
        (
            soil.stiffness * depth * (Vector3::z() + against),
            Vector3::zeros(),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    #[test]
    fn follows_commands_with_a_lag_and_feels_the_soil_below_its_surface() {
        let root = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."));
        let platform = Platform::load(&root.join("config/platforms/uiuc_ur5e.yaml"), root).unwrap();
        let home = platform.config.home.clone();
        let mut arm = MockArm::new(
            home.clone(),
            0.02,
            Some(SoilContact {
                surface_z: 1.0,
                stiffness: 100.0,
            }),
        );
        let mut target = home.clone();
        target[0] += 0.1;
        assert!(arm.command(&target));
        assert!(!arm.command(&[0.0; 3]) && !arm.command(&[f64::NAN; 6]));
        arm.step(&platform, 0.02);
        // One time constant: 63 % of the way.
        assert!((arm.joints()[0] - home[0] - 0.1 * (1.0 - (-1f64).exp())).abs() < 1e-12);
        for _ in 0..50 {
            arm.step(&platform, 0.02);
        }
        assert!((arm.joints()[0] - target[0]).abs() < 1e-6);
        // The home tip is below this test's high surface: pushed up.
        let tip = (platform.tray_from_base * platform.arm.fk(arm.joints()).unwrap())
            .translation
            .vector;
        let (f, _) = arm.wrench();
        assert!(
            tip.z < 1.0 && (f.z - 100.0 * (1.0 - tip.z)).abs() < 1e-9,
            "tip {tip}, force {f}"
        );
        arm.soil = None;
        assert_eq!(arm.wrench().0, Vector3::zeros());
    }
}
