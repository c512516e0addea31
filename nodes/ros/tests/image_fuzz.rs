//! A short fuzz pass over the image conversions a camera driver or a bag
//! feeds (scoop_ros::image, scoop_ros::camera): any Image and CameraInfo,
//! sizes, steps and encodings that disagree with their data included, end
//! in a value or an error, never a panic. SCOOP_FUZZ_CASES sets the cases.

use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestRunner};
use scoop_msgs::sensor_msgs::{CameraInfo, Image};

use scoop_bag::fuzz::InputCounter as Tried;

fn runner(default: u32) -> TestRunner {
    let cases = std::env::var("SCOOP_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default);
    TestRunner::new(Config {
        cases,
        rng_algorithm: RngAlgorithm::ChaCha,
        failure_persistence: None,
        ..Config::default()
    })
}

fn size() -> impl Strategy<Value = u32> {
    prop_oneof![0u32..40, any::<u32>(), Just(u32::MAX)]
}

fn image() -> impl Strategy<Value = Image> {
    let encoding = prop_oneof![
        Just("rgb8".to_string()),
        Just("bgr8".to_string()),
        Just("mono8".to_string()),
        Just("16UC1".to_string()),
        Just("32FC1".to_string()),
        Just("rgba8".to_string()),
        "[a-zA-Z0-9]{0,8}",
    ];
    (
        size(),
        size(),
        size(),
        encoding,
        any::<u8>(),
        prop::collection::vec(any::<u8>(), 0..4000),
    )
        .prop_map(
            |(width, height, step, encoding, is_bigendian, data)| Image {
                width,
                height,
                step,
                encoding,
                is_bigendian,
                data,
                ..Default::default()
            },
        )
}

fn camera_info() -> impl Strategy<Value = CameraInfo> {
    let value = prop_oneof![-1e3f64..1e3, Just(0.0), Just(f64::NAN), Just(f64::INFINITY)];
    (size(), size(), prop::array::uniform9(value)).prop_map(|(width, height, k)| CameraInfo {
        width,
        height,
        k,
        ..Default::default()
    })
}

#[test]
fn image_conversions_never_panic() {
    let tried = Tried::new("image");
    runner(3000)
        .run(&image(), |img| {
            tried.one();
            let _ = scoop_ros::image::to_rgb8(&img);
            let _ = scoop_ros::image::to_mono8(&img);
            let _ = scoop_ros::image::to_depth_m(&img);
            Ok(())
        })
        .unwrap();
}

#[test]
fn camera_frames_never_panic() {
    let tried = Tried::new("camera");
    runner(1500)
        .run(
            &(image(), image(), camera_info()),
            |(colour, depth, info)| {
                tried.one();
                let _ = scoop_ros::camera::intrinsics_from_camera_info(&info);
                let _ = scoop_ros::camera::frame_from_messages(&colour, &depth, &info);
                Ok(())
            },
        )
        .unwrap();
    // Matched sizes, so the conversions get past the size checks.
    let matched =
        (1u32..24, 1u32..24, any::<bool>(), camera_info()).prop_flat_map(|(w, h, mm, info)| {
            let px = (w * h) as usize;
            (
                prop::collection::vec(any::<u8>(), px * 3),
                prop::collection::vec(any::<u8>(), px * if mm { 2 } else { 4 }),
                Just((w, h, mm, info)),
            )
        });
    runner(1500)
        .run(&matched, |(rgb, depth, (w, h, mm, mut info))| {
            tried.one();
            let colour = Image {
                width: w,
                height: h,
                step: w * 3,
                encoding: "rgb8".into(),
                data: rgb,
                ..Default::default()
            };
            let depth = Image {
                width: w,
                height: h,
                step: w * if mm { 2 } else { 4 },
                encoding: if mm { "16UC1" } else { "32FC1" }.into(),
                data: depth,
                ..Default::default()
            };
            info.width = w;
            info.height = h;
            let _ = scoop_ros::camera::frame_from_messages(&colour, &depth, &info);
            Ok(())
        })
        .unwrap();
}
