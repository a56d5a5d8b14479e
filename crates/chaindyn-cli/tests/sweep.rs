//! `chaindyn sweep`: grid and random sweeps against single runs of the same variants, an
//! interrupted or killed sweep resumed to the uninterrupted table, bad sweep files (one line,
//! nothing written), the kept logs, and diverged or limit-stopped variants as rows.

use chaindyn::sim::{RunSummary, SimOptions, Simulation};
use chaindyn_cli::sweep::table::{self, Cell};
use chaindyn_cli::sweep::{run_local, LocalOptions, SweepPlan};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_chaindyn"))
}

use crate::files;
use files::{examples, file, lift, s, stderr};

fn results(out: &Path, plan: &SweepPlan) -> Vec<Vec<Cell>> {
    table::read(&out.join("results.parquet"), &plan.columns()).unwrap()
}

fn col(plan: &SweepPlan, name: &str) -> usize {
    plan.columns().iter().position(|(n, _)| n == name).unwrap_or_else(|| panic!("no column {name}"))
}

fn float(c: &Cell) -> f64 {
    match c {
        Cell::Float(x) => *x,
        Cell::Int(i) => *i as f64,
        other => panic!("not a number: {other:?}"),
    }
}

fn text(c: &Cell) -> &str {
    match c {
        Cell::Str(s) => s,
        other => panic!("not a string: {other:?}"),
    }
}

/// The summary of one run of `scenario` through the core's API: every step recorded in
/// memory, summarised at the end (not the streamed tally the sweep uses).
fn single_run(scenario: &str) -> RunSummary {
    let built = chaindyn_cli::scenario::load(scenario, "single", &examples()).unwrap();
    let n = built.plant.dof();
    let options = SimOptions { record_every: 1, ..built.options.clone() };
    let plant = built.plant.clone();
    let mut sim = Simulation::new(built.plant, built.controller, options, &built.q0, &vec![0.0; n]).unwrap();
    sim.run(built.duration).unwrap();
    RunSummary::of(sim.record(), &plant).unwrap()
}

fn close(a: f64, b: f64, what: &str) {
    assert!((a - b).abs() <= 1e-12 * a.abs().max(b.abs()) || (a.is_nan() && b.is_nan()), "{what}: {a} vs {b}");
}

/// The figures of a row against a summary, by column name.
fn check_row(plan: &SweepPlan, row: &[Cell], s: &RunSummary) {
    let pairs = [
        ("steps", s.steps as f64),
        ("final_time_s", s.final_time_s),
        ("max_pose_error_m", s.max_pose_error_m),
        ("rms_pose_error_m", s.rms_pose_error_m),
        ("final_pose_error_m", s.final_pose_error_m),
        ("max_orientation_error_deg", s.max_orientation_error_deg),
        ("rms_orientation_error_deg", s.rms_orientation_error_deg),
        ("final_orientation_error_deg", s.final_orientation_error_deg),
        ("max_eps_force_error_n", s.max_eps_force_error_n),
        ("rms_eps_force_error_n", s.rms_eps_force_error_n),
        ("final_eps_force_error_n", s.final_eps_force_error_n),
        ("max_eps_moment_error_nm", s.max_eps_moment_error_nm),
        ("rms_eps_moment_error_nm", s.rms_eps_moment_error_nm),
        ("final_eps_moment_error_nm", s.final_eps_moment_error_nm),
        ("max_eps_ref_force_n", s.max_eps_ref_force_n),
        ("max_closure_error_m", s.max_closure_error_m),
        ("max_closure_error_rad", s.max_closure_error_rad),
        ("saturated_steps", s.saturated_steps as f64),
        ("position_limit_steps", s.position_limit.steps as f64),
        ("velocity_limit_steps", s.velocity_limit.steps as f64),
    ];
    for (name, want) in pairs {
        close(float(&row[col(plan, name)]), want, name);
    }
    for (i, g) in s.grasps.iter().enumerate() {
        let key = |k: &str| format!("grasp{}_{k}", i + 1);
        // Rigid grasps: +inf and never a slip, in the row as in the summary.
        let m = float(&row[col(plan, &key("min_margin"))]);
        assert!(m == g.min_margin || (m - g.min_margin).abs() <= 1e-12 * g.min_margin.abs(), "{}: {m} vs {}", key("min_margin"), g.min_margin);
        assert_eq!(float(&row[col(plan, &key("slip_steps"))]), g.slip_steps as f64);
        assert_eq!(float(&row[col(plan, &key("first_slip_s"))]).to_bits(), g.first_slip_s.unwrap_or(f64::NAN).to_bits());
    }
    // How close each arm came to its limits, by arm index.
    for (i, h) in s.headroom.iter().enumerate() {
        for (what, f) in [("peak_torque", &h.torque_pct), ("peak_velocity", &h.velocity_pct), ("min_position_margin", &h.position_margin)] {
            let (value, joint) = if what.starts_with("peak") { (format!("arm{}_{what}_pct", i + 1), format!("arm{}_{what}_joint", i + 1)) } else { (format!("arm{}_{what}", i + 1), format!("arm{}_{what}_joint", i + 1)) };
            let f = f.as_ref().unwrap();
            close(float(&row[col(plan, &value)]), f.value, &value);
            assert_eq!(text(&row[col(plan, &joint)]), f.name, "{joint}");
        }
    }
    assert_eq!(text(&row[col(plan, "status")]), "ok");
    assert_eq!(text(&row[col(plan, "failed_checks")]), "");
    assert_eq!(float(&row[col(plan, "checks_failed")]), 0.0);
    assert_eq!(text(&row[col(plan, "error")]), "");
    assert!(float(&row[col(plan, "wall_time")]) > 0.0);
    assert!(float(&row[col(plan, "real_time_factor")]) > 0.0);
}

