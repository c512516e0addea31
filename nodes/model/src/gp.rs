//! Exact Gaussian-process pieces shared by every GP model of the crate.
//!
//! Linear algebra always goes through a Cholesky factorisation
//! (`linalg_cholesky` + `cholesky_solve`), never an explicit inverse: it is
//! cheaper, and it fails loudly instead of silently losing precision when
//! the kernel matrix is not positive definite.

use tch::{Kind, Tensor};

#[derive(Debug, thiserror::Error)]
pub enum GpError {
    #[error("shape mismatch: {0}")]
    Shape(String),
    #[error("kernel matrix is not positive definite ({0}); increase the noise floor")]
    NotPositiveDefinite(String),
}

/// GPyTorch's `Positive` constraint: `softplus(raw) + lower_bound`, so
/// `raw = 0` gives `ln 2 ~ 0.693 + lower_bound` as GPyTorch initialises.
pub fn softplus_positive(raw: &Tensor, lower_bound: f64) -> Tensor {
    raw.softplus() + lower_bound
}

/// RBF kernel `s * exp(-|a - b|^2 / (2 l^2))` between the rows of `a` [n, d]
/// and `b` [m, d]; `lengthscale` and `outputscale` are scalars (0-d or 1-element).
pub fn rbf_kernel(a: &Tensor, b: &Tensor, lengthscale: &Tensor, outputscale: &Tensor) -> Tensor {
    let a = a / lengthscale;
    let b = b / lengthscale;
    let a2 = a
        .square()
        .sum_dim_intlist([-1i64].as_slice(), true, None::<Kind>);
    let b2 = b
        .square()
        .sum_dim_intlist([-1i64].as_slice(), true, None::<Kind>)
        .transpose(0, 1);
    // |a-b|^2 = |a|^2 + |b|^2 - 2 a.b, clamped: rounding can make it -1e-16.
    let sq = (a2 + b2 - a.matmul(&b.transpose(0, 1)) * 2.0).clamp_min(0.0);
    outputscale * (sq * -0.5).exp()
}

/// What a kernel adds to the look's RBF: a constant (the prior variance
/// of a shift every input shares: a terrain-wide offset), and an RBF over
/// the inputs' last `dims` columns (a place on the tray, or the ground a
/// scoop sweeps, m), the look's RBF then seeing the other columns: two
/// scoops share that part because they lie close, whatever they look like.
#[derive(Clone, Copy, Debug, Default)]
pub struct ExtraTerms<'a> {
    pub offset: Option<&'a Tensor>,
    /// The place's RBF: lengthscale, outputscale and how many of the
    /// inputs' last columns it sees.
    pub place: Option<(&'a Tensor, &'a Tensor, i64)>,
}

impl ExtraTerms<'_> {
    /// The prior variance they add at any input.
    pub fn prior_variance(&self) -> Option<Tensor> {
        match (self.offset, self.place) {
            (Some(c), Some((_, sp, _))) => Some(c + sp),
            (Some(c), None) => Some(c.shallow_clone()),
            (None, Some((_, sp, _))) => Some(sp.shallow_clone()),
            (None, None) => None,
        }
    }
}

/// The look's RBF plus `extra`.
fn covariance(
    a: &Tensor,
    b: &Tensor,
    lengthscale: &Tensor,
    outputscale: &Tensor,
    extra: ExtraTerms,
) -> Tensor {
    let mut k = match extra.place {
        Some((rho, sp, dims)) => {
            let d = a.size()[1] - dims;
            rbf_kernel(
                &a.narrow(1, 0, d),
                &b.narrow(1, 0, d),
                lengthscale,
                outputscale,
            ) + rbf_kernel(&a.narrow(1, d, dims), &b.narrow(1, d, dims), rho, sp)
        }
        None => rbf_kernel(a, b, lengthscale, outputscale),
    };
    if let Some(c) = extra.offset {
        k = k + c;
    }
    k
}

