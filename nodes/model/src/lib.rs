//! Models of scooped volume on libtorch (via tch): the deep-kernel Gaussian
//! process of kCMD and, as later issues add them, its baselines.
//!
//! Today: exact GP building blocks (RBF kernel, negative log marginal
//! likelihood through a Cholesky factorisation, GPyTorch-style positive
//! parameters), checked against an independent NumPy implementation.

pub mod gp;

pub use gp::{negative_log_marginal_likelihood, rbf_kernel, softplus_positive, GpError};
