//! A log written on its own thread, so that logging costs the simulation thread almost nothing.
//!
//! The simulation thread copies each recorded row into a reused buffer ([`Pipeline::send`]) and
//! hands the rows over a bounded channel in batches; the writer thread turns them into messages
//! (link frames by forward kinematics, JSON, MCAP chunks and their zstd compression) and hands
//! the buffers back. The writer stops at its first error and finishes the file anyway; the next
//! hand-over (or [`Pipeline::finish`]) returns that error. Every path finishes the file with
//! every row sent before it: `finish`, or dropping the pipeline (which waits for the writer).

use std::sync::mpsc::{channel, sync_channel, Receiver, SyncSender};
use std::thread::JoinHandle;

/// Rows handed over at once: the writer wakes once per batch, not once per row.
pub const BATCH: usize = 16;

/// What the writer thread does with the rows of type `Row` (a plain copy of one recorded row).
pub trait RowSink: Send + 'static {
    type Row: Default + Send + 'static;
    /// Write every message of one row.
    fn write_row(&mut self, row: &Self::Row) -> Result<(), String>;
    /// Write the summary and index: the file is complete and valid after this.
    fn finish(self) -> Result<(), String>;
}

/// Up to [`BATCH`] rows; `rows[len..]` are spare buffers.
struct Batch<R> {
    rows: Vec<R>,
    len: usize,
}

impl<R> Batch<R> {
    fn new() -> Self {
        Batch { rows: Vec::new(), len: 0 }
    }
}

/// The simulation's end of a log being written by a [`RowSink`] on its own thread.
pub struct Pipeline<R> {
    batches: Option<SyncSender<Batch<R>>>,
    /// Batches the writer is done with, to be filled again.
    spare: Receiver<Batch<R>>,
    /// The batch being filled.
    batch: Batch<R>,
    writer: Option<JoinHandle<Result<(), String>>>,
    /// The writer's error, once collected.
    error: Option<String>,
}

impl<R: Default + Send + 'static> Pipeline<R> {
    /// Start the writer thread on `sink`, with at most about `queued` rows waiting for it
    /// (whole batches, at least one): the rows a killed process can lose besides the open
    /// chunk, and the simulation waits when the writer is that far behind.
    pub fn spawn<S: RowSink<Row = R>>(mut sink: S, queued: usize) -> Result<Self, String> {
        let (batches, incoming) = sync_channel::<Batch<R>>((queued / BATCH).max(1));
        let (give_back, spare) = channel::<Batch<R>>();
        let writer = std::thread::Builder::new()
            .name("chaindyn-log".into())
            .spawn(move || {
                let mut written = Ok(());
                // Ends when the simulation drops its sender; stopping early drops the receiver,
                // so that the simulation's next hand-over fails at once.
                'batches: for mut batch in incoming {
                    for row in &batch.rows[..batch.len] {
                        written = sink.write_row(row);
                        if written.is_err() {
                            break 'batches;
                        }
                    }
                    batch.len = 0;
                    let _ = give_back.send(batch);
                }
                let finished = sink.finish();
                written.and(finished)
            })
            .map_err(|e| format!("cannot start the log writer: {e}"))?;
        Ok(Self { batches: Some(batches), spare, batch: Batch::new(), writer: Some(writer), error: None })
    }

    /// Hand one row to the writer: `fill` copies it into a buffer (a reused one once the writer
    /// has given its batch back, so that a run allocates only the buffers in flight). Waits only
    /// when the writer is the queue's length behind; fails with the writer's error once it has
    /// stopped (noticed at the next hand-over of a batch).
    pub fn send(&mut self, fill: impl FnOnce(&mut R)) -> Result<(), String> {
        if let Some(e) = &self.error {
            return Err(e.clone());
        }
        let b = &mut self.batch;
        if b.len == b.rows.len() {
            b.rows.push(R::default());
        }
        fill(&mut b.rows[b.len]);
        b.len += 1;
        if b.len < BATCH {
            return Ok(());
        }
        self.hand_over()
    }

    /// Hand over the rows sent so far without waiting for a full batch (none: nothing to do).
    pub fn hand_over_partial(&mut self) -> Result<(), String> {
        if let Some(e) = &self.error {
            return Err(e.clone());
        }
        if self.batch.len == 0 {
            return Ok(());
        }
        self.hand_over()
    }

    /// Send the batch being filled and take a spare one.
    fn hand_over(&mut self) -> Result<(), String> {
        let next = self.spare.try_recv().unwrap_or_else(|_| Batch::new());
        let batch = std::mem::replace(&mut self.batch, next);
        let sent = self.batches.as_ref().map(|b| b.send(batch).is_ok()).unwrap_or(false);
        if sent {
            return Ok(());
        }
        let e = self.join().err().unwrap_or_else(|| "the log writer stopped".to_string());
        self.error = Some(e.clone());
        Err(e)
    }

    /// Let the writer write every row sent and finish the file; its first error, if any.
    pub fn finish(mut self) -> Result<(), String> {
        if self.error.is_none() && self.batch.len > 0 {
            self.hand_over()?;
        }
        self.join()
    }

    fn join(&mut self) -> Result<(), String> {
        self.batches = None;
        match self.writer.take() {
            Some(writer) => writer.join().unwrap_or_else(|_| Err("the log writer panicked".to_string())),
            None => self.error.clone().map_or(Ok(()), Err),
        }
    }
}

