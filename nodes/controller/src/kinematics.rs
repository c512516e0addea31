//! Arm kinematics from a URDF: forward kinematics, the geometric Jacobian
//! and damped-least-squares inverse kinematics within joint limits.

use std::path::Path;

use nalgebra::{DMatrix, DVector, Isometry3, Vector3};

#[derive(Debug, thiserror::Error)]
pub enum KinematicsError {
    #[error("{path}: {error}")]
    Urdf { path: String, error: String },
    #[error("{path}: no link `{link}` in the URDF")]
    NoLink { path: String, link: String },
    #[error("{path}: joint `{joint}` has no usable limits (lower {lower}, upper {upper}, velocity {velocity})")]
    Limits {
        path: String,
        joint: String,
        lower: f64,
        upper: f64,
        velocity: f64,
    },
    #[error("expected {expected} joint positions, got {got}")]
    Dof { expected: usize, got: usize },
    #[error("joint `{joint}` = {value} is not finite")]
    NotFinite { joint: String, value: f64 },
}

/// Why inverse kinematics gave up.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum IkError {
    #[error("did not converge in {iterations} iterations: position error {position_error:.2e} m, orientation error {orientation_error:.2e} rad{}", if at_limits.is_empty() { String::new() } else { format!("; held at limits: {}", at_limits.join(", ")) })]
    NotConverged {
        iterations: usize,
        position_error: f64,
        orientation_error: f64,
        at_limits: Vec<String>,
    },
    #[error("target pose is not finite")]
    BadTarget,
    #[error("seed: {0}")]
    BadSeed(String),
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointLimit {
    pub lower: f64,
    pub upper: f64,
    /// rad/s.
    pub velocity: f64,
    /// N m.
    pub effort: f64,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IkParams {
    pub max_iterations: usize,
    pub position_tolerance: f64,
    pub orientation_tolerance: f64,
    /// Damping lambda of `J^T (J J^T + lambda^2 I)^-1`.
    pub damping: f64,
    /// Largest joint step per iteration (rad), for robustness far from the seed.
    pub max_step: f64,
}

impl IkParams {
    /// For feasibility verdicts: 0.1 mm and 1 mrad are far below what an
    /// impedance-controlled scoop tracks; near joint limits DLS creeps
    /// towards 1e-6 slowly.
    pub fn for_feasibility() -> Self {
        Self {
            position_tolerance: 1e-4,
            orientation_tolerance: 1e-3,
            ..Self::default()
        }
    }
}

impl Default for IkParams {
    fn default() -> Self {
        Self {
            max_iterations: 200,
            position_tolerance: 1e-6,
            orientation_tolerance: 1e-6,
            damping: 0.01,
            max_step: 0.3,
        }
    }
}

/// A serial arm from its base link to a tip link.
pub struct ArmKinematics {
    chain: k::SerialChain<f64>,
    names: Vec<String>,
    limits: Vec<JointLimit>,
    /// The child link of every joint of the chain (fixed ones too), root first.
    links: Vec<String>,
    /// Index into `links` of each moving joint's child link, in `q` order.
    joint_links: Vec<usize>,
    /// The URDF's root link: the frame of `fk`.
    base_link: String,
}

impl std::fmt::Debug for ArmKinematics {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ArmKinematics")
            .field("joints", &self.names)
            .finish()
    }
}

impl ArmKinematics {
    /// Loads `path` and takes the chain from the URDF root to `tip_link`.
    pub fn from_urdf_file(path: &Path, tip_link: &str) -> Result<Self, KinematicsError> {
        let p = path.display().to_string();
        let robot = urdf_rs::read_file(path).map_err(|e| KinematicsError::Urdf {
            path: p.clone(),
            error: e.to_string(),
        })?;
        let chain: k::Chain<f64> = k::Chain::from(&robot);
        let end = chain
            .find_link(tip_link)
            .ok_or_else(|| KinematicsError::NoLink {
                path: p.clone(),
                link: tip_link.into(),
            })?;
        let serial = k::SerialChain::from_end(end);
        let names: Vec<String> = serial.iter_joints().map(|j| j.name.clone()).collect();
        let mut limits = Vec::with_capacity(names.len());
        for name in &names {
            let j = robot
                .joints
                .iter()
                .find(|j| &j.name == name)
                .ok_or_else(|| KinematicsError::Urdf {
                    path: p.clone(),
                    error: format!("joint {name} vanished"),
                })?;
            let l = &j.limit;
            let limit = JointLimit {
                lower: l.lower,
                upper: l.upper,
                velocity: l.velocity,
                effort: l.effort,
            };
            if !(limit.lower < limit.upper) || !(limit.velocity > 0.0) {
                return Err(KinematicsError::Limits {
                    path: p,
                    joint: name.clone(),
                    lower: l.lower,
                    upper: l.upper,
                    velocity: l.velocity,
                });
            }
            limits.push(limit);
        }
        let links = serial
            .iter()
            .map(|node| {
                node.link()
                    .as_ref()
                    .map_or_else(|| node.joint().name.clone(), |l| l.name.clone())
            })
            .collect();
        let joint_links = serial
            .iter()
            .enumerate()
            .filter(|(_, node)| node.joint().is_movable())
            .map(|(i, _)| i)
            .collect();
        let base_link = robot
            .links
            .iter()
            .find(|l| !robot.joints.iter().any(|j| j.child.link == l.name))
            .map(|l| l.name.clone())
            .ok_or_else(|| KinematicsError::Urdf {
                path: p.clone(),
                error: "no root link".into(),
            })?;
        Ok(Self {
            chain: serial,
            names,
            limits,
            links,
            joint_links,
            base_link,
        })
    }

