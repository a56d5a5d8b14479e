//! Grasp contacts on the held object in the closed-chain simulator: the object's contacts
//! (rigid by default, checked when set), the contact-frame wrench, margin, normal force and
//! centre of pressure of every recorded row against an independent recomputation from the
//! recorded tool wrenches and object pose (the closed-form cone written out here, not the
//! library's rows), a plant that is unchanged bit for bit by the contacts, `on_slip = Stop`
//! ending the run at the first row with a negative margin (kept), and the run summary's grasp
//! reports, warnings and `min_grasp_margin` check.

use crate::common;
use chaindyn::closed_chain::grasp_contact::{grasp_load, Binding, GraspContact};
use chaindyn::closed_chain::DualArmModel;
use chaindyn::error::NumberRule;
use chaindyn::scenarios::lift_controller;
use chaindyn::sim::summary::RunSummary;
use chaindyn::sim::{Checks, Record, SimError, SimOptions, Simulation, SlipPolicy};
use chaindyn::{ClosedChainError, Vec6};
use common::*;
use nalgebra::{Matrix3, Vector3};
use rand::Rng;

const SIZE: [f64; 2] = [0.04, 0.04];
const MU: f64 = 0.5;

fn patch() -> GraspContact {
    GraspContact::patch(SIZE, MU).unwrap()
}

/// The two Pandas' box with both grasps on 4 cm × 4 cm patches, μ = 0.5, and its start.
fn patch_plant() -> (DualArmModel, DualArmModel, Vec<f64>) {
    let (rigid, q) = two_pandas_box(0.5);
    let object = rigid.object().clone().with_contacts([patch(), patch()]).unwrap();
    (rigid.with_object(object), rigid, q)
}

/// The default lift (20 N squeeze) on `plant` for `duration` s.
fn lift(plant: &DualArmModel, q: &[f64], options: SimOptions, duration: f64) -> (Result<(), SimError>, Record) {
    let ctrl = lift_controller(plant, q).unwrap();
    let mut sim = Simulation::new(plant.clone(), ctrl, options, q, &vec![0.0; q.len()]).unwrap();
    let r = sim.run(duration);
    (r, sim.take_record())
}

/// The margin of a patch written out from its closed form (the slip, tilt and yaw bounds with
/// their absolute values, each normalised by its capacity), and its kind: the independent
/// oracle of the rows.
fn patch_margin(w: &[f64; 6]) -> (f64, Binding) {
    let (x, y) = (0.5 * SIZE[0], 0.5 * SIZE[1]);
    let [fx, fy, fz, tx, ty, tz] = *w;
    if !(fz > 0.0) {
        return (-1.0, Binding::Separation);
    }
    let tmin = -MU * (x + y) * fz + (y * fx - MU * tx).abs() + (x * fy - MU * ty).abs();
    let tmax = MU * (x + y) * fz - (y * fx + MU * tx).abs() - (x * fy + MU * ty).abs();
    let c = MU * (x + y) * fz;
    let candidates = [
        ((MU * fz - fx.abs()) / (MU * fz), Binding::Slip),
        ((MU * fz - fy.abs()) / (MU * fz), Binding::Slip),
        ((y * fz - tx.abs()) / (y * fz), Binding::Tilt),
        ((x * fz - ty.abs()) / (x * fz), Binding::Tilt),
        ((tz - tmin) / c, Binding::Yaw),
        ((tmax - tz) / c, Binding::Yaw),
    ];
    let (m, b) = candidates.into_iter().fold((f64::INFINITY, Binding::None), |best, c| if c.0 < best.0 { c } else { best });
    (m.max(-1.0), b)
}

/// Row `k`'s contact-frame wrench of grasp `i`, from the recorded object pose and tool wrench.
fn contact_wrench(plant: &DualArmModel, rec: &Record, k: usize, i: usize) -> [f64; 6] {
    let m = &rec.object_pose[16 * k..16 * k + 16];
    let r_obj = Matrix3::new(m[0], m[1], m[2], m[4], m[5], m[6], m[8], m[9], m[10]);
    let r = r_obj * plant.object().grasp(i).rotation;
    let f = rec.f_row(k, i);
    let force = r.transpose() * Vector3::new(f[0], f[1], f[2]);
    let torque = r.transpose() * Vector3::new(f[3], f[4], f[5]);
    [force.x, force.y, force.z, torque.x, torque.y, torque.z]
}

