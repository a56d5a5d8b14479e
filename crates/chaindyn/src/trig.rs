// The argument reduction and the two kernels below are a translation of FreeBSD msun's
// `e_rem_pio2.c` (optimized by Bruce D. Evans), `k_sin.c` and `k_cos.c`, which carry this
// notice:
//
// ====================================================
// Copyright (C) 1993 by Sun Microsystems, Inc. All rights reserved.
//
// Developed at SunSoft, a Sun Microsystems, Inc. business.
// Permission to use, copy, modify, and distribute this
// software is freely granted, provided that this notice
// is preserved.
// ====================================================

//! `sin` and `cos` of one angle together, inline, for joint angles.
//!
//! Forward kinematics needs `(sin qᵢ, cos qᵢ)` of every joint on every call; the C library's
//! `sincos` is a call through the PLT with a general argument reduction (≈ 110 instructions per
//! angle, 14 % of a Panda CRBA). Joint angles are small, so the classic scheme of Sun's fdlibm
//! as kept in FreeBSD's msun (`e_rem_pio2.c`, `k_sin.c`, `k_cos.c`) is used: reduce by the
//! nearest multiple `k π/2` with π/2 split into 33-bit pieces (Cody–Waite), then evaluate the
//! minimax polynomials on `[−π/4, π/4]` for the reduced argument and its tail. The polynomial
//! coefficients are msun's. Error: below one ulp, like the C library; `|x| ≥ 2¹⁹ π/2` and
//! non-finite inputs go to the standard library.
//!
//! Why not the `libm` crate (a port of the same code, called out of line): measured with
//! `scripts/callgrind.sh` (instructions per call) on 2026-12-16, against this file
//! in the same run, `libm::sincos` costs +2.3 % on one RK4 step of the default two-Panda task,
//! +2.6 % on the controller, +2.7 % on the constrained forward dynamics, +0.1 % on the Panda
//! CRBA and +5.9 % on the Panda RNEA; with thin LTO in the release profile +2.0 %, +1.7 %,
//! +2.6 %, −0.02 % and +5.7 %. Thin LTO with this file gains at most 0.7 % (−0.2 %, −0.7 %,
//! −0.1 %, −0.1 %, −0.2 %), so the profile stays without it.

// The constants are written as msun publishes them (more digits than a double keeps; each
// literal rounds to the intended double).
#![allow(clippy::excessive_precision)]

/// 2/π (msun's `invpio2`, the same double).
const INV_PIO2: f64 = std::f64::consts::FRAC_2_PI;
/// π/2 = PIO2_1 + PIO2_1T; PIO2_1T = PIO2_2 + PIO2_2T; PIO2_2T = PIO2_3 + PIO2_3T (33 bits each).
const PIO2_1: f64 = 1.57079632673412561417e+00;
const PIO2_1T: f64 = 6.07710050650619224932e-11;
const PIO2_2: f64 = 6.07710050630396597660e-11;
const PIO2_2T: f64 = 2.02226624879595063154e-21;
const PIO2_3: f64 = 2.02226624871116645580e-21;
const PIO2_3T: f64 = 8.47842766036889956997e-32;

const S1: f64 = -1.66666666666666324348e-01;
const S2: f64 = 8.33333333332248946124e-03;
const S3: f64 = -1.98412698298579493134e-04;
const S4: f64 = 2.75573137070700676789e-06;
const S5: f64 = -2.50507602534068634195e-08;
const S6: f64 = 1.58969099521155010221e-10;

const C1: f64 = 4.16666666666666019037e-02;
const C2: f64 = -1.38888888888741095749e-03;
const C3: f64 = 2.48015872894767294178e-05;
const C4: f64 = -2.75573143513906633035e-07;
const C5: f64 = 2.08757232129817482790e-09;
const C6: f64 = -1.13596475577881948265e-11;

/// 1.5 · 2⁵²: adding and subtracting it rounds a number below 2⁵¹ to the nearest integer.
const ROUND: f64 = 6755399441055744.0;

/// sin(x + y) for |x| ≤ π/4 and a tail |y| ≤ ulp(x)/2.
#[inline(always)]
fn kernel_sin(x: f64, y: f64) -> f64 {
    let z = x * x;
    let v = z * x;
    let r = S2 + z * (S3 + z * (S4 + z * (S5 + z * S6)));
    x - ((z * (0.5 * y - v * r) - y) - v * S1)
}

