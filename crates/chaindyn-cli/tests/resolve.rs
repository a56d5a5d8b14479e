//! Solved start configurations: the summary's `q0 (solved):` lines, the log's `q0_solved`
//! metadata, and `chaindyn resolve`, whose output runs as the original, message for message.

use chaindyn_cli::read::read_log;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn examples() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples")
}

fn chaindyn(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_chaindyn")).args(args).output().unwrap()
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).to_string()
}

/// Write `scenario` as `name.toml` in `dir`, run it (summary on), and return the run's output
/// and the log's path.
fn simulate(dir: &Path, name: &str, scenario: &str) -> (Output, PathBuf) {
    let file = dir.join(format!("{name}.toml"));
    std::fs::write(&file, scenario).unwrap();
    let out = dir.join(format!("{name}.mcap"));
    let o = chaindyn(&["simulate", file.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{name}: {}", text(&o.stderr));
    (o, out)
}

/// `chaindyn resolve` of `scenario` written as `name.toml` in `dir`.
fn resolve(dir: &Path, name: &str, scenario: &str) -> Output {
    let file = dir.join(format!("{name}.toml"));
    std::fs::write(&file, scenario).unwrap();
    chaindyn(&["resolve", file.to_str().unwrap()])
}

/// Every message of the log: (topic, schema, sequence, log time, publish time, data).
fn messages(path: &Path) -> Vec<(String, String, u32, u64, u64, Vec<u8>)> {
    let bytes = std::fs::read(path).unwrap();
    mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| {
            let m = m.unwrap();
            let schema = m.channel.schema.as_ref().map(|s| s.name.clone()).unwrap_or_default();
            (m.channel.topic.clone(), schema, m.sequence, m.log_time, m.publish_time, m.data.into_owned())
        })
        .collect()
}

/// The log's metadata records, without the scenario's text and file name.
fn metadata(path: &Path) -> BTreeMap<String, BTreeMap<String, String>> {
    let mut m = read_log(path).unwrap().metadata;
    for record in m.values_mut() {
        record.remove("scenario");
        record.remove("scenario_file");
    }
    m
}

/// Two logs equal message for message (every channel), and in their metadata but for the
/// scenario's text and file.
fn same_log(a: &Path, b: &Path) {
    let (ma, mb) = (messages(a), messages(b));
    assert!(ma.len() > 500, "{} messages", ma.len());
    assert_eq!(ma.len(), mb.len(), "message counts");
    for (k, (x, y)) in ma.iter().zip(&mb).enumerate() {
        assert!(x == y, "message {k} differs: topic {} at {} ns vs topic {} at {} ns", x.0, x.3, y.0, y.3);
    }
    assert_eq!(metadata(a), metadata(b));
}

/// The numbers of a `[a, b, …]` list.
fn numbers(list: &str) -> Vec<f64> {
    let inner = list.trim().strip_prefix('[').and_then(|s| s.strip_suffix(']')).unwrap();
    inner.split(',').map(|v| v.trim().parse().unwrap()).collect()
}

fn bits(x: &[f64]) -> Vec<u64> {
    x.iter().map(|v| v.to_bits()).collect()
}

#[test]
fn the_solved_q0_is_in_the_summary_and_the_metadata_and_resolve_freezes_it() {
    let dir = tempfile::tempdir().unwrap();
    let ur5 = std::fs::read_to_string(examples().join("ur5_box.toml")).unwrap();
    let (run, log) = simulate(dir.path(), "ur5", &ur5);
    let summary = text(&run.stdout);
    // One line per arm, aligned with the summary block, its numbers exact.
    let lines: Vec<&str> = summary.lines().filter(|l| l.starts_with("  q0 (solved):      ")).collect();
    assert_eq!(lines.len(), 2, "{summary}");
    let mut shown = BTreeMap::new();
    for (line, arm) in lines.iter().zip(["arm1", "arm2"]) {
        let rest = line["  q0 (solved):      ".len()..].strip_prefix(arm).unwrap_or_else(|| panic!("{line}"));
        shown.insert(arm.to_string(), numbers(rest));
    }
    let meta = read_log(&log).unwrap().metadata;
    let solved: BTreeMap<String, Vec<f64>> = serde_json::from_str(&meta["chaindyn"]["q0_solved"]).unwrap();
    assert_eq!(solved.keys().collect::<Vec<_>>(), ["arm1", "arm2"]);
    let built = chaindyn_cli::scenario::load_file(&examples().join("ur5_box.toml")).unwrap();
    for (i, arm) in ["arm1", "arm2"].iter().enumerate() {
        let q = &built.q0[built.plant.range(i)];
        assert_eq!(bits(&solved[*arm]), bits(q), "{arm}: metadata");
        assert_eq!(bits(&shown[*arm]), bits(q), "{arm}: summary");
    }
    // The joint states start from it (closed onto the chain to 1e-12 by the simulator).
    let first = &read_log(&log).unwrap().topics["/arm1/joint_states"]["position"];
    assert!(first.data[..first.width].iter().zip(&solved["arm1"]).all(|(a, b)| (a - b).abs() < 1e-9));

    // resolve: the text with the two q0 lines added after each arm's last key, nothing else.
    let o = resolve(dir.path(), "to_resolve", &ur5);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert_eq!(text(&o.stderr), "", "nothing to say when q0 is solved");
    let resolved = text(&o.stdout);
    let added: Vec<&str> = resolved.lines().filter(|l| !ur5.lines().any(|k| k == *l)).collect();
    assert_eq!(added.len(), 2, "{resolved}");
    for (line, arm) in added.iter().zip(["arm1", "arm2"]) {
        assert_eq!(bits(&numbers(line.strip_prefix("q0 = ").unwrap())), bits(&solved[arm]));
    }
    let kept: Vec<&str> = resolved.lines().filter(|l| !l.starts_with("q0 = ")).collect();
    assert_eq!(kept, ur5.lines().collect::<Vec<_>>(), "every other line kept, in order");
    assert!(resolved.contains("pose = { xyz = [0.0, 0.0, 0.35] }"), "object.pose kept");
    // It runs and gives the same log, message for message.
    let (again, frozen) = simulate(dir.path(), "frozen", &resolved);
    same_log(&log, &frozen);
    assert_eq!(text(&again.stdout).lines().skip(1).collect::<Vec<_>>(), summary.lines().skip(1).collect::<Vec<_>>(), "the same summary");
    // Resolving the resolved text changes nothing.
    let o = resolve(dir.path(), "twice", &resolved);
    assert!(o.status.success());
    assert_eq!(text(&o.stdout), resolved);
}

/// A `q0` given as a seed is replaced in place; arms written as inline tables get theirs
/// inside the braces; both run as the original.
#[test]
fn resolve_replaces_a_seed_and_writes_into_inline_tables() {
    let dir = tempfile::tempdir().unwrap();
    let ur5 = std::fs::read_to_string(examples().join("ur5_box.toml")).unwrap().replace("duration = 3.0", "duration = 1.0");
    // A seed for arm1: the solution differs from the unseeded one in the last digits at most,
    // but it is what the loader solved from this seed that is written.
    let seeded = ur5.replacen("# no q0: solved from object.pose (a q0 given here would seed the solution)", "q0 = [-0.3, -1.65, 1.83, -0.17, 1.27, 1.57]  # a seed", 1);
    let o = resolve(dir.path(), "seeded", &seeded);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let resolved = text(&o.stdout);
    assert!(!resolved.contains("q0 = [-0.3, -1.65"), "the seed is replaced");
    assert_eq!(resolved.matches("q0 = [").count(), 2);
    assert!(resolved.lines().any(|l| l.starts_with("q0 = [") && l.ends_with("]  # a seed")), "the comment after it kept: {resolved}");
    let (_, a) = simulate(dir.path(), "seeded_run", &seeded);
    let (_, b) = simulate(dir.path(), "seeded_frozen", &resolved);
    same_log(&a, &b);

    // The arms as an inline array of inline tables.
    let start = ur5.find("[[arm]]").unwrap();
    let end = ur5.find("[object]").unwrap();
    let inline = format!(
        "arm = [\n  {{ name = \"arm1\", model = \"ur5\", tip = \"tool0\", base_pose = {{ xyz = [0.0, -0.55, 0.0], rpy = [0.0, 0.0, 1.5707963267948966] }} }},\n  {{ name = \"arm2\", model = \"ur5\", tip = \"tool0\", base_pose = {{ xyz = [0.0, 0.55, 0.0], rpy = [0.0, 0.0, -1.5707963267948966] }} }},\n]\n\n{}{}",
        &ur5[..start],
        &ur5[end..]
    );
    let o = resolve(dir.path(), "inline", &inline);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let resolved = text(&o.stdout);
    assert_eq!(resolved.matches(", q0 = [").count(), 2, "{resolved}");
    let (_, a) = simulate(dir.path(), "inline_run", &inline);
    let (_, b) = simulate(dir.path(), "inline_frozen", &resolved);
    same_log(&a, &b);
}

/// A contact scenario with `robot.start_pose`: the robot's solved `q0` is shown, stored and
/// written in.
#[test]
fn resolve_freezes_a_contact_start_pose() {
    use chaindyn::{algorithms, ArmOptions, Data, Model, SE3};
    let text_ = std::fs::read_to_string(examples().join("plate_circle.toml")).unwrap().replace("duration = 4.0", "duration = 1.0");
    let line = text_.lines().find(|l| l.starts_with("q0 = [")).unwrap();
    let q0 = numbers(&line["q0 = ".len()..]);
    let opts = ArmOptions::new("panda_hand").lock("panda_finger_joint1", 0.02).lock("panda_finger_joint2", 0.02).tool_pose(SE3::from_xyz_rpy([0.0, 0.0, 0.1], [0.0; 3]));
    let model = Model::from_urdf_str(chaindyn::models::PANDA_URDF, &opts).unwrap();
    let mut d = Data::new(&model);
    algorithms::forward_kinematics(&model, &mut d, &q0);
    let (roll, pitch, yaw) = nalgebra::Rotation3::from_matrix_unchecked(d.tool_pose.rotation).euler_angles();
    let p = d.tool_pose.translation;
    let start = format!("start_pose = {{ xyz = [{:?}, {:?}, {:?}], rpy = [{roll:?}, {pitch:?}, {yaw:?}] }}", p.x, p.y, p.z);
    let from_pose = text_.replace(line, &start);
    let dir = tempfile::tempdir().unwrap();
    let (run, log) = simulate(dir.path(), "contact", &from_pose);
    let summary = text(&run.stdout);
    let shown = summary.lines().find_map(|l| l.strip_prefix("  q0 (solved):      robot ")).unwrap_or_else(|| panic!("{summary}"));
    let solved: BTreeMap<String, Vec<f64>> = serde_json::from_str(&read_log(&log).unwrap().metadata["chaindyn"]["q0_solved"]).unwrap();
    assert_eq!(bits(&numbers(shown)), bits(&solved["robot"]));
    let o = resolve(dir.path(), "contact_resolve", &from_pose);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let resolved = text(&o.stdout);
    assert!(resolved.contains(&start), "start_pose kept");
    let (_, frozen) = simulate(dir.path(), "contact_frozen", &resolved);
    same_log(&log, &frozen);
}

/// Without a solved q0 the scenario is printed unchanged (and stderr says so); bad input is
/// one `error:` line and a non-zero exit.
#[test]
fn resolve_prints_an_unsolved_scenario_unchanged_and_refuses_bad_input() {
    let lift = examples().join("lift.toml");
    let o = chaindyn(&["resolve", lift.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0));
    assert_eq!(text(&o.stdout), std::fs::read_to_string(&lift).unwrap());
    let err = text(&o.stderr);
    assert!(err.starts_with("note: ") && err.contains("printed unchanged") && err.lines().count() == 1, "{err}");

    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("missing.toml");
    let bad = resolve(dir.path(), "bad", "[simulation]\nduration = 1.0\nbogus = 2\n");
    let unreachable = resolve(dir.path(), "far", &std::fs::read_to_string(examples().join("ur5_box.toml")).unwrap().replace("xyz = [0.0, 0.0, 0.35]", "xyz = [0.0, 0.0, 3.0]"));
    for (o, needle) in [(chaindyn(&["resolve", missing.to_str().unwrap()]), "missing.toml"), (bad, "bogus"), (unreachable, "object.pose")] {
        let err = text(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{err}");
        assert_eq!(err.lines().count(), 1, "{err}");
        assert!(err.starts_with("error: ") && err.contains(needle), "{err}");
        assert!(o.stdout.is_empty());
    }
    let o = chaindyn(&["resolve"]);
    assert_eq!(o.status.code(), Some(2), "a usage error");
}
