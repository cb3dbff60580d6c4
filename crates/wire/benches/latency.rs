//! One-way latency of an agent's state message to a neighbour (the runtime's path: its
//! services and QoS, conversion from and to the pipeline's state, the shared state
//! service's own-message filter, event wake-up) against two floors: a bare iceoryx2
//! publish-subscribe pair of the same payload with the same event wake-up (the same wait
//! strategy), and a bare pair that busy-polls instead of waiting (as iceoryx2's own
//! benchmarks do: the data path alone). Ping-pong between two processes; one-way = round
//! trip / 2. Rounds alternate between the paths so that all see the same machine load.
//! Prints p50/p99 and the ratios.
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
    /// The sender id this side puts in its messages; a message with it is its own.
    side: usize,
    _node: Node<Ipc>,
    publisher: Publisher<Ipc, StateMsg, ()>,
    subscriber: Subscriber<Ipc, StateMsg, ()>,
    notifier: Notifier<Ipc>,
    listener: Listener<Ipc>,
    convert: bool,
    /// Spin on the subscriber instead of waiting for the event (and notify nobody).
    poll: bool,
}

/// The three paths, in the order of the rounds.
#[derive(Clone, Copy, PartialEq)]
enum Path {
    Bare,
    Runtime,
    Poll,
}

impl Path {
    const ALL: [Path; 3] = [Path::Bare, Path::Runtime, Path::Poll];

    fn name(self) -> &'static str {
        match self {
            Path::Bare => "bare",
            Path::Runtime => "runtime",
            Path::Poll => "poll",
        }
    }

    fn parse(name: &str) -> Path {
        Path::ALL
            .into_iter()
            .find(|p| p.name() == name)
            .expect("bare, runtime or poll")
    }
}

/// The layout of the default scenario's states (six robots, 1 kHz).
fn codec() -> wire::StateCodec {
    wire::StateCodec::ideal(6, 1000.0, 6.0)
}

fn sample_state() -> AgentState {
    AgentState {
        tick: 7,
        position: Vec3::new(1.0, 2.0, 3.0),
        eigenvector: Vec3::new(0.1, 0.2, 0.3),
        estimates: messages::Estimates {
            consensus_z: [0.5; CHANNELS],
            consensus_w: [0.25; CHANNELS],
            lambda7_hat: 12.0,
            ..messages::Estimates::BOOT
        },
        ..AgentState::blank(1, 6)
    }
}

/// `side` 0 pings, 1 echoes.
fn ends(path: Path, side: usize, run_id: &str) -> Ends {
    let run = Run::new(run_id, 2).unwrap();
    let node = run
        .node(&wire::NodeRole::Tool(format!("bench-{side}")))
        .unwrap();
    let (out, back) = (side, 1 - side);
    if path == Path::Runtime {
        let states = run.states(&node).unwrap();
        Ends {
            side,
            publisher: states.publisher_builder().create().unwrap(),
            subscriber: states.subscriber_builder().create().unwrap(),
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
            poll: false,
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
            side,
            publisher: pubsub(out).publisher_builder().create().unwrap(),
            subscriber: pubsub(back).subscriber_builder().create().unwrap(),
            notifier: event(back).notifier_builder().create().unwrap(),
            listener: event(out).listener_builder().create().unwrap(),
            _node: node,
            convert: false,
            poll: path == Path::Poll,
        }
    }
}

impl Ends {
    fn send(&self, mut msg: StateMsg) {
        let msg = if self.convert {
            let mut state = msg.to_state(&codec()).expect("a state of this bench");
            state.id = self.side;
            StateMsg::from_state(&state, msg.tick, &codec())
        } else {
            msg.id = self.side as u32;
            msg
        };
        self.publisher.send_copy(msg).unwrap();
        if !self.poll {
            self.notifier.notify().unwrap();
        }
    }

    fn receive(&self) -> StateMsg {
        loop {
            if let Some(sample) = self.subscriber.receive().unwrap() {
                let msg = *sample;
                // The runtime's state service carries this side's own messages too.
                if msg.id as usize == self.side {
                    continue;
                }
                if self.convert {
                    std::hint::black_box(msg.to_state(&codec()).expect("a state of this bench"));
                }
                return msg;
            }
            if self.poll {
                std::hint::spin_loop();
            } else {
                wire::wait(&self.listener, Duration::from_secs(5)).unwrap();
            }
        }
    }
}

fn echo(path: Path, run_id: &str) {
    let e = ends(path, 1, run_id);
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
        echo(Path::parse(&args[2]), &args[3]);
        return;
    }
    let run_id = format!("bench-{}", std::process::id());
    let mut results = [Vec::new(), Vec::new(), Vec::new()];
    let mut children = Vec::new();
    let mut pings = Vec::new();
    for (k, path) in Path::ALL.into_iter().enumerate() {
        let id = format!("{run_id}-{k}");
        children.push(
            Command::new(std::env::current_exe().unwrap())
                .args(["--echo", path.name(), &id])
                .stdout(Stdio::null())
                .spawn()
                .unwrap(),
        );
        pings.push(ends(path, 0, &id));
    }
    std::thread::sleep(Duration::from_millis(300));
    let msg = StateMsg::from_state(&sample_state(), 1, &codec());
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
    let (poll50, poll99) = stats(&mut results[2]);
    println!(
        "one-way latency, StateMsg ({} bytes), {} samples each, rounds interleaved:",
        std::mem::size_of::<StateMsg>(),
        ROUNDS * PER_ROUND
    );
    println!("  bare iceoryx2 pub-sub + event:     p50 {bare50:.1} us  p99 {bare99:.1} us");
    println!("  bare iceoryx2 pub-sub, busy-poll:  p50 {poll50:.1} us  p99 {poll99:.1} us");
    println!("  agent state path (runtime):        p50 {rt50:.1} us  p99 {rt99:.1} us");
    println!(
        "  ratio runtime/bare (same strategy): p50 {:.2}x  p99 {:.2}x",
        rt50 / bare50,
        rt99 / bare99
    );
    println!(
        "  ratio runtime/busy-poll:            p50 {:.2}x  p99 {:.2}x (the event wake-up's cost)",
        rt50 / poll50,
        rt99 / poll99
    );
    // The nodes must be gone before the runs' domains can be closed.
    drop(pings);
    for k in 0..Path::ALL.len() {
        let run = Run::new(&format!("{run_id}-{k}"), 2).unwrap();
        let left = wire::close_run(run.config(), &run.prefix()).unwrap();
        assert!(left.is_empty(), "left behind: {left:?}");
    }
}
