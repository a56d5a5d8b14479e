//! End-to-end tests of `chaindyn simulate`: valid logs, one clear line for bad scenarios and no
//! log left behind, interrupted and diverging runs leave valid logs.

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

fn run(args: &[&str]) -> Output {
    bin().args(args).output().expect("runs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).to_string()
}

/// The names of the crates in `cargo tree` of this package's normal dependencies, with the
/// feature arguments `features` (this lock file, offline).
fn dependency_names(features: &[&str]) -> Vec<String> {
    let manifest = Path::new(env!("CARGO_MANIFEST_DIR")).join("Cargo.toml");
    let o = Command::new(env!("CARGO"))
        .args(["tree", "--offline", "--locked", "-e", "normal", "--prefix", "none", "-p", "chaindyn-cli", "--manifest-path"])
        .arg(&manifest)
        .args(features)
        .output()
        .expect("cargo runs");
    assert!(o.status.success(), "cargo tree: {}", stderr(&o));
    String::from_utf8_lossy(&o.stdout).lines().filter_map(|l| l.split_whitespace().next()).map(str::to_string).collect()
}

#[test]
fn the_library_without_its_default_feature_has_no_command_line_dependency() {
    let terminal = ["clap", "clap_builder", "indicatif", "console", "ctrlc"];
    let lean = dependency_names(&["--no-default-features"]);
    assert!(lean.iter().any(|n| n == "parquet") && lean.iter().any(|n| n == "mcap"), "{lean:?}");
    let found: Vec<&str> = terminal.iter().copied().filter(|t| lean.iter().any(|n| n == t)).collect();
    assert!(found.is_empty(), "chaindyn-cli --no-default-features depends on {found:?}");
    // The same listing names them with the default feature `cli` (the binary's).
    let full = dependency_names(&[]);
    for t in terminal {
        assert!(full.iter().any(|n| n == t), "{t} is not in the default build: {full:?}");
    }
}

#[test]
fn default_scenario_writes_a_complete_log() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run.mcap");
    let o = run(&["simulate", "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let summary = String::from_utf8_lossy(&o.stdout);
    assert!(summary.contains("real time") && summary.contains("max closure error"), "{summary}");
    let log = read_log(&out).unwrap();
    for (topic, _) in chaindyn_cli::log::TOPICS {
        // 4 s logged at 100 Hz: the state at the start of each logged step, then the final one.
        let expect = if *topic == "/scene" { 1 } else { 401 };
        let n = log.topics[*topic]["log_time"].data.len();
        assert_eq!(n, expect, "{topic}");
    }
    assert_eq!(log.schemas["/tf"], "foxglove.FrameTransforms");
    assert_eq!(log.schemas["/arm1/joint_states"], "sensor_msgs/JointState");
    let meta = &log.metadata["chaindyn"];
    assert_eq!(meta["scenario"], DEFAULT_SCENARIO);
    assert!(!meta["git_revision"].is_empty() && meta.contains_key("chaindyn_version"));
    // Physics in the log: closure below 1e-6 throughout, the squeeze held, the box lifted.
    let closure = &log.topics["/closure_error"]["norm"].data;
    assert!(closure.iter().all(|&c| c < 1e-6));
    let w = &log.topics["/internal_wrench"];
    let (f, fr) = (&w["force"].data, &w["force_ref"].data);
    let k = f.len() / 3 - 1;
    let err: f64 = (0..3).map(|i| (f[3 * k + i] - fr[3 * k + i]).powi(2)).sum::<f64>().sqrt();
    assert!(err < 0.2, "squeeze error {err}");
    let z = &log.topics["/object/pose"]["pose.position"].data;
    assert!((z[3 * k + 2] - z[2] - 0.2).abs() < 1e-3);
    // Every link of both arms, the tools and the object are framed.
    let tf = &log.topics["/tf"];
    for frame in ["arm1/panda_link3", "arm2/panda_hand", "arm1/tool", "object"] {
        assert!(tf.contains_key(&format!("transforms.{frame}.translation")), "{frame}");
    }
    assert!(!dir.path().join("run.mcap.partial").exists());
}

#[test]
fn every_example_scenario_runs() {
    let dir = tempfile::tempdir().unwrap();
    for entry in std::fs::read_dir(examples()).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().and_then(|e| e.to_str()) != Some("toml") {
            continue;
        }
        let out = dir.path().join(path.file_name().unwrap()).with_extension("mcap");
        let o = run(&["simulate", path.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"]);
        assert!(o.status.success(), "{}: {}", path.display(), stderr(&o));
        assert!(o.stdout.is_empty(), "--quiet prints nothing");
        let log = read_log(&out).unwrap();
        if log.topics.contains_key("/contact/force") {
            // Contact: the tool stays on the surface, pressing with the commanded force.
            assert!(log.topics["/contact/errors"]["drift"].data.iter().all(|&c| c < 1e-6), "{}", path.display());
            let fe = &log.topics["/contact/errors"]["force_error"];
            assert!(fe.data.chunks(fe.width).all(|r| r[0].abs() < 0.1), "{}: normal force error", path.display());
            for topic in ["/tf", "/scene", "/robot/joint_states", "/contact/errors"] {
                assert!(log.topics.contains_key(topic), "{topic}");
            }
        } else {
            assert!(log.topics["/closure_error"]["norm"].data.iter().all(|&c| c < 1e-6), "{}", path.display());
        }
    }
}

#[test]
fn a_contact_that_would_pull_stops_with_the_time_and_keeps_its_log() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(examples().join("plate_circle.toml")).unwrap();
    // Pulling with 5 N on a unilateral contact: separation at the first step.
    let file = dir.path().join("pull.toml");
    std::fs::write(&file, text.replace("newtons = 10.0", "newtons = -5.0")).unwrap();
    let out = dir.path().join("run.mcap");
    let o = run(&["simulate", file.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("t ="), "{}", stderr(&o));
    let log = read_log(&out).unwrap();
    assert_eq!(log.topics["/contact/force"]["separated"].data.last(), Some(&1.0));
    // Bilateral: the same run goes on, marking the steps.
    std::fs::write(&file, text.replace("newtons = 10.0", "newtons = -5.0").replace("on_separation = \"stop\"", "on_separation = \"bilateral\"").replace("duration = 4.0", "duration = 0.2")).unwrap();
    let o = run(&["simulate", file.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let sep = &read_log(&out).unwrap().topics["/contact/force"]["separated"].data;
    assert_eq!(sep.len(), 21, "the initial state and every 10th of 200 steps");
    assert!(sep.iter().all(|&s| s == 1.0), "{sep:?}");
}

/// Write `text` as a scenario, run it, and expect one error line containing every `needle`,
/// a non-zero exit and no log file.
fn rejects(name: &str, text: &str, needles: &[&str]) {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join(format!("{name}.toml"));
    std::fs::write(&file, text).unwrap();
    let out = dir.path().join("run.mcap");
    let o = run(&["simulate", file.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{name}: {err}");
    assert_eq!(err.trim().lines().count(), 1, "{name}: one line expected, got {err}");
    assert!(err.contains(&format!("{name}.toml")), "{name}: the file is named: {err}");
    for n in needles {
        assert!(err.contains(n), "{name}: `{n}` not in: {err}");
    }
    assert!(!out.exists() && !dir.path().join("run.mcap.partial").exists(), "{name}: no log left behind");
}

#[test]
fn bad_scenarios_give_one_clear_line_and_no_log() {
    rejects("unknown_key", &DEFAULT_SCENARIO.replace("log_rate = 100.0", "log_rate = 100.0\nspeed = 3"), &["speed", "unknown field"]);
    rejects("wrong_type", &DEFAULT_SCENARIO.replace("duration = 4.0", "duration = \"long\""), &["duration", "line 6"]);
    rejects("missing_key", &DEFAULT_SCENARIO.replace("mass = 2.0                          # kg", "# no mass"), &["mass"]);
    let urdf = DEFAULT_SCENARIO.replacen("model = \"panda\"", "urdf = \"no/such/robot.urdf\"", 1);
    rejects("urdf_missing", &urdf, &["arm[0].urdf", "no/such/robot.urdf"]);
    rejects("bad_model", &DEFAULT_SCENARIO.replacen("model = \"panda\"", "model = \"kuka\"", 1), &["arm[0].model", "kuka", "panda"]);
    rejects("unlocked", &DEFAULT_SCENARIO.replacen("locked = { panda_finger_joint1 = 0.02, panda_finger_joint2 = 0.02 }", "", 1), &["arm[0]", "panda_finger_joint1"]);
    rejects("short_q0", &DEFAULT_SCENARIO.replacen("q0 = [0.000403, ", "q0 = [", 1), &["arm[0].q0", "expected 7"]);
    let far = DEFAULT_SCENARIO.replacen("q0 = [0.000403, -0.245792", "q0 = [0.5, -0.245792", 1);
    rejects("far_from_closing", &far, &["arm.q0", "cannot be closed"]);
    let apart = DEFAULT_SCENARIO.replace("xyz = [0.0, -0.15, 0.0]", "xyz = [0.0, -1.5, 0.0]").replace("xyz = [0.0, 0.15, 0.0]", "xyz = [0.0, 1.5, 0.0]");
    rejects("cannot_close", &apart, &["arm.q0", "cannot be closed"]);
    rejects("bad_integrator", &DEFAULT_SCENARIO.replace("integrator = \"rk4\"", "integrator = \"leapfrog\""), &["simulation.integrator", "leapfrog"]);
    rejects("bad_c1", &DEFAULT_SCENARIO.replace("c1 = 0.5", "c1 = 1.5"), &["load_distribution", "[0, 1]"]);
    rejects("bad_mass", &DEFAULT_SCENARIO.replace("mass = 2.0 ", "mass = -2.0 "), &["object.mass"]);
    rejects("one_arm", &DEFAULT_SCENARIO.replacen("[[arm]]\nname = \"arm2\"", "[[ignored]]\nname = \"arm2\"", 1), &["ignored"]);
    rejects("negative_dt", &DEFAULT_SCENARIO.replace("dt = 0.001", "dt = -0.001"), &["simulation.dt"]);
    rejects("not_toml", "[simulation\nduration = 1", &["line 1"]);
    let plate = std::fs::read_to_string(examples().join("plate_circle.toml")).unwrap();
    rejects("bad_environment", &plate.replace("kind = \"passive\"", "kind = \"water\""), &["environment.kind", "water"]);
    rejects("bad_contact", &plate.replace("kind = \"face\"", "kind = \"glue\""), &["contact.kind", "glue"]);
    rejects("plate_stiffness", &plate.replace("stiffness = [2000.0, 50.0, 50.0]", "stiffness = [2000.0]"), &["environment.stiffness", "expected 3"]);
    rejects("contact_unknown_key", &plate.replace("period = 4.0", "period = 4.0\nwobble = 1"), &["reference.motion.wobble"]);
    rejects("bad_motion_frame", &plate.replace("frame = \"surface\"", "frame = \"plate\""), &["reference.motion.frame", "plate"]);
    rejects("feedforward_in_world", &plate.replace("frame = \"surface\"", "frame = \"world\""), &["controller.constraint_feedforward", "surface"]);
    // A scenario file that does not exist.
    let o = run(&["simulate", "/no/such/scenario.toml", "--out", "/tmp/never.mcap"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("/no/such/scenario.toml"));
}

#[test]
fn an_interrupted_run_leaves_a_valid_log() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("long.toml");
    std::fs::write(&file, DEFAULT_SCENARIO.replace("duration = 4.0", "duration = 600.0")).unwrap();
    let out = dir.path().join("run.mcap");
    let child = bin().args(["simulate", file.to_str().unwrap(), "--out", out.to_str().unwrap()]).stdout(std::process::Stdio::piped()).stderr(std::process::Stdio::piped()).spawn().unwrap();
    std::thread::sleep(std::time::Duration::from_millis(1000));
    let status = Command::new("kill").args(["-INT", &child.id().to_string()]).status().unwrap();
    assert!(status.success());
    let o = child.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(130), "{}", stderr(&o));
    assert!(stderr(&o).contains("interrupted at t ="));
    let log = read_log(&out).unwrap();
    let n = log.topics["/tf"]["log_time"].data.len();
    assert!(n > 10, "messages logged before the interrupt: {n}");
    // Every per-step channel has the same number of messages.
    for (topic, _) in chaindyn_cli::log::TOPICS.iter().filter(|(t, _)| *t != "/scene") {
        assert_eq!(log.topics[*topic]["log_time"].data.len(), n, "{topic}");
    }
}

#[test]
fn a_diverging_run_fails_but_keeps_its_log() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("diverge.toml");
    let text = DEFAULT_SCENARIO
        .replace("dt = 0.001", "dt = 0.01")
        .replace("torque_limits = true", "torque_limits = false")
        .replace("kp = 100.0", "kp = 1e9")
        .replace("kd = 20.0", "kd = 0.0")
        .replace("translation = [0.0, 0.0, 0.2]", "translation = [0.0, 0.0, 1.0]")
        .replace("duration = 2.0", "duration = 0.02");
    std::fs::write(&file, text).unwrap();
    let out = dir.path().join("run.mcap");
    let o = run(&["simulate", file.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("diverged") || stderr(&o).contains("at t ="), "{}", stderr(&o));
    let log = read_log(&out).unwrap();
    assert!(!log.topics["/tf"]["log_time"].data.is_empty());
}

#[test]
fn the_default_scenario_is_printable_and_parses() {
    let o = run(&["default-scenario"]);
    assert!(o.status.success());
    assert_eq!(String::from_utf8_lossy(&o.stdout), DEFAULT_SCENARIO);
    let o = run(&["simulate", "--bogus"]);
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn the_help_points_to_pages_of_the_manual_that_exist() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    for command in ["simulate", "sweep"] {
        let o = run(&[command, "--help"]);
        assert!(o.status.success(), "{command} --help: {}", stderr(&o));
        let text = String::from_utf8_lossy(&o.stdout).into_owned();
        assert!(!text.contains("README"), "{command} --help still points to the README:\n{text}");
        let pages: Vec<&str> = text.split(|c: char| c.is_whitespace() || c == ',' || c == '(' || c == ')').filter(|w| w.starts_with("docs/")).map(|w| w.trim_end_matches('.')).collect();
        assert!(!pages.is_empty(), "{command} --help names no page of docs/:\n{text}");
        for page in pages {
            assert!(root.join(page).is_file(), "{command} --help names {page}, which does not exist");
        }
    }
}
