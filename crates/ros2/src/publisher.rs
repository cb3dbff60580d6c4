//! The recorder's ROS 2 sink: every `/truth`, `/agents`, `/rigidity` and `/weights`
//! record the recorder writes becomes ROS 2 messages, published over a Zenoh session the
//! way an rmw_zenoh node publishes them (keys, liveliness tokens, CDR, attachments).
//!
//! Per robot `i` of namespace `ns`: `/<ns>/robot_<i>/pose` (`geometry_msgs/PoseStamped`,
//! the true position in frame `world`), `/<ns>/robot_<i>/velocity_command`
//! (`geometry_msgs/TwistStamped`, what its controller commands), and
//! `/<ns>/robot_<i>/lambda7_hat` (`std_msgs/Float64`, its estimate of λ7); for the team
//! `/<ns>/lambda7` (`std_msgs/Float64`, the true λ7), `/<ns>/edges`
//! (`visualization_msgs/MarkerArray`: the links as a line list coloured by weight, red for
//! weak to green, and the robots as spheres), `/tf` (`world` → `<ns>/robot_<i>`), and in a
//! run on simulated time `/clock`.
//!
//! In a run on the wall clock it also listens on `/<ns>/robot_<i>/operator_cmd_vel`
//! (`geometry_msgs/Twist`, what `teleop_twist_joy` sends) for every robot an operator
//! steers: the linear velocity of the latest message replaces that operator's scripted
//! input ([`OperatorTwists`]); a message for a robot no operator steers is refused with a
//! warning.
//!
//! Stamps are simulated time when the run's clock is simulated (lockstep, `swarm sim`; then
//! `/clock` carries it, for nodes started with `use_sim_time`), otherwise the wall clock.

use std::sync::{Arc, Mutex};
use std::time::{SystemTime, UNIX_EPOCH};

use serde::Deserialize;
use zenoh::Wait;

use crate::names::{Distro, Node, Qos, attachment};
use crate::operators::OperatorTwists;
use crate::types::{self, RosType};

#[derive(Debug, thiserror::Error)]
pub enum Ros2Error {
    #[error(
        "--ros2-namespace {0:?}: a ROS 2 name: letters, digits and '_', not starting with a digit"
    )]
    Namespace(String),
    #[error("--ros2-distro {0:?}: jazzy or humble")]
    Distro(String),
    #[error("--ros2-domain {0}: a ROS 2 domain id is 0 to 232")]
    Domain(u32),
    #[error("--ros2: cannot open a Zenoh session to the router at {router}: {reason}")]
    Open { router: String, reason: String },
    #[error("--ros2: cannot declare {what}: {reason}")]
    Declare { what: String, reason: String },
}

/// What `--ros2` was given.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Ros2Options {
    pub distro: Distro,
    pub domain: u32,
    /// The namespace of the run's topics, without slashes.
    pub namespace: String,
    /// The Zenoh endpoint of the router (rmw_zenoh's is `tcp/localhost:7447`).
    pub router: String,
}

/// One publisher: its topic, type and QoS.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TopicPlan {
    pub topic: String,
    pub ty: RosType,
    pub qos: Qos,
}

/// A topic of the run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Topic {
    Pose(usize),
    Command(usize),
    Lambda7Hat(usize),
    Lambda7,
    Edges,
    Tf,
    Clock,
}

impl Topic {
    /// Its publisher's place in [`topics`]: each robot's three, then the team's.
    fn index(self, robots: usize) -> usize {
        match self {
            Topic::Pose(i) => 3 * i,
            Topic::Command(i) => 3 * i + 1,
            Topic::Lambda7Hat(i) => 3 * i + 2,
            Topic::Lambda7 => 3 * robots,
            Topic::Edges => 3 * robots + 1,
            Topic::Tf => 3 * robots + 2,
            Topic::Clock => 3 * robots + 3,
        }
    }

    fn plan(self, ns: &str) -> TopicPlan {
        let (topic, ty, qos) = match self {
            Topic::Pose(i) => (
                format!("/{ns}/robot_{i}/pose"),
                types::POSE_STAMPED,
                Qos::DEFAULT,
            ),
            Topic::Command(i) => (
                format!("/{ns}/robot_{i}/velocity_command"),
                types::TWIST_STAMPED,
                Qos::DEFAULT,
            ),
            Topic::Lambda7Hat(i) => (
                format!("/{ns}/robot_{i}/lambda7_hat"),
                types::FLOAT64,
                Qos::DEFAULT,
            ),
            Topic::Lambda7 => (format!("/{ns}/lambda7"), types::FLOAT64, Qos::DEFAULT),
            Topic::Edges => (format!("/{ns}/edges"), types::MARKER_ARRAY, Qos::DEFAULT),
            Topic::Tf => ("/tf".to_owned(), types::TF_MESSAGE, Qos::TF),
            Topic::Clock => ("/clock".to_owned(), types::CLOCK, Qos::CLOCK),
        };
        TopicPlan { topic, ty, qos }
    }
}

