//! The Zenoh key expressions of a run, in one place: `rigidswarm/<run>/<topic>`.

use std::fmt;

/// The key prefix of run `run_id`: `rigidswarm/<run id>`.
pub(crate) fn run_prefix(run_id: &str) -> String {
    format!("rigidswarm/{run_id}")
}

/// Every key of a run (what a bridge subscribes to).
pub(crate) fn every_topic(prefix: &str) -> String {
    format!("{prefix}/**")
}

/// What a key under a run's prefix carries.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub(crate) enum Topic {
    /// `agent/<i>/sense`: robot i's measurements, from world-sim's host.
    Sense(usize),
    /// `agent/<i>/cmd`: agent i's command, from its host.
    Cmd(usize),
    /// `agent/<i>/state`: agent i's broadcast, from its host.
    State(usize),
    /// `bridge/<host>/nodes`: the bridge of `host` announces its live processes.
    Nodes(String),
    /// `bridge/<host>/stats`: what the bridge of `host` received, per sender.
    Stats(String),
}

impl Topic {
    /// The key expression under `prefix` ([`run_prefix`]).
    pub(crate) fn key(&self, prefix: &str) -> String {
        format!("{prefix}/{self}")
    }

    /// The topic of `key` under `prefix`; `None` for any other key.
    pub(crate) fn parse(prefix: &str, key: &str) -> Option<Self> {
        let rest = key.strip_prefix(prefix)?.strip_prefix('/')?;
        let mut parts = rest.split('/');
        let topic = match (parts.next()?, parts.next()?, parts.next()?) {
            ("agent", id, what) => {
                let id: usize = id.parse().ok()?;
                match what {
                    "sense" => Self::Sense(id),
                    "cmd" => Self::Cmd(id),
                    "state" => Self::State(id),
                    _ => return None,
                }
            }
            ("bridge", host, "nodes") => Self::Nodes(host.to_owned()),
            ("bridge", host, "stats") => Self::Stats(host.to_owned()),
            _ => return None,
        };
        parts.next().is_none().then_some(topic)
    }
}

impl fmt::Display for Topic {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Sense(i) => write!(f, "agent/{i}/sense"),
            Self::Cmd(i) => write!(f, "agent/{i}/cmd"),
            Self::State(i) => write!(f, "agent/{i}/state"),
            Self::Nodes(host) => write!(f, "bridge/{host}/nodes"),
            Self::Stats(host) => write!(f, "bridge/{host}/stats"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn topics_parse_back_from_their_keys_and_nothing_else_does() {
        let prefix = run_prefix("R");
        for topic in [
            Topic::Sense(0),
            Topic::Cmd(3),
            Topic::State(12),
            Topic::Nodes("a".to_owned()),
            Topic::Stats("host-b.lab".to_owned()),
        ] {
            assert_eq!(Topic::parse(&prefix, &topic.key(&prefix)), Some(topic));
        }
        assert_eq!(
            Topic::parse(&prefix, "rigidswarm/R/agent/3/cmd"),
            Some(Topic::Cmd(3))
        );
        for other in [
            "rigidswarm/S/agent/3/cmd",
            "rigidswarm/RR/agent/3/cmd",
            "rigidswarm/R/agent/x/state",
            "rigidswarm/R/agent/3/other",
            "rigidswarm/R/agent/3/state/more",
            "rigidswarm/R/bridge/a",
            "rigidswarm/R/bridge/a/other",
        ] {
            assert_eq!(Topic::parse(&prefix, other), None, "{other}");
        }
        assert_eq!(every_topic(&prefix), "rigidswarm/R/**");
    }
}
