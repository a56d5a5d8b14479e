//! Sweep files (TOML), read strictly: a base scenario, fixed overrides, axes of values, the
//! way they combine, the seed of the random draws and which logs to keep. Turned into a
//! [`SweepPlan`](super::SweepPlan) by [`parse`].

use crate::scenario::{bounded, toml_message};
use serde::Deserialize;
use std::fmt;

/// The most variants a sweep may have.
pub use crate::limits::MAX_VARIANTS;

/// The largest sweep file (bytes). A sweep file is a few hundred bytes; large sweeps come from
/// `linspace` and distribution axes, not from long lists. Parsing TOML takes up to about 80
/// bytes of memory per byte of text (a file of one-digit values), so this bound keeps a sweep
/// file's parse below about 85 MB (measured: 82 MB for 1 MiB of values).
pub const MAX_SWEEP_BYTES: usize = 1 << 20;

/// The most values written out in a sweep file's `values` lists, all axes together.
pub const MAX_VALUES: usize = 100_000;

/// The most segments of a dotted key (`arm[1].base_pose.xyz[0]` has five); a scenario nests
/// a few levels deep.
pub const MAX_KEY_SEGMENTS: usize = 32;

/// The longest dotted key (bytes).
pub const MAX_KEY_BYTES: usize = 256;

/// The document as written.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SweepFile {
    /// A scenario path (relative to the sweep file) or an inline scenario table.
    base: toml::Value,
    #[serde(default)]
    mode: Option<String>,
    #[serde(default)]
    seed: Option<i64>,
    #[serde(default)]
    keep_logs: Option<String>,
    /// Overrides applied to every variant: dotted key → value.
    #[serde(default)]
    set: Option<toml::Table>,
    #[serde(default)]
    axis: Vec<AxisFile>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct AxisFile {
    key: String,
    #[serde(default)]
    values: Option<Vec<toml::Value>>,
    #[serde(default)]
    linspace: Option<Vec<toml::Value>>,
    #[serde(default)]
    uniform: Option<[f64; 2]>,
    #[serde(default)]
    normal: Option<[f64; 2]>,
    #[serde(default)]
    count: Option<i64>,
}

/// How the axes combine into variants.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    /// The cartesian product of the axes, the first axis varying slowest.
    Grid,
    /// The axes zipped: variant `i` takes the `i`-th value of every axis (all of one length);
    /// the usual use is distribution axes of one `count`, a Monte Carlo study.
    Random,
}

/// Which per-run logs are kept under `DIR/runs/`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum KeepLogs {
    /// None (the runs write no log: fastest).
    None,
    /// Those of the runs whose status is not `ok`.
    Failed,
    /// Every run's.
    All,
}

impl KeepLogs {
    /// `"none"`, `"failed"`, `"all"`.
    pub fn name(self) -> &'static str {
        match self {
            KeepLogs::None => "none",
            KeepLogs::Failed => "failed",
            KeepLogs::All => "all",
        }
    }
}

/// One segment of a dotted key: a table key or an array index.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Segment {
    /// `name`
    Key(String),
    /// `[i]`
    Index(usize),
}

/// A dotted path into a scenario: `object.mass`, `arm[1].base_pose.xyz[0]`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct KeyPath {
    /// The key as written.
    pub text: String,
    /// Its segments.
    pub segments: Vec<Segment>,
}

