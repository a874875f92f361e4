//! The agent process's library: [`host::AgentHost`] runs formation controllers on their iceoryx2
//! services, and [`status::HostStatus`] is what the process leaves for the orchestrator.

pub mod host;
pub mod status;
