//! The number rules every part of the model shares (the URDF cut, its pre-scan, a model's
//! other poses, a restored state): the magnitude rule, the pose rule and the quoting of names
//! in messages. Uses nothing of the model but its errors, so that the model's type and its
//! constructors may take them from here.

use crate::model::{ModelError, NumberRule};
use crate::spatial::SE3;

/// The magnitude rule of URDF loading: every number chaindyn reads from a URDF (origins,
/// axes, masses, inertia entries, damping, friction, quaternion components) and every pose
/// translation, locked value and gravity component in [`super::ArmOptions`] is finite and at
/// most this in absolute value (SI units: 1e12 m, kg, kg m²).
pub const MAX_MAGNITUDE: f64 = 1e12;

/// `s` with its control characters (newlines, tabs, escapes, …) written as Rust escapes, so
/// that an error message quoting it stays on one line.
pub(crate) fn printable(s: &str) -> String {
    if !s.chars().any(char::is_control) {
        return s.to_string();
    }
    s.chars().map(|c| if c.is_control() { c.escape_default().collect() } else { c.to_string() }).collect()
}

pub(crate) fn out_of_range(element: &dyn Fn() -> String, what: &str, value: f64, rule: NumberRule) -> ModelError {
    ModelError::BadNumber { element: element(), what: what.to_string(), value, rule }
}

/// The magnitude rule: finite, and at most [`MAX_MAGNITUDE`] in absolute value.
pub(crate) fn bounded(element: &dyn Fn() -> String, what: &str, value: f64) -> Result<(), ModelError> {
    if !value.is_finite() {
        return Err(out_of_range(element, what, value, NumberRule::NotFinite));
    }
    if value.abs() > MAX_MAGNITUDE {
        return Err(out_of_range(element, what, value, NumberRule::TooLarge { limit: MAX_MAGNITUDE }));
    }
    Ok(())
}

pub(crate) fn bounded_all(element: &dyn Fn() -> String, what: &str, values: &[f64]) -> Result<(), ModelError> {
    for (k, &v) in values.iter().enumerate() {
        bounded(element, &format!("{what}[{k}]"), v)?;
    }
    Ok(())
}

/// `base_pose` and `tool_pose` are rigid transforms whose translations pass the magnitude rule.
pub(crate) fn check_pose(what: &'static str, pose: &SE3) -> Result<(), ModelError> {
    SE3::from_homogeneous(&pose.to_homogeneous()).map_err(|source| ModelError::BadPose { what, source })?;
    bounded_all(&|| format!("ArmOptions {what}"), "translation", pose.translation.as_slice())
}
