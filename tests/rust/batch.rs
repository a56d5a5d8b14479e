//! The batch API (`chaindyn::batch`): every batch is bit-identical to the single-state call in
//! a loop, for any number of threads, any B (0, 1, not a multiple of the thread count); a
//! failing row is named; runs come back in the input order.

use crate::common;
use chaindyn::algorithms as alg;
use chaindyn::batch::{self, BatchError, DualArmOut};
use chaindyn::closed_chain::{self as cc, DualArmData, DualArmModel};
use chaindyn::{ClosedChainError, Data, DynamicsError, Model, SE3};
use common::*;
use std::num::NonZeroUsize;

const THREADS: [usize; 4] = [1, 2, 3, 4];
const SIZES: [usize; 6] = [0, 1, 2, 3, 7, 25];

fn threads(k: usize) -> Option<NonZeroUsize> {
    NonZeroUsize::new(k)
}

/// Run `f` in a pool of `k` threads.
fn pooled<R: Send>(k: usize, f: impl FnOnce() -> R + Send) -> R {
    batch::with_threads(threads(k), f).expect("pool starts")
}

fn bits(x: &[f64]) -> Vec<u64> {
    x.iter().map(|v| v.to_bits()).collect()
}

#[track_caller]
fn assert_bits(what: &str, a: &[f64], b: &[f64]) {
    assert_eq!(a.len(), b.len(), "{what}: lengths differ");
    if let Some(i) = a.iter().zip(b).position(|(x, y)| x.to_bits() != y.to_bits()) {
        panic!("{what}: entry {i} differs: batch {:e}, loop {:e}", a[i], b[i]);
    }
}

fn arms() -> Vec<(String, Model)> {
    let mut r = rng(11);
    let mut out = vec![("panda".to_string(), panda(SE3::identity())), ("ur5".to_string(), ur5(SE3::identity()))];
    for n in [1, 6, 13] {
        out.push((format!("random n={n}"), random_model(&mut r, n).0));
    }
    out
}

#[test]
fn arm_batches_are_bit_identical_to_a_loop() {
    let mut r = rng(1);
    for (name, model) in arms() {
        let n = model.dof();
        for b in SIZES {
            let (q, qd, u) = (random_vec(&mut r, b * n, 2.0), random_vec(&mut r, b * n, 2.0), random_vec(&mut r, b * n, 5.0));
            // The loop: one Data for every row, in order.
            let mut data = Data::new(&model);
            let (mut fd, mut tau, mut mass) = (Vec::new(), Vec::new(), Vec::new());
            for i in 0..b {
                let row = i * n..(i + 1) * n;
                fd.extend_from_slice(alg::forward_dynamics(&model, &mut data, &q[row.clone()], &qd[row.clone()], &u[row.clone()]).unwrap().as_slice());
                tau.extend_from_slice(alg::rnea(&model, &mut data, &q[row.clone()], &qd[row.clone()], &u[row.clone()]).as_slice());
                mass.extend_from_slice(alg::crba(&model, &mut data, &q[row]).as_slice());
            }
            for k in THREADS {
                let what = |f: &str| format!("{name}: {f}, B = {b}, {k} threads");
                let (mut fd_b, mut tau_b, mut mass_b) = (vec![f64::NAN; b * n], vec![f64::NAN; b * n], vec![f64::NAN; b * n * n]);
                pooled(k, || {
                    batch::forward_dynamics(&model, &q, &qd, &u, &mut fd_b).unwrap();
                    batch::rnea(&model, &q, &qd, &u, &mut tau_b);
                    batch::crba(&model, &q, &mut mass_b);
                });
                assert_bits(&what("forward_dynamics"), &fd_b, &fd);
                assert_bits(&what("rnea"), &tau_b, &tau);
                assert_bits(&what("crba"), &mass_b, &mass);
            }
        }
    }
}

