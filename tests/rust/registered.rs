//! Every test, bench and example source of the core crate is registered in its Cargo.toml.
//!
//! The sources live outside the crate directory (`tests/rust/`, `benches/`, `examples/` at the
//! repository root), where cargo's automatic target discovery does not look: a file there
//! that is not listed as a `[[test]]`, `[[bench]]` or `[[example]]` of
//! `crates/chaindyn/Cargo.toml` is never built and never run, silently. This test fails on
//! such a file and says what to add. It follows cargo's own discovery rules: a target is a
//! `*.rs` file directly in the directory, or `<dir>/main.rs`; any other subdirectory (such as
//! `tests/rust/common/`) is a module shared by the targets, and other files (scenarios, Python,
//! C++) are not Rust targets.

use std::path::{Component, Path, PathBuf};

/// One entry of a target directory, as the check sees it.
#[derive(Debug, Clone)]
enum Entry {
    /// A file, by name.
    File(String),
    /// A subdirectory, by name, and whether it holds a `main.rs`.
    Dir { name: String, has_main: bool },
}

/// A target directory: the manifest section its targets belong to (`test`, `bench`,
/// `example`), its path relative to the manifest's directory, and its entries.
struct Listing {
    kind: &'static str,
    dir: String,
    entries: Vec<Entry>,
}

/// `p` with `.` removed and `x/..` folded, without touching the file system (the paths
/// compared here are all relative to the same manifest directory).
fn normalise(p: &Path) -> PathBuf {
    let mut out: Vec<Component> = Vec::new();
    for c in p.components() {
        match c {
            Component::CurDir => {}
            Component::ParentDir if matches!(out.last(), Some(Component::Normal(_))) => {
                out.pop();
            }
            c => out.push(c),
        }
    }
    out.iter().collect()
}

/// The `path`s of the `[[kind]]` targets of a manifest, normalised.
fn registered(manifest: &toml::Table, kind: &str) -> Result<Vec<PathBuf>, String> {
    let Some(section) = manifest.get(kind) else {
        return Ok(Vec::new());
    };
    let targets = section.as_array().ok_or_else(|| format!("`{kind}` in the manifest is not an array of tables"))?;
    let mut paths = Vec::new();
    for (i, t) in targets.iter().enumerate() {
        // A target without `path` is looked for in cargo's default places, inside the crate
        // directory, so it cannot register a file of these directories.
        if let Some(p) = t.get("path") {
            let p = p.as_str().ok_or_else(|| format!("[[{kind}]] number {} has a `path` that is not a string", i + 1))?;
            paths.push(normalise(Path::new(p)));
        }
    }
    Ok(paths)
}

/// The target sources of `listings` that the manifest does not register, one message each
/// (with the lines to add), or an error if the manifest cannot be read.
fn unregistered(manifest_text: &str, manifest_name: &str, listings: &[Listing]) -> Result<Vec<String>, String> {
    let manifest: toml::Table = manifest_text.parse().map_err(|e| format!("{manifest_name} does not parse: {e}"))?;
    let mut problems = Vec::new();
    for l in listings {
        let known = registered(&manifest, l.kind)?;
        let mut sources: Vec<(String, String)> = Vec::new(); // (target name, path)
        for e in &l.entries {
            match e {
                Entry::File(f) => {
                    if let Some(stem) = f.strip_suffix(".rs") {
                        sources.push((stem.to_owned(), format!("{}/{f}", l.dir)));
                    }
                }
                Entry::Dir { name, has_main: true } => sources.push((name.clone(), format!("{}/{name}/main.rs", l.dir))),
                Entry::Dir { has_main: false, .. } => {}
            }
        }
        sources.sort();
        for (name, path) in sources {
            if !known.contains(&normalise(Path::new(&path))) {
                problems.push(format!(
                    "{path} is not built: {manifest_name} has no [[{kind}]] for it; add\n\n[[{kind}]]\nname = \"{name}\"\npath = \"{path}\"\n",
                    kind = l.kind
                ));
            }
        }
    }
    Ok(problems)
}

/// The entries of a real directory (`dir` relative to `base`).
fn read_listing(base: &Path, kind: &'static str, dir: &str) -> Listing {
    let full = base.join(dir);
    let read = std::fs::read_dir(&full).unwrap_or_else(|e| panic!("cannot list {}: {e}", full.display()));
    let mut entries = Vec::new();
    for entry in read {
        let entry = entry.unwrap_or_else(|e| panic!("cannot list {}: {e}", full.display()));
        let name = entry.file_name().to_string_lossy().into_owned();
        let path = entry.path();
        if path.is_dir() {
            entries.push(Entry::Dir { has_main: path.join("main.rs").is_file(), name });
        } else {
            entries.push(Entry::File(name));
        }
    }
    Listing { kind, dir: dir.to_owned(), entries }
}

