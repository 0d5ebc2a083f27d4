//! Progress bars on stderr (indicatif), fed by the library's observers. Hidden when
//! stderr is not a terminal, so logs and tests see only the final lines.

use std::io::IsTerminal;

use idrppo::observer::{Observer, Progress, ProgressLines, Stage};
use indicatif::{ProgressBar, ProgressStyle};

/// One bar over the windows (fits) of a fill or the stages of a transfer.
pub struct Bar {
    bar: ProgressBar,
    lines: Option<ProgressLines<std::io::Stderr>>,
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
        let lines = (!std::io::stderr().is_terminal())
            .then(|| ProgressLines::new(std::io::stderr()).every(10));
        Bar { bar, lines }
    }

    /// What a fit reports: a finished window moves the bar, the fits inside it show
    /// their stage and iteration.
    pub fn observe(&mut self, p: &Progress) {
        if let Some(lines) = &mut self.lines {
            lines.observe(p);
            return;
        }
        match p.stage {
            Stage::Window { index, of } => {
                self.bar.set_length(of as u64);
                self.bar.set_position(index as u64 + 1);
            }
            Stage::Pairing => self.bar.set_message(format!(
                "fitting {} cycle pairs ({} frames)",
                p.iteration, p.max_iterations
            )),
            stage => self.bar.set_message(format!(
                "{stage:?} {}/{} objective {:.1}",
                p.iteration + 1,
                p.max_iterations,
                p.objective
            )),
        }
    }

    /// Done: clear the bar.
    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }
}
