//! Mutation fuzzing of URDF loading (proptest, stable Rust).
//!
//! Seeds: the shipped `models/*.urdf` and a few small generated chains. Each case applies up
//! to four mutations (byte and token flips, numbers replaced by extreme values, elements
//! deleted, duplicated or nested, attributes removed, name collisions, parent links rewired
//! into cycles, truncation, deep nesting), in one case of eight replaces a number of the
//! `ArmOptions` (poses, locked values, gravity) by an extreme value, and loads the result; when a model results, one
//! forward-dynamics call at the neutral configuration must give finite accelerations or an
//! error. Each case runs on its own thread under a 5 s timeout and a 512 MiB cap on the live
//! bytes it allocates (a counting global allocator: a case thread that passes the cap is
//! frozen before the allocation, and the test fails naming the input). Loading must never
//! panic, hang or exceed the cap, and every error is one line.
//!
//! The normal run has a fixed seed and `DEFAULT_CASES` cases, `CHAINDYN_LONG=1` runs
//! `LONG_CASES` (the count rule of [`crate::fuzz::cases`]). A longer run:
//! `CHAINDYN_FUZZ_CASES=200000 cargo test --release -p chaindyn --test integration fuzz_urdf -- --nocapture`
//! (`CHAINDYN_FUZZ_SEED=<u64>` draws another sequence). The input of the case being run is
//! kept in `$TMPDIR/chaindyn-fuzz-urdf-case.urdf`, so that even a crash of the whole process
//! (which no in-process guard can catch) leaves the offending input behind.

use chaindyn::{algorithms, ArmOptions, Data, Model, ModelError};
use proptest::prelude::*;
use proptest::test_runner::{Config, TestCaseError, TestRunner};
use std::collections::BTreeMap;
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// Cases of the normal suite.
const DEFAULT_CASES: u32 = 1_500;
/// Cases with `CHAINDYN_LONG=1`.
const LONG_CASES: u32 = 60_000;
const TIMEOUT: Duration = Duration::from_secs(5);
const MEMORY_CAP: isize = 512 << 20;

use crate::alloc;
use crate::fuzz;

// ---- Seeds. ----

struct Seed {
    name: &'static str,
    xml: String,
    opts: ArmOptions,
}

/// A small chain: `n` movable joints of the given kinds, a fixed tool, a locked side branch
/// on the first body, a movable joint hanging from the base.
fn chain(kinds: &[&str], quat: bool) -> String {
    let inertial = |k: usize| {
        format!(
            "<inertial><origin xyz=\"0.0{k} 0 0.1\" rpy=\"0.1 0 0.{k}\"/><mass value=\"1.{k}\"/><inertia ixx=\"0.02\" ixy=\"0.001\" ixz=\"0\" iyy=\"0.03\" iyz=\"0\" izz=\"0.025\"/></inertial>"
        )
    };
    let head = if quat { "<robot name=\"gen\" version=\"1.1\">\n" } else { "<robot name=\"gen\">\n" };
    let mut s = String::from(head);
    s += "<link name=\"base\"/>\n";
    for k in 0..kinds.len() {
        s += &format!("<link name=\"l{k}\">{}</link>\n", inertial(k));
    }
    s += "<link name=\"tool\"/>\n<link name=\"side\">";
    s += &inertial(7);
    s += "</link>\n<link name=\"pan\"/>\n";
    for (k, kind) in kinds.iter().enumerate() {
        let parent = if k == 0 { "base".to_string() } else { format!("l{}", k - 1) };
        let origin = if quat && k == 1 { "xyz=\"0 0.1 0.2\" quat_xyzw=\"0 0.38268343 0 0.92387953\"".to_string() } else { format!("xyz=\"0 0.1 0.2\" rpy=\"0 0.{k} 0\"") };
        s += &format!(
            "<joint name=\"j{k}\" type=\"{kind}\"><parent link=\"{parent}\"/><child link=\"l{k}\"/><origin {origin}/><axis xyz=\"0 {} 1\"/><limit lower=\"-2\" upper=\"2\" effort=\"50\" velocity=\"3\"/><dynamics damping=\"0.1\" friction=\"0.01\"/></joint>\n",
            k % 2
        );
    }
    let last = kinds.len() - 1;
    s += &format!("<joint name=\"tool_joint\" type=\"fixed\"><parent link=\"l{last}\"/><child link=\"tool\"/><origin xyz=\"0 0 0.1\"/></joint>\n");
    s += "<joint name=\"side_joint\" type=\"revolute\"><parent link=\"l0\"/><child link=\"side\"/><origin xyz=\"0.1 0 0\"/><axis xyz=\"1 0 0\"/><limit lower=\"-1\" upper=\"1\" effort=\"1\" velocity=\"1\"/></joint>\n";
    s += "<joint name=\"pan_joint\" type=\"continuous\"><parent link=\"base\"/><child link=\"pan\"/><axis xyz=\"0 0 1\"/></joint>\n";
    s += "</robot>\n";
    s
}

