//! The `spinx` binary: a thin command line over the `spinx` library (`src/cli/`).

mod cli;

fn main() -> std::process::ExitCode {
    // Rust ignores SIGPIPE, so printing into a closed pipe (`spinx match RUN | head`) would
    // panic; the default action ends the process quietly, as other command-line tools do.
    #[cfg(unix)]
    // SAFETY: called once at start-up, before any other thread exists.
    // And a file-size limit (ulimit -f) would kill it without a word (SIGXFSZ); ignored,
    // the write fails with "File too large", which is reported with the file's name, and
    // the temporary file is removed.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
        libc::signal(libc::SIGXFSZ, libc::SIG_IGN);
    }
    cli::main()
}
