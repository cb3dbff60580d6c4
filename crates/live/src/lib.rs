//! The live view (`--live [ADDR]` on `swarm sim` and `world-sim`): every message the
//! recorder writes to `run.mcap` is also served, as it is written, on the Foxglove
//! WebSocket protocol (the `foxglove` crate's server), on the same channels with the same
//! schemas and bytes — so a live run and a recorded one look the same in Foxglove.
//!
//! Clients offering either the spec's `foxglove.websocket.v1` or the crate's
//! `foxglove.sdk.v1` / `foxglove.sdk.v1.1` connect ([`front_door`]).
//!
//! The server runs on its own one-thread tokio runtime; publishing is a non-blocking hand-off
//! from the recorder's writer thread, and a client that cannot keep up loses messages, never
//! the run its pace.

use std::collections::BTreeMap;
use std::sync::Arc;

pub mod front_door;

use foxglove::websocket::Capability;
use foxglove::{
    Context, PartialMetadata, RawChannel, Schema, WebSocketServer, WebSocketServerHandle,
};

#[derive(Debug, thiserror::Error)]
pub enum LiveError {
    #[error("--live {addr}: cannot serve: {reason}")]
    Serve { addr: String, reason: String },
}

pub struct LiveView {
    channels: BTreeMap<&'static str, Arc<RawChannel>>,
    server: Option<WebSocketServerHandle>,
    host: String,
    port: u16,
    // Dropped last: the server's tasks run on it.
    _context: Arc<Context>,
    runtime: Option<tokio::runtime::Runtime>,
}

impl LiveView {
    /// Serves on `host`:`port` (0: a free port) under the name `rigidswarm <run>`.
    pub fn start(host: &str, port: u16, run: &str) -> Result<Self, LiveError> {
        let serve = |reason: String| LiveError::Serve {
            addr: format!("{host}:{port}"),
            reason,
        };
        let runtime = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(1)
            .thread_name("live-view")
            .enable_all()
            .build()
            .map_err(|e| serve(e.to_string()))?;
        let context = Context::new();
        let mut channels = BTreeMap::new();
        for c in rundir::channel_schemas() {
            let channel = context
                .channel_builder(c.topic)
                .message_encoding(c.message_encoding)
                .schema(Schema::new(c.schema_name, c.schema_encoding, c.schema_data))
                .build_raw()
                .map_err(|e| serve(e.to_string()))?;
            channels.insert(c.topic, channel);
        }
        // The user's address is the front door's; the crate's server sits behind it on
        // loopback.
        let front = std::net::TcpListener::bind((host, port)).map_err(|e| serve(e.to_string()))?;
        let port = front.local_addr().map_err(|e| serve(e.to_string()))?.port();
        front
            .set_nonblocking(true)
            .map_err(|e| serve(e.to_string()))?;
        let server = WebSocketServer::new()
            .name(format!("rigidswarm {run}"))
            .bind("127.0.0.1", 0)
            .capabilities([Capability::Time])
            .context(&context)
            .tokio_runtime(runtime.handle())
            .start_blocking()
            .map_err(|e| serve(e.to_string()))?;
        let upstream = std::net::SocketAddr::from(([127, 0, 0, 1], server.port()));
        let front = {
            let _entered = runtime.enter();
            tokio::net::TcpListener::from_std(front).map_err(|e| serve(e.to_string()))?
        };
        runtime.spawn(front_door::serve(front, upstream));
        Ok(Self {
            channels,
            server: Some(server),
            host: host.to_owned(),
            port,
            _context: context,
            runtime: Some(runtime),
        })
    }

    /// The port it serves on (the one picked when asked for 0).
    pub fn port(&self) -> u16 {
        self.port
    }

    /// `ws://HOST:PORT`, what Foxglove's "Open connection" takes.
    pub fn url(&self) -> String {
        format!("ws://{}:{}", self.host, self.port)
    }
}

/// `--live [ADDR]` of `program`: `None` without the flag, else the started view, its
/// address printed on stderr (for the user, and for a test that asked for port 0).
pub fn serve(
    addr: Option<(&str, u16)>,
    run: &str,
    program: &str,
) -> Result<Option<Arc<dyn rundir::LiveSink>>, LiveError> {
    let Some((host, port)) = addr else {
        return Ok(None);
    };
    let view = LiveView::start(host, port, run)?;
    eprintln!(
        "{program}: live view on {} (Foxglove: Open connection, Foxglove WebSocket)",
        view.url()
    );
    Ok(Some(Arc::new(view)))
}

impl rundir::LiveSink for LiveView {
    fn publish(&self, topic: &str, log_time_ns: u64, payload: &[u8]) {
        if let Some(channel) = self.channels.get(topic) {
            channel.log_with_meta(
                payload,
                PartialMetadata {
                    log_time: Some(log_time_ns),
                },
            );
        }
        // The run's clock, so that Foxglove's timeline follows simulated time.
        if topic == "/rigidity"
            && let Some(server) = &self.server
        {
            server.broadcast_time(log_time_ns);
        }
    }
}

impl Drop for LiveView {
    fn drop(&mut self) {
        if let Some(server) = self.server.take() {
            // Clients get a close frame; the wait is on the server's own tasks.
            server.stop().detach_all();
        }
        if let Some(runtime) = self.runtime.take() {
            runtime.shutdown_timeout(std::time::Duration::from_secs(1));
        }
    }
}
