//! Fuzzing of the grasp contacts and the friction force policy (proptest). The seeds are the
//! shipped examples with grasp contacts (examples/lift_patch.toml, with the fixed squeeze, and
//! examples/lift_patch_friction.toml, with the friction policy); each case gives each grasp a
//! contact model (rigid, patch, point, suction, or the seed's) and sets every figure of it and
//! every key of `[internal_force]` and `[load_distribution]` to a value drawn across its accepted
//! range, at its bounds, just beyond them, or at an extreme (0, negative, 1e-300, 1e12, 1e13,
//! NaN), with the damping compensation on or off, the integrator and the controller's object
//! mass varied. It is loaded as the CLI loads it and, when it loads, run for a few steps.
//!
//! A case fails when
//! - a row the record calls `solved` has a grasp margin (the record's `grasp_margin`, from the
//!   plant's contacts) more than `MARGIN_TOLERANCE` below the policy's margin, or a row called
//!   `violated` has none;
//! - a scenario whose every figure lies within the documented bounds is refused, or one with a
//!   figure beyond them loads, or a refusal is not one line naming the file and the key;
//! - it panics, hangs or takes more memory than its cap (the fuzzers' harness).
//!
//! The normal suite runs `DEFAULT_CASES` cases from a fixed seed (a few seconds in release);
//! `CHAINDYN_LONG=1` runs `LONG_CASES`, `CHAINDYN_FUZZ_CASES=<n>` any number (the count rule
//! of [`crate::fuzz::cases`]), and
//! `CHAINDYN_FUZZ_SEED=<u64>` another sequence. The input of the case being run is kept in
//! `$TMPDIR/chaindyn-fuzz-policy-case.toml`.

use chaindyn::closed_chain::grasp_contact::{MAX_FIGURE, MAX_FRICTION, MIN_CUP_MOMENT, MIN_FRICTION, MIN_PATCH_SIDE};
use chaindyn::control::internal_force::{MARGIN_TOLERANCE, MIN_MARGIN};
use chaindyn::control::PolicyStatus;
use chaindyn_cli::scenario;
use proptest::prelude::*;
use proptest::test_runner::{Config, TestCaseError, TestRunner};
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// Cases of the normal suite.
const DEFAULT_CASES: u32 = 400;
/// Cases with `CHAINDYN_LONG=1`.
const LONG_CASES: u32 = 30_000;
/// Simulation steps run for each scenario that loads.
const STEPS: usize = 12;
/// The live bytes the thread of a case may hold.
const MEMORY_CAP: isize = 512 << 20;
/// The time a case may take (a load and a few steps take milliseconds).
const CASE_TIMEOUT: Duration = Duration::from_secs(20);

use crate::fuzz;

const LIMITS: fuzz::Limits = fuzz::Limits { timeout: CASE_TIMEOUT, memory: MEMORY_CAP, stack: 2 << 20 };

fn examples() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples")
}

fn seeds() -> Vec<(&'static str, String)> {
    ["lift_patch.toml", "lift_patch_friction.toml"].map(|n| (n, std::fs::read_to_string(examples().join(n)).unwrap())).to_vec()
}

// ---- the values ----

/// A figure: one of a list of special values (bounds, just beyond them, extremes), or a draw
/// log-uniform (`log`) or uniform in an accepted range.
#[derive(Clone, Copy, Debug)]
struct Figure {
    pick: u8,
    u: f64,
}

fn figure() -> impl Strategy<Value = Figure> {
    (any::<u8>(), 0.0..1.0f64).prop_map(|(pick, u)| Figure { pick, u })
}

impl Figure {
    /// A third of the time a special value, else a draw in `[lo, hi]` (log-uniform when `log`).
    fn value(self, specials: &[f64], lo: f64, hi: f64, log: bool) -> f64 {
        if self.pick % 3 == 0 {
            return specials[(self.pick / 3) as usize % specials.len()];
        }
        if log {
            (lo.ln() + self.u * (hi.ln() - lo.ln())).exp().clamp(lo, hi)
        } else {
            lo + self.u * (hi - lo)
        }
    }
}