const SHORT: &str = "[set]\n\"simulation.duration\" = 0.05\n";

#[test]
fn a_grid_sweep_has_a_row_per_combination_equal_to_single_runs() {
    let dir = tempfile::tempdir().unwrap();
    let sweep = file(
        dir.path(),
        "grid.toml",
        &format!("base = \"{}\"\n{SHORT}\n[[axis]]\nkey = \"object.mass\"\nvalues = [1.5, 3]\n\n[[axis]]\nkey = \"load_distribution.c1\"\nlinspace = [0.3, 0.7, 3]\n", lift()),
    );
    let plan = SweepPlan::from_file(&sweep).unwrap();
    assert_eq!(plan.len(), 6);
    let out = dir.path().join("out");
    let done = run_local(&plan, &out, &LocalOptions { threads: Some(2), quiet: true, ..Default::default() }).unwrap();
    assert!(!done.interrupted);
    assert_eq!((done.counts.rows, done.counts.ok), (6, 6));
    let rows = results(&out, &plan);
    assert_eq!(rows.len(), 6);
    // The first axis varies slowest; masses written as integers become floats in the column.
    let want = [(1.5, 0.3), (1.5, 0.5), (1.5, 0.7), (3.0, 0.3), (3.0, 0.5), (3.0, 0.7)];
    for (i, row) in rows.iter().enumerate() {
        assert_eq!(row[0], Cell::Int(i as i64));
        let (m, c1) = (float(&row[col(&plan, "object.mass")]), float(&row[col(&plan, "load_distribution.c1")]));
        assert_eq!((m, c1), want[i]);
        // The same variant made by editing the scenario's text, run and summarised apart.
        let scenario = chaindyn_cli::scenario::DEFAULT_SCENARIO
            .replace("duration = 4.0 ", "duration = 0.05 ")
            .replace("mass = 2.0 ", &format!("mass = {m:?} "))
            .replace("c1 = 0.5", &format!("c1 = {c1:?}"));
        check_row(&plan, row, &single_run(&scenario));
    }
    // The folder: copies of the sweep file and the base, no parts left, no logs kept.
    assert_eq!(std::fs::read_to_string(out.join("sweep.toml")).unwrap(), std::fs::read_to_string(&sweep).unwrap());
    assert_eq!(std::fs::read_to_string(out.join("base.toml")).unwrap(), chaindyn_cli::scenario::DEFAULT_SCENARIO);
    assert_eq!(std::fs::read_dir(out.join("parts")).unwrap().count(), 0);
    assert!(!out.join("runs").exists());
}

/// SplitMix64 written out again (the published reference algorithm), for the draws' oracle.
fn splitmix(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9E3779B97F4A7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58476D1CE4E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D049BB133111EB);
    z ^ (z >> 31)
}

