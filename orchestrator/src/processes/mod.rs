//! The processes of a run and what watches them: launching the binaries, supervising them
//! (restarts, hang detection, rejoin timing), fault injection, the platform-floor probe, the
//! remote link and cyclictest.

pub(crate) mod blocked;
pub mod budget;
pub mod chaos;
pub mod cyclictest;
pub(crate) mod floor;
pub(crate) mod launch;
pub(crate) mod progress;
pub mod remote;
pub(crate) mod starvation;
pub mod supervise;
