//! The suite's data as Foxglove messages, one pure function per thing
//! shown. Frame ids are those on /tf (`scoop_ros::names::frames`), so the
//! 3D panel places everything in the tray frame.

use bytes::Bytes;
use foxglove::messages::{
    line_primitive, log, packed_element_field, ArrowPrimitive, CameraCalibration, Color,
    FrameTransform, FrameTransforms, Grid, LinePrimitive, Log, PackedElementField, Point3, Pose,
    PoseInFrame, Quaternion, RawImage, SceneEntity, TextPrimitive, Timestamp, Vector2, Vector3,
};
use nalgebra::{Isometry3, UnitQuaternion};
use scoop_core::{Action, CameraIntrinsics, RgbdFrame, ScoopRecord};
use scoop_perception::TrayHeightmap;
use scoop_planner::score_map::ScoreMap;
use scoop_ros::names::frames;

/// One attempt for the plot panel: the model's prediction for the chosen
/// scoop when it was chosen (+- one std) against what the scoop held.
#[derive(Clone, Debug, PartialEq, foxglove::Encode)]
pub struct AttemptSample {
    pub timestamp: Timestamp,
    pub episode_id: String,
    pub attempt: u32,
    pub predicted_mean_cm3: f64,
    pub predicted_std_cm3: f64,
    pub predicted_low_cm3: f64,
    pub predicted_high_cm3: f64,
    pub measured_cm3: f64,
    pub threshold_cm3: f64,
    /// `ScoopStatus` as text (succeeded, jammed, ...), and why.
    pub status: String,
    pub reason: String,
}

pub fn timestamp(t_ns: u64) -> Timestamp {
    Timestamp::new(
        (t_ns / 1_000_000_000).min(u32::MAX as u64) as u32,
        (t_ns % 1_000_000_000) as u32,
    )
}

fn pose(iso: &Isometry3<f64>) -> Pose {
    let t = iso.translation.vector;
    let q = iso.rotation;
    Pose {
        position: Some(Vector3 {
            x: t.x,
            y: t.y,
            z: t.z,
        }),
        orientation: Some(Quaternion {
            x: q.i,
            y: q.j,
            z: q.k,
            w: q.w,
        }),
    }
}

fn colour(r: f64, g: f64, b: f64, a: f64) -> Option<Color> {
    Some(Color { r, g, b, a })
}

fn point(p: [f64; 3]) -> Point3 {
    Point3 {
        x: p[0],
        y: p[1],
        z: p[2],
    }
}

/// The camera's colour and depth (32FC1, metres along the optical axis,
/// NaN where invalid) in its optical frame; the frame is consumed, its
/// colour bytes moved, not copied.
pub fn camera_images(t_ns: u64, frame: RgbdFrame) -> (RawImage, RawImage) {
    let (w, h) = (frame.intrinsics.width, frame.intrinsics.height);
    let depth: Vec<u8> = frame.depth.iter().flat_map(|d| d.to_le_bytes()).collect();
    let image = |encoding: &str, step: u32, data: Vec<u8>| RawImage {
        timestamp: Some(timestamp(t_ns)),
        frame_id: frames::CAMERA_COLOR_OPTICAL.into(),
        width: w,
        height: h,
        encoding: encoding.into(),
        step,
        data: Bytes::from(data),
    };
    (
        image("rgb8", w * 3, frame.rgb),
        image("32FC1", w * 4, depth),
    )
}

