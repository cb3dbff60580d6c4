//! The live view's front door: `foxglove.websocket.v1`, the subprotocol of the published
//! Foxglove WebSocket spec, beside the `foxglove.sdk.v1` and `foxglove.sdk.v1.1` that the
//! `foxglove` crate's server negotiates (the crate offers no option for the old name).
//! `foxglove.sdk.v1` is the spec's protocol under a new name, so a client that offers only
//! `foxglove.websocket.v1` (Lichtblick, Foxglove Studio before the rename, clients written
//! to the spec) is served by renaming the subprotocol in the two handshake headers and
//! nothing else. The view listens on the user's address and hands every connection to the
//! crate's server on a loopback port; after the handshake every byte passes unchanged.

use std::io;
use std::net::SocketAddr;

use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::{TcpListener, TcpStream};

/// The published spec's subprotocol.
pub const SPEC_SUBPROTOCOL: &str = "foxglove.websocket.v1";
/// The crate's name for the same protocol.
const SDK_SUBPROTOCOL: &str = "foxglove.sdk.v1";
/// A handshake head longer than this is not a WebSocket client's.
const MAX_HEAD_BYTES: usize = 16 * 1024;

/// Accepts connections on `listener` for ever, each relayed to `upstream`.
pub(crate) async fn serve(listener: TcpListener, upstream: SocketAddr) {
    loop {
        match listener.accept().await {
            Ok((client, _)) => {
                tokio::spawn(async move {
                    if let Err(e) = relay(client, upstream).await {
                        tracing::debug!("live view connection ended: {e}");
                    }
                });
            }
            // Out of file descriptors, say: the clients already connected go on.
            Err(e) => {
                tracing::warn!("live view: cannot accept a connection: {e}");
                tokio::time::sleep(std::time::Duration::from_millis(100)).await;
            }
        }
    }
}

async fn relay(mut client: TcpStream, upstream: SocketAddr) -> io::Result<()> {
    let (request, rest) = read_head(&mut client).await?;
    let spec_only = offers_only_spec(&request);
    let request = if spec_only {
        rename_subprotocol(&request, SPEC_SUBPROTOCOL, SDK_SUBPROTOCOL)
    } else {
        request
    };
    let mut server = TcpStream::connect(upstream).await?;
    server.write_all(request.as_bytes()).await?;
    server.write_all(&rest).await?;
    let (response, rest) = read_head(&mut server).await?;
    let response = if spec_only {
        rename_subprotocol(&response, SDK_SUBPROTOCOL, SPEC_SUBPROTOCOL)
    } else {
        response
    };
    client.write_all(response.as_bytes()).await?;
    client.write_all(&rest).await?;
    tokio::io::copy_bidirectional(&mut client, &mut server).await?;
    Ok(())
}

/// An HTTP head (up to and with its blank line) and the bytes read past it.
async fn read_head(stream: &mut TcpStream) -> io::Result<(String, Vec<u8>)> {
    let mut bytes = Vec::with_capacity(1024);
    let mut chunk = [0u8; 4096];
    loop {
        if let Some(end) = bytes.windows(4).position(|w| w == b"\r\n\r\n") {
            let rest = bytes.split_off(end + 4);
            let head = String::from_utf8(bytes)
                .map_err(|_| io::Error::new(io::ErrorKind::InvalidData, "a head not UTF-8"))?;
            return Ok((head, rest));
        }
        if bytes.len() > MAX_HEAD_BYTES {
            return Err(io::Error::new(
                io::ErrorKind::InvalidData,
                "a handshake head over 16 KiB",
            ));
        }
        let n = stream.read(&mut chunk).await?;
        if n == 0 {
            return Err(io::ErrorKind::UnexpectedEof.into());
        }
        bytes.extend_from_slice(&chunk[..n]);
    }
}

