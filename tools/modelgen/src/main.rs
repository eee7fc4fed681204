//! `modelgen`: writes the generated model files into `models/`, or with `--check` verifies
//! that the committed files match what the tables produce.

use std::path::PathBuf;
use std::process::ExitCode;

/// Writes the generated model files (URDF, MJCF, collision and actuator tables) into `models/`
/// from `models/source/artemis-tables.toml`.
#[derive(clap::Parser, Debug)]
#[command(name = "modelgen", version, args_override_self = true)]
struct Args {
    /// Write nothing; exit 1 if a committed file differs from what the tables produce.
    #[arg(long)]
    check: bool,
}

fn main() -> ExitCode {
    let Args { check } = clap::Parser::parse();
    let models = artemis_model::default_models_dir();
    let tables_path: PathBuf = models.join("source/artemis-tables.toml");
    let text = match std::fs::read_to_string(&tables_path) {
        Ok(t) => t,
        Err(e) => {
            eprintln!("modelgen: cannot read {}: {e}", tables_path.display());
            return ExitCode::FAILURE;
        }
    };
    let generated = match modelgen::generate(&text) {
        Ok(g) => g,
        Err(e) => {
            eprintln!("modelgen: {}: {e}", tables_path.display());
            return ExitCode::FAILURE;
        }
    };
    let mut stale = Vec::new();
    for (name, contents) in generated.files() {
        let path = models.join(name);
        if check {
            if std::fs::read_to_string(&path).ok().as_deref() != Some(contents) {
                stale.push(path.display().to_string());
            }
        } else if let Err(e) = std::fs::write(&path, contents) {
            eprintln!("modelgen: cannot write {}: {e}", path.display());
            return ExitCode::FAILURE;
        } else {
            println!("wrote {}", path.display());
        }
    }
    if !stale.is_empty() {
        eprintln!(
            "modelgen: out of date (run `cargo run -p modelgen`): {}",
            stale.join(", ")
        );
        return ExitCode::FAILURE;
    }
    ExitCode::SUCCESS
}
