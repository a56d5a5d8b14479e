//! Grasps held by friction in `chaindyn simulate`: the `/grasp/<arm>` channels of
//! examples/lift_patch.toml against the margin recomputed here from the logged tool wrenches
//! and object pose (the closed-form cone of a patch written out, not the library's rows), the
//! summary line and the `warning:` line at the first slip, `simulation.on_slip = "stop"`
//! (exit 1, one line, a valid log up to that row), `[checks] min_grasp_margin` under
//! `--strict`, no grasp channel for rigid grasps, and bad contact specs refused in one line.

use crate::patch;

use chaindyn_cli::read::read_log;
use chaindyn_cli::scenario::DEFAULT_SCENARIO;
use patch::recomputed;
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

fn example() -> String {
    std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/lift_patch.toml")).unwrap()
}

/// examples/lift_patch.toml for 0.6 s, logged at every step, with `on_slip`.
fn short_patch(on_slip: &str) -> String {
    let text = example().replace("duration = 4.0", "duration = 0.6").replace("log_rate = 100.0", "log_rate = 1000.0").replace("on_slip = \"report\"", &format!("on_slip = \"{on_slip}\""));
    assert!(text.contains("duration = 0.6") && text.contains("log_rate = 1000.0") && text.contains(&format!("on_slip = \"{on_slip}\"")));
    text
}

