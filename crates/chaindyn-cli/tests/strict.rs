//! The run summary of `chaindyn simulate`, its `warning:` lines, the `[checks]` table and
//! `--strict` (exit 3 once the log is complete): the default scenario and every shipped example
//! pass, the deliberately too-fast one fails; each check kind fails and passes on constructed
//! scenarios; bad `[checks]` tables are one-line errors.

use chaindyn_cli::read::read_log;
use chaindyn_cli::scenario::DEFAULT_SCENARIO;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_chaindyn"))
}

fn examples() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).to_string()
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).to_string()
}

/// Run `text` as a scenario file (with `extra` arguments); the output and the log's path.
fn simulate(dir: &Path, name: &str, text: &str, extra: &[&str]) -> (Output, PathBuf) {
    let file = dir.join(format!("{name}.toml"));
    std::fs::write(&file, text).unwrap();
    let out = dir.join(format!("{name}.mcap"));
    let mut args = vec!["simulate", file.to_str().unwrap(), "--out", out.to_str().unwrap()];
    args.extend_from_slice(extra);
    (bin().args(&args).output().unwrap(), out)
}

fn example(name: &str) -> String {
    std::fs::read_to_string(examples().join(name)).unwrap()
}

/// The default scenario, shortened to `seconds`, with a `[checks]` table.
fn lift_with(seconds: f64, checks: &str) -> String {
    let text = DEFAULT_SCENARIO.replacen("duration = 4.0", &format!("duration = {seconds}"), 1);
    format!("{text}\n[checks]\n{checks}\n")
}

#[test]
fn the_default_scenario_passes_strict_with_a_summary_of_peaks_and_no_warning() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run.mcap");
    let o = bin().args(["simulate", "--strict", "--out", out.to_str().unwrap()]).output().unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(!stderr(&o).contains("warning"), "{}", stderr(&o));
    let s = stdout(&o);
    for needle in ["real time", "pose error:", "max ", "RMS ", "final ", " m, ", " deg", "|ε − ε_ref|", " N·m", "max closure error", " rad", "clipped torque", "beyond a position limit", "beyond a velocity limit"] {
        assert!(s.contains(needle), "`{needle}` not in:\n{s}");
    }
    assert!(s.contains("0 of 4001 steps with a clipped torque"), "every step is summarised, not only the logged ones:\n{s}");
    // A short block, not one giant line.
    assert!(s.lines().count() >= 4 && s.lines().all(|l| l.chars().count() < 200), "{s}");
}

#[test]
fn every_shipped_example_but_the_too_fast_one_passes_strict() {
    let dir = tempfile::tempdir().unwrap();
    let mut seen = 0;
    for entry in std::fs::read_dir(examples()).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_name().unwrap().to_str().unwrap().to_string();
        if !name.ends_with(".toml") || name == "too_fast.toml" {
            continue;
        }
        let out = dir.path().join(format!("{name}.mcap"));
        let o = bin().args(["simulate", path.to_str().unwrap(), "--strict", "--out", out.to_str().unwrap()]).output().unwrap();
        assert_eq!(o.status.code(), Some(0), "{name}: {}", stderr(&o));
        // lift_patch.toml shows a grasp that cannot hold (warned, no check fails).
        if name == "lift_patch.toml" {
            assert!(stderr(&o).lines().all(|l| l.starts_with("warning: the grasp of arm")), "{name}: {}", stderr(&o));
        } else {
            assert!(!stderr(&o).contains("warning"), "{name}: {}", stderr(&o));
        }
        seen += 1;
    }
    assert!(seen >= 7, "{seen} examples");
}

