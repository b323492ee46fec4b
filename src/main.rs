use clap::Parser;

fn main() -> std::process::ExitCode {
    let cli = match forcesweep::cli::Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => return forcesweep::cli::parse_failure(e),
    };
    match cli.run() {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            // one line, naming the argument: the chain of contexts joined by ": "
            eprintln!("error: {}", forcesweep::cli::message(&e));
            std::process::ExitCode::FAILURE
        }
    }
}
