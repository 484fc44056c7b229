//! The `mimic` binary: parses the command line, runs it, maps the outcome to the exit code
//! (0 pass, 1 thresholds failed, 2 could not run).

mod cli;

use clap::Parser;

fn main() -> std::process::ExitCode {
    let parsed = match cli::Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let _ = e.print();
            return std::process::ExitCode::from(if e.use_stderr() { 2 } else { 0 });
        }
    };
    match cli::run(parsed) {
        Ok(cli::Outcome::Pass) => std::process::ExitCode::SUCCESS,
        Ok(cli::Outcome::ThresholdsFailed) => std::process::ExitCode::from(1),
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::from(2)
        }
    }
}
