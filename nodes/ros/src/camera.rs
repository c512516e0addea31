//! RGB-D frames <-> the topics of an RGB-D camera driver, as
//! realsense2_camera publishes them: a colour `Image` (rgb8), a depth
//! `Image` aligned to it (16UC1 in mm, or 32FC1 in m) and a `CameraInfo`
//! for each, all with one stamp and the colour optical frame.
//!
//! The simulator publishes through [`frame_to_messages`]; whoever reads a
//! camera (the perception node, bag tools, tests) goes back through
//! [`frame_from_messages`], which checks every message the way a frame
//! from a real driver or a bag must be checked.

use scoop_core::{CameraIntrinsics, RgbdFrame};
use scoop_msgs::sensor_msgs::{CameraInfo, Image, RegionOfInterest};
use scoop_msgs::std_msgs::Header;

use crate::image::{self, DepthImage, ImageError};

/// How depth travels; in parameter files by its encoding name.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Deserialize)]
#[serde(try_from = "String")]
pub enum DepthEncoding {
    /// 16UC1, millimetres, 0 = no return (RealSense's default).
    Millimetres,
    /// 32FC1, metres, NaN = no return.
    Metres,
}

impl DepthEncoding {
    pub fn parse(s: &str) -> Result<Self, CameraError> {
        match s {
            "16UC1" => Ok(Self::Millimetres),
            "32FC1" => Ok(Self::Metres),
            other => Err(CameraError::DepthEncoding(other.to_string())),
        }
    }

    pub fn as_str(self) -> &'static str {
        match self {
            Self::Millimetres => "16UC1",
            Self::Metres => "32FC1",
        }
    }

    /// `depth` (m, NaN = no return) as an Image in this encoding.
    pub fn image(self, depth: &DepthImage, header: Header) -> Image {
        match self {
            Self::Millimetres => image::from_depth_m_as_mm(depth, header),
            Self::Metres => image::from_depth_m(depth, header),
        }
    }
}