/// cos(x + y) for |x| ≤ π/4 and a tail |y| ≤ ulp(x)/2.
#[inline(always)]
fn kernel_cos(x: f64, y: f64) -> f64 {
    let z = x * x;
    let w = z * z;
    let r = z * (C1 + z * (C2 + z * C3)) + w * w * (C4 + z * (C5 + z * C6));
    let hz = 0.5 * z;
    let w = 1.0 - hz;
    w + (((1.0 - w) - hz) + (z * r - x * y))
}

/// Biased exponent of `x`.
#[inline(always)]
fn exponent(x: f64) -> i64 {
    ((x.to_bits() >> 52) & 0x7ff) as i64
}

/// `(sin x, cos x)`, within one ulp of the exact values (see the module notes).
#[inline]
pub fn sin_cos(x: f64) -> (f64, f64) {
    let ax = x.abs();
    if ax <= std::f64::consts::FRAC_PI_4 {
        return (kernel_sin(x, 0.0), kernel_cos(x, 0.0));
    }
    #[allow(clippy::neg_cmp_op_on_partial_ord)] // NaN must take this branch too
    if !(ax < 823_549.6) {
        // |x| ≥ 2¹⁹ π/2, or NaN/∞: the general reduction.
        return x.sin_cos();
    }
    // x = k π/2 + (y0 + y1), |y0 + y1| ≤ π/4 (up to rounding), k small enough for three pieces.
    let k = (x * INV_PIO2 + ROUND) - ROUND;
    let mut r = x - k * PIO2_1;
    let mut w = k * PIO2_1T;
    let mut y0 = r - w;
    let e = exponent(x);
    if e - exponent(y0) > 16 {
        // Cancellation: a second 33 bits of π/2.
        let t = r;
        w = k * PIO2_2;
        r = t - w;
        w = k * PIO2_2T - ((t - r) - w);
        y0 = r - w;
        if e - exponent(y0) > 49 {
            // And a third.
            let t = r;
            w = k * PIO2_3;
            r = t - w;
            w = k * PIO2_3T - ((t - r) - w);
            y0 = r - w;
        }
    }
    let y1 = (r - y0) - w;
    let (s, c) = (kernel_sin(y0, y1), kernel_cos(y0, y1));
    match (k as i64) & 3 {
        0 => (s, c),
        1 => (c, -s),
        2 => (-s, -c),
        _ => (-c, s),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// |a − b| in units of ε · max(|a|, |b|) (ε = 2⁻⁵²: one ulp at the bottom of a binade).
    fn ulps(a: f64, b: f64) -> f64 {
        if a == b {
            return 0.0;
        }
        (a - b).abs() / (f64::EPSILON * a.abs().max(b.abs()).max(f64::MIN_POSITIVE))
    }

    fn check(x: f64) {
        let (s, c) = sin_cos(x);
        let (s0, c0) = x.sin_cos();
        // Relative to the value itself, also next to the zeros of sin and cos: both reduce
        // the argument exactly enough that the tiny results keep their relative accuracy.
        assert!(ulps(s, s0) <= 1.0, "sin({x:e}) = {s:e}, libm {s0:e}");
        assert!(ulps(c, c0) <= 1.0, "cos({x:e}) = {c:e}, libm {c0:e}");
    }

    #[test]
    fn agrees_with_libm_to_one_epsilon_relative() {
        // A fixed linear congruential sequence over several ranges, both signs.
        let mut state: u64 = 0x9E37_79B9_7F4A_7C15;
        for &scale in &[1e-9, 1e-3, 0.5, 1.0, 3.2, 10.0, 100.0, 1e4, 8e5] {
            for _ in 0..20_000 {
                state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                let u = (state >> 11) as f64 / (1u64 << 53) as f64;
                check(scale * (2.0 * u - 1.0));
            }
        }
    }

    #[test]
    fn near_multiples_of_half_pi_and_edges() {
        for k in -2000i64..=2000 {
            let x = k as f64 * std::f64::consts::FRAC_PI_2;
            // x and its two neighbours on either side (x ≠ 0 for k ≠ 0: same-sign steps).
            if k == 0 {
                continue;
            }
            for d in -2i64..=2 {
                check(f64::from_bits((x.to_bits() as i64 + d) as u64));
            }
        }
        for x in [0.0, -0.0, std::f64::consts::FRAC_PI_4, -std::f64::consts::FRAC_PI_4, 823_549.5, 823_549.7, 1e300] {
            check(x);
        }
        assert!(sin_cos(f64::NAN).0.is_nan() && sin_cos(f64::INFINITY).1.is_nan());
        assert_eq!(sin_cos(-0.0).0.to_bits(), (-0.0f64).to_bits());
    }
}
