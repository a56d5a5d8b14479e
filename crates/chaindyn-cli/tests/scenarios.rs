//! Scenario validation: every absurd value is refused at load with one line naming the file and
//! the key, names are checked, the run length is bounded, and the values that used to panic the
//! CLI end it with exit 1, one line and no log left behind.

use chaindyn_cli::scenario::{check_name, gain_warning, DEFAULT_SCENARIO};
use chaindyn_cli::{contact_scenario, scenario};
use std::path::{Path, PathBuf};
use std::process::Command;

fn examples() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples")
}

fn plate() -> String {
    std::fs::read_to_string(examples().join("plate_circle.toml")).unwrap()
}

/// `from` replaced by `to` in `text`, which must contain it.
fn edit(text: &str, from: &str, to: &str) -> String {
    assert!(text.contains(from), "`{from}` not in the scenario");
    text.replacen(from, to, 1)
}

/// The load error of a two-arm scenario, which must be refused and name the file.
fn dual_err(text: &str) -> String {
    match scenario::load(text, "case.toml", &examples()) {
        Ok(_) => panic!("accepted:\n{text}"),
        Err(e) => {
            let e = e.to_string();
            assert!(e.starts_with("case.toml: "), "{e}");
            assert_eq!(e.lines().count(), 1, "{e}");
            e
        }
    }
}

fn contact_err(text: &str) -> String {
    match contact_scenario::load(text, "case.toml", &examples()) {
        Ok(_) => panic!("accepted:\n{text}"),
        Err(e) => {
            let e = e.to_string();
            assert!(e.starts_with("case.toml: "), "{e}");
            assert_eq!(e.lines().count(), 1, "{e}");
            e
        }
    }
}

fn has(e: &str, needles: &[&str]) {
    for n in needles {
        assert!(e.contains(n), "`{n}` not in: {e}");
    }
}

