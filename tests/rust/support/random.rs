//! Random configurations for the tests and benchmarks.
#![allow(dead_code)]

use chaindyn::Model;
use rand::Rng;

/// A configuration drawn uniformly within the joint limits (±π for a joint without limits).
pub fn random_in_limits(model: &Model, r: &mut impl Rng) -> Vec<f64> {
    model
        .joints()
        .iter()
        .map(|j| {
            let lo = if j.lower.is_finite() { j.lower } else { -std::f64::consts::PI };
            let hi = if j.upper.is_finite() { j.upper } else { std::f64::consts::PI };
            r.random_range(lo..=hi)
        })
        .collect()
}
