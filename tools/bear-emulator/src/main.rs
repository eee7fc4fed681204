//! `bear-emulator`: run an emulated BEAR chain on a pty until killed. See `--help`.

use std::io::Write;
use std::sync::Mutex;
use std::sync::atomic::AtomicBool;

fn main() {
    let args: bear_emulator::cli::Args = clap::Parser::parse();
    // Each value parsed on its own but the set inconsistent: a usage error too (exit 2).
    let opts = args.options().unwrap_or_else(|e| {
        <bear_emulator::cli::Args as clap::CommandFactory>::command()
            .error(clap::error::ErrorKind::ArgumentConflict, e)
            .exit()
    });
    let pty = match bear_emulator::pty::Pty::open() {
        Ok(p) => p,
        Err(e) => {
            eprintln!("bear-emulator: cannot open a pseudo-terminal: {e}");
            std::process::exit(1);
        }
    };
    if let Some(link) = &opts.link {
        let _ = std::fs::remove_file(link);
        if let Err(e) = std::os::unix::fs::symlink(&pty.path, link) {
            eprintln!("bear-emulator: cannot create symlink {link}: {e}");
            std::process::exit(1);
        }
    }
    let ids: Vec<String> = opts.devices.iter().map(|d| format!("{}", d.id)).collect();
    // The path is the one line on stdout; a closed stdout must not kill the device.
    let _ = writeln!(std::io::stdout(), "{}", pty.path.display());
    eprintln!(
        "bear-emulator: devices [{}] on {} (faults: {:?})",
        ids.join(","),
        pty.path.display(),
        opts.faults
    );
    let mut model = bear_emulator::ChainModel::new(opts.devices, opts.seed);
    model.faults = opts.faults;
    let model = Mutex::new(model);
    let stop = AtomicBool::new(false);
    bear_emulator::run(&pty, &model, &stop);
}
