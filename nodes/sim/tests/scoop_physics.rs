//! Physical effects the paper depends on, produced by the physics.

use scoop_core::toolpath::Phase;
use scoop_core::{
    scoop_tool_path, Action, ImpedanceGains, ScoopStatus, ScoopTrajectoryParams, Stiffness,
};
use scoop_sim::config::SimConfig;
use scoop_sim::material::MaterialLibrary;
use scoop_sim::noise::rng;
use scoop_sim::recipe::{build_terrain, TerrainRecipe};
use scoop_sim::scoop::{ScoopExecutor, ScoopOutcome};
use scoop_sim::terrain::Terrain;
use scoop_sim::tool_contact::{ToolContact, ToolContactParams, ToolPose};

const SOFT: ImpedanceGains = ImpedanceGains::PAPER_SOFT;
const HARD: ImpedanceGains = ImpedanceGains::PAPER_HARD;

fn setup() -> (MaterialLibrary, SimConfig) {
    (
        MaterialLibrary::load(&scoop_sim::config_path("materials.yaml")).unwrap(),
        SimConfig::shipped().unwrap(),
    )
}

fn terrain(
    lib: &MaterialLibrary,
    cfg: &SimConfig,
    recipe: &str,
    materials: &[&str],
    seed: u64,
) -> Terrain {
    let mut r = TerrainRecipe::shipped(recipe).unwrap();
    if !materials.is_empty() {
        r = r.with_materials(materials);
    }
    build_terrain(&r, lib, cfg, seed).unwrap()
}

fn scoop(
    lib: &MaterialLibrary,
    cfg: &SimConfig,
    t: &mut Terrain,
    x: f64,
    y: f64,
    yaw: f64,
    depth: f64,
    gains: ImpedanceGains,
    seed: u64,
) -> ScoopOutcome {
    let stiffness = if gains.linear < 500.0 {
        Stiffness::Soft
    } else {
        Stiffness::Hard
    };
    let action = Action {
        x,
        y,
        yaw,
        depth,
        stiffness,
        gains,
        grid_index: None,
    };
    let path = scoop_tool_path(
        &action,
        t.surface_at(x, y),
        &ScoopTrajectoryParams::paper_defaults(),
    );
    ScoopExecutor::new(cfg, lib).execute(t, &path, &gains, &mut rng(seed, 7))
}

fn mean_volume(
    lib: &MaterialLibrary,
    cfg: &SimConfig,
    base: &Terrain,
    depth: f64,
    gains: ImpedanceGains,
    n: usize,
) -> (f64, f64, usize) {
    let (mut v, mut d, mut jams) = (0.0, 0.0, 0);
    for k in 0..n {
        let mut t = base.clone();
        let o = scoop(
            lib,
            cfg,
            &mut t,
            0.3 + 0.3 * k as f64 / n as f64,
            0.25 + 0.1 * (k % 3) as f64,
            0.0,
            depth,
            gains,
            k as u64,
        );
        v += o.volume;
        d += o.achieved_depth;
        jams += (o.status == ScoopStatus::Jammed) as usize;
    }
    (v / n as f64 * 1e6, d / n as f64, jams)
}

#[test]
fn mass_is_conserved_over_many_scoops() {
    let (lib, cfg) = setup();
    let mut t = terrain(&lib, &cfg, "partition", &["sand", "gravel", "mulch"], 11);
    let before = t.material_volumes(&lib);
    let mut collected = vec![0.0; before.len()];
    for k in 0..40u64 {
        let (x, y) = (
            0.2 + 0.5 * ((k * 37) % 40) as f64 / 40.0,
            0.18 + 0.24 * ((k * 13) % 40) as f64 / 40.0,
        );
        let o = scoop(
            &lib,
            &cfg,
            &mut t,
            x,
            y,
            (k % 8) as f64 * std::f64::consts::FRAC_PI_4,
            0.03 + 0.05 * (k % 5) as f64 / 4.0,
            if k % 2 == 0 { SOFT } else { HARD },
            k,
        );
        for (c, v) in collected.iter_mut().zip(&o.contents) {
            *c += v;
        }
    }
    let after = t.material_volumes(&lib);
    for m in 0..before.len() {
        let err = (before[m] - after[m] - collected[m]).abs();
        assert!(
            err < 1e-6 * before[m].max(1e-6) + 1e-8,
            "{}: {} m^3 before, {} after + {} collected",
            lib.materials[m].name,
            before[m],
            after[m],
            collected[m]
        );
    }
    assert!(
        collected.iter().sum::<f64>() > 1e-4,
        "the scoops collected something"
    );
}

