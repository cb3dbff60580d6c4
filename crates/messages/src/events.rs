//! What happens during a run, typed: written to `events.csv` as `t_s, event, subject,
//! detail` and read back from it without parsing prose.

use std::fmt;

/// Why a sensed link was lost (Definition III.1's gate).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum LinkLoss {
    /// The partners drifted out of the sensing range D.
    Range,
    /// An obstacle came within ℓ_min of the segment between them (line of sight).
    Occlusion,
}

impl LinkLoss {
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Range => "range",
            Self::Occlusion => "occlusion",
        }
    }

    pub fn parse(text: &str) -> Option<Self> {
        match text {
            "range" => Some(Self::Range),
            "occlusion" => Some(Self::Occlusion),
            _ => None,
        }
    }
}

/// One kind of event, with the robots it is about.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EventKind {
    EdgeLost {
        u: usize,
        v: usize,
        cause: LinkLoss,
    },
    EdgeGained {
        u: usize,
        v: usize,
    },
    /// Two robots, or a robot and an obstacle, the floor or the bounds, first in contact.
    Collision,
    /// An agent process died (multi-process runs); its robot hovers from then on.
    AgentDied {
        agent: usize,
    },
    /// A new process of a dead agent joined the run; its robot follows it again.
    AgentRejoined {
        agent: usize,
    },
    /// The number of robots an agent counts alive (its membership) changed; the detail
    /// says how many and which.
    TeamCount {
        agent: usize,
    },
    /// An agent concluded that the team cannot restore rigidity (its λ̂7 stayed at or
    /// below λmin for `controller.recovery_timeout`) and holds position.
    HoldingPosition {
        agent: usize,
    },
    /// The holding agent moves again: its λ̂7 is above λmin, or the team changed.
    HoldReleased {
        agent: usize,
    },
    OperatorOn {
        agent: usize,
    },
    OperatorOff {
        agent: usize,
    },
    /// An agent alive but silent (stalled, overloaded) for a bounded number of ticks:
    /// world-sim holds its robot at hover until its commands come back (realtime runs).
    CommandsStalled {
        agent: usize,
    },
    /// The stalled agent's commands are back; its robot follows them again.
    CommandsResumed {
        agent: usize,
    },
    /// A scripted fault (`faults[index]`) began or ended; the detail describes it.
    FaultOn {
        index: usize,
    },
    FaultOff {
        index: usize,
    },
}

impl EventKind {
    /// The `event` column.
    pub fn name(&self) -> &'static str {
        match self {
            Self::EdgeLost { .. } => "edge lost",
            Self::EdgeGained { .. } => "edge gained",
            Self::Collision => "collision",
            Self::AgentDied { .. } => "agent died",
            Self::AgentRejoined { .. } => "agent rejoined",
            Self::TeamCount { .. } => "team count",
            Self::HoldingPosition { .. } => "holding position",
            Self::HoldReleased { .. } => "hold released",
            Self::OperatorOn { .. } => "operator input on",
            Self::OperatorOff { .. } => "operator input off",
            Self::CommandsStalled { .. } => "commands stalled",
            Self::CommandsResumed { .. } => "commands resumed",
            Self::FaultOn { .. } => "fault on",
            Self::FaultOff { .. } => "fault off",
        }
    }

    /// The `subject` column: `u-v` for an edge, the agent id for an agent, empty for a
    /// collision (its detail names what touched).
    pub fn subject(&self) -> String {
        match *self {
            Self::EdgeLost { u, v, .. } | Self::EdgeGained { u, v } => format!("{u}-{v}"),
            Self::AgentDied { agent }
            | Self::AgentRejoined { agent }
            | Self::TeamCount { agent }
            | Self::HoldingPosition { agent }
            | Self::HoldReleased { agent }
            | Self::OperatorOn { agent }
            | Self::OperatorOff { agent }
            | Self::CommandsStalled { agent }
            | Self::CommandsResumed { agent } => agent.to_string(),
            Self::FaultOn { index } | Self::FaultOff { index } => index.to_string(),
            Self::Collision => String::new(),
        }
    }

    /// Reads the `event`, `subject` and `detail` columns back.
    pub fn parse(name: &str, subject: &str, detail: &str) -> Option<Self> {
        let pair = || {
            let (u, v) = subject.split_once('-')?;
            Some((u.parse().ok()?, v.parse().ok()?))
        };
        let agent = || subject.parse().ok();
        Some(match name {
            "edge lost" => {
                let (u, v) = pair()?;
                Self::EdgeLost {
                    u,
                    v,
                    cause: LinkLoss::parse(detail)?,
                }
            }
            "edge gained" => {
                let (u, v) = pair()?;
                Self::EdgeGained { u, v }
            }
            "collision" => Self::Collision,
            "agent died" => Self::AgentDied { agent: agent()? },
            "agent rejoined" => Self::AgentRejoined { agent: agent()? },
            "team count" => Self::TeamCount { agent: agent()? },
            "holding position" => Self::HoldingPosition { agent: agent()? },
            "hold released" => Self::HoldReleased { agent: agent()? },
            "operator input on" => Self::OperatorOn { agent: agent()? },
            "operator input off" => Self::OperatorOff { agent: agent()? },
            "commands stalled" => Self::CommandsStalled { agent: agent()? },
            "commands resumed" => Self::CommandsResumed { agent: agent()? },
            "fault on" => Self::FaultOn { index: agent()? },
            "fault off" => Self::FaultOff { index: agent()? },
            _ => return None,
        })
    }
}

/// Something that happened at a simulated time.
#[derive(Debug, Clone, PartialEq)]
pub struct Event {
    pub time: f64,
    pub kind: EventKind,
    /// Free text for a person: the loss cause, what collided, how an agent died.
    pub detail: String,
}

impl fmt::Display for Event {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "t = {:.3} s: {} {} {}",
            self.time,
            self.kind.name(),
            self.kind.subject(),
            self.detail
        )
    }
}