/// The pinhole model of the colour camera (no distortion: rectified).
pub fn calibration(t_ns: u64, k: &CameraIntrinsics) -> CameraCalibration {
    CameraCalibration {
        timestamp: Some(timestamp(t_ns)),
        frame_id: frames::CAMERA_COLOR_OPTICAL.into(),
        width: k.width,
        height: k.height,
        distortion_model: "plumb_bob".into(),
        d: vec![0.0; 5],
        k: vec![k.fx, 0.0, k.cx, 0.0, k.fy, k.cy, 0.0, 0.0, 1.0],
        r: vec![1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        p: vec![
            k.fx, 0.0, k.cx, 0.0, 0.0, k.fy, k.cy, 0.0, 0.0, 0.0, 1.0, 0.0,
        ],
    }
}

/// The tray map as two images seen from above, x to the right and y up
/// (as the score map is drawn): colour (rgb8) and height (32FC1, m above
/// the tray floor). The map's rows run along y from 0, so rows flip.
pub fn tray_map_images(t_ns: u64, map: &TrayHeightmap) -> (RawImage, RawImage) {
    let (nx, ny) = (map.nx, map.ny);
    let mut rgb = Vec::with_capacity(nx * ny * 3);
    let mut height = Vec::with_capacity(nx * ny * 4);
    for iy in (0..ny).rev() {
        for ix in 0..nx {
            let k = iy * nx + ix;
            rgb.extend_from_slice(&map.rgb[k]);
            height.extend_from_slice(&map.height[k].to_le_bytes());
        }
    }
    let image = |encoding: &str, step: usize, data: Vec<u8>| RawImage {
        timestamp: Some(timestamp(t_ns)),
        frame_id: frames::TRAY.into(),
        width: nx as u32,
        height: ny as u32,
        encoding: encoding.into(),
        step: step as u32,
        data: Bytes::from(data),
    };
    (image("rgb8", nx * 3, rgb), image("32FC1", nx * 4, height))
}

/// The terrain surface for the 3D panel: a grid over the tray, each cell
/// its colour and its height as the `elevation` field.
pub fn terrain_grid(t_ns: u64, map: &TrayHeightmap) -> Grid {
    const STRIDE: usize = 8;
    let mut data = Vec::with_capacity(map.nx * map.ny * STRIDE);
    for k in 0..map.nx * map.ny {
        data.extend_from_slice(&map.rgb[k]);
        data.push(255);
        data.extend_from_slice(&map.height[k].to_le_bytes());
    }
    let field =
        |name: &str, offset: u32, ty: packed_element_field::NumericType| PackedElementField {
            name: name.into(),
            offset,
            r#type: ty as i32,
        };
    use packed_element_field::NumericType::{Float32, Uint8};
    Grid {
        timestamp: Some(timestamp(t_ns)),
        frame_id: frames::TRAY.into(),
        pose: Some(pose(&Isometry3::translation(
            map.origin[0],
            map.origin[1],
            0.0,
        ))),
        column_count: map.nx as u32,
        cell_size: Some(Vector2 {
            x: map.cell,
            y: map.cell,
        }),
        row_stride: (map.nx * STRIDE) as u32,
        cell_stride: STRIDE as u32,
        fields: vec![
            field("red", 0, Uint8),
            field("green", 1, Uint8),
            field("blue", 2, Uint8),
            field("alpha", 3, Uint8),
            field("elevation", 4, Float32),
        ],
        data: Bytes::from(data),
    }
}

/// The score map image (the planner's: best score per location, grey
/// where the arm could carry out none of its actions, the chosen one
/// ringed), in the tray frame.
pub fn score_image(t_ns: u64, map: ScoreMap) -> RawImage {
    RawImage {
        timestamp: Some(timestamp(t_ns)),
        frame_id: frames::TRAY.into(),
        width: map.width,
        height: map.height,
        encoding: "rgb8".into(),
        step: map.width * 3,
        data: Bytes::from(map.rgb),
    }
}

/// The tray's walls and floor outline, `size` = x, y extent and wall
/// height (the platform's tray).
pub fn tray_entity(t_ns: u64, size: [f64; 3]) -> SceneEntity {
    let [x, y, z] = size;
    let corners = [[0.0, 0.0], [x, 0.0], [x, y], [0.0, y]];
    let mut points = vec![];
    for i in 0..4 {
        let (a, b) = (corners[i], corners[(i + 1) % 4]);
        for h in [0.0, z] {
            points.push(point([a[0], a[1], h]));
            points.push(point([b[0], b[1], h]));
        }
        points.push(point([a[0], a[1], 0.0]));
        points.push(point([a[0], a[1], z]));
    }
    SceneEntity {
        timestamp: Some(timestamp(t_ns)),
        frame_id: frames::TRAY.into(),
        id: "tray".into(),
        frame_locked: true,
        lines: vec![LinePrimitive {
            r#type: line_primitive::Type::LineList as i32,
            pose: Some(pose(&Isometry3::identity())),
            thickness: 0.004,
            scale_invariant: false,
            points,
            color: colour(0.8, 0.8, 0.85, 1.0),
            ..Default::default()
        }],
        ..Default::default()
    }
}

/// The chosen scoop: an arrow at its start on the surface along its drag
/// direction, the reference path of the scoop tip, and a label.
pub fn chosen_entity(
    t_ns: u64,
    attempt: u32,
    action: &Action,
    surface_z: f64,
    path: &[[f64; 3]],
) -> SceneEntity {
    let at = Isometry3::from_parts(
        nalgebra::Translation3::new(action.x, action.y, surface_z + 0.01),
        UnitQuaternion::from_euler_angles(0.0, 0.0, action.yaw),
    );
    let label = Isometry3::translation(action.x, action.y, surface_z + 0.08);
    SceneEntity {
        timestamp: Some(timestamp(t_ns)),
        frame_id: frames::TRAY.into(),
        id: "chosen_scoop".into(),
        frame_locked: true,
        arrows: vec![ArrowPrimitive {
            pose: Some(pose(&at)),
            shaft_length: 0.05,
            shaft_diameter: 0.008,
            head_length: 0.02,
            head_diameter: 0.018,
            color: colour(1.0, 0.2, 0.1, 1.0),
        }],
        lines: vec![LinePrimitive {
            r#type: line_primitive::Type::LineStrip as i32,
            pose: Some(pose(&Isometry3::identity())),
            thickness: 0.003,
            scale_invariant: false,
            points: path.iter().copied().map(point).collect(),
            color: colour(1.0, 0.6, 0.0, 1.0),
            ..Default::default()
        }],
        texts: vec![TextPrimitive {
            pose: Some(pose(&label)),
            billboard: true,
            font_size: 14.0,
            scale_invariant: true,
            color: colour(1.0, 1.0, 1.0, 1.0),
            text: format!(
                "attempt {attempt}: {:.0} cm deep, {}",
                action.depth * 100.0,
                format!("{:?}", action.stiffness).to_lowercase()
            ),
        }],
        ..Default::default()
    }
}

/// `child`'s pose in `parent`.
pub fn transform(t_ns: u64, parent: &str, child: &str, iso: &Isometry3<f64>) -> FrameTransform {
    let p = pose(iso);
    FrameTransform {
        timestamp: Some(timestamp(t_ns)),
        parent_frame_id: parent.into(),
        child_frame_id: child.into(),
        translation: p.position,
        rotation: p.orientation,
    }
}

pub fn transforms(list: Vec<FrameTransform>) -> FrameTransforms {
    FrameTransforms { transforms: list }
}

/// The scoop tip in the tray frame.
pub fn tip_pose(t_ns: u64, tip: &Isometry3<f64>) -> PoseInFrame {
    PoseInFrame {
        timestamp: Some(timestamp(t_ns)),
        frame_id: frames::TRAY.into(),
        pose: Some(pose(tip)),
    }
}

pub fn attempt_sample(t_ns: u64, record: &ScoopRecord, threshold_cm3: f64) -> AttemptSample {
    let (m, s) = (record.predicted_mean_cm3, record.predicted_std_cm3);
    AttemptSample {
        timestamp: timestamp(t_ns),
        episode_id: record.episode_id.clone(),
        attempt: record.attempt,
        predicted_mean_cm3: m,
        predicted_std_cm3: s,
        predicted_low_cm3: m - s,
        predicted_high_cm3: m + s,
        measured_cm3: record.volume_cm3,
        threshold_cm3,
        status: format!("{:?}", record.status).to_lowercase(),
        reason: record.reason.clone(),
    }
}

/// One line for the log panel.
pub fn log_line(t_ns: u64, warning: bool, message: String) -> Log {
    Log {
        timestamp: Some(timestamp(t_ns)),
        level: if warning {
            log::Level::Warning
        } else {
            log::Level::Info
        } as i32,
        message,
        name: "scoop".into(),
        file: String::new(),
        line: 0,
    }
}

/// What an attempt's result says, for the log panel.
pub fn result_line(record: &ScoopRecord, threshold_cm3: f64) -> String {
    let predicted = if record.predicted_mean_cm3.is_finite() {
        format!(
            "predicted {:.1} +- {:.1}, ",
            record.predicted_mean_cm3, record.predicted_std_cm3
        )
    } else {
        String::new()
    };
    format!(
        "attempt {}: {predicted}measured {:.1} cm^3 (B = {:.0}), {:?}{}{}",
        record.attempt,
        record.volume_cm3,
        threshold_cm3,
        record.status,
        if record.reason.is_empty() { "" } else { ": " },
        record.reason
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn map() -> TrayHeightmap {
        let (nx, ny) = (3, 2);
        TrayHeightmap {
            origin: [0.0, 0.0],
            nx,
            ny,
            cell: 0.3,
            height: (0..nx * ny).map(|k| k as f32 * 0.01).collect(),
            rgb: (0..nx * ny).map(|k| [k as u8, 10 + k as u8, 20]).collect(),
        }
    }

    #[test]
    fn tray_images_show_y_up() {
        let (rgb, height) = tray_map_images(5, &map());
        assert_eq!((rgb.width, rgb.height, rgb.step), (3, 2, 9));
        // Row 0 of the image is the map's last row (largest y).
        assert_eq!(&rgb.data[..3], &[3, 13, 20]);
        assert_eq!(&rgb.data[9..12], &[0, 10, 20]);
        let first = f32::from_le_bytes(height.data[..4].try_into().unwrap());
        assert_eq!(first, 0.03);
    }

    #[test]
    fn the_terrain_grid_is_row_major_in_y_with_colour_and_elevation() {
        let g = terrain_grid(0, &map());
        assert_eq!((g.column_count, g.cell_stride, g.row_stride), (3, 8, 24));
        assert_eq!(g.data.len(), 6 * 8);
        // Cell (ix 1, iy 1): map index 4.
        let c = &g.data[24 + 8..24 + 16];
        assert_eq!(&c[..4], &[4, 14, 20, 255]);
        assert_eq!(f32::from_le_bytes(c[4..8].try_into().unwrap()), 0.04);
        let names: Vec<&str> = g.fields.iter().map(|f| f.name.as_str()).collect();
        assert_eq!(names, ["red", "green", "blue", "alpha", "elevation"]);
    }

    #[test]
    fn the_tray_outline_has_its_twelve_edges() {
        let e = tray_entity(0, [0.9, 0.6, 0.2]);
        assert_eq!(e.lines[0].points.len(), 24);
        let top = e.lines[0].points.iter().filter(|p| p.z == 0.2).count();
        // Four top edges (two ends each) and the upper ends of four posts.
        assert_eq!(top, 12);
    }

    #[test]
    fn camera_images_keep_sizes_and_nan() {
        let k = CameraIntrinsics {
            width: 2,
            height: 1,
            fx: 1.0,
            fy: 1.0,
            cx: 0.5,
            cy: 0.0,
        };
        let frame = RgbdFrame {
            intrinsics: k,
            rgb: vec![1, 2, 3, 4, 5, 6],
            depth: vec![0.5, f32::NAN],
        };
        let (c, d) = camera_images(0, frame);
        assert_eq!((c.step, d.step, d.encoding.as_str()), (6, 8, "32FC1"));
        assert!(f32::from_le_bytes(d.data[4..8].try_into().unwrap()).is_nan());
        assert_eq!(timestamp(1_500_000_000), Timestamp::new(1, 500_000_000));
    }
}