#[test]
fn a_random_sweep_zips_reproducible_draws() {
    let dir = tempfile::tempdir().unwrap();
    let text = format!(
        "base = \"{}\"\nmode = \"random\"\nseed = 42\n{SHORT}\n[[axis]]\nkey = \"object.mass\"\nuniform = [1.0, 3.0]\ncount = 4\n\n[[axis]]\nkey = \"controller.object.mass\"\nnormal = [2.0, 0.1]\ncount = 4\n",
        lift()
    );
    let sweep = file(dir.path(), "random.toml", &text);
    let plan = SweepPlan::from_file(&sweep).unwrap();
    assert_eq!(plan.len(), 4);
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    run_local(&plan, &a, &LocalOptions { threads: Some(2), quiet: true, ..Default::default() }).unwrap();
    run_local(&plan, &b, &LocalOptions { threads: Some(1), quiet: true, ..Default::default() }).unwrap();
    let (ra, rb) = (results(&a, &plan), results(&b, &plan));
    assert_eq!(ra.len(), 4);
    // One stream per axis: axis k seeded by seed ^ k·0xD1B54A32D192ED03, its first output
    // skipped; uniform from the top 53 bits; normal by Box–Muller's cosine branch.
    let stream = |k: u64| {
        let mut st = 42u64 ^ k.wrapping_mul(0xD1B54A32D192ED03);
        splitmix(&mut st);
        st
    };
    let u = |st: &mut u64| (splitmix(st) >> 11) as f64 / 9007199254740992.0;
    let (mut s0, mut s1) = (stream(0), stream(1));
    for (i, row) in ra.iter().enumerate() {
        let mass = 1.0 + 2.0 * u(&mut s0);
        let (u1, u2) = (1.0 - u(&mut s1), u(&mut s1));
        let believed = 2.0 + 0.1 * (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos();
        assert_eq!(float(&row[col(&plan, "object.mass")]), mass, "variant {i}");
        assert_eq!(float(&row[col(&plan, "controller.object.mass")]), believed, "variant {i}");
        assert!((1.0..3.0).contains(&mass));
        // Equal tables from another run, whatever the threads, apart from the timings.
        for (c, (name, _)) in plan.columns().iter().enumerate() {
            if name != "wall_time" && name != "real_time_factor" {
                assert!(row[c].same(&rb[i][c]), "variant {i} column {name}");
            }
        }
        let scenario = plan.variant_text(i).unwrap();
        check_row(&plan, row, &single_run(&scenario));
    }
}

/// Every column of two tables equal apart from the timings.
fn same_tables(plan: &SweepPlan, a: &[Vec<Cell>], b: &[Vec<Cell>]) {
    assert_eq!(a.len(), b.len());
    for (ra, rb) in a.iter().zip(b) {
        for (c, (name, _)) in plan.columns().iter().enumerate() {
            if name != "wall_time" && name != "real_time_factor" {
                assert!(ra[c].same(&rb[c]), "variant {:?} column {name}: {:?} vs {:?}", ra[0], ra[c], rb[c]);
            }
        }
    }
}

/// A sweep long enough to be stopped part way: 256 variants of 1 s on one thread (a few
/// seconds even on an idle machine, where one run takes about 15 ms; the first part is written
/// after one second, and with 64 variants an idle machine finished before it).
fn long_sweep(dir: &Path) -> PathBuf {
    file(dir, "long.toml", &format!("base = \"{}\"\n[set]\n\"simulation.duration\" = 1.0\n\"simulation.log_rate\" = 10.0\n\n[[axis]]\nkey = \"object.mass\"\nlinspace = [1.0, 3.0, 256]\n", lift()))
}

/// Wait until the sweep `child` writing into `out` has a part on disk; a child that ends first
/// (an error, or a sweep done before it could be stopped) fails the test with its stderr.
fn wait_for_a_part(child: &mut std::process::Child, out: &Path) {
    let t = Instant::now();
    while std::fs::read_dir(out.join("parts")).map(|d| d.filter_map(|e| e.ok()).any(|e| e.file_name().to_string_lossy().ends_with(".parquet"))).unwrap_or(false) == false {
        if let Some(status) = child.try_wait().unwrap() {
            let mut err = String::new();
            std::io::Read::read_to_string(child.stderr.as_mut().unwrap(), &mut err).unwrap();
            panic!("the sweep ended ({status}) before a part was seen; results.parquet exists: {}; stderr: {err}", out.join("results.parquet").exists());
        }
        assert!(t.elapsed() < Duration::from_secs(300), "no part written in 300 s");
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn stopped_and_resumed(signal: &str) {
    let dir = tempfile::tempdir().unwrap();
    let sweep = long_sweep(dir.path());
    let plan = SweepPlan::from_file(&sweep).unwrap();
    let out = dir.path().join("out");
    let mut child = bin().args(["sweep", s(&sweep), "--out", s(&out), "--threads", "1", "--quiet"]).stdout(Stdio::null()).stderr(Stdio::piped()).spawn().unwrap();
    wait_for_a_part(&mut child, &out);
    assert!(Command::new("kill").args([&format!("-{signal}"), &child.id().to_string()]).status().unwrap().success());
    let status = child.wait().unwrap();
    if signal == "INT" {
        assert_eq!(status.code(), Some(130));
        let mut err = String::new();
        std::io::Read::read_to_string(child.stderr.as_mut().unwrap(), &mut err).unwrap();
        assert!(err.starts_with("interrupted: ") && err.contains("run the same command again"), "{err}");
    }
    // Stopped part way: rows on disk, no table yet.
    assert!(!out.join("results.parquet").exists(), "the sweep finished before it was stopped");
    let mut on_disk = Vec::new();
    for e in std::fs::read_dir(out.join("parts")).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "parquet") {
            on_disk.extend(table::read(&p, &plan.columns()).unwrap());
        }
    }
    assert!(!on_disk.is_empty() && on_disk.len() < plan.len());
    // Again with the same --out: the finished rows are kept, the rest run.
    let o = bin().args(["sweep", s(&sweep), "--out", s(&out)]).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let said = String::from_utf8_lossy(&o.stdout);
    assert!(said.contains(&format!("({} found done)", on_disk.len())), "{said}");
    let resumed = results(&out, &plan);
    for r in &on_disk {
        let kept = &resumed[match r[0] { Cell::Int(i) => i as usize, _ => unreachable!() }];
        assert!(r.iter().zip(kept).all(|(a, b)| a.same(b)), "a finished row was run again");
    }
    let whole = dir.path().join("whole");
    run_local(&plan, &whole, &LocalOptions { threads: Some(2), quiet: true, ..Default::default() }).unwrap();
    same_tables(&plan, &resumed, &results(&whole, &plan));
}

#[test]
fn an_interrupted_sweep_resumes_to_the_uninterrupted_table() {
    stopped_and_resumed("INT");
}

#[test]
fn a_killed_sweep_resumes_to_the_uninterrupted_table() {
    stopped_and_resumed("KILL");
}

#[test]
fn a_finished_sweep_run_again_runs_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let sweep = file(dir.path(), "one.toml", &format!("base = \"{}\"\n{SHORT}", lift()));
    let plan = SweepPlan::from_file(&sweep).unwrap();
    assert_eq!(plan.len(), 1);
    let out = dir.path().join("out");
    run_local(&plan, &out, &LocalOptions::default()).unwrap();
    let first = results(&out, &plan);
    let again = run_local(&plan, &out, &LocalOptions::default()).unwrap();
    assert_eq!(again.resumed, 1);
    let again = results(&out, &plan);
    assert_eq!(again.len(), first.len());
    // Bit for bit, wall time included (NaN equal to NaN: `Cell::same`).
    assert!(again.iter().zip(&first).all(|(a, b)| a.iter().zip(b).all(|(x, y)| x.same(y))), "{again:?} vs {first:?}");
}

