//! The CPU instruction sets libtorch's kernels may use, capped at AVX2 so
//! that a seed trains the same checkpoint on every x86-64 CPU with AVX2.
//!
//! libtorch picks its kernels for the CPU it finds, and kernels for wider
//! vectors sum in another order. Measured on an AMD EPYC with AVX-512: the
//! same `scoop train` wrote other weights than with oneDNN (the
//! convolutions) capped at AVX2, and every method's simulated-deployment
//! average moved by up to 1.2 attempts (reports/eval/retrained_avx512/),
//! more than the paper's comparisons differ by. Capped, the SL and kCMD
//! checkpoints were the same with ATen's and MKL's kernels capped too or
//! not, and SL's deployment was, to the digit, that of checkpoints trained
//! on an AVX2 machine.
//!
//! On a second AMD EPYC with AVX-512 (2026-12-25), SL's and kCMD's
//! checkpoints retrained as the reports trained them gave the committed
//! deployment trial for trial. MKL's CPU-dependent paths are reached
//! (`MKL_CBWR=COMPATIBLE` changes every tensor of a kCMD checkpoint), but
//! no pair of CPUs measured so far has differed through them.
//!
//! Each library reads its variable the first time it dispatches a kernel,
//! so [`cap_instruction_sets`] must run before anything touches a tensor.
//! A variable the user set is kept (`ONEDNN_MAX_CPU_ISA=ALL` lifts the
//! cap). Both are ceilings: a CPU without AVX2 uses what it has, and GPUs
//! are not affected. (ATen's `ATEN_CPU_CAPABILITY` is left alone: it is a
//! choice, not a ceiling, and would select AVX2 kernels on a CPU without.)

/// (variable, value): oneDNN's convolutions, the one the measured
/// checkpoints depend on, and MKL's BLAS and LAPACK (the GP's products and
/// Cholesky factors), a ceiling as well.
pub const INSTRUCTION_SET_CAPS: [(&str, &str); 2] = [
    ("ONEDNN_MAX_CPU_ISA", "AVX2"),
    ("MKL_ENABLE_INSTRUCTIONS", "AVX2"),
];

/// The caps of [`INSTRUCTION_SET_CAPS`] that `is_set` says the
/// environment lacks.
pub fn missing_caps(is_set: impl Fn(&str) -> bool) -> Vec<(&'static str, &'static str)> {
    INSTRUCTION_SET_CAPS
        .into_iter()
        .filter(|(name, _)| !is_set(name))
        .collect()
}

/// Sets every cap the environment does not set already; returns the
/// variables it set. Call first thing in `main`, before any thread starts
/// (it writes the process environment).
pub fn cap_instruction_sets() -> Vec<&'static str> {
    let missing = missing_caps(|name| std::env::var_os(name).is_some());
    for (name, value) in &missing {
        std::env::set_var(name, value);
    }
    missing.into_iter().map(|(name, _)| name).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_the_caps_the_environment_lacks_are_set() {
        assert_eq!(missing_caps(|_| false), INSTRUCTION_SET_CAPS.to_vec());
        assert_eq!(
            missing_caps(|name| name == "ONEDNN_MAX_CPU_ISA"),
            [("MKL_ENABLE_INSTRUCTIONS", "AVX2")]
        );
        assert!(missing_caps(|_| true).is_empty());
    }
}
