//! The names front ends (the Python bindings, scenario files) use for the core's enums.
//!
//! Each named enum has `name()`, `from_name()`, `parse()` (a [`UnknownName`] error listing the
//! accepted names) and `NAMES`, the accepted names in the order error messages list them. The
//! names and the wording of the list live here and nowhere else.

use std::fmt::Write as _;

/// A name that is not one of an enum's [names](self).
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{}", self.message('"'))]
pub struct UnknownName {
    /// The accepted names.
    pub expected: &'static [&'static str],
    /// The name given.
    pub got: String,
}

impl UnknownName {
    /// `got` was not one of `expected`.
    pub fn new(expected: &'static [&'static str], got: &str) -> Self {
        Self { expected, got: got.to_owned() }
    }

    /// `expected "a", "b" or "c", got "x"`, with `quote` around each name (`'"'` for scenario
    /// files, `'\''` for Python).
    pub fn message(&self, quote: char) -> String {
        format!("expected {}, got {quote}{}{quote}", list(self.expected, quote), self.got)
    }
}

/// `"a", "b" or "c"`, with `quote` around each name.
pub fn list(names: &[&str], quote: char) -> String {
    let mut out = String::new();
    for (i, n) in names.iter().enumerate() {
        let sep = match i {
            0 => "",
            i if i + 1 == names.len() => " or ",
            _ => ", ",
        };
        let _ = write!(out, "{sep}{quote}{n}{quote}");
    }
    out
}

/// `name()`, `from_name()`, `parse()` and `NAMES` for a field-less enum, from its table of
/// `Variant => "name"` pairs (in the order error messages list them).
macro_rules! named {
    ($ty:ty { $($variant:ident => $name:literal),+ $(,)? }) => {
        impl $ty {
            /// The names front ends use, in the order error messages list them.
            pub const NAMES: &'static [&'static str] = &[$($name),+];

            /// The name front ends use for this value.
            pub fn name(self) -> &'static str {
                match self {
                    $(Self::$variant => $name),+
                }
            }

            /// The value of that [`name`](Self::name).
            pub fn from_name(name: &str) -> Option<Self> {
                match name {
                    $($name => Some(Self::$variant),)+
                    _ => None,
                }
            }

            /// [`from_name`](Self::from_name), or an error listing [`NAMES`](Self::NAMES).
            pub fn parse(name: &str) -> Result<Self, $crate::names::UnknownName> {
                Self::from_name(name).ok_or_else(|| $crate::names::UnknownName::new(Self::NAMES, name))
            }
        }
    };
}
pub(crate) use named;

/// `name()` and `NAMES` for an enum whose variants carry data (a front end builds the value
/// itself, from the name and the data), from its table of `pattern => "name"` pairs.
macro_rules! kinds {
    ($ty:ty { $($pat:pat => $name:literal),+ $(,)? }) => {
        impl $ty {
            /// The names of the kinds, in the order error messages list them.
            pub const NAMES: &'static [&'static str] = &[$($name),+];

            /// The name front ends use for this value's kind.
            pub fn name(&self) -> &'static str {
                match self {
                    $($pat => $name),+
                }
            }
        }
    };
}
pub(crate) use kinds;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lists_read_as_english() {
        assert_eq!(list(&["a"], '"'), "\"a\"");
        assert_eq!(list(&["a", "b"], '\''), "'a' or 'b'");
        assert_eq!(list(&["a", "b", "c"], '"'), "\"a\", \"b\" or \"c\"");
        let e = UnknownName::new(&["rk4", "euler"], "rk5");
        assert_eq!(e.to_string(), "expected \"rk4\" or \"euler\", got \"rk5\"");
        assert_eq!(e.message('\''), "expected 'rk4' or 'euler', got 'rk5'");
    }
}
