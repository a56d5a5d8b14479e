//! The force policy in `chaindyn simulate`: examples/lift_patch.toml (fixed 20 N squeeze) loses
//! its grasps while examples/lift_patch_friction.toml (the friction policy with a 10 % margin)
//! holds them (every logged margin ≥ 0.1, the plant's joint damping cancelled by the
//! controller), recomputed here from the logged tool wrenches
//! and object pose with the patch's closed-form cone; the summary's `force policy:` line; an
//! infeasible margin falls back at every step and says so in a warning.

#[path = "support/patch.rs"]
mod patch;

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