#[test]
fn arm_batch_runs_in_the_current_pool_and_matches_the_global_pool() {
    let model = panda(SE3::identity());
    let n = model.dof();
    let mut r = rng(2);
    let b = 101;
    let (q, qd, tau) = (random_vec(&mut r, b * n, 2.0), random_vec(&mut r, b * n, 2.0), random_vec(&mut r, b * n, 5.0));
    let mut global = vec![0.0; b * n];
    batch::forward_dynamics(&model, &q, &qd, &tau, &mut global).unwrap();
    let mut serial = vec![0.0; b * n];
    let used = pooled(1, || {
        batch::forward_dynamics(&model, &q, &qd, &tau, &mut serial).unwrap();
        batch::current_threads()
    });
    assert_eq!(used, 1);
    assert_eq!(pooled(3, batch::current_threads), if cfg!(feature = "parallel") { 3 } else { 1 });
    assert_eq!(bits(&global), bits(&serial));
}

#[test]
fn a_failing_row_is_named_and_is_the_lowest_one() {
    let model = panda(SE3::identity());
    let n = model.dof();
    let mut r = rng(3);
    let b = 10;
    let mut q = random_vec(&mut r, b * n, 2.0);
    let (qd, tau) = (random_vec(&mut r, b * n, 2.0), random_vec(&mut r, b * n, 5.0));
    // A non-finite configuration makes the mass matrix fail its Cholesky factorisation.
    q[7 * n + 2] = f64::NAN;
    q[3 * n] = f64::INFINITY;
    let row3 = 3 * n..4 * n;
    let single = alg::forward_dynamics(&model, &mut Data::new(&model), &q[row3.clone()], &qd[row3.clone()], &tau[row3]).unwrap_err();
    for k in THREADS {
        let mut qdd = vec![0.0; b * n];
        let err = pooled(k, || batch::forward_dynamics(&model, &q, &qd, &tau, &mut qdd)).unwrap_err();
        assert_eq!(err, BatchError { row: 3, source: single.clone() }, "{k} threads");
        assert!(matches!(err.source, DynamicsError::SingularMassMatrix { .. }));
        assert!(err.to_string().starts_with("row 3: mass matrix not positive definite"), "{err}");
        // The rows before the failing one are done.
        let mut data = Data::new(&model);
        for i in 0..3 {
            let want = alg::forward_dynamics(&model, &mut data, &q[i * n..(i + 1) * n], &qd[i * n..(i + 1) * n], &tau[i * n..(i + 1) * n]).unwrap();
            assert_bits("rows before the failure", &qdd[i * n..(i + 1) * n], want.as_slice());
        }
    }
}

#[test]
#[should_panic(expected = "qd: expected 3 rows of 7 values (21 values), got 20")]
fn a_wrong_length_panics_naming_the_argument() {
    let model = panda(SE3::identity());
    let mut out = vec![0.0; 21];
    batch::forward_dynamics(&model, &[0.0; 21], &[0.0; 20], &[0.0; 21], &mut out).unwrap();
}

#[test]
#[should_panic(expected = "q: expected whole rows of 7 values, got 22 values")]
fn a_partial_row_panics() {
    let model = panda(SE3::identity());
    let mut out = vec![0.0; 21];
    batch::rnea(&model, &[0.0; 22], &[0.0; 21], &[0.0; 21], &mut out);
}

fn dual_states(model: &DualArmModel, q0: &[f64], b: usize, seed: u64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let mut r = rng(seed);
    let mut data = DualArmData::new(model);
    let (mut q, mut qd, mut tau) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..b {
        let (qi, qdi) = closed_state(model, &mut data, q0, &mut r);
        q.extend(qi);
        qd.extend(qdi);
        tau.extend(random_vec(&mut r, model.dof(), 20.0));
    }
    (q, qd, tau)
}

