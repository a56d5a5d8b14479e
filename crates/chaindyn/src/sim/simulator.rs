//! What both simulators share as one interface: [`Simulator`], and the one loop that runs
//! either and hands the rows it records to an [`Observer`] ([`Simulator::stream`]).
//!
//! A run of K steps records K + 1 rows (the module notes of [`crate::sim`]); each step
//! records its rows as it goes ([`Simulator::record_step`]) and a run ends with the rows of
//! its final state ([`Simulator::record_end`]). [`Simulator::stream`] shows the observer
//! the rows of each step as soon as they are recorded and, when the observer asks for it
//! ([`Observer::DROPS_ROWS`]), drops them before the next step, so that a run of any length
//! holds the rows of one step: the command line's log and running statistics take the rows
//! this way. [`Simulator::run`] is the same loop with an observer that keeps every row.
//! Everything is monomorphised: no call through a vtable per step.

use std::ops::{ControlFlow, Range};

/// Where a run is when an observer is shown rows.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Progress {
    /// The step that recorded the rows (0-based), or `None` for the rows of the final state.
    pub step: Option<usize>,
    /// The simulated time after it (s).
    pub time: f64,
    /// The step (or the final state's evaluation) failed: these are the last rows of the run.
    pub stopped: bool,
}

/// What a run streamed by [`Simulator::stream`] hands its rows to.
pub trait Observer<R> {
    /// Why the observer ends a run early (an interrupt, an output that cannot be written).
    type Break;
    /// Drop the rows once they are shown (true), or keep them in the simulator's record.
    const DROPS_ROWS: bool = true;
    /// Asked before step `step` (0-based) at time `time`: go on, or end the run before it.
    fn before_step(&mut self, step: usize, time: f64) -> ControlFlow<Self::Break> {
        let _ = (step, time);
        ControlFlow::Continue(())
    }
    /// The rows `new` of `record`, just recorded. Breaking ends the run (also when
    /// `at.stopped`: the break is what the run returns).
    fn rows(&mut self, record: &R, new: Range<usize>, at: Progress) -> ControlFlow<Self::Break>;
}

/// How a streamed run ended.
#[derive(Clone, Debug, PartialEq)]
pub enum Streamed<B, E> {
    /// Every step was taken and the final state recorded.
    Done,
    /// A step or the final state's evaluation failed; the observer was shown its last rows.
    Stopped(E),
    /// The observer ended it.
    Broke(B),
}

/// The observer of [`Simulator::run`]: keeps every row in the record.
struct KeepRows;

impl<R> Observer<R> for KeepRows {
    type Break = std::convert::Infallible;
    const DROPS_ROWS: bool = false;
    #[inline(always)]
    fn rows(&mut self, _: &R, _: Range<usize>, _: Progress) -> ControlFlow<Self::Break> {
        ControlFlow::Continue(())
    }
}

/// A simulator: a state advanced in fixed steps of [`Self::dt`], a record of what it did,
/// and runs of a duration (the module notes of [`crate::sim`]). The closed-chain
/// [`crate::sim::Simulation`] and the [`crate::sim::ContactSimulation`] are the two; the
/// batches ([`crate::batch::run_simulators`]) and the front ends take either through it.
pub trait Simulator {
    /// What a run records.
    type Record;
    /// Why a run is refused or stops.
    type Error;
    /// Simulated time (s).
    fn time(&self) -> f64;
    /// The time step (s).
    fn dt(&self) -> f64;
    /// The record so far.
    fn record(&self) -> &Self::Record;
    /// Rows in the record.
    fn recorded_rows(&self) -> usize;
    /// Take the record out, leaving an empty one (rows already taken are not recorded again).
    fn take_record(&mut self) -> Self::Record;
    /// Drop the recorded rows, keeping their capacity (rows dropped are not recorded again).
    fn clear_record(&mut self);
    /// Refuse a run of `duration` seconds before any step, or make room in the record for
    /// it: the number of steps it takes (`round(duration / dt)`,
    /// [`crate::RunLengthError::steps`]).
    fn prepare_run(&mut self, duration: f64) -> Result<usize, Self::Error>;
    /// One step of [`Self::dt`], recording the rows it records.
    fn record_step(&mut self) -> Result<(), Self::Error>;
    /// Record what a run ends with after its last step (the closed chain's final state; a
    /// contact simulation records each step's state after it and has nothing to add).
    fn record_end(&mut self) -> Result<(), Self::Error>;

