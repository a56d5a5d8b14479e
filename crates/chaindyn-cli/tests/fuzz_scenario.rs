//! Mutation fuzzing of the scenario loaders (proptest). The seeds are the shipped
//! `examples/*.toml` (and two environment variants of the contact example); each case applies a
//! few mutations — numbers replaced by extremes (`nan`, `inf`, `-inf`, 1e308, −1, 0, 1e-300 …),
//! arrays lengthened or shortened, keys and tables deleted, duplicated or added, types changed,
//! bad names and kinds inserted, lines duplicated, the text truncated — and runs the loader and,
//! when the scenario loads, a few simulation steps. Each case runs on its own thread with a
//! timeout, under a memory cap enforced by a counting allocator; a case fails on a panic, a
//! hang, memory past the cap, or an error that is not one line naming the file. The input of
//! the case being run is kept in `$TMPDIR/chaindyn-fuzz-scenario-case.toml`.
//!
//! The normal suite runs `DEFAULT_CASES` cases from a fixed seed (a few seconds);
//! `CHAINDYN_LONG=1` runs `LONG_CASES`, `CHAINDYN_FUZZ_CASES=<n>` any number (the count rule of
//! [`crate::fuzz::cases`]; `CHAINDYN_FUZZ_SEED=<u64>` draws another sequence).

use chaindyn_cli::{contact_scenario, scenario};
use proptest::prelude::*;
use proptest::test_runner::{Config, TestCaseError, TestRunner};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

/// The live bytes the thread of a case may hold.
const MEMORY_CAP: isize = 512 << 20;
/// The time a case may take (a load and a few steps take milliseconds).
const CASE_TIMEOUT: Duration = Duration::from_secs(20);
/// Cases of the normal suite.
const DEFAULT_CASES: u32 = 5_000;
/// Cases with `CHAINDYN_LONG=1`.
const LONG_CASES: u32 = 250_000;
/// Simulation steps run for each scenario that loads.
const STEPS: usize = 4;

// The shared harness of the fuzzers (the case runner; the allocator that caps a case's live
// bytes is the test binary's).
use crate::fuzz;

const LIMITS: fuzz::Limits = fuzz::Limits { timeout: CASE_TIMEOUT, memory: MEMORY_CAP, stack: 2 << 20 };

// ---- seeds and mutations ----

fn examples() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples")
}

fn seeds() -> Vec<(String, String)> {
    let mut seeds: Vec<(String, String)> = std::fs::read_dir(examples())
        .unwrap()
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .map(|p| (p.file_name().unwrap().to_string_lossy().to_string(), std::fs::read_to_string(&p).unwrap()))
        .collect();
    seeds.sort();
    assert!(seeds.len() >= 6, "the shipped examples are the seeds: {seeds:?}");
    // The contact example with a free body and with a fixed environment.
    let plate = seeds.iter().find(|(n, _)| n == "plate_circle.toml").unwrap().1.clone();
    let mut t: toml::Table = toml::from_str(&plate).unwrap();
    let env = t["environment"].as_table_mut().unwrap();
    for k in ["model", "tip", "stiffness"] {
        env.remove(k);
    }
    let mut fixed = t.clone();
    fixed["environment"].as_table_mut().unwrap().insert("kind".into(), "fixed".into());
    seeds.push(("fixed_env".into(), toml::to_string(&fixed).unwrap()));
    let env = t["environment"].as_table_mut().unwrap();
    env.insert("kind".into(), "free_body".into());
    env.insert("mass".into(), 3.0.into());
    env.insert("size".into(), toml::Value::Array(vec![0.4.into(), 0.4.into(), 0.05.into()]));
    seeds.push(("free_body_env".into(), toml::to_string(&t).unwrap()));
    seeds
}

const EXTREMES: [f64; 14] = [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 1e308, -1e308, -1.0, 0.0, 1e-300, -1e-300, 5e-324, 1e13, 1e12, -1e12, 1e6];
const INTEGERS: [i64; 6] = [0, -1, 1, i64::MAX, i64::MIN, 1_000_000_000_000];
const SCALES: [f64; 6] = [1e6, -1.0, 1e-6, 10.0, 0.1, 1.0 + 1e-9];
const STRINGS: [&str; 32] = [
    "", " ", "a\nb", "a/../b", "evil\u{202E}txt", "\u{200B}", "tab\t", "panda", "ur5", "rk4", "euler", "circle", "surface", "world", "step", "ramp", "hold",
    "sinusoid", "minimum_jerk", "passive", "free_body", "fixed", "point", "face", "spring_plate", "bilateral", "joints", "object", "panda_link3", "panda_hand",
    "../models/panda.urdf", "no_such.urdf",
];
const KEYS: [&str; 24] = [
    "max_steps", "max_log_messages", "inertia", "size", "mass", "rest", "damping", "wrench", "newtons", "at", "start", "before", "after", "c1", "frequency",
    "phase", "urdf", "model", "base", "name", "duration", "kind", "posture_kp", "stiffness",
];

