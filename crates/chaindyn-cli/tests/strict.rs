//! The run summary of `chaindyn simulate`, its `warning:` lines (one or more per failed check),
//! the `[checks]` table and `--strict` (exit 3 once the log is complete, the closing line naming
//! the failed checks): the default scenario and every shipped example pass with `checks: all N
//! passed`, the ones marked as failing runs exit 3; each default check fails a run without a
//! `[checks]` table and its key switches it off; `--quiet` keeps every warning; bad `[checks]`
//! tables are one-line errors.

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

/// The top-of-file mark of a shipped example that shows a failing run.
const FAILING: &str = "An example of a FAILING run";

/// The `warning:` lines of a run.
fn warnings(o: &Output) -> Vec<String> {
    stderr(o).lines().filter(|l| l.starts_with("warning: ")).map(String::from).collect()
}

/// The closing `error:` line of a strict run that failed its checks.
fn closing(o: &Output) -> String {
    stderr(o).lines().last().unwrap_or("").to_string()
}

/// The default scenario with each `(from, to)` edit applied (each `from` must be there).
fn lift_edited(edits: &[(&str, &str)]) -> String {
    let mut text = DEFAULT_SCENARIO.to_string();
    for (from, to) in edits {
        assert!(text.contains(from), "{from}");
        text = text.replacen(from, to, 1);
    }
    text
}

#[test]
fn the_default_scenario_passes_strict_with_a_summary_of_peaks_and_no_warning() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run.mcap");
    let o = bin().args(["simulate", "--strict", "--out", out.to_str().unwrap()]).output().unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(stderr(&o).is_empty(), "{}", stderr(&o));
    let s = stdout(&o);
    for needle in ["real time", "pose error:", "max ", "RMS ", "final ", " m, ", " deg", "|ε − ε_ref|", " N·m", "max closure error", " rad", "clipped torque", "beyond a position limit", "beyond a velocity limit"] {
        assert!(s.contains(needle), "`{needle}` not in:\n{s}");
    }
    assert!(s.contains("0 of 4001 steps with a clipped torque"), "every step is summarised, not only the logged ones:\n{s}");
    // How close each arm came to its limits, naming the joints.
    for arm in ["arm1", "arm2"] {
        let line = s.lines().find(|l| l.trim_start().starts_with(&format!("{arm} peaks:"))).unwrap_or_else(|| panic!("{s}"));
        assert!(line.contains("|τ| ") && line.contains("% of its limit at \"panda_joint") && line.contains("|q̇| ") && line.contains(" rad from a position limit at \"panda_joint"), "{line}");
    }
    // The closing line: every default check evaluated and passed.
    assert_eq!(s.lines().last(), Some("  checks: all 10 passed"), "{s}");
    // A short block, not one giant line.
    assert!(s.lines().count() >= 4 && s.lines().all(|l| l.chars().count() < 200), "{s}");
}

