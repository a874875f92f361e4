mod cli;
mod commands;

use clap::Parser;
use cli::{Cli, Command, SimArgs};
use orchestrator::console::flush_stdout;
use orchestrator::errln;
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
        Some(Command::Replay(args)) => commands::replay::run(args),
        Some(Command::Agents(args)) => commands::agents::run(args),
        Some(Command::LinkKeys(args)) => commands::link_keys::run(args),
        Some(Command::Sweep(args)) => commands::sweep::run(args),
        Some(Command::Validate { scenario }) => commands::validate::run(scenario),
    };
    // A run's results are its files: a closed or full terminal does not fail it. `validate`'s
    // result is what it prints.
    let printed = flush_stdout();
    match result {
        Ok(_) if !printed && matches!(cli.command, Some(Command::Validate { .. })) => {
            errln!("error: cannot write the result to standard output");
            ExitCode::FAILURE
        }
        Ok(code) => code,
        Err(e) => {
            errln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