impl<R> Drop for Pipeline<R> {
    /// An unfinished pipeline (an early return, a panic) still finishes its file.
    fn drop(&mut self) {
        if let (Some(batches), true) = (&self.batches, self.batch.len > 0) {
            let _ = batches.send(std::mem::replace(&mut self.batch, Batch::new()));
        }
        self.batches = None;
        if let Some(writer) = self.writer.take() {
            let _ = writer.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::{Arc, Mutex};

    /// Records the rows it is given and fails at row `fail_at`.
    struct Sink {
        seen: Arc<Mutex<Vec<u64>>>,
        finished: Arc<Mutex<bool>>,
        fail_at: u64,
    }

    impl RowSink for Sink {
        type Row = u64;
        fn write_row(&mut self, row: &u64) -> Result<(), String> {
            if *row == self.fail_at {
                return Err(format!("cannot write row {row}"));
            }
            self.seen.lock().unwrap().push(*row);
            Ok(())
        }
        fn finish(self) -> Result<(), String> {
            *self.finished.lock().unwrap() = true;
            Ok(())
        }
    }

    fn sink(fail_at: u64) -> (Sink, Arc<Mutex<Vec<u64>>>, Arc<Mutex<bool>>) {
        let (seen, finished) = (Arc::new(Mutex::new(Vec::new())), Arc::new(Mutex::new(false)));
        (Sink { seen: seen.clone(), finished: finished.clone(), fail_at }, seen, finished)
    }

    #[test]
    fn every_row_is_written_in_order_and_the_sink_finished() {
        let (s, seen, finished) = sink(u64::MAX);
        let mut p = Pipeline::spawn(s, 256).unwrap();
        for k in 0..1000u64 {
            p.send(|r| *r = k).unwrap();
        }
        p.finish().unwrap();
        assert_eq!(*seen.lock().unwrap(), (0..1000).collect::<Vec<_>>());
        assert!(*finished.lock().unwrap());
    }

    #[test]
    fn a_write_error_stops_the_sender_and_the_sink_is_still_finished() {
        let (s, seen, finished) = sink(10);
        let mut p = Pipeline::spawn(s, 256).unwrap();
        let mut error = None;
        for k in 0..100_000u64 {
            if let Err(e) = p.send(|r| *r = k) {
                error = Some(e);
                break;
            }
        }
        assert_eq!(error.as_deref(), Some("cannot write row 10"));
        assert_eq!(p.send(|r| *r = 0), Err("cannot write row 10".to_string()), "the error sticks");
        assert_eq!(p.finish(), Err("cannot write row 10".to_string()));
        assert_eq!(*seen.lock().unwrap(), (0..10).collect::<Vec<_>>());
        assert!(*finished.lock().unwrap());
    }

    #[test]
    fn dropping_the_pipeline_finishes_the_sink() {
        let (s, seen, finished) = sink(u64::MAX);
        let mut p = Pipeline::spawn(s, 256).unwrap();
        p.send(|r| *r = 7).unwrap();
        drop(p);
        assert_eq!(*seen.lock().unwrap(), vec![7]);
        assert!(*finished.lock().unwrap());
    }
}