#[test]
fn every_shipped_example_passes_strict_or_is_marked_as_failing() {
    let dir = tempfile::tempdir().unwrap();
    let (mut passing, mut failing) = (Vec::new(), Vec::new());
    for entry in std::fs::read_dir(examples()).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_name().unwrap().to_str().unwrap().to_string();
        if !name.ends_with(".toml") {
            continue;
        }
        let text = std::fs::read_to_string(&path).unwrap();
        // The mark is in the comment block at the top of the file.
        let top: String = text.lines().take_while(|l| l.starts_with('#')).collect::<Vec<_>>().join("\n");
        let out = dir.path().join(format!("{name}.mcap"));
        let o = bin().args(["simulate", path.to_str().unwrap(), "--strict", "--out", out.to_str().unwrap()]).output().unwrap();
        let last = stdout(&o).lines().last().unwrap_or("").trim().to_string();
        if top.contains(FAILING) {
            assert_eq!(o.status.code(), Some(3), "{name}: {}", stderr(&o));
            assert!(last.starts_with("checks: ") && last.contains(" failed ("), "{name}: {last}");
            assert!(!warnings(&o).is_empty() && closing(&o).starts_with("error: "), "{name}: {}", stderr(&o));
            failing.push(name);
        } else {
            assert_eq!(o.status.code(), Some(0), "{name}: {}", stderr(&o));
            assert!(stderr(&o).is_empty(), "{name}: {}", stderr(&o));
            assert!(last.starts_with("checks: all ") && last.ends_with(" passed"), "{name}: {last}");
            passing.push(name);
        }
    }
    failing.sort();
    assert_eq!(failing, ["lift_patch.toml", "too_fast.toml"]);
    assert!(passing.len() >= 8, "{passing:?}");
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
        "(max_pose_error = 0.001 m)",
        "warning: orientation tracking error peaked at ",
        "warning: internal-force error |ε − ε_ref| peaked at ",
        "(max_eps_error = 1 N)",
    ] {
        assert!(err.contains(needle), "`{needle}` not in:\n{err}");
    }
    assert_eq!(closing(&o), "error: 5 of 10 checks failed (limits, saturation, max_pose_error, max_orientation_error, max_eps_error) (--strict); the log is complete");
    assert_eq!(stdout(&o).lines().last(), Some("  checks: 5 of 10 failed (limits, saturation, max_pose_error, max_orientation_error, max_eps_error)"));
    // The worst joint is named, with its arm.
    assert!(err.lines().any(|l| l.contains("velocity limits") && l.contains("worst: arm") && l.contains(" joint \"") && l.contains("rad/s")), "{err}");
    // The log is complete: finished, indexed, every logged step in it.
    assert!(out.exists() && !dir.path().join("too_fast.mcap.partial").exists());
    let log = read_log(&out).unwrap();
    assert!(log.recovered.is_none(), "a finished log");
    assert_eq!(log.topics["/arm1/joint_states"]["log_time"].data.len(), 101, "the 100 logged steps and the final state");
    // Without --strict: the same warnings, exit 0.
    let (o2, _) = simulate(dir.path(), "too_fast", &example("too_fast.toml"), &[]);
    assert_eq!(o2.status.code(), Some(0), "{}", stderr(&o2));
    assert_eq!(warnings(&o2), warnings(&o));
    // --quiet --strict: no summary, the same warnings and the closing error line.
    let (o3, _) = simulate(dir.path(), "too_fast", &example("too_fast.toml"), &["--strict", "--quiet"]);
    assert_eq!(o3.status.code(), Some(3));
    assert!(o3.stdout.is_empty());
    assert_eq!(warnings(&o3), warnings(&o));
    assert_eq!(closing(&o3), closing(&o));
    assert!(stderr(&o3).lines().all(|l| l.starts_with("warning: ") || l.starts_with("error: ")), "{}", stderr(&o3));
}

/// `--quiet` silences the progress and the summary, never a `warning:` line: neither the
/// failed checks' nor the scenario's load warnings (printed before the run).
#[test]
fn quiet_keeps_every_warning() {
    let dir = tempfile::tempdir().unwrap();
    let coarse = lift_edited(&[("dt = 0.001", "dt = 0.15"), ("duration = 4.0", "duration = 0.3")]);
    for quiet in [false, true] {
        let extra: &[&str] = if quiet { &["--quiet", "--strict"] } else { &["--strict"] };
        let (o, _) = simulate(dir.path(), "coarse", &coarse, extra);
        assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
        assert_eq!(o.stdout.is_empty(), quiet);
        let w = warnings(&o);
        assert!(w.iter().any(|l| l.contains("coarse.toml: ") && l.contains("controller.kp/kd")), "{w:?}");
        assert!(closing(&o).starts_with("error: ") && closing(&o).contains("(scenario_warnings"), "{}", closing(&o));
        // Each load warning once.
        let first = w.iter().find(|l| l.contains("controller.kp/kd")).unwrap();
        assert_eq!(w.iter().filter(|l| *l == first).count(), 1, "{w:?}");
    }
    // Allowed, the load warnings are no check and no warning line.
    let (o, _) = simulate(dir.path(), "coarse_ok", &format!("{coarse}\n[checks]\nscenario_warnings = true\nmax_pose_error = false\nmax_orientation_error = false\nmax_eps_error = false\nsaturation = true\nlimits = false\n"), &["--strict", "--quiet"]);
    assert!(!stderr(&o).contains("controller.kp/kd"), "{}", stderr(&o));
}

