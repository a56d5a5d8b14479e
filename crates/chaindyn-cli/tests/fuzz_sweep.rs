//! Mutation fuzzing of the sweeps' inputs (proptest, the fuzzers' shared harness: each case on
//! its own thread with a timeout, under a cap on its live memory):
//! - sweep files: the shipped `examples/sweeps/*.toml` and the sweep files of the tests,
//!   mutated (values replaced by extremes, counts by huge ones, keys by deep or odd ones, tables
//!   and keys deleted or duplicated, types changed, the text truncated or a line duplicated),
//!   read into a plan and its first and last variants built: the plan or one error line naming
//!   the file;
//! - Parquet parts and tables: a part and a `results.parquet` of real rows, with bits flipped
//!   (anywhere, or in the footer), truncated, their footer's integers (row counts, offsets,
//!   sizes) replaced by extremes, their footer length edited, bytes zeroed or appended; read by
//!   the reader behind `chaindyn plot` and Python's `_read_results`, and resumed from as a part
//!   of a sweep's folder: the table or one error line, never a panic, and a resume never takes
//!   a row from a damaged part (with the part's hash as written, every damage is seen).
//!
//! The normal suite runs a fixed number of cases from a fixed seed (a few seconds each);
//! `CHAINDYN_LONG=1` runs fifty times as many, `CHAINDYN_FUZZ_CASES=<n>` that many (the count
//! rule of [`crate::fuzz::cases`]; and
//! `CHAINDYN_FUZZ_SEED=<u64>` another sequence). The input of the case being run is kept in
//! `$TMPDIR/chaindyn-fuzz-sweep-*`.

use chaindyn_cli::sweep::table::{self, Cell};
use chaindyn_cli::sweep::{SweepDir, SweepPlan};
use proptest::prelude::*;
use proptest::test_runner::{Config, TestCaseError, TestRunner};
use std::cell::Cell as Count;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use crate::alloc;
use crate::fuzz;

/// A case may hold this much live memory (a plan of 10⁷ variants holds 320 MB of values).
const LIMITS: fuzz::Limits = fuzz::Limits { timeout: Duration::from_secs(20), memory: 768 << 20, stack: 2 << 20 };

/// Cases of the normal suite, per fuzzer; fifty times as many with `CHAINDYN_LONG=1`.
fn cases(normal: u32) -> u32 {
    fuzz::cases(normal, normal * 50)
}

fn sweeps_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/sweeps").canonicalize().unwrap()
}

// ---- sweep files ----

/// The seeds: the shipped sweep files and the kinds of the tests' (relative to
/// examples/sweeps).
fn sweep_seeds() -> Vec<String> {
    let mut seeds: Vec<String> = std::fs::read_dir(sweeps_dir())
        .unwrap()
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .map(|p| std::fs::read_to_string(p).unwrap())
        .collect();
    assert!(!seeds.is_empty());
    let base = "base = \"../lift.toml\"\n[set]\n\"simulation.duration\" = 0.05\n";
    seeds.extend([
        format!("{base}\n[[axis]]\nkey = \"object.mass\"\nvalues = [1.5, 3]\n\n[[axis]]\nkey = \"load_distribution.c1\"\nlinspace = [0.3, 0.7, 3]\n"),
        format!("mode = \"random\"\nseed = 42\n{base}\n[[axis]]\nkey = \"object.mass\"\nuniform = [1.0, 3.0]\ncount = 4\n\n[[axis]]\nkey = \"controller.object.mass\"\nnormal = [2.0, 0.1]\ncount = 4\n"),
        format!("keep_logs = \"all\"\n{base}\"reference.pose.translation\" = [0.0, 0.0, 1.0]\n\n[[axis]]\nkey = \"simulation.integrator\"\nvalues = [\"rk4\", \"euler\"]\n\n[[axis]]\nkey = \"arm[1].base_pose.xyz[0]\"\nvalues = [0.5, 0.6]\n"),
        "[base]\n[base.object]\nmass = 2.0\n[set]\n\"simulation.duration\" = 0.05\n[[axis]]\nkey = \"simulation.torque_limits\"\nvalues = [true, false]\n".to_string(),
    ]);
    seeds
}

