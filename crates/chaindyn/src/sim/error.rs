//! What both simulators refuse before a run starts: its length and the size of its record.

use crate::num::Num;

/// The most a simulation's in-memory record may take (8 GiB). A run whose record would grow
/// past it is refused before it starts, with a [`RunLengthError::RecordTooLarge`]; record
/// every k-th step (`record_every`) or run in shorter pieces and keep what is needed.
pub const MAX_RECORD_BYTES: usize = 8 << 30;

/// The most steps one run may take (10¹², days of computing at a few µs per step).
pub const MAX_RUN_STEPS: u64 = 1_000_000_000_000;

/// A run that is refused before it starts, because of its length.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum RunLengthError {
    /// The duration is negative or not finite.
    #[error("duration: expected a finite value ≥ 0, got {}", Num(*.duration))]
    Duration {
        /// The duration given (s).
        duration: f64,
    },
    /// The run would take more than the maximum number of steps.
    #[error("duration {} s at dt = {} s is {steps:.3e} steps, more than the maximum of {max} steps per run", Num(*.duration), Num(*.dt))]
    TooManySteps {
        /// The duration (s).
        duration: f64,
        /// The time step (s).
        dt: f64,
        /// `duration / dt`, rounded.
        steps: f64,
        /// [`MAX_RUN_STEPS`].
        max: u64,
    },
    /// The record would exceed [`MAX_RECORD_BYTES`].
    #[error("the record would hold {rows} rows of {row_bytes} bytes ({bytes} bytes in all), more than the maximum of {max} bytes: record every k-th step (record_every) or run in shorter pieces")]
    RecordTooLarge {
        /// Rows the record would hold.
        rows: u128,
        /// Bytes per row.
        row_bytes: usize,
        /// `rows × row_bytes`.
        bytes: u128,
        /// [`MAX_RECORD_BYTES`].
        max: usize,
    },
    /// The record could not be allocated.
    #[error("cannot allocate the record of {rows} rows ({bytes} bytes): out of memory")]
    OutOfMemory {
        /// Rows asked for.
        rows: usize,
        /// Bytes asked for.
        bytes: usize,
    },
}

impl RunLengthError {
    /// The number of steps of a run of `duration` seconds at time step `dt` (rounded to whole
    /// steps), or why it is refused: a non-finite or negative duration, more than
    /// [`MAX_RUN_STEPS`] steps.
    pub fn steps(duration: f64, dt: f64) -> Result<usize, RunLengthError> {
        Self::steps_within(duration, dt, MAX_RUN_STEPS)
    }

    /// The rule of a run's duration: finite and ≥ 0 ([`RunLengthError::Duration`]), which
    /// [`Self::steps`] applies first; a front end that checks a duration before it has a step
    /// (a batch of simulations of their own steps) takes it from here.
    pub fn check_duration(duration: f64) -> Result<f64, RunLengthError> {
        if duration.is_finite() && duration >= 0.0 {
            Ok(duration)
        } else {
            Err(RunLengthError::Duration { duration })
        }
    }

    /// [`Self::steps`] with a smaller bound than [`MAX_RUN_STEPS`] (a front end's own limit,
    /// such as a scenario's `max_steps`): more than `max.min(MAX_RUN_STEPS)` steps is
    /// [`RunLengthError::TooManySteps`] with that bound.
    pub fn steps_within(duration: f64, dt: f64, max: u64) -> Result<usize, RunLengthError> {
        let max = max.min(MAX_RUN_STEPS);
        Self::check_duration(duration)?;
        let steps = (duration / dt).round();
        if !steps.is_finite() || steps > max as f64 {
            return Err(RunLengthError::TooManySteps { duration, dt, steps, max });
        }
        Ok(steps as usize)
    }

    /// Check that a record of `len` rows can take `more` rows of `row_bytes` bytes within
    /// [`MAX_RECORD_BYTES`].
    pub fn check_record(len: usize, more: usize, row_bytes: usize) -> Result<(), RunLengthError> {
        let rows = len as u128 + more as u128;
        let bytes = rows * row_bytes as u128;
        if bytes > MAX_RECORD_BYTES as u128 {
            return Err(RunLengthError::RecordTooLarge { rows, row_bytes, bytes, max: MAX_RECORD_BYTES });
        }
        Ok(())
    }
}

#[cfg(test)]
mod run_length_tests {
    use super::*;

    #[test]
    fn durations_and_record_sizes_are_checked() {
        assert_eq!(RunLengthError::steps(1.0, 1e-3), Ok(1000));
        assert_eq!(RunLengthError::steps(0.0, 1e-3), Ok(0));
        for bad in [f64::NAN, f64::INFINITY, -1.0, -0.0 - 1e-300] {
            assert!(matches!(RunLengthError::steps(bad, 1e-3), Err(RunLengthError::Duration { .. })), "{bad}");
        }
        assert!(matches!(RunLengthError::steps(1e308, 1e-3), Err(RunLengthError::TooManySteps { .. })));
        assert!(matches!(RunLengthError::steps(1e10, 1e-3), Err(RunLengthError::TooManySteps { .. })));
        assert_eq!(RunLengthError::steps_within(1.0, 1e-3, 1000), Ok(1000));
        assert!(matches!(RunLengthError::steps_within(1.0, 1e-3, 999), Err(RunLengthError::TooManySteps { steps, max: 999, .. }) if steps == 1000.0));
        assert!(matches!(RunLengthError::steps_within(1e10, 1e-3, u64::MAX), Err(RunLengthError::TooManySteps { max: MAX_RUN_STEPS, .. })));
        assert!(RunLengthError::check_record(0, 1000, 1000).is_ok());
        let e = RunLengthError::check_record(10, usize::MAX, 1000).unwrap_err();
        let text = e.to_string();
        assert!(text.contains("rows") && text.contains("bytes") && text.contains("record_every"), "{text}");
    }
}