/// Each default check fails a strict run of a scenario without a `[checks]` table: exit 3,
/// the check named in the closing line and in the summary's; with the failed checks switched
/// off by their keys, the same run exits 0; each key alone removes its check from the line.
#[test]
fn each_default_check_fails_a_strict_run_without_a_checks_table() {
    let dir = tempfile::tempdir().unwrap();
    let friction = example("lift_patch_friction.toml");
    let cases: Vec<(&str, String, &str, &[&str])> = vec![
        // A 28 kg box: torques clipped at every step, the box falls behind.
        ("heavy", lift_edited(&[("mass = 2.0 ", "mass = 28.0 ")]), "saturation", &["saturation = true", "limits = false", "max_pose_error = false", "max_orientation_error = false", "max_eps_error = false"]),
        // The default lift held by 4 cm patches: both grasps lost.
        ("patch", example("lift_patch.toml").replacen("duration = 4.0", "duration = 0.3", 1), "min_grasp_margin", &["min_grasp_margin = false"]),
        // Soft gains and a controller that believes the box weighs 2.6 kg: 9 cm of pose error.
        (
            "pose",
            lift_edited(&[("kp = 100.0 ", "kp = 4.0 "), ("kd = 20.0 ", "kd = 4.0 "), ("# [controller.object]", "[controller.object]"), ("# mass = 2.4", "mass = 2.6")]),
            "max_pose_error",
            &["max_pose_error = false", "max_orientation_error = false"],
        ),
        // A friction policy asked for a margin no squeeze gives: its program falls back.
        ("fallback", friction.replacen("duration = 4.0", "duration = 0.05", 1).replacen("margin = 0.1", "margin = 0.99", 1), "policy_fallback", &["policy_fallback = true", "min_grasp_margin = false", "saturation = true"]),
    ];
    for (name, text, key, off) in cases {
        assert!(!text.contains("\n[checks]"), "{name}: no [checks] table");
        let (o, out) = simulate(dir.path(), name, &text, &["--strict"]);
        assert_eq!(o.status.code(), Some(3), "{name}: {}", stderr(&o));
        let last = closing(&o);
        assert!(last.starts_with("error: ") && last.contains(key) && last.ends_with("(--strict); the log is complete"), "{name}: {last}");
        let listed = &last[last.find('(').unwrap() + 1..last.find(')').unwrap()];
        assert!(listed.split(", ").any(|k| k == key), "{name}: {listed}");
        assert!(stdout(&o).lines().last().unwrap().contains(&format!("failed ({listed})")), "{name}: {}", stdout(&o));
        assert!(read_log(&out).unwrap().recovered.is_none(), "{name}: a complete log");
        // Every failed check switched off: exit 0 with no warning.
        let (o, _) = simulate(dir.path(), name, &format!("{text}\n[checks]\n{}\n", off.join("\n")), &["--strict"]);
        assert_eq!(o.status.code(), Some(0), "{name}: {}", stderr(&o));
        assert!(warnings(&o).is_empty(), "{name}: {:?}", warnings(&o));
        assert!(stdout(&o).lines().last().unwrap().trim().starts_with("checks: all "), "{name}: {}", stdout(&o));
        // The check's own key alone: it is gone from the closing line (others may remain).
        let (o, _) = simulate(dir.path(), name, &format!("{text}\n[checks]\n{}\n", off[0]), &["--strict"]);
        assert!(!stderr(&o).lines().any(|l| l.starts_with("error: ") && l.contains(key)), "{name}: {}", stderr(&o));
    }
}