const BEYOND: f64 = 1.0 + 1e-9;

fn friction_value(f: Figure) -> f64 {
    f.value(&[MIN_FRICTION, MIN_FRICTION / BEYOND, MAX_FRICTION, MAX_FRICTION * BEYOND, 0.5, 1e12, 1e-12, 0.0, -1.0, f64::NAN], MIN_FRICTION, MAX_FRICTION, true)
}

fn size_value(f: Figure) -> f64 {
    f.value(&[MIN_PATCH_SIDE, MIN_PATCH_SIDE / BEYOND, 1e-12, 0.04, 1.0, MAX_FIGURE, MAX_FIGURE * 10.0, 0.0, -0.04, f64::INFINITY], MIN_PATCH_SIDE, 1.0, true)
}

/// A cup's pull-off force (N): any positive figure up to the magnitude rule is accepted.
fn pull_value(f: Figure) -> f64 {
    f.value(&[1e-300, 1e-12, 1.0, 50.0, MAX_FIGURE, MAX_FIGURE * 10.0, 0.0, -1.0, f64::NAN], 1e-6, 1e3, true)
}

/// A cup's moment or torsion limit (N·m): at least `MIN_CUP_MOMENT`.
fn cup_moment_value(f: Figure) -> f64 {
    f.value(&[MIN_CUP_MOMENT, MIN_CUP_MOMENT / BEYOND, 1e-300, 1e-12, 1.0, MAX_FIGURE, MAX_FIGURE * 10.0, 0.0, -1.0, f64::NAN], MIN_CUP_MOMENT, 1e3, true)
}

fn margin_value(f: Figure) -> f64 {
    f.value(&[MIN_MARGIN, MIN_MARGIN / BEYOND, 0.0, 0.1, 0.5, 0.99, 1.0 - 1e-12, 1.0, -0.1, f64::NAN], MIN_MARGIN, 0.999, false)
}

fn weight_value(f: Figure) -> f64 {
    f.value(&[0.0, 1e-12, 1.0, 1e6, MAX_FIGURE, MAX_FIGURE * 10.0, -1.0, f64::INFINITY], 1e-9, 1e3, true)
}

#[derive(Clone, Debug)]
struct Grasp {
    /// 0 rigid, 1 patch, 2 point, 3 suction, 4 the seed's.
    kind: u8,
    figures: [Figure; 6],
}

#[derive(Clone, Debug)]
struct Case {
    seed: usize,
    grasps: [Grasp; 2],
    /// 0 friction, 1 fixed, 2 no table.
    policy: u8,
    margin: Option<Figure>,
    objective: Option<bool>,
    weight: Option<Figure>,
    /// 0 the seed's (constant), 1 capacity, 2 optimal.
    load: u8,
    compensate: bool,
    euler: bool,
    /// The controller's object mass: the true one (None) or 1.2 times it.
    heavier_model: bool,
}

fn grasp() -> impl Strategy<Value = Grasp> {
    (0u8..5, [figure(), figure(), figure(), figure(), figure(), figure()]).prop_map(|(kind, figures)| Grasp { kind, figures })
}

fn case_strategy() -> impl Strategy<Value = Case> {
    (
        (0usize..2, [grasp(), grasp()]),
        (0u8..3, prop::option::weighted(0.8, figure()), prop::option::of(any::<bool>()), prop::option::of(figure())),
        (0u8..3, prop::bool::weighted(0.7), prop::bool::weighted(0.2), prop::bool::weighted(0.15)),
    )
        .prop_map(|((seed, grasps), (policy, margin, objective, weight), (load, compensate, euler, heavier_model))| Case { seed, grasps, policy, margin, objective, weight, load, compensate, euler, heavier_model })
}

/// Whether `x` is a number the documented bounds accept: finite, in `[lo, hi]`.
fn within(x: f64, lo: f64, hi: f64) -> bool {
    x.is_finite() && x >= lo && x <= hi
}

