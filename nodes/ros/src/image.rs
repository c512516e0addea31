//! Validated conversions between `sensor_msgs/Image` and pixel buffers of
//! the `image` crate.
//!
//! A message from a camera driver or a bag is outside input: every size,
//! step and encoding is checked and a mismatch is an [`ImageError`], never a
//! panic. Supported encodings are those the suite meets: rgb8, bgr8 and
//! mono8 colour; 16UC1 (depth in mm, as RealSense publishes) and 32FC1
//! (depth in m).

use image::{GrayImage, ImageBuffer, Luma, RgbImage};
use scoop_msgs::sensor_msgs::Image;
use scoop_msgs::std_msgs::Header;

/// Depth in metres, NaN where invalid.
pub type DepthImage = ImageBuffer<Luma<f32>, Vec<f32>>;
pub type Mono16Image = ImageBuffer<Luma<u16>, Vec<u16>>;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Encoding {
    Rgb8,
    Bgr8,
    Mono8,
    /// 16-bit unsigned, one channel; depth in millimetres by ROS convention.
    U16C1,
    /// 32-bit float, one channel; depth in metres.
    F32C1,
}

impl Encoding {
    pub fn parse(s: &str) -> Result<Self, ImageError> {
        match s {
            "rgb8" => Ok(Self::Rgb8),
            "bgr8" => Ok(Self::Bgr8),
            "mono8" | "8UC1" => Ok(Self::Mono8),
            "16UC1" | "mono16" => Ok(Self::U16C1),
            "32FC1" => Ok(Self::F32C1),
            other => Err(ImageError::UnsupportedEncoding(other.to_string())),
        }
    }

    pub fn as_str(self) -> &'static str {
        match self {
            Self::Rgb8 => "rgb8",
            Self::Bgr8 => "bgr8",
            Self::Mono8 => "mono8",
            Self::U16C1 => "16UC1",
            Self::F32C1 => "32FC1",
        }
    }

    pub fn bytes_per_pixel(self) -> usize {
        match self {
            Self::Rgb8 | Self::Bgr8 => 3,
            Self::Mono8 => 1,
            Self::U16C1 => 2,
            Self::F32C1 => 4,
        }
    }
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ImageError {
    #[error("unsupported image encoding {0:?} (supported: rgb8, bgr8, mono8, 16UC1, 32FC1)")]
    UnsupportedEncoding(String),
    #[error("image encoding is {actual:?}, expected one of {expected:?}")]
    EncodingMismatch {
        actual: String,
        expected: Vec<&'static str>,
    },
    #[error("image is {width}x{height}: both must be positive")]
    Empty { width: u32, height: u32 },
    #[error("image step {step} is smaller than width {width} x {bytes_per_pixel} bytes per pixel ({encoding})")]
    StepTooSmall {
        step: u32,
        width: u32,
        bytes_per_pixel: usize,
        encoding: &'static str,
    },
    #[error("image data has {actual} bytes, expected step {step} x height {height} = {expected}")]
    SizeMismatch {
        actual: usize,
        expected: usize,
        step: u32,
        height: u32,
    },
    #[error(
        "buffer has {actual} pixels values, expected {width} x {height} x {channels} = {expected}"
    )]
    BufferSize {
        actual: usize,
        expected: usize,
        width: u32,
        height: u32,
        channels: usize,
    },
}

/// Checks geometry and returns the encoding and row stride.
fn validate(msg: &Image, allowed: &[Encoding]) -> Result<(Encoding, usize), ImageError> {
    let encoding = Encoding::parse(&msg.encoding)?;
    if !allowed.contains(&encoding) {
        return Err(ImageError::EncodingMismatch {
            actual: msg.encoding.clone(),
            expected: allowed.iter().map(|e| e.as_str()).collect(),
        });
    }
    if msg.width == 0 || msg.height == 0 {
        return Err(ImageError::Empty {
            width: msg.width,
            height: msg.height,
        });
    }
    let row_bytes = msg.width as usize * encoding.bytes_per_pixel();
    if (msg.step as usize) < row_bytes {
        return Err(ImageError::StepTooSmall {
            step: msg.step,
            width: msg.width,
            bytes_per_pixel: encoding.bytes_per_pixel(),
            encoding: encoding.as_str(),
        });
    }
    let expected = msg.step as usize * msg.height as usize;
    if msg.data.len() != expected {
        return Err(ImageError::SizeMismatch {
            actual: msg.data.len(),
            expected,
            step: msg.step,
            height: msg.height,
        });
    }
    Ok((encoding, row_bytes))
}

