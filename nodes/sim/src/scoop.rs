//! Executing one scoop on the terrain: the physics the dataset, the
//! simulated deployment and the closed-loop demo all run.
//!
//! Along the reference tool path the tip is moved by the shared admittance
//! law (scoop_core::impedance) under the soil's resistance, so soft
//! stiffness gives way more and digs shallower than hard:
//! - penetration: edge bearing (`N_q = e^(pi tan phi) tan^2(45 + phi/2)`)
//!   plus the FEE on the wetted blade;
//! - drag: the FEE with the heap ahead as surcharge; cells under the blade
//!   are carved (min-merge) and a fraction `intake x swell` of the cut enters
//!   the scoop, the rest heaps ahead;
//! - rigid contacts (tray floor, plates, Comet, rocks, wedged grains): the
//!   tip rides over, pushes (and captures what fits the mouth), or jams when
//!   along-track lag or force exceed their limits;
//! - closing: the load's and the soil's torque lag the torsional spring, and
//!   what lies above the line through the lip at the repose angle spills;
//! - lifting: a Beta-distributed fraction falls out, larger when closing fell
//!   short; coarse grains count whole.
//! Heap and spill are deposited as berms and relaxed; volume per material
//! is conserved.

use nalgebra::Vector3;
use rand::Rng;
use rand_distr::{Beta, Distribution};
use scoop_core::impedance::{AdmittanceParams, AdmittanceState};
use scoop_core::toolpath::{drag_direction, Phase, ToolPose};
use scoop_core::{ImpedanceGains, ScoopStatus};

use crate::config::SimConfig;
use crate::fee::{edge_bearing_factor, fee, FeeInput};
use crate::hidden::{rock_face_draw, BuriedClusters, GrainForceField};
use crate::material::{MaterialId, MaterialKind, MaterialLibrary};
use crate::relax::relax_region;
use crate::terrain::Terrain;

/// Tool speed along the path, used to turn path length into control steps.
const TOOL_SPEED: f64 = 0.05;

/// One sample of the force history.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ForceSample {
    pub phase: Phase,
    /// m, reference path length so far.
    pub path_s: f64,
    /// N, force on the tool from soil and contacts (tray frame).
    pub force: Vector3<f64>,
    /// N m, torque about the scoop's pitch axis.
    pub torque: f64,
    /// m, actual tip.
    pub tip: Vector3<f64>,
    /// m, depth of the actual tip below the local surface (negative above).
    pub tip_depth: f64,
}

#[derive(Clone, Debug, PartialEq)]
pub struct ScoopOutcome {
    pub status: ScoopStatus,
    pub reason: String,
    /// m^3 of each material held after lifting, indexed by MaterialId.
    pub contents: Vec<f64>,
    /// m^3, total held after lifting.
    pub volume: f64,
    pub forces: Vec<ForceSample>,
    /// N.
    pub max_force: f64,
    /// m, deepest actual tip below the start surface.
    pub achieved_depth: f64,
    /// deg, scoop angle actually reached when closing.
    pub closed_angle_deg: f64,
    /// Cells the scoop changed (i0, j0, i1, j1 exclusive).
    pub window: (usize, usize, usize, usize),
}

/// A rigid obstacle met by the blade (rock instance or wedged grains).
struct Obstacle {
    /// m the tip would have to rise to pass over.
    rise: f64,
    /// N needed to push it along.
    resistance: f64,
    /// m, its size (captured if it fits the mouth).
    size: f64,
    /// m^3 and material, if it can be captured.
    volume: f64,
    material: MaterialId,
    rock: Option<usize>,
    /// rad, the inclination of the face the blade meets (30-80 deg).
    face: f64,
}

enum ObstacleOutcome {
    RideOver(f64),
    Pushed,
    Jammed(String),
}

/// Holdable cross-section (m^2) of the scoop at scoop angle `angle_deg`
/// for a load of repose angle `repose_deg`: the part of the scoop below the
/// free surface through the lip, which rises toward the heel at the repose
/// angle, capped by the back wall.
pub fn holdable_area(
    geometry: &crate::config::ScoopGeometry,
    angle_deg: f64,
    repose_deg: f64,
) -> f64 {
    let tilt = angle_deg - 180.0; // bottom's rise toward the lip, deg
    let slope = (tilt + repose_deg).to_radians();
    if slope <= 0.0 {
        return 0.0;
    }
    let (l, h) = (geometry.length, geometry.wall_height);
    let t = if slope >= std::f64::consts::FRAC_PI_2 - 1e-6 {
        f64::INFINITY
    } else {
        slope.tan()
    };
    // v(u) = (L - u) tan(slope), capped at h: integrate over u in [0, L].
    let u_cap = (l - h / t).max(0.0);
    let capped = u_cap * h;
    let sloped = if t.is_infinite() {
        (l - u_cap) * h
    } else {
        0.5 * (l - u_cap) * (l - u_cap) * t
    };
    (capped + sloped).min(l * h)
}

