//! `chaindyn sweep` under faults: signals during the validation and the runs, too many or
//! unstartable threads, hostile keys and sizes in the sweep file, a second sweep into a used
//! folder, damaged parts and tables (flipped bits, a footer claiming 2⁴⁰ rows), planted
//! symbolic links, a full disk under the kept logs, tables rewritten with other compressions,
//! and paths holding a newline. Each case asserts a clean error (one line) or the right table,
//! and that nothing finished is lost or overwritten. Hostile runs of the binary are made under
//! an address-space cap (`prlimit`) and a timeout.

use chaindyn_cli::sweep::table::{self, Cell, Columns, Kind};
use chaindyn_cli::sweep::{run_local, LocalOptions, SweepPlan};
use std::io::{Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

/// The address space a hostile run of the binary may use.
const AS_CAP: &str = "--as=2000000000";

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_chaindyn"))
}

/// The binary under `prlimit` (an address-space cap) when the machine has it.
fn capped(cap: &str) -> Command {
    if Command::new("prlimit").arg("--version").output().is_ok_and(|o| o.status.success()) {
        let mut c = Command::new("prlimit");
        c.arg(cap).arg(env!("CARGO_BIN_EXE_chaindyn"));
        c
    } else {
        bin()
    }
}

use crate::files;
use files::{file, lift, s, stderr};