#[test]
fn every_test_bench_and_example_file_is_registered() {
    let base = Path::new(env!("CARGO_MANIFEST_DIR"));
    let manifest_path = base.join("Cargo.toml");
    let text = std::fs::read_to_string(&manifest_path).unwrap_or_else(|e| panic!("cannot read {}: {e}", manifest_path.display()));
    let listings = [
        read_listing(base, "test", "../../tests/rust"),
        read_listing(base, "bench", "../../benches"),
        read_listing(base, "example", "../../examples"),
    ];
    // This file is one of the listed tests: the listing is the real one.
    assert!(
        listings[0].entries.iter().any(|e| matches!(e, Entry::File(f) if f == "registered.rs")),
        "the test directory listing does not contain this test's own file"
    );
    let problems = unregistered(&text, "crates/chaindyn/Cargo.toml", &listings).unwrap_or_else(|e| panic!("{e}"));
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

// The check itself, on fake listings: it must be able to fail.

const FAKE_MANIFEST: &str = r#"
[package]
name = "fake"

[[test]]
name = "alpha"
path = "../../tests/rust/alpha.rs"

[[test]]
name = "gamma"
path = "./../../tests/rust/gamma/main.rs"

[[test]]
name = "inside"

[[bench]]
name = "speed"
path = "../../benches/speed.rs"
"#;

fn file(n: &str) -> Entry {
    Entry::File(n.to_owned())
}

fn fake_tests(entries: Vec<Entry>) -> Listing {
    Listing { kind: "test", dir: "../../tests/rust".to_owned(), entries }
}

#[test]
fn a_fully_registered_listing_passes() {
    let listings = [
        fake_tests(vec![
            file("alpha.rs"),
            file("README.md"),
            Entry::Dir { name: "common".to_owned(), has_main: false },
            Entry::Dir { name: "gamma".to_owned(), has_main: true },
        ]),
        Listing { kind: "bench", dir: "../../benches".to_owned(), entries: vec![file("speed.rs"), file("compare.py")] },
    ];
    assert_eq!(unregistered(FAKE_MANIFEST, "fake/Cargo.toml", &listings), Ok(vec![]));
}

#[test]
fn an_unregistered_file_is_named_with_the_lines_to_add() {
    let listings = [fake_tests(vec![file("alpha.rs"), file("beta.rs")])];
    let problems = unregistered(FAKE_MANIFEST, "fake/Cargo.toml", &listings).unwrap();
    assert_eq!(problems.len(), 1, "{problems:?}");
    assert!(problems[0].starts_with("../../tests/rust/beta.rs is not built: fake/Cargo.toml has no [[test]]"), "{}", problems[0]);
    assert!(problems[0].contains("name = \"beta\"\npath = \"../../tests/rust/beta.rs\""), "{}", problems[0]);
}

#[test]
fn a_directory_with_main_is_a_target_and_without_is_a_module() {
    let listings = [fake_tests(vec![
        Entry::Dir { name: "common".to_owned(), has_main: false },
        Entry::Dir { name: "delta".to_owned(), has_main: true },
    ])];
    let problems = unregistered(FAKE_MANIFEST, "fake/Cargo.toml", &listings).unwrap();
    assert_eq!(problems.len(), 1, "{problems:?}");
    assert!(problems[0].starts_with("../../tests/rust/delta/main.rs is not built"), "{}", problems[0]);
}

#[test]
fn a_file_registered_as_another_kind_does_not_count() {
    // speed.rs is a [[bench]]; in the test directory it would need a [[test]].
    let listings = [fake_tests(vec![file("alpha.rs"), file("speed.rs")])];
    let problems = unregistered(FAKE_MANIFEST.replace("benches/speed", "tests/rust/speed").as_str(), "m", &listings).unwrap();
    assert_eq!(problems.len(), 1, "{problems:?}");
    assert!(problems[0].contains("[[test]]\nname = \"speed\""), "{}", problems[0]);
}

#[test]
fn no_section_means_nothing_is_registered_and_a_broken_manifest_is_an_error() {
    let listings = [Listing { kind: "example", dir: "../../examples".to_owned(), entries: vec![file("lift.rs"), file("lift.toml")] }];
    let problems = unregistered(FAKE_MANIFEST, "m", &listings).unwrap();
    assert_eq!(problems.len(), 1, "{problems:?}");
    assert!(problems[0].starts_with("../../examples/lift.rs is not built"), "{}", problems[0]);
    let err = unregistered("[[test]\nname = 1", "broken/Cargo.toml", &listings).unwrap_err();
    assert!(err.starts_with("broken/Cargo.toml does not parse:"), "{err}");
    let err = unregistered("[[test]]\nname = \"x\"\npath = 3\n", "m", &[fake_tests(vec![])]).unwrap_err();
    assert_eq!(err, "[[test]] number 1 has a `path` that is not a string");
}

#[test]
fn paths_are_compared_after_folding_dots() {
    assert_eq!(normalise(Path::new("./../../tests/rust/x/../gamma/main.rs")), PathBuf::from("../../tests/rust/gamma/main.rs"));
    assert_eq!(normalise(Path::new("../../a.rs")), PathBuf::from("../../a.rs"));
}