impl KeyPath {
    /// Parse `a.b[1].c`: bare keys (letters, digits, `_`, `-`) separated by `.`, each followed
    /// by any number of `[index]`.
    pub fn parse(text: &str) -> Result<KeyPath, String> {
        if text.len() > MAX_KEY_BYTES {
            let head: String = text.chars().take(40).collect();
            return Err(format!("\"{}…\": a key of {} bytes, expected at most {MAX_KEY_BYTES}", head.escape_debug(), text.len()));
        }
        let bad = |why: &str| format!("\"{}\": {why} (expected a dotted path such as `object.mass` or `arm[1].base_pose.xyz[0]`)", text.escape_debug());
        if text.is_empty() {
            return Err(bad("an empty key"));
        }
        let mut segments = Vec::new();
        for part in text.split('.') {
            let (name, mut rest) = match part.find('[') {
                Some(i) => (&part[..i], &part[i..]),
                None => (part, ""),
            };
            if name.is_empty() || !name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-') {
                return Err(bad(&format!("`{}` is not a bare key", part.escape_debug())));
            }
            segments.push(Segment::Key(name.to_string()));
            while !rest.is_empty() {
                let close = rest.find(']').filter(|_| rest.starts_with('[')).ok_or_else(|| bad(&format!("`{}`: unbalanced brackets", part.escape_debug())))?;
                let digits = &rest[1..close];
                if digits.is_empty() || !digits.chars().all(|c| c.is_ascii_digit()) || digits.len() > 9 {
                    return Err(bad(&format!("`[{}]` is not an array index", digits.escape_debug())));
                }
                segments.push(Segment::Index(digits.parse().map_err(|_| bad("a bad index"))?));
                rest = &rest[close + 1..];
            }
            if segments.len() > MAX_KEY_SEGMENTS {
                return Err(bad(&format!("more than {MAX_KEY_SEGMENTS} segments")));
            }
        }
        Ok(KeyPath { text: text.to_string(), segments })
    }

    /// Set the value at this path in `root`: missing tables on the way are created (the
    /// scenario loader then refuses a key its schema does not have); arrays must hold the
    /// index; a path through a number, a string or a boolean is refused.
    pub fn set(&self, root: &mut toml::Table, value: toml::Value) -> Result<(), String> {
        let key = &self.text;
        let Some((Segment::Key(first), rest)) = self.segments.split_first() else {
            return Err(format!("{key}: a key starts with a name"));
        };
        let mut here: &mut toml::Value = root.entry(first.clone()).or_insert_with(|| if rest.is_empty() { value.clone() } else { empty_for(&rest[0]) });
        let mut walked = first.clone();
        for seg in rest {
            here = match seg {
                Segment::Key(k) => match here {
                    toml::Value::Table(t) => t.entry(k.clone()).or_insert_with(|| toml::Value::Table(toml::Table::new())),
                    other => return Err(format!("{key}: `{walked}` is {}, not a table", kind(other))),
                },
                Segment::Index(i) => match here {
                    toml::Value::Array(a) => {
                        let n = a.len();
                        a.get_mut(*i).ok_or_else(|| format!("{key}: `{walked}` has {n} element{}, no index {i}", if n == 1 { "" } else { "s" }))?
                    }
                    other => return Err(format!("{key}: `{walked}` is {}, not an array", kind(other))),
                },
            };
            walked = match seg {
                Segment::Key(k) => format!("{walked}.{k}"),
                Segment::Index(i) => format!("{walked}[{i}]"),
            };
        }
        *here = value;
        Ok(())
    }
}

fn empty_for(next: &Segment) -> toml::Value {
    match next {
        Segment::Key(_) => toml::Value::Table(toml::Table::new()),
        // An index into a missing key: nothing to index (refused on the way).
        Segment::Index(_) => toml::Value::Array(Vec::new()),
    }
}

fn kind(v: &toml::Value) -> &'static str {
    match v {
        toml::Value::String(_) => "a string",
        toml::Value::Integer(_) | toml::Value::Float(_) => "a number",
        toml::Value::Boolean(_) => "a boolean",
        toml::Value::Datetime(_) => "a date",
        toml::Value::Array(_) => "an array",
        toml::Value::Table(_) => "a table",
    }
}

/// One value of an axis.
#[derive(Clone, Debug, PartialEq)]
pub enum Value {
    /// A number written as a float (or computed: linspace, draws).
    Float(f64),
    /// A number written as an integer (set as an integer in the scenario).
    Int(i64),
    /// A string (`simulation.integrator`, `reference.pose.kind`, …).
    Str(String),
    /// A boolean (`simulation.torque_limits`).
    Bool(bool),
}

impl Value {
    /// The TOML value set into the scenario.
    pub fn toml(&self) -> toml::Value {
        match self {
            Value::Float(x) => toml::Value::Float(*x),
            Value::Int(i) => toml::Value::Integer(*i),
            Value::Str(s) => toml::Value::String(s.clone()),
            Value::Bool(b) => toml::Value::Boolean(*b),
        }
    }
}

impl fmt::Display for Value {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Value::Float(x) => write!(f, "{x}"),
            Value::Int(i) => write!(f, "{i}"),
            Value::Str(s) => write!(f, "\"{}\"", s.escape_debug()),
            Value::Bool(b) => write!(f, "{b}"),
        }
    }
}

/// The column type of an axis.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AxisKind {
    /// Numbers: a float64 column.
    Number,
    /// Strings: a UTF-8 column.
    Str,
    /// Booleans: a boolean column.
    Bool,
}

/// An axis: its key and its values in order.
#[derive(Clone, Debug)]
pub struct Axis {
    /// Where its values go.
    pub key: KeyPath,
    /// Its values (grid: enumerated; random: the `i`-th goes to variant `i`).
    pub values: Vec<Value>,
    /// Their column type.
    pub kind: AxisKind,
}

