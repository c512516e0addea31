//! Reports of the experiments.
