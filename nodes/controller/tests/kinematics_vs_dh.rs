//! FK from our URDFs (through urdf-rs + k) against FK computed directly
//! from the arms' official DH tables (../shared/REFERENCES.md), written
//! here independently of urdf/make_urdf.py; and IK round trips.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use scoop_controller::{urdf_path, ArmKinematics, IkParams};
use std::f64::consts::PI;

/// (a, d, alpha) per joint, standard DH: Rz(theta) Tz(d) Tx(a) Rx(alpha).
struct Dh {
    base_z: f64,
    rows: Vec<(f64, f64, f64)>,
    toolplate_alpha: f64,
}

/// The scoop (urdf/make_urdf.py's geometry, written out again): handle
/// along tool z, bent 45 deg about tool x at the heel, bottom to the lip.
const HANDLE: f64 = 0.12;
const BEND_DEG: f64 = 45.0;
const BOTTOM: f64 = 0.10;

fn ur5e() -> Dh {
    Dh {
        base_z: 0.0,
        rows: vec![
            (0.0, 0.1625, PI / 2.0),
            (-0.425, 0.0, 0.0),
            (-0.3922, 0.0, 0.0),
            (0.0, 0.1333, PI / 2.0),
            (0.0, 0.0997, -PI / 2.0),
            (0.0, 0.0996, 0.0),
        ],
        toolplate_alpha: 0.0,
    }
}

fn wam7() -> Dh {
    Dh {
        base_z: 0.346,
        rows: vec![
            (0.0, 0.0, -PI / 2.0),
            (0.0, 0.0, PI / 2.0),
            (0.045, 0.55, -PI / 2.0),
            (-0.045, 0.0, PI / 2.0),
            (0.0, 0.3, -PI / 2.0),
            (0.0, 0.0, PI / 2.0),
            (0.0, 0.0609, -PI / 2.0),
        ],
        toolplate_alpha: PI / 2.0,
    }
}

fn dh_fk(dh: &Dh, q: &[f64]) -> Isometry3<f64> {
    let rz = |t: f64| {
        Isometry3::from_parts(
            Translation3::identity(),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), t),
        )
    };
    let rx = |t: f64| {
        Isometry3::from_parts(
            Translation3::identity(),
            UnitQuaternion::from_axis_angle(&Vector3::x_axis(), t),
        )
    };
    let tr = |x: f64, z: f64| {
        Isometry3::from_parts(Translation3::new(x, 0.0, z), UnitQuaternion::identity())
    };
    let mut t = tr(0.0, dh.base_z);
    for ((a, d, alpha), th) in dh.rows.iter().zip(q) {
        t = t * rz(*th) * tr(0.0, *d) * tr(*a, 0.0) * rx(*alpha);
    }
    t * rx(dh.toolplate_alpha) * tr(0.0, HANDLE) * rx(BEND_DEG.to_radians()) * tr(0.0, BOTTOM)
}

fn random_q(arm: &ArmKinematics, rng: &mut impl Rng) -> Vec<f64> {
    arm.limits()
        .iter()
        .map(|l| rng.random_range(l.lower..l.upper))
        .collect()
}

fn check_fk(file: &str, dh: Dh, dof: usize) {
    let arm = ArmKinematics::from_urdf_file(&urdf_path(file), "scoop_tip").unwrap();
    assert_eq!(arm.dof(), dof);
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for i in 0..200 {
        let q = random_q(&arm, &mut rng);
        let ours = arm.fk(&q).unwrap();
        let reference = dh_fk(&dh, &q);
        let dp = (ours.translation.vector - reference.translation.vector).norm();
        let dr = ours.rotation.angle_to(&reference.rotation);
        assert!(
            dp < 1e-6 && dr < 1e-6,
            "{file} config {i} {q:?}: position off {dp:.2e} m, rotation off {dr:.2e} rad"
        );
    }
}

#[test]
fn ur5e_urdf_matches_the_official_dh_table() {
    check_fk("ur5e_scoop.urdf", ur5e(), 6);
}

#[test]
fn wam_urdf_matches_the_libbarrett_dh_table() {
    check_fk("wam7_scoop.urdf", wam7(), 7);
}

#[test]
fn jacobian_matches_finite_differences_of_fk() {
    for file in ["ur5e_scoop.urdf", "wam7_scoop.urdf"] {
        let arm = ArmKinematics::from_urdf_file(&urdf_path(file), "scoop_tip").unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(6);
        let q = random_q(&arm, &mut rng);
        let j = arm.jacobian(&q).unwrap();
        let h = 1e-6;
        for c in 0..arm.dof() {
            let mut qp = q.clone();
            qp[c] += h;
            let (a, b) = (arm.fk(&q).unwrap(), arm.fk(&qp).unwrap());
            let v = (b.translation.vector - a.translation.vector) / h;
            let w = (b.rotation * a.rotation.inverse()).scaled_axis() / h;
            for r in 0..3 {
                assert!((j[(r, c)] - v[r]).abs() < 1e-4, "{file} J[{r},{c}]");
                assert!(
                    (j[(r + 3, c)] - w[r]).abs() < 1e-4,
                    "{file} J[{},{c}]",
                    r + 3
                );
            }
        }
    }
}

#[test]
fn ik_round_trips_from_a_nearby_seed() {
    for file in ["ur5e_scoop.urdf", "wam7_scoop.urdf"] {
        let arm = ArmKinematics::from_urdf_file(&urdf_path(file), "scoop_tip").unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let params = IkParams::default();
        let mut solved = 0;
        let trials = 100;
        for _ in 0..trials {
            let q = random_q(&arm, &mut rng);
            let target = arm.fk(&q).unwrap();
            // A previous waypoint a few degrees away, as along a tool path.
            let seed: Vec<f64> = q.iter().map(|v| v + rng.random_range(-0.1..0.1)).collect();
            if let Ok(sol) = arm.ik(&target, &seed, &params) {
                assert!(arm.within_limits(&sol), "{file}: IK left the joint limits");
                let pose = arm.fk(&sol).unwrap();
                assert!((pose.translation.vector - target.translation.vector).norm() < 1e-6);
                assert!(pose.rotation.angle_to(&target.rotation) < 1e-6);
                solved += 1;
            }
        }
        assert!(
            solved >= 95,
            "{file}: IK solved {solved} of {trials} round trips"
        );
    }
}

#[test]
fn unreachable_targets_fail_with_a_reason() {
    let arm = ArmKinematics::from_urdf_file(&urdf_path("ur5e_scoop.urdf"), "scoop_tip").unwrap();
    let far = Isometry3::translation(5.0, 0.0, 0.0);
    let err = arm
        .ik(&far, &[0.0; 6], &IkParams::default())
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("did not converge") && err.contains("position error"),
        "{err}"
    );
    let err = arm
        .ik(&far, &[0.0; 5], &IkParams::default())
        .unwrap_err()
        .to_string();
    assert!(err.contains("6 finite values"), "{err}");
    let err = ArmKinematics::from_urdf_file(&urdf_path("ur5e_scoop.urdf"), "gripper")
        .unwrap_err()
        .to_string();
    assert!(err.contains("no link `gripper`"), "{err}");
}