fn seeds() -> Vec<Seed> {
    let lock_side = || ArmOptions::new("tool").lock("side_joint", 0.3);
    vec![
        Seed {
            name: "panda.urdf",
            xml: include_str!("../../models/panda.urdf").to_string(),
            opts: ArmOptions::new("panda_hand").lock("panda_finger_joint1", 0.02).lock("panda_finger_joint2", 0.02),
        },
        Seed { name: "ur5.urdf", xml: include_str!("../../models/ur5.urdf").to_string(), opts: ArmOptions::new("ee_link") },
        Seed { name: "spring_plate.urdf", xml: include_str!("../../models/spring_plate.urdf").to_string(), opts: ArmOptions::new("plate_surface") },
        Seed { name: "chain(revolute)", xml: chain(&["revolute"], false), opts: lock_side() },
        Seed { name: "chain(revolute, prismatic, continuous)", xml: chain(&["revolute", "prismatic", "continuous"], false), opts: lock_side() },
        Seed { name: "chain(quat_xyzw)", xml: chain(&["continuous", "revolute", "prismatic", "revolute"], true), opts: lock_side() },
    ]
}

// ---- Mutations. ----

const EXTREMES: &[&str] = &[
    "nan", "NaN", "inf", "-inf", "infinity", "1e308", "-1e308", "1.7976931348623157e308", "0", "-0", "1e-320", "5e-324", "1e-300",
    "99999999999999999999999999", "-99999999999999999999999999", "1e12", "1.0000001e12", "-1e12", "1e13", "1e-12", "9e-13", "-1", "-5",
    "1e200", "-1e-320", "", "x", "1 2", "0x10",
];

#[derive(Clone, Debug)]
enum Mutation {
    /// Replace the byte at (fraction) `at` by `byte`.
    ByteFlip { at: u32, byte: u8 },
    /// Replace the `k`-th whitespace-separated token by the `m`-th.
    TokenFlip { k: u32, m: u32 },
    /// Replace the `k`-th number by an extreme value.
    Number { k: u32, value: usize },
    /// Replace every number of the `k`-th attribute by the same extreme value.
    Attribute { k: u32, value: usize },
    /// Delete / duplicate the `k`-th element.
    DeleteElement { k: u32 },
    DuplicateElement { k: u32 },
    /// Wrap the `k`-th element in `depth` levels of `<w>`.
    Nest { k: u32, depth: u32 },
    /// Remove the `k`-th attribute.
    RemoveAttribute { k: u32 },
    /// Give the `k`-th `name` attribute the value of the `m`-th.
    NameCollision { k: u32, m: u32 },
    /// Set the `k`-th `<parent link>` to the `m`-th `<child link>` (cycles, several parents).
    Rewire { k: u32, m: u32 },
    /// Cut the text at (fraction) `at`.
    Truncate { at: u32 },
    /// Insert `depth` nested elements at (fraction) `at`.
    DeepInsert { at: u32, depth: u32 },
}

