//! Every test source is built, and every bench and example source is registered.
//!
//! The integration tests of each crate are one binary: `tests/rust/main.rs` for the core and
//! `crates/chaindyn-cli/tests/main.rs` for the CLI, whose modules are the other files of their
//! folders. A `.rs` file there that no `mod` (directly or through a module's own `mod`s, with
//! `#[path]` followed as rustc does) reaches is never compiled and never run, silently: the
//! module check below fails on it and names the line to add to `main.rs`.
//!
//! The benches and examples live outside the crate directory (`benches/`, `examples/` at the
//! repository root), where cargo's automatic target discovery does not look: a file there that
//! is not listed as a `[[bench]]` or `[[example]]` of `crates/chaindyn/Cargo.toml` is never
//! built, silently. The registration check fails on such a file and says what to add. It follows
//! cargo's own discovery rules: a target is a `*.rs` file directly in the directory, or
//! `<dir>/main.rs`; any other subdirectory is a module shared by the targets, and other files
//! (scenarios, Python, C++) are not Rust targets.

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

/// The module files a `mod` declaration in `text` (the source of the file `file`, relative to
/// the test folder) names, in order, as rustc resolves them: `#[path = "p"]` relative to the
/// file's directory; otherwise `name.rs` or `name/mod.rs` next to a `main.rs`/`mod.rs`, and in
/// a subdirectory named after the file's stem for any other file. Each entry holds the
/// candidate paths (one with `#[path]`, two without) and the declaration's line. Inline modules
/// (`mod x { ... }`) and commented-out lines declare no file.
fn declared_modules(file: &Path, text: &str) -> Vec<(Vec<PathBuf>, String)> {
    let dir = file.parent().unwrap_or(Path::new(""));
    let stem = file.file_stem().and_then(|s| s.to_str()).unwrap_or("");
    let own_dir = if matches!(stem, "main" | "mod" | "lib") { dir.to_path_buf() } else { dir.join(stem) };
    let mut out = Vec::new();
    let mut path_attr: Option<String> = None;
    for line in text.lines() {
        let code = line.split("//").next().unwrap_or("").trim();
        if code.is_empty() {
            continue;
        }
        if let Some(rest) = code.strip_prefix("#[path") {
            path_attr = rest.split('"').nth(1).map(str::to_owned);
            continue;
        }
        let decl = code.strip_prefix("pub(crate) ").or_else(|| code.strip_prefix("pub ")).unwrap_or(code);
        if let Some(name) = decl.strip_prefix("mod ").and_then(|r| r.strip_suffix(';')) {
            let name = name.trim();
            let candidates = match path_attr.take() {
                Some(p) => vec![normalise(&dir.join(p))],
                None => vec![normalise(&own_dir.join(format!("{name}.rs"))), normalise(&own_dir.join(name).join("mod.rs"))],
            };
            out.push((candidates, code.to_owned()));
        } else if !code.starts_with("#[") {
            path_attr = None;
        }
    }
    out
}

/// The `.rs` files of a test folder that no module declaration reaches from `main.rs`, one
/// message each (with the line to add), or an error if a declared module has no file. `files`
/// are the folder's `.rs` files relative to it (`main.rs` among them); `read` gives a file's
/// text; `folder` names the folder in the messages.
fn undeclared(folder: &str, files: &[PathBuf], read: &dyn Fn(&Path) -> Option<String>) -> Result<Vec<String>, String> {
    let main = PathBuf::from("main.rs");
    if !files.contains(&main) {
        return Err(format!("{folder} has no main.rs"));
    }
    let mut reached = vec![main.clone()];
    let mut queue = vec![main];
    while let Some(file) = queue.pop() {
        let text = read(&file).ok_or_else(|| format!("cannot read {folder}/{}", file.display()))?;
        for (candidates, line) in declared_modules(&file, &text) {
            // A module from outside the folder (the CLI's tests take the core's harness with
            // `#[path = "../../../tests/rust/support/..."]`) is that folder's to check.
            if candidates.iter().all(|c| c.starts_with("..")) {
                continue;
            }
            let found = candidates.iter().find(|c| files.contains(c)).ok_or_else(|| {
                format!("`{line}` in {folder}/{} names no file (looked for {})", file.display(), candidates.iter().map(|c| format!("{folder}/{}", c.display())).collect::<Vec<_>>().join(", "))
            })?;
            if !reached.contains(found) {
                reached.push(found.clone());
                queue.push(found.clone());
            }
        }
    }
    let mut problems = Vec::new();
    let mut files = files.to_vec();
    files.sort();
    for f in files.iter().filter(|f| !reached.contains(f)) {
        let line = match (f.parent(), f.file_stem().and_then(|s| s.to_str())) {
            (Some(p), Some(stem)) if p == Path::new("") => format!("mod {stem};"),
            (_, Some(stem)) => format!("#[path = \"{}\"]\nmod {stem};", f.display()),
            _ => format!("a `mod` for {}", f.display()),
        };
        problems.push(format!("{folder}/{} is not built: no `mod` of {folder}/main.rs reaches it; add to main.rs\n\n{line}\n", f.display()));
    }
    Ok(problems)
}