const EXTREMES: [f64; 10] = [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 1e308, -1e308, -1.0, 0.0, 5e-324, 1e13, 0.5];
const INTEGERS: [i64; 9] = [0, -1, 1, 3, i64::MAX, i64::MIN, 10_000_000, 10_000_001, 1 << 40];
const STRINGS: [&str; 16] = ["", "a\nb", "grid", "random", "none", "all", "failed", "object.mass", "a..b", "a[99999999999]", "arm[1].q0[0]", "object", "x]", "../lift.toml", "/etc/passwd", "evil\u{202E}"];
const KEYS: [&str; 12] = ["base", "mode", "seed", "keep_logs", "set", "axis", "key", "values", "linspace", "uniform", "normal", "count"];

#[derive(Clone, Debug)]
struct Mutation {
    sel: u32,
    op: u8,
    r: u32,
}

fn pick<T: Clone>(list: &[T], r: u32) -> T {
    list[r as usize % list.len()].clone()
}

/// Every node of `v`, as a path of keys and indices.
fn nodes(v: &toml::Value, here: &mut Vec<String>, out: &mut Vec<Vec<String>>) {
    out.push(here.clone());
    match v {
        toml::Value::Table(t) => {
            for (k, x) in t {
                here.push(k.clone());
                nodes(x, here, out);
                here.pop();
            }
        }
        toml::Value::Array(a) => {
            for (i, x) in a.iter().enumerate() {
                here.push(format!("#{i}"));
                nodes(x, here, out);
                here.pop();
            }
        }
        _ => {}
    }
}

fn at<'a>(v: &'a mut toml::Value, path: &[String]) -> Option<&'a mut toml::Value> {
    let mut v = v;
    for s in path {
        v = match (s.strip_prefix('#').and_then(|i| i.parse::<usize>().ok()), v) {
            (Some(i), toml::Value::Array(a)) => a.get_mut(i)?,
            (None, toml::Value::Table(t)) => t.get_mut(s)?,
            _ => return None,
        };
    }
    Some(v)
}

fn mutate(doc: &mut toml::Value, m: &Mutation) {
    let mut all = Vec::new();
    nodes(doc, &mut Vec::new(), &mut all);
    let path = all[m.sel as usize % all.len()].clone();
    let r = m.r;
    let deep = || vec!["a"; 1 + r as usize % 200].join(".");
    let Some(node) = at(doc, &path) else { return };
    match m.op {
        0 => *node = toml::Value::Float(pick(&EXTREMES, r)),
        1 => *node = toml::Value::Integer(pick(&INTEGERS, r)),
        2 => *node = toml::Value::String(pick(&STRINGS, r).to_string()),
        3 => *node = toml::Value::String(if r % 2 == 0 { deep() } else { "x".repeat(r as usize % 3000) }),
        4 => {
            // Longer or shorter lists.
            if let toml::Value::Array(a) = node {
                if r % 3 == 0 {
                    a.clear();
                } else {
                    let extra = a.last().cloned().unwrap_or(toml::Value::Float(1.0));
                    a.extend(std::iter::repeat_n(extra, 1 + r as usize % 50));
                }
            }
        }
        5 => {
            if let Some((last, parent)) = path.split_last() {
                match at(doc, parent) {
                    Some(toml::Value::Table(t)) => {
                        t.remove(last);
                    }
                    Some(toml::Value::Array(a)) => {
                        if let Some(i) = last.strip_prefix('#').and_then(|i| i.parse::<usize>().ok()).filter(|i| *i < a.len()) {
                            a.remove(i);
                        }
                    }
                    _ => {}
                }
            }
        }
        6 => {
            // A known key with some value, in this table.
            if let toml::Value::Table(t) = node {
                let v = match r % 4 {
                    0 => toml::Value::Integer(pick(&INTEGERS, r / 4)),
                    1 => toml::Value::String(pick(&STRINGS, r / 4).to_string()),
                    2 => toml::Value::Array(vec![toml::Value::Float(pick(&EXTREMES, r / 4)); (r / 40) as usize % 4]),
                    _ => toml::Value::Table(toml::Table::new()),
                };
                t.insert(pick(&KEYS, r / 16).to_string(), v);
            }
        }
        7 => {
            // Change the type.
            *node = match &*node {
                toml::Value::Float(x) => toml::Value::String(x.to_string()),
                toml::Value::Integer(i) => toml::Value::Float(*i as f64 + 0.5),
                toml::Value::String(_) => toml::Value::Array(vec![]),
                toml::Value::Array(a) => a.first().cloned().unwrap_or(toml::Value::Boolean(true)),
                toml::Value::Table(_) => toml::Value::Integer(1),
                _ => toml::Value::Integer(1),
            }
        }
        8 => {
            // A deep or odd dotted key in a table (the `set` table's keys are paths).
            if let toml::Value::Table(t) = node {
                t.insert(if r % 2 == 0 { deep() } else { pick(&STRINGS, r).to_string() }, toml::Value::Float(1.0));
            }
        }
        _ => {
            // Huge counts.
            if let toml::Value::Table(t) = node {
                t.insert("count".into(), toml::Value::Integer(pick(&INTEGERS, r)));
            }
        }
    }
}

