//! One tick's exchange of a run, world-sim ↔ one agent, on one host (iceoryx2 only) and
//! across two hosts (two iceoryx2 domains joined by two bridges over Zenoh on the
//! loopback interface), in one run with the rounds interleaved so that both see the same
//! machine load.
//!
//! The main process plays world-sim with the runtime's own ports (`WorldPorts`): it sends
//! agent 1's measurements and waits for its command. An echo process plays agent 1
//! (`AgentPorts`): on each measurement it publishes its state, stamped with the
//! system-wide monotonic clock, then its command, as an agent does. Printed: the one-way
//! latency of the agent's state (the stamp against the clock on arrival) and half the
//! exchange's round trip, p50 and p99, and the ratios bridged / same host.
//!
//! Both bridges run as threads of the main process (each with its own Zenoh session and
//! iceoryx2 nodes, as two processes would have); the echo is a process of its own per
//! domain.
//!
//! A second pair of bridges carries the same exchange over QUIC with mutual TLS, for
//! its cost against TCP.
//!
//!     cargo bench -p bridge --bench latency

use std::process::{Command, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use wire::{AgentPorts, End, Mode, Run, SenseMsg, StateMsg, WorldPorts};

const ROUNDS: usize = 10;
const PER_ROUND: usize = 1000;
const TEAM: usize = 2;
const AGENT: usize = 1;

fn monotonic_ns() -> i64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes the timespec it is given.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec * 1_000_000_000 + ts.tv_nsec
}

/// Microseconds of the monotonic clock, wrapped to what a state's `u32` tick carries.
const STAMP_WRAP: i64 = u32::MAX as i64 - 1;

fn stamp_us() -> i64 {
    (monotonic_ns() / 1000) % STAMP_WRAP
}

/// Agent 1 in `domain`: a state (stamped) and a command for every measurement.
fn echo(run_id: &str, domain: &str) {
    let run = Run::in_domain(run_id, Some(domain), TEAM).unwrap();
    let ports = AgentPorts::open(&run, AGENT, TEAM).unwrap();
    let codec = wire::StateCodec::ideal(TEAM, 1000.0, 6.0);
    let blank = messages::AgentState::blank(AGENT, TEAM);
    loop {
        wire::wait(&ports.wake, Duration::from_secs(10)).unwrap();
        while let Some(sense) = ports.sense.receive().unwrap() {
            if sense.end_reason().is_some() {
                return;
            }
            // The stamp is the tick the compact state carries across the bridge.
            ports
                .send_state(StateMsg::from_state(&blank, stamp_us(), &codec))
                .unwrap();
            ports
                .send_command(wire::CmdMsg::new(
                    AGENT,
                    sense.tick,
                    &messages::Vec3::zeros(),
                    Mode::Lockstep,
                    0,
                ))
                .unwrap();
        }
    }
}

/// World-sim's side of one domain.
struct World {
    ports: WorldPorts,
    tick: i64,
}

impl World {
    /// One exchange: (state one-way µs, round trip / 2 µs).
    fn exchange(&mut self) -> (f64, f64) {
        self.tick += 1;
        let mut sense = SenseMsg::end(self.tick, End::RunEnded);
        sense.shutdown = 0;
        let link = &self.ports.agents[AGENT];
        let t0 = Instant::now();
        link.sense.send_copy(sense).unwrap();
        link.wake.notify().unwrap();
        let mut state_us = None;
        loop {
            while let Some(state) = self.ports.states.receive().unwrap() {
                if state.id as usize == AGENT {
                    state_us = Some((stamp_us() - state.tick).rem_euclid(STAMP_WRAP) as f64);
                }
            }
            let mut answered = false;
            while let Some(cmd) = link.cmd.receive().unwrap() {
                answered |= cmd.tick == self.tick;
            }
            if answered {
                let half_trip = t0.elapsed().as_secs_f64() * 1e6 / 2.0;
                // The state went out before the command: it is in.
                while let Some(state) = self.ports.states.receive().unwrap() {
                    if state.id as usize == AGENT {
                        state_us = Some((stamp_us() - state.tick).rem_euclid(STAMP_WRAP) as f64);
                    }
                }
                return (state_us.expect("state before command"), half_trip);
            }
            wire::wait(&self.ports.listener, Duration::from_secs(10)).unwrap();
        }
    }

    fn end(&self) {
        let link = &self.ports.agents[AGENT];
        link.sense
            .send_copy(SenseMsg::end(self.tick, End::RunEnded))
            .unwrap();
        link.wake.notify().unwrap();
    }
}

fn quantiles(v: &mut [f64]) -> (f64, f64) {
    v.sort_by(f64::total_cmp);
    (v[v.len() / 2], v[v.len() * 99 / 100])
}

