use clap::Parser;

fn main() -> std::process::ExitCode {
    // A closed stdout (`forcesweep eval --json | head -c 10`) ends the process quietly, as it does for other Unix
    // tools, instead of panicking in println!: Rust ignores SIGPIPE by default, so restore its default action.
    #[cfg(unix)]
    // SAFETY: setting a signal's disposition to SIG_DFL before any thread starts has no preconditions.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    // SIGINT and SIGTERM remove the unfinished outputs and exit 130 / 143 (forcesweep::util::interrupt)
    if let Err(e) = forcesweep::util::interrupt::install() {
        eprintln!("warning: cannot handle SIGINT/SIGTERM: {e}");
    }
    let cli = match forcesweep::cli::Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => return forcesweep::cli::parse_failure(e),
    };
    let result = cli.run();
    forcesweep::util::interrupt::wait_if_interrupted();
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            // one line, naming the argument: the chain of contexts joined by ": "
            eprintln!("error: {}", forcesweep::cli::message(&e));
            std::process::ExitCode::FAILURE
        }
    }
}
