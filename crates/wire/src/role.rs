//! The name of every iceoryx2 node of a run, typed: which process (or tool) holds it.

use std::fmt;

/// What holds an iceoryx2 node of a run; its [`Display`](fmt::Display) is the node name.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum NodeRole {
    /// `world-sim`.
    WorldSim,
    /// `agent-<i>`: robot i's agent.
    Agent(usize),
    /// `bridge-<host>`: the bridge of `host` (its sending side; the proxies of the remote
    /// processes carry the remote processes' own names).
    Bridge(String),
    /// `bridge-<host>-in`: the receiving side of the bridge of `host`.
    BridgeIn(String),
    /// A tool's node (an inspector, a test's probe): never a process of the run.
    Tool(String),
}

/// The suffix of a bridge's receiving node; no host name ends with it.
pub const BRIDGE_IN_SUFFIX: &str = "-in";

impl NodeRole {
    /// The role of a node name; `None` for a name no process of a run uses (tools
    /// included: their names are their own).
    pub fn parse(name: &str) -> Option<Self> {
        if name == "world-sim" {
            return Some(Self::WorldSim);
        }
        if let Some(id) = name.strip_prefix("agent-") {
            // Only the canonical spelling (no sign, no leading zero), without building it:
            // world-sim reads every node's role at each liveness check.
            let canonical = !id.is_empty()
                && id.bytes().all(|b| b.is_ascii_digit())
                && (id == "0" || !id.starts_with('0'));
            return canonical
                .then(|| id.parse().ok().map(Self::Agent))
                .flatten();
        }
        let host = name.strip_prefix("bridge-").filter(|h| !h.is_empty())?;
        Some(match host.strip_suffix(BRIDGE_IN_SUFFIX) {
            Some(host) => Self::BridgeIn(host.to_owned()),
            None => Self::Bridge(host.to_owned()),
        })
    }

    /// Whether the node belongs to a bridge process.
    pub fn is_bridge(&self) -> bool {
        matches!(self, Self::Bridge(_) | Self::BridgeIn(_))
    }
}

impl fmt::Display for NodeRole {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::WorldSim => f.write_str("world-sim"),
            Self::Agent(i) => write!(f, "agent-{i}"),
            Self::Bridge(host) => write!(f, "bridge-{host}"),
            Self::BridgeIn(host) => write!(f, "bridge-{host}{BRIDGE_IN_SUFFIX}"),
            Self::Tool(name) => f.write_str(name),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_process_role_reads_back_from_its_name() {
        for role in [
            NodeRole::WorldSim,
            NodeRole::Agent(0),
            NodeRole::Agent(47),
            NodeRole::Bridge("a".to_owned()),
            NodeRole::Bridge("host-b.lab".to_owned()),
            NodeRole::BridgeIn("a".to_owned()),
        ] {
            assert_eq!(NodeRole::parse(&role.to_string()), Some(role));
        }
        for other in [
            "agent-03",
            "agent-+3",
            "agent-",
            "agent-x",
            "bridge-",
            "inspector",
            "",
        ] {
            assert_eq!(NodeRole::parse(other), None, "{other}");
        }
        assert!(NodeRole::BridgeIn("a".to_owned()).is_bridge());
        assert!(!NodeRole::Agent(1).is_bridge());
    }
}