/// Iterates over the pixel bytes of each row, skipping row padding.
fn rows<'a>(msg: &'a Image, row_bytes: usize) -> impl Iterator<Item = &'a [u8]> + 'a {
    msg.data
        .chunks_exact(msg.step as usize)
        .map(move |row| &row[..row_bytes])
}

/// Colour image from rgb8 or bgr8 (channels reordered to RGB).
pub fn to_rgb8(msg: &Image) -> Result<RgbImage, ImageError> {
    let (encoding, row_bytes) = validate(msg, &[Encoding::Rgb8, Encoding::Bgr8])?;
    let mut out = Vec::with_capacity(row_bytes * msg.height as usize);
    for row in rows(msg, row_bytes) {
        match encoding {
            Encoding::Rgb8 => out.extend_from_slice(row),
            _ => row
                .chunks_exact(3)
                .for_each(|p| out.extend_from_slice(&[p[2], p[1], p[0]])),
        }
    }
    Ok(RgbImage::from_raw(msg.width, msg.height, out).expect("validated size"))
}

pub fn to_mono8(msg: &Image) -> Result<GrayImage, ImageError> {
    let (_, row_bytes) = validate(msg, &[Encoding::Mono8])?;
    let out: Vec<u8> = rows(msg, row_bytes)
        .flat_map(|r| r.iter().copied())
        .collect();
    Ok(GrayImage::from_raw(msg.width, msg.height, out).expect("validated size"))
}

/// Depth in metres from 16UC1 (mm; 0 = no return, becomes NaN) or 32FC1 (m).
pub fn to_depth_m(msg: &Image) -> Result<DepthImage, ImageError> {
    let (encoding, row_bytes) = validate(msg, &[Encoding::U16C1, Encoding::F32C1])?;
    let big = msg.is_bigendian != 0;
    let mut out = Vec::with_capacity(msg.width as usize * msg.height as usize);
    for row in rows(msg, row_bytes) {
        match encoding {
            Encoding::U16C1 => out.extend(row.chunks_exact(2).map(|b| {
                let raw = if big {
                    u16::from_be_bytes([b[0], b[1]])
                } else {
                    u16::from_le_bytes([b[0], b[1]])
                };
                if raw == 0 {
                    f32::NAN
                } else {
                    raw as f32 * 1e-3
                }
            })),
            _ => out.extend(row.chunks_exact(4).map(|b| {
                let bytes = [b[0], b[1], b[2], b[3]];
                let v = if big {
                    f32::from_be_bytes(bytes)
                } else {
                    f32::from_le_bytes(bytes)
                };
                if v.is_finite() && v > 0.0 {
                    v
                } else {
                    f32::NAN
                }
            })),
        }
    }
    Ok(DepthImage::from_raw(msg.width, msg.height, out).expect("validated size"))
}

fn packed(header: Header, width: u32, height: u32, encoding: Encoding, data: Vec<u8>) -> Image {
    Image {
        header,
        height,
        width,
        encoding: encoding.as_str().to_string(),
        is_bigendian: 0,
        step: width * encoding.bytes_per_pixel() as u32,
        data,
    }
}

/// rgb8 from a row-major interleaved buffer of `width * height * 3` bytes
/// (the caller guarantees the size).
pub(crate) fn packed_rgb8(width: u32, height: u32, rgb: Vec<u8>, header: Header) -> Image {
    packed(header, width, height, Encoding::Rgb8, rgb)
}

pub fn from_rgb8(image: &RgbImage, header: Header) -> Image {
    packed(
        header,
        image.width(),
        image.height(),
        Encoding::Rgb8,
        image.as_raw().clone(),
    )
}

pub fn from_mono8(image: &GrayImage, header: Header) -> Image {
    packed(
        header,
        image.width(),
        image.height(),
        Encoding::Mono8,
        image.as_raw().clone(),
    )
}

/// 32FC1 depth in metres (NaN stays NaN).
pub fn from_depth_m(image: &DepthImage, header: Header) -> Image {
    let data = image
        .as_raw()
        .iter()
        .flat_map(|v| v.to_le_bytes())
        .collect();
    packed(header, image.width(), image.height(), Encoding::F32C1, data)
}