fn mutation() -> impl Strategy<Value = Mutation> {
    let ix = any::<u32>();
    prop_oneof![
        1 => (ix, any::<u8>()).prop_map(|(at, byte)| Mutation::ByteFlip { at, byte }),
        1 => (ix, ix).prop_map(|(k, m)| Mutation::TokenFlip { k, m }),
        4 => (ix, 0..EXTREMES.len()).prop_map(|(k, value)| Mutation::Number { k, value }),
        2 => (ix, 0..EXTREMES.len()).prop_map(|(k, value)| Mutation::Attribute { k, value }),
        1 => ix.prop_map(|k| Mutation::DeleteElement { k }),
        1 => ix.prop_map(|k| Mutation::DuplicateElement { k }),
        1 => (ix, prop_oneof![1u32..8, 90u32..110, 1000u32..20000]).prop_map(|(k, depth)| Mutation::Nest { k, depth }),
        1 => ix.prop_map(|k| Mutation::RemoveAttribute { k }),
        1 => (ix, ix).prop_map(|(k, m)| Mutation::NameCollision { k, m }),
        2 => (ix, ix).prop_map(|(k, m)| Mutation::Rewire { k, m }),
        1 => ix.prop_map(|at| Mutation::Truncate { at }),
        1 => (ix, prop_oneof![1u32..8, 95u32..105, 10_000u32..20_000]).prop_map(|(at, depth)| Mutation::DeepInsert { at, depth }),
    ]
}

fn pick(k: u32, n: usize) -> Option<usize> {
    (n > 0).then(|| k as usize % n)
}

fn frac(at: u32, n: usize) -> usize {
    ((at as u64 * n as u64) >> 32) as usize
}

fn floor_char(s: &str, mut i: usize) -> usize {
    while i > 0 && !s.is_char_boundary(i) {
        i -= 1;
    }
    i
}

/// Byte ranges of the numbers in the text (a sign, digits, '.', exponent).
fn numbers(s: &str) -> Vec<(usize, usize)> {
    let b = s.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        let starts = b[i].is_ascii_digit() || ((b[i] == b'-' || b[i] == b'.') && b.get(i + 1).is_some_and(|c| c.is_ascii_digit()));
        let prev_ok = i == 0 || !(b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'_');
        if starts && prev_ok {
            let a = i;
            i += 1;
            while i < b.len() && (b[i].is_ascii_digit() || matches!(b[i], b'.' | b'e' | b'E' | b'-' | b'+')) {
                i += 1;
            }
            out.push((a, i));
        } else {
            i += 1;
        }
    }
    out
}

/// `(name start, value start, value end)` of every `name="value"` attribute.
fn attributes(s: &str) -> Vec<(usize, usize, usize)> {
    let b = s.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while let Some(p) = s[i..].find("=\"").map(|p| p + i) {
        let mut a = p;
        while a > 0 && (b[a - 1].is_ascii_alphanumeric() || b[a - 1] == b'_') {
            a -= 1;
        }
        let Some(e) = s[p + 2..].find('"').map(|e| e + p + 2) else { break };
        out.push((a, p + 2, e));
        i = e + 1;
    }
    out
}

/// Byte range of every element (start tag to its end tag or `/>`), by tag counting.
fn elements(s: &str) -> Vec<(usize, usize)> {
    let b = s.as_bytes();
    let mut out = Vec::new();
    let mut open: Vec<usize> = Vec::new();
    let mut i = 0;
    while let Some(p) = s[i..].find('<').map(|p| p + i) {
        let Some(e) = s[p..].find('>').map(|e| e + p) else { break };
        match b.get(p + 1) {
            Some(b'/') => {
                if let Some(a) = open.pop() {
                    out.push((a, e + 1));
                }
            }
            Some(b'!') | Some(b'?') => {}
            _ if b[e - 1] == b'/' => out.push((p, e + 1)),
            _ => open.push(p),
        }
        i = e + 1;
    }
    out.sort();
    out
}

