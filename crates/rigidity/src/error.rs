use thiserror::Error;

/// Why a framework or a parameter set was refused. Every message names the offending
/// item so that a user can find it in their input.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum RigidityError {
    #[error("a 3-D framework needs at least 3 agents for lambda7 to exist, got {n}")]
    TooFewAgents { n: usize },
    #[error("position of agent {agent} has a non-finite {axis} coordinate ({value})")]
    NonFinitePosition {
        agent: usize,
        axis: char,
        value: f64,
    },
    #[error("edge {edge} ({i}, {j}): agent index {index} is out of range for {n} agents")]
    EdgeOutOfRange {
        edge: usize,
        i: usize,
        j: usize,
        index: usize,
        n: usize,
    },
    #[error("edge {edge} ({agent}, {agent}) is a self-loop")]
    SelfLoop { edge: usize, agent: usize },
    #[error("edge {edge} ({i}, {j}) duplicates edge {first}")]
    DuplicateEdge {
        edge: usize,
        i: usize,
        j: usize,
        first: usize,
    },
    #[error("weight of edge {edge} is {weight}: weights must be finite and >= 0")]
    InvalidWeight { edge: usize, weight: f64 },
    #[error("{got} weights given for {expected} edges: need exactly one weight per edge")]
    WeightCount { expected: usize, got: usize },
    #[error("{key} = {value}: {reason}")]
    InvalidParameter {
        key: &'static str,
        value: f64,
        reason: &'static str,
    },
}
