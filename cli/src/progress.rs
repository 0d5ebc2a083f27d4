//! Progress bars on stderr (indicatif), fed by the library's observers. Hidden when
//! stderr is not a terminal, so logs and tests see only the final lines.

use idrppo::fill::FillProgress;
use indicatif::{ProgressBar, ProgressStyle};

/// One bar over the windows (fits) of a fill or the stages of a transfer.
pub struct Bar {
    bar: ProgressBar,
}

impl Bar {
    /// A bar of `len` steps labelled `what`.
    pub fn new(len: u64, what: &str) -> Bar {
        let bar = ProgressBar::new(len);
        let style =
            ProgressStyle::with_template("{prefix} [{bar:30}] {pos}/{len} {msg} ({elapsed})")
                .unwrap_or_else(|_| ProgressStyle::default_bar())
                .progress_chars("=> ");
        bar.set_style(style);
        bar.set_prefix(what.to_string());
        Bar { bar }
    }

    /// A window's fit started or finished.
    pub fn window(&mut self, p: &FillProgress) {
        self.bar.set_length(p.of as u64);
        if p.done {
            self.bar.set_position(p.window as u64 + 1);
        } else {
            self.bar.set_message(format!("fitting frames {}..{}", p.frames.start, p.frames.end));
        }
    }

    /// Show what is running.
    pub fn message(&self, msg: String) {
        self.bar.set_message(msg);
    }

    /// One step done.
    pub fn step(&self) {
        self.bar.inc(1);
    }

    /// Done: clear the bar.
    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }
}
