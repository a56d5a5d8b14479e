//! The pre-flight reach check: the default lift stays reachable; a reference that lifts the
//! box out of the arms' reach is found at the first sampled instant past the exit, naming the
//! arm, and `chaindyn simulate` warns about it.

use chaindyn::closed_chain::GraspWorkspace;
use chaindyn::kinematics::IkOptions;
use chaindyn::sim::Simulation;
use chaindyn_cli::reach::{check_reach, sample_times, ReachMiss, REACH_SAMPLES};
use chaindyn_cli::scenario::{load, Built, DEFAULT_SCENARIO};
use std::path::Path;
use std::process::Command;
use std::time::Instant;

fn built(text: &str) -> Built {
    load(text, "<test>", Path::new(".")).unwrap()
}

/// The default lift with the reference moved by `translation` (m) instead of 0.2 m up, and the
/// arms named `names`.
fn lift_to(translation: [f64; 3], names: [&str; 2]) -> String {
    DEFAULT_SCENARIO
        .replacen("translation = [0.0, 0.0, 0.2]", &format!("translation = [{:?}, {:?}, {:?}]", translation[0], translation[1], translation[2]), 1)
        .replacen("name = \"arm1\"", &format!("name = \"{}\"", names[0]), 1)
        .replacen("name = \"arm2\"", &format!("name = \"{}\"", names[1]), 1)
}

/// The first time on a fine grid (`step` s) at which an arm cannot reach its grasp frame, each
/// instant solved from scratch (the IK's own seeds, no warm start): an independent estimate
/// of where the reference leaves the reachable set; with the arm (0 or 1).
fn exit_on_a_fine_grid(b: &Built, step: f64) -> Option<(f64, usize)> {
    let model = b.controller.model();
    let mut ws = GraspWorkspace::new(model);
    let steps = (b.duration / step).round() as usize;
    (0..=steps).map(|k| k as f64 * step).find_map(|t| match model.grasp(&mut ws, &b.controller.pose.sample(t).pose, None, &IkOptions::default()) {
        Ok(_) => None,
        Err(chaindyn::GraspError::Unreachable { arm, .. }) => Some((t, arm - 1)),
        Err(e) => panic!("{e}"),
    })
}

#[test]
fn the_default_lift_is_reachable() {
    let b = built(DEFAULT_SCENARIO);
    assert_eq!(b.reach, None);
    // Every sampled instant, solved from scratch, is reachable too.
    assert_eq!(exit_on_a_fine_grid(&b, b.duration / (REACH_SAMPLES - 1) as f64), None);
    let times: Vec<f64> = sample_times(b.duration).collect();
    assert_eq!(times.len(), REACH_SAMPLES);
    assert_eq!((times[0], times[REACH_SAMPLES - 1]), (0.0, b.duration));
}

#[test]
fn a_lift_out_of_reach_names_the_arm_and_the_first_instant_past_the_exit() {
    let sample = 4.0 / (REACH_SAMPLES - 1) as f64;
    // Up by 1.5 m; sideways towards either base (the other arm is stretched out of reach).
    for (translation, arm) in [([0.0, 0.0, 1.5], None), ([0.0, -1.2, 0.0], Some(1)), ([0.0, 1.2, 0.0], Some(0))] {
        let b = built(&lift_to(translation, ["left", "right"]));
        let miss: ReachMiss = b.reach.clone().unwrap_or_else(|| panic!("{translation:?}: no miss"));
        let (exit, exit_arm) = exit_on_a_fine_grid(&b, 0.005).unwrap();
        assert!(miss.t >= exit - 0.005 && miss.t < exit + sample + 1e-9, "{translation:?}: miss at {} s, exit at {exit} s", miss.t);
        assert_eq!(miss.arm, exit_arm, "{translation:?}");
        if let Some(a) = arm {
            assert_eq!(miss.arm, a, "{translation:?}");
        }
        assert_eq!(miss.name, ["left", "right"][miss.arm]);
        // The sample before the miss is reachable: it is a sampled instant, and the first one.
        assert!(sample_times(4.0).any(|t| t == miss.t));
        assert!(miss.residual > 1e-6 && miss.residual.is_finite(), "{}", miss.residual);
        let text = miss.to_string();
        assert_eq!(text, format!("the reference leaves arm \"{}\"'s reach at t = {:.2} s (best residual {:.2} m)", miss.name, miss.t, miss.residual), "{text}");
    }
    // Directly: the same answer from the function the loader calls.
    let b = built(&lift_to([0.0, 0.0, 1.5], ["arm1", "arm2"]));
    assert_eq!(check_reach(b.controller.model(), &b.names, &b.controller.pose, b.duration, &b.q0), b.reach);
}