/// Run the binary on `text` and expect exit 1, one `error:` line containing every needle, and
/// neither the log nor its `.partial`.
fn cli_refuses(text: &str, needles: &[&str]) {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("bad.toml");
    std::fs::write(&file, text).unwrap();
    let out = dir.path().join("run.mcap");
    let o = Command::new(env!("CARGO_BIN_EXE_chaindyn")).args(["simulate", file.to_str().unwrap(), "--out", out.to_str().unwrap()]).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "one line expected: {err}");
    assert!(err.starts_with("error: ") && err.contains("bad.toml"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    has(&err, needles);
    assert!(!out.exists() && !dir.path().join("run.mcap.partial").exists(), "no log left behind");
}

#[test]
fn shipped_examples_load_without_warnings() {
    for name in ["lift", "load_shift", "squeeze_step", "sway", "wrong_mass"] {
        let text = std::fs::read_to_string(examples().join(format!("{name}.toml"))).unwrap();
        let b = scenario::load(&text, name, &examples()).unwrap_or_else(|e| panic!("{e}"));
        assert!(b.warnings.is_empty(), "{name}: {:?}", b.warnings);
        assert_eq!(b.steps, (b.duration / b.options.dt).round() as usize);
    }
    let b = contact_scenario::load(&plate(), "plate", &examples()).unwrap_or_else(|e| panic!("{e}"));
    assert!(b.warnings.is_empty(), "{:?}", b.warnings);
    assert_eq!(b.steps, 4000);
}

// ---- values that used to panic (log3 on NaN, the object's eigenvalue sort) ----

#[test]
fn huge_or_infinite_rotations_are_refused_by_key() {
    let e = dual_err(&edit(DEFAULT_SCENARIO, "rotation = [0.0, 0.0, 30.0]", "rotation = [1e308, 0, 0]"));
    has(&e, &["reference.pose.rotation[0]", "magnitude at most 1e12"]);
    let e = dual_err(&edit(DEFAULT_SCENARIO, "rotation = [0.0, 0.0, 30.0]", "rotation = [inf, 0, 0]"));
    has(&e, &["reference.pose.rotation[0]", "finite", "inf"]);
    let e = dual_err(&edit(DEFAULT_SCENARIO, "rotation = [0.0, 0.0, 30.0]", "rotation = [nan, 0, 0]"));
    has(&e, &["reference.pose.rotation[0]", "finite", "NaN"]);
}

#[test]
fn non_finite_poses_are_refused_by_key() {
    let e = dual_err(&edit(DEFAULT_SCENARIO, "tool_pose = { xyz = [0.0, 0.0, 0.1] }", "tool_pose = { xyz = [0.0, 0.0, 0.1], rpy = [nan, 0.0, 0.0] }"));
    has(&e, &["arm[0].tool_pose.rpy[0]", "finite"]);
    let e = dual_err(&edit(DEFAULT_SCENARIO, "tool_pose = { xyz = [0.0, 0.0, 0.1] }", "tool_pose = { xyz = [0.0, 0.0, 0.1], rpy = [0.0, -inf, 0.0] }"));
    has(&e, &["arm[0].tool_pose.rpy[1]", "finite"]);
    let e = dual_err(&edit(DEFAULT_SCENARIO, "rpy = [0.0, -1.5707963267948966, 1.5707963267948966]", "rpy = [0.0, nan, 1.5707963267948966]"));
    has(&e, &["object.grasps[1].rpy[1]", "finite"]);
    let e = contact_err(&edit(&plate(), "rpy = [3.141592653589793, 0.0, 0.0]", "rpy = [inf, 0.0, 0.0]"));
    has(&e, &["reference.motion.rpy[0]", "finite"]);
}

#[test]
fn a_nan_object_inertia_is_refused_by_key() {
    let text = edit(DEFAULT_SCENARIO, "size = [0.2, 0.3, 0.15]", "inertia = [[nan, 0.0, 0.0], [0.0, 0.02, 0.0], [0.0, 0.0, 0.02]]");
    has(&dual_err(&text), &["object.inertia[0][0]", "finite"]);
    // The core refuses it too, without panicking.
    let g = [chaindyn::SE3::identity(); 2];
    let bad = nalgebra::Matrix3::new(f64::NAN, 0.0, 0.0, 0.0, 0.02, 0.0, 0.0, 0.0, 0.02);
    let e = chaindyn::closed_chain::RigidObject::new(1.0, bad, g).unwrap_err();
    assert!(e.to_string().contains("non-finite"), "{e}");
}

#[test]
fn log3_of_a_non_finite_rotation_is_nan_not_a_panic() {
    // A NaN reaches the branch near π that used to unwrap a NaN comparison.
    for x in [f64::NAN, f64::INFINITY, -f64::INFINITY, 1e308] {
        let r = nalgebra::Matrix3::new(x, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0);
        let w = chaindyn::spatial::log3(&r);
        assert!(!x.is_nan() || w.iter().all(|v| v.is_nan()), "{x}: {w:?}");
    }
    let w = chaindyn::spatial::log3(&nalgebra::Matrix3::from_element(f64::NAN));
    assert!(w.iter().all(|v| v.is_nan()), "{w:?}");
    // Finite rotations near π still give the rotation vector.
    let r = chaindyn::spatial::axis_angle(&nalgebra::Vector3::new(0.0, 0.6, 0.8), std::f64::consts::PI - 1e-6);
    let w = chaindyn::spatial::log3(&r);
    assert!((w - nalgebra::Vector3::new(0.0, 0.6, 0.8) * (std::f64::consts::PI - 1e-6)).norm() < 1e-8, "{w:?}");
}

#[test]
fn the_cli_refuses_what_used_to_panic_with_one_line_and_no_log() {
    cli_refuses(&edit(DEFAULT_SCENARIO, "rotation = [0.0, 0.0, 30.0]", "rotation = [1e308, 0, 0]"), &["reference.pose.rotation[0]"]);
    cli_refuses(&edit(DEFAULT_SCENARIO, "rotation = [0.0, 0.0, 30.0]", "rotation = [inf, 0, 0]"), &["reference.pose.rotation[0]"]);
    cli_refuses(&edit(DEFAULT_SCENARIO, "tool_pose = { xyz = [0.0, 0.0, 0.1] }", "tool_pose = { xyz = [0.0, 0.0, 0.1], rpy = [nan, 0.0, 0.0] }"), &["arm[0].tool_pose.rpy[0]"]);
    cli_refuses(&edit(DEFAULT_SCENARIO, "rpy = [0.0, -1.5707963267948966, -1.5707963267948966]", "rpy = [inf, -1.5707963267948966, -1.5707963267948966]"), &["object.grasps[0].rpy[0]"]);
    cli_refuses(&edit(DEFAULT_SCENARIO, "size = [0.2, 0.3, 0.15]", "inertia = [[nan, 0.0, 0.0], [0.0, 0.02, 0.0], [0.0, 0.0, 0.02]]"), &["object.inertia[0][0]"]);
    cli_refuses(&edit(&plate(), "rpy = [3.141592653589793, 0.0, 0.0]", "rpy = [nan, 0.0, 0.0]"), &["reference.motion.rpy[0]"]);
    cli_refuses(&edit(DEFAULT_SCENARIO, "duration = 4.0", "duration = 1e12"), &["simulation.max_steps"]);
    cli_refuses(&edit(DEFAULT_SCENARIO, "name = \"arm1\"", "name = \"a/../b\""), &["arm[0].name", "'/'"]);
}

// ---- run length ----

#[test]
fn huge_runs_are_refused_and_the_maximum_can_be_raised() {
    for d in ["1e7", "1e12"] {
        let e = dual_err(&edit(DEFAULT_SCENARIO, "duration = 4.0", &format!("duration = {d}")));
        has(&e, &["simulation.duration / simulation.dt", "steps", "maximum 100000000", "simulation.max_steps"]);
    }
    let e = dual_err(&edit(DEFAULT_SCENARIO, "duration = 4.0", "duration = 1e308"));
    has(&e, &["simulation.duration", "magnitude at most 1e12"]);
    let e = dual_err(&edit(DEFAULT_SCENARIO, "dt = 0.001", "dt = 1e-300"));
    has(&e, &["simulation.dt", "steps", "maximum"]);
    let e = dual_err(&edit(DEFAULT_SCENARIO, "dt = 0.001", "dt = 5.0"));
    has(&e, &["simulation.dt", "at most simulation.duration"]);
    // A lower maximum refuses the default run; a higher one accepts more steps.
    let e = dual_err(&edit(DEFAULT_SCENARIO, "torque_limits = true", "torque_limits = true\nmax_steps = 1000"));
    has(&e, &["4.000e3 steps", "maximum 1000"]);
    let e = dual_err(&edit(DEFAULT_SCENARIO, "torque_limits = true", "torque_limits = true\nmax_steps = 0"));
    has(&e, &["simulation.max_steps", "at least 1"]);
    let long = edit(&edit(DEFAULT_SCENARIO, "duration = 4.0", "duration = 2e5"), "torque_limits = true", "torque_limits = true\nmax_steps = 200000000\nmax_log_messages = 20000001");
    let b = scenario::load(&long, "long", &examples()).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(b.steps, 200_000_000);
    // The logged messages per channel are bounded too.
    let e = dual_err(&edit(&edit(DEFAULT_SCENARIO, "duration = 4.0", "duration = 1e5"), "log_rate = 100.0", "log_rate = 1000.0"));
    has(&e, &["simulation.log_rate", "messages per channel", "maximum 10000000", "simulation.max_log_messages"]);
    let e = dual_err(&edit(DEFAULT_SCENARIO, "torque_limits = true", "torque_limits = true\nmax_log_messages = 100"));
    has(&e, &["401 messages per channel", "maximum 100"]);
    // The same rules in contact scenarios.
    let e = contact_err(&edit(&plate(), "duration = 4.0", "duration = 1e9"));
    has(&e, &["simulation.max_steps"]);
    let e = contact_err(&edit(&plate(), "dt = 0.001", "dt = 1e-300"));
    has(&e, &["simulation.dt", "steps"]);
    let e = contact_err(&edit(&plate(), "dt = 0.001", "dt = 10.0"));
    has(&e, &["simulation.dt", "at most simulation.duration"]);
}

#[test]
fn a_step_too_large_for_the_gains_is_a_warning() {
    let b = scenario::load(&edit(DEFAULT_SCENARIO, "dt = 0.001", "dt = 0.15"), "w", &examples()).unwrap_or_else(|e| panic!("{e}"));
    assert!(b.warnings.iter().any(|w| w.contains("controller.kp/kd") && w.contains("dt = 0.15")), "{:?}", b.warnings);
    let b = contact_scenario::load(&edit(&plate(), "dt = 0.001", "dt = 0.08"), "w", &examples()).unwrap_or_else(|e| panic!("{e}"));
    assert!(b.warnings.iter().any(|w| w.contains("controller.kp/kd")), "{:?}", b.warnings);
    // The rule: the fastest pole of s² + kd s + kp against dt.
    assert!(gain_warning(1e-3, 400.0, 40.0, "g").is_none());
    assert!(gain_warning(0.051, 400.0, 0.0, "g").is_some()); // ω = 20: dt·ω = 1.02
    assert!(gain_warning(0.049, 400.0, 0.0, "g").is_none());
    assert!(gain_warning(0.011, 0.0, 100.0, "g").is_some()); // a real pole at −100
    assert!(gain_warning(0.009, 0.0, 100.0, "g").is_none());
}

#[test]
fn the_cli_prints_the_load_warnings_with_and_without_quiet() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("coarse.toml");
    std::fs::write(&file, edit(&edit(DEFAULT_SCENARIO, "dt = 0.001", "dt = 0.15"), "duration = 4.0", "duration = 0.3")).unwrap();
    let out = dir.path().join("run.mcap");
    for quiet in [false, true] {
        let mut args = vec!["simulate", file.to_str().unwrap(), "--out", out.to_str().unwrap()];
        if quiet {
            args.push("--quiet");
        }
        let o = Command::new(env!("CARGO_BIN_EXE_chaindyn")).args(&args).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.lines().any(|l| l.starts_with("warning: ") && l.contains("coarse.toml") && l.contains("controller.kp/kd")), "quiet {quiet}: {err}");
    }
}