/// What a case's scenario is.
struct Built {
    text: String,
    /// Every figure it sets is within the documented bounds.
    ok: bool,
    /// The policy's margin (with the friction policy).
    margin: Option<f64>,
    /// What it mixes (contact kinds, policy).
    label: String,
    /// The contacts' figures.
    detail: String,
}

/// The case's scenario.
fn build(case: &Case, seed: &str) -> Built {
    let mut doc: toml::Table = toml::from_str(seed).unwrap();
    let mut ok = true;
    let mut label = Vec::new();
    let mut detail = Vec::new();
    let grasps = doc["object"]["grasps"].as_array().unwrap().clone();
    let mut new_grasps = Vec::new();
    for (i, g) in case.grasps.iter().enumerate() {
        let mut t = grasps[i].as_table().unwrap().clone();
        let f = |k: usize| g.figures[k];
        let mut contact = toml::Table::new();
        let (name, figures): (&str, Vec<(&str, f64, bool)>) = match g.kind {
            0 => ("rigid", vec![]),
            1 => {
                let (a, b, mu) = (size_value(f(0)), size_value(f(1)), friction_value(f(2)));
                let side = |x: f64| within(x, MIN_PATCH_SIDE, MAX_FIGURE);
                ("patch", vec![("size_a", a, side(a)), ("size_b", b, side(b)), ("friction", mu, within(mu, MIN_FRICTION, MAX_FRICTION))])
            }
            2 => {
                let mu = friction_value(f(2));
                ("point", vec![("friction", mu, within(mu, MIN_FRICTION, MAX_FRICTION))])
            }
            3 => {
                let mu = friction_value(f(2));
                let pull = |x: f64| x.is_finite() && x > 0.0 && x <= MAX_FIGURE;
                let limit = |x: f64| within(x, MIN_CUP_MOMENT, MAX_FIGURE);
                let (p, m, tq) = (pull_value(f(3)), cup_moment_value(f(4)), cup_moment_value(f(5)));
                ("suction", vec![("friction", mu, within(mu, MIN_FRICTION, MAX_FRICTION)), ("pull_off", p, pull(p)), ("moment", m, limit(m)), ("torsion", tq, limit(tq))])
            }
            _ => ("seed", vec![]),
        };
        detail.push(format!("{name} {:?}", figures.iter().map(|(k, v, _)| format!("{k} {v:e}")).collect::<Vec<_>>()));
        if name != "seed" {
            contact.insert("kind".into(), name.into());
            let mut size = Vec::new();
            for (k, v, good) in &figures {
                ok &= good;
                if k.starts_with("size") {
                    size.push(toml::Value::Float(*v));
                } else {
                    contact.insert((*k).into(), toml::Value::Float(*v));
                }
            }
            if !size.is_empty() {
                contact.insert("size".into(), toml::Value::Array(size));
            }
            t.insert("contact".into(), toml::Value::Table(contact));
        }
        label.push(match t.get("contact").and_then(|c| c.get("kind")).and_then(|k| k.as_str()) {
            Some(k) => k.to_string(),
            None => "rigid".to_string(),
        });
        new_grasps.push(toml::Value::Table(t));
    }
    doc["object"].as_table_mut().unwrap().insert("grasps".into(), toml::Value::Array(new_grasps));
    let mut margin = None;
    match case.policy {
        2 => {
            doc.remove("internal_force");
            label.push("no policy".into());
        }
        p => {
            let mut t = toml::Table::new();
            t.insert("policy".into(), if p == 0 { "friction" } else { "fixed" }.into());
            // With the fixed policy the friction keys are refused: say so in `ok`.
            if let Some(m) = case.margin {
                let m = margin_value(m);
                t.insert("margin".into(), toml::Value::Float(m));
                ok &= p == 0 && within(m, MIN_MARGIN, 1.0) && m < 1.0;
                margin = Some(m);
            } else if p == 0 {
                margin = Some(0.1);
            }
            if let Some(o) = case.objective {
                t.insert("objective".into(), if o { "torque" } else { "squeeze" }.into());
                ok &= p == 0;
            }
            if let Some(w) = case.weight {
                let w = weight_value(w);
                t.insert("reference_weight".into(), toml::Value::Float(w));
                ok &= p == 0 && within(w, 0.0, MAX_FIGURE);
            }
            label.push(if p == 0 { "friction" } else { "fixed" }.into());
            doc.insert("internal_force".into(), toml::Value::Table(t));
        }
    }
    if case.policy != 0 {
        margin = None;
    }
    let load = doc["load_distribution"].as_table_mut().unwrap();
    match case.load {
        1 => {
            load.insert("kind".into(), "capacity".into());
        }
        2 => {
            load.insert("kind".into(), "optimal".into());
        }
        _ => {}
    }
    let sim = doc["simulation"].as_table_mut().unwrap();
    sim.insert("duration".into(), toml::Value::Float(0.05));
    if case.euler {
        sim.insert("integrator".into(), "euler".into());
    }
    let ctrl = doc["controller"].as_table_mut().unwrap();
    ctrl.insert("compensate_damping".into(), case.compensate.into());
    if case.heavier_model {
        let mut o = toml::Table::new();
        o.insert("mass".into(), toml::Value::Float(2.4));
        ctrl.insert("object".into(), toml::Value::Table(o));
    }
    Built { text: toml::to_string(&doc).unwrap(), ok, margin, label: label.join(" + "), detail: detail.join(", ") }
}

