mod cli;
mod commands;

use clap::Parser;
use cli::{Cli, Command, SimArgs};
use std::process::ExitCode;

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match &cli.command {
        None => commands::sim::run(&SimArgs::default()),
        Some(Command::Sim(args)) => commands::sim::run(args),
        Some(Command::Run(args)) => commands::run::run(args),
        Some(Command::Bench(args)) => commands::bench::run(args),
        Some(Command::Soak(args)) => commands::soak::run(args),
        Some(Command::Generate(args)) => commands::generate::run(args),
        Some(Command::Validate { scenario }) => commands::validate::run(scenario),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