// ---- validation gaps ----

#[test]
fn arrays_have_exactly_their_documented_length() {
    let e = dual_err(&edit(DEFAULT_SCENARIO, "size = [0.2, 0.3, 0.15]", "size = [0.2, 0.3, 0.15, 99]"));
    has(&e, &["object.size", "expected 3 numbers, got 4"]);
    let e = dual_err(&edit(DEFAULT_SCENARIO, "translation = [0.0, 0.0, 0.2]", "translation = [0.0, 0.0, 0.2, 0.0]"));
    has(&e, &["reference.pose.translation", "expected 3", "got 4"]);
    let e = dual_err(&edit(DEFAULT_SCENARIO, "rpy = [0.0, -1.5707963267948966, 1.5707963267948966]", "rpy = [0.0, -1.5707963267948966, 1.5707963267948966, 7]"));
    has(&e, &["object.grasps[1].rpy", "got 4"]);
    let e = dual_err(&edit(DEFAULT_SCENARIO, "kp = 100.0 ", "kp = [1, 2, 3, 4, 5, 6, 7] "));
    has(&e, &["controller.kp", "expected 6", "got 7"]);
    let e = dual_err(&edit(DEFAULT_SCENARIO, "size = [0.2, 0.3, 0.15]", "inertia = [[0.02, 0.0, 0.0, 1.0], [0.0, 0.02, 0.0], [0.0, 0.0, 0.02]]"));
    has(&e, &["object.inertia[0]", "expected 3 numbers, got 4"]);
    let e = dual_err(&edit(DEFAULT_SCENARIO, "newtons = 20.0 ", "wrench = [1, 2, 3, 4, 5] "));
    has(&e, &["reference.squeeze.wrench", "expected 6", "got 5"]);
    let e = contact_err(&edit(&plate(), "center = [0.0, 0.0, 0.0]", "center = [0.0, 0.0, 0.0, 0.0]"));
    has(&e, &["reference.motion.center", "expected 3"]);
    let e = contact_err(&edit(&plate(), "pose = { xyz = [0.5, 0.0, 0.25] }", "pose = { xyz = [0.5, 0.0] }"));
    has(&e, &["environment.pose.xyz", "expected 3 numbers, got 2"]);
}

