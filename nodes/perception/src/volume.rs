//! Scooped volume from depth at the measurement pose (the paper measures
//! it with the depth camera; its Eq. (1) reward). The scoop, held still
//! before the camera, is seen once empty (`scoop volume calibrate`) and
//! once after each scoop: the volume is the height gained over every pixel
//! the empty scoop covered, times the pixel's footprint on the scoop floor.

use std::path::Path;

use nalgebra::{Isometry3, Point3};
use scoop_core::CameraIntrinsics;
use serde::{Deserialize, Serialize};

#[derive(Debug, thiserror::Error)]
pub enum VolumeError {
    #[error("{path}: {reason}")]
    Calibration { path: String, reason: String },
    #[error("the scoop image is {got_w}x{got_h}, the calibration {want_w}x{want_h}")]
    Size {
        got_w: u32,
        got_h: u32,
        want_w: u32,
        want_h: u32,
    },
    #[error("the camera's intrinsics differ from the calibration's ({0})")]
    Intrinsics(String),
    #[error("only {seen} of the empty scoop's {pixels} pixels have depth (at least {min:.0} % needed): occluded or out of view")]
    TooFewPixels {
        seen: usize,
        pixels: usize,
        min: f64,
    },
    #[error("{volume_cm3:.1} cm^3: the scoop looks emptier than when calibrated (beyond {floor_cm3} cm^3 of noise): moved, tilted or recalibration needed")]
    Negative { volume_cm3: f64, floor_cm3: f64 },
    #[error("no empty-scoop pixel in the calibration image")]
    EmptyCalibration,
}

/// The empty scoop as the camera sees it at the measurement pose: depth
/// (m) per pixel of the whole image, NaN off the scoop.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EmptyScoop {
    pub width: u32,
    pub height: u32,
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    /// Row-major, `width * height`; NaN (null in JSON) where no scoop.
    pub depth: Vec<Option<f32>>,
}

/// How a measurement is judged trustworthy.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VolumeLimits {
    /// Share of the empty scoop's pixels that must have depth.
    pub min_valid_fraction: f64,
    /// cm^3 of negative volume depth noise may give; below it is an error.
    pub negative_floor_cm3: f64,
}

/// One measurement.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VolumeMeasurement {
    pub volume_cm3: f64,
    /// Scoop pixels that had depth in both images.
    pub pixels: usize,
}

impl EmptyScoop {
    /// From a depth image (NaN or non-positive off the scoop).
    pub fn new(k: &CameraIntrinsics, depth: &[f32]) -> Result<Self, VolumeError> {
        let cells: Vec<Option<f32>> = depth
            .iter()
            .map(|&d| (d.is_finite() && d > 0.0).then_some(d))
            .collect();
        if cells.iter().all(Option::is_none) {
            return Err(VolumeError::EmptyCalibration);
        }
        Ok(Self {
            width: k.width,
            height: k.height,
            fx: k.fx,
            fy: k.fy,
            cx: k.cx,
            cy: k.cy,
            depth: cells,
        })
    }

    pub fn intrinsics(&self) -> CameraIntrinsics {
        CameraIntrinsics {
            width: self.width,
            height: self.height,
            fx: self.fx,
            fy: self.fy,
            cx: self.cx,
            cy: self.cy,
        }
    }

    pub fn save(&self, path: &Path) -> Result<(), VolumeError> {
        let err = |reason: String| VolumeError::Calibration {
            path: path.display().to_string(),
            reason,
        };
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir).map_err(|e| err(e.to_string()))?;
        }
        let text = serde_json::to_string(self).map_err(|e| err(e.to_string()))?;
        std::fs::write(path, text).map_err(|e| err(e.to_string()))
    }

    pub fn load(path: &Path) -> Result<Self, VolumeError> {
        let err = |reason: String| VolumeError::Calibration {
            path: path.display().to_string(),
            reason,
        };
        let text = std::fs::read_to_string(path).map_err(|e| {
            err(format!(
                "{e} (record one with `scoop volume calibrate` while the scoop is empty at the measurement pose)"
            ))
        })?;
        let s: Self = serde_json::from_str(&text).map_err(|e| err(e.to_string()))?;
        if s.depth.len() != s.width as usize * s.height as usize {
            return Err(err(format!(
                "{} depth values for {}x{}",
                s.depth.len(),
                s.width,
                s.height
            )));
        }
        Ok(s)
    }

    /// Pixels of the scoop.
    pub fn pixels(&self) -> usize {
        self.depth.iter().filter(|d| d.is_some()).count()
    }
}

/// m^3 the scoop in `depth` holds over the empty scoop, with the camera at
/// `tray_from_camera`: per pixel, the tray-frame height of the seen point
/// above the empty scoop's, times the pixel's footprint on the scoop
/// floor. Signed: clipping at zero would turn depth noise into volume.
pub fn volume_over_empty(
    empty: &EmptyScoop,
    tray_from_camera: &Isometry3<f64>,
    depth: &[f32],
) -> (f64, usize) {
    let (w, h) = (empty.width as usize, empty.height as usize);
    let height_of = |u: usize, v: usize, z: f64| {
        let (pu, pv) = (u as f64 + 0.5, v as f64 + 0.5);
        tray_from_camera
            .transform_point(&Point3::new(
                (pu - empty.cx) / empty.fx * z,
                (pv - empty.cy) / empty.fy * z,
                z,
            ))
            .z
    };
    let (mut total, mut pixels) = (0.0, 0);
    for v in 0..h {
        for u in 0..w {
            let i = v * w + u;
            let (Some(z_empty), Some(&z_full)) = (empty.depth[i], depth.get(i)) else {
                continue;
            };
            if !z_full.is_finite() || z_full <= 0.0 {
                continue;
            }
            let (z_empty, z_full) = (z_empty as f64, z_full as f64);
            let area = (z_empty / empty.fx) * (z_empty / empty.fy);
            total += (height_of(u, v, z_full) - height_of(u, v, z_empty)) * area;
            pixels += 1;
        }
    }
    (total, pixels)
}

