//! Callgrind harness for the controlled two-Panda simulation (the default lift scenario):
//! `K` controller evaluations and constrained forward dynamics at one state, then `2K` RK4
//! steps, each behind an `#[inline(never)]` function so that its instructions can be counted:
//!
//!     cargo build --release --example profile_step
//!     valgrind --tool=callgrind --toggle-collect='profile_step::step*' \
//!         target/release/examples/profile_step 1000      # divide by 2000 steps
//!     # 'profile_step::controller*', 'profile_step::fd*' (constrained forward dynamics) and
//!     # 'profile_step::crba*', 'profile_step::rnea*', 'profile_step::fwd_derivatives*'
//!     # (one Panda; the last is `forward_dynamics_derivatives`), 'profile_step::cfd_derivatives*'
//!     # (the closed chain's `forward_dynamics_derivatives`): divide by 1000 calls
//!
//! Without valgrind it prints the wall time per step of the last K steps.

use chaindyn::closed_chain::*;
use chaindyn::control::DecoupledController;
use chaindyn::sim::{Controller, SimOptions, Simulation};
use chaindyn::{scenarios, Vec6};
use std::hint::black_box;

const PANDA: &str = include_str!("../models/panda.urdf");
const UR5: &str = include_str!("../models/ur5.urdf");

#[inline(never)]
fn controller(ctrl: &mut DecoupledController, q: &[f64], qd: &[f64], f: &[Vec6; 2]) -> f64 {
    ctrl.torque(0.5, black_box(q), black_box(qd), Some(f)).unwrap()[0]
}

#[inline(never)]
fn fd(model: &DualArmModel, data: &mut DualArmData, q: &[f64], qd: &[f64], tau: &[f64]) {
    forward_dynamics(model, data, black_box(q), black_box(qd), black_box(tau)).unwrap()
}

#[inline(never)]
fn crba(model: &chaindyn::Model, data: &mut chaindyn::Data, q: &[f64]) -> f64 {
    chaindyn::algorithms::crba(model, data, black_box(q))[(0, 0)]
}

#[inline(never)]
fn rnea(model: &chaindyn::Model, data: &mut chaindyn::Data, q: &[f64], qd: &[f64], qdd: &[f64]) -> f64 {
    chaindyn::algorithms::rnea(model, data, black_box(q), black_box(qd), black_box(qdd))[0]
}

#[inline(never)]
fn fwd_derivatives(model: &chaindyn::Model, data: &mut chaindyn::Data, q: &[f64], qd: &[f64], tau: &[f64]) -> f64 {
    chaindyn::algorithms::forward_dynamics_derivatives(model, data, black_box(q), black_box(qd), black_box(tau)).unwrap().0[0]
}

#[inline(never)]
fn cfd_derivatives(model: &DualArmModel, data: &mut DualArmData, q: &[f64], qd: &[f64], tau: &[f64]) -> f64 {
    forward_dynamics_derivatives(model, data, black_box(q), black_box(qd), black_box(tau)).unwrap().dqdd_dq[(0, 0)]
}

#[inline(never)]
fn step<C: Controller>(sim: &mut Simulation<C>) {
    sim.step().unwrap()
}

fn main() {
    let k: usize = std::env::args().nth(1).map(|s| s.parse().expect("K: a number of calls")).unwrap_or(1000);
    let (model, q) = scenarios::two_pandas_box(PANDA, 0.5).unwrap();
    let mut data = DualArmData::new(&model);
    let mut qd: Vec<f64> = (0..14).map(|i| 0.3 * ((i as f64) * 0.7).sin()).collect();
    project_velocity(&model, &mut data, &q, &mut qd).unwrap();
    let tau: Vec<f64> = (0..14).map(|i| 5.0 * ((i as f64) * 1.3).cos()).collect();
    let mut ctrl = scenarios::lift_controller(&model, &q).unwrap();
    let f = [Vec6::zeros(); 2];
    let mut sum = 0.0;
    for _ in 0..k {
        sum += controller(&mut ctrl, &q, &qd, &f);
        fd(&model, &mut data, &q, &qd, &tau);
        sum += cfd_derivatives(&model, &mut data, &q, &qd, &tau);
    }
    // One Panda: CRBA and RNEA at the first arm's state.
    let arm = model.arm(0);
    let mut arm_data = chaindyn::Data::new(arm);
    let n = arm.dof();
    for _ in 0..k {
        sum += crba(arm, &mut arm_data, &q[..n]);
        sum += rnea(arm, &mut arm_data, &q[..n], &qd[..n], &tau[..n]);
        sum += fwd_derivatives(arm, &mut arm_data, &q[..n], &qd[..n], &tau[..n]);
    }
    // Wall time per call: the minimum over batches (robust to other load on the machine).
    let best = |f: &mut dyn FnMut()| {
        (0..30)
            .map(|_| {
                let start = std::time::Instant::now();
                for _ in 0..k {
                    f();
                }
                start.elapsed().as_secs_f64() / k as f64
            })
            .fold(f64::INFINITY, f64::min)
    };
    let t_crba = best(&mut || sum += crba(arm, &mut arm_data, &q[..n]));
    let ur5 = chaindyn::Model::from_urdf_str(UR5, &chaindyn::ArmOptions::new("tool0")).unwrap();
    let mut ur5_data = chaindyn::Data::new(&ur5);
    let t_crba_ur5 = best(&mut || sum += crba(&ur5, &mut ur5_data, &q[..6]));
    let t_rnea = best(&mut || sum += rnea(arm, &mut arm_data, &q[..n], &qd[..n], &tau[..n]));
    let t_fd = best(&mut || fd(&model, &mut data, &q, &qd, &tau));
    let t_zd = best(&mut || sum += fwd_derivatives(arm, &mut arm_data, &q[..n], &qd[..n], &tau[..n]));
    let t_cfd = best(&mut || sum += cfd_derivatives(&model, &mut data, &q, &qd, &tau));
    println!("Panda fd derivatives {:.1} ns; two-Panda constrained FD derivatives {:.1} ns", t_zd * 1e9, t_cfd * 1e9);
    println!(
        "Panda crba {:.1} ns, rnea {:.1} ns; UR5 crba {:.1} ns; two-Panda constrained FD {:.1} ns (best of 30 × {k})",
        t_crba * 1e9,
        t_rnea * 1e9,
        t_crba_ur5 * 1e9,
        t_fd * 1e9
    );
    let ctrl = scenarios::lift_controller(&model, &q).unwrap();
    let mut sim = Simulation::new(model, ctrl, SimOptions::default(), &q, &[0.0; 14]).unwrap();
    sim.reserve(2 * k);
    for _ in 0..k {
        step(&mut sim);
    }
    let start = std::time::Instant::now();
    for _ in 0..k {
        step(&mut sim);
    }
    let per_step = start.elapsed().as_secs_f64() / k as f64;
    println!("{:.2} µs per RK4 step (checksums {sum:.6e}, {:.6e})", per_step * 1e6, data.qdd[0] + sim.q()[0]);
}