#[test]
fn soft_stiffness_digs_shallower_than_hard_in_dense_material() {
    let (lib, cfg) = setup();
    let base = terrain(&lib, &cfg, "single", &["sand"], 3);
    let (v_soft, d_soft, _) = mean_volume(&lib, &cfg, &base, 0.06, SOFT, 8);
    let (v_hard, d_hard, _) = mean_volume(&lib, &cfg, &base, 0.06, HARD, 8);
    // Impedance lag F/k: soft loses 1-2.5 cm, hard 0.3-1 cm (SIM_MODEL.md).
    let (loss_soft, loss_hard) = (0.06 - d_soft, 0.06 - d_hard);
    assert!(
        loss_soft > 0.01 && loss_soft < 0.03,
        "soft loses {loss_soft} m"
    );
    assert!(
        loss_hard > 0.002 && loss_hard < 0.012,
        "hard loses {loss_hard} m"
    );
    assert!(v_soft < v_hard, "soft {v_soft} cm3 vs hard {v_hard} cm3");
    // In light material the difference nearly vanishes.
    let light = terrain(&lib, &cfg, "single", &["packing_peanuts"], 3);
    let (_, d_soft_light, _) = mean_volume(&lib, &cfg, &light, 0.06, SOFT, 4);
    assert!(0.06 - d_soft_light < 0.004);
}

#[test]
fn layers_reveal_the_lower_material_after_scooping() {
    let (lib, cfg) = setup();
    let mut t = terrain(&lib, &cfg, "layers", &["bedding", "corn"], 8);
    let corn = lib.id("corn").unwrap();
    let visible = |t: &Terrain| {
        (0..t.ny)
            .flat_map(|j| (0..t.nx).map(move |i| (i, j)))
            .filter(|&(i, j)| t.top_material(i, j) == Some(corn))
            .count()
    };
    let before = visible(&t);
    let mut got_corn = 0.0;
    for k in 0..6 {
        let o = scoop(
            &lib,
            &cfg,
            &mut t,
            0.3 + 0.06 * k as f64,
            0.3,
            0.0,
            0.07,
            HARD,
            k,
        );
        got_corn += o.contents[corn as usize];
    }
    assert!(
        visible(&t) > before + 200,
        "corn cells visible: {before} -> {}",
        visible(&t)
    );
    assert!(got_corn > 0.0, "deep scoops bring up the hidden corn");
}

#[test]
fn cardboard_sheet_yields_nothing() {
    let (lib, cfg) = setup();
    let base = terrain(&lib, &cfg, "cardboard_sheet", &[], 4);
    let (v_soft, _, _) = mean_volume(&lib, &cfg, &base, 0.05, SOFT, 6);
    let (v_hard, _, _) = mean_volume(&lib, &cfg, &base, 0.05, HARD, 6);
    assert!(
        v_soft < 1.0 && v_hard < 1.0,
        "soft {v_soft} cm3, hard {v_hard} cm3"
    );
}

#[test]
fn rocks_jam_more_with_hard_stiffness() {
    let (lib, cfg) = setup();
    let (mut soft, mut hard) = (0, 0);
    for seed in 0..4 {
        let base = terrain(&lib, &cfg, "rock_field", &["sand"], 20 + seed);
        soft += mean_volume(&lib, &cfg, &base, 0.06, SOFT, 12).2;
        hard += mean_volume(&lib, &cfg, &base, 0.06, HARD, 12).2;
    }
    assert!(hard > soft, "jams: hard {hard}, soft {soft}");
}

#[test]
fn packing_peanuts_lose_more_on_lift() {
    let (lib, cfg) = setup();
    let lifted = |name: &str| {
        let base = terrain(&lib, &cfg, "single", &[name], 2);
        let mut held = 0.0;
        let mut cut_in = 0.0;
        for k in 0..12u64 {
            let mut t = base.clone();
            let o = scoop(
                &lib,
                &cfg,
                &mut t,
                0.3 + 0.02 * k as f64,
                0.3,
                0.0,
                0.05,
                SOFT,
                k,
            );
            held += o.volume;
            cut_in += scoop_sim::scoop::holdable_area(
                &cfg.scoop,
                o.closed_angle_deg,
                t.materials[lib.id(name).unwrap() as usize].repose_deg,
            )
            .min(1.0);
        }
        held / cut_in.max(1e-12)
    };
    // Same geometry and similar intake: the difference is what falls out.
    let peanuts = lifted("packing_peanuts");
    let corn = lifted("corn");
    assert!(
        peanuts < corn * 0.85,
        "held per holdable: peanuts {peanuts}, corn {corn}"
    );
}

