//! A closed-chain simulation and its decoupled controller rebuilt from their parts
//! (`Simulation::state` / `restore`, `DecoupledController::integral_state` / `with_selection`,
//! what the Python bindings pickle) continue bit for bit as the originals, and a state that
//! does not fit the plant is refused with an error; likewise a contact simulation
//! (`ContactSimulation::save_state` / `restore`).

use crate::common;

use chaindyn::closed_chain::*;
use chaindyn::control::*;
use chaindyn::sim::closed_chain::{RestoreError, SimState};
use chaindyn::sim::*;
use common::*;

/// The controller rebuilt from its parts: model, kind, q0, selection, gains, references,
/// schedule, posture, integral state and last diagnostics.
fn rebuilt(c: &DecoupledController, q0: &[f64]) -> DecoupledController {
    let mut r = DecoupledController::with_selection(c.model().clone(), c.kind(), q0, c.selection()).unwrap();
    r.gains = c.gains.clone();
    r.pose = c.pose.clone();
    r.eps_ref = c.eps_ref.clone();
    r.c1 = c.c1.clone();
    r.posture = c.posture.clone();
    r.last = c.last.clone();
    let (integral, last_time) = c.integral_state();
    r.set_integral_state(integral, last_time);
    r
}

fn setup(record_every: usize) -> (Simulation<DecoupledController>, Vec<f64>) {
    let (model, q0) = two_pandas_box(0.5);
    let mut data = DualArmData::new(&model);
    let mut q = q0;
    project_configuration(&model, &mut data, &mut q, 1e-13, 100).unwrap();
    let mut ctrl = DecoupledController::new(model.clone(), MotionReduction::Object, &q).unwrap();
    let g = model.object().grasps();
    ctrl.eps_ref = WrenchReference::Constant(WrenchReference::squeeze(&g[0].translation, &g[1].translation, 20.0));
    ctrl.c1 = Schedule::Ramp { from: 0.5, to: 0.4, start: 0.0, duration: 0.05 };
    let opts = SimOptions { record_every, ..SimOptions::default() };
    (Simulation::new(model, ctrl, opts, &q, &vec![0.0; 14]).unwrap(), q)
}

#[test]
fn a_restored_simulation_continues_bit_for_bit() {
    for (record_every, steps) in [(1, 40), (3, 40), (1, 0)] {
        let (mut sim, q0) = setup(record_every);
        sim.run(steps as f64 * 1e-3).unwrap();
        for stepped in [false, true] {
            if stepped {
                sim.step().unwrap(); // a state that is not evaluated
            }
            let state: SimState = sim.state();
            assert_eq!(state.evaluation.is_some(), !stepped);
            let mut copy = Simulation::restore(sim.plant().clone(), rebuilt(&sim.controller, &q0), sim.options().clone(), state).unwrap();
            assert_eq!(copy.state(), sim.state());
            sim.run(0.03).unwrap();
            copy.run(0.03).unwrap();
            assert_eq!(copy.record(), sim.record(), "record_every {record_every}, stepped {stepped}");
            assert_eq!(copy.state(), sim.state());
            assert_eq!(copy.controller.integral_state(), sim.controller.integral_state());
            assert_eq!(copy.controller.last, sim.controller.last);
            assert_ne!(sim.controller.integral_state().0, chaindyn::Vec6::zeros());
        }
    }
}

#[test]
fn a_state_that_does_not_fit_is_refused() {
    let (sim, q0) = setup(1);
    let restore = |state: SimState, options: SimOptions| Simulation::restore(sim.plant().clone(), rebuilt(&sim.controller, &q0), options, state).map(|_| ());
    let mut s = sim.state();
    s.q.pop();
    assert!(matches!(restore(s, sim.options().clone()), Err(RestoreError::Length { what: "q", expected: 14, got: 13 })));
    let mut s = sim.state();
    s.record.t.push(0.0);
    assert!(matches!(restore(s, sim.options().clone()), Err(RestoreError::Record { channel: 1, .. })));
    let mut s = sim.state();
    s.t = f64::NAN;
    assert!(matches!(restore(s, sim.options().clone()), Err(RestoreError::NotFinite { .. })));
    let opts = SimOptions { dt: 0.0, ..sim.options().clone() };
    assert!(matches!(restore(sim.state(), opts), Err(RestoreError::Options(_))));
    let bad = DecoupledController::with_selection(sim.controller.model().clone(), MotionReduction::Object, &q0, &[0, 0]);
    assert!(bad.is_err());
}