#[derive(Clone, Debug)]
enum Seg {
    Key(String),
    Index(usize),
}

fn paths(v: &toml::Value, here: &mut Vec<Seg>, out: &mut Vec<Vec<Seg>>) {
    out.push(here.clone());
    match v {
        toml::Value::Table(t) => {
            for (k, x) in t {
                here.push(Seg::Key(k.clone()));
                paths(x, here, out);
                here.pop();
            }
        }
        toml::Value::Array(a) => {
            for (i, x) in a.iter().enumerate() {
                here.push(Seg::Index(i));
                paths(x, here, out);
                here.pop();
            }
        }
        _ => {}
    }
}

fn at<'a>(v: &'a mut toml::Value, path: &[Seg]) -> Option<&'a mut toml::Value> {
    let mut v = v;
    for s in path {
        v = match (s, v) {
            (Seg::Key(k), toml::Value::Table(t)) => t.get_mut(k)?,
            (Seg::Index(i), toml::Value::Array(a)) => a.get_mut(*i)?,
            _ => return None,
        };
    }
    Some(v)
}

fn pick<T: Clone>(list: &[T], r: u32) -> T {
    list[r as usize % list.len()].clone()
}

fn some_value(r: u32) -> toml::Value {
    match r % 5 {
        0 => toml::Value::Float(pick(&EXTREMES, r / 5)),
        1 => toml::Value::Integer(pick(&INTEGERS, r / 5)),
        2 => toml::Value::String(pick(&STRINGS, r / 5).to_string()),
        3 => toml::Value::Array(vec![toml::Value::Float(pick(&EXTREMES, r / 5)); (r / 70) as usize % 5]),
        _ => toml::Value::Table(toml::Table::new()),
    }
}

/// Apply the value mutation `op` at the node chosen by `sel`, with `r` for its parameters.
fn mutate(doc: &mut toml::Value, sel: u32, op: u8, r: u32) {
    let mut all = Vec::new();
    paths(doc, &mut Vec::new(), &mut all);
    let path = all[sel as usize % all.len()].clone();
    let Some(node) = at(doc, &path) else { return };
    match op {
        0 | 1 => match node {
            toml::Value::Float(_) => *node = toml::Value::Float(pick(&EXTREMES, r)),
            toml::Value::Integer(_) => *node = toml::Value::Integer(pick(&INTEGERS, r)),
            toml::Value::Array(a) if !a.is_empty() => {
                let i = r as usize % a.len();
                a[i] = toml::Value::Float(pick(&EXTREMES, r / 7));
            }
            _ => *node = toml::Value::Float(pick(&EXTREMES, r)),
        },
        2 => {
            if let toml::Value::Float(x) = node {
                *x *= pick(&SCALES, r);
            } else if let toml::Value::Array(a) = node {
                for x in a.iter_mut() {
                    if let toml::Value::Float(x) = x {
                        *x *= pick(&SCALES, r);
                    }
                }
            }
        }
        3 => {
            if let toml::Value::Array(a) = node {
                let extra = a.last().cloned().unwrap_or(toml::Value::Float(0.0));
                for _ in 0..1 + r % 3 {
                    a.push(extra.clone());
                }
            }
        }
        4 => {
            if let toml::Value::Array(a) = node {
                let keep = if r % 4 == 0 { 0 } else { a.len().saturating_sub(1) };
                a.truncate(keep);
            }
        }
        5 => {
            // Delete the node from its parent.
            if let Some((last, parent)) = path.split_last() {
                match (last, at(doc, parent)) {
                    (Seg::Key(k), Some(toml::Value::Table(t))) => {
                        t.remove(k);
                    }
                    (Seg::Index(i), Some(toml::Value::Array(a))) if *i < a.len() => {
                        a.remove(*i);
                    }
                    _ => {}
                }
            }
        }
        6 => {
            // Duplicate the node: next to itself in an array (e.g. a third [[arm]]), or into
            // another table under the same key.
            let copy = node.clone();
            if let Some((last, parent)) = path.split_last() {
                match (last, at(doc, parent)) {
                    (Seg::Index(_), Some(toml::Value::Array(a))) => a.push(copy),
                    (Seg::Key(k), _) => {
                        let tables: Vec<Vec<Seg>> = all.iter().filter(|p| matches!(at(doc, p), Some(toml::Value::Table(_)))).cloned().collect();
                        let target = pick(&tables, r);
                        if let Some(toml::Value::Table(t)) = at(doc, &target) {
                            t.insert(k.clone(), copy);
                        }
                    }
                    _ => {}
                }
            }
        }
        7 => {
            // Change the type.
            *node = match &*node {
                toml::Value::Float(x) => [toml::Value::String(x.to_string()), toml::Value::Boolean(true), toml::Value::Array(vec![toml::Value::Float(*x)]), toml::Value::Integer(*x as i64)][r as usize % 4].clone(),
                toml::Value::Integer(i) => toml::Value::Float(*i as f64 + 0.5),
                toml::Value::String(_) => toml::Value::Integer(3),
                toml::Value::Array(a) => a.first().cloned().unwrap_or(toml::Value::Float(1.0)),
                toml::Value::Table(_) => toml::Value::Array(vec![]),
                _ => toml::Value::Integer(1),
            }
        }
        8 => {
            // A bad or unexpected string: names, kinds, model and file names.
            if r % 3 == 0 {
                *node = toml::Value::String("x".repeat(1 + (r as usize % 5000)));
            } else {
                *node = toml::Value::String(pick(&STRINGS, r).to_string());
            }
        }
        _ => {
            // A key (known somewhere in the schema) with some value, in this table.
            if let toml::Value::Table(t) = node {
                t.insert(pick(&KEYS, r).to_string(), some_value(r / 24));
            }
        }
    }
}