fn values_of(s: &str, pattern: &str) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut i = 0;
    while let Some(p) = s[i..].find(pattern).map(|p| p + i + pattern.len()) {
        let Some(e) = s[p..].find('"').map(|e| e + p) else { break };
        out.push((p, e));
        i = e;
    }
    out
}

fn apply(s: &mut String, m: &Mutation) {
    let n = s.len();
    match *m {
        Mutation::ByteFlip { at, byte } => {
            if n > 0 {
                let mut bytes = std::mem::take(s).into_bytes();
                bytes[frac(at, n)] = byte;
                *s = String::from_utf8_lossy(&bytes).into_owned();
            }
        }
        Mutation::TokenFlip { k, m } => {
            let toks: Vec<(usize, usize)> = s
                .split_whitespace()
                .map(|t| {
                    let a = t.as_ptr() as usize - s.as_ptr() as usize;
                    (a, a + t.len())
                })
                .collect();
            if let (Some(k), Some(m)) = (pick(k, toks.len()), pick(m, toks.len())) {
                let with = s[toks[m].0..toks[m].1].to_string();
                s.replace_range(toks[k].0..toks[k].1, &with);
            }
        }
        Mutation::Number { k, value } => {
            let nums = numbers(s);
            if let Some(k) = pick(k, nums.len()) {
                s.replace_range(nums[k].0..nums[k].1, EXTREMES[value]);
            }
        }
        Mutation::Attribute { k, value } => {
            let attrs = attributes(s);
            if let Some(k) = pick(k, attrs.len()) {
                let (_, a, e) = attrs[k];
                let mut v = s[a..e].to_string();
                for &(x, y) in numbers(&v).iter().rev() {
                    v.replace_range(x..y, EXTREMES[value]);
                }
                s.replace_range(a..e, &v);
            }
        }
        Mutation::DeleteElement { k } => {
            let els = elements(s);
            if let Some(k) = pick(k, els.len()) {
                s.replace_range(els[k].0..els[k].1, "");
            }
        }
        Mutation::DuplicateElement { k } => {
            let els = elements(s);
            if let Some(k) = pick(k, els.len()) {
                let el = s[els[k].0..els[k].1].to_string();
                s.insert_str(els[k].1, &el);
            }
        }
        Mutation::Nest { k, depth } => {
            let els = elements(s);
            if let Some(k) = pick(k, els.len()) {
                s.insert_str(els[k].1, &"</w>".repeat(depth as usize));
                s.insert_str(els[k].0, &"<w>".repeat(depth as usize));
            }
        }
        Mutation::RemoveAttribute { k } => {
            let attrs = attributes(s);
            if let Some(k) = pick(k, attrs.len()) {
                let (a, _, e) = attrs[k];
                s.replace_range(a..e + 1, "");
            }
        }
        Mutation::NameCollision { k, m } => {
            let names = values_of(s, "name=\"");
            if let (Some(k), Some(m)) = (pick(k, names.len()), pick(m, names.len())) {
                let with = s[names[m].0..names[m].1].to_string();
                s.replace_range(names[k].0..names[k].1, &with);
            }
        }
        Mutation::Rewire { k, m } => {
            let parents = values_of(s, "<parent link=\"");
            let children = values_of(s, "<child link=\"");
            if let (Some(k), Some(m)) = (pick(k, parents.len()), pick(m, children.len())) {
                let with = s[children[m].0..children[m].1].to_string();
                s.replace_range(parents[k].0..parents[k].1, &with);
            }
        }
        Mutation::Truncate { at } => {
            let at = floor_char(s, frac(at, n));
            s.truncate(at);
        }
        Mutation::DeepInsert { at, depth } => {
            let at = floor_char(s, frac(at, n));
            let d = depth as usize;
            s.insert_str(at, &format!("{}{}", "<d>".repeat(d), "</d>".repeat(d)));
        }
    }
}