#[test]
fn closed_chain_batch_is_bit_identical_to_a_loop() {
    for kind in ["panda", "ur5"] {
        let (model, q0) = dual(kind, 0.4);
        let n = model.dof();
        for b in [0, 1, 5, 9] {
            let (q, qd, tau) = dual_states(&model, &q0, b, 4 + b as u64);
            let mut data = DualArmData::new(&model);
            let mut want: [Vec<f64>; 5] = Default::default();
            for i in 0..b {
                let row = i * n..(i + 1) * n;
                cc::forward_dynamics(&model, &mut data, &q[row.clone()], &qd[row.clone()], &tau[row]).unwrap();
                for (w, v) in want.iter_mut().zip([data.qdd.as_slice(), data.eps.as_slice(), data.y.as_slice(), data.f[0].as_slice(), data.f[1].as_slice()]) {
                    w.extend_from_slice(v);
                }
            }
            for k in THREADS {
                let mut qdd = vec![f64::NAN; b * n];
                let mut six: [Vec<f64>; 4] = std::array::from_fn(|_| vec![f64::NAN; b * 6]);
                let [eps, y, f1, f2] = &mut six;
                pooled(k, || {
                    let out = DualArmOut { qdd: &mut qdd, eps: Some(eps), y: Some(y), f1: Some(f1), f2: Some(f2) };
                    batch::dual_arm_forward_dynamics(&model, &q, &qd, &tau, out).unwrap()
                });
                let what = |f: &str| format!("{kind}: {f}, B = {b}, {k} threads");
                assert_bits(&what("qdd"), &qdd, &want[0]);
                for (name, (got, w)) in ["eps", "Y", "f1", "f2"].iter().zip(six.iter().zip(&want[1..])) {
                    assert_bits(&what(name), got, w);
                }
                // Only q̈, the wrenches not asked for.
                let mut qdd_only = vec![f64::NAN; b * n];
                let mut f2_only = vec![f64::NAN; b * 6];
                pooled(k, || {
                    batch::dual_arm_forward_dynamics(&model, &q, &qd, &tau, DualArmOut { qdd: &mut qdd_only, f2: Some(&mut f2_only), ..Default::default() }).unwrap()
                });
                assert_bits(&what("qdd alone"), &qdd_only, &want[0]);
                assert_bits(&what("f2 alone"), &f2_only, &want[4]);
            }
        }
    }
}

#[test]
fn a_failing_closed_chain_row_is_named() {
    let (model, q0) = dual("panda", 0.5);
    let n = model.dof();
    let (mut q, qd, tau) = dual_states(&model, &q0, 6, 9);
    q[4 * n + 9] = f64::NAN; // arm 2 of row 4
    for k in THREADS {
        let mut qdd = vec![0.0; 6 * n];
        let err = pooled(k, || batch::dual_arm_forward_dynamics(&model, &q, &qd, &tau, DualArmOut { qdd: &mut qdd, ..Default::default() })).unwrap_err();
        assert_eq!(err.row, 4, "{k} threads: {err}");
        assert!(matches!(err.source, ClosedChainError::Arm { arm: 2, .. }), "{err}");
        assert!(err.to_string().starts_with("row 4: arm 2: mass matrix not positive definite"), "{err}");
    }
}

mod runs {
    use super::*;
    use chaindyn::control::DecoupledController;
    use chaindyn::sim::{Record, SimError, SimOptions, Simulation};

    fn assert_records(what: &str, a: &Record, b: &Record) {
        assert_eq!(a.len(), b.len(), "{what}: recorded steps");
        for (name, x, y) in [("t", &a.t, &b.t), ("q", &a.q, &b.q), ("qd", &a.qd, &b.qd), ("tau", &a.tau, &b.tau), ("eps", &a.eps, &b.eps), ("f", &a.f, &b.f), ("energy", &a.energy, &b.energy), ("pose_error", &a.pose_error, &b.pose_error)] {
            assert_bits(&format!("{what}: {name}"), x, y);
        }
        assert_eq!(a, b, "{what}: records");
    }