/// Volume (m^3) of the scoop's interior below a level surface `depth`
/// above the tip, at scoop angle `angle_deg`: what the open scoop holds
/// while it is dragged (the soil ahead supports it), i.e. the intersection
/// of the scoop with the terrain.
pub fn submerged_volume(
    geometry: &crate::config::ScoopGeometry,
    angle_deg: f64,
    depth: f64,
) -> f64 {
    if depth <= 0.0 {
        return 0.0;
    }
    // Scoop frame: u along the bottom from the lip, v into the interior; a
    // point's height above the lip is u sin(t) + v cos(t) with the bottom
    // rising at t = angle - 90 deg... measured from the drag direction.
    let t = (180.0 - angle_deg)
        .to_radians()
        .clamp(0.05, std::f64::consts::FRAC_PI_2);
    let (s, c) = (t.sin(), t.cos());
    let (l, h) = (geometry.length, geometry.wall_height);
    let n = 40;
    let du = l / n as f64;
    let area: f64 = (0..n)
        .map(|k| {
            let u = (k as f64 + 0.5) * du;
            // v such that u s + v c < depth
            let v_max = if c > 1e-9 {
                (depth - u * s) / c
            } else if u * s < depth {
                h
            } else {
                0.0
            };
            v_max.clamp(0.0, h) * du
        })
        .sum();
    area * geometry.width
}

pub struct ScoopExecutor<'a> {
    pub config: &'a SimConfig,
    pub library: &'a MaterialLibrary,
    pub admittance: AdmittanceParams,
}

impl<'a> ScoopExecutor<'a> {
    pub fn new(config: &'a SimConfig, library: &'a MaterialLibrary) -> Self {
        Self {
            config,
            library,
            admittance: AdmittanceParams::default(),
        }
    }