#[test]
fn times_lie_within_the_run() {
    let step = edit(DEFAULT_SCENARIO, "kind = \"constant\"\nnewtons = 20.0", "kind = \"step\"\nbefore = 0.0\nafter = 20.0\nat = nan");
    has(&dual_err(&step), &["reference.squeeze.at", "finite"]);
    has(&dual_err(&step.replace("at = nan", "at = 5.0")), &["reference.squeeze.at", "within the run [0, 4]"]);
    has(&dual_err(&step.replace("at = nan", "at = -1.0")), &["reference.squeeze.at", "within the run"]);
    assert!(scenario::load(&step.replace("at = nan", "at = 1.0"), "ok", &examples()).is_ok());
    let ld = edit(DEFAULT_SCENARIO, "kind = \"constant\"\nc1 = 0.5", "kind = \"step\"\nbefore = 0.5\nafter = 0.4\nat = 9.0");
    has(&dual_err(&ld), &["load_distribution.at", "within the run"]);
    has(&dual_err(&edit(DEFAULT_SCENARIO, "start = 0.0", "start = 10.0")), &["reference.pose.start", "within the run"]);
    has(&dual_err(&edit(DEFAULT_SCENARIO, "start = 0.0", "start = nan")), &["reference.pose.start", "finite"]);
}