    /// The lift scenario with the plant's box of mass `mass` (the controller keeps its 2 kg
    /// model), started at `q + dq`; `max_closure_error` tiny makes the run diverge at once.
    fn lift(mass: f64, dq: f64, diverge: bool) -> Simulation<DecoupledController> {
        let (model, q) = two_pandas_box(0.5);
        let ctrl = chaindyn::scenarios::lift_controller(&model, &q).unwrap();
        let object = chaindyn::RigidObject::solid_box(mass, [0.2, 0.3, 0.15], model.object().grasps().to_vec()).unwrap();
        let plant = model.with_object(object);
        let q0: Vec<f64> = q.iter().enumerate().map(|(i, x)| x + dq * ((i as f64) * 0.9).sin()).collect();
        let options = SimOptions { max_closure_error: if diverge { 1e-300 } else { 1e-3 }, ..Default::default() };
        Simulation::new(plant, ctrl, options, &q0, &[0.0; 14]).unwrap()
    }

    fn sweep() -> Vec<Simulation<DecoupledController>> {
        vec![lift(2.0, 0.0, false), lift(3.0, 0.01, false), lift(1.0, 0.0, true), lift(2.5, -0.02, false), lift(2.0, 0.03, false)]
    }

    #[test]
    fn closed_chain_simulations_run_in_parallel_as_if_alone() {
        let duration = 0.03;
        let mut alone = sweep();
        let results: Vec<Result<(), SimError>> = alone.iter_mut().map(|s| s.run(duration)).collect();
        assert!(matches!(results[2], Err(SimError::Diverged { .. })), "{:?}", results[2]);
        assert!(results.iter().enumerate().all(|(i, r)| (i == 2) != r.is_ok()));
        for k in [1, 2, 3] {
            let mut sims = sweep();
            let got = pooled(k, || batch::run_simulations(&mut sims, duration));
            assert_eq!(got, results, "{k} threads");
            for (i, (s, a)) in sims.iter().zip(&alone).enumerate() {
                assert_records(&format!("run {i}, {k} threads"), s.record(), a.record());
                assert_bits(&format!("run {i}: final q"), s.q(), a.q());
                assert_eq!(s.time(), a.time());
            }
        }
        assert!(batch::run_simulations::<DecoupledController>(&mut [], duration).is_empty());
    }

    #[test]
    fn map_builds_and_runs_one_simulation_per_input_in_order() {
        let masses = [1.0, 2.0, 3.5, 2.2];
        let run = |m: &f64| {
            let mut s = lift(*m, 0.0, false);
            s.run(0.02).map(|()| s.take_record())
        };
        let alone: Vec<_> = masses.iter().map(run).collect();
        for k in [1, 2, 4] {
            let got = pooled(k, || batch::map(&masses, run));
            assert_eq!(got.len(), masses.len());
            for (i, (g, a)) in got.iter().zip(&alone).enumerate() {
                assert_records(&format!("mass {} ({k} threads)", masses[i]), g.as_ref().unwrap(), a.as_ref().unwrap());
            }
        }
        // A heavier box needs more torque: the runs differ, so the order is checked.
        assert_ne!(alone[0].as_ref().unwrap().tau, alone[2].as_ref().unwrap().tau);
    }

