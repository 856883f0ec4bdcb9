//! stdout and stderr. Everything the CLI prints goes through here, never through
//! `print!` or `eprint!`, which panic when the stream cannot be written.
//!
//! - A reader that went away (EPIPE on either stream: `qcar frf m.qcar | head -1`, or
//!   `2>&1 | head -1`) ends the process as SIGPIPE does for any Unix tool: quietly, with
//!   status 141 in a shell.
//! - Any other error on stdout (a full disk, `/dev/full`) fails the command: `error:
//!   cannot write to stdout: REASON` on stderr, exit 2.
//! - Any other error on stderr is ignored: the messages are lost, the exit status still
//!   says how the command ended.
//!
//! Architecture invariant: the only module that writes to stdout or stderr (apart from
//! clap's help and usage errors, and indicatif's progress bar on a terminal).

use crate::Failure;
use std::io::{ErrorKind, Write};

/// Writes `text` to stdout, flushed.
pub fn out(text: &str) -> Result<(), Failure> {
    let mut stdout = std::io::stdout().lock();
    match stdout
        .write_all(text.as_bytes())
        .and_then(|()| stdout.flush())
    {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == ErrorKind::BrokenPipe => reader_gone(),
        Err(e) => Err(Failure::Usage(format!("cannot write to stdout: {e}"))),
    }
}

/// Streams to stdout through a buffer: `fill` writes, and the errors are those of
/// [`out`].
pub fn out_stream(fill: impl FnOnce(&mut dyn Write) -> std::io::Result<()>) -> Result<(), Failure> {
    let stdout = std::io::stdout().lock();
    let mut w = std::io::BufWriter::with_capacity(1 << 16, stdout);
    match fill(&mut w).and_then(|()| w.flush()) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == ErrorKind::BrokenPipe => reader_gone(),
        Err(e) => Err(Failure::Usage(format!("cannot write to stdout: {e}"))),
    }
}

/// Writes `text` to stderr (see the module docs for what an error does).
pub fn err(text: &str) {
    let mut stderr = std::io::stderr().lock();
    if let Err(e) = stderr
        .write_all(text.as_bytes())
        .and_then(|()| stderr.flush())
        && e.kind() == ErrorKind::BrokenPipe
    {
        reader_gone()
    }
}

/// One `warning: MESSAGE` line on stderr.
pub fn warn(message: &str) {
    err(&format!("warning: {message}\n"));
}

/// Ends the process as the default action of SIGPIPE would (Rust ignores the signal, so
/// the write failed with EPIPE instead of killing the process).
fn reader_gone() -> ! {
    #[cfg(unix)]
    let _ = signal_hook::low_level::emulate_default_handler(signal_hook::consts::SIGPIPE);
    // Where there is no SIGPIPE (or it could not be raised): the status a shell shows.
    std::process::exit(128 + 13)
}
