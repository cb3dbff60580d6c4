//! What crosses between the rigidswarm processes, and how: `#[repr(C)]` zero-copy
//! message types with fixed capacities, their exact conversions from and to the
//! pipeline's types, per-run service names and iceoryx2 configuration, the QoS of every
//! service (one place, so every process opens them alike), and run cleanup.
//!
//! Topics of a run `R` (service names): `rigidswarm/R/agent/<i>/sense`,
//! `…/agents/state` (one service that every agent publishes to and reads from, by
//! sender id), `…/agent/<i>/cmd`, `…/agent/<i>/wake` (event: world-sim → agent),
//! `rigidswarm/R/world/wake` (event: agents → world-sim) and `rigidswarm/R/world/truth`
//! (recorders only; agents never open it).

mod agent_loop;
mod messages;
mod ports;
mod role;
mod run;
mod world_side;
mod world_team;

pub use agent_loop::{AgentExit, AgentRun, serve};
pub use messages::*;
pub use ports::{AgentLinkPorts, AgentPorts, WorldPorts};
pub use role::{BRIDGE_IN_SUFFIX, NodeRole};
pub use run::*;
pub use world_side::{AgentLink, refusal};
pub use world_team::{RestartScript, WorldTeam};
