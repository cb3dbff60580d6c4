//! The Zenoh side of a bridge: the session, the header in front of every message, and
//! the announcement a bridge puts every heartbeat.

use std::collections::HashMap;
use std::sync::Mutex;
use std::time::{SystemTime, UNIX_EPOCH};

use serde::{Deserialize, Serialize};
use zenoh::Wait;
use zenoh::qos::CongestionControl;
use zenoh::sample::Locality;

use crate::keys::Topic;
use crate::{BridgeError, Endpoint, TlsFiles, zenoh_error};

/// Bytes of the header in front of every forwarded message: sequence number, send time,
/// sender ([`host_tag`]).
pub(crate) const HEADER: usize = 24;

/// A host name as a number for the header (FNV-1a): which bridge sent a message.
pub(crate) fn host_tag(host: &str) -> u64 {
    host.bytes().fold(0xcbf2_9ce4_8422_2325, |hash, b| {
        (hash ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}

pub(crate) fn unix_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
}

/// The header of a forwarded message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Header {
    /// The sending bridge's sequence number (gaps are losses).
    pub seq: u64,
    /// The sender's wall clock at the put, Unix ns.
    pub sent_ns: u64,
    /// The sending bridge ([`host_tag`] of its host name).
    pub sender: u64,
}

impl Header {
    /// The header and the message behind it; `None` for a payload shorter than a header.
    pub(crate) fn split(payload: &[u8]) -> Option<(Self, &[u8])> {
        if payload.len() < HEADER {
            return None;
        }
        let word = |k: usize| u64::from_le_bytes(payload[k..k + 8].try_into().expect("8 bytes"));
        let header = Self {
            seq: word(0),
            sent_ns: word(8),
            sender: word(16),
        };
        Some((header, &payload[HEADER..]))
    }

    fn write(&self, body: &[u8]) -> Vec<u8> {
        let mut payload = Vec::with_capacity(HEADER + body.len());
        payload.extend_from_slice(&self.seq.to_le_bytes());
        payload.extend_from_slice(&self.sent_ns.to_le_bytes());
        payload.extend_from_slice(&self.sender.to_le_bytes());
        payload.extend_from_slice(body);
        payload
    }
}

/// What a bridge announces every [`HEARTBEAT`].
#[derive(Debug, Clone, Serialize, Deserialize)]
pub(crate) struct Presence {
    /// Live nodes of this host's share of the run (`world-sim`, `agent-<i>`).
    pub nodes: Vec<String>,
    /// The bridge is leaving on purpose (the run ended, or it was stopped).
    pub bye: bool,
    /// What this bridge refused: (host, reason).
    #[serde(default)]
    pub refused: Vec<(String, String)>,
}

/// The Zenoh side, shared by both threads of a bridge.
pub(crate) struct Net {
    pub session: zenoh::Session,
    pub prefix: String,
    pub host: String,
    pub publishers: Mutex<HashMap<Topic, zenoh::pubsub::Publisher<'static>>>,
    seq: Mutex<u64>,
}

impl Net {
    pub(crate) fn new(session: zenoh::Session, prefix: String, host: String) -> Self {
        Self {
            session,
            prefix,
            host,
            publishers: Mutex::new(HashMap::new()),
            seq: Mutex::new(0),
        }
    }

    /// Puts `body` under the topic's key behind the header.
    pub(crate) fn put(&self, topic: &Topic, body: &[u8]) -> Result<(), BridgeError> {
        let mut publishers = self.publishers.lock().expect("not poisoned");
        if !publishers.contains_key(topic) {
            let key = topic.key(&self.prefix);
            let publisher = self
                .session
                .declare_publisher(key.clone())
                .congestion_control(CongestionControl::Block)
                .allowed_destination(Locality::Remote)
                .wait()
                .map_err(zenoh_error(format!("declare publisher {key}")))?;
            publishers.insert(topic.clone(), publisher);
        }
        // The sequence number is taken under the publishers' lock: numbers go out in order.
        let mut seq = self.seq.lock().expect("not poisoned");
        let payload = Header {
            seq: *seq,
            sent_ns: unix_ns(),
            sender: host_tag(&self.host),
        }
        .write(body);
        *seq += 1;
        publishers[topic]
            .put(payload)
            .wait()
            .map_err(zenoh_error(format!("put {}", topic.key(&self.prefix))))
    }
}

/// Whether an endpoint is reachable from other machines (not a loopback address).
pub(crate) fn beyond_loopback(endpoint: &str) -> bool {
    let address = endpoint.split_once('/').map_or(endpoint, |(_, a)| a);
    let host = address.rsplit_once(':').map_or(address, |(h, _)| h);
    let host = host.trim_start_matches('[').trim_end_matches(']');
    !(host == "localhost"
        || host
            .parse::<std::net::IpAddr>()
            .is_ok_and(|ip| ip.is_loopback()))
}

/// Opens the Zenoh session: peer mode, TCP or QUIC (TLS 1.3, mutual authentication), no
/// multicast scouting (the endpoints are given), the low-latency transport.
pub(crate) fn open_session(
    endpoint: &Endpoint,
    tls: Option<&TlsFiles>,
) -> Result<zenoh::Session, BridgeError> {
    let mut config = zenoh::Config::default();
    let mut set = |key: &str, value: String| {
        config
            .insert_json5(key, &value)
            .map_err(zenoh_error(format!("config {key} = {value}")))
    };
    set("mode", "\"peer\"".to_owned())?;
    set("scouting/multicast/enabled", "false".to_owned())?;
    // Zenoh's low-latency transport (no batching, one priority: all this bridge uses).
    // Measured on two domains of one 2-core machine, lockstep default scenario, 10 s:
    // one-way p99 0.39–0.51 ms against 0.73–1.30 ms with the default transport, p50
    // 114–123 µs against 131–159 µs.
    set("transport/unicast/lowlatency", "true".to_owned())?;
    set("transport/unicast/qos/enabled", "false".to_owned())?;
    if let Some(tls) = tls {
        let path = |p: &std::path::Path| format!("{:?}", p.display().to_string());
        set("transport/link/tls/root_ca_certificate", path(&tls.ca))?;
        set(
            "transport/link/tls/listen_certificate",
            path(&tls.certificate),
        )?;
        set("transport/link/tls/listen_private_key", path(&tls.key))?;
        set(
            "transport/link/tls/connect_certificate",
            path(&tls.certificate),
        )?;
        set("transport/link/tls/connect_private_key", path(&tls.key))?;
        // Both ends present a certificate of the run's authority.
        set("transport/link/tls/enable_mtls", "true".to_owned())?;
        set(
            "transport/link/tls/verify_name_on_connect",
            "true".to_owned(),
        )?;
    }
    match endpoint {
        Endpoint::Listen(at) => set("listen/endpoints", format!("[{at:?}]"))?,
        Endpoint::Connect(to) => {
            set("listen/endpoints", "[]".to_owned())?;
            set("connect/endpoints", format!("[{to:?}]"))?;
        }
    }
    zenoh::open(config)
        .wait()
        .map_err(zenoh_error(format!("open a session ({endpoint:?})")))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_header_reads_back_what_was_written() {
        let header = Header {
            seq: 7,
            sent_ns: 1_700_000_000_000_000_000,
            sender: host_tag("a"),
        };
        let payload = header.write(b"body");
        assert_eq!(Header::split(&payload), Some((header, &b"body"[..])));
        assert_eq!(Header::split(&payload[..HEADER - 1]), None);
        assert_ne!(host_tag("a"), host_tag("b"));
    }

    #[test]
    fn loopback_endpoints_are_told_from_the_others() {
        for local in [
            "tcp/127.0.0.1:7447",
            "quic/localhost:7447",
            "tcp/[::1]:7447",
        ] {
            assert!(!beyond_loopback(local), "{local}");
        }
        for open in ["tcp/0.0.0.0:7447", "quic/10.0.0.1:7447", "tcp/[::]:7447"] {
            assert!(beyond_loopback(open), "{open}");
        }
    }
}
