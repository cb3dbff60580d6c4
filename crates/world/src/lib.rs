//! The simulated world: the only holder of ground truth. Robots are quadrotors tracking
//! a reference point that integrates the agent's velocity command (eq. 3); sensing is
//! computed from the real quadrotor positions.

mod broad_phase;
mod closest;
mod obstacles;
mod quadrotor;
mod world;

pub use broad_phase::PairDistances;
pub use messages::events::{Event, EventKind, LinkLoss};
pub use obstacles::ObstacleMap;
pub use quadrotor::{QuadrotorState, hover_state, rk4_step};
pub use world::{Collision, OperatorInputs, World, operator_input, operator_target, pair_index};