fn mutate_text(text: &mut String, m: &Mutation) {
    let lines: Vec<&str> = text.lines().collect();
    if lines.is_empty() {
        return;
    }
    match m.op % 4 {
        0 => {
            let i = m.r as usize % lines.len();
            let mut out: Vec<&str> = lines[..=i].to_vec();
            out.push(lines[i]);
            out.extend_from_slice(&lines[i + 1..]);
            *text = out.join("\n");
        }
        1 => {
            let mut cut = m.r as usize % (text.len() + 1);
            while !text.is_char_boundary(cut) {
                cut -= 1;
            }
            text.truncate(cut);
        }
        2 => {
            let n = 1 + m.r as usize % 3000;
            text.push_str(&format!("\n[set]\nx = {}1{}\n", "[".repeat(n), "]".repeat(n)));
        }
        _ => text.push_str(pick(&["\n[[axis]]\n", "\n[set]\n", "\n[base]\n", "\nmode = \"random\"\n", "\n[[axis]]\nkey = \"object.mass\"\nlinspace = [1, 2, 10000000]\n"], m.r)),
    }
}

fn sweep_case(n_seeds: usize) -> impl Strategy<Value = (usize, Vec<Mutation>)> {
    let m = (any::<u32>(), 0u8..14, any::<u32>()).prop_map(|(sel, op, r)| Mutation { sel, op, r });
    (0..n_seeds, prop::collection::vec(m, 1..4))
}

fn build_sweep(seed: &str, muts: &[Mutation]) -> String {
    let mut doc = toml::Value::Table(toml::from_str(seed).unwrap());
    let mut text_ops = Vec::new();
    for m in muts {
        if m.op >= 10 {
            text_ops.push(m);
        } else {
            mutate(&mut doc, m);
        }
    }
    let mut text = toml::to_string(&doc).unwrap_or_default();
    for m in text_ops {
        mutate_text(&mut text, m);
    }
    text
}

/// What a sweep-file case gave.
enum SweepOutcome {
    Refused,
    Planned { built: usize },
}

