//! `cv7-emulator`: run an emulated 3DM-CV7 on a pty until killed. See `--help`.

use std::io::Write;
use std::sync::Mutex;
use std::sync::atomic::AtomicBool;

/// A MicroStrain 3DM-CV7 (MIP) on a pseudo-terminal: prints the slave path on stdout and runs
/// until killed.
#[derive(clap::Parser, Debug)]
#[command(name = "cv7-emulator", version, args_override_self = true)]
struct Args {
    /// Base rate of data set 0x82, Hz.
    #[arg(long, value_name = "HZ", default_value_t = cv7_emulator::DEFAULT_BASE_RATE_HZ,
          value_parser = clap::value_parser!(u16).range(1..), allow_negative_numbers = true)]
    base_rate: u16,
    /// Also create a symlink PATH -> slave device.
    #[arg(long, value_name = "PATH")]
    link: Option<String>,
    /// Fault PRNG seed.
    #[arg(
        long,
        value_name = "N",
        default_value_t = 1,
        allow_negative_numbers = true
    )]
    seed: u64,
    /// Fault: never stream data (commands still answered).
    #[arg(long, help_heading = "Faults")]
    stall: bool,
    /// Fault: drop data packets with probability P (0..=1).
    #[arg(long, value_name = "P", default_value_t = 0.0, value_parser = probability, help_heading = "Faults", allow_negative_numbers = true)]
    drop: f64,
    /// Fault: corrupt data-packet checksums with probability P (0..=1).
    #[arg(long, value_name = "P", default_value_t = 0.0, value_parser = probability, help_heading = "Faults", allow_negative_numbers = true)]
    corrupt: f64,
    /// Fault: garbage bytes before data packets with probability P (0..=1).
    #[arg(long, value_name = "P", default_value_t = 0.0, value_parser = probability, help_heading = "Faults", allow_negative_numbers = true)]
    garbage: f64,
    /// Fault: NACK a Message Format command naming field D (hex, e.g. 0xD5); repeatable.
    #[arg(long, value_name = "D", value_parser = hex_byte, help_heading = "Faults")]
    nack_field: Vec<u8>,
    /// Fault: answer no command.
    #[arg(long, help_heading = "Faults")]
    silent: bool,
}

fn probability(v: &str) -> Result<f64, String> {
    v.parse()
        .ok()
        .filter(|p: &f64| (0.0..=1.0).contains(p))
        .ok_or_else(|| "expected a probability in 0..=1".into())
}

fn hex_byte(v: &str) -> Result<u8, String> {
    u8::from_str_radix(v.trim_start_matches("0x"), 16)
        .map_err(|_| format!("'{v}' is not a hex byte"))
}

fn fail(msg: &str) -> ! {
    eprintln!("cv7-emulator: {msg}");
    std::process::exit(2)
}

fn main() {
    let a: Args = clap::Parser::parse();
    let mut model = cv7_emulator::Cv7Model::new(a.seed);
    model.base_rate_hz = a.base_rate;
    model.faults.stall = a.stall;
    model.faults.silent = a.silent;
    model.faults.drop_probability = a.drop;
    model.faults.corrupt_probability = a.corrupt;
    model.faults.garbage_probability = a.garbage;
    model.faults.nack_fields = a.nack_field;
    let link = a.link;
    let pty = cv7_emulator::pty::Pty::open()
        .unwrap_or_else(|e| fail(&format!("cannot open a pseudo-terminal: {e}")));
    if let Some(l) = &link {
        let _ = std::fs::remove_file(l);
        if let Err(e) = std::os::unix::fs::symlink(&pty.path, l) {
            fail(&format!("cannot create symlink {l}: {e}"));
        }
    }
    // The path is the one line on stdout; a closed stdout must not kill the device.
    let _ = writeln!(std::io::stdout(), "{}", pty.path.display());
    eprintln!(
        "cv7-emulator: on {} (faults: {:?})",
        pty.path.display(),
        model.faults
    );
    let model = Mutex::new(model);
    let stop = AtomicBool::new(false);
    cv7_emulator::run(&pty, &model, &stop);
}
