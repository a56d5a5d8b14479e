//! Joint limits in `chaindyn simulate`: the `/limits` channel of both scenario kinds,
//! `simulation.limits = "stop"` (exit 1, one line, a valid log up to the row), and an initial
//! state outside the limits refused in one line with no log.

use chaindyn_cli::read::read_log;
use chaindyn_cli::scenario::DEFAULT_SCENARIO;
use std::path::Path;
use std::process::{Command, Output};

fn run(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_chaindyn")).args(args).output().expect("runs")
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).to_string()
}

/// The default scenario with a 0.5 m lift in 0.1 s, logged at every step.
fn too_fast(limits: &str) -> String {
    let text = DEFAULT_SCENARIO
        .replace("translation = [0.0, 0.0, 0.2]", "translation = [0.0, 0.0, 0.5]")
        .replace("duration = 2.0", "duration = 0.1")
        .replace("duration = 4.0", "duration = 0.3")
        .replace("log_rate = 100.0", "log_rate = 1000.0");
    assert_ne!(text, DEFAULT_SCENARIO);
    text.replace("[simulation]\n", &format!("[simulation]\nlimits = \"{limits}\"\n"))
}

#[test]
fn the_limits_channel_flags_what_the_joint_states_show() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("fast.toml");
    std::fs::write(&file, too_fast("report")).unwrap();
    let out = dir.path().join("fast.mcap");
    let o = run(&["simulate", s(&file), "--out", s(&out), "--quiet"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let log = read_log(&out).unwrap();
    assert_eq!(log.schemas["/limits"], "chaindyn.JointLimits");
    let limits = &log.topics["/limits"];
    let rows = limits["log_time"].data.len();
    assert_eq!(rows, 301);
    assert_eq!(rows, log.topics["/arm1/joint_states"]["log_time"].data.len());
    for field in ["position", "velocity", "torque"] {
        assert_eq!(limits[field].width, 14, "{field}");
        assert!(limits[field].data.iter().all(|&x| x == 0.0 || x == 1.0), "{field}");
    }
    // Velocity flags where the joint states' speeds pass the Panda's limits (2.175 rad/s for
    // joints 1-4, 2.61 for 5-7).
    let vmax = [2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61];
    for (a, topic) in ["/arm1/joint_states", "/arm2/joint_states"].iter().enumerate() {
        let v = &log.topics[*topic]["velocity"].data;
        for k in 0..rows {
            for j in 0..7 {
                let flagged = limits["velocity"].data[k * 14 + 7 * a + j] == 1.0;
                assert_eq!(flagged, v[k * 7 + j].abs() > vmax[j], "row {k} arm {a} joint {j}");
            }
        }
    }
    // The too-fast move clips torques.
    assert!(limits["torque"].data.iter().any(|&x| x == 1.0));
}

#[test]
fn stop_exits_1_with_one_line_and_a_valid_log_up_to_the_row() {
    let dir = tempfile::tempdir().unwrap();
    let report = dir.path().join("report.toml");
    std::fs::write(&report, too_fast("report")).unwrap();
    let full = dir.path().join("report.mcap");
    assert!(run(&["simulate", s(&report), "--out", s(&full), "--quiet"]).status.success());
    let full = read_log(&full).unwrap();
    let flags = |k: usize| ["position", "velocity", "torque"].iter().any(|f| full.topics["/limits"][*f].data[k * 14..(k + 1) * 14].iter().any(|&x| x == 1.0));
    let first = (0..full.topics["/limits"]["log_time"].data.len()).find(|&k| flags(k)).expect("a row beyond a limit");

    let file = dir.path().join("stop.toml");
    std::fs::write(&file, too_fast("stop")).unwrap();
    let out = dir.path().join("stop.mcap");
    let o = run(&["simulate", s(&file), "--out", s(&out), "--quiet"]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    // The lift of 0.5 m also leaves the arms' reach (the pre-flight's warning), then one error.
    let err = stderr(&o);
    // One error line, after the warnings of the failed checks (which --quiet keeps).
    let lines: Vec<&str> = err.lines().collect();
    assert!(lines[0].starts_with("warning: the reference leaves arm \"arm1\"'s reach at t = "), "{err}");
    assert!(lines[..lines.len() - 1].iter().all(|l| l.starts_with("warning: ")), "{err}");
    assert_eq!(lines.iter().filter(|l| l.starts_with("error: ")).count(), 1, "{err}");
    let err = lines.last().unwrap().to_string();
    for part in ["error: joint limit reached at t = ", &format!("(step {first})"), "arm ", "joint 'panda_joint", "limit"] {
        assert!(err.contains(part), "{part}: {err}");
    }
    let log = read_log(&out).unwrap();
    assert!(log.recovered.is_none());
    for topic in ["/limits", "/arm1/joint_states", "/internal_wrench"] {
        let n = log.topics[topic]["log_time"].data.len();
        assert_eq!(n, first + 1, "{topic}");
        assert_eq!(log.topics[topic]["log_time"].data[..], full.topics[topic]["log_time"].data[..n]);
    }
    assert_eq!(log.topics["/arm1/joint_states"]["position"].data[..], full.topics["/arm1/joint_states"]["position"].data[..(first + 1) * 7]);
    assert!(!dir.path().join("stop.mcap.partial").exists());
}

#[test]
fn an_initial_state_outside_the_limits_is_one_line_and_no_log() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("bad.toml");
    // panda_joint4's range is [-3.0718, -0.0698].
    let text = DEFAULT_SCENARIO.replacen("q0 = [0.000403, -0.245792, -0.000250, -2.149647,", "q0 = [0.000403, -0.245792, -0.000250, 0.5,", 1);
    assert_ne!(text, DEFAULT_SCENARIO);
    std::fs::write(&file, &text).unwrap();
    let out = dir.path().join("bad.mcap");
    let o = run(&["simulate", s(&file), "--out", s(&out), "--quiet"]);
    assert!(!o.status.success());
    let err = stderr(&o);
    assert_eq!(err.lines().count(), 1, "{err}");
    for part in ["arm 1", "panda_joint4", "0.5", "-0.0698"] {
        assert!(err.contains(part), "{part}: {err}");
    }
    assert!(!out.exists() && !dir.path().join("bad.mcap.partial").exists());
    // A policy that is not one of the names.
    let text = DEFAULT_SCENARIO.replace("[simulation]\n", "[simulation]\nlimits = \"warn\"\n");
    std::fs::write(&file, &text).unwrap();
    let o = run(&["simulate", s(&file), "--out", s(&out), "--quiet"]);
    let err = stderr(&o);
    assert!(!o.status.success() && err.lines().count() == 1 && err.contains("simulation.limits") && err.contains("\"stop\""), "{err}");
}

#[test]
fn a_contact_run_logs_limits_too() {
    let dir = tempfile::tempdir().unwrap();
    let examples = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples");
    let text = std::fs::read_to_string(examples.join("plate_circle.toml")).unwrap();
    let text = text.replace("[simulation]\n", "[simulation]\nlimits = \"report\"\n");
    let file = dir.path().join("plate.toml");
    std::fs::write(&file, &text).unwrap();
    let out = dir.path().join("plate.mcap");
    let o = run(&["simulate", s(&file), "--out", s(&out), "--quiet"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let log = read_log(&out).unwrap();
    let limits = &log.topics["/limits"];
    assert_eq!(limits["log_time"].data.len(), log.topics["/robot/joint_states"]["log_time"].data.len());
    assert_eq!(limits["position"].width, 7);
    // The shipped circle stays within the Panda's limits.
    assert!(limits["position"].data.iter().chain(&limits["velocity"].data).chain(&limits["torque"].data).all(|&x| x == 0.0));
}
