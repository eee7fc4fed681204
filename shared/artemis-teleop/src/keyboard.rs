//! The terminal keyboard: single key presses without Enter (raw mode via termios), restored on
//! every way out (drop, panic, SIGINT/SIGTERM/SIGHUP). When stdin is not a terminal (a pipe or
//! a file, e.g. a scripted key sequence) its bytes are read as keys as they are, and its end
//! means quit.

use std::os::fd::AsFd;
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use nix::poll::{PollFd, PollFlags, PollTimeout, poll};
use nix::sys::signal::{SaFlags, SigAction, SigHandler, SigSet, Signal, sigaction};
use nix::sys::termios::{
    LocalFlags, SetArg, SpecialCharacterIndices, Termios, tcgetattr, tcsetattr,
};

use crate::session::{Event, Input};

static STOP: AtomicBool = AtomicBool::new(false);
/// The terminal settings to put back (also from the panic hook).
static SAVED: Mutex<Option<Termios>> = Mutex::new(None);

extern "C" fn on_signal(_: i32) {
    STOP.store(true, Ordering::SeqCst);
}

/// Makes SIGINT, SIGTERM and SIGHUP end the session normally (so the terminal is restored):
/// the input sources report [`Event::Stop`] on their next poll.
pub fn install_stop_signals() -> Result<(), String> {
    // No SA_RESTART: a blocked poll returns at once with EINTR.
    let act = SigAction::new(
        SigHandler::Handler(on_signal),
        SaFlags::empty(),
        SigSet::empty(),
    );
    for sig in [Signal::SIGINT, Signal::SIGTERM, Signal::SIGHUP] {
        // SAFETY: the handler only stores to an atomic, which is async-signal-safe.
        unsafe { sigaction(sig, &act) }.map_err(|e| format!("cannot handle {sig}: {e}"))?;
    }
    Ok(())
}

/// Whether a stop signal arrived.
pub fn stop_requested() -> bool {
    STOP.load(Ordering::SeqCst)
}

fn restore_saved() {
    let saved = SAVED.lock().map(|mut s| s.take()).unwrap_or(None);
    if let Some(t) = saved {
        let _ = tcsetattr(std::io::stdin().as_fd(), SetArg::TCSANOW, &t);
    }
}

/// Raw mode on the terminal on stdin while it lives: keys arrive one by one, unechoed. Output
/// processing and signal keys stay on (Ctrl-C still interrupts; `\n` still starts a new line).
pub struct RawTerminal(());

impl RawTerminal {
    /// Enters raw mode; `Ok(None)` when stdin is not a terminal.
    pub fn enable() -> Result<Option<RawTerminal>, String> {
        let stdin = std::io::stdin();
        if !nix::unistd::isatty(stdin.as_fd()).unwrap_or(false) {
            return Ok(None);
        }
        let saved =
            tcgetattr(stdin.as_fd()).map_err(|e| format!("cannot read the terminal mode: {e}"))?;
        let mut raw = saved.clone();
        raw.local_flags
            .remove(LocalFlags::ICANON | LocalFlags::ECHO);
        raw.control_chars[SpecialCharacterIndices::VMIN as usize] = 1;
        raw.control_chars[SpecialCharacterIndices::VTIME as usize] = 0;
        *SAVED
            .lock()
            .map_err(|_| "terminal state lock poisoned".to_string())? = Some(saved);
        let previous = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            restore_saved();
            previous(info);
        }));
        tcsetattr(stdin.as_fd(), SetArg::TCSANOW, &raw)
            .map_err(|e| format!("cannot set the terminal to raw mode: {e}"))?;
        Ok(Some(RawTerminal(())))
    }
}

impl Drop for RawTerminal {
    fn drop(&mut self) {
        restore_saved();
    }
}

/// Key presses from stdin (a raw terminal or a script).
#[derive(Debug, Default)]
pub struct Keyboard {
    eof: bool,
}

impl Keyboard {
    /// Reads stdin.
    pub fn new() -> Keyboard {
        Keyboard::default()
    }
}

impl Input for Keyboard {
    fn poll(&mut self, timeout: Duration) -> Vec<Event> {
        if stop_requested() {
            return vec![Event::Stop];
        }
        if self.eof {
            return vec![Event::End];
        }
        let stdin = std::io::stdin();
        let fd = stdin.as_fd();
        let ms = PollTimeout::try_from(timeout).unwrap_or(PollTimeout::MAX);
        let mut fds = [PollFd::new(fd, PollFlags::POLLIN)];
        match poll(&mut fds, ms) {
            Ok(0) => return vec![],
            Ok(_) => {}
            Err(nix::errno::Errno::EINTR) => {
                return if stop_requested() {
                    vec![Event::Stop]
                } else {
                    vec![]
                };
            }
            Err(e) => return vec![Event::Error(format!("cannot poll stdin: {e}"))],
        }
        let mut buf = [0u8; 64];
        match nix::unistd::read(fd, &mut buf) {
            Ok(0) => {
                self.eof = true;
                vec![Event::End]
            }
            Ok(n) => buf[..n].iter().map(|&b| Event::Key(b)).collect(),
            Err(nix::errno::Errno::EINTR | nix::errno::Errno::EAGAIN) => vec![],
            Err(e) => vec![Event::Error(format!("cannot read stdin: {e}"))],
        }
    }
}