/// A head line's name and value where it is a `Sec-WebSocket-Protocol` header.
fn protocol_header(line: &str) -> Option<(&str, &str)> {
    line.split_once(':')
        .filter(|(name, _)| name.trim().eq_ignore_ascii_case("sec-websocket-protocol"))
}

/// The subprotocols a head's `Sec-WebSocket-Protocol` lines name, in order.
fn subprotocols(head: &str) -> impl Iterator<Item = &str> {
    head.split("\r\n")
        .filter_map(protocol_header)
        .flat_map(|(_, value)| value.split(','))
        .map(str::trim)
}

/// Whether a client offers the spec's subprotocol and none of the crate's: it is the only
/// kind of client the renaming is for (one that offers both gets the crate's own).
pub fn offers_only_spec(request: &str) -> bool {
    subprotocols(request).any(|p| p == SPEC_SUBPROTOCOL)
        && !subprotocols(request).any(|p| p.starts_with("foxglove.sdk."))
}

/// `head` with subprotocol `from` named `to` in its `Sec-WebSocket-Protocol` lines; every
/// other line as it was.
pub fn rename_subprotocol(head: &str, from: &str, to: &str) -> String {
    head.split("\r\n")
        .map(|line| match protocol_header(line) {
            Some((name, value)) if value.split(',').any(|p| p.trim() == from) => {
                let value: Vec<&str> = value
                    .split(',')
                    .map(str::trim)
                    .map(|p| if p == from { to } else { p })
                    .collect();
                format!("{name}: {}", value.join(", "))
            }
            _ => line.to_owned(),
        })
        .collect::<Vec<_>>()
        .join("\r\n")
}

#[cfg(test)]
mod tests {
    use super::*;

    const SPEC_REQUEST: &str = "GET / HTTP/1.1\r\nHost: 127.0.0.1:8765\r\nUpgrade: websocket\r\nsec-websocket-protocol: foxglove.websocket.v1\r\nSec-WebSocket-Key: x3JJHMbDL1EzLkh9GBhXDw==\r\n\r\n";

    #[test]
    fn only_a_client_without_the_crates_subprotocol_is_renamed() {
        assert!(offers_only_spec(SPEC_REQUEST));
        let both = SPEC_REQUEST.replace(
            "foxglove.websocket.v1",
            "foxglove.websocket.v1, foxglove.sdk.v1.1",
        );
        assert!(!offers_only_spec(&both));
        let sdk = SPEC_REQUEST.replace("foxglove.websocket.v1", "foxglove.sdk.v1");
        assert!(!offers_only_spec(&sdk));
        let none = SPEC_REQUEST.replace("sec-websocket-protocol: foxglove.websocket.v1\r\n", "");
        assert!(!offers_only_spec(&none));
    }

    #[test]
    fn renaming_touches_the_subprotocol_and_nothing_else() {
        let renamed = rename_subprotocol(SPEC_REQUEST, SPEC_SUBPROTOCOL, SDK_SUBPROTOCOL);
        assert_eq!(
            renamed,
            SPEC_REQUEST.replace("foxglove.websocket.v1", "foxglove.sdk.v1")
        );
        assert!(renamed.ends_with("\r\n\r\n"));
        let response = "HTTP/1.1 101 Switching Protocols\r\nSec-WebSocket-Protocol: foxglove.sdk.v1\r\nSec-WebSocket-Accept: HSmrc0sMlYUkAGmm5OPpG2HaGWk=\r\n\r\n";
        assert_eq!(
            rename_subprotocol(response, SDK_SUBPROTOCOL, SPEC_SUBPROTOCOL),
            response.replace("foxglove.sdk.v1", "foxglove.websocket.v1")
        );
        // A header that only contains the name is not a subprotocol header.
        let other = "GET / HTTP/1.1\r\nX-Note: foxglove.websocket.v1\r\n\r\n";
        assert_eq!(
            rename_subprotocol(other, SPEC_SUBPROTOCOL, SDK_SUBPROTOCOL),
            other
        );
    }
}