#[test]
fn same_seed_same_outcome() {
    let (lib, cfg) = setup();
    let base = terrain(&lib, &cfg, "mixture", &["sand", "slates"], 6);
    let run = || {
        let mut t = base.clone();
        let o = scoop(&lib, &cfg, &mut t, 0.45, 0.3, 1.0, 0.06, SOFT, 99);
        (o.volume, o.forces.len(), o.max_force)
    };
    assert_eq!(run(), run());
}

#[test]
#[ignore = "prints per-material volumes for calibration"]
fn explore() {
    let (lib, cfg) = setup();
    for name in [
        "sand",
        "gravel",
        "corn",
        "slates",
        "paper_balls",
        "mulch",
        "packing_peanuts",
        "bedding",
        "rock",
    ] {
        let base = terrain(&lib, &cfg, "single", &[name], 3);
        for (g, gains) in [("soft", SOFT), ("hard", HARD)] {
            let mut vols = Vec::new();
            for k in 0..10 {
                let mut t = base.clone();
                let o = scoop(
                    &lib,
                    &cfg,
                    &mut t,
                    0.3 + 0.03 * k as f64,
                    0.3,
                    0.0,
                    0.05,
                    gains,
                    k,
                );
                vols.push((
                    o.volume * 1e6,
                    o.achieved_depth * 100.0,
                    o.max_force,
                    o.status,
                    o.closed_angle_deg,
                ));
            }
            let mean = vols.iter().map(|v| v.0).sum::<f64>() / 10.0;
            let depth = vols.iter().map(|v| v.1).sum::<f64>() / 10.0;
            let jams = vols.iter().filter(|v| v.3 == ScoopStatus::Jammed).count();
            println!(
                "{name:>16} {g}: mean {mean:6.1} cm3  depth {depth:4.1} cm  jams {jams}  e.g. {:?}",
                vols[0]
            );
        }
    }
}

#[test]
fn berms_come_to_rest_instead_of_growing_towers() {
    let (lib, cfg) = setup();
    let mut t = terrain(&lib, &cfg, "partition", &["sand", "corn"], 17);
    let start_max = (0..t.ny)
        .flat_map(|j| (0..t.nx).map(move |i| (i, j)))
        .map(|(i, j)| t.surface(i, j))
        .fold(0.0f32, f32::max);
    let mut r = rng(5, 5);
    for k in 0..100u64 {
        use rand::Rng;
        let (x, y) = (r.random_range(0.23..0.67), r.random_range(0.18..0.42));
        let yaw = (k % 8) as f64 * std::f64::consts::FRAC_PI_4;
        scoop(
            &lib,
            &cfg,
            &mut t,
            x,
            y,
            yaw,
            r.random_range(0.03..0.08),
            if k % 2 == 0 { SOFT } else { HARD },
            k,
        );
    }
    let end_max = (0..t.ny)
        .flat_map(|j| (0..t.nx).map(move |i| (i, j)))
        .map(|(i, j)| t.surface(i, j))
        .fold(0.0f32, f32::max);
    // A heap of a few hundred cm^3 rests as a cone ~7 cm tall; before the
    // fix, queued overflow deposits built towers over 1 m.
    assert!(
        end_max < start_max + 0.12,
        "surface max grew from {start_max} to {end_max} m"
    );
}

/// The tool's path sampled as an arm on a 100 Hz loop reports it: 3 cm/s
/// of tip travel in soil, closing over a second, no phase attached.
fn reported_poses(path: &[scoop_core::toolpath::ToolPose]) -> Vec<ToolPose> {
    let mut poses = Vec::new();
    for seg in path.windows(2) {
        let (a, b) = (&seg[0], &seg[1]);
        let length = (b.position - a.position).norm();
        let steps = ((length / 0.0003).ceil() as usize)
            .max(((b.scoop_angle_deg - a.scoop_angle_deg).abs() / 0.55).ceil() as usize)
            .max(1);
        for k in 1..=steps {
            let f = k as f64 / steps as f64;
            poses.push(ToolPose {
                tip: a.position + (b.position - a.position) * f,
                yaw: b.yaw,
                scoop_angle_deg: a.scoop_angle_deg + (b.scoop_angle_deg - a.scoop_angle_deg) * f,
            });
        }
    }
    poses
}