#[test]
fn the_patch_example_logs_each_grasps_margin_and_warns_at_the_first_slip() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("patch.toml");
    std::fs::write(&file, short_patch("report")).unwrap();
    let out = dir.path().join("patch.mcap");
    let o = run(&["simulate", s(&file), "--out", s(&out)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let log = read_log(&out).unwrap();
    let rows = log.topics["/object/pose"]["log_time"].data.len();
    assert_eq!(rows, 601);
    let oracle = recomputed(&log);
    let mut first: Option<usize> = None;
    for (i, arm) in ["arm1", "arm2"].iter().enumerate() {
        let topic = format!("/grasp/{arm}");
        assert_eq!(log.schemas[&topic], "chaindyn.GraspMargin");
        let g = &log.topics[&topic];
        assert_eq!(g["log_time"].data, log.topics["/object/pose"]["log_time"].data);
        assert_eq!((g["center_of_pressure"].width, g["margin"].width), (2, 1));
        for k in 0..rows {
            let m = g["margin"].data[k];
            assert!((m - oracle[k][i]).abs() <= 1e-6, "{topic} row {k}: {m} vs {}", oracle[k][i]);
            assert!((0.0..=4.0).contains(&g["binding_code"].data[k]));
            if m < 0.0 {
                first = Some(first.map_or(k, |f| f.min(k)));
            }
        }
        assert!(g["normal_force"].data.iter().all(|&n| n > 15.0 && n < 25.0));
    }
    let first = first.expect("the example slips");
    let t_first = log.topics["/object/pose"]["log_time"].data[first];
    // The summary's line, and a warning naming the first slip.
    let stdout = String::from_utf8_lossy(&o.stdout);
    let line = stdout.lines().find(|l| l.contains("grasps:")).unwrap_or_else(|| panic!("{stdout}"));
    assert!(line.contains("arm1 patch: min margin") && line.contains("lost at"), "{line}");
    let err = stderr(&o);
    let warnings: Vec<&str> = err.lines().filter(|l| l.starts_with("warning: the grasp of arm")).collect();
    assert!(!warnings.is_empty() && warnings.iter().any(|l| l.contains(&format!("first at t = {t_first:.4} s"))), "{err}");
}

#[test]
fn on_slip_stop_exits_1_with_one_line_and_a_valid_log_up_to_the_row() {
    let dir = tempfile::tempdir().unwrap();
    let report = dir.path().join("report.toml");
    std::fs::write(&report, short_patch("report")).unwrap();
    let full = dir.path().join("report.mcap");
    assert!(run(&["simulate", s(&report), "--out", s(&full), "--quiet"]).status.success());
    let full = read_log(&full).unwrap();
    let m = |arm: &str, k: usize| full.topics[&format!("/grasp/{arm}")]["margin"].data[k];
    let first = (0..full.topics["/grasp/arm1"]["margin"].data.len()).find(|&k| m("arm1", k) < 0.0 || m("arm2", k) < 0.0).expect("a slip");
    let arm = if m("arm1", first) < 0.0 { 1 } else { 2 };

    let file = dir.path().join("stop.toml");
    std::fs::write(&file, short_patch("stop")).unwrap();
    let out = dir.path().join("stop.mcap");
    let o = run(&["simulate", s(&file), "--out", s(&out), "--quiet"]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let err = stderr(&o);
    // One error line, after the warnings of the failed checks (which --quiet keeps).
    let lines: Vec<&str> = err.lines().collect();
    assert!(lines[..lines.len() - 1].iter().all(|l| l.starts_with("warning: the grasp of arm")), "{err}");
    assert_eq!(lines.iter().filter(|l| l.starts_with("error: ")).count(), 1, "{err}");
    let err = lines.last().unwrap().to_string();
    for part in [format!("error: grasp of arm {arm} lost at t = "), format!("(step {first})"), "binds".to_string()] {
        assert!(err.contains(&part), "{part}: {err}");
    }
    let log = read_log(&out).unwrap();
    assert!(log.recovered.is_none());
    for topic in ["/grasp/arm1", "/grasp/arm2", "/arm1/joint_states", "/contact_wrench/arm2"] {
        let n = log.topics[topic]["log_time"].data.len();
        assert_eq!(n, first + 1, "{topic}");
        assert_eq!(log.topics[topic]["log_time"].data[..], full.topics[topic]["log_time"].data[..n]);
    }
    assert_eq!(log.topics["/grasp/arm1"]["margin"].data[..], full.topics["/grasp/arm1"]["margin"].data[..first + 1]);
}

#[test]
fn strict_fails_a_min_grasp_margin_check_and_rigid_grasps_have_no_channel() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("checked.toml");
    std::fs::write(&file, short_patch("report").replace("duration = 0.6", "duration = 0.2") + "\n[checks]\nmin_grasp_margin = 0.0\n").unwrap();
    let out = dir.path().join("checked.mcap");
    let o = run(&["simulate", s(&file), "--out", s(&out), "--strict", "--quiet"]);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    assert!(stderr(&o).contains("warning: the grasp of arm1 (patch) could not hold its wrench at "), "{}", stderr(&o));
    assert!(stderr(&o).lines().last().unwrap().contains("(min_grasp_margin"), "{}", stderr(&o));
    // The default lift: rigid grasps, no margin, no /grasp channel.
    let file = dir.path().join("rigid.toml");
    std::fs::write(&file, DEFAULT_SCENARIO.replace("duration = 4.0", "duration = 0.05")).unwrap();
    let out = dir.path().join("rigid.mcap");
    let o = run(&["simulate", s(&file), "--out", s(&out)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("grasps:           arm1 rigid, no margin; arm2 rigid, no margin"), "{stdout}");
    let log = read_log(&out).unwrap();
    assert!(log.topics.keys().all(|t| !t.starts_with("/grasp")));
}

#[test]
fn bad_contact_specs_are_refused_in_one_line() {
    let dir = tempfile::tempdir().unwrap();
    let good = "contact = { kind = \"patch\", size = [0.04, 0.04], friction = 0.5 } },\n  { xyz = [0.0, 0.15, 0.0]";
    let text = example();
    assert!(text.contains(good));
    let cases: &[(&str, &str)] = &[
        ("contact = { kind = \"glue\", size = [0.04, 0.04], friction = 0.5 }", "object.grasps[0].contact.kind: expected \"rigid\", \"patch\", \"point\" or \"suction\", got \"glue\""),
        ("contact = { kind = \"patch\", size = [0.04, 0.04] }", "object.grasps[0].contact.friction: missing"),
        ("contact = { kind = \"patch\", friction = 0.5 }", "object.grasps[0].contact.size: missing"),
        ("contact = { kind = \"patch\", size = [0.04, 0.04, 0.1], friction = 0.5 }", "object.grasps[0].contact.size: expected 2 numbers"),
        ("contact = { kind = \"patch\", size = [0.04, -0.04], friction = 0.5 }", "object.grasps[0].contact.size[1]: expected a positive number"),
        ("contact = { kind = \"patch\", size = [0.04, 0.04], friction = 0.0 }", "object.grasps[0].contact.friction: expected a positive number"),
        ("contact = { kind = \"patch\", size = [0.04, 0.04], friction = nan }", "object.grasps[0].contact.friction: expected a finite number"),
        ("contact = { kind = \"point\", size = [0.04, 0.04], friction = 0.5 }", "object.grasps[0].contact.size: not a key of a \"point\" contact"),
        ("contact = { kind = \"rigid\", friction = 0.5 }", "object.grasps[0].contact.friction: not a key of a \"rigid\" contact"),
        ("contact = { kind = \"suction\", friction = 0.5, pull_off = 10.0, moment = 1.0 }", "object.grasps[0].contact.torsion: missing"),
        ("contact = { kind = \"patch\", size = [0.04, 0.04], friction = 0.5, grip = 1.0 }", "unknown field `grip`"),
    ];
    let out = dir.path().join("bad.mcap");
    for (i, (spec, expected)) in cases.iter().enumerate() {
        let file = dir.path().join(format!("bad{i}.toml"));
        std::fs::write(&file, text.replacen(good, &good.replace("contact = { kind = \"patch\", size = [0.04, 0.04], friction = 0.5 }", spec), 1)).unwrap();
        let o = run(&["simulate", s(&file), "--out", s(&out), "--quiet"]);
        let err = stderr(&o);
        assert!(!o.status.success() && err.lines().count() == 1 && err.contains(expected), "{spec}: {err}");
        assert!(!out.exists());
    }
    let file = dir.path().join("policy.toml");
    std::fs::write(&file, short_patch("warn")).unwrap();
    let o = run(&["simulate", s(&file), "--out", s(&out), "--quiet"]);
    let err = stderr(&o);
    assert!(!o.status.success() && err.lines().count() == 1 && err.contains("simulation.on_slip") && err.contains("\"stop\""), "{err}");
}