/// `chaindyn sweep` on a bad sweep file: exit 1, one `error:` line with `needle`, no folder.
fn refused(dir: &Path, text: &str, needle: &str) {
    let sweep = file(dir, "bad.toml", text);
    let out = dir.join("bad_out");
    let o = bin().args(["sweep", s(&sweep), "--out", s(&out)]).output().unwrap();
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.starts_with("error: ") && err.trim_end().lines().count() == 1, "{err}");
    assert!(err.contains(needle), "expected {needle:?} in {err}");
    assert!(!out.exists(), "{needle}: something was written");
}

#[test]
fn bad_sweep_files_are_one_line_and_nothing_runs() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let base = format!("base = \"{}\"\n", lift());
    let axis = |body: &str| format!("{base}{SHORT}\n[[axis]]\n{body}\n");
    refused(d, &format!("{base}colour = 1\n"), "unknown field `colour`");
    refused(d, "mode = \"grid\"\n", "missing field `base`");
    refused(d, &format!("{base}mode = \"mesh\"\n"), "mode: unknown mode \"mesh\"");
    refused(d, &format!("{base}keep_logs = \"some\"\n"), "keep_logs: unknown value \"some\"");
    refused(d, &axis("key = \"object.mass\"\nvalues = [1.0]\nlinspace = [1, 2, 3]"), "axis[0] (`object.mass`): expected exactly one of");
    refused(d, &axis("key = \"object..mass\"\nvalues = [1.0]"), "axis[0].key:");
    refused(d, &axis("key = \"object.mass\"\nvalues = []"), "axis[0].values: empty");
    refused(d, &axis("key = \"object.mass\"\nvalues = [1.0, \"heavy\"]"), "axis[0].values[1]");
    refused(d, &axis("key = \"object.mass\"\nuniform = [1.0, 2.0]\ncount = 3"), "seed: missing");
    refused(d, &axis("key = \"object.mass\"\nuniform = [1.0, 2.0]"), "axis[0].count: missing");
    refused(d, &axis("key = \"object.mass\"\nlinspace = [1, 2, 0]"), "axis[0].linspace[2]");
    refused(d, &format!("{base}mode = \"random\"\n[[axis]]\nkey = \"object.mass\"\nvalues = [1.0, 2.0]\n[[axis]]\nkey = \"controller.kp\"\nvalues = [1.0]\n"), "all need one length");
    refused(d, &format!("{base}[[axis]]\nkey = \"object.mass\"\nvalues = [1.0]\n[[axis]]\nkey = \"object\"\nvalues = [1.0]\n"), "overlaps axis[0]");
    // A variant the scenario loader refuses: the sweep file, the variant, its values, the key.
    refused(d, &axis("key = \"object.mass\"\nvalues = [1.0, -2.0]"), "bad.toml: variant 1 (object.mass = -2): object.mass: expected a positive number");
    refused(d, &axis("key = \"object.colour\"\nvalues = [1.0]"), "variant 0 (object.colour = 1): ");
    refused(d, &axis("key = \"object.colour\"\nvalues = [1.0]"), "unknown field `colour`");
    refused(d, &axis("key = \"object.mass.kg\"\nvalues = [1.0]"), "object.mass.kg: `object.mass` is a number, not a table");
    refused(d, &axis("key = \"arm[2].q0[0]\"\nvalues = [1.0]"), "arm[2].q0[0]: `arm` has 2 elements, no index 2");
    refused(d, &axis("key = \"simulation.integrator\"\nvalues = [\"rk4\", \"leapfrog\"]"), "variant 1 (simulation.integrator = \"leapfrog\"): simulation.integrator:");
    refused(d, &format!("base = \"{}\"\n", examples().join("plate_circle.toml").display()), "a contact scenario");
    refused(d, "base = \"missing.toml\"\n", "base: ");
}

