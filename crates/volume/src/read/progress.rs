//! The progress bar of a long read, shown only when it is worth seeing.

use super::ReadOptions;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::IsTerminal;
use std::path::Path;
use std::time::{Duration, Instant};

/// A progress bar that stays hidden unless the read is still going after a
/// second and stderr is a terminal.
pub(crate) struct Progress {
    bar: ProgressBar,
    start: Instant,
    armed: bool,
}

impl Progress {
    /// A hidden bar for `total` bytes of `path`; `opts.progress` says
    /// whether it may ever show.
    pub(crate) fn new(total: u64, path: &Path, opts: &ReadOptions) -> Progress {
        let bar = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::hidden());
        if let Ok(style) =
            ProgressStyle::with_template("{msg} [{bar:40}] {bytes}/{total_bytes} {eta}")
        {
            bar.set_style(style.progress_chars("=> "));
        }
        let name = path.file_name().unwrap_or(path.as_os_str());
        bar.set_message(format!("reading {}", name.to_string_lossy()));
        Progress {
            bar,
            start: Instant::now(),
            armed: opts.progress,
        }
    }

    /// Counts `n` more bytes; past the first second, shows the bar (once).
    pub(crate) fn inc(&mut self, n: u64) {
        self.bar.inc(n);
        if self.armed && self.start.elapsed() > Duration::from_secs(1) {
            self.armed = false;
            if std::io::stderr().is_terminal() {
                self.bar.set_draw_target(ProgressDrawTarget::stderr());
            }
        }
    }
}

impl Drop for Progress {
    fn drop(&mut self) {
        self.bar.finish_and_clear();
    }
}
