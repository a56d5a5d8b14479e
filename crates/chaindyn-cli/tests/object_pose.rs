//! Scenarios set up from the object's pose (`[object] pose`): the arms' `q0` solved by inverse
//! kinematics, or seeded by the `q0` given; one clear line and no log for a bad or
//! unreachable pose, and for a missing `q0` without a pose.

use chaindyn_cli::read::read_log;
use chaindyn_cli::scenario::DEFAULT_SCENARIO;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn examples() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples")
}

fn ur5_box() -> String {
    std::fs::read_to_string(examples().join("ur5_box.toml")).unwrap()
}

fn simulate(dir: &Path, name: &str, text: &str) -> (Output, PathBuf) {
    let file = dir.join(format!("{name}.toml"));
    std::fs::write(&file, text).unwrap();
    let out = dir.join(format!("{name}.mcap"));
    let o = Command::new(env!("CARGO_BIN_EXE_chaindyn")).args(["simulate", file.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"]).output().unwrap();
    (o, out)
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).to_string()
}

/// One error line naming the file and containing every needle, exit 1, no log.
fn rejects(name: &str, text: &str, needles: &[&str]) {
    let dir = tempfile::tempdir().unwrap();
    let (o, out) = simulate(dir.path(), name, text);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{name}: {err}");
    assert_eq!(err.trim().lines().count(), 1, "{name}: one line expected, got {err}");
    assert!(err.contains(&format!("{name}.toml")), "{name}: {err}");
    for n in needles {
        assert!(err.contains(n), "{name}: `{n}` not in: {err}");
    }
    assert!(!out.exists() && !dir.path().join(format!("{name}.mcap.partial")).exists(), "{name}: no log left behind");
}

/// The tools' and the object's world positions at t = 0 from the log.
fn initial(log: &chaindyn_cli::read::Log) -> ([f64; 3], Vec<f64>) {
    let p = &log.topics["/object/pose"]["pose.position"].data;
    let q1 = &log.topics["/arm1/joint_states"]["position"];
    let q2 = &log.topics["/arm2/joint_states"]["position"];
    let mut q: Vec<f64> = q1.data[..q1.width].to_vec();
    q.extend_from_slice(&q2.data[..q2.width]);
    ([p[0], p[1], p[2]], q)
}

#[test]
fn a_scenario_without_q0_runs_from_the_object_pose() {
    let text = ur5_box();
    assert!(!text.lines().any(|l| l.trim_start().starts_with("q0")), "the example gives no q0");
    let dir = tempfile::tempdir().unwrap();
    let (o, out) = simulate(dir.path(), "ur5_box", &text);
    assert!(o.status.success(), "{}", stderr(&o));
    let log = read_log(&out).unwrap();
    let (p0, q) = initial(&log);
    for (a, b) in p0.iter().zip([0.0, 0.0, 0.35]) {
        assert!((a - b).abs() < 1e-9, "initial object position {p0:?}");
    }
    assert!(log.topics["/closure_error"]["norm"].data.iter().all(|&c| c < 1e-6));
    // The UR5's limits: ±2π, the elbow ±π.
    for (k, v) in q.iter().enumerate() {
        let limit = if k % 6 == 2 { std::f64::consts::PI } else { 2.0 * std::f64::consts::PI };
        assert!(v.abs() <= limit, "joint {k}: {v}");
    }
    // The box moves 0.1 m sideways.
    let p = &log.topics["/object/pose"]["pose.position"].data;
    let k = p.len() / 3 - 1;
    assert!((p[3 * k] - 0.1).abs() < 5e-3 && p[3 * k + 1].abs() < 5e-3, "final object position {:?}", &p[3 * k..]);

    // A q0 given with the pose seeds the solution: from the solution itself, the same start.
    let q0 = |q: &[f64]| format!("q0 = [{}]\n", q.iter().map(|v| format!("{v:.17e}")).collect::<Vec<_>>().join(", "));
    let seeded = text
        .replacen("base_pose = { xyz = [0.0, -0.55, 0.0]", &format!("{}base_pose = {{ xyz = [0.0, -0.55, 0.0]", q0(&q[..6])), 1)
        .replacen("base_pose = { xyz = [0.0, 0.55, 0.0]", &format!("{}base_pose = {{ xyz = [0.0, 0.55, 0.0]", q0(&q[6..])), 1)
        .replace("duration = 3.0", "duration = 0.05");
    let (o, out) = simulate(dir.path(), "seeded", &seeded);
    assert!(o.status.success(), "{}", stderr(&o));
    let (_, q_seeded) = initial(&read_log(&out).unwrap());
    for (a, b) in q_seeded.iter().zip(&q) {
        assert!((a - b).abs() < 1e-9, "{q_seeded:?} vs {q:?}");
    }
}

#[test]
fn bad_object_poses_give_one_line_and_no_log() {
    let text = ur5_box();
    let pose = "pose = { xyz = [0.0, 0.0, 0.35] }";
    assert!(text.contains(pose));
    let with = |p: &str| text.replace(pose, p);
    rejects("short_xyz", &with("pose = { xyz = [0.0, 0.35] }"), &["object.pose.xyz", "expected 3"]);
    rejects("long_rpy", &with("pose = { xyz = [0.0, 0.0, 0.35], rpy = [0.0, 0.0, 0.0, 1.0] }"), &["object.pose.rpy", "expected 3"]);
    rejects("nan_xyz", &with("pose = { xyz = [nan, 0.0, 0.35] }"), &["object.pose.xyz[0]", "finite"]);
    rejects("huge_rpy", &with("pose = { xyz = [0.0, 0.0, 0.35], rpy = [1e300, 0.0, 0.0] }"), &["object.pose.rpy[0]", "magnitude"]);
    rejects("unknown_pose_key", &with("pose = { xyz = [0.0, 0.0, 0.35], quat = [1.0, 0.0, 0.0, 0.0] }"), &["quat", "unknown field"]);
    rejects("pose_not_a_table", &with("pose = 0.35"), &["pose"]);
    // Out of every arm's reach: the error names the arm and suggests what to change.
    rejects("unreachable", &with("pose = { xyz = [0.0, 0.0, 3.0] }"), &["object.pose", "arm \"arm1\"", "grasp frame 1", "best residual", " m, ", " rad"]);
    // Reachable by arm 1 but not by arm 2 (its base moved 2 m away).
    let far = with(pose).replace("base_pose = { xyz = [0.0, 0.55, 0.0]", "base_pose = { xyz = [0.0, 2.55, 0.0]");
    rejects("unreachable_by_arm2", &far, &["object.pose", "arm \"arm2\"", "grasp frame 2"]);
}

#[test]
fn without_a_pose_q0_is_required_and_closing_errors_name_the_arm_and_joint() {
    // The default scenario without arm 2's q0.
    let second = DEFAULT_SCENARIO.rmatch_indices("q0 = [").next().unwrap().0;
    let end = second + DEFAULT_SCENARIO[second..].find('\n').unwrap();
    let missing = format!("{}{}", &DEFAULT_SCENARIO[..second], &DEFAULT_SCENARIO[end..]);
    rejects("missing_q0", &missing, &["arm[1].q0", "missing", "\"arm2\"", "object.pose", "panda_joint1"]);
    // A q0 far from closing: the joint that would move and its arm are named.
    let far = DEFAULT_SCENARIO.replacen("q0 = [0.000403, -0.245792", "q0 = [0.5, -0.245792", 1);
    rejects("far_from_closing", &far, &["arm.q0", "cannot be closed", "joint \"panda_joint", "of arm \"arm", "object.pose"]);
}

/// The shipped contact example with `robot.start_pose` (the tool's pose at its given `q0`)
/// instead of `q0`: it runs, the tool starting there; an unreachable start pose and a
/// missing `q0` without one give one line and no log.
#[test]
fn a_contact_scenario_starts_from_the_tool_pose() {
    use chaindyn::{algorithms, ArmOptions, Data, Model, SE3};
    let text = std::fs::read_to_string(examples().join("plate_circle.toml")).unwrap();
    let line = text.lines().find(|l| l.starts_with("q0 = [")).unwrap();
    let q0: Vec<f64> = line["q0 = [".len()..line.len() - 1].split(',').map(|v| v.trim().parse().unwrap()).collect();
    let urdf = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/panda.urdf")).unwrap();
    let opts = ArmOptions::new("panda_hand")
        .lock("panda_finger_joint1", 0.02)
        .lock("panda_finger_joint2", 0.02)
        .tool_pose(SE3::from_xyz_rpy([0.0, 0.0, 0.1], [0.0, 0.0, 0.0]));
    let model = Model::from_urdf_str(&urdf, &opts).unwrap();
    let mut d = Data::new(&model);
    algorithms::forward_kinematics(&model, &mut d, &q0);
    let x = d.tool_pose;
    let (roll, pitch, yaw) = nalgebra::Rotation3::from_matrix_unchecked(x.rotation).euler_angles();
    let p = x.translation;
    let start = format!("start_pose = {{ xyz = [{:.17e}, {:.17e}, {:.17e}], rpy = [{roll:.17e}, {pitch:.17e}, {yaw:.17e}] }}", p.x, p.y, p.z);
    let from_pose = text.replace(line, &start).replace("duration = 4.0", "duration = 0.5");
    let dir = tempfile::tempdir().unwrap();
    let (o, out) = simulate(dir.path(), "contact_start", &from_pose);
    assert!(o.status.success(), "{}", stderr(&o));
    let log = read_log(&out).unwrap();
    let drift = &log.topics["/contact/errors"]["drift"].data;
    assert!(drift.iter().all(|&c| c < 1e-6), "{drift:?}");
    let q = &log.topics["/robot/joint_states"]["position"];
    algorithms::forward_kinematics(&model, &mut d, &q.data[..q.width]);
    assert!((d.tool_pose.translation - p).norm() < 1e-6, "tool at {:?}, start pose {p:?}", d.tool_pose.translation);

    rejects("contact_unreachable", &from_pose.replace(&start, "start_pose = { xyz = [2.0, 0.0, 0.3] }"), &["robot.start_pose", "best residual", "joint limits"]);
    rejects("contact_bad_start", &from_pose.replace(&start, "start_pose = { xyz = [0.5, 0.0] }"), &["robot.start_pose.xyz", "expected 3"]);
    rejects("contact_no_q0", &text.replace(line, ""), &["robot.q0", "missing", "robot.start_pose"]);
}