#[test]
fn another_sweep_in_a_used_folder_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let one = file(dir.path(), "one.toml", &format!("base = \"{}\"\n{SHORT}", lift()));
    assert!(bin().args(["sweep", s(&one), "--out", s(&out), "--quiet"]).output().unwrap().status.success());
    let two = file(dir.path(), "two.toml", &format!("base = \"{}\"\n{SHORT}\n[[axis]]\nkey = \"object.mass\"\nvalues = [1.0]\n", lift()));
    let o = bin().args(["sweep", s(&two), "--out", s(&out)]).output().unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("holds another sweep"), "{}", stderr(&o));
    // A folder that is no sweep's, and a file.
    let other = dir.path().join("other");
    std::fs::create_dir(&other).unwrap();
    std::fs::write(other.join("notes.txt"), "mine").unwrap();
    let o = bin().args(["sweep", s(&one), "--out", s(&other)]).output().unwrap();
    assert!(stderr(&o).contains("holds no sweep"), "{}", stderr(&o));
    let o = bin().args(["sweep", s(&one), "--out", s(&other.join("notes.txt"))]).output().unwrap();
    assert!(stderr(&o).contains("not a folder"), "{}", stderr(&o));
    assert_eq!(std::fs::read_to_string(other.join("notes.txt")).unwrap(), "mine");
}

