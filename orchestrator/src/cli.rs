//! Command-line types. `main.rs` dispatches; each subcommand lives in its own module.

use clap::{Parser, Subcommand};
use std::path::PathBuf;

#[derive(Parser, Debug)]
#[command(
    name = "orchestrator",
    version,
    about = "Rigidity-aware bearing formation tracking (reach-CBF QP): validate scenarios and run swarms.",
    long_about = "Rigidity-aware bearing formation tracking (reach-CBF QP): validate scenarios and run swarms.\n\
                  Without a subcommand, simulates the paper's case (iii) (embedded) into out/paper-case-iii."
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Option<Command>,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Run the whole swarm in one process and write report.json, timeseries.csv and plots.
    Sim(SimArgs),
    /// Check a scenario against every rule and print its reference assignment.
    Validate {
        /// Scenario TOML file.
        scenario: PathBuf,
    },
}

#[derive(clap::Args, Debug, Default)]
pub struct SimArgs {
    /// Scenario TOML file; default: the paper's case (iii), embedded.
    pub scenario: Option<PathBuf>,
    /// Output folder; default: out/<scenario name>.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Skip trajectories.png and errors.png.
    #[arg(long)]
    pub no_plots: bool,
    /// No progress or summary on the terminal.
    #[arg(long, short)]
    pub quiet: bool,
}