fn all_topics(robots: usize, sim_clock: bool) -> impl Iterator<Item = Topic> {
    (0..robots)
        .flat_map(|i| [Topic::Pose(i), Topic::Command(i), Topic::Lambda7Hat(i)])
        .chain([Topic::Lambda7, Topic::Edges, Topic::Tf])
        .chain(sim_clock.then_some(Topic::Clock))
}

/// The topics of a team of `robots` in namespace `ns`, in the order their publishers are
/// declared (entity ids 1, 2, …; the node is 0).
pub fn topics(ns: &str, robots: usize, sim_clock: bool) -> Vec<TopicPlan> {
    all_topics(robots, sim_clock).map(|t| t.plan(ns)).collect()
}

/// A liveliness token of `session`, kept while the value lives.
pub(crate) fn declare_token(
    session: &zenoh::Session,
    key: String,
) -> Result<zenoh::liveliness::LivelinessToken, Ros2Error> {
    session
        .liveliness()
        .declare_token(key.clone())
        .wait()
        .map_err(|e| declare_error(&key, e))
}

pub(crate) fn declare_error(what: &str, e: zenoh::Error) -> Ros2Error {
    Ros2Error::Declare {
        what: what.to_owned(),
        reason: e.to_string(),
    }
}

struct Publisher {
    inner: zenoh::pubsub::Publisher<'static>,
    gid: [u8; 16],
    sequence: i64,
}

impl Publisher {
    fn put(&mut self, payload: Vec<u8>) {
        self.sequence += 1;
        let now = SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos() as i64);
        let att = attachment(self.sequence, now, &self.gid);
        if let Err(e) = self.inner.put(payload).attachment(att.to_vec()).wait() {
            tracing::debug!("ros2: a message was not sent: {e}");
        }
    }
}

#[derive(Deserialize)]
struct TruthIn {
    robots: Vec<RobotIn>,
}

#[derive(Deserialize)]
struct RobotIn {
    id: usize,
    position: types::Vector3,
}

#[derive(Deserialize)]
struct AgentsIn {
    agents: Vec<AgentIn>,
}

#[derive(Deserialize)]
struct AgentIn {
    id: usize,
    // null in the record when not a number.
    lambda7_hat: Option<f64>,
    command: Option<types::Vector3>,
}

#[derive(Deserialize)]
struct RigidityIn {
    lambda7: Option<f64>,
}

#[derive(Deserialize)]
struct WeightsIn {
    pairs: Vec<PairIn>,
}

#[derive(Deserialize)]
struct PairIn {
    u: usize,
    v: usize,
    w: f64,
}

struct State {
    publishers: Vec<Publisher>,
    positions: Vec<Option<types::Vector3>>,
    /// Added to simulated time to make a stamp: 0 on simulated time, else the wall clock
    /// at simulated time 0 (set by the first record).
    stamp_offset_ns: Option<i128>,
}

/// The sink: a Zenoh session, the node's and every publisher's liveliness tokens, and the
/// publishers. Dropping it undeclares them, so the node leaves `ros2 node list`.
pub struct Ros2Publisher {
    robots: usize,
    sim_clock: bool,
    namespace: String,
    state: Mutex<State>,
    operators: Arc<OperatorTwists>,
    // Dropped before the session: undeclared while it is open.
    _subscriber: Option<zenoh::pubsub::Subscriber<()>>,
    _tokens: Vec<zenoh::liveliness::LivelinessToken>,
    session: zenoh::Session,
}

