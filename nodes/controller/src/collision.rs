//! Simple geometry of the arm and the scoop against the tray: the scoop is
//! the polyline of its links (flange, heel, lip), the arm the polyline of
//! its link frames from the base to the flange, thickened by a radius. The
//! tray is its floor and four thin walls. Enough to refuse the motions that
//! would drive a wrist into a wall or the scoop's back through the floor;
//! not a mesh collision checker.

use nalgebra::Point3;

use crate::kinematics::KinematicsError;
use crate::platform::Platform;

/// Largest gap between two checked points of a polyline (m).
const POINT_SPACING: f64 = 0.03;

/// Why a configuration is too close to the tray, in the order the rules
/// are checked. Typed, so a planner can count what it passed over by cause
/// (the floor refusals of thin fill apart from the wrist in a wall).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Clearance {
    #[error("scoop point ({x:.3}, {y:.3}, {z:.3}) m below the wall top outside the tray interior")]
    ScoopOutsideInterior { x: f64, y: f64, z: f64 },
    #[error("scoop point ({x:.3}, {y:.3}, {z:.3}) m below the tray floor")]
    ScoopBelowFloor { x: f64, y: f64, z: f64 },
    #[error("arm point ({x:.3}, {y:.3}, {z:.3}) m is {distance:.3} m from a tray wall (radius {radius:.3})")]
    ArmNearWall {
        x: f64,
        y: f64,
        z: f64,
        distance: f64,
        radius: f64,
    },
    #[error("arm point ({x:.3}, {y:.3}, {z:.3}) m within {radius:.3} m of the tray floor")]
    ArmNearFloor { x: f64, y: f64, z: f64, radius: f64 },
}

/// Arm and scoop as points in the tray frame.
#[derive(Debug, Clone, PartialEq)]
pub struct BodyPoints {
    /// Flange to lip, densified.
    pub scoop: Vec<Point3<f64>>,
    /// Base to flange, densified.
    pub arm: Vec<Point3<f64>>,
}

/// Points along a polyline, at most `POINT_SPACING` apart, ends included.
fn densify(vertices: &[Point3<f64>]) -> Vec<Point3<f64>> {
    let mut out = Vec::with_capacity(4 * vertices.len());
    if let Some(first) = vertices.first() {
        out.push(*first);
    }
    for w in vertices.windows(2) {
        // The length to the nanometre first: a rigid link's length comes
        // out of the kinematics a few ulps apart from one configuration to
        // the next, and a link a whole number of spacings long must not
        // gain a point at some of them (a joint move is checked point by
        // point across configurations).
        let length = ((w[1] - w[0]).norm() * 1e9).round() / 1e9;
        let n = (length / POINT_SPACING).ceil().max(1.0) as usize;
        out.extend((1..=n).map(|k| w[0] + (w[1] - w[0]) * (k as f64 / n as f64)));
    }
    out
}

/// Length along a polyline from its first vertex to each vertex.
fn along(vertices: &[Point3<f64>]) -> Vec<f64> {
    let mut total = 0.0;
    let mut out = Vec::with_capacity(vertices.len());
    for (i, v) in vertices.iter().enumerate() {
        if i > 0 {
            total += (v - vertices[i - 1]).norm();
        }
        out.push(total);
    }
    out
}

impl Platform {
    /// For every point of the body (the scoop's, then the arm's, as
    /// `clearance_slack`) and every joint, a bound on how fast the point
    /// moves as that joint turns (m/rad), the same at every configuration:
    /// the length of the body's polyline from the joint's axis to the
    /// point, and 0 for points the joint does not carry. (The polyline's
    /// segments are rigid links, so that length never changes, and it is
    /// no shorter than the point's distance to the axis.) Over a straight
    /// joint move `dq` a point travels at most `sum_j |dq_j| * lever_j`.
    pub fn joint_lever_arms(&self, q: &[f64]) -> Result<Vec<Vec<f64>>, KinematicsError> {
        let body = self.body_points(q)?;
        let poses = self.arm.link_poses(q)?;
        let arm_vertices: Vec<Point3<f64>> =
            std::iter::once(self.tray_from_base.translation.vector)
                .chain(
                    self.arm_links
                        .iter()
                        .map(|i| (self.tray_from_base * poses[*i]).translation.vector),
                )
                .map(Point3::from)
                .collect();
        // Where each joint's axis meets the arm polyline, as a length
        // along it (vertex 0 is the base, vertex i + 1 link i's frame).
        let vertex_length = along(&arm_vertices);
        let joint_at: Vec<f64> = self
            .arm
            .joint_links()
            .iter()
            .map(|&link| vertex_length[link + 1])
            .collect();
        let arm_length = along(&body.arm);
        let reach = arm_length.last().copied().unwrap_or(0.0);
        let scoop_length = along(&body.scoop).into_iter().map(|s| s + reach);
        Ok(scoop_length
            .chain(arm_length.iter().copied())
            .map(|s| joint_at.iter().map(|j| (s - j).max(0.0)).collect())
            .collect())
    }

