//! An agent binary of your own: the runtime's agent process (services, batches, wake-ups,
//! status files, signals) around your controller factory. `orchestrator run --agent-binary
//! target/release/examples/own_agent` runs a swarm of these.

use swarm_examples::{NormLimitedControllers, EXAMPLE_LIMIT};

fn main() {
    agent::process::agent_main(&NormLimitedControllers {
        limit: EXAMPLE_LIMIT,
    });
}