#[test]
fn simulate_warns_when_the_reference_leaves_the_reach() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("high.toml");
    std::fs::write(&file, lift_to([0.0, 0.0, 1.5], ["left", "right"])).unwrap();
    let out = dir.path().join("high.mcap");
    let o = Command::new(env!("CARGO_BIN_EXE_chaindyn")).args(["simulate", file.to_str().unwrap(), "--out", out.to_str().unwrap()]).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    let lines: Vec<&str> = err.lines().filter(|l| l.contains("reach")).collect();
    assert_eq!(lines.len(), 1, "{err}");
    assert!(lines[0].starts_with("warning: the reference leaves arm \"left\"'s reach at t = "), "{err}");
    assert!(out.exists());
    // It is a check: `--strict` fails the run and names it first (the checks made before the
    // run come first), and `[checks] reach = false` switches it off.
    let o = Command::new(env!("CARGO_BIN_EXE_chaindyn")).args(["simulate", file.to_str().unwrap(), "--out", out.to_str().unwrap(), "--strict", "--quiet"]).output().unwrap();
    assert_eq!(o.status.code(), Some(3));
    let err = String::from_utf8_lossy(&o.stderr);
    let closing = err.lines().last().unwrap();
    assert!(closing.starts_with("error: ") && closing.contains("checks failed (reach, "), "{err}");
    assert_eq!(err.lines().filter(|l| l.contains("reach at t = ")).count(), 1, "{err}");
    let off = dir.path().join("off.toml");
    std::fs::write(&off, format!("{}\n[checks]\nreach = false\n", lift_to([0.0, 0.0, 1.5], ["left", "right"]))).unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_chaindyn")).args(["simulate", off.to_str().unwrap(), "--out", out.to_str().unwrap(), "--strict", "--quiet"]).output().unwrap();
    assert_eq!(o.status.code(), Some(3), "the run fails its other checks");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!err.contains("reach"), "{err}");
    // The default scenario says nothing of the kind.
    let o = Command::new(env!("CARGO_BIN_EXE_chaindyn")).args(["simulate", "--out", out.to_str().unwrap()]).output().unwrap();
    assert!(o.status.success());
    assert!(!String::from_utf8_lossy(&o.stderr).contains("reach"));
}

/// The pre-flight of the default lift against its run (no wall-clock bound: the ratio is
/// printed, `--nocapture` shows it); both must finish.
#[test]
fn the_pre_flight_costs_little_against_the_run() {
    let b = built(DEFAULT_SCENARIO);
    let rounds = 5;
    let wall = Instant::now();
    for _ in 0..rounds {
        assert_eq!(check_reach(b.controller.model(), &b.names, &b.controller.pose, b.duration, &b.q0), None);
    }
    let check = wall.elapsed().as_secs_f64() / rounds as f64;
    let n = b.q0.len();
    let mut sim = Simulation::new(b.plant.clone(), b.controller, b.options.clone(), &b.q0, &vec![0.0; n]).unwrap();
    let wall = Instant::now();
    sim.run(b.duration).unwrap();
    let run = wall.elapsed().as_secs_f64();
    eprintln!("reach pre-flight {:.3} ms, run {:.1} ms: {:.2} % of the run", check * 1e3, run * 1e3, 100.0 * check / run);
    // A reference out of reach: the samples up to the miss, then one search that fails (its
    // restarts used up).
    let high = built(&lift_to([0.0, 0.0, 1.5], ["arm1", "arm2"]));
    let wall = Instant::now();
    let miss = check_reach(high.controller.model(), &high.names, &high.controller.pose, high.duration, &high.q0);
    eprintln!("reach pre-flight out of reach: {:.3} ms ({miss:?})", wall.elapsed().as_secs_f64() * 1e3);
    assert!(miss.is_some());
}
