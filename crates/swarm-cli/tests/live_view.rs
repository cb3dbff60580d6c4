//! `swarm sim --live`: a WebSocket client speaking the Foxglove protocol connects,
//! subscribes to the scene and to λ7, and receives them with plausible content while the
//! run goes; what it received is byte for byte what the run wrote to `run.mcap`. Clients
//! of the published spec (`foxglove.websocket.v1`) and of the `foxglove` crate
//! (`foxglove.sdk.v1`) both connect.

use std::collections::BTreeMap;
use std::io::{BufRead, BufReader};
use std::net::TcpStream;
use std::process::{Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use serde_json::{Value, json};
use tungstenite::client::IntoClientRequest;
use tungstenite::{Message, WebSocket};

const CONFIG: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../configs/paper-six-quadrotors.toml"
);

/// Kills the run if the test fails midway.
struct Child(std::process::Child);

impl Drop for Child {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Connects offering only `subprotocol`, which the server must accept.
fn connect(url: &str, subprotocol: &str) -> WebSocket<TcpStream> {
    let addr = url.trim_start_matches("ws://");
    let stream = TcpStream::connect(addr).expect("the live view accepts connections");
    stream
        .set_read_timeout(Some(Duration::from_secs(30)))
        .unwrap();
    let mut request = url.into_client_request().unwrap();
    request
        .headers_mut()
        .insert("Sec-WebSocket-Protocol", subprotocol.parse().unwrap());
    let (socket, response) = tungstenite::client(request, stream).expect("handshake");
    assert_eq!(response.headers()["Sec-WebSocket-Protocol"], subprotocol);
    socket
}

/// `serverInfo` first, then every channel of `run.mcap` advertised, by channel id.
fn advertised(socket: &mut WebSocket<TcpStream>) -> BTreeMap<u64, Value> {
    let mut channels: BTreeMap<u64, Value> = BTreeMap::new();
    let mut first = true;
    let deadline = Instant::now() + Duration::from_secs(30);
    while channels.len() < rundir::MCAP_CHANNELS.len() {
        assert!(Instant::now() < deadline, "advertised {channels:?}");
        if let Message::Text(text) = socket.read().unwrap() {
            let message: Value = serde_json::from_str(&text).unwrap();
            if first {
                assert_eq!(message["op"], "serverInfo", "{message}");
                first = false;
            }
            if message["op"] == "advertise" {
                for c in message["channels"].as_array().unwrap() {
                    channels.insert(c["id"].as_u64().unwrap(), c.clone());
                }
            }
        }
    }
    channels
}

#[test]
fn live_view_serves_the_scene_and_lambda7_as_the_run_goes() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let mut child = Child(
        Command::new(env!("CARGO_BIN_EXE_swarm"))
            .args([
                "sim",
                CONFIG,
                "--duration",
                "8",
                "--live",
                "127.0.0.1:0",
                "--out",
            ])
            .arg(&out)
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .expect("spawn swarm sim"),
    );
    let (lines_tx, lines) = mpsc::channel();
    let stderr = child.0.stderr.take().unwrap();
    std::thread::spawn(move || {
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            let _ = lines_tx.send(line);
        }
    });
    let url = loop {
        let line = lines
            .recv_timeout(Duration::from_secs(60))
            .expect("swarm sim prints where the live view is");
        if let Some(rest) = line.split("live view on ").nth(1) {
            break rest.split_whitespace().next().unwrap().to_owned();
        }
    };
    // The crate's own subprotocol, and the spec's (which the rest of the test speaks).
    let mut sdk = connect(&url, "foxglove.sdk.v1");
    let sdk_channels = advertised(&mut sdk);
    let _ = sdk.close(None);
    let mut socket = connect(&url, "foxglove.websocket.v1");

    // serverInfo, then the channels advertised with run.mcap's schemas.
    let channels = advertised(&mut socket);
    assert_eq!(
        sdk_channels
            .values()
            .map(|c| &c["topic"])
            .collect::<Vec<_>>(),
        channels.values().map(|c| &c["topic"]).collect::<Vec<_>>()
    );
    let schemas = rundir::channel_schemas();
    for c in channels.values() {
        let own = schemas
            .iter()
            .find(|s| s.topic == c["topic"])
            .expect("a run.mcap topic");
        assert_eq!(c["encoding"], own.message_encoding.as_str());
        assert_eq!(c["schemaName"], own.schema_name.as_str());
        assert_eq!(c["schemaEncoding"], own.schema_encoding.as_str());
    }
    let id_of = |topic: &str| {
        *channels
            .iter()
            .find(|(_, c)| c["topic"] == topic)
            .expect("advertised")
            .0
    };
    let (scene_channel, rigidity_channel) = (id_of("/scene"), id_of("/rigidity"));
    socket
        .send(Message::text(
            json!({"op": "subscribe", "subscriptions": [
                {"id": 1, "channelId": scene_channel},
                {"id": 2, "channelId": rigidity_channel},
            ]})
            .to_string(),
        ))
        .unwrap();

    // Message data: opcode 1, subscription id (u32 LE), log time (u64 LE, ns), payload.
    let mut received: Vec<(u32, u64, Vec<u8>)> = Vec::new();
    let mut times = 0;
    let count =
        |received: &[(u32, u64, Vec<u8>)], id| received.iter().filter(|m| m.0 == id).count();
    let deadline = Instant::now() + Duration::from_secs(60);
    while count(&received, 1) < 5 || count(&received, 2) < 50 {
        assert!(
            Instant::now() < deadline,
            "{} scenes, {} rigidity messages",
            count(&received, 1),
            count(&received, 2)
        );
        match socket.read().expect("the run is still going") {
            Message::Binary(data) if data.first() == Some(&1) => received.push((
                u32::from_le_bytes(data[1..5].try_into().unwrap()),
                u64::from_le_bytes(data[5..13].try_into().unwrap()),
                data[13..].to_vec(),
            )),
            // Time: the run's simulated clock.
            Message::Binary(data) if data.first() == Some(&2) => times += 1,
            _ => {}
        }
    }
    assert!(times > 0, "the server broadcasts the simulated time");
    let _ = socket.close(None);

    for (id, time, payload) in &received {
        if *id == 1 {
            let scene: foxglove::messages::SceneUpdate =
                prost::Message::decode(&payload[..]).expect("a foxglove.SceneUpdate");
            let ids: Vec<&str> = scene.entities.iter().map(|e| e.id.as_str()).collect();
            assert_eq!(ids, ["robots", "obstacles", "links", "operators"]);
            assert_eq!(scene.entities[0].spheres.len(), 6, "six robots");
            assert!(!scene.entities[1].cylinders.is_empty(), "the pillars");
            assert!(
                scene.entities[2].lines[0].points.len() >= 2 * 12,
                "at least the 12 links of a rigid six"
            );
        } else {
            let rigidity: Value = serde_json::from_slice(payload).unwrap();
            let lambda7 = rigidity["lambda7"].as_f64().unwrap();
            assert!((rigidity["t"].as_f64().unwrap() * 1e9 - *time as f64).abs() < 1e3);
            assert!(lambda7 > 7.5 && lambda7 < 20.0, "λ7 {lambda7}");
            assert!(rigidity["edges"].as_u64().unwrap() >= 12);
            let hats = rigidity["lambda7_hat"].as_array().unwrap();
            assert_eq!(hats.len(), 6);
            // After the warm-up every agent's estimate is close to the true value.
            if rigidity["t"].as_f64().unwrap() > 3.0 {
                for hat in hats {
                    let hat = hat.as_f64().unwrap();
                    assert!(
                        (hat - lambda7).abs() < 0.2 * lambda7,
                        "λ̂7 {hat} vs {lambda7}"
                    );
                }
            }
            assert!(rigidity["e_lambda"].as_f64().unwrap().is_finite());
        }
    }

    let status = {
        let deadline = Instant::now() + Duration::from_secs(120);
        loop {
            if let Some(status) = child.0.try_wait().unwrap() {
                break status;
            }
            assert!(Instant::now() < deadline, "swarm sim did not end");
            std::thread::sleep(Duration::from_millis(50));
        }
    };
    assert!(status.success(), "{status}");

    // What the live client got is what run.mcap holds, byte for byte.
    let bytes = std::fs::read(out.join("run.mcap")).unwrap();
    let mut recorded: BTreeMap<(String, u64), Vec<u8>> = BTreeMap::new();
    for message in mcap::MessageStream::new(&bytes).unwrap() {
        let message = message.unwrap();
        recorded.insert(
            (message.channel.topic.clone(), message.log_time),
            message.data.into_owned(),
        );
    }
    for (id, time, payload) in &received {
        let topic = if *id == 1 { "/scene" } else { "/rigidity" };
        let in_file = recorded
            .get(&(topic.to_owned(), *time))
            .unwrap_or_else(|| panic!("{topic} at {time} ns not in run.mcap"));
        assert!(
            in_file == payload,
            "{topic} at {time} ns differs from run.mcap"
        );
    }
}

#[test]
fn live_refuses_a_bad_address_naming_it() {
    let out = Command::new(env!("CARGO_BIN_EXE_swarm"))
        .args(["sim", CONFIG, "--duration", "1", "--live", "localhost"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("'localhost'") && stderr.contains("--live") && stderr.contains("HOST:PORT"),
        "{stderr}"
    );
    let out = Command::new(env!("CARGO_BIN_EXE_swarm"))
        .args(["sim", CONFIG, "--duration", "1", "--live-speed", "2"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2), "--live-speed needs --live");
}
