//! The multi-process runtime as a user runs it: `scripts/launch.sh` spawning world-sim and
//! one agent process per robot, one module per feature. Tests run one at a time (they
//! share the machine's two cores), every wait has a timeout, and processes are found by
//! the PIDs the launcher prints, never by name. The harness is the crate's library.

mod cleanup;
mod faults;
mod handshake;
mod lockstep;
mod realtime;