// ---- running a case ----

/// What a case did.
enum Outcome {
    Refused(String),
    /// Rows per policy status, the smallest margin of a solved row, and a failed invariant.
    Ran { rows: [usize; 4], stepped: Result<(), String>, broken: Option<String> },
}

fn load_and_step(text: &str, margin: Option<f64>) -> Outcome {
    let b = match scenario::load(text, "fuzz.toml", &examples()) {
        Err(e) => return Outcome::Refused(e.to_string()),
        Ok(b) => b,
    };
    let n = b.plant.dof();
    let mut rows = [0usize; 4];
    let mut broken = None;
    // Every step recorded (the log's rate would keep every tenth).
    let options = chaindyn::sim::SimOptions { record_every: 1, ..b.options.clone() };
    let stepped = match chaindyn::sim::Simulation::new(b.plant.clone(), b.controller, options, &b.q0, &vec![0.0; n]) {
        Err(e) => Err(e.to_string()),
        Ok(mut sim) => {
            let r = (0..STEPS.min(b.steps)).try_for_each(|_| sim.step().map_err(|e| e.to_string()));
            let rec = sim.record();
            for k in 0..rec.len() {
                let status = rec.force_policy[k];
                rows[usize::from(status).min(3)] += 1;
                let least = rec.grasp_margin_row(k).iter().copied().map(|m| if m.is_nan() { -1.0 } else { m }).fold(f64::INFINITY, f64::min);
                match (status, margin) {
                    (1, Some(m)) if least < m - MARGIN_TOLERANCE => {
                        broken.get_or_insert(format!("row {k} is solved with a realised margin {least} below the margin {m} − {MARGIN_TOLERANCE:e}"));
                    }
                    (3, Some(m)) if least >= m - MARGIN_TOLERANCE => {
                        broken.get_or_insert(format!("row {k} is violated with every realised margin ≥ {least} (margin {m})"));
                    }
                    (3, None) => {
                        broken.get_or_insert(format!("row {k} is violated without the friction policy"));
                    }
                    _ => {}
                }
            }
            r
        }
    };
    Outcome::Ran { rows, stepped, broken }
}

#[derive(Default)]
struct Tally {
    cases: usize,
    refused: usize,
    ran: usize,
    step_errors: usize,
    rows: [usize; 4],
    /// Per mix (contact kinds + policy): cases run, and those with a violated or fallback row.
    mixes: std::collections::BTreeMap<String, [usize; 3]>,
    /// Cases with a violated row although the controller models the plant (the damping
    /// compensated, the true object mass): what the numerics alone miss.
    unexplained: Vec<String>,
}