#[test]
fn contacts_are_rigid_by_default_and_checked_when_set() {
    let (rigid, _) = two_pandas_box(0.5);
    assert_eq!(rigid.object().contacts(), &[GraspContact::Rigid; 2]);
    let bad = GraspContact::Patch { size: [0.04, -0.01], friction: 0.5 };
    let e = rigid.object().clone().with_contacts([patch(), bad]).unwrap_err();
    match e {
        ClosedChainError::GraspContact { index, source } => {
            assert_eq!(index, 2);
            assert_eq!(source.what, "patch size b");
            assert_eq!(source.rule, NumberRule::NotPositive);
        }
        other => panic!("unexpected error {other:?}"),
    }
    assert!(e_message(&rigid, GraspContact::Point { friction: f64::NAN }).contains("grasp 1: grasp contact: friction NaN"));
    // A refused contact changes nothing.
    let mut object = rigid.object().clone();
    assert!(object.set_contact(0, GraspContact::Suction { friction: 0.5, pull_off: 10.0, moment: 0.0, torsion: 1.0 }).is_err());
    assert_eq!(object.contact(0), &GraspContact::Rigid);
    object.set_contact(1, patch()).unwrap();
    assert_eq!(object.contacts(), &[GraspContact::Rigid, patch()]);
}

fn e_message(plant: &DualArmModel, c: GraspContact) -> String {
    plant.object().clone().with_contacts([c, GraspContact::Rigid]).unwrap_err().to_string()
}

#[test]
fn a_grasp_load_is_the_rotated_wrench_with_its_margin_and_centre_of_pressure() {
    let mut r = rng(41);
    for _ in 0..200 {
        let axis = Vector3::new(r.random_range(-1.0..1.0), r.random_range(-1.0..1.0), r.random_range(-1.0..1.0)).normalize();
        let rot = chaindyn::spatial::axis_angle(&axis, r.random_range(-3.0..3.0));
        let f = Vec6::from_fn(|_, _| r.random_range(-30.0..30.0));
        let load = grasp_load(&patch(), &rot, &f);
        // The wrench back in the world is f (R is a rotation).
        let back_f = rot * load.wrench.fixed_rows::<3>(0);
        let back_t = rot * load.wrench.fixed_rows::<3>(3);
        for k in 0..3 {
            assert!((back_f[k] - f[k]).abs() <= 1e-12 * 30.0 && (back_t[k] - f[3 + k]).abs() <= 1e-12 * 30.0);
        }
        let w: [f64; 6] = std::array::from_fn(|k| load.wrench[k]);
        let (m, b) = patch_margin(&w);
        assert!((load.margin.margin - m).abs() <= 1e-12, "{} vs {m}", load.margin.margin);
        if (load.margin.margin - m).abs() < 1e-9 && m > -1.0 {
            assert_eq!(load.margin.binding, b);
        }
        assert_eq!(load.normal, w[2]);
        if w[2] > 0.0 {
            // The centre of pressure p = (x, y, 0): the moment of f_z at p is the tangential moment.
            let (x, y) = (load.cop[0], load.cop[1]);
            assert!((y * w[2] - w[3]).abs() <= 1e-12 * w[3].abs().max(1.0) && (-x * w[2] - w[4]).abs() <= 1e-12 * w[4].abs().max(1.0));
        } else {
            assert_eq!(load.cop, [0.0, 0.0]);
        }
        // A rigid grasp: the same wrench, no margin.
        let rigid = grasp_load(&GraspContact::Rigid, &rot, &f);
        assert_eq!((rigid.wrench, rigid.margin.margin, rigid.margin.binding), (load.wrench, f64::INFINITY, Binding::None));
    }
}

#[test]
fn a_patch_lift_records_every_rows_margin_and_leaves_the_plant_unchanged() {
    let (plant, rigid, q) = patch_plant();
    let (ok, rec) = lift(&plant, &q, SimOptions::default(), 0.6);
    ok.unwrap();
    let (ok, rigid_rec) = lift(&rigid, &q, SimOptions::default(), 0.6);
    ok.unwrap();
    // The contacts change nothing but the grasp channels, bit for bit.
    assert_eq!(rec.len(), 601);
    for (a, b) in [(&rec.q, &rigid_rec.q), (&rec.qd, &rigid_rec.qd), (&rec.tau, &rigid_rec.tau), (&rec.f, &rigid_rec.f), (&rec.object_pose, &rigid_rec.object_pose)] {
        assert_eq!(a, b);
    }
    assert!(rigid_rec.grasp_margin.iter().all(|&m| m == f64::INFINITY));
    assert!(rigid_rec.grasp_binding.iter().all(|&b| b == Binding::None.index()));
    let mut lost = 0;
    for k in 0..rec.len() {
        for i in 0..2 {
            let w = contact_wrench(&plant, &rec, k, i);
            let (m, b) = patch_margin(&w);
            let got = rec.grasp_margin[2 * k + i];
            assert!((got - m).abs() <= 1e-9, "row {k} grasp {i}: {got} vs {m}");
            // The binding is the oracle's kind (the row of the smallest slack).
            if m > -1.0 {
                assert_eq!(rec.grasp_binding[2 * k + i], b.index(), "row {k} grasp {i}");
            }
            assert!((rec.grasp_normal[2 * k + i] - w[2]).abs() <= 1e-9 * w[2].abs().max(1.0));
            let cop = [-w[4] / w[2], w[3] / w[2]];
            for c in 0..2 {
                assert!((rec.grasp_cop[4 * k + 2 * i + c] - cop[c]).abs() <= 1e-9, "row {k} cop");
            }
            lost += usize::from(got < 0.0);
        }
    }
    // The equal load share has each hand twist the box by half its weight times 0.15 m
    // (1.47 N·m), beyond the 20 N × 2 cm a 4 cm patch pressed with 20 N bears: tilt.
    assert!(lost > 0, "no grasp was lost");
    assert!(rec.grasp_normal.iter().all(|&n| n > 15.0 && n < 25.0), "the squeeze presses each patch with about 20 N");
}