#[test]
fn diverged_and_limit_stopped_variants_are_rows_and_their_logs_are_kept() {
    let dir = tempfile::tempdir().unwrap();
    // Variant 1 diverges (the stiff gains of the CLI's divergence test); only its log is kept.
    let diverge = file(
        dir.path(),
        "diverge.toml",
        &format!(
            "base = \"{}\"\nkeep_logs = \"failed\"\n[set]\n\"simulation.duration\" = 0.3\n\"simulation.dt\" = 0.01\n\"simulation.torque_limits\" = false\n\"controller.kd\" = 0.0\n\"reference.pose.translation\" = [0.0, 0.0, 1.0]\n\"reference.pose.duration\" = 0.02\n\n[[axis]]\nkey = \"controller.kp\"\nvalues = [1.0, 1e9]\n",
            lift()
        ),
    );
    let plan = SweepPlan::from_file(&diverge).unwrap();
    let out = dir.path().join("d");
    let done = run_local(&plan, &out, &LocalOptions { threads: Some(2), quiet: true, ..Default::default() }).unwrap();
    // Variant 0 (kp = 1, no damping) completes far behind its reference: status `checks`.
    assert_eq!((done.counts.checks, done.counts.diverged), (1, 1));
    let rows = results(&out, &plan);
    assert_eq!(text(&rows[0][col(&plan, "status")]), "checks");
    assert!(text(&rows[0][col(&plan, "failed_checks")]).split(',').any(|k| k == "max_pose_error"), "{:?}", rows[0]);
    assert_eq!(text(&rows[1][col(&plan, "status")]), "diverged");
    assert!(text(&rows[1][col(&plan, "error")]).contains("diverged"), "{:?}", rows[1]);
    for v in 0..2 {
        let log = chaindyn_cli::read::read_log(&out.join(format!("runs/{v}.mcap"))).unwrap();
        assert!(!log.topics["/tf"]["log_time"].data.is_empty());
    }
    assert_eq!(std::fs::read_dir(out.join("runs")).unwrap().count(), 2, "a partial log left behind");

    // The too-fast move passes the UR5s' velocity limits: reported (ok, counted) or stopped.
    let limits = file(
        dir.path(),
        "limits.toml",
        &format!("base = \"{}\"\nkeep_logs = \"all\"\n[set]\n\"simulation.duration\" = 0.15\n\n[[axis]]\nkey = \"simulation.limits\"\nvalues = [\"report\", \"stop\"]\n", examples().join("too_fast.toml").display()),
    );
    let plan = SweepPlan::from_file(&limits).unwrap();
    let out = dir.path().join("l");
    let done = run_local(&plan, &out, &LocalOptions { threads: Some(2), quiet: true, ..Default::default() }).unwrap();
    assert_eq!((done.counts.checks, done.counts.limit), (1, 1));
    let rows = results(&out, &plan);
    assert_eq!(rows[0][col(&plan, "simulation.limits")], Cell::Str("report".into()));
    assert_eq!(text(&rows[0][col(&plan, "status")]), "checks");
    assert!(text(&rows[0][col(&plan, "failed_checks")]).starts_with("limits,"), "{:?}", rows[0]);
    assert!(float(&rows[0][col(&plan, "velocity_limit_steps")]) > 0.0);
    assert!(text(&rows[0][col(&plan, "velocity_limit_joint")]).starts_with("arm"));
    assert!(float(&rows[0][col(&plan, "checks_failed")]) > 0.0);
    assert_eq!(text(&rows[1][col(&plan, "status")]), "limit");
    assert!(text(&rows[1][col(&plan, "error")]).contains("joint limit reached"));
    assert!(float(&rows[1][col(&plan, "steps")]) < float(&rows[0][col(&plan, "steps")]));
    for v in 0..2 {
        chaindyn_cli::read::read_log(&out.join(format!("runs/{v}.mcap"))).unwrap();
    }
}

#[test]
fn the_example_sweep_is_valid() {
    let plan = SweepPlan::from_file(&examples().join("sweeps/mass.toml")).unwrap();
    assert_eq!(plan.len(), 12);
    assert_eq!(plan.describe(5), "object.mass = 2, load_distribution.c1 = 0.7");
    plan.validate(2).unwrap();
    // It passes its checks: every variant ok, no log kept (keep_logs = "failed").
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("mass");
    let done = run_local(&plan, &out, &LocalOptions { threads: Some(2), quiet: true, ..Default::default() }).unwrap();
    assert_eq!((done.counts.rows, done.counts.ok), (12, 12), "{:?}", done.counts);
    assert!(!out.join("runs").exists() || std::fs::read_dir(out.join("runs")).unwrap().count() == 0);
}