/// Read the sweep text as `chaindyn sweep` does and build its first and last variants.
fn plan_case(text: &str) -> Result<SweepOutcome, String> {
    let one = |e: &str, what: &str| if e.starts_with("fuzz.toml: ") && !e.contains('\n') { Ok(()) } else { Err(format!("{what}: not one line naming the file: {e:?}")) };
    match SweepPlan::from_text(text, "fuzz.toml", &sweeps_dir()) {
        Err(e) => one(&e, "the plan").map(|_| SweepOutcome::Refused),
        Ok(plan) => {
            if plan.len() == 0 || plan.len() > chaindyn_cli::sweep::spec::MAX_VARIANTS {
                return Err(format!("a plan of {} variants", plan.len()));
            }
            let _ = plan.columns();
            let mut built = 0;
            for i in [0, plan.len() - 1] {
                match plan.load(i) {
                    Ok(_) => built += 1,
                    Err(e) => one(&e, "a variant")?,
                }
            }
            Ok(SweepOutcome::Planned { built })
        }
    }
}

#[test]
fn mutated_sweep_files_are_a_plan_or_one_line() {
    let seeds = sweep_seeds();
    let n = cases(600);
    let mut runner = TestRunner::new_with_rng(Config { cases: n, failure_persistence: None, max_shrink_iters: 64, ..Config::default() }, fuzz::rng());
    let (refused, planned, built) = (Count::new(0usize), Count::new(0usize), Count::new(0usize));
    let peak = Count::new(0isize);
    let start = Instant::now();
    let result = runner.run(&sweep_case(seeds.len()), |(seed, muts)| {
        let text = build_sweep(&seeds[seed], &muts);
        let input = text.clone();
        let fail = |why: String| TestCaseError::fail(format!("{why}; input:\n{text}"));
        let got = fuzz::run_case("sweep-case.toml", &text, LIMITS, move || plan_case(&input)).map_err(fail)?;
        peak.set(peak.get().max(alloc::peak()));
        match got.map_err(fail)? {
            SweepOutcome::Refused => refused.set(refused.get() + 1),
            SweepOutcome::Planned { built: b } => {
                planned.set(planned.get() + 1);
                built.set(built.get() + b);
            }
        }
        Ok(())
    });
    let (refused, planned) = (refused.get(), planned.get());
    eprintln!("sweep files: {n} cases in {:.1} s: {refused} refused, {planned} planned ({} variants built); peak {} MiB live", start.elapsed().as_secs_f64(), built.get(), peak.get() >> 20);
    if let Err(e) = result {
        panic!("{e}");
    }
    assert!(refused > 0 && planned > 0, "the mutations never refuse or never plan: {refused}, {planned}");
}

// ---- Parquet parts and tables ----

/// The sweep of the Parquet cases (three variants, one of them failed: NaN figures, an error
/// text) and its rows.
fn table_sweep() -> (SweepPlan, Vec<Vec<Cell>>) {
    let text = "base = \"../lift.toml\"\n[set]\n\"simulation.duration\" = 0.02\n[[axis]]\nkey = \"simulation.integrator\"\nvalues = [\"rk4\", \"euler\", \"leapfrog\"]\n";
    let plan = SweepPlan::from_text(text, "table.toml", &sweeps_dir()).unwrap();
    let rows: Vec<Vec<Cell>> = (0..plan.len()).map(|i| plan.run_variant(i, None).unwrap()).collect();
    (plan, rows)
}

#[derive(Clone, Debug)]
enum Damage {
    /// Bit `1` of byte `0`, anywhere (a fraction of the length).
    Flips(Vec<(u32, u8)>),
    /// Flips in the footer.
    FooterFlips(Vec<(u32, u8)>),
    /// The file cut to this fraction.
    Truncate(u32),
    /// The `0`-th integer field of the footer set to `1`.
    FooterInt(u32, i64),
    /// The footer length set to this.
    FooterLen(u32),
    /// Bytes zeroed from a fraction, this many.
    Zero(u32, u16),
    /// Junk appended.
    Append(u16),
}