/// A place term needs its columns besides at least one of the look's.
fn check_place(x: &Tensor, extra: ExtraTerms) -> Result<(), GpError> {
    if let Some((_, _, dims)) = extra.place {
        if dims < 1 || x.size().get(1).is_none_or(|&d| d < dims + 1) {
            return Err(GpError::Shape(format!(
                "a place term over {dims} columns needs inputs [n, look + {dims}], got {:?}",
                x.size()
            )));
        }
    }
    Ok(())
}

fn check_shapes(x: &Tensor, y: &Tensor, mean: &Tensor) -> Result<i64, GpError> {
    let xs = x.size();
    if xs.len() != 2 {
        return Err(GpError::Shape(format!("inputs must be [n, d], got {xs:?}")));
    }
    let n = xs[0];
    if y.size() != [n] || mean.size() != [n] {
        return Err(GpError::Shape(format!(
            "targets {:?} and prior mean {:?} must both be [{n}] to match inputs {xs:?}",
            y.size(),
            mean.size()
        )));
    }
    if n == 0 {
        return Err(GpError::Shape("no data points".into()));
    }
    Ok(n)
}

/// Negative log marginal likelihood of targets `y` [n] at inputs `x` [n, d]
/// under a GP with prior mean values `mean` [n], RBF kernel and Gaussian
/// noise variance `noise`:
/// `1/2 r^T K^-1 r + 1/2 log|K| + n/2 log 2 pi` with `r = y - mean`,
/// `K = k(x, x) + noise I` (k: RBF, plus the terms of `extra`).
/// The total over the n points (GPyTorch's ExactMarginalLogLikelihood
/// reports it divided by n). Differentiable in every argument.
pub fn negative_log_marginal_likelihood(
    x: &Tensor,
    y: &Tensor,
    mean: &Tensor,
    lengthscale: &Tensor,
    outputscale: &Tensor,
    noise: &Tensor,
    extra: ExtraTerms,
) -> Result<Tensor, GpError> {
    let n = check_shapes(x, y, mean)?;
    check_place(x, extra)?;
    let eye = Tensor::eye(n, (x.kind(), x.device()));
    let k = covariance(x, x, lengthscale, outputscale, extra) + eye * noise;
    let l = k
        .f_linalg_cholesky(false)
        .map_err(|e| GpError::NotPositiveDefinite(e.to_string()))?;
    let r = (y - mean).unsqueeze(-1);
    let alpha = r.cholesky_solve(&l, false);
    let data_fit = (r * &alpha).sum(None::<Kind>) * 0.5;
    let half_logdet = l.diagonal(0, 0, 1).log().sum(None::<Kind>);
    let constant = 0.5 * n as f64 * (2.0 * std::f64::consts::PI).ln();
    Ok(data_fit + half_logdet + constant)
}