#[test]
fn on_slip_stop_ends_the_run_at_the_first_negative_margin_and_keeps_that_row() {
    let (plant, _, q) = patch_plant();
    let (ok, full) = lift(&plant, &q, SimOptions::default(), 0.6);
    ok.unwrap();
    let first = (0..full.len()).find(|&k| full.grasp_margin[2 * k] < 0.0 || full.grasp_margin[2 * k + 1] < 0.0).expect("a slip");
    for record_every in [1, 7] {
        let options = SimOptions { on_slip: SlipPolicy::Stop, record_every, ..SimOptions::default() };
        let (err, rec) = lift(&plant, &q, options, 0.6);
        let arm = if full.grasp_margin[2 * first] < 0.0 { 1 } else { 2 };
        match err.unwrap_err() {
            SimError::Slip { time, step, arm: a, margin, binding } => {
                assert_eq!((step, time, a), (first, full.t[first], arm));
                assert_eq!(margin, full.grasp_margin[2 * first + arm - 1]);
                assert_eq!(binding.index(), full.grasp_binding[2 * first + arm - 1]);
                assert!(margin < 0.0);
            }
            other => panic!("unexpected {other:?}"),
        }
        // The rows on the grid before it, then that row, as the run that went on.
        let rows: Vec<usize> = (0..first).filter(|k| k % record_every == 0).chain(std::iter::once(first)).collect();
        assert_eq!(rec.t, rows.iter().map(|&k| full.t[k]).collect::<Vec<_>>());
        let last = rec.len() - 1;
        assert_eq!(rec.grasp_margin[2 * last..2 * last + 2], full.grasp_margin[2 * first..2 * first + 2]);
        assert_eq!(rec.f_row(last, 0), full.f_row(first, 0));
    }
}

#[test]
fn the_summary_reports_each_grasps_minimum_margin_and_first_slip() {
    let (plant, rigid, q) = patch_plant();
    let (_, rec) = lift(&plant, &q, SimOptions::default(), 0.6);
    let s = RunSummary::of(&rec, &plant).unwrap();
    for i in 0..2 {
        let g = &s.grasps[i];
        let m: Vec<f64> = (0..rec.len()).map(|k| rec.grasp_margin[2 * k + i]).collect();
        let kmin = (0..m.len()).fold(0, |b, k| if m[k] < m[b] { k } else { b });
        assert_eq!((g.contact, g.min_margin, g.min_margin_time_s), ("patch", m[kmin], Some(rec.t[kmin])));
        assert_eq!(g.min_margin_binding.index(), rec.grasp_binding[2 * kmin + i]);
        let first = (0..m.len()).find(|&k| m[k] < 0.0);
        assert_eq!(g.first_slip_s, first.map(|k| rec.t[k]));
        assert_eq!(g.slip_steps, m.iter().filter(|&&x| x < 0.0).count());
        assert!(g.first_slip_s.is_some());
        assert!(g.describe().contains("lost at"), "{}", g.describe());
    }
    // The default checks fail `min_grasp_margin` (0: no grasp may be lost), one line per grasp.
    let report = s.check(&Checks::default(), &["left", "right"], Vec::new());
    let grasp = report.results.iter().find(|r| r.key == "min_grasp_margin").unwrap();
    assert!(!grasp.passed && grasp.messages.len() == 2, "{grasp:?}");
    assert!(grasp.messages[0].starts_with("the grasp of left (patch) could not hold its wrench"), "{grasp:?}");
    let off = Checks { min_grasp_margin: Some(-1.0), ..Checks::default() };
    assert!(s.check(&off, &[], Vec::new()).results.iter().all(|c| c.key != "min_grasp_margin" || c.passed));
    let off = Checks { min_grasp_margin: None, ..Checks::default() };
    assert!(s.check(&off, &[], Vec::new()).results.iter().all(|c| c.key != "min_grasp_margin"), "off: not evaluated");
    // Rigid grasps: no margin, never lost, and the check passes.
    let (_, rrec) = lift(&rigid, &q, SimOptions::default(), 0.05);
    let r = RunSummary::of(&rrec, &rigid).unwrap();
    for g in &r.grasps {
        assert_eq!((g.contact, g.min_margin, g.min_margin_time_s, g.first_slip_s, g.slip_steps), ("rigid", f64::INFINITY, None, None, 0));
        assert_eq!(g.describe(), "rigid, no margin");
    }
    let report = r.check(&Checks { min_grasp_margin: Some(0.5), ..Checks::default() }, &[], Vec::new());
    assert!(report.results.iter().any(|c| c.key == "min_grasp_margin" && c.passed), "{report:?}");
}
