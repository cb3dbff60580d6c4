//! Who may take part in a run: which remote host holds which of the run's processes.
//!
//! Every bridge announces the live nodes of its host's share ([`RunNode`]s). A bridge
//! admits a remote host's node only if nobody else holds it: not this host, not another
//! admitted host, and — when the run's hosts are given (a [`Roster`]) — only a host of the
//! roster announcing a node of its own share. What is refused is named once in the log
//! and in this bridge's announcements (so that the refused bridge learns why and ends);
//! its traffic is dropped, and the run goes on.
//!
//! A remote host is a *member* once one of its nodes was admitted: the run depends on it,
//! and its silence ends the run as the death of its processes would. A host that never
//! held an admitted node (a bare bridge, a refused one) can come and go without effect.

use std::collections::{BTreeMap, BTreeSet};
use std::fmt;

/// A process of a run as the bridges name it: world-sim or the agent of robot `i`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum RunNode {
    WorldSim,
    Agent(usize),
}

impl RunNode {
    /// Its iceoryx2 node.
    pub fn role(self) -> wire::NodeRole {
        match self {
            Self::WorldSim => wire::NodeRole::WorldSim,
            Self::Agent(i) => wire::NodeRole::Agent(i),
        }
    }

    /// The iceoryx2 node name (`world-sim`, `agent-<i>`), as announced.
    pub fn name(self) -> String {
        self.role().to_string()
    }

    /// The process of an iceoryx2 node name, if it is one of a team of `n`.
    pub fn parse(name: &str, n: usize) -> Option<Self> {
        match wire::NodeRole::parse(name)? {
            wire::NodeRole::WorldSim => Some(Self::WorldSim),
            wire::NodeRole::Agent(i) if i < n => Some(Self::Agent(i)),
            _ => None,
        }
    }
}

impl fmt::Display for RunNode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::WorldSim => f.write_str("world-sim"),
            Self::Agent(i) => write!(f, "agent {i}"),
        }
    }
}

/// The processes one host runs.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Share {
    pub world: bool,
    pub agents: BTreeSet<usize>,
}

impl Share {
    pub fn nodes(&self) -> BTreeSet<RunNode> {
        self.agents
            .iter()
            .map(|&i| RunNode::Agent(i))
            .chain(self.world.then_some(RunNode::WorldSim))
            .collect()
    }

    pub fn contains(&self, node: RunNode) -> bool {
        match node {
            RunNode::WorldSim => self.world,
            RunNode::Agent(i) => self.agents.contains(&i),
        }
    }

    /// Parses `world,0,1,2` or `3,4,5` (`--peer HOST=…`).
    pub fn parse(text: &str) -> Result<Self, String> {
        let mut share = Self::default();
        for item in text.split(',').map(str::trim).filter(|s| !s.is_empty()) {
            if item == "world" {
                share.world = true;
            } else {
                let id = item.parse::<usize>().map_err(|_| {
                    format!("{item:?} is neither `world` nor a robot id (e.g. world,0,1,2)")
                })?;
                share.agents.insert(id);
            }
        }
        if share.nodes().is_empty() {
            return Err("an empty share (give `world` and/or robot ids)".to_owned());
        }
        Ok(share)
    }
}

impl fmt::Display for Share {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let items: Vec<String> = self
            .world
            .then(|| "world".to_owned())
            .into_iter()
            .chain(self.agents.iter().map(ToString::to_string))
            .collect();
        f.write_str(&items.join(","))
    }
}

/// The run's other hosts and what each runs (`--peer HOST=SHARE`, once per host).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Roster {
    pub hosts: BTreeMap<String, Share>,
}

impl Roster {
    /// Refuses a roster whose shares overlap each other or `own`, or name a robot beyond
    /// the team.
    pub fn check(&self, own_host: &str, own: &Share, n: usize) -> Result<(), String> {
        if self.hosts.contains_key(own_host) {
            return Err(format!(
                "--peer {own_host}=…: that is this host (its share is --agents and --no-world)"
            ));
        }
        let mut holder: BTreeMap<RunNode, &str> = own
            .nodes()
            .into_iter()
            .map(|node| (node, own_host))
            .collect();
        for (host, share) in &self.hosts {
            if let Some(&bad) = share.agents.iter().find(|&&i| i >= n) {
                return Err(format!(
                    "--peer {host}={share}: robot {bad} is beyond the team of {n}"
                ));
            }
            for node in share.nodes() {
                if let Some(other) = holder.insert(node, host) {
                    return Err(format!(
                        "--peer {host}={share}: {node} is also given to host {other}"
                    ));
                }
            }
        }
        Ok(())
    }
}

/// Why a remote host's announcement (or part of it) was refused.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
pub enum Refusal {
    /// The host is not in the roster.
    UnknownHost { expected: Vec<String> },
    /// This host runs the node itself.
    RunsHere { node: RunNode, here: String },
    /// Another admitted host holds the node.
    HeldElsewhere { node: RunNode, holder: String },
    /// The roster gives the node to another host (or to none).
    NotInShare { node: RunNode, share: String },
    /// A node name that is not one of the run's processes.
    NotARunNode { name: String },
}

