//! What a run and a local sweep take from the terminal: the flag that stops them gracefully
//! (set by SIGINT, SIGTERM and SIGHUP, or by [`interrupt`]) and the progress display.
//!
//! With the `cli` feature (on by default) the signals are caught (ctrlc) and a terminal on
//! stderr shows a progress bar (indicatif). Without it, nothing is installed or drawn: a
//! library user stops a run with [`interrupt`], and the plain progress lines of
//! `CHAINDYN_PROGRESS_LINES=1` are still printed. This is the only file that names ctrlc or
//! indicatif.

use std::sync::atomic::{AtomicBool, Ordering};

/// Set to stop the run or the local sweep in progress; cleared when `chaindyn simulate` or a
/// local sweep starts.
pub(crate) static INTERRUPTED: AtomicBool = AtomicBool::new(false);

/// Stop the run or the local sweep in progress gracefully, as SIGINT does: a run ends as
/// interrupted with its log finished, a sweep keeps the rows finished. (With the `cli`
/// feature the signal handler does this.)
pub fn interrupt() {
    INTERRUPTED.store(true, Ordering::SeqCst);
}

/// Set `CHAINDYN_PROGRESS_LINES=1` for plain `t = … s` progress lines on stderr when it is
/// not a terminal (scripts and tests that watch a run).
pub(crate) fn progress_lines() -> bool {
    std::env::var_os("CHAINDYN_PROGRESS_LINES").is_some_and(|v| v == "1")
}

pub(crate) use display::{install_interrupt_handler, Bar};

#[cfg(feature = "cli")]
mod display {
    use super::INTERRUPTED;
    use std::io::IsTerminal;
    use std::sync::atomic::{AtomicBool, Ordering};

    /// SIGINT, SIGTERM and SIGHUP (ctrlc's `termination` feature) all stop a run gracefully: the
    /// log is finished and renamed, exit 130.
    pub(crate) fn install_interrupt_handler() {
        static INSTALLED: AtomicBool = AtomicBool::new(false);
        if !INSTALLED.swap(true, Ordering::SeqCst) {
            // Failing to install (another handler owns the signals) only loses the graceful stop.
            let _ = ctrlc::set_handler(|| INTERRUPTED.store(true, Ordering::SeqCst));
        }
    }

    /// A progress bar on the terminal.
    pub(crate) struct Bar(indicatif::ProgressBar);

    impl Bar {
        /// Progress of a run on a terminal: simulated time, steps per second, ETA.
        pub(crate) fn run(steps: usize, quiet: bool) -> Option<Bar> {
            if quiet || !std::io::stderr().is_terminal() {
                return None;
            }
            let bar = indicatif::ProgressBar::new(steps as u64);
            let style = indicatif::ProgressStyle::with_template("{spinner} t = {msg} [{bar:30}] {rate}, ETA {eta}")
                .map(|s| s.with_key("rate", |state: &indicatif::ProgressState, w: &mut dyn std::fmt::Write| {
                    let _ = w.write_str(&rate_text(state.per_sec()));
                }))
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar());
            bar.set_style(style);
            Some(Bar(bar))
        }

        /// Progress of a sweep of `total` variants, `done` of them found done, on a terminal.
        pub(crate) fn sweep(total: usize, done: usize, quiet: bool) -> Option<Bar> {
            if quiet || !std::io::stderr().is_terminal() {
                return None;
            }
            let bar = indicatif::ProgressBar::new(total as u64);
            let style = indicatif::ProgressStyle::with_template("{spinner} [{bar:30}] {pos}/{len} runs, {msg}, {elapsed} elapsed, ETA {eta}").unwrap_or_else(|_| indicatif::ProgressStyle::default_bar());
            bar.set_style(style);
            bar.set_position(done as u64);
            bar.reset_eta();
            bar.set_message("0 not ok");
            Some(Bar(bar))
        }

        /// Move the bar to `position`, with the message `message`.
        pub(crate) fn show(&self, position: u64, message: String) {
            self.0.set_position(position);
            self.0.set_message(message);
        }

        /// Take the bar off the terminal.
        pub(crate) fn finish(&self) {
            self.0.finish_and_clear();
        }
    }

    /// A step rate as the progress line shows it: whole steps per second with thousands separators
    /// (`63,847 steps/s`).
    fn rate_text(per_sec: f64) -> String {
        if !per_sec.is_finite() || per_sec < 0.0 {
            return "— steps/s".to_string();
        }
        let digits = format!("{:.0}", per_sec);
        let mut out = String::with_capacity(digits.len() + digits.len() / 3 + 8);
        for (i, c) in digits.chars().enumerate() {
            if i > 0 && (digits.len() - i) % 3 == 0 {
                out.push(',');
            }
            out.push(c);
        }
        out.push_str(" steps/s");
        out
    }

    #[cfg(test)]
    mod tests {
        use super::rate_text;

        #[test]
        fn the_progress_rate_has_one_unit() {
            assert_eq!(rate_text(63847.2739), "63,847 steps/s");
            assert_eq!(rate_text(999.6), "1,000 steps/s");
            assert_eq!(rate_text(12.0), "12 steps/s");
            assert_eq!(rate_text(1234567.0), "1,234,567 steps/s");
            assert_eq!(rate_text(0.0), "0 steps/s");
            assert_eq!(rate_text(f64::NAN), "— steps/s");
        }
    }
}

/// Without the `cli` feature: no signal handler, and no bar (the type has no value).
#[cfg(not(feature = "cli"))]
mod display {
    /// No handler without the `cli` feature: a library user stops a run with
    /// [`interrupt`](super::interrupt).
    pub(crate) fn install_interrupt_handler() {}

    /// No progress bar without the `cli` feature.
    pub(crate) enum Bar {}

    impl Bar {
        pub(crate) fn run(_steps: usize, _quiet: bool) -> Option<Bar> {
            None
        }
        pub(crate) fn sweep(_total: usize, _done: usize, _quiet: bool) -> Option<Bar> {
            None
        }
        pub(crate) fn show(&self, _position: u64, _message: String) {
            match *self {}
        }
        pub(crate) fn finish(&self) {
            match *self {}
        }
    }
}