/// The measurement, or why it is not to be trusted.
pub fn measure_volume(
    empty: &EmptyScoop,
    k: &CameraIntrinsics,
    tray_from_camera: &Isometry3<f64>,
    depth: &[f32],
    limits: &VolumeLimits,
) -> Result<VolumeMeasurement, VolumeError> {
    if (k.width, k.height) != (empty.width, empty.height)
        || depth.len() != k.width as usize * k.height as usize
    {
        return Err(VolumeError::Size {
            got_w: k.width,
            got_h: k.height,
            want_w: empty.width,
            want_h: empty.height,
        });
    }
    let e = empty.intrinsics();
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-6 * a.abs().max(1.0);
    if !(close(k.fx, e.fx) && close(k.fy, e.fy) && close(k.cx, e.cx) && close(k.cy, e.cy)) {
        return Err(VolumeError::Intrinsics(format!(
            "fx {} fy {} cx {} cy {} against {} {} {} {}",
            k.fx, k.fy, k.cx, k.cy, e.fx, e.fy, e.cx, e.cy
        )));
    }
    let (volume, pixels) = volume_over_empty(empty, tray_from_camera, depth);
    let total = empty.pixels();
    if (pixels as f64) < limits.min_valid_fraction * total as f64 {
        return Err(VolumeError::TooFewPixels {
            seen: pixels,
            pixels: total,
            min: limits.min_valid_fraction * 100.0,
        });
    }
    let volume_cm3 = volume * 1e6;
    if volume_cm3 < -limits.negative_floor_cm3 {
        return Err(VolumeError::Negative {
            volume_cm3,
            floor_cm3: limits.negative_floor_cm3,
        });
    }
    Ok(VolumeMeasurement {
        // Within the noise floor, an empty scoop reads as empty.
        volume_cm3: volume_cm3.max(0.0),
        pixels,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix3, Rotation3, Translation3, UnitQuaternion};

    /// A straight-down camera 0.6 m above a flat scoop floor at z = 0.4,
    /// the scoop a 40x40 pixel square; 1 mm of depth over 1 px is
    /// (z/fx)^2 * 1 mm.
    fn setup() -> (CameraIntrinsics, Isometry3<f64>, Vec<f32>) {
        let k = CameraIntrinsics {
            width: 64,
            height: 48,
            fx: 600.0,
            fy: 600.0,
            cx: 32.0,
            cy: 24.0,
        };
        let down = Rotation3::from_matrix_unchecked(Matrix3::new(
            1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0,
        ));
        let pose = Isometry3::from_parts(
            Translation3::new(0.5, 0.3, 1.0),
            UnitQuaternion::from_rotation_matrix(&down),
        );
        let mut depth = vec![f32::NAN; 64 * 48];
        for v in 4..44 {
            for u in 12..52 {
                depth[v * 64 + u] = 0.6;
            }
        }
        (k, pose, depth)
    }

    const LIMITS: VolumeLimits = VolumeLimits {
        min_valid_fraction: 0.8,
        negative_floor_cm3: 3.0,
    };

    #[test]
    fn a_layer_over_the_empty_scoop_measures_its_volume() {
        let (k, pose, empty_depth) = setup();
        let empty = EmptyScoop::new(&k, &empty_depth).unwrap();
        assert_eq!(empty.pixels(), 1600);
        // 2 cm of material over the whole scoop.
        let full: Vec<f32> = empty_depth.iter().map(|d| d - 0.02).collect();
        let m = measure_volume(&empty, &k, &pose, &full, &LIMITS).unwrap();
        let expected = 1600.0 * (0.6f64 / 600.0).powi(2) * 0.02 * 1e6;
        assert!(
            (m.volume_cm3 - expected).abs() < 1e-3 * expected,
            "{m:?} vs {expected}"
        );
        let same = measure_volume(&empty, &k, &pose, &empty_depth, &LIMITS).unwrap();
        assert_eq!(same.volume_cm3, 0.0);
    }

    #[test]
    fn untrustworthy_measurements_say_why() {
        let (k, pose, empty_depth) = setup();
        let empty = EmptyScoop::new(&k, &empty_depth).unwrap();
        let hidden = vec![f32::NAN; empty_depth.len()];
        let e = measure_volume(&empty, &k, &pose, &hidden, &LIMITS).unwrap_err();
        assert!(
            e.to_string().contains("only 0 of the empty scoop's 1600"),
            "{e}"
        );
        let deeper: Vec<f32> = empty_depth.iter().map(|d| d + 0.01).collect();
        let e = measure_volume(&empty, &k, &pose, &deeper, &LIMITS).unwrap_err();
        assert!(
            e.to_string().contains("emptier than when calibrated"),
            "{e}"
        );
        let mut other = k;
        other.width = 32;
        let e = measure_volume(&empty, &other, &pose, &empty_depth, &LIMITS).unwrap_err();
        assert!(
            e.to_string().contains("32x48, the calibration 64x48"),
            "{e}"
        );
        assert!(matches!(
            EmptyScoop::new(&k, &hidden),
            Err(VolumeError::EmptyCalibration)
        ));
        let dir = std::env::temp_dir().join(format!("scoop_volume_{}", std::process::id()));
        let path = dir.join("empty_scoop.json");
        empty.save(&path).unwrap();
        assert_eq!(EmptyScoop::load(&path).unwrap(), empty);
        let e = EmptyScoop::load(&dir.join("none.json"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("scoop volume calibrate"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