#[test]
fn a_lost_grasp_is_a_row_with_its_slip_figures_or_the_slip_status() {
    let dir = tempfile::tempdir().unwrap();
    // The patch-grasp lift loses its grasps at once (examples/lift_patch.toml): reported, or
    // stopped there.
    let slip = file(
        dir.path(),
        "slip.toml",
        &format!("base = \"{}\"\n[set]\n\"simulation.duration\" = 0.05\n\n[[axis]]\nkey = \"simulation.on_slip\"\nvalues = [\"report\", \"stop\"]\n", examples().join("lift_patch.toml").display()),
    );
    let plan = SweepPlan::from_file(&slip).unwrap();
    let out = dir.path().join("s");
    let done = run_local(&plan, &out, &LocalOptions { threads: Some(2), quiet: true, ..Default::default() }).unwrap();
    assert_eq!((done.counts.checks, done.counts.slip), (1, 1));
    let rows = results(&out, &plan);
    assert_eq!(text(&rows[0][col(&plan, "status")]), "checks");
    assert_eq!(text(&rows[0][col(&plan, "failed_checks")]), "min_grasp_margin");
    assert!(float(&rows[0][col(&plan, "grasp1_min_margin")]) < 0.0);
    assert!(float(&rows[0][col(&plan, "grasp1_slip_steps")]) > 0.0);
    assert_eq!(float(&rows[0][col(&plan, "grasp1_first_slip_s")]), 0.0);
    assert_eq!(text(&rows[1][col(&plan, "status")]), "slip");
    assert_eq!(float(&rows[1][col(&plan, "steps")]), 1.0, "{:?}", rows[1]);
}

#[test]
fn a_dropped_object_is_a_lost_row_counted_apart_with_each_grasps_final_slip() {
    let dir = tempfile::tempdir().unwrap();
    // The patch-grasp lift on the frictional plant: without a squeeze the box drops out of the
    // hands (status `lost`); with the 20 N squeeze it tilts and slides but stays held.
    let spec = file(
        dir.path(),
        "drop.toml",
        &format!(
            "base = \"{}\"\n[set]\n\"simulation.duration\" = 0.1\n\"simulation.plant\" = \"frictional\"\n\n[[axis]]\nkey = \"reference.squeeze.newtons\"\nvalues = [0.0, 20.0]\n",
            examples().join("lift_patch.toml").display()
        ),
    );
    let plan = SweepPlan::from_file(&spec).unwrap();
    let out = dir.path().join("d");
    let done = run_local(&plan, &out, &LocalOptions { threads: Some(2), quiet: true, ..Default::default() }).unwrap();
    assert_eq!((done.counts.lost, done.counts.failed), (1, 0), "{:?}", done.counts);
    let rows = results(&out, &plan);
    assert_eq!(text(&rows[0][col(&plan, "status")]), "lost");
    assert_ne!(text(&rows[1][col(&plan, "status")]), "lost");
    // Each row's final slip is the run's own: its record's last slip distance.
    for (v, squeeze) in [(0, 0.0), (1, 20.0)] {
        let built = plan.load(v).unwrap();
        let mut sim = Simulation::new(built.plant, built.controller, built.options, &built.q0, &vec![0.0; built.q0.len()]).unwrap();
        let _ = sim.run(built.duration);
        let r = sim.record();
        let last = r.grasp_slip_distance_row(r.len() - 1);
        for (i, want) in last.iter().enumerate() {
            let got = float(&rows[v][col(&plan, &format!("grasp{}_final_slip_m", i + 1))]);
            assert_eq!(got.to_bits(), want.to_bits(), "squeeze {squeeze} N, grasp {}", i + 1);
            assert!(*want > 0.0);
        }
    }
}

#[test]
fn the_force_policy_counts_are_columns() {
    let dir = tempfile::tempdir().unwrap();
    // The friction policy's margin swept: 0.1 is solved at every row, 0.99 falls back at every
    // row (examples/lift_patch_friction.toml, as the CLI's policy test runs it).
    let spec = file(
        dir.path(),
        "margins.toml",
        &format!("base = \"{}\"\n[set]\n\"simulation.duration\" = 0.05\n\n[[axis]]\nkey = \"internal_force.margin\"\nvalues = [0.1, 0.99]\n", examples().join("lift_patch_friction.toml").display()),
    );
    let plan = SweepPlan::from_file(&spec).unwrap();
    let out = dir.path().join("s");
    let done = run_local(&plan, &out, &LocalOptions { threads: Some(2), quiet: true, ..Default::default() }).unwrap();
    assert_eq!((done.counts.ok, done.counts.checks), (1, 1));
    let rows = results(&out, &plan);
    assert_eq!([0, 1].map(|r| text(&rows[r][col(&plan, "status")]).to_string()), ["ok", "checks"]);
    assert!(text(&rows[1][col(&plan, "failed_checks")]).split(',').any(|k| k == "policy_fallback"), "{:?}", rows[1]);
    let cells = |r: usize| (float(&rows[r][col(&plan, "force_policy_solved_steps")]), float(&rows[r][col(&plan, "force_policy_fallback_steps")]));
    assert_eq!(cells(0), (51.0, 0.0));
    assert_eq!(cells(1), (0.0, 51.0));
    // No solved plan was missed by the plant (the controller models it, damping included).
    assert_eq!([0, 1].map(|r| float(&rows[r][col(&plan, "force_policy_violated_steps")])), [0.0, 0.0]);
}