impl Ros2Publisher {
    /// Opens the session to `options.router` and declares the node and the publishers of a
    /// team of `robots`. `sim_clock`: the run's time is simulated (stamps and `/clock`);
    /// otherwise the robots of `operated` take their operator's input from ROS 2.
    pub fn start(
        options: &Ros2Options,
        robots: usize,
        operated: &[usize],
        sim_clock: bool,
    ) -> Result<Self, Ros2Error> {
        if !cli_args::valid_ros2_name(&options.namespace) {
            return Err(Ros2Error::Namespace(options.namespace.clone()));
        }
        if options.domain > 232 {
            return Err(Ros2Error::Domain(options.domain));
        }
        let open = |reason: String| Ros2Error::Open {
            router: options.router.clone(),
            reason,
        };
        let mut config = zenoh::Config::default();
        // As an rmw_zenoh node: a peer that finds the others through the router.
        for (key, value) in [
            ("mode", "\"peer\"".to_owned()),
            ("connect/endpoints", format!("[{:?}]", options.router)),
            ("listen/endpoints", "[\"tcp/localhost:0\"]".to_owned()),
            ("scouting/multicast/enabled", "false".to_owned()),
        ] {
            config
                .insert_json5(key, &value)
                .map_err(|e| open(format!("config {key} = {value}: {e}")))?;
        }
        let session = zenoh::open(config)
            .wait()
            .map_err(|e| open(e.to_string()))?;
        let node = Node {
            distro: options.distro,
            domain: options.domain,
            session: session.zid().to_string(),
            id: 0,
            namespace: format!("/{}", options.namespace),
            name: "rigidswarm".to_owned(),
        };
        let mut tokens = vec![declare_token(&session, node.node_token())?];
        let zid = session.zid().to_le_bytes();
        let mut publishers = Vec::new();
        for (k, plan) in topics(&options.namespace, robots, sim_clock)
            .into_iter()
            .enumerate()
        {
            let entity = k as u32 + 1;
            let token = node.publisher_token(entity, &plan.topic, plan.ty, plan.qos);
            tokens.push(declare_token(&session, token)?);
            let key = node.topic_key(&plan.topic, plan.ty);
            let inner = session
                .declare_publisher(key.clone())
                .wait()
                .map_err(|e| declare_error(&key, e))?;
            // Unique per publisher of the session.
            let mut gid = zid;
            for (g, b) in gid[12..].iter_mut().zip(entity.to_le_bytes()) {
                *g ^= b;
            }
            publishers.push(Publisher {
                inner,
                gid,
                sequence: 0,
            });
        }
        let operators = Arc::new(OperatorTwists::new(robots));
        let subscriber = if sim_clock || operated.is_empty() {
            None
        } else {
            let first_entity = publishers.len() as u32 + 1;
            Some(crate::operators::subscribe(
                &session,
                &node,
                options,
                operated,
                first_entity,
                &operators,
                &mut tokens,
            )?)
        };
        Ok(Self {
            operators,
            _subscriber: subscriber,
            robots,
            sim_clock,
            namespace: options.namespace.clone(),
            state: Mutex::new(State {
                publishers,
                positions: vec![None; robots],
                stamp_offset_ns: None,
            }),
            _tokens: tokens,
            session,
        })
    }