/// 16UC1 depth in millimetres, as RealSense publishes (NaN or out of range
/// becomes 0 = no return).
pub fn from_depth_m_as_mm(image: &DepthImage, header: Header) -> Image {
    let data = image
        .as_raw()
        .iter()
        .flat_map(|v| {
            let mm = (v * 1000.0).round();
            let raw = if mm.is_finite() && mm > 0.0 && mm <= u16::MAX as f32 {
                mm as u16
            } else {
                0
            };
            raw.to_le_bytes()
        })
        .collect();
    packed(header, image.width(), image.height(), Encoding::U16C1, data)
}

/// Checks a raw buffer's length before it becomes an image.
pub fn check_buffer(
    len: usize,
    width: u32,
    height: u32,
    channels: usize,
) -> Result<(), ImageError> {
    let expected = width as usize * height as usize * channels;
    if len != expected {
        return Err(ImageError::BufferSize {
            actual: len,
            expected,
            width,
            height,
            channels,
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn header() -> Header {
        Header::new(
            scoop_msgs::builtin_interfaces::Time { sec: 1, nanosec: 2 },
            "camera_color_optical_frame",
        )
    }

    #[test]
    fn rgb8_round_trips_and_bgr8_is_reordered() {
        let img = RgbImage::from_fn(5, 3, |x, y| image::Rgb([x as u8, y as u8, 200]));
        let msg = from_rgb8(&img, header());
        assert_eq!((msg.step, msg.data.len()), (15, 45));
        assert_eq!(to_rgb8(&msg).unwrap(), img);

        let mut bgr = msg.clone();
        bgr.encoding = "bgr8".into();
        bgr.data.chunks_exact_mut(3).for_each(|p| p.swap(0, 2));
        assert_eq!(to_rgb8(&bgr).unwrap(), img);
    }

    #[test]
    fn padded_rows_are_skipped() {
        let mut msg = packed(header(), 2, 2, Encoding::Mono8, vec![1, 2, 99, 3, 4, 99]);
        msg.step = 3;
        assert_eq!(to_mono8(&msg).unwrap().as_raw(), &vec![1, 2, 3, 4]);
    }

    #[test]
    fn depth_encodings_agree_in_metres() {
        let depth = DepthImage::from_fn(4, 2, |x, y| Luma([0.5 + 0.001 * (x + 10 * y) as f32]));
        let f32_msg = from_depth_m(&depth, header());
        let mm_msg = from_depth_m_as_mm(&depth, header());
        assert_eq!(mm_msg.encoding, "16UC1");
        let a = to_depth_m(&f32_msg).unwrap();
        let b = to_depth_m(&mm_msg).unwrap();
        for (p, q) in a.pixels().zip(b.pixels()) {
            assert!((p.0[0] - q.0[0]).abs() < 1e-6);
        }
        let mut big = mm_msg.clone();
        big.is_bigendian = 1;
        big.data.chunks_exact_mut(2).for_each(|c| c.swap(0, 1));
        assert_eq!(to_depth_m(&big).unwrap(), b);
    }

    #[test]
    fn zero_depth_is_invalid() {
        let msg = packed(header(), 1, 1, Encoding::U16C1, vec![0, 0]);
        assert!(to_depth_m(&msg).unwrap().get_pixel(0, 0).0[0].is_nan());
    }

    #[test]
    fn malformed_messages_give_errors_not_panics() {
        let good = from_rgb8(&RgbImage::new(4, 4), header());
        let mut m = good.clone();
        m.encoding = "yuv422".into();
        assert_eq!(
            to_rgb8(&m).unwrap_err(),
            ImageError::UnsupportedEncoding("yuv422".into())
        );
        let mut m = good.clone();
        m.step = 11;
        assert!(matches!(
            to_rgb8(&m).unwrap_err(),
            ImageError::StepTooSmall { step: 11, .. }
        ));
        let mut m = good.clone();
        m.data.pop();
        assert!(matches!(
            to_rgb8(&m).unwrap_err(),
            ImageError::SizeMismatch {
                actual: 47,
                expected: 48,
                ..
            }
        ));
        let mut m = good.clone();
        m.width = 0;
        assert!(matches!(to_rgb8(&m).unwrap_err(), ImageError::Empty { .. }));
        assert!(matches!(
            to_depth_m(&good).unwrap_err(),
            ImageError::EncodingMismatch { .. }
        ));
        // Huge claimed sizes must not overflow or allocate.
        let mut m = good;
        m.width = u32::MAX;
        m.height = u32::MAX;
        m.step = u32::MAX;
        assert!(to_rgb8(&m).is_err());
        assert!(check_buffer(3, 2, 2, 1).is_err());
    }
}