/// A parsed sweep file (the base not yet read).
#[derive(Debug)]
pub struct Spec {
    /// A scenario path relative to the sweep file, or the inline scenario.
    pub base: Base,
    /// How the axes combine.
    pub mode: Mode,
    /// The seed of the random draws.
    pub seed: Option<u64>,
    /// Which logs to keep.
    pub keep_logs: KeepLogs,
    /// Overrides of every variant, in the file's order.
    pub set: Vec<(KeyPath, toml::Value)>,
    /// The axes.
    pub axes: Vec<Axis>,
    /// The number of variants.
    pub len: usize,
}

/// Where the base scenario is.
#[derive(Debug)]
pub enum Base {
    /// A file, relative to the sweep file's folder.
    File(String),
    /// An inline `[base]` table.
    Inline(toml::Table),
}

/// SplitMix64 (Steele, Lea and Flood, "Fast splittable pseudorandom number generators"): a
/// 64-bit generator with a fixed, documented output for every seed, so that a sweep's draws
/// are the same on every machine.
#[derive(Clone, Debug)]
pub struct SplitMix64(pub u64);

impl SplitMix64 {
    /// The next 64 bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// A uniform number in [0, 1): the top 53 bits.
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
    /// A standard normal number (Box–Muller, the cosine branch; two uniforms per draw).
    pub fn normal(&mut self) -> f64 {
        let u1 = 1.0 - self.uniform(); // (0, 1]
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

/// The generator of axis `axis` of a sweep seeded `seed`: one stream per axis, so that an
/// axis's draws do not depend on the other axes.
pub fn axis_rng(seed: u64, axis: usize) -> SplitMix64 {
    let mut g = SplitMix64(seed ^ (axis as u64).wrapping_mul(0xD1B5_4A32_D192_ED03));
    // Decorrelate nearby seeds.
    g.next_u64();
    g
}

fn number(v: &toml::Value, what: &str) -> Result<f64, String> {
    match v {
        toml::Value::Float(x) => bounded(*x, what),
        toml::Value::Integer(i) => bounded(*i as f64, what),
        other => Err(format!("{what}: expected a number, got {}", kind(other))),
    }
}

fn count(c: Option<i64>, what: &str) -> Result<usize, String> {
    match c {
        None => Err(format!("{what}.count: missing: a distribution axis needs the number of draws")),
        Some(n) if n < 1 || n as u64 > MAX_VARIANTS as u64 => Err(format!("{what}.count: expected a number of draws within [1, {MAX_VARIANTS}], got {n}")),
        Some(n) => Ok(n as usize),
    }
}

fn axis(a: &AxisFile, index: usize, seed: Option<u64>) -> Result<Axis, String> {
    let what = format!("axis[{index}]");
    let key = KeyPath::parse(&a.key).map_err(|e| format!("{what}.key: {e}"))?;
    let given = [a.values.is_some(), a.linspace.is_some(), a.uniform.is_some(), a.normal.is_some()].iter().filter(|x| **x).count();
    if given != 1 {
        return Err(format!("{what} (`{}`): expected exactly one of `values`, `linspace`, `uniform` or `normal`, got {given}", key.text));
    }
    if a.count.is_some() && (a.values.is_some() || a.linspace.is_some()) {
        return Err(format!("{what}.count: only a distribution axis (`uniform`, `normal`) takes a count"));
    }
    let draws = |f: &dyn Fn(&mut SplitMix64) -> f64| -> Result<Vec<Value>, String> {
        let n = count(a.count, &what)?;
        let seed = seed.ok_or_else(|| format!("seed: missing: {what} (`{}`) draws random values; give the seed of the draws", key.text))?;
        let mut g = axis_rng(seed, index);
        Ok((0..n).map(|_| Value::Float(f(&mut g))).collect())
    };
    let values = if let Some(vals) = &a.values {
        if vals.is_empty() {
            return Err(format!("{what}.values: empty"));
        }
        let mut out = Vec::with_capacity(vals.len());
        for (k, v) in vals.iter().enumerate() {
            let w = format!("{what}.values[{k}]");
            out.push(match v {
                toml::Value::Float(x) => Value::Float(bounded(*x, &w)?),
                toml::Value::Integer(i) => {
                    bounded(*i as f64, &w)?;
                    Value::Int(*i)
                }
                toml::Value::String(s) => Value::Str(s.clone()),
                toml::Value::Boolean(b) => Value::Bool(*b),
                other => return Err(format!("{w}: expected a number, a string or a boolean, got {}", kind(other))),
            });
        }
        out
    } else if let Some(l) = &a.linspace {
        let w = format!("{what}.linspace");
        if l.len() != 3 {
            return Err(format!("{w}: expected [first, last, count], got {} values", l.len()));
        }
        let (lo, hi) = (number(&l[0], &format!("{w}[0]"))?, number(&l[1], &format!("{w}[1]"))?);
        let n = match &l[2] {
            toml::Value::Integer(n) if *n >= 1 && (*n as u64) <= MAX_VARIANTS as u64 => *n as usize,
            other => return Err(format!("{w}[2]: expected a count of values within [1, {MAX_VARIANTS}] (an integer), got {other}")),
        };
        (0..n).map(|k| Value::Float(if n == 1 { lo } else if k + 1 == n { hi } else { lo + (hi - lo) * k as f64 / (n - 1) as f64 })).collect()
    } else if let Some([lo, hi]) = a.uniform {
        let w = format!("{what}.uniform");
        bounded(lo, &format!("{w}[0]"))?;
        bounded(hi, &format!("{w}[1]"))?;
        if lo > hi {
            return Err(format!("{w}: expected [low, high] with low ≤ high, got [{lo}, {hi}]"));
        }
        draws(&|g| lo + (hi - lo) * g.uniform())?
    } else if let Some([mean, std]) = a.normal {
        let w = format!("{what}.normal");
        bounded(mean, &format!("{w}[0]"))?;
        if bounded(std, &format!("{w}[1]"))? < 0.0 {
            return Err(format!("{w}[1]: expected a non-negative standard deviation, got {std}"));
        }
        draws(&|g| mean + std * g.normal())?
    } else {
        // invariant: the axis was checked above to give exactly one of the four.
        unreachable!("one of the four is given")
    };
    let kind_of = |v: &Value| match v {
        Value::Float(_) | Value::Int(_) => AxisKind::Number,
        Value::Str(_) => AxisKind::Str,
        Value::Bool(_) => AxisKind::Bool,
    };
    let kind = kind_of(&values[0]);
    if let Some(k) = values.iter().position(|v| kind_of(v) != kind) {
        return Err(format!("{what}.values[{k}]: {} is not of the type of values[0] ({})", values[k], values[0]));
    }
    Ok(Axis { key, values, kind })
}

/// Parse a sweep file's text; `file` names it in errors.
pub fn parse(text: &str) -> Result<Spec, String> {
    if text.len() > MAX_SWEEP_BYTES {
        return Err(format!("{} bytes, more than a sweep file's {MAX_SWEEP_BYTES} (long lists of values belong in `linspace` or distribution axes)", text.len()));
    }
    // The TOML parser bounds nesting itself (tables, arrays and dotted keys 80 levels deep:
    // a "recursion limit" error), so no document can exhaust the stack.
    let f: SweepFile = toml::from_str(text).map_err(|e| toml_message(text, &e))?;
    let written: usize = f.axis.iter().map(|a| a.values.as_ref().map_or(0, Vec::len)).sum();
    if written > MAX_VALUES {
        return Err(format!("axis: {written} values written out in `values` lists, more than {MAX_VALUES} (use `linspace` or a distribution axis)"));
    }
    let base = match f.base {
        toml::Value::String(s) if !s.is_empty() => Base::File(s),
        toml::Value::Table(t) => Base::Inline(t),
        other => return Err(format!("base: expected a scenario file (a path relative to the sweep file) or a [base] table, got {}", kind(&other))),
    };
    let mode = match f.mode.as_deref().unwrap_or("grid") {
        "grid" => Mode::Grid,
        "random" => Mode::Random,
        m => return Err(format!("mode: unknown mode \"{}\", expected \"grid\" or \"random\"", m.escape_debug())),
    };
    let keep_logs = match f.keep_logs.as_deref().unwrap_or("none") {
        "none" => KeepLogs::None,
        "failed" => KeepLogs::Failed,
        "all" => KeepLogs::All,
        k => return Err(format!("keep_logs: unknown value \"{}\", expected \"none\", \"failed\" or \"all\"", k.escape_debug())),
    };
    let seed = match f.seed {
        Some(s) if s < 0 => return Err(format!("seed: expected a non-negative integer, got {s}")),
        s => s.map(|s| s as u64),
    };
    let mut set = Vec::new();
    for (k, v) in f.set.unwrap_or_default() {
        let key = KeyPath::parse(&k).map_err(|e| format!("set: {e}"))?;
        set.push((key, v));
    }
    // The axes' values are held in memory (32 bytes each): at most MAX_VARIANTS in all.
    let declared: u64 = f.axis.iter().map(declared_len).sum();
    if declared > MAX_VARIANTS as u64 {
        return Err(format!("axis: {declared} axis values in all, more than {MAX_VARIANTS}"));
    }
    let axes = f.axis.iter().enumerate().map(|(i, a)| axis(a, i, seed)).collect::<Result<Vec<_>, _>>()?;
    for (i, a) in axes.iter().enumerate() {
        if let Some(j) = axes[..i].iter().position(|b| overlaps(&a.key, &b.key)) {
            return Err(format!("axis[{i}].key: `{}` overlaps axis[{j}] (`{}`)", a.key.text, axes[j].key.text));
        }
        if let Some((k, _)) = set.iter().find(|(k, _)| overlaps(&a.key, k)) {
            return Err(format!("axis[{i}].key: `{}` overlaps `set` key `{}`", a.key.text, k.text));
        }
        if super::table::is_result_column(&a.key.text) {
            return Err(format!("axis[{i}].key: `{}` is the name of a column of the results", a.key.text));
        }
    }
    let len = match mode {
        Mode::Grid => axes.iter().try_fold(1usize, |n, a| n.checked_mul(a.values.len()).filter(|n| *n <= MAX_VARIANTS)).ok_or_else(|| format!("axis: the grid has more than {MAX_VARIANTS} variants"))?,
        Mode::Random => {
            let n = axes.first().map_or(1, |a| a.values.len());
            if let Some((i, a)) = axes.iter().enumerate().find(|(_, a)| a.values.len() != n) {
                return Err(format!("axis[{i}] (`{}`): {} values, but axis[0] has {n}: in random mode the axes are zipped, variant i taking the i-th value of each, so all need one length", a.key.text, a.values.len()));
            }
            n
        }
    };
    Ok(Spec { base, mode, seed, keep_logs, set, axes, len })
}

/// The number of values an axis says it has (0 where it says nothing valid: its own checks
/// then refuse it).
fn declared_len(a: &AxisFile) -> u64 {
    let n = match (&a.values, &a.linspace, a.count) {
        (Some(v), _, _) => v.len() as i64,
        (None, Some(l), _) => l.get(2).and_then(toml::Value::as_integer).unwrap_or(0),
        (None, None, Some(c)) => c,
        _ => 0,
    };
    n.clamp(0, MAX_VARIANTS as i64 + 1) as u64
}

/// Whether one path is a prefix of the other (they would set the same value).
fn overlaps(a: &KeyPath, b: &KeyPath) -> bool {
    let n = a.segments.len().min(b.segments.len());
    a.segments[..n] == b.segments[..n]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_parse_into_segments() {
        let k = KeyPath::parse("arm[1].base_pose.xyz[0]").unwrap();
        assert_eq!(k.segments, vec![Segment::Key("arm".into()), Segment::Index(1), Segment::Key("base_pose".into()), Segment::Key("xyz".into()), Segment::Index(0)]);
        for bad in ["", "a..b", "a[", "a[x]", "a[]", ".a", "a b", "a]"] {
            assert!(KeyPath::parse(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn setting_creates_tables_and_refuses_non_tables() {
        let mut t: toml::Table = toml::from_str("a = 1\nb = [1, 2]\n[c]\nd = 2").unwrap();
        KeyPath::parse("c.e.f").unwrap().set(&mut t, toml::Value::Float(3.0)).unwrap();
        KeyPath::parse("b[1]").unwrap().set(&mut t, toml::Value::Integer(7)).unwrap();
        assert_eq!(t["c"]["e"]["f"].as_float(), Some(3.0));
        assert_eq!(t["b"][1].as_integer(), Some(7));
        let e = KeyPath::parse("a.x").unwrap().set(&mut t, toml::Value::Float(1.0)).unwrap_err();
        assert_eq!(e, "a.x: `a` is a number, not a table");
        let e = KeyPath::parse("b[2]").unwrap().set(&mut t, toml::Value::Float(1.0)).unwrap_err();
        assert_eq!(e, "b[2]: `b` has 2 elements, no index 2");
    }

    #[test]
    fn splitmix64_matches_its_reference_output() {
        // The reference implementation's first outputs for seed 1234567.
        let mut g = SplitMix64(1234567);
        let got: Vec<u64> = (0..3).map(|_| g.next_u64()).collect();
        assert_eq!(got, vec![6457827717110365317, 3203168211198807973, 9817491932198370423]);
    }
}