#[test]
fn gains_are_non_negative() {
    has(&dual_err(&edit(DEFAULT_SCENARIO, "posture_kp = 25.0", "posture_kp = -1000")), &["controller.posture_kp", "non-negative", "-1000"]);
    has(&dual_err(&edit(DEFAULT_SCENARIO, "posture_kd = 10.0", "posture_kd = -1")), &["controller.posture_kd", "non-negative"]);
    has(&dual_err(&edit(DEFAULT_SCENARIO, "kd = 20.0 ", "kd = -20.0 ")), &["controller.kd", "non-negative"]);
    has(&dual_err(&edit(DEFAULT_SCENARIO, "kp = 100.0 ", "kp = [1, 2, -3, 4, 5, 6] ")), &["controller.kp[2]", "non-negative"]);
    let plate = plate();
    has(&contact_err(&edit(&plate, "kp = 400.0", "kp = -1")), &["controller.kp", "non-negative"]);
    has(&contact_err(&edit(&plate, "kd = 40.0", "kd = -40")), &["controller.kd", "non-negative"]);
    has(&contact_err(&edit(&plate, "ki_force = 0.5", "ki_force = -1")), &["controller.ki_force", "non-negative"]);
    has(&contact_err(&edit(&plate, "posture_kp = 20.0", "posture_kp = -1")), &["robot.posture_kp", "non-negative"]);
    has(&dual_err(&edit(DEFAULT_SCENARIO, "# damping = [...]", "damping = [0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, -1]")), &["simulation.damping[13]", "non-negative"]);
}

#[test]
fn nan_gains_references_and_phases_are_refused_at_load_not_run() {
    has(&dual_err(&edit(DEFAULT_SCENARIO, "kp = 100.0 ", "kp = nan ")), &["controller.kp", "finite"]);
    has(&dual_err(&edit(DEFAULT_SCENARIO, "ki = 5.0 ", "ki = inf ")), &["controller.ki", "finite"]);
    has(&dual_err(&edit(DEFAULT_SCENARIO, "translation = [0.0, 0.0, 0.2]", "translation = [0.0, nan, 0.2]")), &["reference.pose.translation[1]", "finite"]);
    has(&dual_err(&edit(DEFAULT_SCENARIO, "newtons = 20.0 ", "wrench = [0, 0, nan, 0, 0, 0] ")), &["reference.squeeze.wrench[2]", "finite"]);
    has(&dual_err(&edit(DEFAULT_SCENARIO, "newtons = 20.0 ", "newtons = -inf ")), &["reference.squeeze.newtons", "finite"]);
    let sway = std::fs::read_to_string(examples().join("sway.toml")).unwrap();
    has(&dual_err(&edit(&sway, "frequency = 0.5", "frequency = 0.5\nphase = nan")), &["reference.pose.phase", "finite"]);
    has(&dual_err(&edit(DEFAULT_SCENARIO, "q0 = [0.000403, ", "q0 = [nan, ")), &["arm[0].q0[0]", "finite"]);
    has(&dual_err(&edit(DEFAULT_SCENARIO, "panda_finger_joint1 = 0.02", "panda_finger_joint1 = inf")), &["arm[0].locked.panda_finger_joint1", "finite"]);
}