    /// Executes the reference `path` with impedance `gains` on `terrain`,
    /// changing it; randomness (force noise, wedging, spill) from `rng`.
    ///
    /// The tool follows the path under the shared admittance law: each
    /// physics step takes the tip where reference + offset puts it, a
    /// [`ScoopSession`] answers with the contact force and torque (changing
    /// the terrain), and the law moves the offset under them. A driver with
    /// a real (or simulated) arm runs the same session from the arm's
    /// measured tip instead.
    pub fn execute<R: Rng>(
        &self,
        terrain: &mut Terrain,
        path: &[ToolPose],
        gains: &ImpedanceGains,
        rng: &mut R,
    ) -> ScoopOutcome {
        let phys = &self.config.physics;
        let mut session = self.begin(path, gains, rng);
        let mut state = AdmittanceState::default();
        let control_dt = phys.control_period;

        'segments: for seg in path.windows(2) {
            let (a, b) = (&seg[0], &seg[1]);
            let phase = b.phase;
            if !phase.in_soil() {
                continue;
            }
            let delta = b.position - a.position;
            let length = delta.norm();
            let steps = if phase == Phase::Close {
                20
            } else {
                ((length / phys.substep).ceil() as usize).max(1)
            };
            let motion = if length > 1e-12 {
                delta / length
            } else {
                Vector3::zeros()
            };
            let dir = drag_direction(b.yaw);
            let duration = if phase == Phase::Close {
                1.0
            } else {
                length / TOOL_SPEED
            };
            let controls = ((duration / steps as f64 / control_dt).round() as usize).max(1);
            session.prev_tip = a.position + state.offset + session.repeat;
            for step in 1..=steps {
                let f = step as f64 / steps as f64;
                let reference = a.position + delta * f + session.repeat;
                let angle = a.scoop_angle_deg + (b.scoop_angle_deg - a.scoop_angle_deg) * f;
                session.advance(length / steps as f64);
                let mut tip = reference + state.offset;
                let mut force = Vector3::zeros();

                // Rigid floor: tray, Comet, plates, and any obstacle being ridden.
                let floor = session.rigid_floor(terrain, tip.x, tip.y);
                if tip.z < floor {
                    // The arm presses on a rigid surface: the contact takes up
                    // the difference and the spring measures the force.
                    state.offset.z = floor - reference.z;
                    state.velocity.z = state.velocity.z.max(0.0);
                    tip.z = floor;
                    force.z += gains.linear * state.offset.z;
                }
                let tool = ToolSample {
                    phase,
                    tip,
                    scoop_angle_deg: angle,
                    yaw: b.yaw,
                    motion,
                    // Nominal: a step is at most one substep of path
                    // (length / ceil(length / substep)); the dataset was
                    // generated with the substep itself.
                    step_length: phys.substep,
                };
                let (force, torque) = session.contact(self, terrain, &tool, force);

                for _ in 0..controls {
                    state.step(gains, &self.admittance, &force, torque, control_dt);
                }
                let tip_now = reference + state.offset;
                let along_lag = -(state.offset.dot(&dir));
                let reached = angle - state.pitch_offset.to_degrees();
                if session.record(
                    self,
                    &tool,
                    tip_now,
                    force,
                    torque,
                    floor,
                    reached,
                    Some(along_lag),
                ) {
                    break 'segments;
                }
            }
        }
        let planned_close = path.iter().map(|p| p.scoop_angle_deg).fold(0.0, f64::max);
        let berm_dir = path.get(3).map_or(Vector3::x(), |p| drag_direction(p.yaw));
        session.finish(self, terrain, planned_close, berm_dir, rng)
    }

    /// A scoop about to follow `path` with `gains`; draws the robot's
    /// repeatability offset from `rng`.
    pub fn begin<R: Rng>(
        &self,
        path: &[ToolPose],
        gains: &ImpedanceGains,
        rng: &mut R,
    ) -> ScoopSession {
        self.begin_at(
            path.get(1).map_or(0.0, |p| p.position.z),
            path.last().map_or(180.0, |p| p.scoop_angle_deg),
            gains,
            rng,
        )
    }

    /// A scoop entering soil whose surface was at `start_surface` (m, the
    /// height achieved depth is measured from), with `closed_angle_deg` as
    /// the angle reported until closing is seen, tracked with `gains`;
    /// draws the robot's repeatability offset from `rng`.
    pub fn begin_at<R: Rng>(
        &self,
        start_surface: f64,
        closed_angle_deg: f64,
        gains: &ImpedanceGains,
        rng: &mut R,
    ) -> ScoopSession {
        let repeat = Vector3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        ) * self.config.physics.repeatability;
        let n_mat = self.library.materials.len();
        ScoopSession {
            gains: *gains,
            bucket: vec![0.0; n_mat],
            heap: vec![0.0; n_mat],
            forces: Vec::new(),
            max_force: 0.0,
            status: ScoopStatus::Succeeded,
            reason: String::new(),
            achieved_depth: 0.0,
            closed_angle: closed_angle_deg,
            ride_floor: f64::NEG_INFINITY,
            ride_until_s: 0.0,
            path_s: 0.0,
            start_surface,
            repeat,
            window: (usize::MAX, usize::MAX, 0, 0),
            visited: Vec::with_capacity(256),
            prev_tip: Vector3::zeros(),
            cut_depth: 0.0,
            met_clusters: Vec::new(),
        }
    }

    /// Calls `f` once for each cell the blade sweeps from `from` to `to`:
    /// samples the swept rectangle at 0.7 cell spacing (cheap for any yaw,
    /// unlike its bounding box) and skips cells already visited this sweep.
    fn for_blade_cells(
        &self,
        terrain: &mut Terrain,
        visited: &mut Vec<(usize, usize)>,
        from: Vector3<f64>,
        to: Vector3<f64>,
        dir: Vector3<f64>,
        lateral: Vector3<f64>,
        mut f: impl FnMut(&mut Terrain, usize, usize),
    ) {
        let half = self.config.scoop.width / 2.0;
        let along = (to - from).dot(&dir).max(terrain.cell);
        let spacing = terrain.cell * 0.7;
        let (na, nl) = (
            (along / spacing).ceil() as usize + 1,
            (2.0 * half / spacing).ceil() as usize + 1,
        );
        visited.clear();
        for a in 0..na {
            let da = along * a as f64 / (na - 1).max(1) as f64;
            for l in 0..nl {
                let dl = -half + 2.0 * half * l as f64 / (nl - 1).max(1) as f64;
                let (x, y) = (
                    from.x + dir.x * da + lateral.x * dl,
                    from.y + dir.y * da + lateral.y * dl,
                );
                if let Some(c) = terrain.cell_of(x, y) {
                    if !visited.contains(&c) {
                        visited.push(c);
                    }
                }
            }
        }
        for &(i, j) in visited.iter() {
            f(terrain, i, j);
        }
    }

    /// The obstacle the blade meets moving from `from` to `tip`: a rock,
    /// or a buried cluster of coarse grains not met before in this scoop
    /// (`met`). Nothing here is drawn per scoop: the rocks and clusters
    /// are where the terrain has them (crate::hidden).
    #[allow(clippy::too_many_arguments)]
    fn obstacle_at(
        &self,
        terrain: &Terrain,
        from: Vector3<f64>,
        tip: Vector3<f64>,
        dir: Vector3<f64>,
        lateral: Vector3<f64>,
        top: Option<MaterialId>,
        met: &mut Vec<u64>,
    ) -> Option<Obstacle> {
        let geo = &self.config.scoop;
        let g = self.config.physics.gravity;
        // Rock instances whose body the blade reaches.
        for (k, rock) in terrain.rocks.iter().enumerate() {
            let (dx, dy) = (rock.center[0] - tip.x, rock.center[1] - tip.y);
            let ahead = dx * dir.x + dy * dir.y;
            let side = (dx * lateral.x + dy * lateral.y).abs();
            let reach = rock.radii[0].max(rock.radii[1]);
            let top_z = rock.center[2] + rock.radii[2];
            let bottom_z = rock.center[2] - rock.radii[2];
            if ahead > 0.0
                && ahead < reach + 0.005
                && side < geo.width / 2.0 + reach * 0.5
                && top_z > tip.z
                && bottom_z < tip.z + geo.wall_height
            {
                let mass = rock.volume() * rock.density;
                let surface = terrain.surface_at(rock.center[0], rock.center[1]);
                let buried = (surface - bottom_z).clamp(0.0, 2.0 * rock.radii[2]);
                let em = &terrain.materials[terrain.rocks[k].material as usize];
                let kp = (std::f64::consts::FRAC_PI_4 + em.friction_deg.to_radians() / 2.0)
                    .tan()
                    .powi(2);
                // Sliding friction plus the passive resistance of the soil
                // around its buried part, with Brinch Hansen's ~3x factor for a
                // 3-D wedge in front of a narrow body.
                let soil_density = terrain
                    .cell_of(rock.center[0], rock.center[1])
                    .and_then(|(i, j)| terrain.top_material(i, j))
                    .map_or(1500.0, |m| terrain.materials[m as usize].density);
                let resistance = mass * g * em.friction_deg.to_radians().tan()
                    + 3.0 * 0.5 * soil_density * g * buried * buried * 2.0 * reach * kp;
                return Some(Obstacle {
                    rise: top_z - tip.z,
                    resistance,
                    size: rock.size(),
                    volume: rock.volume(),
                    material: rock.material,
                    rock: Some(k),
                    face: face_angle(rock_face_draw(
                        terrain.seed,
                        rock.center,
                        dir.y.atan2(dir.x),
                    )),
                });
            }
        }
        // Coarse grains wedging between blade and bed.
        let m = top?;
        let material = self.library.get(m);
        let em = &terrain.materials[m as usize];
        if material.kind != MaterialKind::Granular || em.jam <= 0.0 {
            return None;
        }
        // Clusters met per metre of blade path (jam 1: one per 6 cm for
        // grains of 2 cm and more).
        let per_metre = em.jam / 0.06 * (material.grain_size / 0.02).min(3.0);
        let cluster = BuriedClusters::new(terrain.seed, m, material.grain_size, per_metre)
            .along(from, tip)
            .into_iter()
            .find(|c| !met.contains(&c.key))?;
        met.push(cluster.key);
        let [u_size, u_count, u_rise, u_resist, u_face] = cluster.draws;
        let size = material.grain_size * (0.7 + 0.8 * u_size);
        let grains = 1.0 + 3.0 * u_count;
        let mass = size.powi(3) * 0.5 * em.density * grains;
        Some(Obstacle {
            rise: size * (0.3 + 0.7 * u_rise),
            resistance: mass * g * em.friction_deg.to_radians().tan()
                + (1.0 + 9.0 * u_resist) * em.jam * (1.0 + em.compaction),
            size,
            volume: size.powi(3) * 0.5,
            material: m,
            rock: None,
            face: face_angle(u_face),
        })
    }

    /// What happens as the blade presses on an obstacle. The contact face
    /// is inclined at `theta` (random, 30-80 deg): the horizontal force
    /// `F_h` on it lifts the tip by `F_h tan(theta) / k`, so riding over a
    /// rise `r` takes `F_h = k r / tan(theta)`, three times more for hard
    /// than for soft. The force builds until the obstacle moves (`F_h` =
    /// its resistance) or the tip rides over; past the arm's force limit the
    /// protective stop jams the scoop. Soft rides over, hard pushes and jams.
    fn resolve_obstacle(&self, o: &Obstacle, gains: &ImpedanceGains) -> ObstacleOutcome {
        let limit = self.config.physics.force_limit;
        let theta = o.face;
        let ride = gains.linear * o.rise / theta.tan();
        let first = o.resistance.min(ride);
        if first > limit {
            return ObstacleOutcome::Jammed(format!(
                "wedged on a {:.0} mm obstacle: {:.1} N to push, {:.1} N to ride over, limit {limit:.0} N",
                o.size * 1000.0,
                o.resistance,
                ride
            ));
        }
        if o.resistance <= ride {
            ObstacleOutcome::Pushed
        } else {
            ObstacleOutcome::RideOver(o.rise)
        }
    }

    fn deposit_berm(
        &self,
        terrain: &mut Terrain,
        center: Vector3<f64>,
        volumes: &[f64],
        radius: f64,
    ) {
        let total: f64 = volumes.iter().sum();
        if total <= 0.0 {
            return;
        }
        let cells: Vec<(usize, usize, f64)> = {
            let r_cells = (radius / terrain.cell).ceil() as i64;
            let Some((ci, cj)) = terrain.cell_of(
                center.x.clamp(0.0, terrain.nx as f64 * terrain.cell - 1e-9),
                center.y.clamp(0.0, terrain.ny as f64 * terrain.cell - 1e-9),
            ) else {
                return;
            };
            let mut v = Vec::new();
            for dj in -r_cells..=r_cells {
                for di in -r_cells..=r_cells {
                    let (i, j) = (ci as i64 + di, cj as i64 + dj);
                    if i < 0 || j < 0 || i as usize >= terrain.nx || j as usize >= terrain.ny {
                        continue;
                    }
                    // Cone profile: thickness falls linearly to zero at `radius`.
                    let d = (((di * di + dj * dj) as f64).sqrt()) * terrain.cell;
                    let w = (1.0 - d / radius).max(0.0);
                    if w > 0.0 {
                        v.push((i as usize, j as usize, w));
                    }
                }
            }
            v
        };
        let weight: f64 = cells.iter().map(|c| c.2).sum();
        let area = terrain.cell * terrain.cell;
        for (m, v) in volumes.iter().enumerate() {
            if *v <= 0.0 {
                continue;
            }
            for &(i, j, w) in &cells {
                terrain.deposit(i, j, m as MaterialId, (v * w / weight / area) as f32);
            }
        }
    }
}