impl TryFrom<String> for DepthEncoding {
    type Error = CameraError;
    fn try_from(s: String) -> Result<Self, CameraError> {
        Self::parse(&s)
    }
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CameraError {
    #[error("depth encoding {0:?}: expected 16UC1 (mm) or 32FC1 (m)")]
    DepthEncoding(String),
    #[error("{which} image: {source}")]
    Image {
        which: &'static str,
        source: ImageError,
    },
    #[error("colour is {color_w}x{color_h} but depth is {depth_w}x{depth_h}: depth must be aligned to colour")]
    SizeMismatch {
        color_w: u32,
        color_h: u32,
        depth_w: u32,
        depth_h: u32,
    },
    #[error("camera_info is for {info_w}x{info_h} but the images are {width}x{height}")]
    InfoSize {
        info_w: u32,
        info_h: u32,
        width: u32,
        height: u32,
    },
    #[error("camera_info {field} = {value}: {reason}")]
    Intrinsics {
        field: &'static str,
        value: f64,
        reason: &'static str,
    },
    #[error("colour is stamped {color_ns} ns and depth {depth_ns} ns: {gap_ms:.1} ms apart")]
    Unpaired {
        color_ns: i64,
        depth_ns: i64,
        gap_ms: f64,
    },
}

/// The messages of one frame.
#[derive(Clone, Debug, PartialEq)]
pub struct CameraMessages {
    pub color: Image,
    pub depth: Image,
    /// One `CameraInfo` serves both streams: depth is aligned to colour.
    pub info: CameraInfo,
}

/// `CameraInfo` of an undistorted pinhole camera (plumb_bob, zero
/// coefficients; R = I; P = [K | 0]), as a rectified stream reports it.
pub fn camera_info(k: &CameraIntrinsics, header: Header) -> CameraInfo {
    CameraInfo {
        header,
        height: k.height,
        width: k.width,
        distortion_model: "plumb_bob".into(),
        d: vec![0.0; 5],
        k: [k.fx, 0.0, k.cx, 0.0, k.fy, k.cy, 0.0, 0.0, 1.0],
        r: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        p: [
            k.fx, 0.0, k.cx, 0.0, 0.0, k.fy, k.cy, 0.0, 0.0, 0.0, 1.0, 0.0,
        ],
        binning_x: 0,
        binning_y: 0,
        roi: RegionOfInterest::default(),
    }
}

/// The pinhole intrinsics of a `CameraInfo`, checked: positive focal
/// lengths, principal point inside the image. Distortion is not applied
/// (the suite reads rectified streams).
pub fn intrinsics_from_camera_info(info: &CameraInfo) -> Result<CameraIntrinsics, CameraError> {
    let k = CameraIntrinsics {
        width: info.width,
        height: info.height,
        fx: info.k[0],
        fy: info.k[4],
        cx: info.k[2],
        cy: info.k[5],
    };
    for (field, value) in [("k[0] (fx)", k.fx), ("k[4] (fy)", k.fy)] {
        if !(value.is_finite() && value > 0.0) {
            return Err(CameraError::Intrinsics {
                field,
                value,
                reason: "a focal length must be positive",
            });
        }
    }
    for (field, value, size) in [("k[2] (cx)", k.cx, k.width), ("k[5] (cy)", k.cy, k.height)] {
        if !(value.is_finite() && value >= 0.0 && value <= size as f64) {
            return Err(CameraError::Intrinsics {
                field,
                value,
                reason: "the principal point must lie inside the image",
            });
        }
    }
    Ok(k)
}

/// The messages a camera driver would publish for `frame`, all with
/// `header` (its stamp and the colour optical frame).
pub fn frame_to_messages(
    frame: &RgbdFrame,
    header: Header,
    depth: DepthEncoding,
) -> CameraMessages {
    let k = &frame.intrinsics;
    let color = image::packed_rgb8(k.width, k.height, frame.rgb.clone(), header.clone());
    let depth_image = DepthImage::from_raw(k.width, k.height, frame.depth.clone())
        .expect("an RgbdFrame holds width x height depths");
    let depth = depth.image(&depth_image, header.clone());
    CameraMessages {
        color,
        depth,
        info: camera_info(k, header),
    }
}

/// A frame from a colour image (rgb8 or bgr8), its aligned depth image
/// (16UC1 or 32FC1) and the camera info; every mismatch is an error that
/// says what is wrong.
pub fn frame_from_messages(
    color: &Image,
    depth: &Image,
    info: &CameraInfo,
) -> Result<RgbdFrame, CameraError> {
    let rgb = image::to_rgb8(color).map_err(|source| CameraError::Image {
        which: "colour",
        source,
    })?;
    let d = image::to_depth_m(depth).map_err(|source| CameraError::Image {
        which: "depth",
        source,
    })?;
    if (rgb.width(), rgb.height()) != (d.width(), d.height()) {
        return Err(CameraError::SizeMismatch {
            color_w: rgb.width(),
            color_h: rgb.height(),
            depth_w: d.width(),
            depth_h: d.height(),
        });
    }
    if (info.width, info.height) != (rgb.width(), rgb.height()) {
        return Err(CameraError::InfoSize {
            info_w: info.width,
            info_h: info.height,
            width: rgb.width(),
            height: rgb.height(),
        });
    }
    Ok(RgbdFrame {
        intrinsics: intrinsics_from_camera_info(info)?,
        rgb: rgb.into_raw(),
        depth: d.into_raw(),
    })
}

/// Checks that colour and depth belong to one frame: stamps within
/// `tolerance_ns` (a real driver stamps aligned depth with the colour
/// frame's time; a bag may shift them slightly).
pub fn check_paired(color: &Header, depth: &Header, tolerance_ns: i64) -> Result<(), CameraError> {
    let (c, d) = (color.stamp.as_nanos(), depth.stamp.as_nanos());
    if (c - d).abs() > tolerance_ns {
        return Err(CameraError::Unpaired {
            color_ns: c,
            depth_ns: d,
            gap_ms: (c - d).abs() as f64 * 1e-6,
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use scoop_msgs::builtin_interfaces::Time;

    fn frame() -> RgbdFrame {
        let intrinsics = CameraIntrinsics {
            width: 4,
            height: 3,
            fx: 600.0,
            fy: 610.0,
            cx: 1.5,
            cy: 1.0,
        };
        RgbdFrame {
            intrinsics,
            rgb: (0..36).map(|v| v as u8 * 7).collect(),
            depth: vec![
                1.0,
                1.001,
                f32::NAN,
                0.999,
                0.5,
                0.25,
                2.0,
                1.5,
                1.25,
                1.125,
                0.75,
                0.875,
            ],
        }
    }

    fn header(ns: i64) -> Header {
        Header::new(Time::from_nanos(ns), "camera_color_optical_frame")
    }

    #[test]
    fn frames_round_trip_in_both_depth_encodings() {
        let f = frame();
        for encoding in [DepthEncoding::Millimetres, DepthEncoding::Metres] {
            let m = frame_to_messages(&f, header(5), encoding);
            assert_eq!(m.depth.encoding, encoding.as_str());
            assert_eq!(
                (m.color.header.clone(), m.info.header.clone()),
                (header(5), header(5))
            );
            let back = frame_from_messages(&m.color, &m.depth, &m.info).unwrap();
            assert_eq!((back.intrinsics, &back.rgb), (f.intrinsics, &f.rgb));
            for (a, b) in back.depth.iter().zip(&f.depth) {
                // 16UC1 keeps whole millimetres; NaN (no return) survives as NaN.
                assert!(
                    a.is_nan() && b.is_nan() || (a - b).abs() <= 5e-4,
                    "{a} vs {b}"
                );
            }
        }
    }

    #[test]
    fn mismatched_messages_are_refused_with_what_is_wrong() {
        let m = frame_to_messages(&frame(), header(5), DepthEncoding::Millimetres);
        let mut small = frame();
        small.intrinsics.width = 2;
        small.intrinsics.height = 6;
        let other = frame_to_messages(&small, header(5), DepthEncoding::Metres);
        let err = frame_from_messages(&m.color, &other.depth, &m.info).unwrap_err();
        assert!(
            matches!(err, CameraError::SizeMismatch { depth_w: 2, .. }),
            "{err}"
        );
        let err = frame_from_messages(&m.color, &m.depth, &other.info).unwrap_err();
        assert!(err.to_string().contains("camera_info is for 2x6"), "{err}");
        let err = frame_from_messages(&m.depth, &m.depth, &m.info).unwrap_err();
        assert!(err.to_string().starts_with("colour image"), "{err}");
        let mut bad = m.info.clone();
        bad.k[0] = 0.0;
        let err = frame_from_messages(&m.color, &m.depth, &bad).unwrap_err();
        assert!(err.to_string().contains("fx"), "{err}");
        assert!(check_paired(&header(0), &header(2_000_000), 1_000_000).is_err());
        assert!(check_paired(&header(0), &header(500_000), 1_000_000).is_ok());
        assert!(DepthEncoding::parse("8UC1").is_err());
    }
}

/// The first image stamped at or after `after_ns` (0: any), with a
/// camera_info also stamped at or after it, from a camera's two
/// subscriptions; unreadable samples are skipped. An info from before
/// `after_ns` may still sit in the reader's queue and describe a frame of
/// another size, so it never describes the image (the rule of
/// [`next_frame`]); whichever of the two comes first waits for the other.
pub async fn next_image(
    images: &ros2_client::Subscription<Image>,
    infos: &ros2_client::Subscription<CameraInfo>,
    after_ns: i64,
) -> (Image, CameraInfo) {
    use futures::StreamExt;
    let (images, infos) = (images.async_stream(), infos.async_stream());
    futures::pin_mut!(images, infos);
    let (mut image, mut info): (Option<Image>, Option<CameraInfo>) = (None, None);
    loop {
        tokio::select! {
            Some(Ok((m, _))) = infos.next() => {
                if m.header.stamp.as_nanos() >= after_ns {
                    info = Some(m);
                }
            }
            Some(Ok((m, _))) = images.next() => {
                if m.header.stamp.as_nanos() >= after_ns && image.is_none() {
                    image = Some(m);
                }
            }
            else => continue,
        }
        if let (Some(m), Some(i)) = (&image, &info) {
            return (m.clone(), i.clone());
        }
    }
}

/// The next colour and aligned depth image with one stamp, and a
/// camera_info, all stamped at or after `after_ns` (0: any), from a
/// camera's three subscriptions. Unreadable samples are skipped; a pair is
/// matched by exact stamp, as a RealSense driver stamps both images.
pub async fn next_frame(
    colors: &ros2_client::Subscription<Image>,
    depths: &ros2_client::Subscription<Image>,
    infos: &ros2_client::Subscription<CameraInfo>,
    after_ns: i64,
) -> (Image, Image, CameraInfo) {
    use futures::StreamExt;
    let (colors, depths, infos) = (
        colors.async_stream(),
        depths.async_stream(),
        infos.async_stream(),
    );
    futures::pin_mut!(colors, depths, infos);
    let mut by_stamp: std::collections::HashMap<i64, (Option<Image>, Option<Image>)> =
        Default::default();
    let mut info: Option<CameraInfo> = None;
    loop {
        let (stamp, is_color, image) = tokio::select! {
            Some(Ok((m, _))) = colors.next() => (m.header.stamp.as_nanos(), true, m),
            Some(Ok((m, _))) = depths.next() => (m.header.stamp.as_nanos(), false, m),
            Some(Ok((m, _))) = infos.next() => {
                if m.header.stamp.as_nanos() >= after_ns {
                    info = Some(m);
                }
                continue;
            }
            else => continue,
        };
        if stamp < after_ns {
            continue;
        }
        let pair = by_stamp.entry(stamp).or_default();
        if is_color {
            pair.0 = Some(image)
        } else {
            pair.1 = Some(image)
        }
        if let (Some((Some(c), Some(d))), Some(i)) = (by_stamp.get(&stamp), &info) {
            return (c.clone(), d.clone(), i.clone());
        }
    }
}