    /// Run for `duration` seconds: refused before any step as [`Self::prepare_run`]
    /// refuses it, then [`Self::stream`] keeping every row. On failure the record keeps every
    /// row up to the failing step.
    fn run(&mut self, duration: f64) -> Result<(), Self::Error>
    where
        Self: Sized,
    {
        let steps = self.prepare_run(duration)?;
        match self.stream(steps, &mut KeepRows) {
            Streamed::Done => Ok(()),
            Streamed::Stopped(e) => Err(e),
            Streamed::Broke(never) => match never {},
        }
    }

    /// Take `steps` steps and record the final state, showing `observer` the rows of each
    /// step (and of the final state) as they are recorded and then, if it drops rows,
    /// dropping them: memory does not grow with `steps`. Asks the observer before each
    /// step whether to go on. Does not check the run's length (see [`Self::prepare_run`]).
    fn stream<O: Observer<Self::Record>>(&mut self, steps: usize, observer: &mut O) -> Streamed<O::Break, Self::Error>
    where
        Self: Sized,
    {
        for k in 0..steps {
            if let ControlFlow::Break(b) = observer.before_step(k, self.time()) {
                return Streamed::Broke(b);
            }
            let from = self.recorded_rows();
            let stepped = self.record_step();
            let at = Progress { step: Some(k), time: self.time(), stopped: stepped.is_err() };
            if let ControlFlow::Break(b) = observer.rows(self.record(), from..self.recorded_rows(), at) {
                return Streamed::Broke(b);
            }
            if O::DROPS_ROWS {
                self.clear_record();
            }
            if let Err(e) = stepped {
                return Streamed::Stopped(e);
            }
        }
        let from = self.recorded_rows();
        let ended = self.record_end();
        let at = Progress { step: None, time: self.time(), stopped: ended.is_err() };
        if let ControlFlow::Break(b) = observer.rows(self.record(), from..self.recorded_rows(), at) {
            return Streamed::Broke(b);
        }
        if O::DROPS_ROWS {
            self.clear_record();
        }
        match ended {
            Ok(()) => Streamed::Done,
            Err(e) => Streamed::Stopped(e),
        }
    }
}

/// A simulator borrowed for a run (a batch of simulations that stay where they are).
impl<S: Simulator> Simulator for &mut S {
    type Record = S::Record;
    type Error = S::Error;
    fn time(&self) -> f64 {
        (**self).time()
    }
    fn dt(&self) -> f64 {
        (**self).dt()
    }
    fn record(&self) -> &Self::Record {
        (**self).record()
    }
    fn recorded_rows(&self) -> usize {
        (**self).recorded_rows()
    }
    fn take_record(&mut self) -> Self::Record {
        (**self).take_record()
    }
    fn clear_record(&mut self) {
        (**self).clear_record()
    }
    fn prepare_run(&mut self, duration: f64) -> Result<usize, Self::Error> {
        (**self).prepare_run(duration)
    }
    fn record_step(&mut self) -> Result<(), Self::Error> {
        (**self).record_step()
    }
    fn record_end(&mut self) -> Result<(), Self::Error> {
        (**self).record_end()
    }
    fn run(&mut self, duration: f64) -> Result<(), Self::Error> {
        (**self).run(duration)
    }
    fn stream<O: Observer<Self::Record>>(&mut self, steps: usize, observer: &mut O) -> Streamed<O::Break, Self::Error> {
        (**self).stream(steps, observer)
    }
}