#[test]
fn sizes_masses_and_inertias_are_physical() {
    has(&dual_err(&edit(DEFAULT_SCENARIO, "size = [0.2, 0.3, 0.15]", "size = [0.2, -0.3, 0.15]")), &["object.size[1]", "positive"]);
    has(&dual_err(&edit(DEFAULT_SCENARIO, "size = [0.2, 0.3, 0.15]", "size = [0.2, 0.0, 0.15]")), &["object.size[1]", "positive"]);
    has(&dual_err(&edit(DEFAULT_SCENARIO, "mass = 2.0 ", "mass = 1e13 ")), &["object.mass", "1e12"]);
    has(&dual_err(&edit(DEFAULT_SCENARIO, "mass = 2.0 ", "mass = 1e-13 ")), &["object.mass", "1e-12"]);
    has(&dual_err(&edit(DEFAULT_SCENARIO, "# mass = 2.4", "[controller.object]\nmass = -2.4")), &["controller.object.mass", "positive"]);
    let free = edit(&edit(&plate(), "kind = \"passive\"", "kind = \"free_body\"\nmass = 3.0\nsize = [0.3, -0.3, 0.05]"), "model = \"spring_plate\"", "");
    let free = free.replace("tip = \"plate_surface\"", "").replace("stiffness = [2000.0, 50.0, 50.0]", "");
    has(&contact_err(&free), &["environment.size[1]", "positive"]);
    has(&contact_err(&free.replace("mass = 3.0", "mass = nan")), &["environment.mass", "finite"]);
}

#[test]
fn contact_environment_values_are_refused_by_key() {
    let plate = plate();
    let e = contact_err(&edit(&plate, "stiffness = [2000.0, 50.0, 50.0]", "stiffness = [-1, -1, -1]"));
    has(&e, &["environment.stiffness[0]", "non-negative", "-1"]);
    assert!(!e.contains("got 3"), "{e}");
    has(&contact_err(&edit(&plate, "stiffness = [2000.0, 50.0, 50.0]", "stiffness = [2000.0, nan, 50.0]")), &["environment.stiffness[1]", "finite"]);
    has(&contact_err(&edit(&plate, "# rest = [...]", "rest = [0.0, nan, 0.0]")), &["environment.rest[1]", "finite"]);
    has(&contact_err(&edit(&plate, "# rest = [...]", "rest = [0.0, 0.0]")), &["environment.rest", "expected 3 values"]);
    has(&contact_err(&edit(&plate, "# damping = [...]", "damping = [nan, 1.0, 1.0]")), &["environment.damping[0]", "finite"]);
    has(&contact_err(&edit(&plate, "# damping = [...]", "damping = [1.0, -1.0, 1.0]")), &["environment.damping[1]", "non-negative"]);
    has(&contact_err(&edit(&plate, "# damping = [...]", "damping = [1.0]")), &["environment.damping", "expected 3 values"]);
    has(&contact_err(&edit(&plate, "kp = 400.0", "kp = nan")), &["controller.kp", "finite"]);
    has(&contact_err(&edit(&plate, "radius = 0.05", "radius = nan")), &["reference.motion.radius", "finite"]);
    has(&contact_err(&edit(&plate, "center = [0.0, 0.0, 0.0]", "center = [0.0, inf, 0.0]")), &["reference.motion.center[1]", "finite"]);
    has(&contact_err(&edit(&plate, "newtons = 10.0", "newtons = nan")), &["reference.force.newtons", "finite"]);
    has(&contact_err(&edit(&plate, "q0 = [0.000039, ", "q0 = [nan, ")), &["robot.q0[0]", "finite"]);
    // A stiffness so small that the default rest positions leave the bounded range.
    has(&contact_err(&edit(&plate, "stiffness = [2000.0, 50.0, 50.0]", "stiffness = [1e-300, 50.0, 50.0]")), &["environment.rest[0]", "default"]);
}