const CONTACT: ToolContactParams = ToolContactParams {
    rigid_stiffness: 5000.0,
    exit_height: 0.01,
    close_threshold_deg: 3.0,
    entry_speed: 0.005,
    dump_height: 0.10,
};

/// A hard 3 cm scoop at (x, 0.30) dragging along +x: the pose-driven tests' scoop.
fn shallow_hard_drag_along_x(x: f64) -> Action {
    Action {
        x,
        y: 0.30,
        yaw: 0.0,
        depth: 0.03,
        stiffness: Stiffness::Hard,
        gains: HARD,
        grid_index: None,
    }
}

/// A driver that knows nothing but where the tool is, as the simulator
/// node: a rigid arm holding the tip on the paper's path. The physics reads
/// the phases from the motion, in order; the soil pushes back; the scoop
/// ends once out of the soil holding what the terrain lost.
#[test]
fn a_scoop_driven_by_reported_tool_poses_reads_its_phases_and_conserves_mass() {
    let (lib, cfg) = setup();
    let mut t = terrain(&lib, &cfg, "single", &["sand"], 5);
    let before: f64 = t.material_volumes(&lib).iter().sum();
    let action = shallow_hard_drag_along_x(0.45);
    let path = scoop_tool_path(
        &action,
        t.surface_at(action.x, action.y),
        &ScoopTrajectoryParams::paper_defaults(),
    );
    let executor = ScoopExecutor::new(&cfg, &lib);
    let mut contact = ToolContact::new(CONTACT, HARD, 190.0, lib.materials.len());
    let mut r = rng(9, 7);
    let mut phases: Vec<Phase> = Vec::new();
    let mut ended = Vec::new();
    let mut max_force: f64 = 0.0;
    for pose in reported_poses(&path) {
        let step = contact.step(&executor, &mut t, &pose, 0.01, &mut r);
        if let Some(p) = step.phase {
            if phases.last() != Some(&p) {
                phases.push(p);
            }
        }
        max_force = max_force.max(step.force.norm());
        assert_eq!(
            step.tip, pose.tip,
            "3 cm into a sand fill meets nothing rigid"
        );
        ended.extend(step.ended);
    }
    assert_eq!(
        phases,
        [Phase::Penetrate, Phase::Drag, Phase::Close, Phase::Lift]
    );
    assert_eq!(ended.len(), 1, "one scoop, ended out of the soil");
    let o = &ended[0];
    assert_eq!(o.status, ScoopStatus::Succeeded, "{}", o.reason);
    assert!(
        max_force > 1.0 && o.max_force == max_force,
        "soil pushed back: {max_force} N"
    );
    assert!(o.achieved_depth > 0.025, "depth {}", o.achieved_depth);
    assert!((o.closed_angle_deg - 190.0).abs() < 1e-9);
    assert!(o.volume > 20e-6, "{} cm^3", o.volume * 1e6);
    assert_eq!(contact.held(), &o.contents[..]);
    let after: f64 = t.material_volumes(&lib).iter().sum();
    assert!(
        (before - after - o.volume).abs() < 1e-9,
        "terrain lost {} m^3, the scoop holds {} m^3",
        before - after,
        o.volume
    );
}