    #[test]
    fn contact_simulations_run_in_parallel_as_if_alone() {
        use chaindyn::contact::ContactKind;
        let sweep = || {
            vec![
                task::simulation(1.0, 1.0, ContactKind::Point, 1e-3, true),
                task::simulation(2.0, 0.5, ContactKind::Face, 1e-3, true),
                task::simulation(0.0, 1.0, ContactKind::Point, 2e-3, false),
            ]
        };
        // 15 and 8 steps of the two time steps.
        let duration = 0.015;
        let mut alone = sweep();
        let results: Vec<_> = alone.iter_mut().map(|s| s.run(duration)).collect();
        assert!(results.iter().all(|r| r.is_ok()), "{results:?}");
        for k in [1, 2] {
            let mut sims = sweep();
            let got = pooled(k, || batch::run_contact_simulations(&mut sims, duration));
            assert_eq!(got, results);
            for (i, (s, a)) in sims.iter().zip(&alone).enumerate() {
                assert_eq!(s.record().len(), (duration / s.options().dt).round() as usize + 1);
                let (x, y) = (s.record(), a.record());
                let flat = |v: &[chaindyn::Vec6]| v.iter().flat_map(|w| w.iter().copied()).collect::<Vec<f64>>();
                for (name, u, w) in [("t", &x.t, &y.t), ("q", &x.q, &y.q), ("qd", &x.qd, &y.qd), ("env_q", &x.env_q, &y.env_q), ("drift", &x.drift, &y.drift)] {
                    assert_bits(&format!("contact run {i}, {k} threads: {name}"), u, w);
                }
                assert_bits(&format!("contact run {i}, {k} threads: fc"), &flat(&x.fc), &flat(&y.fc));
                assert_bits(&format!("contact run {i}, {k} threads: f2c"), &flat(&x.f2c), &flat(&y.f2c));
                assert_eq!(x.separated, y.separated);
                assert_bits(&format!("contact run {i}: state"), s.state().as_slice(), a.state().as_slice());
            }
        }
    }
}

#[test]
fn a_pool_of_a_given_size_is_started_once_and_kept() {
    // Thread ids are never reused: ten calls on one kept pool of two threads see at most two.
    let mut ids: Vec<std::thread::ThreadId> = (0..10).map(|_| pooled(2, || std::thread::current().id())).collect();
    ids.sort_by_key(|id| format!("{id:?}"));
    ids.dedup();
    let name = pooled(2, || std::thread::current().name().map(str::to_string));
    if cfg!(feature = "parallel") {
        assert!(ids.len() <= 2, "{} threads ran ten calls", ids.len());
        assert!(name.as_deref().is_some_and(|n| n.starts_with("chaindyn-2-")), "{name:?}");
        assert_eq!(pooled(3, batch::current_threads), 3);
        assert_eq!(pooled(2, batch::current_threads), 2);
    } else {
        assert_eq!(ids, vec![std::thread::current().id()]);
    }
}

#[test]
fn derivative_batches_are_bit_identical_to_a_loop() {
    let mut r = rng(5);
    let row_major = |m: &nalgebra::DMatrix<f64>| m.transpose().as_slice().to_vec();
    for (name, model) in arms() {
        let n = model.dof();
        for b in [0, 1, 7] {
            let (q, qd, u) = (random_vec(&mut r, b * n, 2.0), random_vec(&mut r, b * n, 2.0), random_vec(&mut r, b * n, 5.0));
            let mut data = Data::new(&model);
            let mut want: [Vec<f64>; 6] = Default::default();
            for i in 0..b {
                let row = i * n..(i + 1) * n;
                let (dq, dqd) = alg::rnea_derivatives(&model, &mut data, &q[row.clone()], &qd[row.clone()], &u[row.clone()]);
                want[0].extend(row_major(dq));
                want[1].extend(row_major(dqd));
                want[2].extend(row_major(&data.mass));
                let (dq, dqd, minv) = alg::forward_dynamics_derivatives(&model, &mut data, &q[row.clone()], &qd[row.clone()], &u[row]).unwrap();
                want[3].extend(row_major(dq));
                want[4].extend(row_major(dqd));
                want[5].extend(row_major(minv));
            }
            for k in THREADS {
                let mut got: [Vec<f64>; 6] = std::array::from_fn(|_| vec![0.0; b * n * n]);
                let [a, bb, c, d, e, f] = &mut got;
                pooled(k, || batch::rnea_derivatives(&model, &q, &qd, &u, a, bb, c));
                pooled(k, || batch::forward_dynamics_derivatives(&model, &q, &qd, &u, d, e, f)).unwrap();
                for (what, (g, w)) in ["dtau_dq", "dtau_dqd", "mass", "dqdd_dq", "dqdd_dqd", "minv"].iter().zip(got.iter().zip(&want)) {
                    assert_bits(&format!("{name}, B = {b}, {k} threads: {what}"), g, w);
                }
            }
        }
    }
    // A failing row is named, as in forward_dynamics.
    let model = panda(SE3::identity());
    let n = model.dof();
    let mut q = random_vec(&mut r, 3 * n, 2.0);
    q[n + 1] = f64::NAN;
    let (qd, tau) = (random_vec(&mut r, 3 * n, 2.0), random_vec(&mut r, 3 * n, 5.0));
    let mut out: [Vec<f64>; 3] = std::array::from_fn(|_| vec![0.0; 3 * n * n]);
    let [a, b, c] = &mut out;
    let err = batch::forward_dynamics_derivatives(&model, &q, &qd, &tau, a, b, c).unwrap_err();
    assert_eq!(err.row, 1);
    assert!(matches!(err.source, DynamicsError::SingularMassMatrix { .. }));
}