    pub fn dof(&self) -> usize {
        self.names.len()
    }

    pub fn joint_names(&self) -> &[String] {
        &self.names
    }

    pub fn limits(&self) -> &[JointLimit] {
        &self.limits
    }

    fn set(&self, q: &[f64]) -> Result<(), KinematicsError> {
        if q.len() != self.dof() {
            return Err(KinematicsError::Dof {
                expected: self.dof(),
                got: q.len(),
            });
        }
        if let Some((i, v)) = q.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(KinematicsError::NotFinite {
                joint: self.names[i].clone(),
                value: *v,
            });
        }
        // Unchecked: IK and tests may probe outside limits; limits are ours to enforce.
        self.chain.set_joint_positions_unchecked(q);
        Ok(())
    }

    /// Tip pose in the base frame.
    pub fn fk(&self, q: &[f64]) -> Result<Isometry3<f64>, KinematicsError> {
        self.set(q)?;
        Ok(self.chain.end_transform())
    }

    /// The URDF's root link, the frame `fk` answers in.
    pub fn base_link(&self) -> &str {
        &self.base_link
    }

    /// The chain's links, root first: the order of [`Self::link_poses`].
    pub fn link_names(&self) -> &[String] {
        &self.links
    }

    /// For each joint, in `q` order, the index in [`Self::link_names`] of
    /// the link it moves: that link's frame origin lies on the joint's axis.
    pub fn joint_links(&self) -> &[usize] {
        &self.joint_links
    }

    /// Pose of every link of the chain in the base frame, root first.
    pub fn link_poses(&self, q: &[f64]) -> Result<Vec<Isometry3<f64>>, KinematicsError> {
        self.set(q)?;
        Ok(self.chain.update_transforms())
    }

    /// Geometric Jacobian at `q`: rows vx, vy, vz, wx, wy, wz (base frame).
    pub fn jacobian(&self, q: &[f64]) -> Result<DMatrix<f64>, KinematicsError> {
        self.set(q)?;
        Ok(k::jacobian(&self.chain))
    }

    pub fn within_limits(&self, q: &[f64]) -> bool {
        q.len() == self.dof()
            && q.iter()
                .zip(&self.limits)
                .all(|(v, l)| *v >= l.lower && *v <= l.upper)
    }

    /// Damped least squares from `seed` (e.g. the previous waypoint),
    /// clamping every iterate into the joint limits.
    pub fn ik(
        &self,
        target: &Isometry3<f64>,
        seed: &[f64],
        params: &IkParams,
    ) -> Result<Vec<f64>, IkError> {
        if !target
            .translation
            .vector
            .iter()
            .chain(target.rotation.coords.iter())
            .all(|v| v.is_finite())
        {
            return Err(IkError::BadTarget);
        }
        if seed.len() != self.dof() || seed.iter().any(|v| !v.is_finite()) {
            return Err(IkError::BadSeed(format!(
                "{} finite values needed, got {seed:?}",
                self.dof()
            )));
        }
        let mut q: Vec<f64> = seed
            .iter()
            .zip(&self.limits)
            .map(|(v, l)| v.clamp(l.lower, l.upper))
            .collect();
        let mut errors = (f64::INFINITY, f64::INFINITY);
        for _ in 0..params.max_iterations {
            let pose = self.fk(&q).map_err(|e| IkError::BadSeed(e.to_string()))?;
            let dp: Vector3<f64> = target.translation.vector - pose.translation.vector;
            let dr: Vector3<f64> = (target.rotation * pose.rotation.inverse()).scaled_axis();
            errors = (dp.norm(), dr.norm());
            if errors.0 < params.position_tolerance && errors.1 < params.orientation_tolerance {
                return Ok(q);
            }
            let j = k::jacobian(&self.chain);
            let e = DVector::from_iterator(6, dp.iter().chain(dr.iter()).copied());
            let jjt = &j * j.transpose() + DMatrix::identity(6, 6) * params.damping.powi(2);
            let Some(chol) = jjt.cholesky() else { break };
            let mut dq = j.transpose() * chol.solve(&e);
            let largest = dq.amax();
            if largest > params.max_step {
                dq *= params.max_step / largest;
            }
            for ((qi, d), l) in q.iter_mut().zip(dq.iter()).zip(&self.limits) {
                *qi = (*qi + d).clamp(l.lower, l.upper);
            }
        }
        let at_limits = q
            .iter()
            .zip(&self.limits)
            .zip(&self.names)
            .filter(|((v, l), _)| (**v - l.lower).abs() < 1e-9 || (**v - l.upper).abs() < 1e-9)
            .map(|(_, n)| n.clone())
            .collect();
        Err(IkError::NotConverged {
            iterations: params.max_iterations,
            position_error: errors.0,
            orientation_error: errors.1,
            at_limits,
        })
    }
}
