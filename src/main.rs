//! `speed-advisor`: energy-optimal stop-to-stop speed profiles from the command line.
//!
//! Commands: `solve` (one trip, typical vs optimal), `study` (every case of the paper's
//! Tables II–VII), `evaluate` (the energy of any speed profile) and `export` (the
//! discretized problem as JSON for independent solvers). Errors print one line
//! `error: …` on stderr and exit with a non-zero code.

mod cli;

use clap::error::ErrorKind;
use clap::Parser;
use std::process::ExitCode;

fn main() -> ExitCode {
    let args = match cli::Cli::try_parse() {
        Ok(args) => args,
        Err(e) => match e.kind() {
            ErrorKind::DisplayHelp | ErrorKind::DisplayVersion => e.exit(),
            ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand => e.exit(),
            _ => {
                eprintln!("{}", cli::one_line(&e.render().to_string()));
                return ExitCode::from(2);
            }
        },
    };
    match cli::run(args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", cli::one_line(&format!("{e:#}")));
            ExitCode::FAILURE
        }
    }
}
