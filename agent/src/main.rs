//! An agent process: runs one or more agents' controllers (`--agents-per-process`), each
//! seeing only its own local measurements from physics. Started by `orchestrator run`; runs
//! until SIGTERM/SIGINT or until its parent dies.

fn main() {
    agent::process::agent_main(&agent::factory::PaperControllers);
}