/// Where the tool is at one physics step, and what it is doing.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ToolSample {
    pub phase: Phase,
    /// m, tray frame: the scoop tip, on or above any rigid floor.
    pub tip: Vector3<f64>,
    pub scoop_angle_deg: f64,
    /// rad, drag direction.
    pub yaw: f64,
    /// Unit direction the tool is moving in (zero when it only turns).
    pub motion: Vector3<f64>,
    /// m the tool moved since the last step: chance events (grains
    /// wedging) happen per distance, not per step.
    pub step_length: f64,
}

/// One scoop in progress on a terrain: what the scoop holds and has pushed
/// ahead, the force history, and how it ends. A driver advances it one
/// physics step at a time from the tool's actual tip
/// ([`ScoopSession::advance`], [`ScoopSession::rigid_floor`],
/// [`ScoopSession::contact`], [`ScoopSession::record`]) and closes it with
/// [`ScoopSession::finish`]; [`ScoopExecutor::execute`] is the in-process
/// driver along a reference path.
pub struct ScoopSession {
    gains: ImpedanceGains,
    bucket: Vec<f64>,
    heap: Vec<f64>,
    forces: Vec<ForceSample>,
    max_force: f64,
    status: ScoopStatus,
    reason: String,
    achieved_depth: f64,
    closed_angle: f64,
    ride_floor: f64,
    ride_until_s: f64,
    path_s: f64,
    start_surface: f64,
    /// m, this scoop's robot repeatability offset.
    pub repeat: Vector3<f64>,
    window: (usize, usize, usize, usize),
    visited: Vec<(usize, usize)>,
    /// The tip at the previous step: the blade sweeps from it to the next.
    pub prev_tip: Vector3<f64>,
    /// m, the tip's depth below the surface when the last contact began.
    cut_depth: f64,
    /// Buried clusters this scoop has met (each resists once).
    met_clusters: Vec<u64>,
}

