//! Run summaries (`chaindyn::sim::summary`): every figure against an independent computation
//! from the record's channels and the model's joint limits, on real runs of both simulators —
//! a gentle lift, a move too fast for the arms, a contact circle — and the checks, each kind
//! failing and passing.

use crate::common;
use chaindyn::closed_chain::DualArmModel;
use chaindyn::contact::ContactKind;
use chaindyn::control::PoseReference;
use chaindyn::sim::checks::*;
use chaindyn::sim::summary::*;
use chaindyn::sim::{Record, SimOptions, Simulation};
use chaindyn::spatial::SE3;
use chaindyn::Model;
use common::*;
use nalgebra::Vector3;

fn lift(fast: bool) -> (DualArmModel, Simulation<chaindyn::control::DecoupledController>) {
    let (model, q) = two_pandas_box(0.5);
    let mut ctrl = chaindyn::scenarios::lift_controller(&model, &q).unwrap();
    if fast {
        // 0.5 m sideways in 0.1 s: the arms cannot follow.
        let start = ctrl.data().object_pose;
        let to = SE3::new(start.rotation, start.translation + Vector3::new(0.5, 0.0, 0.0));
        ctrl.pose = PoseReference::MinimumJerk { from: start, to, start: 0.0, duration: 0.1 };
    }
    let sim = Simulation::new(model.clone(), ctrl, SimOptions::default(), &q, &vec![0.0; q.len()]).unwrap();
    (model, sim)
}