// --- the contact simulation ---------------------------------------------------------------

/// A contact simulation rebuilt from its parts and `save_state`.
fn contact_rebuilt(sim: &ContactSimulation<chaindyn::control::hybrid::Circle>, state: ContactSimState) -> Result<ContactSimulation<chaindyn::control::hybrid::Circle>, ContactRestoreError> {
    ContactSimulation::restore(sim.robot().clone(), sim.wrist().cloned(), sim.environment().clone(), sim.contact().clone(), sim.controller().clone(), sim.options().clone(), state)
}

#[test]
fn a_restored_contact_simulation_continues_bit_for_bit() {
    use chaindyn::contact::ContactKind;
    for wrist in [false, true] {
        let make = if wrist { task::wrist_simulation } else { task::simulation };
        for (before, fresh) in [(0.01, false), (0.0, true)] {
            let mut a = make(1.0, 1.0, ContactKind::Point, 1e-3, true);
            if !fresh {
                a.run(before).unwrap();
            }
            let mut b = contact_rebuilt(&a, a.save_state()).unwrap();
            a.run(0.01).unwrap();
            b.run(0.01).unwrap();
            // Debug prints every f64 so that it parses back to the same bits.
            assert_eq!(format!("{:?}", a.record()), format!("{:?}", b.record()), "wrist {wrist}, fresh {fresh}");
            assert_eq!(a.state().as_slice(), b.state().as_slice());
            assert_eq!(format!("{:?}", a.controller()), format!("{:?}", b.controller()));
            assert_eq!((a.time().to_bits(), a.steps()), (b.time().to_bits(), b.steps()));
            assert_eq!(a.record().len(), if fresh { 11 } else { 21 });
        }
    }
}

#[test]
fn contact_states_that_do_not_fit_are_refused() {
    use chaindyn::contact::ContactKind;
    let mut sim = task::simulation(1.0, 1.0, ContactKind::Point, 1e-3, true);
    sim.run(0.003).unwrap();
    let good = sim.save_state();
    let mut s = good.clone();
    s.x.pop();
    let e = contact_rebuilt(&sim, s).err().unwrap();
    assert_eq!(e, ContactRestoreError::Length { what: "x", expected: good.x.len(), got: good.x.len() - 1 });
    let mut s = good.clone();
    s.record.q.pop();
    assert!(matches!(contact_rebuilt(&sim, s).err().unwrap(), ContactRestoreError::Length { what: "record q", .. }));
    let mut s = good.clone();
    s.record.separated.push(false);
    assert!(matches!(contact_rebuilt(&sim, s).err().unwrap(), ContactRestoreError::Length { what: "record separated", .. }));
    let mut s = good.clone();
    s.t = f64::NAN;
    assert_eq!(contact_rebuilt(&sim, s).err().unwrap(), ContactRestoreError::NotFinite { what: "t" });
    let mut s = good.clone();
    s.x[0] = f64::INFINITY;
    assert_eq!(contact_rebuilt(&sim, s).err().unwrap(), ContactRestoreError::NotFinite { what: "x" });
    // A wrist's state does not fit a rigid arm.
    let wrist = task::wrist_simulation(1.0, 1.0, ContactKind::Point, 1e-3, true);
    assert!(matches!(contact_rebuilt(&sim, wrist.save_state()).err().unwrap(), ContactRestoreError::Length { .. }));
    let e = ContactSimulation::restore(
        sim.robot().clone(), None, sim.environment().clone(), sim.contact().clone(), sim.controller().clone(),
        ContactSimOptions { projection_iterations: 0, ..sim.options().clone() }, good.clone(),
    );
    assert!(matches!(e.err().unwrap(), ContactRestoreError::Contact(ContactSimError::Options(chaindyn::sim::ContactSimOptionsError::NotPositive { what: "projection_iterations", .. }))));
    // A point contact takes no reference.
    let mut s = good;
    s.contact_reference = Some(chaindyn::SE3::identity());
    assert!(matches!(contact_rebuilt(&sim, s).err().unwrap(), ContactRestoreError::Contact(_)));
}
