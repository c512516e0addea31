//! The Fundamental Earthmoving Equation (Reece 1964; McKyes 1985): the
//! passive force on a flat blade cutting soil,
//!
//! `F = w (rho g d^2 N_g + c d N_c + c_a d N_a + q d N_q)`
//!
//! with the N factors functions of the rake angle `a`, the failure-plane
//! angle `b`, soil friction `phi` and soil-tool friction `delta`. The
//! failure plane is the one that minimises F (found by a 1-D search), valid
//! while `a + delta + b + phi < 180 deg`. Draft `H = F sin(a + delta)`,
//! vertical `V = F cos(a + delta)`.

use std::f64::consts::PI;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FeeInput {
    /// deg, blade angle to the horizontal (rake).
    pub rake_deg: f64,
    /// deg, internal friction phi.
    pub friction_deg: f64,
    /// deg, soil-tool friction delta.
    pub wall_friction_deg: f64,
    /// kg/m^3.
    pub density: f64,
    /// Pa, cohesion c.
    pub cohesion: f64,
    /// Pa, soil-tool adhesion c_a.
    pub adhesion: f64,
    /// Pa, surcharge q on the surface ahead of the blade.
    pub surcharge: f64,
    /// m, cutting depth d.
    pub depth: f64,
    /// m, blade width w.
    pub width: f64,
    /// m/s^2.
    pub gravity: f64,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FeeResult {
    /// deg, failure-plane angle minimising the force.
    pub failure_angle_deg: f64,
    pub n_gamma: f64,
    pub n_c: f64,
    pub n_a: f64,
    pub n_q: f64,
    /// N, total passive force F.
    pub force: f64,
    /// N, horizontal component opposing the drag.
    pub draft: f64,
    /// N, vertical component.
    pub vertical: f64,
}

fn cot(x: f64) -> f64 {
    1.0 / x.tan()
}

struct Factors {
    n_gamma: f64,
    n_c: f64,
    n_a: f64,
    n_q: f64,
}

fn factors(a: f64, b: f64, phi: f64, delta: f64) -> Option<Factors> {
    let d = (a + delta).cos() + (a + delta).sin() * cot(b + phi);
    if d <= 1e-12 || a + delta + b + phi >= PI {
        return None;
    }
    Some(Factors {
        n_gamma: (cot(a) + cot(b)) / (2.0 * d),
        n_c: (1.0 + cot(b) * cot(b + phi)) / d,
        n_a: (1.0 - cot(a) * cot(b + phi)) / d,
        n_q: (cot(a) + cot(b)) / d,
    })
}

fn force_with(input: &FeeInput, f: &Factors) -> f64 {
    let d = input.depth;
    input.width
        * (input.density * input.gravity * d * d * f.n_gamma
            + input.cohesion * d * f.n_c
            + input.adhesion * d * f.n_a
            + input.surcharge * d * f.n_q)
}

/// Evaluates the FEE, searching the failure-plane angle that minimises the
/// force (coarse scan, then golden-section search). Returns None for geometry with no valid plane
/// or a non-positive depth.
pub fn fee(input: &FeeInput) -> Option<FeeResult> {
    if input.depth <= 0.0 || input.width <= 0.0 {
        return None;
    }
    let a = input.rake_deg.to_radians();
    let phi = input.friction_deg.to_radians();
    let delta = input.wall_friction_deg.to_radians();
    let b_max = PI - a - delta - phi;
    if b_max <= 0.0 {
        return None;
    }
    let force_at =
        |b: f64| factors(a, b, phi, delta).map_or(f64::INFINITY, |f| force_with(input, &f));
    // F(b) is unimodal on (0, b_max): large as b -> 0 (cot b) and as the
    // plane steepens to b_max (D -> 0). Bracket on a 2 deg scan, then
    // golden-section search to 0.001 deg.
    let step = 2f64.to_radians();
    let mut best = (f64::INFINITY, step * 0.5);
    let mut b = step * 0.5;
    while b < b_max {
        let f = force_at(b);
        if f < best.0 {
            best = (f, b);
        }
        b += step;
    }
    let (mut lo, mut hi) = ((best.1 - step).max(1e-6), (best.1 + step).min(b_max - 1e-9));
    let g = (5f64.sqrt() - 1.0) / 2.0;
    let (mut x1, mut x2) = (hi - g * (hi - lo), lo + g * (hi - lo));
    let (mut f1, mut f2) = (force_at(x1), force_at(x2));
    while hi - lo > 1e-3f64.to_radians() {
        if f1 < f2 {
            hi = x2;
            (x2, f2) = (x1, f1);
            x1 = hi - g * (hi - lo);
            f1 = force_at(x1);
        } else {
            lo = x1;
            (x1, f1) = (x2, f2);
            x2 = lo + g * (hi - lo);
            f2 = force_at(x2);
        }
    }
    let b = 0.5 * (lo + hi);
    let force = force_at(b);
    if !force.is_finite() {
        return None;
    }
    let f = factors(a, b, phi, delta)?;
    Some(FeeResult {
        failure_angle_deg: b.to_degrees(),
        n_gamma: f.n_gamma,
        n_c: f.n_c,
        n_a: f.n_a,
        n_q: f.n_q,
        force,
        draft: force * (a + delta).sin(),
        vertical: force * (a + delta).cos(),
    })
}

/// Terzaghi-style bearing factor of a blade edge pushed into soil:
/// `N_q = e^(pi tan phi) tan^2(45 deg + phi / 2)`.
pub fn edge_bearing_factor(friction_deg: f64) -> f64 {
    let phi = friction_deg.to_radians();
    (PI * phi.tan()).exp() * (PI / 4.0 + phi / 2.0).tan().powi(2)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mckyes_worked_example() {
        // Rake 60 deg, phi 35, delta 20, rho 1800, d 0.5 m, w 1 m, no
        // cohesion or surcharge: b* = 28.1 deg, N_g = 1.82, F = 8.03 kN,
        // H = 7.91 kN, V = 1.39 kN.
        let r = fee(&FeeInput {
            rake_deg: 60.0,
            friction_deg: 35.0,
            wall_friction_deg: 20.0,
            density: 1800.0,
            cohesion: 0.0,
            adhesion: 0.0,
            surcharge: 0.0,
            depth: 0.5,
            width: 1.0,
            gravity: 9.81,
        })
        .unwrap();
        assert!(
            (r.failure_angle_deg - 28.1).abs() < 0.1,
            "b* = {}",
            r.failure_angle_deg
        );
        assert!((r.n_gamma - 1.82).abs() < 0.005, "N_g = {}", r.n_gamma);
        assert!((r.force - 8030.0).abs() < 10.0, "F = {}", r.force);
        assert!((r.draft - 7910.0).abs() < 10.0, "H = {}", r.draft);
        assert!((r.vertical - 1390.0).abs() < 10.0, "V = {}", r.vertical);
    }

    #[test]
    fn force_grows_with_depth_squared_and_with_cohesion() {
        let base = FeeInput {
            rake_deg: 45.0,
            friction_deg: 34.0,
            wall_friction_deg: 22.0,
            density: 1500.0,
            cohesion: 0.0,
            adhesion: 0.0,
            surcharge: 0.0,
            depth: 0.02,
            width: 0.08,
            gravity: 9.81,
        };
        let f1 = fee(&base).unwrap().force;
        let f2 = fee(&FeeInput {
            depth: 0.04,
            ..base
        })
        .unwrap()
        .force;
        assert!((f2 / f1 - 4.0).abs() < 1e-6);
        let fc = fee(&FeeInput {
            cohesion: 500.0,
            ..base
        })
        .unwrap()
        .force;
        assert!(fc > f1 * 2.0);
        // A scoop-sized cut in sand: a few newtons, as SIM_MODEL.md expects.
        let scoop = fee(&FeeInput {
            depth: 0.05,
            ..base
        })
        .unwrap();
        assert!(scoop.force > 2.0 && scoop.force < 15.0, "{}", scoop.force);
    }

    #[test]
    fn invalid_geometry_gives_none() {
        let input = FeeInput {
            rake_deg: 100.0,
            friction_deg: 45.0,
            wall_friction_deg: 40.0,
            density: 1500.0,
            cohesion: 0.0,
            adhesion: 0.0,
            surcharge: 0.0,
            depth: 0.05,
            width: 0.08,
            gravity: 9.81,
        };
        assert!(fee(&input).is_none());
        assert!(fee(&FeeInput {
            rake_deg: 45.0,
            depth: 0.0,
            ..input
        })
        .is_none());
    }

    #[test]
    fn edge_bearing_factor_matches_terzaghi_table() {
        // N_q(30 deg) = 18.4, N_q(0) = 1.
        assert!((edge_bearing_factor(30.0) - 18.4).abs() < 0.05);
        assert!((edge_bearing_factor(0.0) - 1.0).abs() < 1e-12);
    }
}