fn damage() -> impl Strategy<Value = Damage> {
    let flips = prop::collection::vec((any::<u32>(), 0u8..8), 1..4);
    prop_oneof![
        flips.clone().prop_map(Damage::Flips),
        flips.prop_map(Damage::FooterFlips),
        any::<u32>().prop_map(Damage::Truncate),
        (any::<u32>(), prop_oneof![Just(-1i64), Just(0), Just(1), Just(i64::MAX), Just(i64::MIN), Just(1 << 40), Just(i32::MAX as i64), Just(10_000_000), Just(3), Just(4)]).prop_map(|(i, v)| Damage::FooterInt(i, v)),
        any::<u32>().prop_map(Damage::FooterLen),
        (any::<u32>(), any::<u16>()).prop_map(|(a, n)| Damage::Zero(a, n)),
        any::<u16>().prop_map(Damage::Append),
    ]
}

fn frac(x: u32, n: usize) -> usize {
    (x as u64 * n as u64 / (u32::MAX as u64 + 1)) as usize
}

fn zigzag_varint(v: i64) -> Vec<u8> {
    let mut z = ((v << 1) ^ (v >> 63)) as u64;
    let mut out = Vec::new();
    loop {
        let b = (z & 0x7f) as u8;
        z >>= 7;
        if z == 0 {
            out.push(b);
            return out;
        }
        out.push(b | 0x80);
    }
}

fn apply(good: &[u8], d: &Damage) -> Vec<u8> {
    let mut b = good.to_vec();
    let n = b.len();
    let flen = u32::from_le_bytes(b[n - 8..n - 4].try_into().unwrap()) as usize;
    let fstart = n - 8 - flen;
    match d {
        Damage::Flips(f) => f.iter().for_each(|&(at, bit)| b[frac(at, n)] ^= 1 << bit),
        Damage::FooterFlips(f) => f.iter().for_each(|&(at, bit)| b[fstart + frac(at, flen + 8)] ^= 1 << bit),
        Damage::Truncate(at) => b.truncate(frac(*at, n)),
        Damage::FooterInt(k, v) => {
            // Integer fields of the compact protocol: a short header (delta, type i32 = 5 or
            // i64 = 6) and a varint.
            let heads: Vec<usize> = (fstart..n - 9).filter(|&i| matches!(b[i] & 0x0f, 5 | 6) && b[i] >> 4 != 0 && b[i + 1] & 0x80 == 0).collect();
            if !heads.is_empty() {
                let i = heads[*k as usize % heads.len()] + 1;
                let mut meta = b[fstart..n - 8].to_vec();
                let j = i - fstart;
                meta.splice(j..j + 1, zigzag_varint(*v));
                b.truncate(fstart);
                b.extend_from_slice(&meta);
                b.extend_from_slice(&(meta.len() as u32).to_le_bytes());
                b.extend_from_slice(b"PAR1");
            }
        }
        Damage::FooterLen(v) => {
            let v = if v % 2 == 0 { *v } else { (flen as u32).wrapping_add(v % 64).wrapping_sub(32) };
            b[n - 8..n - 4].copy_from_slice(&v.to_le_bytes());
        }
        Damage::Zero(at, k) => {
            let s = frac(*at, n);
            let e = (s + *k as usize % 64 + 1).min(n);
            b[s..e].iter_mut().for_each(|x| *x = 0);
        }
        Damage::Append(k) => b.extend(std::iter::repeat_n(0xA5u8, 1 + *k as usize % 4096)),
    }
    b
}

/// The reader's answer must be the table (bit for bit, if the bytes are unchanged) or one line
/// naming the file, and never a caught panic.
fn check_read(path: &Path, got: &Result<(table::Columns, Vec<Vec<Cell>>), String>, unchanged: bool, rows: &[Vec<Cell>]) -> Result<(), String> {
    match got {
        Ok((_, r)) => {
            if unchanged && !(r.len() == rows.len() && r.iter().zip(rows).all(|(a, b)| a.iter().zip(b).all(|(x, y)| x.same(y)))) {
                return Err("the undamaged table read otherwise".into());
            }
            if r.len() > rows.len() {
                return Err(format!("{} rows read from a table of {}", r.len(), rows.len()));
            }
            Ok(())
        }
        Err(e) => {
            if unchanged {
                return Err(format!("the undamaged table refused: {e}"));
            }
            if !e.starts_with(&format!("'{}'", path.display())) || e.contains('\n') {
                return Err(format!("not one line naming the file: {e:?}"));
            }
            Ok(())
        }
    }
}

