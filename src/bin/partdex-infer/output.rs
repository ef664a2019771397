//! What the commands print, without panicking on output errors (docs/INPUTS.md, "Output
//! errors"): `print!` panics when stdout is a closed pipe (`once … | head -c 10`) or a full
//! disk (`> /dev/full`). Here a closed pipe (`EPIPE`) ends the command quietly with exit status
//! 0, as a reader that stopped early (`head`) expects; any other write error (`ENOSPC`) is an
//! error with exit status 1.

use std::io::Write;
use std::sync::atomic::{AtomicBool, Ordering};

/// Set when a write found stdout closed: the command then ends quietly.
static PIPE_CLOSED: AtomicBool = AtomicBool::new(false);

/// Write `text` to stdout and flush it. Errors: the write's, as a message; a closed pipe is
/// recorded ([`pipe_closed`]) so that the command ends quietly instead.
pub fn print(text: &str) -> Result<(), String> {
    let mut out = std::io::stdout().lock();
    match out.write_all(text.as_bytes()).and_then(|()| out.flush()) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => {
            PIPE_CLOSED.store(true, Ordering::Relaxed);
            Err("stdout was closed".into())
        }
        Err(e) => Err(format!("cannot write the output: {e}")),
    }
}

/// [`print()`] with a newline after `text`.
pub fn println(text: &str) -> Result<(), String> {
    print(&format!("{text}\n"))
}

/// Whether a write found stdout closed (then the command's status is 0 and nothing more is
/// said).
pub fn pipe_closed() -> bool {
    PIPE_CLOSED.load(Ordering::Relaxed)
}

/// Write one line to stderr; a failing stderr is ignored (there is nowhere left to report it).
pub fn eprintln(text: &str) {
    let mut err = std::io::stderr().lock();
    let _ = writeln!(err, "{text}");
}

/// The log's writer: tracing's formatter writes each record whole, ending in one newline; every
/// control character before that newline (a newline or ESC in a request's category, a file's
/// name, a library's message) is written as an escape (`partdex::escape`), so a record cannot
/// forge another. A failing stderr is ignored.
pub struct LogLine;

impl std::io::Write for LogLine {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let text = String::from_utf8_lossy(buf); // borrowed (no copy) for UTF-8 records
        let (body, end) = match text.strip_suffix('\n') {
            Some(body) => (body, "\n"),
            None => (&*text, ""),
        };
        let escaped = partdex::escape::escaped_max(body, usize::MAX);
        let _ = write!(std::io::stderr().lock(), "{escaped}{end}");
        Ok(buf.len())
    }

    fn flush(&mut self) -> std::io::Result<()> {
        let _ = std::io::stderr().lock().flush();
        Ok(())
    }
}

/// Log to stderr, filtered by `PARTDEX_LOG` (default: info, iceoryx2's own log errors only),
/// one record per line whatever a field holds ([`LogLine`]), without colours; spans are logged
/// when they close (at debug level, which the default filter leaves out).
pub fn init_logging() {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_env("PARTDEX_LOG")
                .unwrap_or_else(|_| "info,iceoryx2_bb_loggers=error".into()),
        )
        .with_ansi(false)
        .with_writer(|| LogLine)
        .with_span_events(tracing_subscriber::fmt::format::FmtSpan::CLOSE)
        .init();
}