fn n3(v: &[f64]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

/// max, RMS and last of a series.
fn mrl(x: &[f64]) -> (f64, f64, f64) {
    let max = x.iter().cloned().fold(0.0, f64::max);
    let rms = (x.iter().map(|v| v * v).sum::<f64>() / x.len() as f64).sqrt();
    (max, rms, *x.last().unwrap())
}

fn close(what: &str, a: f64, b: f64) {
    assert!((a - b).abs() <= 1e-12 * b.abs().max(1e-300), "{what}: {a} vs {b}");
}

/// Joint limits beyond, counted from q and q̇ and the joints' limits directly: (rows with any
/// joint beyond, per-joint rows, per-joint largest excess).
fn beyond(joints: &[chaindyn::Joint], q: &[f64], qd: &[f64], rows: usize, position: bool) -> (usize, Vec<usize>, Vec<f64>) {
    let n = joints.len();
    let (mut any_rows, mut steps, mut excess) = (0, vec![0; n], vec![0.0f64; n]);
    for k in 0..rows {
        let mut any = false;
        for (i, j) in joints.iter().enumerate() {
            let e = if position { (q[k * n + i] - j.upper).max(j.lower - q[k * n + i]) } else { qd[k * n + i].abs() - j.velocity_limit };
            if e > 0.0 {
                any = true;
                steps[i] += 1;
                excess[i] = excess[i].max(e);
            }
        }
        any_rows += usize::from(any);
    }
    (any_rows, steps, excess)
}

fn check_limits(report: &LimitReport, joints: &[chaindyn::Joint], q: &[f64], qd: &[f64], rows: usize, position: bool) {
    let (any, steps, excess) = beyond(joints, q, qd, rows, position);
    assert_eq!(report.steps, any, "rows beyond (position {position})");
    match &report.worst {
        None => assert_eq!(any, 0),
        Some(w) => {
            let worst = (0..joints.len()).filter(|&i| steps[i] > 0).max_by(|&a, &b| excess[a].partial_cmp(&excess[b]).unwrap()).unwrap();
            assert_eq!(w.index, worst);
            assert_eq!(w.name, joints[worst].name);
            assert_eq!(w.steps, steps[worst]);
            close("worst excess", w.excess, excess[worst]);
        }
    }
}

/// How close the arm of joints `range` came to its limits, computed from the record directly:
/// the joint with the largest 100 |τ| / effort, 100 |q̇| / velocity limit and the smallest
/// `min(q − lower, upper − q)`, over the joints whose limit is finite (`tau` empty: no torque).
fn check_headroom(h: &Headroom, joints: &[chaindyn::Joint], range: std::ops::Range<usize>, q: &[f64], qd: &[f64], tau: &[f64], rows: usize) {
    let n = joints.len();
    let pick = |limit: &dyn Fn(&chaindyn::Joint) -> bool, figure: &dyn Fn(usize, usize) -> f64, max: bool| -> Option<(usize, f64)> {
        let mut best: Option<(usize, f64)> = None;
        for i in range.clone().filter(|&i| limit(&joints[i])) {
            let v = (0..rows).map(|k| figure(k, i)).fold(if max { f64::NEG_INFINITY } else { f64::INFINITY }, |a, b| if max { a.max(b) } else { a.min(b) });
            if best.map_or(true, |(_, b)| if max { v > b } else { v < b }) {
                best = Some((i, v));
            }
        }
        best
    };
    let fin = |x: f64| x.is_finite() && x > 0.0;
    let torque = if tau.is_empty() { None } else { pick(&|j| fin(j.effort_limit), &|k, i| 100.0 * tau[k * n + i].abs() / joints[i].effort_limit, true) };
    let velocity = pick(&|j| fin(j.velocity_limit), &|k, i| 100.0 * qd[k * n + i].abs() / joints[i].velocity_limit, true);
    let position = pick(&|j| j.lower.is_finite() || j.upper.is_finite(), &|k, i| (q[k * n + i] - joints[i].lower).min(joints[i].upper - q[k * n + i]), false);
    for (what, got, want) in [("torque", &h.torque_pct, torque), ("velocity", &h.velocity_pct, velocity), ("position", &h.position_margin, position)] {
        match (got, want) {
            (None, None) => {}
            (Some(f), Some((i, v))) => {
                assert_eq!((f.index, &f.name), (i, &joints[i].name), "{what}");
                close(what, f.value, v);
            }
            _ => panic!("{what}: {got:?} vs {want:?}"),
        }
    }
}

fn all_joints(model: &DualArmModel) -> Vec<chaindyn::Joint> {
    model.arms().iter().flat_map(|a| a.joints().iter().cloned()).collect()
}

/// Every figure of a closed-chain summary against the channels.
fn check_dual(s: &RunSummary, r: &Record, model: &DualArmModel) {
    let k = r.len();
    assert_eq!(s.steps, k);
    assert_eq!(s.final_time_s, *r.t.last().unwrap());
    let pos: Vec<f64> = (0..k).map(|i| n3(&Record::row6(&r.pose_error, i)[..3])).collect();
    let rot: Vec<f64> = (0..k).map(|i| n3(&Record::row6(&r.pose_error, i)[3..]).to_degrees()).collect();
    let diff = |i: usize, o: usize| -> f64 {
        let (e, d) = (Record::row6(&r.eps, i), Record::row6(&r.eps_ref, i));
        n3(&[e[o] - d[o], e[o + 1] - d[o + 1], e[o + 2] - d[o + 2]])
    };
    let ef: Vec<f64> = (0..k).map(|i| diff(i, 0)).collect();
    let em: Vec<f64> = (0..k).map(|i| diff(i, 3)).collect();
    for (what, (max, rms, fin), x) in [
        ("pose", (s.max_pose_error_m, s.rms_pose_error_m, s.final_pose_error_m), &pos),
        ("orientation", (s.max_orientation_error_deg, s.rms_orientation_error_deg, s.final_orientation_error_deg), &rot),
        ("eps force", (s.max_eps_force_error_n, s.rms_eps_force_error_n, s.final_eps_force_error_n), &ef),
        ("eps moment", (s.max_eps_moment_error_nm, s.rms_eps_moment_error_nm, s.final_eps_moment_error_nm), &em),
    ] {
        let (m, q, l) = mrl(x);
        close(&format!("max {what}"), max, m);
        close(&format!("rms {what}"), rms, q);
        close(&format!("final {what}"), fin, l);
    }
    let asked = (0..k).map(|i| n3(&Record::row6(&r.eps_ref, i)[..3])).fold(0.0, f64::max);
    close("asked", s.max_eps_ref_force_n, asked);
    let cl = (0..k).map(|i| n3(&Record::row6(&r.closure_error, i)[..3])).fold(0.0, f64::max);
    let cr = (0..k).map(|i| n3(&Record::row6(&r.closure_error, i)[3..])).fold(0.0, f64::max);
    assert_eq!((s.max_closure_error_m, s.max_closure_error_rad), (cl, cr));
    assert_eq!(s.saturated_steps, r.saturated.iter().filter(|&&c| c > 0).count());
    let joints = all_joints(model);
    check_limits(&s.position_limit, &joints, &r.q, &r.qd, k, true);
    check_limits(&s.velocity_limit, &joints, &r.q, &r.qd, k, false);
    let n1 = model.arms()[0].dof();
    check_headroom(&s.headroom[0], &joints, 0..n1, &r.q, &r.qd, &r.tau, k);
    check_headroom(&s.headroom[1], &joints, n1..joints.len(), &r.q, &r.qd, &r.tau, k);
    assert!(s.headroom.iter().all(|h| h.torque_pct.is_some() && h.velocity_pct.is_some() && h.position_margin.is_some()), "the Panda's joints all have finite limits");
    let policy: Vec<usize> = (0..4).map(|c| r.force_policy.iter().filter(|&&x| usize::from(x) == c).count()).collect();
    assert_eq!(s.policy_steps[..], policy[..]);
    // The most clipped joint from the torque flags.
    let n = r.dof;
    let clipped: Vec<usize> = (0..n).map(|j| (0..k).filter(|&i| r.limits[i * n + j] & chaindyn::sim::limits::TORQUE != 0).count()).collect();
    match &s.saturated_joint {
        None => assert!(clipped.iter().all(|&c| c == 0)),
        Some(c) => assert_eq!(c.steps, *clipped.iter().max().unwrap()),
    }
}

#[test]
fn a_gentle_lift_is_summarised_and_draws_no_warning() {
    let (model, mut sim) = lift(false);
    sim.run(0.6).unwrap();
    let s = RunSummary::of(sim.record(), &model).unwrap();
    check_dual(&s, sim.record(), &model);
    assert!(s.max_pose_error_m > 0.0 && s.max_pose_error_m < 1e-3, "{s:?}");
    assert!(s.max_eps_ref_force_n > 19.0 && s.max_eps_ref_force_n < 21.0);
    let report = s.check(&Checks::default(), &["arm1", "arm2"], Vec::new());
    assert!(report.passed(), "{report:?}");
    assert_eq!(report.line(), "checks: all 8 passed", "the default checks of the core (no pre-run one)");
}

#[test]
fn a_move_too_fast_for_the_arms_is_summarised_with_its_warnings() {
    let (model, mut sim) = lift(true);
    // It may diverge late; the record keeps every step up to it.
    let _ = sim.run(0.4);
    let r = sim.record();
    let s = RunSummary::of(r, &model).unwrap();
    check_dual(&s, r, &model);
    assert!(s.saturated_steps > 0 && s.velocity_limit.steps > 0 && s.max_pose_error_m > 0.05, "{s:?}");
    let report = s.check(&Checks::default(), &["left", "right"], Vec::new());
    let failed = |key: &str| report.results.iter().find(|r| r.key == key).map(|r| r.messages.clone()).unwrap_or_default();
    let worst = s.velocity_limit.worst.as_ref().unwrap();
    let label = format!("{} joint \"{}\"", ["left", "right"][worst.arm], worst.name);
    assert!(failed("limits").iter().any(|l| l.contains("velocity limits") && l.contains(&label)), "{report:?}");
    assert!(failed("saturation").iter().any(|l| l.starts_with("torque clipped")), "{report:?}");
    assert!(failed("max_pose_error").iter().any(|l| l.starts_with("pose tracking error peaked at ") && l.ends_with("(max_pose_error = 0.01 m)")), "{report:?}");
    assert!(failed("max_eps_error").iter().any(|l| l.starts_with("internal-force error")), "{report:?}");
    // Every failed check has its lines; every passed one none.
    assert!(report.results.iter().all(|r| r.passed == r.messages.is_empty()));
    let keys = report.failed_keys();
    assert!(["limits", "saturation", "max_pose_error", "max_eps_error"].iter().all(|k| keys.contains(k)), "{keys:?}");
    assert_eq!(report.line(), format!("checks: {} of 8 failed ({})", keys.len(), keys.join(", ")));
    // A pre-run result comes first and is counted.
    let pre = CheckResult::before_run("scenario_warnings", false, vec!["dt too coarse".into()]).unwrap();
    let with = s.check(&Checks::default(), &[], vec![pre]);
    assert_eq!((with.evaluated(), with.failed_keys()[0]), (9, "scenario_warnings"));
    assert!(CheckResult::before_run("scenario_warnings", true, vec!["x".into()]).is_none(), "allowed: not evaluated");
}

/// Each bound fails just below the run's value and passes at it; the flags fail only when set.
#[test]
fn each_check_fails_and_passes() {
    let (model, mut sim) = lift(true);
    let _ = sim.run(0.4);
    let s = RunSummary::of(sim.record(), &model).unwrap();
    let none = Checks::none();
    assert_eq!(s.check(&none, &[], Vec::new()).evaluated(), 0);
    let failures = |c: &Checks| s.check(c, &[], Vec::new()).failed_keys();
    type Set = fn(&mut Checks, f64);
    let bounds: [(&str, f64, Set); 6] = [
        ("max_pose_error", s.max_pose_error_m, |c, v| c.max_pose_error = Some(v)),
        ("max_orientation_error", s.max_orientation_error_deg, |c, v| c.max_orientation_error = Some(v)),
        ("max_eps_error", s.max_eps_force_error_n, |c, v| c.max_eps_error = ForceBound::Max(v)),
        ("max_eps_moment_error", s.max_eps_moment_error_nm, |c, v| c.max_eps_moment_error = Some(v)),
        ("max_closure_error", s.max_closure_error_m, |c, v| c.max_closure_error = Some(v)),
        ("max_closure_rotation", s.max_closure_error_rad, |c, v| c.max_closure_rotation = Some(v)),
    ];
    for (key, value, set) in bounds {
        assert!(value > 0.0, "{key}");
        let mut c = none.clone();
        set(&mut c, value);
        let r = s.check(&c, &[], Vec::new());
        assert!(r.passed() && r.evaluated() == 1, "{key} at its value passes");
        set(&mut c, value * (1.0 - 1e-9));
        let r = s.check(&c, &[], Vec::new());
        assert_eq!(r.failed_keys(), [key]);
        assert!(r.results[0].messages[0].contains(&format!("({key} = ")), "{:?}", r.results[0]);
    }
    assert_eq!(failures(&Checks { saturation: false, ..none.clone() }), ["saturation"]);
    assert_eq!(failures(&Checks { limits: true, ..none.clone() }), ["limits"]);
    // The default internal-force rule: 5 N + 0.5 × the peak squeeze.
    let rule = s.check(&Checks { max_eps_error: ForceBound::Relative, ..none.clone() }, &[], Vec::new());
    assert_eq!(!rule.passed(), s.max_eps_force_error_n > 5.0 + 0.5 * s.max_eps_ref_force_n);
    // A gentle run passes the defaults.
    let (model, mut sim) = lift(false);
    sim.run(0.3).unwrap();
    let g = RunSummary::of(sim.record(), &model).unwrap();
    assert!(g.check(&Checks::default(), &[], Vec::new()).passed());
}

/// Rows added as they stream out (one step at a time, the record emptied after each) give
/// the summary of the whole record, bit for bit.
#[test]
fn a_streamed_tally_equals_the_summary_of_the_record() {
    let (model, mut whole) = lift(true);
    let _ = whole.run(0.2);
    let (_, mut streamed) = lift(true);
    let mut tally = RunTally::new(&model);
    for _ in 0..whole.record().len() {
        let _ = streamed.step();
        tally.add(streamed.record()).unwrap();
        streamed.clear_record();
    }
    assert_eq!(tally.summary(), RunSummary::of(whole.record(), &model).unwrap());
}

#[test]
fn a_record_that_does_not_fit_is_a_typed_error() {
    let (model, mut sim) = lift(false);
    sim.run(0.01).unwrap();
    let mut r = sim.record().clone();
    r.qd.pop();
    assert!(matches!(RunSummary::of(&r, &model), Err(SummaryError::Channel { channel: "qd", .. })));
    let (other, _) = dual("ur5", 0.5);
    assert!(matches!(RunSummary::of(sim.record(), &other), Err(SummaryError::Joints { record: 14, model: 13 })));
    let empty = RunSummary::of(&Record::new(14), &model).unwrap();
    assert_eq!((empty.steps, empty.max_pose_error_m, empty.rms_pose_error_m), (0, 0.0, 0.0));
}

fn check_contact(s: &ContactRunSummary, r: &chaindyn::sim::ContactRecord, robot: &Model) {
    let (k, d) = (r.len(), r.d);
    assert_eq!(s.steps, k);
    let norm = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
    let motion: Vec<f64> = r.motion_error.iter().map(|e| norm(&e.as_slice()[..6 - d])).collect();
    let force: Vec<f64> = r.force_error.iter().map(|e| norm(&e.as_slice()[..d])).collect();
    for (what, (max, rms, fin), x) in [
        ("motion", (s.max_motion_error, s.rms_motion_error, s.final_motion_error), &motion),
        ("force", (s.max_force_error, s.rms_force_error, s.final_force_error), &force),
    ] {
        let (m, q, l) = mrl(x);
        close(&format!("max {what}"), max, m);
        close(&format!("rms {what}"), rms, q);
        close(&format!("final {what}"), fin, l);
    }
    let asked = (0..k).map(|i| norm(&(r.f2c[i] - r.force_error[i]).as_slice()[..d])).fold(0.0, f64::max);
    close("asked force", s.max_force_ref, asked);
    assert_eq!(s.max_drift, r.drift.iter().cloned().fold(0.0, f64::max));
    assert_eq!(s.separated_steps, r.separated.iter().filter(|&&b| b).count());
    assert_eq!(s.tipped_steps, r.tipped.iter().filter(|&&b| b).count());
    assert_eq!(s.first_separation_s, r.separated.iter().position(|&b| b).map(|i| r.t[i]));
    check_limits(&s.position_limit, robot.joints(), &r.q, &r.qd, k, true);
    check_limits(&s.velocity_limit, robot.joints(), &r.q, &r.qd, k, false);
    check_headroom(&s.headroom, robot.joints(), 0..robot.dof(), &r.q, &r.qd, &[], k);
    assert!(s.headroom.torque_pct.is_none(), "the contact record holds no torque");
}

#[test]
fn a_contact_run_is_summarised_and_its_checks_fail_and_pass() {
    let mut sim = task::simulation(1.0, 1.0, ContactKind::Face, 1e-3, true);
    sim.run(0.5).unwrap();
    let s = ContactRunSummary::of(sim.record(), sim.robot()).unwrap();
    check_contact(&s, sim.record(), sim.robot());
    assert!(s.max_force_ref > 9.0 && s.max_motion_error > 0.0 && s.max_force_error > 0.0, "{s:?}");
    let report = s.check(&ContactChecks::default(), Vec::new());
    assert!(report.passed(), "{report:?}");
    assert_eq!(report.line(), "checks: all 3 passed");
    let failures = |c: &ContactChecks| s.check(c, Vec::new()).failed_keys();
    type Set = fn(&mut ContactChecks, f64);
    let bounds: [(&str, f64, Set); 3] = [
        ("max_motion_error", s.max_motion_error, |c, v| c.max_motion_error = Some(v)),
        ("max_force_error", s.max_force_error, |c, v| c.max_force_error = ForceBound::Max(v)),
        ("max_drift", s.max_drift, |c, v| c.max_drift = Some(v)),
    ];
    for (key, value, set) in bounds {
        let mut c = ContactChecks::default();
        set(&mut c, value);
        assert!(failures(&c).is_empty(), "{key}");
        set(&mut c, value * (1.0 - 1e-9) - 1e-300);
        assert_eq!(failures(&c), [key]);
    }
    // Separation and limits, on a summary with a separated row and a joint beyond its limits
    // (the record's flags set by hand, as a constructed case).
    let mut r = sim.record().clone();
    r.separated[3] = true;
    let n = r.n;
    r.limits[5 * n + 2] |= chaindyn::sim::limits::VELOCITY;
    let robot = sim.robot();
    let t = ContactRunSummary::of(&r, robot).unwrap();
    assert_eq!((t.separated_steps, t.first_separation_s), (1, Some(r.t[3])));
    assert_eq!(t.velocity_limit.steps, 1);
    assert_eq!(t.velocity_limit.worst.as_ref().map(|w| (w.index, w.steps)), Some((2, 1)));
    let keys = |c: &ContactChecks| t.check(c, Vec::new()).failed_keys();
    assert_eq!(keys(&ContactChecks::default()), ["limits", "separation"]);
    assert_eq!(keys(&ContactChecks { limits: false, separation: true, ..Default::default() }), Vec::<&str>::new());
    assert_eq!(keys(&ContactChecks { limits: false, ..Default::default() }), ["separation"]);
    let lines: Vec<String> = t.check(&ContactChecks::default(), Vec::new()).results.into_iter().flat_map(|r| r.messages).collect();
    assert!(lines.iter().any(|w| w.contains("separated")));
    assert!(lines.iter().any(|w| w.contains("robot joint")));
}
