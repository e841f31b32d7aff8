//! The `quadid` binary: parses the command line and runs it; see `quadid --help`.

use clap::Parser;

/// mimalloc serves the binary's Rust allocations: with its per-thread free lists a request's
/// many small allocations (headers, JSON, a fit's vectors) cost less than with glibc's malloc,
/// whose arenas the runtime's threads share (README: Benchmarks). SQLite's own allocations stay
/// with glibc.
#[cfg(feature = "mimalloc")]
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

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

/// mimalloc's options, set before its first allocation (a static constructor that runs before
/// mimalloc's own and before Rust's `main`), by the command: `serve` or any other.
///
/// The service: mimalloc's defaults on Linux commit each arena eagerly and return freed pages
/// to the system a second after they are freed; under a service's steady load that keeps the
/// peak resident (a 150 s soak: 144 to 231 MiB, against 53 to 83 MiB with glibc's malloc).
/// Committed on demand it stays near glibc's (README: Hardening). Freed pages are returned
/// 10 ms after they are freed, not at once: a fit frees and allocates again within that time,
/// and purged at once each such page cost an `madvise`, a TLB shootdown on every core and a
/// page fault (with `wrk` on `best` fits, alternating: 213 and 210 requests a second at once,
/// 373 and 333 after 10 ms; in a 150 s soak 12 % more requests for 8 to 16 MiB more resident).
///
/// Any other command ends within seconds: its arenas are committed eagerly (the default) and
/// the pages it frees are kept for its next allocations rather than returned and faulted in
/// again (`fit height` over 201 small files: 106 → 87 ms of CPU, most of it page faults and
/// `madvise` calls; README: Benchmarks).
///
/// A `MIMALLOC_*` variable in the environment still overrides either.
#[cfg(all(feature = "mimalloc", target_os = "linux"))]
mod allocator_options {
    use std::ffi::{c_char, c_int};

    /// `mi_option_arena_eager_commit` and `mi_option_purge_delay` in mimalloc's `mi_option_e`
    /// (include/mimalloc.h), which the Rust bindings do not name.
    const ARENA_EAGER_COMMIT: libmimalloc_sys::mi_option_t = 4;
    const PURGE_DELAY: libmimalloc_sys::mi_option_t = 15;

    #[used]
    #[link_section = ".init_array.00101"]
    static SET: extern "C" fn(c_int, *const *const c_char) = set;

    /// glibc calls the functions of `.init_array` with the program's argc and argv (as Rust's
    /// own runtime relies on to read its arguments on Linux).
    extern "C" fn set(argc: c_int, argv: *const *const c_char) {
        // SAFETY: argv holds argc valid C strings; strcmp reads them without allocating.
        let service = argc > 1
            && !argv.is_null()
            && unsafe { libc::strcmp(*argv.add(1), c"serve".as_ptr()) } == 0;
        let options: &[(_, _, _)] = if service {
            &[
                (ARENA_EAGER_COMMIT, c"MIMALLOC_ARENA_EAGER_COMMIT", 0),
                (PURGE_DELAY, c"MIMALLOC_PURGE_DELAY", 10),
            ]
        } else {
            &[(PURGE_DELAY, c"MIMALLOC_PURGE_DELAY", -1)]
        };
        for &(option, var, value) in options {
            // SAFETY: getenv reads the environment without allocating (no allocation may
            // happen here, before the allocator is set up); mi_option_set only stores the value.
            unsafe {
                if libc::getenv(var.as_ptr()).is_null() {
                    libmimalloc_sys::mi_option_set(option, value);
                }
            }
        }
    }
}
