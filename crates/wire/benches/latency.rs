//! One-way latency of an agent's state message to a neighbour (the runtime's path: its
//! services and QoS, conversion from and to the pipeline's state, event wake-up) against
//! a bare iceoryx2 publish-subscribe pair of the same payload with the same event wake-up.
//! Ping-pong between two processes; one-way = round trip / 2. Rounds alternate between
//! the two paths so that both see the same machine load. Prints p50/p99 and the ratio.
//!
//!     cargo bench -p wire --bench latency

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use messages::Vec3;
use messages::{AgentState, CHANNELS};
use wire::{Ipc, Run, StateMsg};

const ROUNDS: usize = 10;
const PER_ROUND: usize = 2000;

struct Ends {
    _node: Node<Ipc>,
    publisher: Publisher<Ipc, StateMsg, ()>,
    subscriber: Subscriber<Ipc, StateMsg, ()>,
    notifier: Notifier<Ipc>,
    listener: Listener<Ipc>,
    convert: bool,
}

fn sample_state() -> AgentState {
    AgentState {
        tick: 7,
        position: Vec3::new(1.0, 2.0, 3.0),
        eigenvector: Vec3::new(0.1, 0.2, 0.3),
        consensus_z: [0.5; CHANNELS],
        consensus_w: [0.25; CHANNELS],
        lambda7_hat: 12.0,
        ..AgentState::blank(1, messages::MAX_TEAM)
    }
}

/// `side` 0 pings, 1 echoes. `runtime` selects the agent path or the bare pair.
fn ends(runtime: bool, side: usize, run_id: &str) -> Ends {
    let run = Run::new(run_id, 2).unwrap();
    let node = run.node(&format!("bench-{side}")).unwrap();
    let (out, back) = (side, 1 - side);
    if runtime {
        Ends {
            publisher: run
                .state(&node, out)
                .unwrap()
                .publisher_builder()
                .create()
                .unwrap(),
            subscriber: run
                .state(&node, back)
                .unwrap()
                .subscriber_builder()
                .create()
                .unwrap(),
            notifier: run
                .agent_wake(&node, back)
                .unwrap()
                .notifier_builder()
                .create()
                .unwrap(),
            listener: run
                .agent_wake(&node, out)
                .unwrap()
                .listener_builder()
                .create()
                .unwrap(),
            _node: node,
            convert: true,
        }
    } else {
        let name = |s: String| ServiceName::new(&s).unwrap();
        let pubsub = |i: usize| {
            node.service_builder(&name(format!("bare/{i}/data")))
                .publish_subscribe::<StateMsg>()
                .open_or_create()
                .unwrap()
        };
        let event = |i: usize| {
            node.service_builder(&name(format!("bare/{i}/event")))
                .event()
                .open_or_create()
                .unwrap()
        };
        Ends {
            publisher: pubsub(out).publisher_builder().create().unwrap(),
            subscriber: pubsub(back).subscriber_builder().create().unwrap(),
            notifier: event(back).notifier_builder().create().unwrap(),
            listener: event(out).listener_builder().create().unwrap(),
            _node: node,
            convert: false,
        }
    }
}

impl Ends {
    fn send(&self, msg: StateMsg) {
        let msg = if self.convert {
            StateMsg::from_state(&msg.to_state(), msg.tick)
        } else {
            msg
        };
        self.publisher.send_copy(msg).unwrap();
        self.notifier.notify().unwrap();
    }

    fn receive(&self) -> StateMsg {
        loop {
            if let Some(sample) = self.subscriber.receive().unwrap() {
                let msg = *sample;
                if self.convert {
                    std::hint::black_box(msg.to_state());
                }
                return msg;
            }
            wire::wait(&self.listener, Duration::from_secs(5)).unwrap();
        }
    }
}

fn echo(runtime: bool, run_id: &str) {
    let e = ends(runtime, 1, run_id);
    loop {
        let msg = e.receive();
        if msg.tick < 0 {
            return;
        }
        e.send(msg);
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.len() >= 4 && args[1] == "--echo" {
        echo(args[2] == "runtime", &args[3]);
        return;
    }
    let run_id = format!("bench-{}", std::process::id());
    let mut results = [Vec::new(), Vec::new()];
    let mut children = Vec::new();
    let mut pings = Vec::new();
    for (k, runtime) in [false, true].into_iter().enumerate() {
        let id = format!("{run_id}-{k}");
        children.push(
            Command::new(std::env::current_exe().unwrap())
                .args(["--echo", if runtime { "runtime" } else { "bare" }, &id])
                .stdout(Stdio::null())
                .spawn()
                .unwrap(),
        );
        pings.push(ends(runtime, 0, &id));
    }
    std::thread::sleep(Duration::from_millis(300));
    let msg = StateMsg::from_state(&sample_state(), 1);
    for _ in 0..ROUNDS {
        for (k, ping) in pings.iter().enumerate() {
            for _ in 0..PER_ROUND {
                let t0 = Instant::now();
                ping.send(msg);
                ping.receive();
                results[k].push(t0.elapsed().as_secs_f64() * 1e6 / 2.0);
            }
        }
    }
    for ping in &pings {
        let mut stop = msg;
        stop.tick = -5;
        ping.send(stop);
    }
    for mut c in children {
        let _ = c.wait();
    }
    let stats = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        (v[v.len() / 2], v[v.len() * 99 / 100])
    };
    let (bare50, bare99) = stats(&mut results[0]);
    let (rt50, rt99) = stats(&mut results[1]);
    println!(
        "one-way latency, StateMsg ({} bytes), {} samples each, rounds interleaved:",
        std::mem::size_of::<StateMsg>(),
        ROUNDS * PER_ROUND
    );
    println!("  bare iceoryx2 pub-sub + event: p50 {bare50:.1} us  p99 {bare99:.1} us");
    println!("  agent state path (runtime):    p50 {rt50:.1} us  p99 {rt99:.1} us");
    println!(
        "  ratio runtime/bare:            p50 {:.2}x  p99 {:.2}x",
        rt50 / bare50,
        rt99 / bare99
    );
    // The nodes must be gone before the runs' domains can be closed.
    drop(pings);
    for k in 0..2 {
        let run = Run::new(&format!("{run_id}-{k}"), 2).unwrap();
        let left = wire::close_run(run.config(), &run.prefix()).unwrap();
        assert!(left.is_empty(), "left behind: {left:?}");
    }
}
