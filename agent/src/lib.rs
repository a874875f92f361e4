//! The agent process's library: [`server::AgentServer`] runs formation controllers on their iceoryx2
//! services, [`status::ProcessStatus`] is what the process leaves for the orchestrator, and
//! [`process`] what every process standing for an agent process does alike.

pub mod factory;
pub mod process;
pub mod server;
pub mod status;