/// Without a `[checks]` table, `--strict` checks the defaults; each key sets a bound or
/// switches its check off (a number key with `false`), and `true` is no bound.
#[test]
fn strict_without_a_checks_table_checks_the_defaults() {
    let dir = tempfile::tempdir().unwrap();
    let text = example("too_fast.toml");
    let cut = &text[..text.find("\n[checks]").unwrap()];
    let (o, _) = simulate(dir.path(), "no_table", cut, &["--strict"]);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    // The peak orientation error, 1 deg, is within the default 5 deg.
    assert_eq!(closing(&o), "error: 4 of 10 checks failed (limits, saturation, max_pose_error, max_eps_error) (--strict); the log is complete");
    assert!(stderr(&o).contains("(max_pose_error = 0.01 m)") && stderr(&o).contains("(max_eps_error: 10.000 N = 5 N + 0.5 × the peak asked)"), "{}", stderr(&o));
    // limits = false turns that one off (9 evaluated); the other warnings stay.
    let (o, _) = simulate(dir.path(), "off", &format!("{cut}\n[checks]\nlimits = false\n"), &["--strict"]);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    assert_eq!(closing(&o), "error: 3 of 9 checks failed (saturation, max_pose_error, max_eps_error) (--strict); the log is complete");
    assert!(!stderr(&o).contains("warning: joints beyond"), "a check switched off prints nothing");
    let (o, _) = simulate(dir.path(), "all_off", &format!("{cut}\n[checks]\nlimits = false\nsaturation = true\nmax_pose_error = false\nmax_orientation_error = false\nmax_eps_error = 1e9\n"), &["--strict"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert_eq!(stdout(&o).lines().last(), Some("  checks: all 6 passed"));
    // `true` is not a bound.
    let (o, _) = simulate(dir.path(), "true", &format!("{cut}\n[checks]\nmax_pose_error = true\n"), &["--strict"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("checks.max_pose_error = true") && stderr(&o).trim().lines().count() == 1, "{}", stderr(&o));
}

/// Each bound of a two-arm `[checks]` table fails at 0 (every figure of the lift is positive)
/// and passes at a generous bound.
#[test]
fn each_two_arm_check_fails_and_passes() {
    let dir = tempfile::tempdir().unwrap();
    for key in ["max_pose_error", "max_orientation_error", "max_eps_error", "max_eps_moment_error", "max_closure_error", "max_closure_rotation"] {
        let (o, _) = simulate(dir.path(), key, &lift_with(0.3, &format!("{key} = 0.0")), &["--strict"]);
        assert_eq!(o.status.code(), Some(3), "{key}: {}", stderr(&o));
        let w = warnings(&o);
        assert_eq!(w.len(), 1, "{key}: {w:?}");
        assert!(w[0].contains(&format!("({key} = 0")), "{}", w[0]);
        assert_eq!(closing(&o), format!("error: 1 of {} checks failed ({key}) (--strict); the log is complete", if key.contains("moment") || key.contains("closure") { 11 } else { 10 }));
        let (o, _) = simulate(dir.path(), key, &lift_with(0.3, &format!("{key} = 1000")), &["--strict"]);
        assert_eq!(o.status.code(), Some(0), "{key}: {}", stderr(&o));
    }
    // saturation = false passes on the lift (no torque clipped) and fails on the too-fast move.
    let (o, _) = simulate(dir.path(), "sat", &lift_with(0.3, "saturation = false\nlimits = true"), &["--strict"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let text = example("too_fast.toml");
    let cut = &text[..text.find("\n[checks]").unwrap()];
    let (o, _) = simulate(dir.path(), "sat", &format!("{cut}\n[checks]\nlimits = false\nmax_pose_error = false\nmax_orientation_error = false\nmax_eps_error = false\n"), &["--strict"]);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    let w = warnings(&o);
    assert_eq!(w.len(), 1, "{w:?}");
    assert!(w[0].starts_with("warning: torque clipped at "), "{}", w[0]);
}

#[test]
fn each_contact_check_fails_and_passes() {
    let dir = tempfile::tempdir().unwrap();
    let plate = example("plate_circle.toml").replacen("duration = 4.0", "duration = 0.3", 1);
    assert!(plate.contains("duration = 0.3"));
    let (o, _) = simulate(dir.path(), "plain", &plate, &["--strict"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert_eq!(stdout(&o).lines().last(), Some("  checks: all 4 passed"));
    assert!(stdout(&o).contains("robot peaks:      |τ| not recorded; |q̇| "), "{}", stdout(&o));
    for key in ["max_motion_error", "max_force_error", "max_drift"] {
        let (o, _) = simulate(dir.path(), key, &format!("{plate}\n[checks]\n{key} = 0.0\n"), &["--strict"]);
        assert_eq!(o.status.code(), Some(3), "{key}: {}", stderr(&o));
        assert!(stderr(&o).contains(&format!("({key} = 0")) && closing(&o).contains(&format!("({key})")), "{}", stderr(&o));
        let (o, _) = simulate(dir.path(), key, &format!("{plate}\n[checks]\n{key} = 1000.0\nseparation = false\nlimits = true\n"), &["--strict"]);
        assert_eq!(o.status.code(), Some(0), "{key}: {}", stderr(&o));
    }
    // A contact that separates at once and goes on bilaterally fails `separation` by default;
    // separation = true allows it.
    let pulling = plate.replace("newtons = 10.0", "newtons = -5.0").replace("on_separation = \"stop\"", "on_separation = \"bilateral\"");
    let (o, out) = simulate(dir.path(), "pull", &pulling, &["--strict"]);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    assert!(stderr(&o).contains("warning: the contact separated at "), "{}", stderr(&o));
    assert!(closing(&o).contains("separation"), "{}", closing(&o));
    assert!(read_log(&out).unwrap().recovered.is_none());
    let (o, _) = simulate(dir.path(), "pull", &format!("{pulling}\n[checks]\nseparation = true\nmax_force_error = false\n"), &["--strict"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(!stderr(&o).contains("separated"), "{}", stderr(&o));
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
        ("string", lift_with(0.1, "max_pose_error = \"0.1\""), vec!["max_pose_error", "a non-negative number, or false"]),
        ("true", lift_with(0.1, "min_grasp_margin = true"), vec!["checks.min_grasp_margin = true", "or false to switch the check off"]),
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
    assert!(err.contains("warning: torque clipped at the effort limit"), "{err}");
    assert!(!err.contains("--strict"), "the failure, not the checks, sets the status: {err}");
    assert!(read_log(&out).unwrap().recovered.is_none());
}

/// A run that passes every check still says how close it came: the default lift with a 6 kg
/// box clips nothing, but a wrist joint reaches about 90 % of its effort limit.
#[test]
fn a_passing_run_says_how_close_it_came_to_the_limits() {
    let dir = tempfile::tempdir().unwrap();
    let (o, _) = simulate(dir.path(), "six", &lift_edited(&[("mass = 2.0 ", "mass = 6.0 ")]), &["--strict"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let s = stdout(&o);
    assert!(s.contains("  limits:           0 of 4001 steps with a clipped torque"), "{s}");
    for arm in ["arm1", "arm2"] {
        let line = s.lines().find(|l| l.starts_with(&format!("  {arm} peaks:"))).unwrap();
        let pct: f64 = line.split("|τ| ").nth(1).unwrap().split(' ').next().unwrap().parse().unwrap();
        assert!(pct > 85.0 && pct < 100.0 && line.contains("% of its limit at \"panda_joint6\""), "{line}");
    }
    assert_eq!(s.lines().last(), Some("  checks: all 10 passed"));
}