#[test]
fn damaged_tables_read_as_the_table_or_one_line() {
    let (plan, rows) = table_sweep();
    let dir = tempfile::tempdir().unwrap();
    let good = table::encode(Path::new("t"), &plan.columns(), &rows).unwrap();
    let n = cases(600);
    let mut runner = TestRunner::new_with_rng(Config { cases: n, failure_persistence: None, max_shrink_iters: 64, ..Config::default() }, fuzz::rng());
    let (read, refused, contained) = (Count::new(0usize), Count::new(0usize), Count::new(0usize));
    let start = Instant::now();
    let path = dir.path().join("t.parquet");
    let result = runner.run(&damage(), |d| {
        let bytes = apply(&good, &d);
        std::fs::write(&path, &bytes).unwrap();
        let (p, unchanged, want) = (path.clone(), bytes == good, rows.clone());
        let fail = |why: String| TestCaseError::fail(format!("{why}; damage: {d:?}"));
        let got = fuzz::run_case("sweep-table.parquet.txt", &format!("{d:?}"), LIMITS, move || {
            let got = table::read_any(&p);
            check_read(&p, &got, unchanged, &want).map(|_| got.as_ref().map_or_else(|e| if e.contains("do not decode") { 2 } else { 1 }, |_| 0))
        })
        .map_err(fail)?
        .map_err(fail)?;
        match got {
            0 => read.set(read.get() + 1),
            k => {
                refused.set(refused.get() + 1);
                contained.set(contained.get() + usize::from(k == 2));
            }
        }
        Ok(())
    });
    let (read, refused) = (read.get(), refused.get());
    eprintln!("tables: {n} cases in {:.1} s: {read} read, {refused} refused ({} of them pages the decoder tripped on, its panic caught)", start.elapsed().as_secs_f64(), contained.get());
    if let Err(e) = result {
        panic!("{e}");
    }
    assert!(refused > n as usize / 2, "most damage is seen: {refused} of {n}");
}

#[test]
fn the_footer_check_passes_the_table_and_refuses_damage_in_one_line() {
    // `table::check_file` (the structure check the Python extension runs before pyarrow reads
    // a table) passes the table and refuses damage in one line naming the file (stricter than
    // the `parquet` crate's footer parser, it may refuse a flip that crate reads past); the
    // tables pyarrow writes are covered by the Python tests.
    let (plan, rows) = table_sweep();
    let dir = tempfile::tempdir().unwrap();
    let good = table::encode(Path::new("t"), &plan.columns(), &rows).unwrap();
    let path = dir.path().join("t.parquet");
    std::fs::write(&path, &good).unwrap();
    table::check_file(&path, rows.len()).unwrap();
    let e = table::check_file(&path, rows.len() - 1).unwrap_err();
    assert!(e.contains(&format!("it claims {} rows, expected at most {}", rows.len(), rows.len() - 1)), "{e}");
    let n = cases(300);
    let mut runner = TestRunner::new_with_rng(Config { cases: n, failure_persistence: None, max_shrink_iters: 64, ..Config::default() }, fuzz::rng());
    let refused = Count::new(0usize);
    let result = runner.run(&damage(), |d| {
        let bytes = apply(&good, &d);
        std::fs::write(&path, &bytes).unwrap();
        let p = path.clone();
        let fail = |why: String| TestCaseError::fail(format!("{why}; damage: {d:?}"));
        let checked = fuzz::run_case("sweep-table-check.parquet.txt", &format!("{d:?}"), LIMITS, move || {
            match table::check_file(&p, table::MAX_ROWS) {
                Err(e) if !e.starts_with(&format!("'{}'", p.display())) || e.contains('\n') => Err(format!("not one line naming the file: {e:?}")),
                checked => Ok(checked.is_err()),
            }
        })
        .map_err(fail)?
        .map_err(fail)?;
        refused.set(refused.get() + usize::from(checked));
        Ok(())
    });
    if let Err(e) = result {
        panic!("{e}");
    }
    assert!(refused.get() > n as usize / 4, "the check sees much of the damage: {} of {n}", refused.get());
}

