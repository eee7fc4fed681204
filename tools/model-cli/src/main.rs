//! `artemis-model`: the model inspection tool. Prints JSON for scripts.
//!
//! ```text
//! artemis-model info
//! artemis-model dynamics --q Q [--v V] [--a A]
//! artemis-model bench
//! ```
//! Common options: `--urdf PATH`, `--actuators PATH` (default: the repository's `models/`).

mod cli;

use std::process::ExitCode;

fn main() -> ExitCode {
    let args: cli::Cli = clap::Parser::parse();
    match cli::run(&args) {
        Ok(json) => {
            println!("{json}");
            ExitCode::SUCCESS
        }
        Err(e) => {
            // A vector of the wrong length (only known once the model is loaded), or a model
            // that does not load: 2, as before the command line moved to clap.
            eprintln!("artemis-model: {e}");
            ExitCode::from(2)
        }
    }
}