/// Every `.rs` file under `dir`, relative to it (one level of subdirectories and deeper).
fn rust_files(dir: &Path) -> Vec<PathBuf> {
    fn walk(base: &Path, at: &Path, out: &mut Vec<PathBuf>) {
        let read = std::fs::read_dir(at).unwrap_or_else(|e| panic!("cannot list {}: {e}", at.display()));
        for entry in read {
            let path = entry.unwrap_or_else(|e| panic!("cannot list {}: {e}", at.display())).path();
            if path.is_dir() {
                walk(base, &path, out);
            } else if path.extension().is_some_and(|e| e == "rs") {
                out.push(path.strip_prefix(base).unwrap_or(&path).to_path_buf());
            }
        }
    }
    let mut out = Vec::new();
    walk(dir, dir, &mut out);
    out
}

#[test]
fn every_test_bench_and_example_file_is_registered() {
    let base = Path::new(env!("CARGO_MANIFEST_DIR"));
    let manifest_path = base.join("Cargo.toml");
    let text = std::fs::read_to_string(&manifest_path).unwrap_or_else(|e| panic!("cannot read {}: {e}", manifest_path.display()));
    // The tests: one binary per crate, every file of its folder a module of it.
    let manifest: toml::Table = text.parse().unwrap_or_else(|e| panic!("crates/chaindyn/Cargo.toml does not parse: {e}"));
    assert_eq!(registered(&manifest, "test"), Ok(vec![PathBuf::from("../../tests/rust/main.rs")]), "the core's integration tests are the one [[test]] tests/rust/main.rs");
    let mut problems = Vec::new();
    for (folder, dir) in [("tests/rust", base.join("../../tests/rust")), ("crates/chaindyn-cli/tests", base.join("../chaindyn-cli/tests"))] {
        let files = rust_files(&dir);
        // The listing is the real one: this file is in the first folder, the CLI's tests in the second.
        assert!(files.len() > 10, "{folder} lists only {files:?}");
        let read = |f: &Path| std::fs::read_to_string(dir.join(f)).ok();
        problems.extend(undeclared(folder, &files, &read).unwrap_or_else(|e| panic!("{e}")));
    }
    assert!(rust_files(&base.join("../../tests/rust")).contains(&PathBuf::from("registered.rs")), "the test folder's listing does not contain this test's own file");
    // The benches and examples: each registered in the manifest.
    let listings = [read_listing(base, "bench", "../../benches"), read_listing(base, "example", "../../examples")];
    problems.extend(unregistered(&text, "crates/chaindyn/Cargo.toml", &listings).unwrap_or_else(|e| panic!("{e}")));
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

// The module check on fake folders: it must be able to fail.

fn fake_folder(files: &[(&str, &str)]) -> (Vec<PathBuf>, impl Fn(&Path) -> Option<String>) {
    let owned: Vec<(PathBuf, String)> = files.iter().map(|(p, t)| (PathBuf::from(p), t.to_string())).collect();
    let paths = owned.iter().map(|(p, _)| p.clone()).collect();
    (paths, move |f: &Path| owned.iter().find(|(p, _)| p == f).map(|(_, t)| t.clone()))
}

#[test]
fn a_folder_whose_files_are_all_modules_passes() {
    let (files, read) = fake_folder(&[
        ("main.rs", "//! docs\n#[path = \"support/alloc.rs\"]\nmod alloc;\n#[path = \"../elsewhere/fuzz.rs\"]\nmod fuzz;\nmod common;\npub mod alpha; // a comment\nmod inline {\n}\n"),
        ("support/alloc.rs", ""),
        ("common/mod.rs", "pub mod task;\n"),
        ("common/task.rs", ""),
        ("alpha.rs", "mod nested;\n"),
        ("alpha/nested.rs", ""),
    ]);
    assert_eq!(undeclared("t", &files, &read), Ok(vec![]));
}

#[test]
fn a_file_no_module_reaches_is_named_with_the_line_to_add() {
    let (files, read) = fake_folder(&[
        ("main.rs", "mod alpha;\n// mod beta;\n#[path = \"support/one.rs\"]\nmod one;\n"),
        ("alpha.rs", ""),
        ("beta.rs", "#[test]\nfn never_run() {}\n"),
        ("support/one.rs", ""),
        ("support/two.rs", ""),
        ("inline.rs", ""),
    ]);
    let problems = undeclared("t", &files, &read).unwrap();
    assert_eq!(problems.len(), 3, "{problems:?}");
    assert!(problems[0].starts_with("t/beta.rs is not built: no `mod` of t/main.rs reaches it; add to main.rs\n\nmod beta;\n"), "{}", problems[0]);
    assert!(problems[1].starts_with("t/inline.rs is not built"), "{}", problems[1]);
    assert!(problems[2].contains("#[path = \"support/two.rs\"]\nmod two;"), "{}", problems[2]);
}

#[test]
fn a_module_without_its_file_or_a_folder_without_main_is_an_error() {
    let (files, read) = fake_folder(&[("main.rs", "mod gone;\n")]);
    let err = undeclared("t", &files, &read).unwrap_err();
    assert_eq!(err, "`mod gone;` in t/main.rs names no file (looked for t/gone.rs, t/gone/mod.rs)");
    let (files, read) = fake_folder(&[("alpha.rs", "")]);
    assert_eq!(undeclared("t", &files, &read).unwrap_err(), "t has no main.rs");
}

// The registration check itself, on fake listings: it must be able to fail.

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
