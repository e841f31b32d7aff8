//! The `quadid` binary: parses the command line and runs it; see `quadid --help`.

use clap::Parser;

fn main() -> std::process::ExitCode {
    let cli = quadid::cli::Cli::parse();
    if !cli.command.is_service() {
        // A command's output piped into `head` ends when the reader does, as other command-line
        // tools' does, instead of a panic on the broken pipe. The service keeps ignoring
        // SIGPIPE: a client that goes away must not stop it.
        #[cfg(unix)]
        // SAFETY: setting a signal's disposition to its default before any thread starts.
        unsafe {
            libc::signal(libc::SIGPIPE, libc::SIG_DFL);
        }
    }
    match quadid::cli::run(cli) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            std::process::ExitCode::FAILURE
        }
    }
}
