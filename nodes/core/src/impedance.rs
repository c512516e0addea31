//! The impedance (admittance) law shared by the simulator and the arm
//! controller, so a scoop in simulation and on the robot yields to soil
//! forces the same way.
//!
//! Per axis, the commanded tool pose deviates from the reference by an
//! offset `e` that obeys a virtual mass-spring-damper driven by the
//! measured external wrench:
//!
//! `m e'' + d e' + k e = f_ext`, with `d = 2 zeta sqrt(k m)`.
//!
//! In steady state `e = f_ext / k`: the tip lags the reference by F/k in
//! translation and M/k_theta in pitch, so the soft setting (250 N/m) loses
//! three times the depth of the hard one (750 N/m) against the same soil.
//! The discrete update is semi-implicit Euler, stable for
//! `dt < 2 / omega_n` with `omega_n = sqrt(k / m)`; [`AdmittanceParams::check_stable`]
//! enforces a margin.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::action::ImpedanceGains;

/// Virtual dynamics of the admittance law.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AdmittanceParams {
    /// kg, virtual translational mass.
    pub mass: f64,
    /// kg m^2, virtual rotational inertia about the pitch axis.
    pub inertia: f64,
    /// Damping ratio (1 = critical).
    pub damping_ratio: f64,
}

impl Default for AdmittanceParams {
    /// Critically damped, with a settling time of ~0.1 s at the hard gains.
    fn default() -> Self {
        Self {
            mass: 2.0,
            inertia: 0.02,
            damping_ratio: 1.0,
        }
    }
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ImpedanceError {
    #[error("control period {dt} s is too long for {axis} gain {k}: needs dt < {limit:.5} s (1/omega_n)")]
    Unstable {
        axis: &'static str,
        k: f64,
        dt: f64,
        limit: f64,
    },
    #[error("invalid impedance parameter {name} = {value}")]
    Invalid { name: &'static str, value: f64 },
}

impl AdmittanceParams {
    /// Semi-implicit Euler on a damped oscillator is stable for
    /// `dt < 2 / omega_n`; require `dt <= 1 / omega_n` for a margin that
    /// also keeps the response free of discretisation ringing.
    pub fn check_stable(&self, gains: &ImpedanceGains, dt: f64) -> Result<(), ImpedanceError> {
        for (name, value) in [
            ("mass", self.mass),
            ("inertia", self.inertia),
            ("damping_ratio", self.damping_ratio),
            ("dt", dt),
            ("linear stiffness", gains.linear),
            ("torsional stiffness", gains.torsional),
        ] {
            if !value.is_finite() || value <= 0.0 {
                return Err(ImpedanceError::Invalid { name, value });
            }
        }
        for (axis, k, m) in [
            ("linear", gains.linear, self.mass),
            ("torsional", gains.torsional, self.inertia),
        ] {
            let limit = (m / k).sqrt();
            if dt > limit {
                return Err(ImpedanceError::Unstable { axis, k, dt, limit });
            }
        }
        Ok(())
    }
}

/// State of the admittance law: the tool's deviation from its reference.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct AdmittanceState {
    /// m, commanded minus reference position.
    pub offset: Vector3<f64>,
    pub velocity: Vector3<f64>,
    /// rad, commanded minus reference pitch.
    pub pitch_offset: f64,
    pub pitch_rate: f64,
}

impl AdmittanceState {
    /// Advances the law by `dt` under external force `force` (N, on the
    /// tool) and pitch torque `torque` (N m).
    pub fn step(
        &mut self,
        gains: &ImpedanceGains,
        params: &AdmittanceParams,
        force: &Vector3<f64>,
        torque: f64,
        dt: f64,
    ) {
        let d_lin = 2.0 * params.damping_ratio * (gains.linear * params.mass).sqrt();
        let accel = (force - self.offset * gains.linear - self.velocity * d_lin) / params.mass;
        self.velocity += accel * dt;
        self.offset += self.velocity * dt;

        let d_rot = 2.0 * params.damping_ratio * (gains.torsional * params.inertia).sqrt();
        let ang_accel = (torque - self.pitch_offset * gains.torsional - self.pitch_rate * d_rot)
            / params.inertia;
        self.pitch_rate += ang_accel * dt;
        self.pitch_offset += self.pitch_rate * dt;
    }
}

/// The steady state of the law: offset = F / k, pitch offset = M / k_theta.
pub fn static_deflection(
    gains: &ImpedanceGains,
    force: &Vector3<f64>,
    torque: f64,
) -> (Vector3<f64>, f64) {
    (force / gains.linear, torque / gains.torsional)
}

#[cfg(test)]
mod tests {
    use super::*;

