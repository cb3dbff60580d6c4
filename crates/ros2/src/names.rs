//! What rmw_zenoh names: the Zenoh key of a topic's data, the liveliness tokens by which
//! ROS 2 nodes discover each other's nodes and publishers, the QoS text inside a token,
//! and the attachment every message carries.
//!
//! The formats are rmw_zenoh's (`rmw_zenoh_cpp/src/detail/liveliness_utils.cpp`, the same
//! on its Humble and Jazzy branches apart from the type hash):
//!
//! - data: `<domain>/<topic without its leading slash>/<dds type>/<type hash>`;
//! - a node: `@ros2_lv/<domain>/<session id>/<node id>/<node id>/NN/<enclave>/<namespace>/<node>`;
//! - a publisher: `@ros2_lv/<domain>/<session id>/<node id>/<entity id>/MP/<enclave>/<namespace>/<node>/<topic>/<dds type>/<type hash>/<qos>`,
//!
//! where a `/` inside a name becomes `%` (the root namespace `/` is `%`), the type hash is
//! the RIHS01 hash on Jazzy and `TypeHashNotSupported` on Humble, and the QoS is
//! `<reliability>:<durability>:<history>,<depth>:<deadline s>,<ns>:<lifespan s>,<ns>:<liveliness>,<lease s>,<ns>`
//! with every value equal to rmw_zenoh's default left empty.

use crate::types::RosType;

/// The ROS 2 distribution whose rmw_zenoh the run is visible to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Distro {
    #[default]
    Jazzy,
    Humble,
}

impl Distro {
    pub const ALL: [Distro; 2] = [Distro::Jazzy, Distro::Humble];

    pub fn as_str(self) -> &'static str {
        match self {
            Distro::Jazzy => "jazzy",
            Distro::Humble => "humble",
        }
    }

    pub fn parse(text: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|d| d.as_str() == text)
    }

    /// What a key and a token carry as the type's hash: Humble has no type hashes.
    pub fn type_hash(self, ty: RosType) -> String {
        match self {
            Distro::Jazzy => ty.rihs01(),
            Distro::Humble => "TypeHashNotSupported".to_owned(),
        }
    }
}

/// `rmw_qos_reliability_policy_e`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reliability {
    Reliable = 1,
    BestEffort = 2,
}

/// `rmw_qos_durability_policy_e`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Durability {
    TransientLocal = 1,
    Volatile = 2,
}

/// A publisher's QoS: keep-last history of `depth`, infinite deadline, lifespan and lease,
/// automatic liveliness (all a publisher here uses).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Qos {
    pub reliability: Reliability,
    pub durability: Durability,
    pub depth: u32,
}

impl Qos {
    /// rclcpp's default for a publisher: reliable, volatile, the last 10.
    pub const DEFAULT: Qos = Qos {
        reliability: Reliability::Reliable,
        durability: Durability::Volatile,
        depth: 10,
    };
    /// `rclcpp::ClockQoS`: best effort, the last one.
    pub const CLOCK: Qos = Qos {
        reliability: Reliability::BestEffort,
        durability: Durability::Volatile,
        depth: 1,
    };
    /// tf2's `TransformBroadcaster`: reliable, volatile, the last 100.
    pub const TF: Qos = Qos {
        reliability: Reliability::Reliable,
        durability: Durability::Volatile,
        depth: 100,
    };

    /// The token's QoS text: rmw_zenoh leaves out every value equal to its default
    /// (reliable, transient local, keep last, depth 42, infinite durations, automatic).
    pub fn keyexpr(&self) -> String {
        let or_empty = |value: u32, default: u32| {
            if value == default {
                String::new()
            } else {
                value.to_string()
            }
        };
        format!(
            "{}:{}:,{}:,:,:,,",
            or_empty(self.reliability as u32, Reliability::Reliable as u32),
            or_empty(self.durability as u32, Durability::TransientLocal as u32),
            or_empty(self.depth, 42),
        )
    }
}

