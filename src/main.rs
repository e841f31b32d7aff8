//! The `quadid` binary: parses the command line and runs it; see `quadid --help`.

use clap::Parser;

fn main() -> std::process::ExitCode {
    let cli = quadid::cli::Cli::parse();
    match quadid::cli::run(cli) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            std::process::ExitCode::FAILURE
        }
    }
}