impl fmt::Display for Refusal {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::UnknownHost { expected } => {
                write!(f, "not one of the run's hosts ({})", expected.join(", "))
            }
            Self::RunsHere { node, here } => {
                write!(f, "{node} runs on host {here}")
            }
            Self::HeldElsewhere { node, holder } => {
                write!(f, "{node} is already held by host {holder}")
            }
            Self::NotInShare { node, share } => {
                write!(f, "{node} is not in its share ({share})")
            }
            Self::NotARunNode { name } => {
                write!(f, "{name:?} is not a process of this run")
            }
        }
    }
}

/// What a bridge knows of who holds what.
#[derive(Debug)]
pub struct Admission {
    n: usize,
    here: String,
    own: Share,
    roster: Option<Roster>,
    /// Every admitted remote node and its host.
    holders: BTreeMap<RunNode, String>,
    /// Hosts that held an admitted node.
    members: BTreeSet<String>,
    /// What was refused, by host (what this bridge announces).
    refused: BTreeMap<String, BTreeSet<Refusal>>,
}

/// The outcome of one announcement.
#[derive(Debug, Default, PartialEq, Eq)]
pub struct Admitted {
    /// The host's nodes this bridge now holds proxies for.
    pub nodes: BTreeSet<RunNode>,
    /// Refusals not seen before (to log once).
    pub new_refusals: Vec<Refusal>,
}

impl Admission {
    pub fn new(n: usize, here: &str, own: Share, roster: Option<Roster>) -> Self {
        Self {
            n,
            here: here.to_owned(),
            own,
            roster,
            holders: BTreeMap::new(),
            members: BTreeSet::new(),
            refused: BTreeMap::new(),
        }
    }

    /// Takes `host`'s announcement of its live nodes: admits what it may hold, releases
    /// what it no longer announces, and says what was refused.
    pub fn announce(&mut self, host: &str, names: &[String]) -> Admitted {
        let mut refusals = BTreeSet::new();
        let mut nodes = BTreeSet::new();
        let share = match &self.roster {
            Some(roster) => match roster.hosts.get(host) {
                Some(share) => Some(share),
                None => {
                    refusals.insert(Refusal::UnknownHost {
                        expected: roster.hosts.keys().cloned().collect(),
                    });
                    return self.conclude(host, nodes, refusals);
                }
            },
            None => None,
        };
        for name in names {
            let Some(node) = RunNode::parse(name, self.n) else {
                refusals.insert(Refusal::NotARunNode { name: name.clone() });
                continue;
            };
            if self.own.contains(node) {
                refusals.insert(Refusal::RunsHere {
                    node,
                    here: self.here.clone(),
                });
            } else if let Some(share) = share.filter(|s| !s.contains(node)) {
                refusals.insert(Refusal::NotInShare {
                    node,
                    share: share.to_string(),
                });
            } else if let Some(holder) = self.holders.get(&node).filter(|h| *h != host) {
                refusals.insert(Refusal::HeldElsewhere {
                    node,
                    holder: holder.clone(),
                });
            } else {
                nodes.insert(node);
            }
        }
        self.conclude(host, nodes, refusals)
    }

    fn conclude(
        &mut self,
        host: &str,
        nodes: BTreeSet<RunNode>,
        refusals: BTreeSet<Refusal>,
    ) -> Admitted {
        self.holders
            .retain(|node, holder| holder != host || nodes.contains(node));
        for &node in &nodes {
            self.holders.insert(node, host.to_owned());
        }
        if !nodes.is_empty() {
            self.members.insert(host.to_owned());
        }
        let known = self.refused.entry(host.to_owned()).or_default();
        let new_refusals: Vec<Refusal> = refusals
            .into_iter()
            .filter(|r| known.insert(r.clone()))
            .collect();
        Admitted {
            nodes,
            new_refusals,
        }
    }

    /// A host left (said goodbye, or went silent): its nodes are released.
    pub fn leave(&mut self, host: &str) {
        self.holders.retain(|_, holder| holder != host);
    }

    /// The host whose messages for `node` are taken (its admitted holder).
    pub fn holder(&self, node: RunNode) -> Option<&str> {
        self.holders.get(&node).map(String::as_str)
    }

    /// Whether the run depends on `host` (it held an admitted node).
    pub fn is_member(&self, host: &str) -> bool {
        self.members.contains(host)
    }