/// Text-level mutations: a duplicated line (duplicate keys), a truncated text, an appended
/// table header.
fn mutate_text(text: &mut String, op: u8, r: u32) {
    let lines: Vec<&str> = text.lines().collect();
    if lines.is_empty() {
        return;
    }
    match op % 3 {
        0 => {
            let i = r as usize % lines.len();
            let mut out: Vec<&str> = lines[..=i].to_vec();
            out.push(lines[i]);
            out.extend_from_slice(&lines[i + 1..]);
            *text = out.join("\n");
        }
        1 => {
            let mut cut = r as usize % (text.len() + 1);
            while !text.is_char_boundary(cut) {
                cut -= 1;
            }
            text.truncate(cut);
        }
        _ => {
            let header = pick(&["[simulation]", "[[arm]]", "[object]", "[robot]", "[environment]", "[reference.pose]", "[[robot]]"], r);
            text.push('\n');
            text.push_str(header);
            text.push('\n');
        }
    }
}

#[derive(Clone, Debug)]
struct Mutation {
    sel: u32,
    op: u8,
    r: u32,
}

fn case_strategy(n_seeds: usize) -> impl Strategy<Value = (usize, Vec<Mutation>)> {
    let m = (any::<u32>(), 0u8..12, any::<u32>()).prop_map(|(sel, op, r)| Mutation { sel, op, r });
    (0..n_seeds, prop::collection::vec(m, 1..4))
}

fn build_case(seed: &str, muts: &[Mutation]) -> String {
    let mut doc = toml::Value::Table(toml::from_str(seed).unwrap());
    let mut text_ops = Vec::new();
    for m in muts {
        if m.op >= 10 {
            text_ops.push(m);
        } else {
            mutate(&mut doc, m.sel, m.op, m.r);
        }
    }
    let mut text = toml::to_string(&doc).unwrap_or_default();
    for m in text_ops {
        mutate_text(&mut text, m.sel as u8, m.r);
    }
    text
}

// ---- running a case ----

#[derive(Default)]
struct Counts {
    cases: AtomicUsize,
    unparsable: AtomicUsize,
    refused: AtomicUsize,
    loaded: AtomicUsize,
    stepped_ok: AtomicUsize,
    step_errors: AtomicUsize,
}

enum Outcome {
    Unparsable,
    Refused(String),
    Loaded { stepped: Result<(), String>, warnings: Vec<String> },
}