// ---- names ----

#[test]
fn arm_names_are_checked() {
    let named = |n: &str| edit(DEFAULT_SCENARIO, "name = \"arm1\"", &format!("name = {}", toml::Value::String(n.to_string())));
    for (n, needle) in [
        ("", "non-empty"),
        ("   ", "non-empty"),
        ("left\nright", "U+000A"),
        ("a/../b", "'/'"),
        ("/arm", "'/'"),
        ("evil\u{202E}txt", "U+202E"),
        ("zero\u{200B}width", "U+200B"),
        ("tab\there", "U+0009"),
        ("bell\u{7}", "U+0007"),
        (" left", "whitespace"),
        ("..", "not a name"),
    ] {
        has(&dual_err(&named(n)), &["arm[0].name", needle]);
    }
    has(&dual_err(&named(&"a".repeat(65))), &["arm[0].name", "at most 64"]);
    assert!(scenario::load(&named(&"a".repeat(64)), "ok", &examples()).is_ok());
    assert!(scenario::load(&named("left arm"), "ok", &examples()).is_ok());
    has(&dual_err(&edit(DEFAULT_SCENARIO, "name = \"arm2\"", "name = \"arm1\"")), &["arm[1].name", "arm[0]"]);
    // The check is public for whoever turns names into topics.
    assert!(check_name("gauche", "k").is_ok());
    assert!(check_name("é\u{2066}", "k").unwrap_err().contains("U+2066"));
}

#[test]
fn strings_echoed_in_errors_stay_on_one_line() {
    // Found by the fuzzer: a kind or a model name holding a newline broke the one-line error.
    let e = dual_err(&edit(DEFAULT_SCENARIO, "kind = \"minimum_jerk\"", "kind = \"a\\nb\""));
    has(&e, &["reference.pose.kind", "a\\nb"]);
    let e = dual_err(&edit(DEFAULT_SCENARIO, "model = \"panda\"", "model = \"\"\"\na\nb\u{202E}\"\"\""));
    has(&e, &["arm[0].model", "a\\nb\\u{202e}"]);
    let e = contact_err(&edit(&plate(), "kind = \"face\"", "kind = \"fa\\rce\""));
    has(&e, &["contact.kind", "fa\\rce"]);
}

/// Unknown names are refused by key, listing the names the core accepts (one table, in the
/// core), and the checks that moved into the core's constructors still name the key.
#[test]
fn names_and_core_checks_are_refused_by_key() {
    let plate = plate();
    let e = contact_err(&edit(&plate, "on_separation = \"stop\"", "on_separation = \"ignore\""));
    has(&e, &["simulation.on_separation: expected \"stop\" or \"bilateral\", got \"ignore\""]);
    let e = contact_err(&edit(&plate, "kind = \"face\"", "kind = \"glue\""));
    has(&e, &["contact.kind: expected \"point\" or \"face\", got \"glue\""]);
    let e = contact_err(&edit(&plate, "kind = \"passive\"", "kind = \"water\""));
    has(&e, &["environment.kind: expected \"fixed\", \"free_body\" or \"passive\", got \"water\""]);
    let e = contact_err(&edit(&plate, "\nframe = \"surface\"", "\nframe = \"plate\""));
    has(&e, &["reference.motion.frame: expected \"world\" or \"surface\", got \"plate\""]);
    let e = contact_err(&edit(&plate, "\nframe = \"surface\"", "\nframe = \"world\""));
    has(&e, &["controller.constraint_feedforward: needs reference.motion.frame = \"surface\""]);
    let e = contact_err(&edit(&plate, "radius = 0.05", "radius = 0.0"));
    has(&e, &["reference.motion.radius: expected a positive number, got 0"]);
    let e = contact_err(&edit(&plate, "stiffness = [2000.0, 50.0, 50.0]", "stiffness = [2000.0, -3.0, 50.0]"));
    has(&e, &["environment.stiffness[1] (", "): expected a non-negative number, got -3"]);
    let e = dual_err(&edit(DEFAULT_SCENARIO, "integrator = \"rk4\"", "integrator = \"leapfrog\""));
    has(&e, &["simulation.integrator: expected \"rk4\" or \"euler\", got \"leapfrog\""]);
    let e = dual_err(&edit(DEFAULT_SCENARIO, "kind = \"minimum_jerk\"", "kind = \"spline\""));
    has(&e, &["reference.pose.kind: expected \"hold\", \"minimum_jerk\" or \"sinusoid\", got \"spline\""]);
}

