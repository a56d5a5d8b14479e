//! The files of a command, before anything runs: the bounded scenario reader, what kind of
//! scenario a text is, the URDF files it names, the checks on an output path and its
//! temporary name, and the text of a start configuration.

use crate::limits::MAX_SCENARIO_BYTES;
use std::path::{Path, PathBuf};

/// What a path that is not a regular file is, for errors: "a directory", "a FIFO (named
/// pipe)", … (the core's [`chaindyn::model::special_kind`]).
pub(crate) fn kind_of(ft: &std::fs::FileType) -> &'static str {
    chaindyn::model::special_kind(*ft).map(chaindyn::error::FileKind::noun).unwrap_or("a regular file")
}

/// Read a scenario file with the core's bounded reader: a regular file (directories,
/// devices, FIFOs and sockets are refused by name, before and after opening) of at most
/// [`MAX_SCENARIO_BYTES`], as UTF-8.
pub fn read_scenario(path: &Path) -> Result<String, String> {
    chaindyn::model::read_text_file(path, "scenario file", MAX_SCENARIO_BYTES).map_err(|e| e.to_string())
}

#[cfg(unix)]
fn same_file(a: &std::fs::Metadata, b: &std::fs::Metadata) -> bool {
    use std::os::unix::fs::MetadataExt;
    a.dev() == b.dev() && a.ino() == b.ino()
}

#[cfg(not(unix))]
fn same_file(_: &std::fs::Metadata, _: &std::fs::Metadata) -> bool {
    false
}

/// Check an output path before anything runs: not ending in a separator, in an existing
/// directory, and — where it or the temporary file `tmp` exists — a regular file that is none
/// of `inputs` (for a run: the scenario and the URDF files it names, `inputs_are` says so in
/// the error). Nothing is written.
pub fn check_output(out: &Path, tmp: &Path, inputs: &[PathBuf], inputs_are: &str) -> Result<(), String> {
    let name = out.display();
    let text = out.as_os_str().to_string_lossy();
    if text.is_empty() {
        return Err("--out: an empty path".to_string());
    }
    if text.ends_with('/') || text.ends_with(std::path::MAIN_SEPARATOR) || out.file_name().is_none() {
        return Err(format!("--out '{name}': a directory path, not a file name"));
    }
    let parent = match out.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    match std::fs::metadata(&parent) {
        Ok(m) if m.is_dir() => {}
        Ok(_) => return Err(format!("--out '{name}': '{}' is not a directory", parent.display())),
        Err(e) => return Err(format!("--out '{name}': cannot use the directory '{}': {e}", parent.display())),
    }
    // The same file by device and inode (any path, symbolic or hard link), or by canonical path.
    let inputs: Vec<(std::fs::Metadata, Option<PathBuf>)> = inputs.iter().filter_map(|p| Some((std::fs::metadata(p).ok()?, std::fs::canonicalize(p).ok()))).collect();
    // The temporary log is created in place: a symbolic link there would have its target
    // overwritten (and then be moved onto `out`).
    if std::fs::symlink_metadata(tmp).is_ok_and(|m| m.file_type().is_symlink()) {
        return Err(format!("the temporary log '{}' is a symbolic link; remove it or choose another output", tmp.display()));
    }
    for (path, what) in [(out, "--out"), (tmp, "the temporary log")] {
        let Ok(meta) = std::fs::metadata(path) else { continue };
        if !meta.is_file() {
            return Err(format!("{what} '{}' is {}, not a log file", path.display(), kind_of(&meta.file_type())));
        }
        let canonical = std::fs::canonicalize(path).ok();
        if inputs.iter().any(|(m, c)| same_file(m, &meta) || (c.is_some() && *c == canonical)) {
            return Err(format!("{what} '{}' is {inputs_are}; choose another output", path.display()));
        }
    }
    Ok(())
}

/// The files a scenario reads: every string under a `urdf` key, relative to `dir`.
pub fn urdf_paths(text: &str, dir: &Path) -> Vec<PathBuf> {
    fn walk(v: &toml::Value, dir: &Path, out: &mut Vec<PathBuf>) {
        match v {
            toml::Value::Table(t) => {
                for (k, x) in t {
                    match x {
                        toml::Value::String(s) if k == "urdf" => out.push(dir.join(s)),
                        _ => walk(x, dir, out),
                    }
                }
            }
            toml::Value::Array(a) => a.iter().for_each(|x| walk(x, dir, out)),
            _ => {}
        }
    }
    let mut out = Vec::new();
    if let Ok(t) = toml::from_str::<toml::Table>(text) {
        walk(&toml::Value::Table(t), dir, &mut out);
    }
    out
}

/// The temporary name of a log being written to `out`: `out` with `.partial` appended.
pub fn partial_path(out: &Path) -> PathBuf {
    let mut name = out.file_name().map(|n| n.to_os_string()).unwrap_or_default();
    name.push(".partial");
    out.with_file_name(name)
}

/// A contact scenario has a `[robot]` table; a two-arm scenario has `[[arm]]` tables.
pub fn is_contact_scenario(text: &str) -> bool {
    toml::from_str::<toml::Table>(text).map(|t| t.contains_key("robot")).unwrap_or(false)
}

/// `[a, b, …]`, each number in its shortest form that reads back as the same `f64` (`0.0`,
/// `1e-7`, `-2.149647`): a start configuration to paste into a scenario.
pub fn float_list(q: &[f64]) -> String {
    format!("[{}]", q.iter().map(|x| format!("{x:?}")).collect::<Vec<_>>().join(", "))
}
