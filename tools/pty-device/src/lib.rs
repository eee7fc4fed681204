//! A raw pseudo-terminal pair for the device emulators (BEAR chain, CV7): the emulator owns
//! the master, the driver opens the slave path like a serial port.

use std::os::fd::{AsFd, OwnedFd};
use std::path::PathBuf;
use std::time::Duration;

use nix::poll::{PollFd, PollFlags, PollTimeout, poll};
use nix::sys::termios::{SetArg, cfmakeraw, tcgetattr, tcsetattr};

/// A pseudo-terminal with raw line discipline.
pub struct Pty {
    /// Master side (the device end).
    pub master: OwnedFd,
    /// Slave side, kept open so the master never sees a hang-up between driver sessions.
    pub slave: OwnedFd,
    /// Slave device path to give to the driver.
    pub path: PathBuf,
}

impl Pty {
    /// Open a pty and put both ends in raw mode.
    pub fn open() -> nix::Result<Pty> {
        let r = nix::pty::openpty(None, None)?;
        for fd in [&r.master, &r.slave] {
            // Close-on-exec: a driver process started by the emulator's host (a test) must not
            // inherit the master, or the port never hangs up when the emulator stops, and a
            // lost device would read as silence instead of an I/O error.
            nix::fcntl::fcntl(
                fd,
                nix::fcntl::FcntlArg::F_SETFD(nix::fcntl::FdFlag::FD_CLOEXEC),
            )?;
            let mut t = tcgetattr(fd.as_fd())?;
            cfmakeraw(&mut t);
            tcsetattr(fd.as_fd(), SetArg::TCSANOW, &t)?;
        }
        let path = nix::unistd::ttyname(r.slave.as_fd())?;
        Ok(Pty {
            master: r.master,
            slave: r.slave,
            path,
        })
    }

    /// Wait up to `timeout` for input on the master; true if readable.
    pub fn wait_readable(&self, timeout: Duration) -> nix::Result<bool> {
        let ms = timeout.as_millis().min(1000) as u16;
        let mut fds = [PollFd::new(self.master.as_fd(), PollFlags::POLLIN)];
        let n = poll(&mut fds, PollTimeout::from(ms))?;
        Ok(n > 0
            && fds[0]
                .revents()
                .is_some_and(|r| r.contains(PollFlags::POLLIN)))
    }

    /// Read what is available from the master.
    pub fn read(&self, buf: &mut [u8]) -> nix::Result<usize> {
        nix::unistd::read(&self.master, buf)
    }

    /// Write all of `bytes` to the master.
    pub fn write_all(&self, mut bytes: &[u8]) -> nix::Result<()> {
        while !bytes.is_empty() {
            match nix::unistd::write(&self.master, bytes) {
                Ok(n) => bytes = &bytes[n..],
                Err(nix::errno::Errno::EINTR) | Err(nix::errno::Errno::EAGAIN) => {
                    std::thread::sleep(Duration::from_micros(50))
                }
                Err(e) => return Err(e),
            }
        }
        Ok(())
    }
}
