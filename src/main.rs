use clap::Parser;

fn main() -> std::process::ExitCode {
    let cli = forcesweep::cli::Cli::parse();
    match cli.run() {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            // one line, naming the argument: the chain of contexts joined by ": "
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
