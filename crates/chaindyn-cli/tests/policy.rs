//! The force policy in `chaindyn simulate`: examples/lift_patch.toml (fixed 20 N squeeze) loses
//! its grasps while examples/lift_patch_friction.toml (the friction policy with a 10 % margin)
//! holds them (every logged margin ≥ 0.1, the plant's joint damping cancelled by the
//! controller), recomputed here from the logged tool wrenches
//! and object pose with the patch's closed-form cone; the summary's `force policy:` line; an
//! infeasible margin falls back at every step and says so in a warning.

use crate::patch;

use chaindyn_cli::read::read_log;
use patch::recomputed;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn run(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_chaindyn")).args(args).output().expect("runs")
}

fn example(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples").join(name)
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).to_string()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).to_string()
}

#[test]
fn the_fixed_squeeze_loses_the_patches_and_the_friction_policy_holds_them_with_the_margin() {
    let dir = tempfile::tempdir().unwrap();
    // The fixed squeeze: the grasps are lost (summary and warnings), no policy line.
    let out = dir.path().join("fixed.mcap");
    let o = run(&["simulate", example("lift_patch.toml").to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    assert!(text.lines().any(|l| l.contains("grasps:") && l.contains("lost at")), "{text}");
    assert!(!text.contains("force policy:"), "{text}");
    assert!(recomputed(&read_log(&out).unwrap()).iter().any(|m| m[0] < 0.0 || m[1] < 0.0));

    // The friction policy: every step solved, every grasp kept with 10 % to spare.
    let out = dir.path().join("friction.mcap");
    let o = run(&["simulate", example("lift_patch_friction.toml").to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    let line = text.lines().find(|l| l.contains("force policy:")).unwrap_or_else(|| panic!("{text}"));
    assert!(line.contains("friction (margin 0.1, squeeze), load schedule; 4001 of 4001 steps solved, 0 fallback"), "{line}");
    let grasps = text.lines().find(|l| l.contains("grasps:")).unwrap_or_else(|| panic!("{text}"));
    assert_eq!(grasps.matches("never lost").count(), 2, "{grasps}");
    assert!(!stderr(&o).contains("warning"), "{}", stderr(&o));
    let log = read_log(&out).unwrap();
    let margins = recomputed(&log);
    assert_eq!(margins.len(), 401);
    let least = margins.iter().flatten().fold(f64::INFINITY, |a, &b| a.min(b));
    // The program keeps the planned wrenches at margin 0.1, and the controller cancels the
    // plant's joint damping (`compensate_damping`), so the plant's wrenches are the planned
    // ones: 0.1 at every logged row, to the solver's tolerance (the log's f32 aside).
    assert!(least >= 0.1 - 1e-6, "smallest recomputed margin {least}");
    // The log's own margins agree.
    for (i, arm) in ["arm1", "arm2"].iter().enumerate() {
        let g = &log.topics[&format!("/grasp/{arm}")];
        for (k, m) in margins.iter().enumerate() {
            assert!((g["margin"].data[k] - m[i]).abs() <= 1e-6, "{arm} row {k}");
        }
    }
}

#[test]
fn an_infeasible_margin_falls_back_at_every_step_and_warns() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(example("lift_patch_friction.toml")).unwrap().replace("duration = 4.0", "duration = 0.05").replace("margin = 0.1", "margin = 0.99");
    assert!(text.contains("margin = 0.99") && text.contains("duration = 0.05"));
    let file = dir.path().join("tight.toml");
    std::fs::write(&file, text).unwrap();
    let out = dir.path().join("tight.mcap");
    let o = run(&["simulate", file.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let line = stdout(&o).lines().find(|l| l.contains("force policy:")).map(str::to_string).unwrap_or_else(|| panic!("{}", stdout(&o)));
    assert!(line.contains("friction (margin 0.99, squeeze), load schedule; 0 of 51 steps solved, 51 fallback"), "{line}");
    assert!(stderr(&o).contains("warning: force policy: the program was infeasible at 51 of 51 steps"), "{}", stderr(&o));
}

/// examples/lift_patch_friction.toml for `duration` s with `edit` applied to its text (each
/// replaced fragment must be there), written into `dir`.
fn variant(dir: &Path, name: &str, duration: &str, edits: &[(&str, &str)]) -> PathBuf {
    let mut text = std::fs::read_to_string(example("lift_patch_friction.toml")).unwrap();
    for (from, to) in [("duration = 4.0", duration)].iter().chain(edits) {
        assert!(text.contains(from), "{from}");
        text = text.replacen(from, to, 1);
    }
    let file = dir.join(format!("{name}.toml"));
    std::fs::write(&file, text).unwrap();
    file
}

/// The first grasp's patch (arm 1), as the example writes it.
const GRASP1_PATCH: &str = "{ xyz = [0.0, -0.15, 0.0], rpy = [0.0, -1.5707963267948966, -1.5707963267948966], contact = { kind = \"patch\", size = [0.04, 0.04], friction = 0.5 } }";
/// The second grasp's patch (arm 2).
const GRASP2_PATCH: &str = ", contact = { kind = \"patch\", size = [0.04, 0.04], friction = 0.5 } },\n]";

fn line<'a>(text: &'a str, key: &str) -> &'a str {
    text.lines().find(|l| l.contains(key)).unwrap_or_else(|| panic!("no `{key}` line in:\n{text}"))
}

/// The smallest margin each arm's grasp logged, from the log's own `/grasp/<arm>` margins
/// (absent for a rigid grasp: +∞).
fn logged_min_margins(out: &Path) -> [f64; 2] {
    let log = read_log(out).unwrap();
    ["arm1", "arm2"].map(|arm| log.topics.get(&format!("/grasp/{arm}")).map_or(f64::INFINITY, |g| g["margin"].data.iter().copied().fold(f64::INFINITY, f64::min)))
}

#[test]
fn a_rigid_grasp_beside_a_patch_keeps_the_patch_pressed_with_the_margin() {
    // The rigid grasp can carry the whole box, so the least squeeze would unload the patch to
    // the apex of its cone, the zero wrench, where no margin is defined (the log read
    // "separation" at nearly every row while the summary said "solved"). The program keeps
    // the patch pressed with the least preload instead, and the plant's wrenches are checked
    // against the plan at every step.
    let dir = tempfile::tempdir().unwrap();
    let rigid1 = GRASP1_PATCH.replace(", contact = { kind = \"patch\", size = [0.04, 0.04], friction = 0.5 }", "");
    for (name, edits) in [("rigid_patch", vec![(GRASP1_PATCH, rigid1.as_str())]), ("patch_rigid", vec![(GRASP2_PATCH, " },\n]")])] {
        let file = variant(dir.path(), name, "duration = 0.5", &edits);
        let out = dir.path().join(format!("{name}.mcap"));
        let o = run(&["simulate", file.to_str().unwrap(), "--out", out.to_str().unwrap(), "--strict"]);
        assert_eq!(o.status.code(), Some(0), "{name}: {}", stderr(&o));
        let text = stdout(&o);
        assert!(line(&text, "force policy:").contains("501 of 501 steps solved, 0 fallback, 0 violated"), "{name}: {text}");
        let grasps = line(&text, "grasps:");
        assert_eq!(grasps.matches("never lost").count(), 1, "{name}: {grasps}");
        assert!(grasps.contains("rigid, no margin"), "{name}: {grasps}");
        assert!(!stderr(&o).contains("warning"), "{name}: {}", stderr(&o));
        let m = logged_min_margins(&out);
        let patch = if name == "rigid_patch" { m[1] } else { m[0] };
        // The patch's rows bind at the planned 10 % (the reference pulls the load onto
        // it as far as the margin allows), to the verification tolerance.
        assert!((patch - 0.1).abs() <= 1e-4, "{name}: the patch's smallest logged margin {patch}");
        assert!(m[if name == "rigid_patch" { 0 } else { 1 }].is_infinite());
    }
}

#[test]
fn a_patch_beside_a_point_contact_holds_both_margins() {
    let dir = tempfile::tempdir().unwrap();
    let file = variant(dir.path(), "patch_point", "duration = 0.5", &[(GRASP2_PATCH, ", contact = { kind = \"point\", friction = 0.5 } },\n]")]);
    let out = dir.path().join("patch_point.mcap");
    let o = run(&["simulate", file.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    assert!(line(&text, "force policy:").contains("501 of 501 steps solved, 0 fallback, 0 violated"), "{text}");
    assert_eq!(line(&text, "grasps:").matches("never lost").count(), 2, "{text}");
    let m = logged_min_margins(&out);
    for (arm, m) in m.iter().enumerate() {
        assert!((m - 0.1).abs() <= 1e-4, "arm {}: smallest logged margin {m}", arm + 1);
    }
}

#[test]
fn contact_figures_and_margins_the_program_cannot_honour_are_refused_at_load() {
    let dir = tempfile::tempdir().unwrap();
    let cases: [(&str, &str, &str, &str); 6] = [
        ("friction = 0.5 } }", "friction = 1e12 } }", "object.grasps[0].contact: grasp contact: friction 1000000000000 is above 10", "huge_friction"),
        ("friction = 0.5 } }", "friction = 1e-6 } }", "object.grasps[0].contact: grasp contact: friction 1e-6 is below 1e-3", "tiny_friction"),
        ("size = [0.04, 0.04]", "size = [1e-12, 0.04]", "object.grasps[0].contact: grasp contact: patch size a 1e-12 is below 2e-6", "tiny_patch"),
        ("margin = 0.1", "margin = 0.0", "internal_force.margin: expected a number in [1e-4, 1), got 0", "zero_margin"),
        ("margin = 0.1", "margin = 0.00009", "internal_force.margin: expected a number in [1e-4, 1), got 0.00009", "small_margin"),
        ("size = [0.04, 0.04], friction = 0.5 } },\n]", "size = [0.04, 0.04], friction = 11.0 } },\n]", "object.grasps[1].contact: grasp contact: friction 11 is above 10", "friction_11"),
    ];
    for (from, to, message, name) in cases {
        let file = variant(dir.path(), name, "duration = 0.5", &[(from, to)]);
        let out = dir.path().join(format!("{name}.mcap"));
        let o = run(&["simulate", file.to_str().unwrap(), "--out", out.to_str().unwrap()]);
        assert_eq!(o.status.code(), Some(1), "{name}: {}", stdout(&o));
        let err = stderr(&o);
        assert_eq!(err.lines().count(), 1, "{name}: {err}");
        assert!(err.starts_with("error: ") && err.contains(message), "{name}: {err}");
        assert!(!out.exists(), "{name}");
    }
}

#[test]
fn the_bounds_themselves_are_accepted_and_hold_their_margins() {
    // The extremes that remain: the smallest patch, the largest friction, the smallest margin.
    let dir = tempfile::tempdir().unwrap();
    let cases: [(&str, Vec<(&str, &str)>); 3] = [
        ("smallest_patch", vec![("size = [0.04, 0.04]", "size = [2e-6, 2e-6]")]),
        ("largest_friction", vec![("friction = 0.5 } }", "friction = 10.0 } }"), ("friction = 0.5 } },\n]", "friction = 10.0 } },\n]")]),
        ("smallest_margin", vec![("margin = 0.1", "margin = 1e-4")]),
    ];
    for (name, edits) in cases {
        let file = variant(dir.path(), name, "duration = 0.5", &edits);
        let out = dir.path().join(format!("{name}.mcap"));
        let o = run(&["simulate", file.to_str().unwrap(), "--out", out.to_str().unwrap()]);
        assert!(o.status.success(), "{name}: {}", stderr(&o));
        let text = stdout(&o);
        let policy = line(&text, "force policy:");
        let counts = policy.rsplit("; ").next().unwrap();
        let solved: usize = counts.split(" of ").next().unwrap().trim().parse().unwrap();
        // Every step is solved and verified, or says why not: never a solved step whose
        // grasp is lost.
        let margin = if name == "smallest_margin" { 1e-4 } else { 0.1 };
        let m = logged_min_margins(&out);
        eprintln!("{name}: {policy}; smallest logged margins {m:?}");
        assert_eq!(solved, 501, "{name}: {policy}");
        assert!(m.iter().all(|&m| m >= margin - 1e-4), "{name}: {m:?}");
        assert!(line(&text, "grasps:").matches("never lost").count() == 2, "{name}: {text}");
    }
}

#[test]
fn a_plan_the_plant_does_not_realise_is_counted_violated_and_strict_sees_it() {
    // Without the damping compensation the plant's joint damping, which the law does not
    // model, moves the realised wrenches off the plan: the smallest margin is about 0.095, more
    // than the tolerance below the planned 0.1, and those steps are not "solved".
    let dir = tempfile::tempdir().unwrap();
    let file = variant(dir.path(), "damped", "duration = 0.5", &[("compensate_damping = true", "compensate_damping = false")]);
    let out = dir.path().join("damped.mcap");
    let o = run(&["simulate", file.to_str().unwrap(), "--out", out.to_str().unwrap(), "--strict"]);
    // Without a `[checks]` table the strict run fails the default check `policy_violated` ...
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    assert_eq!(stderr(&o).lines().last().unwrap(), "error: 1 of 10 checks failed (policy_violated) (--strict); the log is complete");
    let text = stdout(&o);
    let policy = line(&text, "force policy:");
    let counts = policy.rsplit("; ").next().unwrap();
    let numbers: Vec<usize> = counts.split(|c: char| !c.is_ascii_digit()).filter(|s| !s.is_empty()).map(|s| s.parse().unwrap()).collect();
    let [solved, steps, fallback, violated] = numbers[..] else { panic!("{policy}") };
    assert_eq!((steps, fallback), (501, 0), "{policy}");
    assert!(violated > 0 && solved + violated == 501, "{policy}");
    let warning = format!("warning: force policy: the plant's wrenches missed the planned margin by more than 1e-4 at {violated} of 501 steps");
    assert!(stderr(&o).contains(&warning), "{}", stderr(&o));
    let least = logged_min_margins(&out).into_iter().fold(f64::INFINITY, f64::min);
    assert!(least < 0.1 - 1e-4 && least > 0.0, "{least}");
    // ... which `policy_violated = true` allows ...
    let allowed = std::fs::read_to_string(&file).unwrap() + "\n[checks]\npolicy_violated = true\n";
    let file2 = dir.path().join("allowed.toml");
    std::fs::write(&file2, &allowed).unwrap();
    let o = run(&["simulate", file2.to_str().unwrap(), "--out", out.to_str().unwrap(), "--strict"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(!stderr(&o).contains("warning"), "{}", stderr(&o));
    // ... and a check on the margin the policy promised fails it, with status 3.
    let text = allowed + "min_grasp_margin = 0.0999\n";
    std::fs::write(&file, text).unwrap();
    let o = run(&["simulate", file.to_str().unwrap(), "--out", out.to_str().unwrap(), "--strict"]);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    assert!(stderr(&o).contains("below min_grasp_margin = 0.0999"), "{}", stderr(&o));
    assert!(stderr(&o).lines().last().unwrap().contains("min_grasp_margin"), "{}", stderr(&o));
}