/// `/` becomes `%`, as rmw_zenoh writes names inside a key.
pub fn mangle(name: &str) -> String {
    name.replace('/', "%")
}

/// One ROS 2 node of a Zenoh session: the names its keys and tokens are made of.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Node {
    pub distro: Distro,
    pub domain: u32,
    /// The Zenoh session's id as text.
    pub session: String,
    /// The node's id within the session (rmw_zenoh counts entities from 0 per context).
    pub id: u32,
    /// The node's namespace, absolute (`/` for none).
    pub namespace: String,
    pub name: String,
}

impl Node {
    /// The key of a topic's data; `topic` is absolute.
    pub fn topic_key(&self, topic: &str, ty: RosType) -> String {
        format!(
            "{}/{}/{}/{}",
            self.domain,
            topic.trim_matches('/'),
            ty.dds_name(),
            self.distro.type_hash(ty)
        )
    }

    fn token_head(&self, entity: u32, kind: &str) -> String {
        format!(
            "@ros2_lv/{}/{}/{}/{}/{kind}/{}/{}/{}",
            self.domain,
            self.session,
            self.id,
            entity,
            mangle("/"),
            mangle(&self.namespace),
            mangle(&self.name)
        )
    }

    /// The node's own liveliness token (`ros2 node list`).
    pub fn node_token(&self) -> String {
        self.token_head(self.id, "NN")
    }

    /// A publisher's liveliness token (`ros2 topic list`, `ros2 topic info`).
    pub fn publisher_token(&self, entity: u32, topic: &str, ty: RosType, qos: Qos) -> String {
        self.endpoint_token(entity, "MP", topic, ty, qos)
    }

    /// A subscription's liveliness token.
    pub fn subscription_token(&self, entity: u32, topic: &str, ty: RosType, qos: Qos) -> String {
        self.endpoint_token(entity, "MS", topic, ty, qos)
    }

    fn endpoint_token(
        &self,
        entity: u32,
        kind: &str,
        topic: &str,
        ty: RosType,
        qos: Qos,
    ) -> String {
        format!(
            "{}/{}/{}/{}/{}",
            self.token_head(entity, kind),
            mangle(topic),
            ty.dds_name(),
            self.distro.type_hash(ty),
            qos.keyexpr()
        )
    }
}

/// The attachment rmw_zenoh reads from every message (zenoh-ext serialization): the
/// sequence number and the source timestamp (ns since the epoch) as little-endian `i64`,
/// then the publisher's 16-byte GID as a length-prefixed byte sequence.
pub fn attachment(sequence: i64, timestamp_ns: i64, gid: &[u8; 16]) -> [u8; 33] {
    let mut out = [0u8; 33];
    out[..8].copy_from_slice(&sequence.to_le_bytes());
    out[8..16].copy_from_slice(&timestamp_ns.to_le_bytes());
    // The length as LEB128: 16 fits one byte.
    out[16] = 16;
    out[17..].copy_from_slice(gid);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn qos_text_leaves_out_the_defaults() {
        assert_eq!(Qos::DEFAULT.keyexpr(), ":2:,10:,:,:,,");
        assert_eq!(Qos::CLOCK.keyexpr(), "2:2:,1:,:,:,,");
        let rmw_default = Qos {
            reliability: Reliability::Reliable,
            durability: Durability::TransientLocal,
            depth: 42,
        };
        assert_eq!(rmw_default.keyexpr(), "::,:,:,:,,");
    }

    #[test]
    fn an_attachment_is_two_integers_and_a_sequence() {
        let gid = [7u8; 16];
        let a = attachment(3, -1, &gid);
        assert_eq!(&a[..8], &[3, 0, 0, 0, 0, 0, 0, 0]);
        assert_eq!(&a[8..16], &[0xff; 8]);
        assert_eq!(a[16], 16);
        assert_eq!(&a[17..], &gid);
    }

    #[test]
    fn distros_parse_their_names() {
        for d in Distro::ALL {
            assert_eq!(Distro::parse(d.as_str()), Some(d));
        }
        assert_eq!(Distro::parse("iron"), None);
    }
}
