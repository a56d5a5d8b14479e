//! How the error messages print a number.

/// A number as the error messages print it: as `{}` does (the shortest text that reads back as
/// the same number) for magnitudes in [1e-5, 1e16) and for zero, infinities and NaN; in
/// exponent form (`1e-300`, `2.5e20`) outside, where `{}` would write hundreds of digits. The
/// CLI's scenario messages print their numbers through it too.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Num(pub f64);

impl std::fmt::Display for Num {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let a = self.0.abs();
        if a == 0.0 || !a.is_finite() || (1e-5..1e16).contains(&a) {
            write!(f, "{}", self.0)
        } else {
            write!(f, "{:e}", self.0)
        }
    }
}
