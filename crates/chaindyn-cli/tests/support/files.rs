//! Paths and files shared by the sweep tests (`sweep.rs`, `sweep_faults.rs`).

use std::path::{Path, PathBuf};
use std::process::Output;

/// The repository's `examples/` folder.
pub fn examples() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples").canonicalize().unwrap()
}

/// The default scenario's path, as a sweep file's `base`.
pub fn lift() -> String {
    examples().join("lift.toml").display().to_string()
}

/// A path as a command-line argument.
pub fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// A child's standard error as text.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).to_string()
}

/// Write `text` as `name` in `dir`, returning its path.
pub fn file(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}