#[test]
fn closed_chain_derivative_batch_is_bit_identical_to_a_loop() {
    let row_major = |m: &nalgebra::DMatrix<f64>| m.transpose().as_slice().to_vec();
    let (model, q0) = dual("panda", 0.4);
    let n = model.dof();
    for b in [0, 1, 5] {
        let (q, qd, tau) = dual_states(&model, &q0, b, 40 + b as u64);
        let mut data = DualArmData::new(&model);
        let mut want: [Vec<f64>; 15] = Default::default();
        for i in 0..b {
            let row = i * n..(i + 1) * n;
            let d = cc::forward_dynamics_derivatives(&model, &mut data, &q[row.clone()], &qd[row.clone()], &tau[row]).unwrap();
            let mats = [
                &d.dqdd_dq, &d.dqdd_dqd, &d.dqdd_dtau, &d.deps_dq, &d.deps_dqd, &d.deps_dtau, &d.dy_dq, &d.dy_dqd, &d.dy_dtau,
                &d.df_dq[0], &d.df_dqd[0], &d.df_dtau[0], &d.df_dq[1], &d.df_dqd[1], &d.df_dtau[1],
            ];
            for (w, m) in want.iter_mut().zip(mats) {
                w.extend(row_major(m));
            }
        }
        for k in THREADS {
            let mut got: [Vec<f64>; 15] = std::array::from_fn(|s| vec![f64::NAN; b * n * if s < 3 { n } else { 6 }]);
            let [a0, a1, a2, e0, e1, e2, y0, y1, y2, f0, f1, f2, g0, g1, g2] = &mut got;
            pooled(k, || {
                let out = batch::DualArmDerivativesOut { qdd: [a0, a1, a2], eps: Some([e0, e1, e2]), y: Some([y0, y1, y2]), f1: Some([f0, f1, f2]), f2: Some([g0, g1, g2]) };
                batch::dual_arm_forward_dynamics_derivatives(&model, &q, &qd, &tau, out).unwrap()
            });
            for (s, (g, w)) in got.iter().zip(&want).enumerate() {
                assert_bits(&format!("B = {b}, {k} threads: output {s}"), g, w);
            }
            // Only q̈'s derivatives.
            let mut only: [Vec<f64>; 3] = std::array::from_fn(|_| vec![f64::NAN; b * n * n]);
            let [a0, a1, a2] = &mut only;
            pooled(k, || batch::dual_arm_forward_dynamics_derivatives(&model, &q, &qd, &tau, batch::DualArmDerivativesOut { qdd: [a0, a1, a2], ..Default::default() }).unwrap());
            for (s, g) in only.iter().enumerate() {
                assert_bits(&format!("B = {b}, {k} threads: q̈ alone {s}"), g, &want[s]);
            }
        }
    }
    // A failing row is named, as in the forward dynamics' batch.
    let (mut q, qd, tau) = dual_states(&model, &q0, 4, 9);
    q[2 * n + 9] = f64::NAN;
    let mut out: [Vec<f64>; 3] = std::array::from_fn(|_| vec![0.0; 4 * n * n]);
    let [a0, a1, a2] = &mut out;
    let err = batch::dual_arm_forward_dynamics_derivatives(&model, &q, &qd, &tau, batch::DualArmDerivativesOut { qdd: [a0, a1, a2], ..Default::default() }).unwrap_err();
    assert_eq!(err.row, 2);
    assert!(matches!(err.source, ClosedChainError::Arm { arm: 2, .. }), "{err}");
}