/// A sweep whose base has a `[checks]` table: each row's `status` and `failed_checks` are those
/// of `chaindyn simulate --strict` on the same variant (exit 3 and the keys of its closing
/// line, or exit 0), and `keep_logs = "failed"` keeps exactly the logs of the rows not `ok`.
#[test]
fn a_sweep_with_checks_marks_the_failed_variants_as_single_strict_runs_do() {
    let dir = tempfile::tempdir().unwrap();
    let base = std::fs::read_to_string(examples().join("lift.toml")).unwrap() + "\n[checks]\nmax_pose_error = 2e-5\nmax_eps_error = 0.5\n";
    let base = file(dir.path(), "checked.toml", &base);
    let spec = file(
        dir.path(),
        "mass.toml",
        &format!("base = \"{}\"\nkeep_logs = \"failed\"\n[set]\n\"simulation.duration\" = 1.0\n\"simulation.log_rate\" = 20.0\n\n[[axis]]\nkey = \"object.mass\"\nvalues = [1.0, 2.0, 8.0, 28.0]\n", base.display()),
    );
    let plan = SweepPlan::from_file(&spec).unwrap();
    let out = dir.path().join("out");
    let o = bin().args(["sweep", s(&spec), "--out", s(&out)]).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let rows = results(&out, &plan);
    let mut not_ok = Vec::new();
    let mut seen = std::collections::BTreeSet::new();
    for (i, row) in rows.iter().enumerate() {
        let scenario = file(dir.path(), &format!("v{i}.toml"), &plan.variant_text(i).unwrap());
        let log = dir.path().join(format!("v{i}.mcap"));
        let single = bin().args(["simulate", s(&scenario), "--strict", "--quiet", "--out", s(&log)]).output().unwrap();
        let err = stderr(&single);
        let (status, failed) = (text(&row[col(&plan, "status")]), text(&row[col(&plan, "failed_checks")]));
        match single.status.code() {
            Some(0) => assert_eq!((status, failed), ("ok", ""), "variant {i}: {err}"),
            Some(3) => {
                let last = err.lines().last().unwrap();
                let keys = &last[last.find(" checks failed (").unwrap() + 16..last.find(") (--strict)").unwrap()];
                assert_eq!((status, failed), ("checks", keys.replace(", ", ",").as_str()), "variant {i}: {err}");
                assert_eq!(float(&row[col(&plan, "checks_failed")]) as usize, keys.split(", ").count());
                not_ok.push(i);
            }
            other => panic!("variant {i}: exit {other:?}: {err}"),
        }
        seen.insert(status.to_string());
    }
    // Both kinds of row, the heavy box failing more than the bound it was given.
    assert_eq!(seen.into_iter().collect::<Vec<_>>(), ["checks", "ok"], "{rows:?}");
    assert!(text(&rows[3][col(&plan, "failed_checks")]).contains("saturation"), "{:?}", rows[3]);
    let mut kept: Vec<usize> = std::fs::read_dir(out.join("runs")).unwrap().map(|e| e.unwrap().file_name().to_str().unwrap().trim_end_matches(".mcap").parse().unwrap()).collect();
    kept.sort();
    assert_eq!(kept, not_ok, "keep_logs = \"failed\" keeps the logs of the rows not ok, and only those");
    let ok = rows.len() - not_ok.len();
    assert!(String::from_utf8_lossy(&o.stdout).contains(&format!("4 variants in ")) && String::from_utf8_lossy(&o.stdout).contains(&format!(": {ok} ok, {} checks, 0 failed", not_ok.len())), "{}", String::from_utf8_lossy(&o.stdout));
}
