//! Agents on other hosts. A run's agent processes can be remote: each is then served by an
//! `orchestrator agents --connect <endpoint>` command on another machine, over Zenoh, while
//! the physics host runs a gateway in its place (`gateway.rs`) that physics cannot tell from a
//! local agent process. Why a bridge and not a second command source inside physics is in
//! `docs/RUNTIME.md`, "Agents on other hosts".
//!
//! - `wire`: the bytes of a batch on the link;
//! - `link`: the Zenoh sessions, the run's key expressions, the assignment a remote asks for;
//! - `credentials`: the link's certificates, made per run or by `orchestrator link-keys`;
//! - `access`: which party may touch which key, as the router enforces it;
//! - `seal`: a claim's proof on each command batch;
//! - `clock`: the remote clock's offset, estimated from round trips;
//! - `gateway`: the physics host's side of one remote agent process;
//! - `remote`: the remote host's side: claim an agent process and serve its controllers;
//! - `router`: the run's router and the claims it answers (run by the orchestrator);
//! - `proxy`: a TCP relay that delays and loses, for tests and benchmarks on one machine.

pub mod access;
pub mod clock;
pub mod credentials;
pub mod gateway;
pub mod link;
pub mod proxy;
pub mod remote;
pub mod router;
pub mod seal;
pub mod wire;