    /// What this bridge refused, by host and reason, to announce.
    pub fn refusals(&self) -> Vec<(String, String)> {
        self.refused
            .iter()
            .flat_map(|(host, reasons)| reasons.iter().map(|r| (host.clone(), r.to_string())))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(items: &[&str]) -> Vec<String> {
        items.iter().map(|s| (*s).to_owned()).collect()
    }

    fn share(text: &str) -> Share {
        Share::parse(text).expect("a share")
    }

    #[test]
    fn run_nodes_parse_only_the_teams_names() {
        assert_eq!(RunNode::parse("world-sim", 6), Some(RunNode::WorldSim));
        assert_eq!(RunNode::parse("agent-5", 6), Some(RunNode::Agent(5)));
        assert_eq!(RunNode::parse("agent-6", 6), None);
        assert_eq!(RunNode::parse("agent-05", 6), None);
        assert_eq!(RunNode::parse("bridge-a-in", 6), None);
        assert_eq!(RunNode::Agent(3).name(), "agent-3");
    }

    #[test]
    fn shares_parse_and_print_back() {
        assert_eq!(share("world,0,1,2").to_string(), "world,0,1,2");
        assert_eq!(share("5, 3,4").to_string(), "3,4,5");
        assert!(Share::parse("").is_err());
        assert!(Share::parse("world,x").unwrap_err().contains("\"x\""));
    }

    #[test]
    fn without_a_roster_the_first_holder_keeps_a_node_and_a_duplicate_is_refused() {
        let mut admission = Admission::new(6, "a", share("world,0,1,2"), None);
        let b = admission.announce("b", &names(&["agent-3", "agent-4", "agent-5"]));
        assert_eq!(b.nodes.len(), 3);
        assert!(b.new_refusals.is_empty());
        // A third host claims agent 3 (held by b) and agent 1 (this host's own).
        let c = admission.announce("c", &names(&["agent-3", "agent-1"]));
        assert!(c.nodes.is_empty());
        let reasons: Vec<String> = c.new_refusals.iter().map(ToString::to_string).collect();
        assert_eq!(
            reasons,
            [
                "agent 1 runs on host a",
                "agent 3 is already held by host b"
            ]
        );
        assert_eq!(admission.holder(RunNode::Agent(3)), Some("b"));
        assert!(admission.is_member("b") && !admission.is_member("c"));
        // Said once: the same announcement again refuses nothing new.
        let again = admission.announce("c", &names(&["agent-3", "agent-1"]));
        assert!(again.new_refusals.is_empty() && again.nodes.is_empty());
        assert_eq!(admission.refusals().len(), 2);
    }

    #[test]
    fn a_released_node_can_be_taken_by_another_host() {
        let mut admission = Admission::new(6, "a", share("world"), None);
        admission.announce("b", &names(&["agent-3"]));
        // b's agent 3 ended: b no longer announces it.
        admission.announce("b", &names(&[]));
        assert_eq!(admission.holder(RunNode::Agent(3)), None);
        let c = admission.announce("c", &names(&["agent-3"]));
        assert_eq!(c.nodes, BTreeSet::from([RunNode::Agent(3)]));
        admission.leave("c");
        assert_eq!(admission.holder(RunNode::Agent(3)), None);
        assert!(admission.is_member("b") && admission.is_member("c"));
    }

    #[test]
    fn with_a_roster_only_its_hosts_and_their_shares_are_admitted() {
        let roster = Roster {
            hosts: BTreeMap::from([("b".to_owned(), share("3,4,5"))]),
        };
        let own = share("world,0,1,2");
        roster.check("a", &own, 6).expect("a valid roster");
        let mut admission = Admission::new(6, "a", own, Some(roster));
        let c = admission.announce("c", &names(&["agent-2"]));
        assert!(c.nodes.is_empty());
        assert_eq!(
            c.new_refusals[0].to_string(),
            "not one of the run's hosts (b)"
        );
        let b = admission.announce("b", &names(&["agent-3", "world-sim", "agent-9"]));
        assert_eq!(b.nodes, BTreeSet::from([RunNode::Agent(3)]));
        let reasons: Vec<String> = b.new_refusals.iter().map(ToString::to_string).collect();
        assert_eq!(
            reasons,
            [
                "world-sim runs on host a",
                "\"agent-9\" is not a process of this run"
            ]
        );
    }

    #[test]
    fn rosters_that_overlap_are_refused_by_the_flag() {
        let own = share("world,0,1,2");
        let overlap = Roster {
            hosts: BTreeMap::from([
                ("b".to_owned(), share("3,4")),
                ("c".to_owned(), share("4,5")),
            ]),
        };
        assert_eq!(
            overlap.check("a", &own, 6).unwrap_err(),
            "--peer c=4,5: agent 4 is also given to host b"
        );
        let world_twice = Roster {
            hosts: BTreeMap::from([("b".to_owned(), share("world,3"))]),
        };
        assert!(
            world_twice
                .check("a", &own, 6)
                .unwrap_err()
                .contains("world-sim")
        );
        let beyond = Roster {
            hosts: BTreeMap::from([("b".to_owned(), share("3,6"))]),
        };
        assert!(beyond.check("a", &own, 6).unwrap_err().contains("robot 6"));
        let itself = Roster {
            hosts: BTreeMap::from([("a".to_owned(), share("3"))]),
        };
        assert!(
            itself
                .check("a", &own, 6)
                .unwrap_err()
                .contains("this host")
        );
    }
}