impl ScoopSession {
    /// The scoop enters holding `contents` (m^3 per material) from an
    /// earlier contact of the same motion: they take up room and share
    /// its spill and lift loss.
    pub fn hold(&mut self, contents: &[f64]) {
        for (b, c) in self.bucket.iter_mut().zip(contents) {
            *b += c;
        }
    }

    /// The tool has moved `ds` metres further along its path.
    pub fn advance(&mut self, ds: f64) {
        self.path_s += ds;
    }

    /// m, the height the tip cannot go below at (x, y): tray floor, Comet,
    /// plates, and an obstacle the blade is riding over.
    pub fn rigid_floor(&self, terrain: &Terrain, x: f64, y: f64) -> f64 {
        let floor = terrain.rigid_floor_at(x, y);
        if self.path_s <= self.ride_until_s {
            floor.max(self.ride_floor)
        } else {
            floor
        }
    }

    /// The soil's and obstacles' force (N, on the tool, added to `force`,
    /// the rigid-contact reaction the driver found) and pitch torque (N m)
    /// with the tool at `tool`; carves the cells the blade swept since the
    /// last step and takes the cut into the scoop or the heap ahead.
    /// Nothing here is drawn per scoop: what the blade meets is where the
    /// terrain has it (crate::hidden).
    pub fn contact(
        &mut self,
        ex: &ScoopExecutor,
        terrain: &mut Terrain,
        tool: &ToolSample,
        mut force: Vector3<f64>,
    ) -> (Vector3<f64>, f64) {
        let geo = &ex.config.scoop;
        let phys = &ex.config.physics;
        let n_mat = ex.library.materials.len();
        let cell_area = terrain.cell * terrain.cell;
        let drag_capacity = geo.length * geo.wall_height * geo.width;
        let (phase, tip, angle, motion) = (tool.phase, tool.tip, tool.scoop_angle_deg, tool.motion);
        let dir = drag_direction(tool.yaw);
        let lateral = Vector3::new(-dir.y, dir.x, 0.0);
        let mut torque = 0.0;

        let surface = terrain.surface_at(tip.x, tip.y);
        let cut_depth = surface - tip.z;
        self.cut_depth = cut_depth;
        let top = terrain
            .cell_of(tip.x, tip.y)
            .and_then(|(i, j)| terrain.top_material(i, j));
        if cut_depth > 0.0 && matches!(phase, Phase::Penetrate | Phase::Drag) {
            if let Some(m) = top.filter(|m| ex.library.get(*m).kind == MaterialKind::Granular) {
                let em = &terrain.materials[m as usize];
                let heap_volume: f64 = self.heap.iter().sum();
                let heap_height = heap_volume / (geo.width * 0.05);
                let soil = fee(&FeeInput {
                    rake_deg: phys.rake_deg,
                    friction_deg: em.friction_deg,
                    wall_friction_deg: em.wall_friction_deg,
                    density: em.density,
                    cohesion: em.cohesion,
                    adhesion: em.cohesion * 0.5,
                    surcharge: em.density * phys.gravity * heap_height,
                    depth: cut_depth,
                    width: geo.width,
                    gravity: phys.gravity,
                });
                let compaction = 1.0 + 0.6 * em.compaction;
                let grain = ex.library.get(m).grain_size;
                let noise_sd = (0.1 + 2.0 * grain / geo.width).min(0.8);
                // Log-normal, its normal part set by the grains at the tip.
                let noise = (noise_sd * GrainForceField::new(terrain.seed, m, grain).at(tip)
                    - 0.5 * noise_sd * noise_sd)
                    .exp();
                let (draft, vertical) = soil.map_or((0.0, 0.0), |s| (s.draft, s.vertical));
                if phase == Phase::Penetrate {
                    let n_q = edge_bearing_factor(em.friction_deg);
                    // Prandtl: N_c = (N_q - 1) cot phi.
                    let n_c = (n_q - 1.0) / em.friction_deg.to_radians().tan().max(1e-3);
                    let bearing = (em.cohesion * n_c + em.density * phys.gravity * cut_depth * n_q)
                        * geo.width
                        * geo.edge_thickness;
                    let side = 2.0
                        * 0.5
                        * em.density
                        * phys.gravity
                        * cut_depth
                        * cut_depth
                        * 0.5
                        * em.wall_friction_deg.to_radians().tan()
                        * geo.length.min(cut_depth * 1.4);
                    let resist = (bearing + side) * compaction * noise;
                    force -= motion * resist;
                    force -= dir * (draft * compaction * noise);
                    force.z += vertical * compaction * noise;
                } else {
                    force -= dir * (draft * compaction * noise);
                    force.z += vertical * compaction * noise;
                }
                // The inclined bottom is thrust up by the soil it forces
                // into the scoop: about half the draft times cot(rake).
                force.z += 0.5 * draft * compaction * noise / phys.rake_deg.to_radians().tan();
                torque += draft * compaction * noise * geo.length * 0.5;
            }
        }

        // Carve under the blade: cells swept between the previous and
        // current tip, across the scoop's width.
        if matches!(phase, Phase::Penetrate | Phase::Drag) && cut_depth > 0.0 {
            let from = self.prev_tip;
            let cut_to = tip.z;
            let mut cut = vec![0.0f64; n_mat];
            ex.for_blade_cells(
                terrain,
                &mut self.visited,
                from,
                tip,
                dir,
                lateral,
                |t, i, j| {
                    let h = t.surface(i, j) as f64;
                    if h > cut_to {
                        let floor_here = t.base[t.idx(i, j)] as f64;
                        let target = cut_to.max(floor_here);
                        if h > target {
                            t.remove_top(i, j, (h - target) as f32, |m, dz| {
                                cut[m as usize] += dz as f64 * cell_area
                            });
                        }
                    }
                },
            );
            self.grow_window(terrain, tip.x, tip.y, geo.width + 0.02);
            let held: f64 = self.bucket.iter().sum();
            // The open scoop holds what lies inside it below the surface.
            let capacity = submerged_volume(geo, angle, cut_depth).min(drag_capacity);
            let mut room = (capacity - held).max(0.0);
            for (m, v) in cut.iter().enumerate() {
                if *v <= 0.0 {
                    continue;
                }
                let intake = terrain.materials[m].intake * geo.intake_scale * geo.swell;
                let into = (v * intake).min(room);
                room -= into;
                // Swell is a bulking of what entered: store solid volume.
                self.bucket[m] += into / geo.swell;
                self.heap[m] += v - into / geo.swell;
            }
        }

        // Obstacles in the blade's way: rocks, or wedged coarse grains.
        if phase == Phase::Drag && self.path_s > self.ride_until_s {
            if let Some(obstacle) = ex.obstacle_at(
                terrain,
                self.prev_tip,
                tip,
                dir,
                lateral,
                top,
                &mut self.met_clusters,
            ) {
                match ex.resolve_obstacle(&obstacle, &self.gains) {
                    ObstacleOutcome::RideOver(rise) => {
                        // The tip slides up and over: the obstacle acts as
                        // a raised rigid floor for its length (the contact
                        // force then shows as the floor's reaction).
                        self.ride_floor = tip.z + rise;
                        self.ride_until_s = self.path_s + obstacle.size.min(0.06);
                    }
                    ObstacleOutcome::Pushed => {
                        force -= dir * obstacle.resistance;
                        let fits = obstacle.size < geo.width * 0.95;
                        let room = (drag_capacity - self.bucket.iter().sum::<f64>()).max(0.0);
                        // A captured rock instance joins the load; wedged
                        // grains are part of the cut material already.
                        if let (true, Some(k)) = (fits && obstacle.volume <= room, obstacle.rock) {
                            self.bucket[obstacle.material as usize] += obstacle.volume;
                            terrain.rocks.swap_remove(k);
                        } else if let Some(k) = obstacle.rock {
                            let rock = &mut terrain.rocks[k];
                            rock.center[0] += dir.x * 0.03;
                            rock.center[1] += dir.y * 0.03;
                        }
                    }
                    ObstacleOutcome::Jammed(why) => {
                        self.status = ScoopStatus::Jammed;
                        self.reason = why;
                    }
                }
            }
        }

        // Torque of the load while closing and lifting.
        if matches!(phase, Phase::Close | Phase::Lift) {
            let load_mass: f64 = self
                .bucket
                .iter()
                .enumerate()
                .map(|(m, v)| v * terrain.materials[m].density)
                .sum();
            torque += load_mass * phys.gravity * geo.length * 0.5;
        }
        (force, torque)
    }