#[test]
fn reduced_derivative_batch_is_bit_identical_to_a_loop() {
    let row_major = |m: &nalgebra::DMatrix<f64>| m.transpose().as_slice().to_vec();
    let (model, q0) = dual("panda", 0.4);
    let n = model.dof();
    let k = n - 6;
    let widths = [k, 6, k * n, k * k, k * n, 6 * n, 6 * k, 6 * n, n * n];
    for choice in [cc::BChoice::Object(None), cc::BChoice::Joints(None)] {
        for b in [0, 1, 5] {
            let (q, qd, tau) = dual_states(&model, &q0, b, 50 + b as u64);
            let (mut data, mut red, mut ws) = (DualArmData::new(&model), cc::Reduction::new(&model), cc::ReducedDerivatives::new(&model));
            let mut want: [Vec<f64>; 9] = Default::default();
            for i in 0..b {
                let row = i * n..(i + 1) * n;
                let d = cc::reduced_forward_dynamics_derivatives(&model, &mut data, &q[row.clone()], &qd[row.clone()], &tau[row], &choice, &mut red, &mut ws).unwrap();
                let mats = [&d.dnu_dot_dq, &d.dnu_dot_dnu, &d.dnu_dot_dtau, &d.deps_dq, &d.deps_dnu, &d.deps_dtau, &d.dqd_dq];
                want[0].extend(red.nu_dot.iter());
                want[1].extend(red.eps.iter());
                for (w, m) in want[2..].iter_mut().zip(mats) {
                    w.extend(row_major(m));
                }
            }
            for t in THREADS {
                let mut got: [Vec<f64>; 9] = std::array::from_fn(|s| vec![f64::NAN; b * widths[s]]);
                let [v, e, a0, a1, a2, e0, e1, e2, dq] = &mut got;
                pooled(t, || {
                    let out = batch::ReducedDerivativesOut { nu_dot: v, eps: e, dnu_dot: [a0, a1, a2], deps: Some([e0, e1, e2]), dqd_dq: Some(dq) };
                    batch::dual_arm_reduced_forward_dynamics_derivatives(&model, &q, &qd, &tau, &choice, out).unwrap()
                });
                for (s, (g, w)) in got.iter().zip(&want).enumerate() {
                    assert_bits(&format!("{choice:?} B = {b}, {t} threads: output {s}"), g, w);
                }
            }
        }
    }
    // A failing row is named.
    let (mut q, qd, tau) = dual_states(&model, &q0, 4, 9);
    q[n + 3] = f64::NAN;
    let mut out: [Vec<f64>; 5] = std::array::from_fn(|s| vec![0.0; 4 * widths[s]]);
    let [v, e, a0, a1, a2] = &mut out;
    let err = batch::dual_arm_reduced_forward_dynamics_derivatives(&model, &q, &qd, &tau, &cc::BChoice::Joints(None), batch::ReducedDerivativesOut { nu_dot: v, eps: e, dnu_dot: [a0, a1, a2], ..Default::default() }).unwrap_err();
    assert_eq!(err.row, 1);
}
