//! The one simulator interface (`chaindyn::sim::Simulator`) and its streaming loop: rows
//! streamed to an observer are bit for bit the rows a run keeps, for both simulators; the
//! record holds only the rows of one step; an observer ends a run before a step.

use crate::common;
use chaindyn::contact::ContactKind;
use chaindyn::sim::{ContactRecord, Observer, Progress, Record, Simulator, Streamed};
use common::task;
use std::ops::{ControlFlow, Range};

/// Copies each streamed row (`row`: its bits) and the most rows the record held; breaks before
/// step `stop_at`.
struct Copy<F> {
    row: F,
    rows: Vec<Vec<u64>>,
    most_held: usize,
    stop_at: Option<usize>,
    last_stopped: bool,
}

impl<R, F: Fn(&R, usize) -> Vec<u64>> Observer<R> for Copy<F> {
    type Break = usize;
    fn before_step(&mut self, step: usize, _: f64) -> ControlFlow<usize> {
        match self.stop_at {
            Some(k) if k == step => ControlFlow::Break(step),
            _ => ControlFlow::Continue(()),
        }
    }
    fn rows(&mut self, record: &R, new: Range<usize>, at: Progress) -> ControlFlow<usize> {
        self.most_held = self.most_held.max(new.end);
        self.last_stopped = at.stopped;
        for k in new {
            self.rows.push((self.row)(record, k));
        }
        ControlFlow::Continue(())
    }
}

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

fn chain_row(r: &Record, k: usize) -> Vec<u64> {
    let n = r.dof;
    [bits(&r.t[k..k + 1]), bits(&r.q[k * n..(k + 1) * n]), bits(&r.qd[k * n..(k + 1) * n]), bits(&r.tau[k * n..(k + 1) * n]), bits(&r.eps[6 * k..6 * k + 6])].concat()
}

fn contact_row(r: &ContactRecord, k: usize) -> Vec<u64> {
    let n = r.n;
    [bits(&r.t[k..k + 1]), bits(&r.q[k * n..(k + 1) * n]), bits(&r.qd[k * n..(k + 1) * n]), bits(r.f2c[k].as_slice()), bits(&r.drift[k..k + 1])].concat()
}

#[test]
fn streamed_rows_are_the_rows_of_a_run_for_the_closed_chain() {
    let steps = 60;
    let (mut kept, _) = chaindyn::tasks::two_panda_lift().unwrap();
    let (mut streamed, _) = chaindyn::tasks::two_panda_lift().unwrap();
    let every = kept.options().record_every;
    let dt = kept.options().dt;
    Simulator::run(&mut kept, steps as f64 * dt).unwrap();
    let want: Vec<_> = (0..kept.record().len()).map(|k| chain_row(kept.record(), k)).collect();
    assert_eq!(want.len(), steps / every + 1);
    let mut obs = Copy { row: chain_row, rows: Vec::new(), most_held: 0, stop_at: None, last_stopped: false };
    assert_eq!(streamed.stream(steps, &mut obs), Streamed::Done);
    assert_eq!(obs.rows, want);
    assert_eq!(obs.most_held, 1, "the record holds one row at a time");
    assert_eq!(streamed.record().len(), 0);
    assert_eq!(streamed.time().to_bits(), kept.time().to_bits());
    // Streaming on from there gives the rows a longer run keeps (the final state is not
    // recorded twice).
    kept.run(20.0 * kept.options().dt).unwrap();
    obs.rows.clear();
    assert_eq!(streamed.stream(20, &mut obs), Streamed::Done);
    let more: Vec<_> = (want.len()..kept.record().len()).map(|k| chain_row(kept.record(), k)).collect();
    assert_eq!(obs.rows, more);
    assert!(!more.is_empty());
}

#[test]
fn streamed_rows_are_the_rows_of_a_run_for_the_contact_simulator() {
    let steps = 40;
    let mut kept = task::simulation(1.0, 1.0, ContactKind::Face, 1e-3, true);
    let mut streamed = task::simulation(1.0, 1.0, ContactKind::Face, 1e-3, true);
    kept.run(steps as f64 * 1e-3).unwrap();
    let want: Vec<_> = (0..kept.record().len()).map(|k| contact_row(kept.record(), k)).collect();
    assert_eq!(want.len(), steps + 1);
    let mut obs = Copy { row: contact_row, rows: Vec::new(), most_held: 0, stop_at: None, last_stopped: false };
    assert_eq!(streamed.stream(steps, &mut obs), Streamed::Done);
    assert_eq!(obs.rows, want);
    // The first step records the initial state and the state after it; later steps one row.
    assert_eq!(obs.most_held, 2);
    assert_eq!(streamed.record().len(), 0);
    // A taken record is not recorded again from the initial state.
    let mut again = task::simulation(1.0, 1.0, ContactKind::Face, 1e-3, true);
    again.run(0.0).unwrap();
    assert_eq!(again.take_record().len(), 1);
    again.run(1e-3).unwrap();
    assert_eq!(again.record().len(), 1);
}

#[test]
fn an_observer_ends_a_run_before_a_step() {
    let (mut sim, _) = chaindyn::tasks::two_panda_lift().unwrap();
    let dt = sim.options().dt;
    let mut obs = Copy { row: chain_row, rows: Vec::new(), most_held: 0, stop_at: Some(7), last_stopped: false };
    assert_eq!(sim.stream(50, &mut obs), Streamed::Broke(7));
    assert!((sim.time() - 7.0 * dt).abs() < 1e-12);
    let mut contact = task::simulation(1.0, 1.0, ContactKind::Face, 1e-3, true);
    let mut obs = Copy { row: contact_row, rows: Vec::new(), most_held: 0, stop_at: Some(3), last_stopped: false };
    assert_eq!(contact.stream(50, &mut obs), Streamed::Broke(3));
    assert_eq!(obs.rows.len(), 4);
    assert!((contact.time() - 3e-3).abs() < 1e-12);
    assert!(!obs.last_stopped);
}

#[test]
fn the_batch_runner_takes_either_simulator_and_borrows() {
    let (a, _) = chaindyn::tasks::two_panda_lift().unwrap();
    let (b, _) = chaindyn::tasks::two_panda_lift().unwrap();
    let mut owned = vec![a];
    let mut borrowed_sim = b;
    let mut borrowed = vec![&mut borrowed_sim];
    let dt = owned[0].options().dt;
    assert!(chaindyn::batch::run_simulators(&mut owned, 30.0 * dt).iter().all(Result::is_ok));
    assert!(chaindyn::batch::run_simulators(&mut borrowed, 30.0 * dt).iter().all(Result::is_ok));
    let rows = |r: &Record| (0..r.len()).map(|k| chain_row(r, k)).collect::<Vec<_>>();
    assert_eq!(rows(owned[0].record()), rows(borrowed_sim.record()));
    assert_eq!(owned[0].record().len(), 4);
    let mut contacts = vec![task::simulation(1.0, 1.0, ContactKind::Face, 1e-3, true)];
    let mut one = task::simulation(1.0, 1.0, ContactKind::Face, 1e-3, true);
    let (x, y) = chaindyn::batch::join(|| chaindyn::batch::run_simulators(&mut contacts, 0.01), || one.run(0.01));
    assert!(x[0].is_ok() && y.is_ok());
    assert_eq!(contact_rows(contacts[0].record()), contact_rows(one.record()));
}

fn contact_rows(r: &ContactRecord) -> Vec<Vec<u64>> {
    (0..r.len()).map(|k| contact_row(r, k)).collect()
}