/// Exact GP posterior at query inputs `xq` [m, d] given support inputs
/// `xs` [n, d] and support residuals `rs` [n] (targets minus the prior
/// mean): returns the posterior mean of the residual [m] and the latent
/// variance [m] (add `noise` for the variance of a new noisy observation).
/// `mean = k*^T (K + noise I)^-1 r`, `var = k(x*, x*) - k*^T (K + noise I)^-1 k*`,
/// through one Cholesky factorisation and a triangular solve.
pub fn posterior(
    xs: &Tensor,
    rs: &Tensor,
    xq: &Tensor,
    lengthscale: &Tensor,
    outputscale: &Tensor,
    noise: &Tensor,
    extra: ExtraTerms,
) -> Result<(Tensor, Tensor), GpError> {
    let n = check_shapes(xs, rs, rs)?;
    check_place(xs, extra)?;
    if xq.dim() != 2 || xq.size()[1] != xs.size()[1] {
        return Err(GpError::Shape(format!(
            "query {:?} must be [m, {}]",
            xq.size(),
            xs.size()[1]
        )));
    }
    let eye = Tensor::eye(n, (xs.kind(), xs.device()));
    let k = covariance(xs, xs, lengthscale, outputscale, extra) + eye * noise;
    let l = k
        .f_linalg_cholesky(false)
        .map_err(|e| GpError::NotPositiveDefinite(e.to_string()))?;
    let k_sq = covariance(xs, xq, lengthscale, outputscale, extra); // [n, m]
    let alpha = rs.unsqueeze(-1).cholesky_solve(&l, false); // [n, 1]
    let mean = k_sq.transpose(0, 1).matmul(&alpha).squeeze_dim(-1);
    let v = l.linalg_solve_triangular(&k_sq, false, true, false); // L^-1 k*, [n, m]
    let prior = match extra.prior_variance() {
        Some(e) => outputscale + e,
        None => outputscale.shallow_clone(),
    }
    .expand([xq.size()[0]], false);
    let var = (prior
        - v.square()
            .sum_dim_intlist([0i64].as_slice(), false, None::<Kind>))
    .clamp_min(0.0);
    Ok((mean, var))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn offset(c: &Tensor) -> ExtraTerms<'_> {
        ExtraTerms {
            offset: Some(c),
            place: None,
        }
    }

    #[test]
    fn a_place_term_links_close_inputs_whatever_they_look_like() {
        // Two support points that look alike (look columns equal) and a
        // query that looks nothing like them, 1 cm from the first and 29 cm
        // from the second: only the place term links the query to them,
        // the near one almost alone; its prior variance holds both terms.
        let rows = [[0.0f64, 0.10, 0.10], [0.0, 0.40, 0.10], [50.0, 0.11, 0.10]];
        let x = Tensor::from_slice(&rows.concat()).view([3, 3]);
        let (xs, xq) = (x.narrow(0, 0, 2), x.narrow(0, 2, 1));
        let (l, s, n) = (
            Tensor::from(1.0f64),
            Tensor::from(1.0f64),
            Tensor::from(0.1f64),
        );
        let (rho, sp) = (Tensor::from(0.05f64), Tensor::from(0.5f64));
        let place = ExtraTerms {
            offset: None,
            place: Some((&rho, &sp, 2)),
        };
        let near = Tensor::from_slice(&[-1.0f64, 0.0]);
        let far = Tensor::from_slice(&[0.0f64, -1.0]);
        let (m_near, var) = posterior(&xs, &near, &xq, &l, &s, &n, place).unwrap();
        let (m_far, _) = posterior(&xs, &far, &xq, &l, &s, &n, place).unwrap();
        // K = [[a, b], [b, a]]: the support points look alike, 30 cm apart.
        let place_k = |d: f64| 0.5 * (-0.5 * (d / 0.05f64).powi(2)).exp();
        let (a, b) = (1.0 + 0.5 + 0.1, 1.0 + place_k(0.30));
        let (k1, k2) = (place_k(0.01), place_k(0.29));
        let det = a * a - b * b;
        let got = |t: &Tensor| f64::try_from(t).unwrap();
        assert!((got(&m_near) - (-k1 * a + k2 * b) / det).abs() < 1e-12);
        assert!((got(&m_far) - (k1 * b - k2 * a) / det).abs() < 1e-12);
        assert!(got(&m_near) < -0.25, "the near residual carries over");
        let explained = (a * k1 * k1 - 2.0 * b * k1 * k2 + a * k2 * k2) / det;
        assert!((got(&var) - (1.5 - explained)).abs() < 1e-12);
        // The look alone ignores the place columns entirely only when asked
        // to: without the term they are part of the look.
        let (plain, _) = posterior(&xs, &near, &xq, &l, &s, &n, ExtraTerms::default()).unwrap();
        assert!(f64::try_from(plain).unwrap().abs() < 1e-12);
        // A place term on inputs without room for it is refused.
        let narrow = x.narrow(1, 0, 2);
        let err = negative_log_marginal_likelihood(
            &narrow,
            &near.narrow(0, 0, 2),
            &near.narrow(0, 0, 2),
            &l,
            &s,
            &n,
            place,
        );
        assert!(matches!(err, Err(GpError::Shape(_))));
    }

    #[test]
    fn a_constant_component_is_a_shift_every_input_shares() {
        // Far-apart support points (the RBF part ~0 between them): a
        // residual at one moves a far query by c / (c + s + noise) of it
        // with the offset, not at all without.
        let xs = Tensor::from_slice(&[0.0f64, 100.0]).view([2, 1]);
        let rs = Tensor::from_slice(&[-1.0f64, -1.0]);
        let xq = Tensor::from_slice(&[50.0f64]).view([1, 1]);
        let (l, s, n, c) = (
            Tensor::from(1.0f64),
            Tensor::from(1.0f64),
            Tensor::from(0.1f64),
            Tensor::from(2.0f64),
        );
        let (plain, _) = posterior(&xs, &rs, &xq, &l, &s, &n, ExtraTerms::default()).unwrap();
        let (shifted, var) = posterior(&xs, &rs, &xq, &l, &s, &n, offset(&c)).unwrap();
        assert!(f64::try_from(plain.abs()).unwrap() < 1e-12);
        // Two observations of the shift, each with variance s + noise on top.
        let expected = -2.0 * 2.0 / (2.0 * 2.0 + 1.1);
        assert!((f64::try_from(shifted).unwrap() - expected).abs() < 1e-9);
        let prior_left = 2.0 - 2.0 * 2.0 * 2.0 / (2.0 * 2.0 + 1.1);
        assert!((f64::try_from(var).unwrap() - (1.0 + prior_left)).abs() < 1e-9);
        let y = Tensor::from_slice(&[0.5f64, -0.5]);
        let zero = Tensor::zeros([2], (Kind::Double, tch::Device::Cpu));
        let with =
            negative_log_marginal_likelihood(&xs, &y, &zero, &l, &s, &n, offset(&c)).unwrap();
        let without =
            negative_log_marginal_likelihood(&xs, &y, &zero, &l, &s, &n, ExtraTerms::default())
                .unwrap();
        assert!(f64::try_from(with).unwrap() != f64::try_from(without).unwrap());
    }

    #[test]
    fn kernel_is_outputscale_on_the_diagonal_and_symmetric() {
        let x = Tensor::from_slice(&[0.0f64, 1.0, 2.0, -1.0, 0.5, 0.5]).view([3, 2]);
        let k = rbf_kernel(&x, &x, &Tensor::from(0.7f64), &Tensor::from(2.0f64));
        let diag: Vec<f64> = Vec::try_from(k.diagonal(0, 0, 1)).unwrap();
        assert!(diag.iter().all(|v| (v - 2.0).abs() < 1e-12));
        let asym = f64::try_from((&k - k.transpose(0, 1)).abs().max()).unwrap();
        assert!(asym < 1e-15);
    }

    #[test]
    fn softplus_of_zero_is_gpytorch_initial_value() {
        let v = f64::try_from(softplus_positive(&Tensor::from(0.0f64), 1e-4)).unwrap();
        assert!((v - (2f64.ln() + 1e-4)).abs() < 1e-12);
    }

    #[test]
    fn bad_shapes_and_singular_kernels_are_errors() {
        let x = Tensor::zeros([3, 2], (Kind::Double, tch::Device::Cpu));
        let y = Tensor::zeros([2], (Kind::Double, tch::Device::Cpu));
        let one = Tensor::from(1.0f64);
        let err =
            negative_log_marginal_likelihood(&x, &y, &y, &one, &one, &one, ExtraTerms::default())
                .unwrap_err();
        assert!(matches!(err, GpError::Shape(_)), "{err}");
        // Identical inputs and zero noise: K is rank one.
        let y = Tensor::zeros([3], (Kind::Double, tch::Device::Cpu));
        let err = negative_log_marginal_likelihood(
            &x,
            &y,
            &y,
            &one,
            &one,
            &Tensor::from(0.0f64),
            ExtraTerms::default(),
        )
        .unwrap_err();
        assert!(matches!(err, GpError::NotPositiveDefinite(_)), "{err}");
    }
}