/// Extreme values for the numbers of [`ArmOptions`].
const EXTREME_F64: &[f64] = &[f64::NAN, f64::INFINITY, -f64::INFINITY, 1e308, -1e308, 1e200, 1e13, 1e12, -1e12, 1e-320, -0.0, 0.0, 5e-324];

/// Replace one number of the options (`field` picks a base or tool translation or rotation
/// entry, a locked value or a gravity component) by an extreme value.
fn mutate_options(opts: &mut ArmOptions, field: usize, value: usize) {
    let v = EXTREME_F64[value % EXTREME_F64.len()];
    match field % 6 {
        0 => opts.base_pose.translation[field / 6 % 3] = v,
        1 => opts.tool_pose.translation[field / 6 % 3] = v,
        2 => opts.base_pose.rotation[(field / 6 % 3, field / 18 % 3)] = v,
        3 => opts.tool_pose.rotation[(field / 6 % 3, field / 18 % 3)] = v,
        4 => opts.gravity[field / 6 % 3] = v,
        _ => {
            let n = opts.locked.len();
            if n > 0 {
                opts.locked[field / 6 % n].1 = v;
            }
        }
    }
}

// ---- Running one case. ----

#[derive(Debug)]
enum Outcome {
    Loaded,
    Refused(String),
}

/// Load, and run forward dynamics at neutral on a model. `Err` is a broken promise.
fn evaluate(xml: &str, opts: &ArmOptions) -> Result<Outcome, String> {
    match Model::from_urdf_str(xml, opts) {
        Ok(model) => {
            let mut data = Data::new(&model);
            let q = model.neutral();
            let zeros = vec![0.0; model.dof()];
            if q.iter().any(|v| !v.is_finite()) {
                return Err(format!("neutral configuration is not finite: {q:?}"));
            }
            match algorithms::forward_dynamics(&model, &mut data, &q, &zeros, &zeros) {
                Ok(qdd) if qdd.iter().all(|v| v.is_finite()) => Ok(Outcome::Loaded),
                Ok(qdd) => Err(format!("forward dynamics at neutral returned non-finite accelerations {:?} without an error", qdd.as_slice())),
                Err(_) => Ok(Outcome::Loaded),
            }
        }
        Err(e) => {
            let msg = e.to_string();
            if msg.is_empty() || msg.contains('\n') {
                return Err(format!("the error is not one line: {msg:?}"));
            }
            let variant = format!("{e:?}");
            let variant = variant.split([' ', '(', '{']).next().unwrap_or("").to_string();
            if matches!(e, ModelError::Parse { .. }) {
                return Ok(Outcome::Refused("Parse".into()));
            }
            Ok(Outcome::Refused(variant))
        }
    }
}

const LIMITS: fuzz::Limits = fuzz::Limits { timeout: TIMEOUT, memory: MEMORY_CAP, stack: 1 << 20 };

/// Run one case on its own thread under the timeout and the memory cap.
fn run_case(xml: String, opts: ArmOptions) -> Result<Outcome, String> {
    let input = xml.clone();
    fuzz::run_case("urdf-case.urdf", &input, LIMITS, move || evaluate(&xml, &opts)).and_then(|r| r)
}

#[derive(Default)]
struct Tally {
    cases: u64,
    loaded: u64,
    refused: BTreeMap<String, u64>,
    max_peak: isize,
    slowest: Duration,
}

#[test]
fn seeds_load_unmutated() {
    for seed in seeds() {
        match run_case(seed.xml.clone(), seed.opts.clone()) {
            Ok(Outcome::Loaded) => {}
            other => panic!("seed {} does not load: {other:?}", seed.name),
        }
    }
}