    /// Records the step's outcome: the tip where the arm took it (`tip`),
    /// the contact force and torque, the rigid floor of the step, the scoop
    /// angle actually reached, and (where the driver knows the reference)
    /// how far the tip trails it along the drag. Returns true once the
    /// scoop has jammed (force limit, lag, or an obstacle).
    #[allow(clippy::too_many_arguments)]
    pub fn record(
        &mut self,
        ex: &ScoopExecutor,
        tool: &ToolSample,
        tip: Vector3<f64>,
        force: Vector3<f64>,
        torque: f64,
        floor: f64,
        reached_angle_deg: f64,
        along_lag: Option<f64>,
    ) -> bool {
        let phys = &ex.config.physics;
        let depth_now = self.start_surface - tip.z;
        if matches!(tool.phase, Phase::Penetrate | Phase::Drag) {
            self.achieved_depth = self
                .achieved_depth
                .max(depth_now.min(self.start_surface - floor));
        }
        let magnitude = force.norm();
        self.max_force = self.max_force.max(magnitude);
        self.forces.push(ForceSample {
            phase: tool.phase,
            path_s: self.path_s,
            force,
            torque,
            tip,
            tip_depth: self.cut_depth,
        });
        if tool.phase == Phase::Close {
            self.closed_angle = reached_angle_deg;
        }
        if self.status == ScoopStatus::Succeeded && magnitude > phys.force_limit {
            self.status = ScoopStatus::Jammed;
            self.reason = format!(
                "force {magnitude:.1} N exceeded the {:.0} N limit",
                phys.force_limit
            );
        }
        if let Some(lag) = along_lag {
            if self.status == ScoopStatus::Succeeded && lag > phys.jam_lag {
                self.status = ScoopStatus::Jammed;
                self.reason = format!("tip lagged {:.1} cm behind its reference", lag * 100.0);
            }
        }
        self.prev_tip = tip;
        self.status == ScoopStatus::Jammed
    }