/// What a scoop holds stays in it until it is carried off to be emptied:
/// a blade that comes back into the soil without having been lifted
/// `dump_height` keeps its take (the terrain's loss is all in the scoop),
/// one that was carried away enters empty (what it held has left the tray).
#[test]
fn a_scoop_keeps_its_take_when_it_comes_back_into_the_soil_unless_it_was_carried_off() {
    let (lib, cfg) = setup();
    let mut t = terrain(&lib, &cfg, "single", &["sand"], 5);
    let before: f64 = t.material_volumes(&lib).iter().sum();
    let executor = ScoopExecutor::new(&cfg, &lib);
    let mut contact = ToolContact::new(CONTACT, HARD, 190.0, lib.materials.len());
    let mut r = rng(9, 8);
    let params = ScoopTrajectoryParams::paper_defaults();
    let mut scoop_at = |t: &mut scoop_sim::terrain::Terrain, x: f64, lift_to: Option<f64>| {
        let action = shallow_hard_drag_along_x(x);
        let path = scoop_tool_path(&action, t.surface_at(x, action.y), &params);
        let mut poses = reported_poses(&path);
        if let Some(z) = lift_to {
            // Carried up to `z` above its start and back down before it.
            let first = poses[0];
            let up = ToolPose {
                tip: nalgebra::Vector3::new(first.tip.x, first.tip.y, z),
                ..first
            };
            poses.splice(0..0, [up, first]);
        }
        let mut ended = Vec::new();
        for pose in poses {
            ended.extend(contact.step(&executor, t, &pose, 0.01, &mut r).ended);
        }
        assert_eq!(ended.len(), 1);
        assert_eq!(
            ended[0].status,
            ScoopStatus::Succeeded,
            "{}",
            ended[0].reason
        );
        ended.remove(0).volume
    };
    let lost =
        |t: &scoop_sim::terrain::Terrain| before - t.material_volumes(&lib).iter().sum::<f64>();
    let first = scoop_at(&mut t, 0.30, None);
    assert!(first > 20e-6, "{} cm^3", first * 1e6);
    // From 8 cm above the soil (the path's retreat) straight into a second
    // scoop: the same load (a full scoop takes little more, and loses a
    // little as it lifts again), where emptied first it was 7 cm^3.
    let second = scoop_at(&mut t, 0.55, None);
    assert!(
        second > 0.9 * first,
        "first {} cm^3, with the second take {} cm^3",
        first * 1e6,
        second * 1e6
    );
    assert!(
        (lost(&t) - second).abs() < 1e-9,
        "the terrain lost {} cm^3, the scoop holds {} cm^3",
        lost(&t) * 1e6,
        second * 1e6
    );
    // Lifted 30 cm (a transfer to the measurement pose) before the third:
    // emptied, and the third holds its own take only.
    let surface = t.surface_at(0.70, 0.30);
    let third = scoop_at(&mut t, 0.70, Some(surface + 0.30));
    assert!(
        (lost(&t) - second - third).abs() < 1e-9,
        "the terrain lost {} cm^3: {} dumped, {} held",
        lost(&t) * 1e6,
        second * 1e6,
        third * 1e6
    );
    assert!(third < second, "{} cm^3", third * 1e6);
}

/// Rigid contact pushes back as the penalty spring and holds the tip on
/// the floor; a blade at rest or rising inside soil starts no scoop.
#[test]
fn the_floor_holds_the_tip_and_only_a_descending_blade_starts_a_scoop() {
    let (lib, cfg) = setup();
    let mut t = terrain(&lib, &cfg, "single", &["sand"], 5);
    let executor = ScoopExecutor::new(&cfg, &lib);
    let mut contact = ToolContact::new(CONTACT, HARD, 190.0, lib.materials.len());
    let mut r = rng(1, 1);
    let (x, y) = (0.45, 0.30);
    let (surface, floor) = (t.surface_at(x, y), t.rigid_floor_at(x, y));
    let at = |z: f64| ToolPose {
        tip: nalgebra::Vector3::new(x, y, z),
        yaw: 0.0,
        scoop_angle_deg: 135.0,
    };
    // Appearing inside the soil, then rising: no scoop.
    for z in [surface - 0.02, surface - 0.02, surface - 0.019] {
        let step = contact.step(&executor, &mut t, &at(z), 0.01, &mut r);
        assert!(step.phase.is_none() && step.force == nalgebra::Vector3::zeros());
    }
    assert!(!contact.in_soil());
    // Descending: a scoop.
    let step = contact.step(&executor, &mut t, &at(surface - 0.021), 0.01, &mut r);
    assert_eq!(step.phase, Some(Phase::Penetrate));
    // Pressed 1 cm below the tray floor: held on it, pushed up by the spring.
    let below = floor - 0.01;
    let mut step = contact.step(&executor, &mut t, &at(below), 0.01, &mut r);
    for _ in 0..3 {
        step = contact.step(&executor, &mut t, &at(below), 0.01, &mut r);
    }
    let repeat = step.tip.z - floor;
    assert!(
        repeat.abs() <= cfg.physics.repeatability * 1.8,
        "tip held on the floor: {}",
        step.tip.z
    );
    assert!(
        step.force.z >= CONTACT.rigid_stiffness * 0.01 * 0.8,
        "{}",
        step.force
    );
}
