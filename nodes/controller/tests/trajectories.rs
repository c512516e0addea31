//! Timed trajectories respect the velocity limits and phase speeds;
//! malformed trajectories are refused with the field that is wrong.

use scoop_controller::trajectory::{
    validate_trajectory, TrajectoryError, TrajectoryRequest, AIR_SPEED, SOIL_SPEED, VELOCITY_SHARE,
};
use scoop_core::Phase;

mod common;
use common::{paper_grid, ur5e as platform, SURFACE};

#[test]
fn timing_keeps_joints_and_tip_within_their_speeds() {
    let platform = platform();
    let (grid, config) = paper_grid();
    let mut a = grid.action(1).unwrap(); // hard
    (a.x, a.y, a.yaw, a.depth) = (0.45, 0.3, std::f64::consts::FRAC_PI_2, 0.05);
    let t = platform
        .timed_trajectory(&a, SURFACE, &config.trajectory)
        .unwrap();
    assert_eq!(t.linear_stiffness, 750.0);
    assert_eq!(t.times[0], 0.0);
    for i in 1..t.times.len() {
        let dt = t.times[i] - t.times[i - 1];
        assert!(dt > 0.0);
        for ((a, b), l) in t.joints[i]
            .iter()
            .zip(&t.joints[i - 1])
            .zip(platform.arm.limits())
        {
            assert!((a - b).abs() / dt <= l.velocity * VELOCITY_SHARE + 1e-9);
        }
        let speed = (t.poses[i].translation.vector - t.poses[i - 1].translation.vector).norm() / dt;
        let cap = if matches!(t.phases[i], Phase::Approach | Phase::Retreat) {
            AIR_SPEED
        } else {
            SOIL_SPEED
        };
        assert!(speed <= cap + 1e-9, "phase {:?}: {speed} m/s", t.phases[i]);
    }
    // The 6 cm drag alone takes at least 2 s at the soil speed.
    assert!(t.duration() > 0.06 / SOIL_SPEED, "{}", t.duration());
}

fn good() -> TrajectoryRequest {
    TrajectoryRequest {
        frame_id: "tray".into(),
        poses: vec![
            ([0.4, 0.3, 0.2], [0.0, 0.0, 0.0, 1.0]),
            ([0.4, 0.32, 0.1], [0.0, 0.0, 0.0, 1.0]),
        ],
        time_from_start: vec![0.0, 1.0],
        phase: vec![0, 1],
        linear_stiffness: 250.0,
        torsional_stiffness: 6.0,
    }
}

#[test]
fn malformed_trajectories_are_refused() {
    assert!(validate_trajectory(&good(), "tray").is_ok());
    let cases: Vec<(Box<dyn Fn(&mut TrajectoryRequest)>, &str)> = vec![
        (Box::new(|t| t.poses.clear()), "no poses"),
        (
            Box::new(|t| t.frame_id = "camera_color_optical_frame".into()),
            "must be in `tray`",
        ),
        (
            Box::new(|t| t.poses[1].0[2] = f64::NAN),
            "pose 1: not finite",
        ),
        (
            Box::new(|t| t.poses[0].1 = [0.0, 0.0, 0.0, 2.0]),
            "quaternion norm",
        ),
        (
            Box::new(|t| t.time_from_start[1] = 0.0),
            "strictly increasing",
        ),
        (Box::new(|t| t.time_from_start[0] = -1.0), "non-negative"),
        (
            Box::new(|t| t.time_from_start.pop().map(|_| ()).unwrap_or(())),
            "time_from_start has 1 entries for 2 poses",
        ),
        (Box::new(|t| t.phase[1] = 9), "phase[1] = 9"),
        (
            Box::new(|t| t.linear_stiffness = 0.0),
            "linear_stiffness = 0",
        ),
    ];
    for (mutate, expected) in cases {
        let mut t = good();
        mutate(&mut t);
        let err: TrajectoryError = validate_trajectory(&t, "tray").unwrap_err();
        assert!(
            err.to_string().contains(expected),
            "{err} (expected `{expected}`)"
        );
    }
}