/// Load `text` the way the CLI does and, if it loads, run a few steps.
fn load_and_step(text: &str) -> Outcome {
    let file = "fuzz.toml";
    let Ok(table) = toml::from_str::<toml::Table>(text) else {
        // Not TOML: the CLI reads it as a two-arm scenario, which must refuse it in one line.
        return match scenario::load(text, file, &examples()) {
            Ok(_) => Outcome::Refused("an unparsable document loaded".into()),
            Err(e) if e.to_string().starts_with("fuzz.toml: ") && !e.to_string().contains('\n') => Outcome::Unparsable,
            Err(e) => Outcome::Refused(e.to_string()),
        };
    };
    if table.contains_key("robot") {
        match contact_scenario::load(text, file, &examples()) {
            Err(e) => Outcome::Refused(e.to_string()),
            Ok(mut b) => {
                let n = STEPS.min(b.steps);
                let stepped = b.sim.run(n as f64 * b.dt).map(|_| ()).map_err(|e| e.to_string());
                Outcome::Loaded { stepped, warnings: b.warnings }
            }
        }
    } else {
        match scenario::load(text, file, &examples()) {
            Err(e) => Outcome::Refused(e.to_string()),
            Ok(b) => {
                let n = b.plant.dof();
                let stepped = chaindyn::sim::Simulation::new(b.plant.clone(), b.controller, b.options.clone(), &b.q0, &vec![0.0; n])
                    .map_err(|e| e.to_string())
                    .and_then(|mut sim| (0..STEPS.min(b.steps)).try_for_each(|_| sim.step().map_err(|e| e.to_string())));
                Outcome::Loaded { stepped, warnings: b.warnings }
            }
        }
    }
}

/// Run one case on its own thread with the timeout and the memory cap.
fn run_case(text: String, counts: &Counts) -> Result<(), TestCaseError> {
    let input = text.clone();
    let fail = |why: String| TestCaseError::fail(format!("{why}; input:\n{text}"));
    let outcome = fuzz::run_case("scenario-case.toml", &text, LIMITS, move || load_and_step(&input)).map_err(fail)?;
    counts.cases.fetch_add(1, Ordering::Relaxed);
    match outcome {
        Outcome::Unparsable => {
            counts.unparsable.fetch_add(1, Ordering::Relaxed);
        }
        Outcome::Refused(e) => {
            if !e.starts_with("fuzz.toml: ") || e.contains('\n') {
                return Err(fail(format!("the error is not one line naming the file: {e:?}")));
            }
            counts.refused.fetch_add(1, Ordering::Relaxed);
        }
        Outcome::Loaded { stepped, warnings } => {
            if let Some(w) = warnings.iter().find(|w| w.contains('\n')) {
                return Err(fail(format!("a warning of several lines: {w:?}")));
            }
            counts.loaded.fetch_add(1, Ordering::Relaxed);
            match stepped {
                Ok(()) => counts.stepped_ok.fetch_add(1, Ordering::Relaxed),
                Err(e) if e.contains('\n') => return Err(fail(format!("a simulation error of several lines: {e:?}"))),
                Err(_) => counts.step_errors.fetch_add(1, Ordering::Relaxed),
            };
        }
    }
    Ok(())
}

#[test]
fn mutated_scenarios_never_panic_hang_or_exhaust_memory() {
    let cases = fuzz::cases(DEFAULT_CASES, LONG_CASES);
    let rng = fuzz::rng();
    let config = Config { cases, failure_persistence: None, max_shrink_iters: 64, ..Config::default() };
    let mut runner = TestRunner::new_with_rng(config, rng);
    let seeds = seeds();
    let counts = Counts::default();
    let per_seed: Vec<AtomicUsize> = seeds.iter().map(|_| AtomicUsize::new(0)).collect();
    let start = Instant::now();
    let result = runner.run(&case_strategy(seeds.len()), |(seed, muts)| {
        per_seed[seed].fetch_add(1, Ordering::Relaxed);
        run_case(build_case(&seeds[seed].1, &muts), &counts)
    });
    let c = |a: &AtomicUsize| a.load(Ordering::Relaxed);
    eprintln!(
        "fuzz_scenario: {} cases in {:.1} s: {} unparsable, {} refused with one line, {} loaded ({} stepped {STEPS} steps, {} stopped with a simulation error); per seed: {}",
        c(&counts.cases),
        start.elapsed().as_secs_f64(),
        c(&counts.unparsable),
        c(&counts.refused),
        c(&counts.loaded),
        c(&counts.stepped_ok),
        c(&counts.step_errors),
        seeds.iter().zip(&per_seed).map(|((n, _), k)| format!("{n} {}", c(k))).collect::<Vec<_>>().join(", ")
    );
    if let Err(e) = result {
        panic!("{e}");
    }
    // The mutations reach every stage: some cases load and step, most are refused.
    assert!(c(&counts.loaded) > 0 && c(&counts.refused) > 0);
}