    /// Where the arm and the scoop are at `q`, in the tray frame.
    pub fn body_points(&self, q: &[f64]) -> Result<BodyPoints, KinematicsError> {
        let poses = self.arm.link_poses(q)?;
        let vertex = |i: &usize| Point3::from((self.tray_from_base * poses[*i]).translation.vector);
        let base = Point3::from(self.tray_from_base.translation.vector);
        let arm: Vec<Point3<f64>> = std::iter::once(base)
            .chain(self.arm_links.iter().map(vertex))
            .collect();
        let scoop: Vec<Point3<f64>> = self.scoop_links.iter().map(vertex).collect();
        Ok(BodyPoints {
            scoop: densify(&scoop),
            arm: densify(&arm),
        })
    }

    /// Distance from `p` to the nearest tray wall (each a vertical
    /// rectangle along one side of the footprint, floor to wall top).
    pub fn distance_to_walls(&self, p: &Point3<f64>) -> f64 {
        let [sx, sy, wall] = self.config.tray.size;
        let dz = (p.z - wall).max(-p.z).max(0.0);
        let along = |v: f64, len: f64| (-v).max(v - len).max(0.0);
        let to_y_wall = |y0: f64| (along(p.x, sx).powi(2) + (p.y - y0).powi(2) + dz * dz).sqrt();
        let to_x_wall = |x0: f64| (along(p.y, sy).powi(2) + (p.x - x0).powi(2) + dz * dz).sqrt();
        to_y_wall(0.0)
            .min(to_y_wall(sy))
            .min(to_x_wall(0.0))
            .min(to_x_wall(sx))
    }

    /// Whether the segment a-b passes through one of the walls (points on
    /// either side of a wall's plane, crossing it inside the wall).
    pub fn crosses_wall(&self, a: &Point3<f64>, b: &Point3<f64>) -> bool {
        let [sx, sy, wall] = self.config.tray.size;
        // (axis of the wall's normal, its coordinate, the other horizontal axis and its length)
        let walls = [
            (1, 0.0, 0, sx),
            (1, sy, 0, sx),
            (0, 0.0, 1, sy),
            (0, sx, 1, sy),
        ];
        walls.iter().any(|&(n, at, along, len)| {
            let (da, db) = (a[n] - at, b[n] - at);
            if da * db >= 0.0 {
                return false;
            }
            let s = da / (da - db);
            let c = a + (b - a) * s;
            c[along] >= 0.0 && c[along] <= len && c.z >= 0.0 && c.z <= wall
        })
    }

    /// A point of segment a-b below `top` and outside the footprint shrunk
    /// by `margin`, if there is one: the part of the segment below `top` is
    /// a segment too, and it stays inside the (convex) shrunk footprint
    /// exactly when both its ends do.
    fn below_wall_top_outside_interior(
        &self,
        a: &Point3<f64>,
        b: &Point3<f64>,
        top: f64,
        margin: f64,
    ) -> Option<Point3<f64>> {
        let (below_a, below_b) = (a.z < top, b.z < top);
        let (from, to) = match (below_a, below_b) {
            (false, false) => return None,
            (true, true) => (*a, *b),
            _ => {
                // Where the segment crosses `top`, nudged onto the lower side.
                let s = (top - a.z) / (b.z - a.z);
                let crossing = a + (b - a) * s;
                let low = if below_a { *a } else { *b };
                (low, crossing)
            }
        };
        [from, to]
            .into_iter()
            .find(|p| !self.over_footprint(p, margin))
    }

    fn over_footprint(&self, p: &Point3<f64>, margin: f64) -> bool {
        let [sx, sy, _] = self.config.tray.size;
        p.x > margin && p.x < sx - margin && p.y > margin && p.y < sy - margin
    }

    /// Clearance rules: the scoop stays inside the tray's interior (with the
    /// wall clearance) or above its walls, and never under the floor; the
    /// arm keeps its radius from the walls and the floor. (The soil is the
    /// scoop's to touch; the wrist may dip to the surface as a deep scoop
    /// closes, as a handle does.)
    pub fn check_clearance(&self, body: &BodyPoints) -> Result<(), Clearance> {
        self.check_clearance_padded(body, 0.0)
    }

