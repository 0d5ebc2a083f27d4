//! `idrppo`: fill gaps in motion-capture files and turn walking into running, from the
//! command line. Every behaviour here is a library function of the `idrppo` crate; this
//! program parses arguments, reads and writes files, and shows progress on stderr.
//!
//! Exit status: 0 on success, 1 on a user error (a bad file, a bad range, a gap at the
//! edge of the take), 2 on a usage error (clap's own).

mod args;
mod commands;
mod evaluate;
mod files;
mod fill;
mod progress;
mod transfer;

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    let cli = args::Cli::parse();
    match commands::run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("idrppo: error: {e}");
            ExitCode::from(1)
        }
    }
}