    /// Ends the scoop: what lies above the holdable line at the angle
    /// reached spills, lifting loses a Beta-distributed fraction (more when
    /// closing fell short of `planned_close_deg`), coarse grains come
    /// whole; heap and spill become a berm ahead along `berm_dir`, and the
    /// disturbed region relaxes.
    pub fn finish<R: Rng>(
        mut self,
        ex: &ScoopExecutor,
        terrain: &mut Terrain,
        planned_close_deg: f64,
        berm_dir: Vector3<f64>,
        rng: &mut R,
    ) -> ScoopOutcome {
        let geo = &ex.config.scoop;
        let phys = &ex.config.physics;
        let n_mat = ex.library.materials.len();
        // What stays in the scoop.
        let held: f64 = self.bucket.iter().sum();
        let mut spill = vec![0.0f64; n_mat];
        if self.status == ScoopStatus::Jammed {
            // A jammed scoop stops, lifts out and holds next to nothing.
            for m in 0..n_mat {
                spill[m] += self.bucket[m];
                self.bucket[m] = 0.0;
            }
        } else if held > 0.0 {
            let repose = self
                .bucket
                .iter()
                .enumerate()
                .map(|(m, v)| v * terrain.materials[m].repose_deg)
                .sum::<f64>()
                / held;
            let holdable = holdable_area(geo, self.closed_angle, repose) * geo.width;
            let keep = (holdable / held).min(1.0);
            let shortfall = (planned_close_deg - self.closed_angle).max(0.0);
            for m in 0..n_mat {
                if self.bucket[m] <= 0.0 {
                    continue;
                }
                let em = &terrain.materials[m];
                let mean = (em.lift_loss_mean * (1.0 + shortfall / 30.0)).clamp(1e-4, 0.95);
                let sd = em
                    .lift_loss_sd
                    .max(1e-4)
                    .min((mean * (1.0 - mean)).sqrt() * 0.95);
                let nu = mean * (1.0 - mean) / (sd * sd) - 1.0;
                let lost = Beta::new(mean * nu, (1.0 - mean) * nu).map_or(mean, |b| b.sample(rng));
                let mut kept = self.bucket[m] * keep * (1.0 - lost);
                // Coarse grains come whole.
                let grain = ex.library.get(m as MaterialId).grain_size;
                if grain >= 0.005 {
                    let grain_volume = grain.powi(3) * 0.5;
                    let grains = (kept / grain_volume + rng.random_range(-0.5..0.5))
                        .round()
                        .max(0.0);
                    kept = (grains * grain_volume).min(self.bucket[m]);
                }
                spill[m] += self.bucket[m] - kept;
                self.bucket[m] = kept;
            }
        }

        // Heap and spill become a berm ahead of the scoop's end; relax it.
        if let Some(end) = self.forces.last().map(|f| f.tip) {
            let berm = end + berm_dir * 0.03;
            let total: Vec<f64> = self.heap.iter().zip(&spill).map(|(h, s)| h + s).collect();
            // The heap comes to rest as a cone at the repose angle.
            let volume: f64 = total.iter().sum();
            let repose = if volume > 0.0 {
                total
                    .iter()
                    .enumerate()
                    .map(|(m, v)| v * terrain.materials[m].repose_deg)
                    .sum::<f64>()
                    / volume
            } else {
                35.0
            };
            let cone_radius =
                (3.0 * volume / (std::f64::consts::PI * repose.to_radians().tan().max(0.1))).cbrt();
            let cone_radius = cone_radius.max(geo.width * 0.3);
            ex.deposit_berm(terrain, berm, &total, cone_radius);
            self.grow_window(terrain, berm.x, berm.y, cone_radius + 0.05);
        }
        let mut window = self.window;
        if window.0 < window.2 && window.1 < window.3 {
            relax_region(terrain, ex.library, window, phys.relax_iterations, rng);
        } else {
            window = (0, 0, 0, 0);
        }
        let volume = self.bucket.iter().sum();
        let mut reason = self.reason;
        if self.status == ScoopStatus::Succeeded && volume <= 0.0 && reason.is_empty() {
            reason = "nothing was collected".into();
        }
        ScoopOutcome {
            status: self.status,
            reason,
            contents: self.bucket,
            volume,
            forces: self.forces,
            max_force: self.max_force,
            achieved_depth: self.achieved_depth.max(0.0),
            closed_angle_deg: self.closed_angle,
            window,
        }
    }

    fn grow_window(&mut self, t: &Terrain, x: f64, y: f64, margin: f64) {
        let i0 = ((x - margin) / t.cell).floor().max(0.0) as usize;
        let j0 = ((y - margin) / t.cell).floor().max(0.0) as usize;
        let i1 = (((x + margin) / t.cell).ceil() as usize).min(t.nx);
        let j1 = (((y + margin) / t.cell).ceil() as usize).min(t.ny);
        let w = &mut self.window;
        *w = (w.0.min(i0), w.1.min(j0), w.2.max(i1), w.3.max(j1));
    }
}

/// rad: a face inclination of 30-80 deg from a uniform draw in [0, 1).
fn face_angle(u: f64) -> f64 {
    (30.0 + 50.0 * u).to_radians()
}