#[test]
fn a_resume_never_takes_a_row_from_a_damaged_part() {
    let (plan, rows) = table_sweep();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    drop(SweepDir::open(&out, &plan).unwrap());
    let good = table::encode(Path::new("t"), &plan.columns(), &rows).unwrap();
    let n = cases(200);
    let mut runner = TestRunner::new_with_rng(Config { cases: n, failure_persistence: None, max_shrink_iters: 32, ..Config::default() }, fuzz::rng());
    let (set_aside, kept, rehashed) = (Count::new(0usize), Count::new(0usize), Count::new(0usize));
    let start = Instant::now();
    let plan = std::sync::Arc::new(plan);
    let result = runner.run(&(damage(), any::<bool>()), |(d, hash_the_damage)| {
        let bytes = apply(&good, &d);
        let parts = out.join("parts");
        for e in std::fs::read_dir(&parts).unwrap() {
            std::fs::remove_file(e.unwrap().path()).unwrap();
        }
        let part = parts.join("part-000000.parquet");
        std::fs::write(&part, &bytes).unwrap();
        // The hash as written (the damage came after), or of the damaged bytes (the reader
        // alone then stands between the damage and the table).
        let hash = table::hash(if hash_the_damage { &bytes } else { &good });
        std::fs::write(parts.join("part-000000.parquet.xxh3"), format!("{hash}\n")).unwrap();
        let (o, p, want, unchanged) = (out.clone(), plan.clone(), rows.clone(), bytes == good);
        let fail = |why: String| TestCaseError::fail(format!("{why}; damage: {d:?}, hash of the damage: {hash_the_damage}"));
        let got = fuzz::run_case("sweep-part.parquet.txt", &format!("{d:?}"), LIMITS, move || {
            let dir = SweepDir::open(&o, &p).map_err(|e| format!("open: {e}"))?;
            let got = dir.rows().map_err(|e| format!("rows: {e}"))?;
            if unchanged && got.len() != want.len() {
                return Err("the undamaged part was not taken".to_string());
            }
            if !hash_the_damage && !unchanged && !got.is_empty() {
                return Err(format!("{} rows taken from a damaged part", got.len()));
            }
            if !hash_the_damage && !got.iter().all(|r| want.iter().any(|w| w.iter().zip(r).all(|(x, y)| x.same(y)))) {
                return Err("a row that is not the part's".into());
            }
            Ok(got.len())
        })
        .map_err(fail)?
        .map_err(fail)?;
        let aside = out.join("parts/part-000000.parquet.damaged").exists();
        match (aside, got) {
            (true, 0) => set_aside.set(set_aside.get() + 1),
            (false, k) if k == rows.len() => {
                kept.set(kept.get() + 1);
                rehashed.set(rehashed.get() + usize::from(hash_the_damage && bytes != good));
            }
            (a, k) => return Err(fail(format!("set aside: {a}, {k} rows taken"))),
        }
        Ok(())
    });
    let (set_aside, kept, rehashed) = (set_aside.get(), kept.get(), rehashed.get());
    eprintln!("resumes: {n} cases in {:.1} s: {set_aside} parts set aside, {kept} taken ({rehashed} of them damaged under a matching hash, read as a table)", start.elapsed().as_secs_f64());
    if let Err(e) = result {
        panic!("{e}");
    }
    assert!(set_aside > 0 && kept > 0);
}
