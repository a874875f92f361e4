//! The agent process's library: [`host::AgentHost`] runs formation controllers on their iceoryx2
//! services, [`status::HostStatus`] is what the process leaves for the orchestrator, and
//! [`process`] what every process standing for an agent process does alike.

pub mod factory;
pub mod host;
pub mod process;
pub mod status;