/// `[[arm]]` and `[robot]` are one table definition: the keys of the other kind of scenario are
/// refused by name, and an arm's errors read the same in both.
#[test]
fn arm_and_robot_tables_share_one_definition() {
    let e = dual_err(&edit(DEFAULT_SCENARIO, "name = \"arm2\"\n", "name = \"arm2\"\nposture_kp = 3.0\n"));
    has(&e, &["arm[1].posture_kp", "controller.posture_kp"]);
    let e = dual_err(&edit(DEFAULT_SCENARIO, "name = \"arm1\" ", "posture_kd = 1.0\nname = \"arm1\" "));
    has(&e, &["arm[0].posture_kd", "two-arm"]);
    let plate = plate();
    has(&contact_err(&edit(&plate, "\n[robot]\n", "\n[robot]\nname = \"r\"\n")), &["robot.name", "not a key"]);
    // The same checks, named after the table.
    has(&dual_err(&edit(DEFAULT_SCENARIO, "q0 = [0.000403,", "q0 = [0.0]\nunused = [0.000403,")), &["unused"]);
    has(&dual_err(&edit(DEFAULT_SCENARIO, "q0 = [0.000403, -0.245792, -0.000250, -2.149647, 0.000492, 3.474652, 0.784872]", "q0 = [0.0]")), &["arm[0].q0", "expected 7 joint values", "got 1"]);
    has(&dual_err(&edit(DEFAULT_SCENARIO, "panda_finger_joint1 = 0.02,", "panda_finger_joint1 = nan,")), &["arm[0].locked.panda_finger_joint1"]);
    has(&contact_err(&edit(&plate, "panda_finger_joint1 = 0.02,", "panda_finger_joint1 = nan,")), &["robot.locked.panda_finger_joint1"]);
    has(&contact_err(&edit(&plate, "\n[robot]\n", "\n[robot]\nbase_pose = { xyz = [nan, 0, 0] }\n")), &["robot.base_pose"]);
    has(&contact_err(&edit(&plate, "model = \"panda\"\ntip", "model = \"nope\"\ntip")), &["robot.model", "unknown shipped model \"nope\""]);
    has(&dual_err(&edit(DEFAULT_SCENARIO, "model = \"panda\" ", "model = \"nope\" ")), &["arm[0].model", "unknown shipped model \"nope\""]);
}

/// Very small and very large numbers in errors are printed in exponent form (`dt = 1e-300`
/// once printed three hundred zeros), ordinary ones as before.
#[test]
fn tiny_and_huge_numbers_in_errors_are_printed_compactly() {
    let e = dual_err(&edit(DEFAULT_SCENARIO, "dt = 0.001", "dt = 1e-300"));
    has(&e, &["in steps of 1e-300 s", "4.000e300 steps"]);
    assert!(e.len() < 300 && !e.contains("0000000000"), "{e}");
    let e = dual_err(&edit(DEFAULT_SCENARIO, "duration = 4.0", "duration = 1e-300"));
    has(&e, &["1e-300"]);
    assert!(!e.contains("0000000000"), "{e}");
    let e = dual_err(&edit(DEFAULT_SCENARIO, "log_rate = 100.0", "log_rate = -1e-200"));
    has(&e, &["got -1e-200"]);
    assert_eq!(chaindyn::error::Num(1e16).to_string(), "1e16");
    assert_eq!(chaindyn::error::Num(-2.5e-7).to_string(), "-2.5e-7");
    for ordinary in [0.0, 0.001, 1e-5, 4.0, 123456.789, 9.999e15, f64::INFINITY] {
        assert_eq!(chaindyn::error::Num(ordinary).to_string(), ordinary.to_string());
    }
    assert_eq!(chaindyn::error::RunLengthError::Duration { duration: -1e-300 }.to_string(), "duration: expected a finite value ≥ 0, got -1e-300");
}