#[test]
fn the_too_fast_example_warns_and_exits_3_under_strict_with_a_valid_log() {
    let dir = tempfile::tempdir().unwrap();
    let (o, out) = simulate(dir.path(), "too_fast", &example("too_fast.toml"), &["--strict"]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(3), "{err}");
    for needle in [
        "warning: joints beyond their velocity limits at ",
        "warning: torque clipped at the effort limit at ",
        "warning: pose tracking error peaked at ",
        "warning: internal-force error |ε − ε_ref| peaked at ",
        "warning: check failed: max_pose_error: peak pose error ",
        "warning: check failed: max_orientation_error: ",
        "warning: check failed: max_eps_error: ",
        "warning: check failed: limits: ",
        "warning: check failed: saturation: ",
    ] {
        assert!(err.contains(needle), "`{needle}` not in:\n{err}");
    }
    // The worst joint is named, with its arm.
    assert!(err.lines().any(|l| l.contains("velocity limits") && l.contains("worst: arm") && l.contains(" joint \"") && l.contains("rad/s")), "{err}");
    // The log is complete: finished, indexed, every logged step in it.
    assert!(out.exists() && !dir.path().join("too_fast.mcap.partial").exists());
    let log = read_log(&out).unwrap();
    assert!(log.recovered.is_none(), "a finished log");
    assert_eq!(log.topics["/arm1/joint_states"]["log_time"].data.len(), 101, "the 100 logged steps and the final state");
    // Without --strict: the same warnings, exit 0.
    let (o, _) = simulate(dir.path(), "too_fast", &example("too_fast.toml"), &[]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(stderr(&o).contains("warning: check failed: limits"));
    // --quiet --strict: only the failed checks and the exit status.
    let (o, _) = simulate(dir.path(), "too_fast", &example("too_fast.toml"), &["--strict", "--quiet"]);
    assert_eq!(o.status.code(), Some(3));
    assert!(o.stdout.is_empty());
    assert!(stderr(&o).lines().all(|l| l.contains("check failed") || l.starts_with("error: ")), "{}", stderr(&o));
}

/// Without a `[checks]` table, `--strict` checks the joint limits.
#[test]
fn strict_without_a_checks_table_checks_the_limits() {
    let dir = tempfile::tempdir().unwrap();
    let text = example("too_fast.toml");
    let cut = &text[..text.find("\n[checks]").unwrap()];
    let (o, _) = simulate(dir.path(), "no_table", cut, &["--strict"]);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    let failed: Vec<String> = stderr(&o).lines().filter(|l| l.contains("check failed")).map(String::from).collect();
    assert!(!failed.is_empty() && failed.iter().all(|l| l.contains("check failed: limits: ")), "{failed:?}");
    // limits = false turns that off; the clipped torques are still allowed by default.
    let (o, _) = simulate(dir.path(), "off", &format!("{cut}\n[checks]\nlimits = false\n"), &["--strict"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(stderr(&o).contains("warning: joints beyond"), "the warnings stay");
}

/// Each bound of a two-arm `[checks]` table fails at 0 (every figure of the lift is positive)
/// and passes at a generous bound.
#[test]
fn each_two_arm_check_fails_and_passes() {
    let dir = tempfile::tempdir().unwrap();
    for key in ["max_pose_error", "max_orientation_error", "max_eps_error", "max_eps_moment_error", "max_closure_error", "max_closure_rotation"] {
        let (o, _) = simulate(dir.path(), key, &lift_with(0.3, &format!("{key} = 0.0")), &["--strict"]);
        assert_eq!(o.status.code(), Some(3), "{key}: {}", stderr(&o));
        let failed: Vec<String> = stderr(&o).lines().filter(|l| l.contains("check failed")).map(String::from).collect();
        assert_eq!(failed.len(), 1, "{key}: {failed:?}");
        assert!(failed[0].starts_with(&format!("warning: check failed: {key}: ")) && failed[0].contains("> 0e0"), "{}", failed[0]);
        let (o, _) = simulate(dir.path(), key, &lift_with(0.3, &format!("{key} = 1000")), &["--strict"]);
        assert_eq!(o.status.code(), Some(0), "{key}: {}", stderr(&o));
    }
    // saturation = false passes on the lift (no torque clipped) and fails on the too-fast move.
    let (o, _) = simulate(dir.path(), "sat", &lift_with(0.3, "saturation = false\nlimits = true"), &["--strict"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let text = example("too_fast.toml");
    let cut = &text[..text.find("\n[checks]").unwrap()];
    let (o, _) = simulate(dir.path(), "sat", &format!("{cut}\n[checks]\nlimits = false\nsaturation = false\n"), &["--strict"]);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    let failed: Vec<String> = stderr(&o).lines().filter(|l| l.contains("check failed")).map(String::from).collect();
    assert_eq!(failed.len(), 1, "{failed:?}");
    assert!(failed[0].starts_with("warning: check failed: saturation: torque clipped at "), "{}", failed[0]);
}

#[test]
fn each_contact_check_fails_and_passes() {
    let dir = tempfile::tempdir().unwrap();
    let plate = example("plate_circle.toml").replacen("duration = 4.0", "duration = 0.3", 1);
    assert!(plate.contains("duration = 0.3"));
    for key in ["max_motion_error", "max_force_error", "max_drift"] {
        let (o, _) = simulate(dir.path(), key, &format!("{plate}\n[checks]\n{key} = 0.0\n"), &["--strict"]);
        assert_eq!(o.status.code(), Some(3), "{key}: {}", stderr(&o));
        assert!(stderr(&o).contains(&format!("warning: check failed: {key}: ")), "{}", stderr(&o));
        let (o, _) = simulate(dir.path(), key, &format!("{plate}\n[checks]\n{key} = 1000.0\nseparation = false\nlimits = true\n"), &["--strict"]);
        assert_eq!(o.status.code(), Some(0), "{key}: {}", stderr(&o));
    }
    // A contact that separates at once and goes on bilaterally: a warning; a failed check with
    // separation = false.
    let pulling = plate.replace("newtons = 10.0", "newtons = -5.0").replace("on_separation = \"stop\"", "on_separation = \"bilateral\"");
    let (o, _) = simulate(dir.path(), "pull", &pulling, &["--strict"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(stderr(&o).contains("warning: the contact separated at "), "{}", stderr(&o));
    let (o, out) = simulate(dir.path(), "pull", &format!("{pulling}\n[checks]\nseparation = false\n"), &["--strict"]);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    assert!(stderr(&o).contains("warning: check failed: separation: the contact separated at "), "{}", stderr(&o));
    assert!(read_log(&out).unwrap().recovered.is_none());
}

#[test]
fn a_bad_checks_table_is_one_line_and_no_log() {
    let dir = tempfile::tempdir().unwrap();
    let plate = example("plate_circle.toml");
    for (name, text, needles) in [
        ("unknown", lift_with(0.1, "max_pose = 1e-3"), vec!["max_pose", "unknown field"]),
        ("negative", lift_with(0.1, "max_pose_error = -1.0"), vec!["checks.max_pose_error", "non-negative"]),
        ("nan", lift_with(0.1, "max_eps_error = nan"), vec!["checks.max_eps_error", "finite"]),
        ("type", lift_with(0.1, "limits = 1"), vec!["limits"]),
        ("contact_key", format!("{plate}\n[checks]\nmax_pose_error = 1.0\n"), vec!["max_pose_error"]),
        ("contact_negative", format!("{plate}\n[checks]\nmax_force_error = -2.0\n"), vec!["checks.max_force_error", "non-negative"]),
    ] {
        let (o, out) = simulate(dir.path(), name, &text, &["--strict"]);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{name}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{name}: {err}");
        for n in needles {
            assert!(err.contains(n), "{name}: `{n}` not in {err}");
        }
        assert!(!out.exists(), "{name}: no log");
    }
}

/// A run that stops at a limit (`simulation.limits = "stop"`) is a failure, exit 1, with or
/// without `--strict`; its summary still names what went wrong.
#[test]
fn a_run_stopped_at_a_limit_exits_1_under_strict_too() {
    let dir = tempfile::tempdir().unwrap();
    let text = example("too_fast.toml").replacen("[simulation]\n", "[simulation]\nlimits = \"stop\"\n", 1);
    let (o, out) = simulate(dir.path(), "stop", &text, &["--strict"]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("warning: check failed: "), "{err}");
    assert!(!err.contains("--strict"), "the failure, not the checks, sets the status: {err}");
    assert!(read_log(&out).unwrap().recovered.is_none());
}