    /// Waits up to `timeout` for the session to reach a router or a peer, so that what is
    /// published from the start reaches them; false if none answered.
    pub fn wait_for_a_peer(&self, timeout: std::time::Duration) -> bool {
        let start = std::time::Instant::now();
        loop {
            let info = self.session.info();
            if info.routers_zid().wait().next().is_some()
                || info.peers_zid().wait().next().is_some()
            {
                // The other side's subscriptions arrive just after the link.
                std::thread::sleep(std::time::Duration::from_millis(300));
                return true;
            }
            if start.elapsed() >= timeout {
                return false;
            }
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
    }

    /// The operators' inputs from ROS 2 (always `None` on simulated time).
    pub fn operator_inputs(&self) -> Arc<OperatorTwists> {
        self.operators.clone()
    }

    fn header(&self, state: &mut State, log_time_ns: u64, frame: &str) -> types::Header {
        let offset = *state.stamp_offset_ns.get_or_insert_with(|| {
            if self.sim_clock {
                0
            } else {
                let now = SystemTime::now()
                    .duration_since(UNIX_EPOCH)
                    .map_or(0, |d| d.as_nanos() as i128);
                now - log_time_ns as i128
            }
        });
        types::Header {
            stamp: types::Time::from_nanos(log_time_ns as i128 + offset),
            frame_id: frame.to_owned(),
        }
    }

    fn put(&self, state: &mut State, topic: Topic, payload: Vec<u8>) {
        state.publishers[topic.index(self.robots)].put(payload);
    }

    fn publish_truth(&self, state: &mut State, log_time_ns: u64, truth: TruthIn) {
        let header = self.header(state, log_time_ns, "world");
        let mut transforms = Vec::new();
        for r in truth.robots.iter().filter(|r| r.id < self.robots) {
            let position = r.position;
            state.positions[r.id] = Some(position);
            let pose = types::PoseStamped {
                header: header.clone(),
                pose: types::Pose {
                    position,
                    orientation: types::Quaternion::IDENTITY,
                },
            };
            self.put(state, Topic::Pose(r.id), types::to_cdr(&pose));
            transforms.push(types::TransformStamped {
                header: header.clone(),
                child_frame_id: format!("{}/robot_{}", self.namespace, r.id),
                transform: types::Transform {
                    translation: position,
                    rotation: types::Quaternion::IDENTITY,
                },
            });
        }
        self.put(
            state,
            Topic::Tf,
            types::to_cdr(&types::TfMessage { transforms }),
        );
    }

    fn publish_agents(&self, state: &mut State, log_time_ns: u64, agents: AgentsIn) {
        let header = self.header(state, log_time_ns, "world");
        for a in agents.agents.iter().filter(|a| a.id < self.robots) {
            if let Some(c) = a.command {
                let command = types::TwistStamped {
                    header: header.clone(),
                    twist: types::Twist {
                        linear: c,
                        angular: types::Vector3::default(),
                    },
                };
                self.put(state, Topic::Command(a.id), types::to_cdr(&command));
            }
            if let Some(hat) = a.lambda7_hat {
                self.put(
                    state,
                    Topic::Lambda7Hat(a.id),
                    types::to_cdr(&types::Float64 { data: hat }),
                );
            }
        }
    }

    fn publish_rigidity(&self, state: &mut State, log_time_ns: u64, rigidity: RigidityIn) {
        if let Some(lambda7) = rigidity.lambda7 {
            let data = types::to_cdr(&types::Float64 { data: lambda7 });
            self.put(state, Topic::Lambda7, data);
        }
        if self.sim_clock {
            let clock = types::Clock {
                clock: self.header(state, log_time_ns, "").stamp,
            };
            self.put(state, Topic::Clock, types::to_cdr(&clock));
        }
    }

    fn publish_edges(&self, state: &mut State, log_time_ns: u64, weights: WeightsIn) {
        let header = self.header(state, log_time_ns, "world");
        let mut points = Vec::new();
        let mut colors = Vec::new();
        for p in &weights.pairs {
            let (Some(Some(a)), Some(Some(b))) =
                (state.positions.get(p.u), state.positions.get(p.v))
            else {
                continue;
            };
            let w = p.w.clamp(0.0, 1.0) as f32;
            let color = types::ColorRgba {
                r: 1.0 - w,
                g: w,
                b: 0.0,
                a: 1.0,
            };
            points.extend([*a, *b]);
            colors.extend([color, color]);
        }
        let robots: Vec<types::Vector3> = state.positions.iter().flatten().copied().collect();
        let origin = types::Pose {
            position: types::Vector3::default(),
            orientation: types::Quaternion::IDENTITY,
        };
        let markers = [
            types::Marker {
                header: header.clone(),
                ns: "links".to_owned(),
                id: 0,
                kind: types::Marker::LINE_LIST,
                pose: origin,
                scale: types::Vector3 {
                    x: 0.03,
                    y: 0.0,
                    z: 0.0,
                },
                color: types::ColorRgba {
                    r: 0.0,
                    g: 1.0,
                    b: 0.0,
                    a: 1.0,
                },
                points,
                colors,
            },
            types::Marker {
                header,
                ns: "robots".to_owned(),
                id: 1,
                kind: types::Marker::SPHERE_LIST,
                pose: origin,
                scale: types::Vector3 {
                    x: 0.3,
                    y: 0.3,
                    z: 0.3,
                },
                color: types::ColorRgba {
                    r: 0.2,
                    g: 0.4,
                    b: 1.0,
                    a: 1.0,
                },
                points: robots,
                colors: Vec::new(),
            },
        ];
        self.put(state, Topic::Edges, types::marker_array_cdr(&markers));
    }
}

impl rundir::LiveSink for Ros2Publisher {
    fn publish(&self, topic: &str, log_time_ns: u64, payload: &[u8]) {
        let Ok(mut state) = self.state.lock() else {
            return;
        };
        let state = &mut *state;
        // A record that does not parse is the recorder's bug, not the run's: skip it.
        fn parse<T: for<'de> Deserialize<'de>>(payload: &[u8]) -> Option<T> {
            serde_json::from_slice(payload).ok()
        }
        match topic {
            "/truth" => parse(payload).map(|r| self.publish_truth(state, log_time_ns, r)),
            "/agents" => parse(payload).map(|r| self.publish_agents(state, log_time_ns, r)),
            "/rigidity" => parse(payload).map(|r| self.publish_rigidity(state, log_time_ns, r)),
            "/weights" => parse(payload).map(|r| self.publish_edges(state, log_time_ns, r)),
            _ => None,
        };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_topic_is_published_at_its_place_in_the_declared_order() {
        for (robots, sim_clock) in [(1, true), (4, false), (6, true)] {
            for (k, topic) in all_topics(robots, sim_clock).enumerate() {
                assert_eq!(topic.index(robots), k, "{topic:?}");
            }
        }
    }
}