/// The four bridges: "a" ⇄ "b" over TCP, "c" ⇄ "d" over QUIC with mutual TLS (its
/// certificates made in `certs`).
fn start_bridges(
    run_id: &str,
    certs: &std::path::Path,
    stop: &Arc<AtomicBool>,
) -> Vec<std::thread::JoinHandle<Result<bridge::BridgeEnd, bridge::BridgeError>>> {
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let udp_port = std::net::UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let quic = format!("quic/127.0.0.1:{udp_port}");
    // Domain "a": world-sim here, agent 1 remote. Domain "b": agent 1. Domain "s": both,
    // no bridge. Domains "c" and "d" as "a" and "b", over QUIC with mutual TLS.
    let hosts = [
        bridge::tls::HostSpec::parse("c").unwrap(),
        bridge::tls::HostSpec::parse("d").unwrap(),
    ];
    bridge::tls::generate(certs, &hosts, true).unwrap();
    let tls = |host: &str| Some(bridge::TlsFiles::in_dir(certs, host).unwrap());
    let run = |domain: &str| Run::in_domain(run_id, Some(domain), TEAM).unwrap();
    [
        (
            "a",
            vec![0],
            true,
            bridge::Endpoint::Listen(endpoint.clone()),
        ),
        ("b", vec![AGENT], false, bridge::Endpoint::Connect(endpoint)),
        ("c", vec![0], true, bridge::Endpoint::Listen(quic.clone())),
        ("d", vec![AGENT], false, bridge::Endpoint::Connect(quic)),
    ]
    .into_iter()
    .map(|(host, agents, world_here, endpoint)| {
        let tls = if matches!(&endpoint, bridge::Endpoint::Listen(e) | bridge::Endpoint::Connect(e) if e.starts_with("quic/")) {
            tls(host)
        } else {
            None
        };
        let options = bridge::BridgeOptions {
            run: run(host),
            n: TEAM,
            codec: wire::StateCodec::ideal(TEAM, 1000.0, 6.0),
            host: host.to_owned(),
            agents,
            world_here,
            endpoint,
            roster: None,
            tls,
        };
        let stop = stop.clone();
        std::thread::spawn(move || bridge::serve(&options, stop))
    })
    .collect()
}

/// The quantiles of each path, and their ratios.
fn print_report(state_us: &mut [Vec<f64>; 3], half_trip_us: &mut [Vec<f64>; 3]) {
    let (s50, s99) = quantiles(&mut state_us[0]);
    let (b50, b99) = quantiles(&mut state_us[1]);
    let (sh50, sh99) = quantiles(&mut half_trip_us[0]);
    let (bh50, bh99) = quantiles(&mut half_trip_us[1]);
    let (q50, q99) = quantiles(&mut state_us[2]);
    let (qh50, qh99) = quantiles(&mut half_trip_us[2]);
    println!(
        "world-sim <-> agent exchange, {} samples each, rounds interleaved (StateMsg {} bytes, SenseMsg {} bytes):",
        ROUNDS * PER_ROUND,
        size_of::<StateMsg>(),
        size_of::<SenseMsg>()
    );
    println!("  state one-way, same host (iceoryx2):       p50 {s50:8.1} us  p99 {s99:8.1} us");
    println!("  state one-way, two hosts (bridge, Zenoh):  p50 {b50:8.1} us  p99 {b99:8.1} us");
    println!("  round trip / 2, same host:                 p50 {sh50:8.1} us  p99 {sh99:8.1} us");
    println!("  round trip / 2, two hosts:                 p50 {bh50:8.1} us  p99 {bh99:8.1} us");
    println!("  state one-way, two hosts (QUIC, mTLS):     p50 {q50:8.1} us  p99 {q99:8.1} us");
    println!("  round trip / 2, two hosts (QUIC, mTLS):    p50 {qh50:8.1} us  p99 {qh99:8.1} us");
    println!(
        "  ratio two hosts / same host, state one-way: p50 {:.1}x  p99 {:.1}x",
        b50 / s50,
        b99 / s99
    );
    println!(
        "  ratio QUIC with mutual TLS / TCP, state one-way: p50 {:.1}x  p99 {:.1}x",
        q50 / b50,
        q99 / b99
    );
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.len() >= 4 && args[1] == "--echo" {
        echo(&args[2], &args[3]);
        return;
    }
    let run_id = format!("bbench-{}", std::process::id());
    let certs = std::env::temp_dir().join(format!("{run_id}-certs"));
    let run = |domain: &str| Run::in_domain(&run_id, Some(domain), TEAM).unwrap();
    let stop = Arc::new(AtomicBool::new(false));
    let bridges = start_bridges(&run_id, &certs, &stop);
    let mut worlds: Vec<World> = ["s", "a", "c"]
        .iter()
        .map(|d| World {
            ports: WorldPorts::open(&run(d), TEAM).unwrap(),
            tick: 0,
        })
        .collect();
    let mut children: Vec<_> = ["s", "b", "d"]
        .iter()
        .map(|d| {
            Command::new(std::env::current_exe().unwrap())
                .args(["--echo", &run_id, d])
                .stdout(Stdio::null())
                .spawn()
                .unwrap()
        })
        .collect();
    // The bridges announce the echo's node (every 100 ms) before its messages go out.
    std::thread::sleep(Duration::from_millis(1500));
    for world in &mut worlds {
        for _ in 0..100 {
            world.exchange();
        }
    }
    let mut state_us = [Vec::new(), Vec::new(), Vec::new()];
    let mut half_trip_us = [Vec::new(), Vec::new(), Vec::new()];
    for _ in 0..ROUNDS {
        for (k, world) in worlds.iter_mut().enumerate() {
            for _ in 0..PER_ROUND {
                let (state, half) = world.exchange();
                state_us[k].push(state);
                half_trip_us[k].push(half);
            }
        }
    }
    for world in &worlds {
        world.end();
    }
    for child in &mut children {
        let _ = child.wait();
    }
    print_report(&mut state_us, &mut half_trip_us);
    stop.store(true, Ordering::Relaxed);
    for b in bridges {
        b.join().unwrap().unwrap();
    }
    drop(worlds);
    let _ = std::fs::remove_dir_all(&certs);
    for d in ["s", "a", "b", "c", "d"] {
        let run = run(d);
        let left = wire::close_run(run.config(), &run.prefix()).unwrap();
        assert!(left.is_empty(), "left behind: {left:?}");
    }
}
