//! The OS and IPC plumbing of the swarm's processes, in one place: the run's iceoryx2 services
//! and the zero-copy payloads that carry the domain's messages, the monotonic clock every
//! process shares, stop signals, real-time setup, and the command-line flags that the `physics`
//! and `agent` processes both take. The controller and the world never depend on this crate.

pub mod clock;
pub mod files;
pub mod ipc;
pub mod payload;
pub mod process;
pub mod realtime;
pub mod signals;
pub mod usage;

pub use ipc::IpcError;