    /// `check_clearance` with the arm's tube thickened by `padding` (m):
    /// what a plan keeps, so the compliant track that strays from it
    /// still passes the command guard (as MoveIt pads collision objects
    /// for planning).
    pub fn check_clearance_padded(&self, body: &BodyPoints, padding: f64) -> Result<(), Clearance> {
        let wall = self.config.tray.size[2];
        let c = self.config.tray.wall_clearance;
        let radius = self.config.collision.arm_radius + padding;
        // The scoop's rules are checked on its segments exactly, not at the
        // densified points alone: a blade edge passing a wall between two
        // points is still refused.
        // (A scoop of one point is the segment from it to itself.)
        let lone = match body.scoop.as_slice() {
            [p] => Some([*p, *p]),
            _ => None,
        };
        let segments = body.scoop.windows(2).map(|w| [w[0], w[1]]).chain(lone);
        for [a, b] in segments {
            if let Some(p) = self.below_wall_top_outside_interior(&a, &b, wall + c, c) {
                let (x, y, z) = (p.x, p.y, p.z);
                return Err(Clearance::ScoopOutsideInterior { x, y, z });
            }
            let p = if a.z <= b.z { a } else { b };
            if p.z < 0.0 {
                let (x, y, z) = (p.x, p.y, p.z);
                return Err(Clearance::ScoopBelowFloor { x, y, z });
            }
        }
        for p in &body.arm {
            let (x, y, z) = (p.x, p.y, p.z);
            let distance = self.distance_to_walls(p);
            if distance < radius {
                return Err(Clearance::ArmNearWall {
                    x,
                    y,
                    z,
                    distance,
                    radius,
                });
            }
            if self.over_footprint(p, 0.0) && p.z < radius {
                return Err(Clearance::ArmNearFloor { x, y, z, radius });
            }
        }
        Ok(())
    }

    /// The arm's least distance to the tray (its walls, and its floor under
    /// points over the footprint), from the tube's axis: the number the
    /// arm radius and the planning padding are measured against.
    pub fn arm_clearance(&self, body: &BodyPoints) -> f64 {
        body.arm
            .iter()
            .map(|p| {
                let wall = self.distance_to_walls(p);
                if self.over_footprint(p, 0.0) {
                    wall.min(p.z)
                } else {
                    wall
                }
            })
            .fold(f64::INFINITY, f64::min)
    }

    /// How far each point of `body` (the scoop's, then the arm's) can move,
    /// in any direction, before it breaks a clearance rule (m; negative
    /// where one is broken). Each is a 1-Lipschitz function of the point:
    /// a point that moves a distance `d` changes its slack by at most `d`,
    /// which is what lets a joint move be checked between samples (see
    /// `Platform::check_joint_move`). For the scoop: above the floor, and
    /// inside the interior (shrunk by the wall clearance) or above the
    /// walls' top and its clearance; for the arm, its tube clear of the
    /// walls and of the floor over the footprint.
    pub fn clearance_slack(&self, body: &BodyPoints) -> Vec<f64> {
        let [sx, sy, wall] = self.config.tray.size;
        let c = self.config.tray.wall_clearance;
        let radius = self.config.collision.arm_radius;
        let scoop = body.scoop.iter().map(|p| {
            let inside = (p.x - c).min(sx - c - p.x).min(p.y - c).min(sy - c - p.y);
            let interior_or_above = inside.max(p.z - (wall + c));
            interior_or_above.min(p.z)
        });
        // The arm's: clear of the walls, and of the floor's keep-out (the
        // footprint up to the radius), as a signed distance to that box.
        let floor = |p: &Point3<f64>| {
            let out = |v: f64, len: f64| (-v).max(v - len).max(0.0);
            let (ax, ay, az) = (out(p.x, sx), out(p.y, sy), (p.z - radius).max(0.0));
            if ax > 0.0 || ay > 0.0 || az > 0.0 {
                (ax * ax + ay * ay + az * az).sqrt()
            } else {
                -(p.x.min(sx - p.x).min(p.y).min(sy - p.y).min(radius - p.z))
            }
        };
        let arm = body
            .arm
            .iter()
            .map(|p| (self.distance_to_walls(p) - radius).min(floor(p)));
        scoop.chain(arm).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn densify_keeps_ends_and_spacing() {
        let pts = densify(&[
            Point3::origin(),
            Point3::new(0.1, 0.0, 0.0),
            Point3::new(0.1, 0.0, 0.01),
        ]);
        assert_eq!(pts.first(), Some(&Point3::origin()));
        assert_eq!(pts.last(), Some(&Point3::new(0.1, 0.0, 0.01)));
        assert!(pts
            .windows(2)
            .all(|w| (w[1] - w[0]).norm() <= POINT_SPACING + 1e-12));
        assert_eq!(pts.len(), 1 + 4 + 1);
    }
}