/// Wait for `child` at most `limit`; kill it and fail past that.
fn wait_within(child: &mut Child, limit: Duration, what: &str) -> std::process::ExitStatus {
    let t = Instant::now();
    loop {
        if let Some(st) = child.try_wait().unwrap() {
            return st;
        }
        if t.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            panic!("{what}: still running after {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// Run `cmd` with a timeout; its output.
fn output_within(cmd: &mut Command, limit: Duration) -> Output {
    let mut child = cmd.stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap();
    wait_within(&mut child, limit, "the command");
    child.wait_with_output().unwrap()
}

/// One `error: ` line holding every needle, exit 1.
fn one_line_error(o: &Output, needles: &[&str]) -> String {
    let err = stderr(o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.starts_with("error: ") && err.trim_end().lines().count() == 1, "not one line: {err:?}");
    for n in needles {
        assert!(err.contains(n), "expected {n:?} in {err}");
    }
    err
}

const SHORT: &str = "[set]\n\"simulation.duration\" = 0.05\n";

/// A short sweep of `n` variants (masses), every log kept if `keep`.
fn short_sweep(dir: &Path, n: usize, keep: &str) -> PathBuf {
    file(dir, &format!("short{n}.toml"), &format!("base = \"{}\"\nkeep_logs = \"{keep}\"\n{SHORT}\n[[axis]]\nkey = \"object.mass\"\nlinspace = [1.0, 3.0, {n}]\n", lift()))
}

/// The sweep of the resume tests: 256 variants of 1 s on one thread, the first part written
/// after about a second (with 64, an idle machine finished before the signal arrived).
fn long_sweep(dir: &Path) -> PathBuf {
    file(dir, "long.toml", &format!("base = \"{}\"\n[set]\n\"simulation.duration\" = 1.0\n\"simulation.log_rate\" = 10.0\n\n[[axis]]\nkey = \"object.mass\"\nlinspace = [1.0, 3.0, 256]\n", lift()))
}

fn parts(out: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(out.join("parts")).map(|d| d.filter_map(|e| e.ok()).map(|e| e.path()).filter(|p| p.extension().is_some_and(|x| x == "parquet")).collect()).unwrap_or_default();
    v.sort();
    v
}

/// Start the long sweep into `out`, stop it with SIGINT once a part is on disk.
fn interrupted_sweep(sweep: &Path, out: &Path) {
    let mut child = bin().args(["sweep", s(sweep), "--out", s(out), "--threads", "1", "--quiet"]).stdout(Stdio::null()).stderr(Stdio::null()).spawn().unwrap();
    let t = Instant::now();
    while parts(out).is_empty() {
        assert!(child.try_wait().unwrap().is_none(), "the sweep ended before a part was written");
        assert!(t.elapsed() < Duration::from_secs(300), "no part in 300 s");
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(Command::new("kill").args(["-INT", &child.id().to_string()]).status().unwrap().success());
    assert_eq!(wait_within(&mut child, Duration::from_secs(30), "the interrupted sweep").code(), Some(130));
    assert!(!out.join("results.parquet").exists());
}

/// Every column equal apart from the timings.
fn same_tables(plan: &SweepPlan, a: &[Vec<Cell>], b: &[Vec<Cell>]) {
    assert_eq!(a.len(), b.len());
    for (ra, rb) in a.iter().zip(b) {
        for (c, (name, _)) in plan.columns().iter().enumerate() {
            if name != "wall_time" && name != "real_time_factor" {
                assert!(ra[c].same(&rb[c]), "variant {:?} column {name}: {:?} vs {:?}", ra[0], ra[c], rb[c]);
            }
        }
    }
}

fn results(out: &Path, plan: &SweepPlan) -> Vec<Vec<Cell>> {
    table::read(&out.join("results.parquet"), &plan.columns()).unwrap()
}

// ---- 1. signals ----

/// A sweep of 10⁶ variants takes minutes to validate: SIGTERM (and SIGINT) a second into it
/// ends it within a second or so, exit 130, nothing written.
#[test]
fn a_signal_during_the_validation_stops_it_at_once() {
    let dir = tempfile::tempdir().unwrap();
    let sweep = file(dir.path(), "big.toml", &format!("base = \"{}\"\n{SHORT}\n[[axis]]\nkey = \"object.mass\"\nlinspace = [1.0, 3.0, 1000000]\n", lift()));
    for signal in ["TERM", "INT"] {
        let out = dir.path().join(format!("out_{signal}"));
        let mut child = capped(AS_CAP).args(["sweep", s(&sweep), "--out", s(&out), "--threads", "2"]).stdout(Stdio::null()).stderr(Stdio::piped()).spawn().unwrap();
        std::thread::sleep(Duration::from_millis(1500));
        assert!(child.try_wait().unwrap().is_none(), "the validation of 10⁶ variants ended within 1.5 s");
        assert!(Command::new("kill").args([&format!("-{signal}"), &child.id().to_string()]).status().unwrap().success());
        let t = Instant::now();
        let status = wait_within(&mut child, Duration::from_secs(10), "a sweep told to stop during its validation");
        eprintln!("{signal}: stopped {:.0} ms after the signal", t.elapsed().as_secs_f64() * 1e3);
        assert_eq!(status.code(), Some(130), "{signal}");
        let mut err = String::new();
        std::io::Read::read_to_string(child.stderr.as_mut().unwrap(), &mut err).unwrap();
        assert_eq!(err.trim_end(), "interrupted while the variants were being validated; nothing was written");
        assert!(!out.exists(), "{signal}: the folder was written");
    }
}

/// SIGTERM during a long run: the run stops within a second or so, exit 130, no row for it.
#[test]
fn a_signal_during_a_run_stops_it_at_once() {
    let dir = tempfile::tempdir().unwrap();
    let sweep = file(dir.path(), "slow.toml", &format!("base = \"{}\"\n[set]\n\"simulation.duration\" = 10000.0\n\"simulation.log_rate\" = 1.0\n", lift()));
    let out = dir.path().join("out");
    let mut child = capped(AS_CAP).args(["sweep", s(&sweep), "--out", s(&out), "--quiet"]).stdout(Stdio::null()).stderr(Stdio::piped()).spawn().unwrap();
    let t = Instant::now();
    while !out.join("parts").exists() {
        assert!(t.elapsed() < Duration::from_secs(60));
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_millis(500));
    assert!(Command::new("kill").args(["-TERM", &child.id().to_string()]).status().unwrap().success());
    let status = wait_within(&mut child, Duration::from_secs(10), "a sweep told to stop during a run");
    assert_eq!(status.code(), Some(130));
    assert!(parts(&out).is_empty() && !out.join("results.parquet").exists());
}

// ---- 2. threads ----

#[test]
fn too_many_threads_are_refused_by_the_batch_rule() {
    let dir = tempfile::tempdir().unwrap();
    let sweep = short_sweep(dir.path(), 4, "none");
    let out = dir.path().join("out");
    let max = chaindyn::batch::max_threads();
    let o = output_within(capped("--as=1000000000").args(["sweep", s(&sweep), "--out", s(&out), "--threads", "3000"]), Duration::from_secs(60));
    one_line_error(&o, &["threads = 3000", &format!("at most {max} threads")]);
    assert!(!out.exists());
    // The same through the library, and the most allowed runs.
    let plan = SweepPlan::from_file(&sweep).unwrap();
    let e = run_local(&plan, &out, &LocalOptions { threads: Some(max + 1), quiet: true, ..Default::default() }).unwrap_err();
    assert!(e.contains(&format!("at most {max} threads")), "{e}");
    assert!(plan.validate(max + 1).is_err());
    let done = run_local(&plan, &out, &LocalOptions { threads: Some(max), quiet: true, ..Default::default() }).unwrap();
    assert_eq!(done.counts.ok, 4);
}

/// A thread the system refuses (each asks for a 700 MB stack, under a 1.2 GB cap) is one
/// error line, not a panic or an abort; nothing is written.
#[test]
fn a_thread_that_cannot_start_is_a_clean_error() {
    if !Command::new("prlimit").arg("--version").output().is_ok_and(|o| o.status.success()) {
        eprintln!("no prlimit: skipped");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let sweep = short_sweep(dir.path(), 4, "none");
    let out = dir.path().join("out");
    let o = output_within(capped("--as=1200000000").env("RUST_MIN_STACK", "700000000").args(["sweep", s(&sweep), "--out", s(&out), "--threads", "2"]), Duration::from_secs(60));
    one_line_error(&o, &["cannot start worker thread"]);
    assert!(!out.exists());
}

// ---- 3. keys and nesting ----

fn refused(dir: &Path, name: &str, text: &str, needles: &[&str]) {
    let sweep = file(dir, name, text);
    let out = dir.join("refused_out");
    let o = output_within(capped(AS_CAP).args(["sweep", s(&sweep), "--out", s(&out)]), Duration::from_secs(60));
    one_line_error(&o, needles);
    assert!(!out.exists(), "{name}: something was written");
}

#[test]
fn deep_keys_and_deep_toml_are_one_line_errors() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let base = format!("base = \"{}\"\n", lift());
    let deep = vec!["a"; 5000].join(".");
    refused(d, "axis.toml", &format!("{base}[[axis]]\nkey = \"{deep}\"\nvalues = [1.0]\n"), &["axis[0].key", "a key of 9999 bytes, expected at most 256"]);
    refused(d, "set.toml", &format!("{base}[set]\n\"{deep}\" = 1.0\n"), &["set: ", "a key of 9999 bytes"]);
    let segments = vec!["a"; 33].join(".");
    refused(d, "segments.toml", &format!("{base}[[axis]]\nkey = \"{segments}\"\nvalues = [1.0]\n"), &["axis[0].key", "more than 32 segments"]);
    let indices = format!("a{}", "[0]".repeat(40));
    refused(d, "indices.toml", &format!("{base}[set]\n\"{indices}\" = 1.0\n"), &["more than 32 segments"]);
    // The TOML itself: 5000 levels of dotted keys, of arrays, of inline tables.
    refused(d, "dotted.toml", &format!("{base}[set]\n{deep} = 1.0\n"), &["recursion"]);
    refused(d, "arrays.toml", &format!("{base}[[axis]]\nkey = \"object.mass\"\nvalues = {}1{}\n", "[".repeat(5000), "]".repeat(5000)), &["recursion"]);
    refused(d, "tables.toml", &format!("{base}[set]\nx = {}1{}\n", "{a = ".repeat(5000), "}".repeat(5000)), &["recursion"]);
    refused(d, "header.toml", &format!("{base}[set.{deep}]\nx = 1\n"), &["recursion"]);
}

// ---- 12. sizes ----

#[test]
fn huge_sweep_files_and_long_value_lists_are_refused_in_one_line() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let base = format!("base = \"{}\"\n", lift());
    // 7M values in 14 MB: refused by its size before it is parsed.
    let values = vec!["1"; 7_000_000].join(",");
    refused(d, "huge.toml", &format!("{base}[[axis]]\nkey = \"object.mass\"\nvalues = [{values}]\n"), &["huge.toml", "larger than"]);
    // 150,000 values in 450 KB: parsed, then refused by their count.
    let values = vec!["1.5"; 150_000].join(",");
    let t = Instant::now();
    refused(d, "long.toml", &format!("{base}[[axis]]\nkey = \"object.mass\"\nvalues = [{values}]\n"), &["long.toml", "150000 values written out", "more than 100000"]);
    assert!(t.elapsed() < Duration::from_secs(30));
    // The same text through the library: the size bound holds for a spec given as text.
    let big = format!("{base}# {}\n", "x".repeat(chaindyn_cli::sweep::spec::MAX_SWEEP_BYTES));
    let e = SweepPlan::from_text(&big, "big.toml", d).unwrap_err();
    assert!(e.starts_with("big.toml: ") && e.contains("more than a sweep file's 1048576"), "{e}");
}

// ---- 4. one sweep per folder ----

#[test]
fn a_second_sweep_into_a_folder_in_use_is_refused_naming_the_first() {
    let dir = tempfile::tempdir().unwrap();
    let sweep = long_sweep(dir.path());
    let plan = SweepPlan::from_file(&sweep).unwrap();
    let out = dir.path().join("out");
    let mut first = bin().args(["sweep", s(&sweep), "--out", s(&out), "--threads", "1", "--quiet"]).stdout(Stdio::null()).stderr(Stdio::piped()).spawn().unwrap();
    let t = Instant::now();
    while !out.join("sweep.toml").exists() {
        assert!(first.try_wait().unwrap().is_none() && t.elapsed() < Duration::from_secs(60));
        std::thread::sleep(Duration::from_millis(10));
    }
    let o = output_within(bin().args(["sweep", s(&sweep), "--out", s(&out), "--threads", "1", "--quiet"]), Duration::from_secs(120));
    one_line_error(&o, &["is in use by another sweep", &format!("(pid {})", first.id())]);
    // The library and the Python binding's folder take the same lock.
    let e = chaindyn_cli::sweep::SweepDir::open(&out, &plan).err().unwrap();
    assert!(e.contains("is in use by another sweep"), "{e}");
    assert_eq!(wait_within(&mut first, Duration::from_secs(300), "the first sweep").code(), Some(0));
    assert_eq!(results(&out, &plan).len(), plan.len());
    // Once it is done, the folder is free: run again, nothing to do.
    let done = run_local(&plan, &out, &LocalOptions { threads: Some(1), quiet: true, ..Default::default() }).unwrap();
    assert_eq!(done.resumed, plan.len());
}

#[test]
fn a_killed_sweep_leaves_its_folder_free() {
    let dir = tempfile::tempdir().unwrap();
    let sweep = long_sweep(dir.path());
    let plan = SweepPlan::from_file(&sweep).unwrap();
    let out = dir.path().join("out");
    let mut child = bin().args(["sweep", s(&sweep), "--out", s(&out), "--threads", "1", "--quiet"]).stdout(Stdio::null()).stderr(Stdio::null()).spawn().unwrap();
    let t = Instant::now();
    while parts(&out).is_empty() {
        assert!(child.try_wait().unwrap().is_none() && t.elapsed() < Duration::from_secs(300));
        std::thread::sleep(Duration::from_millis(20));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let mut dir_ = chaindyn_cli::sweep::SweepDir::open(&out, &plan).unwrap();
    // Held by this one now: a second open is refused; closed, it is free again.
    assert!(chaindyn_cli::sweep::SweepDir::open(&out, &plan).is_err());
    dir_.close();
    drop(dir_);
    run_local(&plan, &out, &LocalOptions { threads: Some(2), quiet: true, ..Default::default() }).unwrap();
    assert_eq!(results(&out, &plan).len(), plan.len());
}

// ---- 5, 6, 7. damaged parts and tables ----

/// Flip bit `bit` (0..8) of byte `at` of `path`.
fn flip(path: &Path, at: u64, bit: u8) {
    let mut bytes = std::fs::read(path).unwrap();
    bytes[at as usize] ^= 1 << bit;
    std::fs::write(path, bytes).unwrap();
}

/// The footer of a Parquet file: its offset and length.
fn footer(bytes: &[u8]) -> (usize, usize) {
    let n = bytes.len();
    let len = u32::from_le_bytes(bytes[n - 8..n - 4].try_into().unwrap()) as usize;
    (n - 8 - len, len)
}

fn varint(mut v: u64) -> Vec<u8> {
    let mut out = Vec::new();
    loop {
        let b = (v & 0x7f) as u8;
        v >>= 7;
        if v == 0 {
            out.push(b);
            return out;
        }
        out.push(b | 0x80);
    }
}

/// The file with its footer's row count `rows` (a Thrift i64 field after field 2) replaced by
/// `claim`: the file's only (`all == false`), or every count of `rows` (the row groups' and the
/// column chunks' too).
fn claim_rows(bytes: &[u8], rows: u64, claim: u64, all: bool) -> Vec<u8> {
    let (start, len) = footer(bytes);
    let mut meta = bytes[start..start + len].to_vec();
    let pat: Vec<u8> = std::iter::once(0x16).chain(varint(rows << 1)).collect();
    let mut at = 0;
    let mut done = 0;
    while let Some(i) = meta[at..].windows(pat.len()).position(|w| w == pat) {
        let i = at + i;
        let new: Vec<u8> = std::iter::once(0x16).chain(varint(claim << 1)).collect();
        meta.splice(i..i + pat.len(), new.iter().copied());
        at = i + new.len();
        done += 1;
        if !all {
            break;
        }
    }
    assert!(done >= 1);
    let mut out = bytes[..start].to_vec();
    out.extend_from_slice(&meta);
    out.extend_from_slice(&(meta.len() as u32).to_le_bytes());
    out.extend_from_slice(b"PAR1");
    out
}

/// Damage part 0 of an interrupted sweep with `damage`, resume: one warning naming the part,
/// exit 0, and the table of an uninterrupted sweep (the part's variants run again).
fn resumed_after(damage: &dyn Fn(&Path)) {
    let dir = tempfile::tempdir().unwrap();
    let sweep = long_sweep(dir.path());
    let plan = SweepPlan::from_file(&sweep).unwrap();
    let out = dir.path().join("out");
    interrupted_sweep(&sweep, &out);
    let part = parts(&out)[0].clone();
    damage(&part);
    let o = output_within(capped(AS_CAP).args(["sweep", s(&sweep), "--out", s(&out), "--quiet"]), Duration::from_secs(300));
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(0), "{err}");
    let warnings: Vec<&str> = err.lines().collect();
    assert_eq!(warnings.len(), 1, "{err}");
    assert!(warnings[0].starts_with("warning: ") && warnings[0].contains(&format!("{}' is damaged", part.display())), "{err}");
    assert!(Path::new(&format!("{}.damaged", part.display())).exists());
    let whole = dir.path().join("whole");
    run_local(&plan, &whole, &LocalOptions { threads: Some(2), quiet: true, ..Default::default() }).unwrap();
    same_tables(&plan, &results(&out, &plan), &results(&whole, &plan));
}

#[test]
fn a_part_with_a_flipped_bit_in_its_footer_is_run_again() {
    resumed_after(&|p| {
        let bytes = std::fs::read(p).unwrap();
        let (start, _) = footer(&bytes);
        flip(p, start as u64 + 40, 3);
    });
}

#[test]
fn a_part_with_three_flipped_bits_in_its_pages_is_run_again() {
    resumed_after(&|p| {
        for (at, bit) in [(300u64, 1u8), (900, 6), (1500, 4)] {
            flip(p, at, bit);
        }
    });
}

#[test]
fn a_part_claiming_2_to_the_40_rows_is_run_again() {
    resumed_after(&|p| {
        let bytes = std::fs::read(p).unwrap();
        let rows = table::read_any(p).unwrap().1.len() as u64;
        std::fs::write(p, claim_rows(&bytes, rows, 1 << 40, true)).unwrap();
    });
}

/// The reader behind resume, `chaindyn plot` and Python's `_read_results`: a footer claiming
/// 2⁴⁰ rows (alone, or with every row group and column chunk), or any single flipped bit of
/// the footer, is a one-line error naming the file or the right table; never a panic, never
/// an allocation the file does not back.
#[test]
fn the_reader_refuses_claims_the_file_does_not_back() {
    let dir = tempfile::tempdir().unwrap();
    let sweep = short_sweep(dir.path(), 3, "none");
    let plan = SweepPlan::from_file(&sweep).unwrap();
    let out = dir.path().join("out");
    run_local(&plan, &out, &LocalOptions { threads: Some(1), quiet: true, ..Default::default() }).unwrap();
    let good = std::fs::read(out.join("results.parquet")).unwrap();
    let want = results(&out, &plan);
    let bad = dir.path().join("bad.parquet");
    for all in [false, true] {
        std::fs::write(&bad, claim_rows(&good, 3, 1 << 40, all)).unwrap();
        let e = table::read_any(&bad).unwrap_err();
        assert!(e.starts_with(&format!("'{}'", bad.display())) && !e.contains('\n'), "{e}");
        assert!(e.contains("1099511627776"), "{e}");
    }
    // More rows claimed than the file's data pages hold.
    std::fs::write(&bad, claim_rows(&good, 3, 5, true)).unwrap();
    assert!(table::read_any(&bad).is_err());
    let (start, len) = footer(&good);
    let mut panics = 0;
    for at in (start..start + len + 8).step_by(3) {
        for bit in [(at % 8) as u8] {
            let mut b = good.clone();
            b[at] ^= 1 << bit;
            std::fs::write(&bad, &b).unwrap();
            match table::read_any(&bad) {
                Ok((columns, rows)) => {
                    // A flip the reader cannot see (a statistic, a name) gives the table.
                    assert_eq!(rows.len(), want.len(), "byte {at} bit {bit}");
                    assert_eq!(columns.len(), plan.columns().len());
                }
                Err(e) => {
                    assert!(e.starts_with(&format!("'{}'", bad.display())) && !e.contains('\n'), "byte {at} bit {bit}: {e}");
                    panics += usize::from(e.contains("do not decode"));
                }
            }
        }
    }
    assert_eq!(panics, 0, "the decoder panicked (caught) on some flips");
    // Truncated anywhere.
    for keep in [0, 4, 11, 12, 100, good.len() / 2, good.len() - 9, good.len() - 1] {
        std::fs::write(&bad, &good[..keep]).unwrap();
        let e = table::read_any(&bad).unwrap_err();
        assert!(!e.contains('\n'), "{e}");
    }
}

// ---- 8. planted links ----

#[cfg(unix)]
#[test]
fn planted_links_at_the_temporary_files_are_never_followed() {
    let dir = tempfile::tempdir().unwrap();
    let sweep = short_sweep(dir.path(), 2, "all");
    let plan = SweepPlan::from_file(&sweep).unwrap();
    let out = dir.path().join("out");
    run_local(&plan, &out, &LocalOptions { threads: Some(1), quiet: true, ..Default::default() }).unwrap();
    let first = results(&out, &plan);
    let victim = file(dir.path(), "victim.txt", "precious");
    // A used folder: links at the table's, a part's, a log's and the copies' temporary names.
    std::fs::remove_file(out.join("runs/1.mcap")).unwrap();
    for tmp in ["results.parquet.tmp", "results.parquet.xxh3.tmp", "runs/1.mcap.partial", "parts/part-000000.parquet.tmp", "sweep.toml.tmp"] {
        std::os::unix::fs::symlink(&victim, out.join(tmp)).unwrap();
    }
    // A finished sweep again, then one row lost (its log too), which is run again.
    let rows: Vec<Vec<Cell>> = first[..1].to_vec();
    std::fs::remove_file(out.join("results.parquet")).unwrap();
    std::fs::remove_file(out.join("results.parquet.xxh3")).unwrap();
    {
        let mut d = chaindyn_cli::sweep::SweepDir::open(&out, &plan).unwrap();
        d.append(&rows).unwrap();
    }
    std::os::unix::fs::symlink(&victim, out.join("results.parquet.tmp")).ok();
    let done = run_local(&plan, &out, &LocalOptions { threads: Some(1), quiet: true, ..Default::default() }).unwrap();
    assert_eq!((done.resumed, done.counts.rows), (1, 2));
    assert_eq!(std::fs::read_to_string(&victim).unwrap(), "precious");
    assert!(std::fs::symlink_metadata(out.join("runs/1.mcap")).unwrap().file_type().is_file());
    chaindyn_cli::read::read_log(&out.join("runs/1.mcap")).unwrap();
    assert_eq!(results(&out, &plan).len(), 2);
    // The lock file as a link: refused, not followed.
    std::fs::remove_file(out.join("sweep.lock")).unwrap();
    std::os::unix::fs::symlink(&victim, out.join("sweep.lock")).unwrap();
    let e = run_local(&plan, &out, &LocalOptions { threads: Some(1), quiet: true, ..Default::default() }).unwrap_err();
    assert!(e.contains("lock file"), "{e}");
    assert_eq!(std::fs::read_to_string(&victim).unwrap(), "precious");
}

// ---- 9. a full disk under the kept logs ----

/// A log file that fails like a full disk once it holds 20 KB.
struct FullAfter {
    file: std::fs::File,
    written: u64,
}

const ROOM: u64 = 20_000;

impl Write for FullAfter {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        if self.written + buf.len() as u64 > ROOM {
            return Err(std::io::Error::from_raw_os_error(28));
        }
        let n = self.file.write(buf)?;
        self.written += n as u64;
        Ok(n)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.file.flush()
    }
}

impl Seek for FullAfter {
    fn seek(&mut self, pos: SeekFrom) -> std::io::Result<u64> {
        self.file.seek(pos)
    }
}

fn full_disk(path: &Path) -> std::io::Result<Box<dyn chaindyn_cli::log::LogSink>> {
    let file = std::fs::OpenOptions::new().write(true).create_new(true).open(path)?;
    Ok(Box::new(FullAfter { file, written: 0 }))
}

#[test]
fn kept_logs_on_a_full_disk_are_removed_never_kept_truncated() {
    let dir = tempfile::tempdir().unwrap();
    let sweep = short_sweep(dir.path(), 3, "all");
    let plan = SweepPlan::from_file(&sweep).unwrap();
    let out = dir.path().join("out");
    let e = run_local(&plan, &out, &LocalOptions { threads: Some(1), quiet: true, open_log: Some(full_disk), ..Default::default() }).unwrap_err();
    assert!(e.contains("no space left on device") && !e.contains('\n'), "{e}");
    let left: Vec<_> = std::fs::read_dir(out.join("runs")).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert!(left.is_empty(), "logs left: {left:?}");
    // No row was kept for a variant whose log failed; resumed with room, every log is whole.
    let kept: usize = parts(&out).iter().map(|p| table::read(p, &plan.columns()).unwrap().len()).sum();
    assert_eq!(kept, 0);
    let done = run_local(&plan, &out, &LocalOptions { threads: Some(1), quiet: true, ..Default::default() }).unwrap();
    assert_eq!(done.counts.ok, 3);
    for v in 0..3 {
        chaindyn_cli::read::read_log(&out.join(format!("runs/{v}.mcap"))).unwrap();
    }
}

// ---- 10. other compressions ----

/// `rows` written as pandas and pyarrow write them: optional columns (NaN floats as nulls),
/// compressed with `codec`.
fn write_like_pandas(path: &Path, columns: &Columns, rows: &[Vec<Cell>], codec: parquet::basic::Compression) {
    use parquet::basic::{LogicalType, Repetition, Type as Physical};
    use parquet::data_type::{BoolType, ByteArray, ByteArrayType, DoubleType, Int64Type};
    use parquet::file::properties::WriterProperties;
    use parquet::file::writer::SerializedFileWriter;
    use parquet::schema::types::Type;
    use std::sync::Arc;
    let fields = columns
        .iter()
        .map(|(name, kind)| {
            let (p, l) = match kind {
                Kind::Int => (Physical::INT64, None),
                Kind::Float => (Physical::DOUBLE, None),
                Kind::Str => (Physical::BYTE_ARRAY, Some(LogicalType::String)),
                Kind::Bool => (Physical::BOOLEAN, None),
            };
            Arc::new(Type::primitive_type_builder(name, p).with_repetition(Repetition::OPTIONAL).with_logical_type(l).build().unwrap())
        })
        .collect();
    let schema = Arc::new(Type::group_type_builder("schema").with_fields(fields).build().unwrap());
    let props = Arc::new(WriterProperties::builder().set_compression(codec).build());
    let mut w = SerializedFileWriter::new(std::fs::File::create(path).unwrap(), schema, props).unwrap();
    let mut g = w.next_row_group().unwrap();
    let mut c = 0;
    while let Some(mut col) = g.next_column().unwrap() {
        let cells: Vec<&Cell> = rows.iter().map(|r| &r[c]).collect();
        let nan = |x: &&Cell| matches!(x, Cell::Float(v) if v.is_nan());
        let defs: Vec<i16> = cells.iter().map(|x| if nan(x) { 0 } else { 1 }).collect();
        let present = cells.iter().filter(|x| !nan(x));
        match columns[c].1 {
            Kind::Int => col.typed::<Int64Type>().write_batch(&present.map(|x| if let Cell::Int(v) = x { *v } else { 0 }).collect::<Vec<_>>(), Some(&defs), None),
            Kind::Float => col.typed::<DoubleType>().write_batch(&present.map(|x| if let Cell::Float(v) = x { *v } else { 0.0 }).collect::<Vec<_>>(), Some(&defs), None),
            Kind::Bool => col.typed::<BoolType>().write_batch(&present.map(|x| matches!(x, Cell::Bool(true))).collect::<Vec<_>>(), Some(&defs), None),
            Kind::Str => col.typed::<ByteArrayType>().write_batch(&present.map(|x| if let Cell::Str(v) = x { ByteArray::from(v.as_str()) } else { ByteArray::from("") }).collect::<Vec<_>>(), Some(&defs), None),
        }
        .unwrap();
        col.close().unwrap();
        c += 1;
    }
    g.close().unwrap();
    w.close().unwrap();
}

#[test]
fn tables_rewritten_with_snappy_gzip_or_lz4_read_the_same() {
    use parquet::basic::{Compression, GzipLevel};
    let dir = tempfile::tempdir().unwrap();
    // A failed variant gives NaN figures (nulls once rewritten).
    let sweep = file(dir.path(), "two.toml", &format!("base = \"{}\"\n{SHORT}\n[[axis]]\nkey = \"simulation.integrator\"\nvalues = [\"rk4\", \"leapfrog\"]\n", lift()));
    let plan = SweepPlan::from_file(&sweep).unwrap();
    let columns = plan.columns();
    let rows: Vec<Vec<Cell>> = (0..2).map(|i| plan.run_variant(i, None).unwrap()).collect();
    assert!(matches!(rows[1][3], Cell::Float(x) if x.is_nan()), "{:?}", rows[1]);
    for codec in [Compression::SNAPPY, Compression::GZIP(GzipLevel::default()), Compression::LZ4_RAW, Compression::LZ4, Compression::UNCOMPRESSED] {
        let p = dir.path().join(format!("{codec:?}.parquet").replace(['(', ')', ' ', '{', '}', ':'], "_"));
        write_like_pandas(&p, &columns, &rows, codec);
        let (cols, got) = table::read_any(&p).unwrap_or_else(|e| panic!("{codec:?}: {e}"));
        assert_eq!(cols, columns);
        assert_eq!(got.len(), rows.len());
        for (a, b) in got.iter().zip(&rows) {
            assert!(a.iter().zip(b).all(|(x, y)| x.same(y)), "{codec:?}: {a:?} vs {b:?}");
        }
    }
}

// ---- 11. paths with a newline ----

#[test]
fn an_out_path_with_a_newline_is_echoed_escaped() {
    let dir = tempfile::tempdir().unwrap();
    let sweep = short_sweep(dir.path(), 1, "none");
    // Refused (its parent is missing): the error stays one line.
    let missing = dir.path().join("no\nsuch").join("out");
    let o = output_within(bin().args(["sweep", s(&sweep), "--out", s(&missing)]), Duration::from_secs(60));
    one_line_error(&o, &["no\\nsuch"]);
    // Done: the summary line too.
    let out = dir.path().join("a\nb");
    let o = output_within(bin().args(["sweep", s(&sweep), "--out", s(&out)]), Duration::from_secs(120));
    assert!(o.status.success(), "{}", stderr(&o));
    let said = String::from_utf8_lossy(&o.stdout);
    assert_eq!(said.lines().count(), 1, "{said:?}");
    assert!(said.contains("a\\nb/results.parquet"), "{said}");
    // In use: the lock's message.
    let plan = SweepPlan::from_file(&sweep).unwrap();
    let _held = chaindyn_cli::sweep::SweepDir::open(&out, &plan).unwrap();
    let o = output_within(bin().args(["sweep", s(&sweep), "--out", s(&out)]), Duration::from_secs(60));
    one_line_error(&o, &["a\\nb", "in use by another sweep"]);
}
