//! The `itire` command line: parses arguments, calls the library, maps errors
//! to exit codes (2 bad input, 3 simulation blow-up, 1 failed gate).

use clap::{Parser, Subcommand};
use itire::Error;

#[derive(Debug, Parser)]
#[command(name = "itire", version, about = "Co-simulation testbed for strain-based intelligent tires")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Evaluate one Magic Formula operating point of a .tir file.
    Tire(itire::tire::cli::TireArgs),
    /// Fuzzy engine tools (.fis / .fll).
    #[command(subcommand)]
    Fuzzy(itire::estimator::cli::FuzzyCommand),
}

fn main() {
    let cli = Cli::parse();
    let result = match &cli.command {
        Command::Tire(args) => itire::tire::cli::run(args),
        Command::Fuzzy(cmd) => itire::estimator::cli::run(cmd),
    };
    if let Err(e) = result {
        report(&e);
        std::process::exit(e.exit_code());
    }
}

fn report(e: &Error) {
    eprintln!("error: {e}");
}