    const SOFT: ImpedanceGains = ImpedanceGains::PAPER_SOFT;
    const HARD: ImpedanceGains = ImpedanceGains::PAPER_HARD;

    fn settle(
        gains: &ImpedanceGains,
        force: Vector3<f64>,
        torque: f64,
        dt: f64,
        seconds: f64,
    ) -> AdmittanceState {
        let params = AdmittanceParams::default();
        params.check_stable(gains, dt).unwrap();
        let mut state = AdmittanceState::default();
        for _ in 0..(seconds / dt) as usize {
            state.step(gains, &params, &force, torque, dt);
        }
        state
    }

    #[test]
    fn steady_state_deflection_is_force_over_stiffness() {
        let f = Vector3::new(3.0, -1.0, 10.0);
        for gains in [SOFT, HARD] {
            let s = settle(&gains, f, 0.5, 0.002, 3.0);
            let (expected, expected_pitch) = static_deflection(&gains, &f, 0.5);
            assert!(
                (s.offset - expected).norm() < 1e-9,
                "{:?} vs {expected:?}",
                s.offset
            );
            assert!((s.pitch_offset - expected_pitch).abs() < 1e-9);
        }
    }

    #[test]
    fn soft_deflects_three_times_hard() {
        let f = Vector3::new(0.0, 0.0, 12.0);
        let soft = settle(&SOFT, f, 1.0, 0.002, 3.0);
        let hard = settle(&HARD, f, 1.0, 0.002, 3.0);
        assert!((soft.offset.z / hard.offset.z - 3.0).abs() < 1e-6);
        assert!((soft.pitch_offset / hard.pitch_offset - 20.0 / 6.0).abs() < 1e-6);
    }

    #[test]
    fn critically_damped_response_does_not_overshoot() {
        let f = Vector3::new(0.0, 0.0, 7.5);
        let params = AdmittanceParams::default();
        let mut state = AdmittanceState::default();
        let target = 7.5 / HARD.linear;
        let mut peak: f64 = 0.0;
        for _ in 0..2000 {
            state.step(&HARD, &params, &f, 0.0, 0.001);
            peak = peak.max(state.offset.z);
        }
        assert!(peak <= target * 1.01, "peak {peak} vs steady {target}");
    }

    #[test]
    fn too_long_a_period_is_rejected_and_would_diverge() {
        let params = AdmittanceParams::default();
        let dt = 0.2; // omega_n at 750 N/m and 2 kg is ~19 rad/s: 1/omega_n ~ 0.05 s
        assert!(matches!(
            params.check_stable(&HARD, dt),
            Err(ImpedanceError::Unstable { axis: "linear", .. })
        ));
        let mut state = AdmittanceState::default();
        for _ in 0..200 {
            state.step(&HARD, &params, &Vector3::new(0.0, 0.0, 1.0), 0.0, dt);
        }
        assert!(
            !state.offset.z.is_finite() || state.offset.z.abs() > 1.0,
            "expected divergence: {}",
            state.offset.z
        );
        assert!(params.check_stable(&HARD, 0.002).is_ok());
    }
}