#[test]
fn mutated_urdfs_load_or_give_one_clear_error() {
    let cases = fuzz::cases(DEFAULT_CASES, LONG_CASES);
    let rng = fuzz::rng();
    let config = Config { cases, failure_persistence: None, max_shrink_iters: 0, ..Config::default() };
    let mut runner = TestRunner::new_with_rng(config, rng);
    let seeds = seeds();
    let tally = Mutex::new(Tally::default());
    // One case in eight also (or only) breaks a number of the options.
    let option_change = prop_oneof![7 => Just(None), 1 => (0..54usize, 0..EXTREME_F64.len()).prop_map(Some)];
    let strategy = (0..seeds.len(), prop::collection::vec(mutation(), 0..=4), option_change);
    let result = runner.run(&strategy, |(s, mutations, option_change)| {
        let seed = &seeds[s];
        let mut xml = seed.xml.clone();
        for m in &mutations {
            apply(&mut xml, m);
        }
        let mut opts = seed.opts.clone();
        if let Some((field, value)) = option_change {
            mutate_options(&mut opts, field, value);
        }
        let t0 = Instant::now();
        let outcome = run_case(xml.clone(), opts.clone());
        let dt = t0.elapsed();
        let mut t = tally.lock().unwrap_or_else(|p| p.into_inner());
        t.cases += 1;
        t.max_peak = t.max_peak.max(alloc::peak());
        t.slowest = t.slowest.max(dt);
        match outcome {
            Ok(Outcome::Loaded) => t.loaded += 1,
            Ok(Outcome::Refused(v)) => *t.refused.entry(v).or_default() += 1,
            Err(why) => {
                let shown: String = if xml.len() > 4000 { format!("{}… ({} bytes)", &xml[..floor_char(&xml, 4000)], xml.len()) } else { xml.clone() };
                return Err(TestCaseError::fail(format!("seed {} with {mutations:?}, options {opts:?}: {why}\n--- input ---\n{shown}\n---", seed.name)));
            }
        }
        Ok(())
    });
    let t = tally.into_inner().unwrap_or_else(|p| p.into_inner());
    eprintln!(
        "fuzz_urdf: {} cases, {} loaded, {} refused; largest live memory of a case {:.1} MiB; slowest case {:?}",
        t.cases,
        t.loaded,
        t.refused.values().sum::<u64>(),
        t.max_peak as f64 / (1 << 20) as f64,
        t.slowest
    );
    for (variant, count) in &t.refused {
        eprintln!("  {variant}: {count}");
    }
    if let Err(e) = result {
        panic!("{e}");
    }
    assert!(t.loaded > 0 && t.refused.len() > 5, "the mutations should both keep and break models");
}

#[test]
fn the_harness_reports_panics_hangs_and_memory_past_the_cap() {
    // A generous timeout for the cases that must not be taken for a hang (a panic's backtrace,
    // or zeroing 48 MiB, can take longer than 300 ms on a loaded machine), a short one for the
    // hang.
    let limits = fuzz::Limits { timeout: Duration::from_secs(10), memory: 64 << 20, stack: 1 << 20 };
    let short = fuzz::Limits { timeout: Duration::from_millis(300), ..limits };
    assert_eq!(fuzz::run_case("harness-check", "ok", limits, || 7), Ok(7));
    let panicked = fuzz::run_case("harness-check", "panic", limits, || -> u8 { panic!("boom {}", 1) });
    assert_eq!(panicked, Err("panicked: boom 1".to_string()));
    let hang = fuzz::run_case("harness-check", "hang", short, || std::thread::sleep(Duration::from_secs(2)));
    assert!(hang.as_ref().is_err_and(|e| e.contains("did not finish")), "{hang:?}");
    // A case that holds more than its cap is frozen and reported (its thread is left asleep).
    let hog = fuzz::run_case("harness-check", "hog", limits, || vec![1u8; 128 << 20].len());
    assert_eq!(hog, Err("allocated more than 64 MiB of live memory".to_string()));
    // Freed memory is given back: many small cases of 48 MiB each stay within a 64 MiB cap.
    for _ in 0..3 {
        assert_eq!(fuzz::run_case("harness-check", "churn", limits, || (0..4).map(|_| vec![1u8; 12 << 20].len()).sum::<usize>()), Ok(48 << 20));
    }
    let _ = std::fs::remove_file(fuzz::case_file("harness-check"));
}