fn run_one(case: &Case, seeds: &[(&str, String)], tally: &Mutex<Tally>) -> Result<(), TestCaseError> {
    let Built { text, ok, margin, label, detail } = build(case, &seeds[case.seed].1);
    let fail = |why: String| TestCaseError::fail(format!("{why}; case {case:?}; input:\n{text}"));
    let input = text.clone();
    let outcome = fuzz::run_case("policy-case.toml", &text, LIMITS, move || load_and_step(&input, margin)).map_err(fail)?;
    let mut t = tally.lock().unwrap_or_else(|p| p.into_inner());
    t.cases += 1;
    match outcome {
        Outcome::Refused(e) => {
            if ok {
                return Err(fail(format!("a scenario within the documented bounds was refused: {e}")));
            }
            if !e.starts_with("fuzz.toml: ") || e.contains('\n') {
                return Err(fail(format!("the error is not one line naming the file: {e:?}")));
            }
            if !(e.contains("object.grasps[") || e.contains("internal_force.")) {
                return Err(fail(format!("the error names no contact or policy key: {e:?}")));
            }
            t.refused += 1;
        }
        Outcome::Ran { rows, stepped, broken } => {
            if !ok {
                return Err(fail("a scenario with a figure beyond the documented bounds loaded".into()));
            }
            if let Some(b) = broken {
                return Err(fail(b));
            }
            t.ran += 1;
            if let Err(e) = stepped {
                if e.contains('\n') {
                    return Err(fail(format!("a simulation error of several lines: {e:?}")));
                }
                t.step_errors += 1;
            }
            for (a, b) in t.rows.iter_mut().zip(rows) {
                *a += b;
            }
            let mix = t.mixes.entry(label).or_default();
            mix[0] += 1;
            mix[1] += usize::from(rows[PolicyStatus::Violated.code() as usize] > 0);
            mix[2] += usize::from(rows[PolicyStatus::Fallback.code() as usize] > 0);
            if rows[PolicyStatus::Violated.code() as usize] > 0 && case.compensate && !case.heavier_model {
                t.unexplained.push(format!("[{detail}; margin {margin:?}; load {}; euler {}; {} of {} rows violated]", case.load, case.euler, rows[3], rows.iter().sum::<usize>()));
            }
        }
    }
    Ok(())
}

#[test]
fn solved_force_policy_steps_keep_every_realised_margin() {
    let cases = fuzz::cases(DEFAULT_CASES, LONG_CASES);
    let config = Config { cases, failure_persistence: None, max_shrink_iters: 64, ..Config::default() };
    let mut runner = TestRunner::new_with_rng(config, fuzz::rng());
    let seeds = seeds();
    let tally = Mutex::new(Tally::default());
    let start = Instant::now();
    let result = runner.run(&case_strategy(), |case| run_one(&case, &seeds, &tally));
    let t = tally.into_inner().unwrap_or_else(|p| p.into_inner());
    if !t.unexplained.is_empty() {
        eprintln!("fuzz_policy: violated rows with the plant modelled: {}", t.unexplained.join(", "));
    }
    let mixes = t.mixes.iter().map(|(k, [n, v, f])| format!("{k}: {n} run, {v} with violated rows, {f} with fallback rows")).collect::<Vec<_>>().join("; ");
    eprintln!(
        "fuzz_policy: {} cases in {:.1} s: {} refused with one line, {} ran ({} stopped with a simulation error); rows: {} fixed, {} solved, {} fallback, {} violated; {mixes}",
        t.cases,
        start.elapsed().as_secs_f64(),
        t.refused,
        t.ran,
        t.step_errors,
        t.rows[0],
        t.rows[1],
        t.rows[2],
        t.rows[3]
    );
    if let Err(e) = result {
        panic!("{e}");
    }
    // The draws reach every stage: refusals, runs, solved rows.
    assert!(t.refused > 0 && t.ran > 0 && t.rows[1] > 0, "refused {}, ran {}, solved rows {}", t.refused, t.ran, t.rows[1]);
}
