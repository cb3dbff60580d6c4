//! `run.mcap`: the run's data as MCAP with JSON-schema channels (what the CSVs hold) and a
//! `foxglove.SceneUpdate` channel (Foxglove's protobuf schema) that Foxglove's 3D panel
//! draws: robots as spheres, obstacles, and links as lines coloured by weight from red (almost disconnected) to
//! green (fully connected), as the paper's Fig. 6. Timestamps are simulated time.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use foxglove::messages::{
    ArrowPrimitive, Color, CubePrimitive, CylinderPrimitive, LinePrimitive, Point3, Pose,
    Quaternion, SceneEntity, SceneUpdate, SpherePrimitive, Vector3,
};
use serde::Serialize;
use serde_json::{Value, json};

use crate::RunDirError;

/// The 3D scene's topic and schema name (Foxglove's).
pub const SCENE_TOPIC: &str = "/scene";
const SCENE_SCHEMA: &str = "foxglove.SceneUpdate";

/// Topics of `run.mcap`, with the schema name of each.
pub const MCAP_CHANNELS: [(&str, &str); 6] = [
    ("/rigidity", "rigidswarm.Rigidity"),
    ("/truth", "rigidswarm.Truth"),
    ("/agents", "rigidswarm.Agents"),
    ("/weights", "rigidswarm.Weights"),
    ("/events", "rigidswarm.Event"),
    (SCENE_TOPIC, SCENE_SCHEMA),
];

fn number() -> Value {
    json!({"type": "number"})
}

fn vector3() -> Value {
    json!({"type": "object", "properties": {"x": number(), "y": number(), "z": number()}, "required": ["x", "y", "z"]})
}

fn array_of(items: Value) -> Value {
    json!({"type": "array", "items": items})
}

fn object(properties: Value, required: &[&str]) -> Value {
    json!({"type": "object", "properties": properties, "required": required})
}

/// JSON Schemas of the project's channels.
fn own_schema(name: &str) -> Value {
    let t = json!({"type": "number", "description": "simulated time, s"});
    match name {
        "rigidswarm.Rigidity" => object(
            json!({"t": t, "lambda7": number(), "lambda8": number(), "lambda_gap": number(), "edges": {"type": "integer"},
                   "e_lambda": number(), "e_lambda_rel": number(), "lambda7_hat": array_of(json!({"type": ["number", "null"]})), "lambda8_hat": array_of(json!({"type": ["number", "null"]}))}),
            &["t", "lambda7", "lambda8", "edges", "lambda7_hat"],
        ),
        "rigidswarm.Truth" => object(
            json!({"t": t, "robots": array_of(object(json!({"id": {"type": "integer"}, "reference": vector3(), "position": vector3(), "velocity": vector3()}), &["id", "reference", "position", "velocity"]))}),
            &["t", "robots"],
        ),
        "rigidswarm.Agents" => object(
            json!({"t": t, "agents": array_of(object(json!({"id": {"type": "integer"}, "position_hat": vector3(), "eigenvector_hat": vector3(), "lambda7_hat": number(), "command": vector3()}), &["id"]))}),
            &["t", "agents"],
        ),
        "rigidswarm.Weights" => object(
            json!({"t": t, "pairs": array_of(object(json!({"u": {"type": "integer"}, "v": {"type": "integer"}, "w": number(), "alpha": number(), "beta": number(), "gamma_range": number(), "gamma_los": number()}), &["u", "v", "w"]))}),
            &["t", "pairs"],
        ),
        "rigidswarm.Event" => object(
            json!({"t": t, "event": {"type": "string"}, "subject": {"type": "string"}, "detail": {"type": "string"}}),
            &["t", "event", "subject", "detail"],
        ),
        _ => unreachable!("unknown schema {name}"),
    }
}

/// Every channel of `run.mcap` and of the live view, with its schema: the project's own as
/// JSON Schema (JSON messages), the 3D scene as Foxglove's own `foxglove.SceneUpdate`
/// protobuf schema from the `foxglove` crate (protobuf messages), so that Foxglove draws a
/// recorded run and a live one alike.
#[derive(Debug, Clone)]
pub struct ChannelSchema {
    pub topic: &'static str,
    pub schema_name: String,
    /// `jsonschema` or `protobuf`.
    pub schema_encoding: String,
    pub schema_data: Vec<u8>,
    /// `json` or `protobuf`.
    pub message_encoding: String,
}

/// The channels of [`MCAP_CHANNELS`] with their schemas.
pub fn channel_schemas() -> Vec<ChannelSchema> {
    MCAP_CHANNELS
        .iter()
        .map(|&(topic, name)| {
            if name == SCENE_SCHEMA {
                let schema = <SceneUpdate as foxglove::Encode>::get_schema()
                    .expect("foxglove's messages carry their schema");
                ChannelSchema {
                    topic,
                    schema_name: schema.name,
                    schema_encoding: schema.encoding,
                    schema_data: schema.data.into_owned(),
                    message_encoding: <SceneUpdate as foxglove::Encode>::get_message_encoding(),
                }
            } else {
                ChannelSchema {
                    topic,
                    schema_name: name.to_owned(),
                    schema_encoding: "jsonschema".to_owned(),
                    schema_data: own_schema(name).to_string().into_bytes(),
                    message_encoding: "json".to_owned(),
                }
            }
        })
        .collect()
}

/// Where the recorder mirrors every message it writes to `run.mcap`, as it writes it: the
/// live view (`--live`). Called from the recorder's writer thread, never from the loop.
pub trait LiveSink: Send + Sync {
    /// One message of `topic` ([`MCAP_CHANNELS`]), encoded as its channel says, at
    /// simulated time `log_time_ns`.
    fn publish(&self, topic: &str, log_time_ns: u64, payload: &[u8]);
}

/// The sinks of `sinks` that are there as one: `None` if none is, the sink itself if one
/// is, else a sink handing every message to each in turn.
pub fn combine_sinks(
    sinks: impl IntoIterator<Item = Option<Arc<dyn LiveSink>>>,
) -> Option<Arc<dyn LiveSink>> {
    let mut sinks: Vec<Arc<dyn LiveSink>> = sinks.into_iter().flatten().collect();
    match sinks.len() {
        0 => None,
        1 => sinks.pop(),
        _ => Some(Arc::new(Sinks(sinks))),
    }
}

struct Sinks(Vec<Arc<dyn LiveSink>>);

impl LiveSink for Sinks {
    fn publish(&self, topic: &str, log_time_ns: u64, payload: &[u8]) {
        for sink in &self.0 {
            sink.publish(topic, log_time_ns, payload);
        }
    }
}

pub struct McapLog {
    path: PathBuf,
    writer: mcap::Writer<BufWriter<File>>,
    channels: BTreeMap<&'static str, u16>,
    sequence: u32,
    buffer: Vec<u8>,
    live: Option<Arc<dyn LiveSink>>,
}

impl McapLog {
    pub fn create(dir: &Path, live: Option<Arc<dyn LiveSink>>) -> Result<Self, RunDirError> {
        let path = dir.join("run.mcap");
        let fail = |e: mcap::McapError| RunDirError::Mcap {
            path: dir.join("run.mcap"),
            reason: e.to_string(),
        };
        let file = File::create(&path).map_err(|source| RunDirError::Io {
            path: path.clone(),
            source,
        })?;
        let mut writer = mcap::WriteOptions::new()
            .compression(None)
            .profile("")
            .library(concat!("rigidswarm ", env!("CARGO_PKG_VERSION")))
            .create(BufWriter::with_capacity(1 << 22, file))
            .map_err(fail)?;
        let mut channels = BTreeMap::new();
        for c in channel_schemas() {
            let schema_id = writer
                .add_schema(&c.schema_name, &c.schema_encoding, &c.schema_data)
                .map_err(fail)?;
            let channel = writer
                .add_channel(schema_id, c.topic, &c.message_encoding, &BTreeMap::new())
                .map_err(fail)?;
            channels.insert(c.topic, channel);
        }
        Ok(Self {
            path,
            writer,
            channels,
            sequence: 0,
            buffer: Vec::with_capacity(16 * 1024),
            live,
        })
    }

    /// One message on `topic` at simulated time `time` (s), serialized as JSON.
    pub fn write<T: Serialize>(
        &mut self,
        topic: &str,
        time: f64,
        message: &T,
    ) -> Result<(), RunDirError> {
        self.buffer.clear();
        serde_json::to_writer(&mut self.buffer, message).expect("messages serialize");
        self.write_buffer(topic, time)
    }

    /// The 3D scene at simulated time `time` (s), as protobuf.
    pub fn write_scene(&mut self, time: f64, scene: &SceneUpdate) -> Result<(), RunDirError> {
        self.buffer.clear();
        foxglove::Encode::encode(scene, &mut self.buffer).expect("a Vec grows as needed");
        self.write_buffer(SCENE_TOPIC, time)
    }

    fn write_buffer(&mut self, topic: &str, time: f64) -> Result<(), RunDirError> {
        let channel_id = self.channels[topic];
        let nanos = nanos(time);
        self.sequence += 1;
        let header = mcap::records::MessageHeader {
            channel_id,
            sequence: self.sequence,
            log_time: nanos,
            publish_time: nanos,
        };
        self.writer
            .write_to_known_channel(&header, &self.buffer)
            .map_err(|e| RunDirError::Mcap {
                path: self.path.clone(),
                reason: e.to_string(),
            })?;
        if let Some(live) = &self.live {
            live.publish(topic, nanos, &self.buffer);
        }
        Ok(())
    }

    /// Writes the summary section; the file is complete after this.
    pub fn finish(&mut self) -> Result<(), RunDirError> {
        self.writer.finish().map_err(|e| RunDirError::Mcap {
            path: self.path.clone(),
            reason: e.to_string(),
        })?;
        Ok(())
    }
}

fn nanos(time: f64) -> u64 {
    (time.max(0.0) * 1e9).round() as u64
}

// The records, one type per channel of `run.mcap` (`…Record`, apart from the `…Msg` types
// that go over the wire), typed: serialising them is several times cheaper than JSON value
// trees.

#[derive(Serialize, Clone, Copy)]
pub struct V3 {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

impl From<&rigidity::Vec3> for V3 {
    fn from(v: &rigidity::Vec3) -> Self {
        Self {
            x: v.x,
            y: v.y,
            z: v.z,
        }
    }
}

#[derive(Serialize)]
pub struct RigidityRecord<'a> {
    pub t: f64,
    pub lambda7: f64,
    pub lambda8: f64,
    pub lambda_gap: f64,
    pub edges: usize,
    pub e_lambda: f64,
    pub e_lambda_rel: f64,
    pub lambda7_hat: &'a [Option<f64>],
    pub lambda8_hat: &'a [Option<f64>],
}

#[derive(Serialize)]
pub struct RobotRecord {
    pub id: usize,
    pub reference: V3,
    pub position: V3,
    pub velocity: V3,
}

#[derive(Serialize)]
pub struct TruthRecord<'a> {
    pub t: f64,
    pub robots: &'a [RobotRecord],
}

#[derive(Serialize)]
pub struct AgentRecord {
    pub id: usize,
    pub position_hat: V3,
    pub eigenvector_hat: V3,
    pub lambda7_hat: f64,
    pub command: V3,
}

#[derive(Serialize)]
pub struct AgentsRecord<'a> {
    pub t: f64,
    pub agents: &'a [AgentRecord],
}

#[derive(Serialize)]
pub struct PairRecord {
    pub u: usize,
    pub v: usize,
    pub w: f64,
    pub alpha: f64,
    pub beta: f64,
    pub gamma_range: f64,
    pub gamma_los: f64,
}

#[derive(Serialize)]
pub struct WeightsRecord<'a> {
    pub t: f64,
    pub pairs: &'a [PairRecord],
}

#[derive(Serialize)]
pub struct EventRecord<'a> {
    pub t: f64,
    pub event: &'a str,
    pub subject: &'a str,
    pub detail: &'a str,
}

// foxglove.SceneUpdate, with the primitives used here.

fn v3(p: &rigidity::Vec3) -> Vector3 {
    Vector3 {
        x: p.x,
        y: p.y,
        z: p.z,
    }
}

fn point(p: &rigidity::Vec3) -> Point3 {
    Point3 {
        x: p.x,
        y: p.y,
        z: p.z,
    }
}

fn pose(p: Vector3) -> Option<Pose> {
    Some(Pose {
        position: Some(p),
        orientation: Some(Quaternion {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 1.0,
        }),
    })
}

const GREY: Color = Color {
    r: 0.55,
    g: 0.55,
    b: 0.55,
    a: 0.6,
};

fn entity(time: f64, id: &str) -> SceneEntity {
    let n = nanos(time);
    SceneEntity {
        timestamp: Some(foxglove::messages::Timestamp::new(
            (n / 1_000_000_000) as u32,
            (n % 1_000_000_000) as u32,
        )),
        frame_id: "world".to_owned(),
        id: id.to_owned(),
        // Zero: the entity stays until the next update replaces it.
        lifetime: Some(foxglove::messages::Duration::new(0, 0)),
        ..Default::default()
    }
}

/// The rotation that turns +x (the direction of Foxglove's arrows) into `direction`.
fn x_to(direction: &rigidity::Vec3) -> Quaternion {
    let d = direction.normalize();
    // Half-way quaternion: (1 + x·d, x × d), normalised; opposite to x it is a half turn.
    let (w, x, y, z) = (1.0 + d.x, 0.0, -d.z, d.y);
    let norm = (w * w + y * y + z * z).sqrt();
    if norm < 1e-9 {
        return Quaternion {
            x: 0.0,
            y: 0.0,
            z: 1.0,
            w: 0.0,
        };
    }
    Quaternion {
        x: x / norm,
        y: y / norm,
        z: z / norm,
        w: w / norm,
    }
}

const ORANGE: Color = Color {
    r: 1.0,
    g: 0.55,
    b: 0.0,
    a: 1.0,
};

/// What the scene shows of one operator: the robot it steers, its velocity input now and
/// the waypoint it steers towards, if any.
#[derive(Debug, Clone, Copy)]
pub struct OperatorMark {
    pub agent: usize,
    pub input: rigidity::Vec3,
    pub target: Option<rigidity::Vec3>,
}

/// The operators' inputs: an arrow from each steered robot along its operator's velocity
/// input (2 s of it), and a cube at the waypoint the operator steers towards.
fn operator_entity(
    time: f64,
    operators_now: &[OperatorMark],
    positions: &[rigidity::Vec3],
) -> SceneEntity {
    let mut operators = entity(time, "operators");
    for op in operators_now.iter().filter(|o| o.agent < positions.len()) {
        let at = &positions[op.agent];
        let input = op.input;
        if input.norm() > 1e-6 {
            operators.arrows.push(ArrowPrimitive {
                pose: Some(Pose {
                    position: Some(v3(at)),
                    orientation: Some(x_to(&input)),
                }),
                shaft_length: 2.0 * input.norm(),
                shaft_diameter: 0.04,
                head_length: 0.15,
                head_diameter: 0.12,
                color: Some(ORANGE),
            });
        }
        if let Some(target) = op.target {
            operators.cubes.push(CubePrimitive {
                pose: pose(v3(&target)),
                size: Some(Vector3 {
                    x: 0.2,
                    y: 0.2,
                    z: 0.2,
                }),
                color: Some(ORANGE),
            });
        }
    }
    operators
}

/// The 3D scene at one instant: robots, obstacles, links coloured by weight, and the
/// operators' inputs.
pub fn scene(
    time: f64,
    scenario: &scenario::Scenario,
    positions: &[rigidity::Vec3],
    links: &[(usize, usize, f64)],
    operators: &[OperatorMark],
) -> SceneUpdate {
    let world = &scenario.world;
    let d = 2.0 * world.robot_radius;
    let mut robots = entity(time, "robots");
    robots.spheres = positions
        .iter()
        .map(|p| SpherePrimitive {
            pose: pose(v3(p)),
            size: Some(Vector3 { x: d, y: d, z: d }),
            color: Some(Color {
                r: 0.15,
                g: 0.35,
                b: 0.9,
                a: 1.0,
            }),
        })
        .collect();
    let mut obstacles = entity(time, "obstacles");
    obstacles.cubes = world
        .boxes
        .iter()
        .map(|b| CubePrimitive {
            pose: pose(v3(&rigidity::Vec3::from(b.center))),
            size: Some(v3(&(2.0 * rigidity::Vec3::from(b.half_extents)))),
            color: Some(GREY),
        })
        .collect();
    obstacles.cylinders = world
        .cylinders
        .iter()
        .map(|c| CylinderPrimitive {
            pose: pose(Vector3 {
                x: c.center[0],
                y: c.center[1],
                z: 0.5 * (c.z_min + c.z_max),
            }),
            size: Some(Vector3 {
                x: 2.0 * c.radius,
                y: 2.0 * c.radius,
                z: c.z_max - c.z_min,
            }),
            bottom_scale: 1.0,
            top_scale: 1.0,
            color: Some(GREY),
        })
        .collect();
    obstacles.spheres = world
        .spheres
        .iter()
        .map(|s| SpherePrimitive {
            pose: pose(v3(&rigidity::Vec3::from(s.center))),
            size: Some(Vector3 {
                x: 2.0 * s.radius,
                y: 2.0 * s.radius,
                z: 2.0 * s.radius,
            }),
            color: Some(GREY),
        })
        .collect();
    let mut line = LinePrimitive {
        // LINE_LIST: one segment per pair of points.
        r#type: foxglove::messages::line_primitive::Type::LineList as i32,
        pose: pose(Vector3::default()),
        thickness: 0.05,
        scale_invariant: false,
        color: Some(Color {
            r: 0.0,
            g: 1.0,
            b: 0.0,
            a: 1.0,
        }),
        ..Default::default()
    };
    for &(u, v, w) in links.iter().filter(|l| l.2 > 0.0) {
        let w = w.clamp(0.0, 1.0);
        let c = Color {
            r: 1.0 - w,
            g: w,
            b: 0.0,
            a: 1.0,
        };
        line.points
            .extend([point(&positions[u]), point(&positions[v])]);
        line.colors.extend([c, c]);
    }
    let mut links_entity = entity(time, "links");
    links_entity.lines = vec![line];
    SceneUpdate {
        deletions: Vec::new(),
        entities: vec![
            robots,
            obstacles,
            links_entity,
            operator_entity(time, operators, positions),
        ],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Rotates `v` by `q` (q v q*).
    fn rotate(q: &Quaternion, v: [f64; 3]) -> [f64; 3] {
        let (w, x, y, z) = (q.w, q.x, q.y, q.z);
        // v + 2 w (u × v) + 2 u × (u × v), u = (x, y, z)
        let u = [x, y, z];
        let cross = |a: [f64; 3], b: [f64; 3]| {
            [
                a[1] * b[2] - a[2] * b[1],
                a[2] * b[0] - a[0] * b[2],
                a[0] * b[1] - a[1] * b[0],
            ]
        };
        let uv = cross(u, v);
        let uuv = cross(u, uv);
        [0, 1, 2].map(|i| v[i] + 2.0 * w * uv[i] + 2.0 * uuv[i])
    }

    #[test]
    fn arrows_point_along_the_operator_input() {
        for d in [
            [1.0, 0.0, 0.0],
            [-1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.3, -0.4, 0.2],
            [-0.9, 0.1, -0.05],
            [0.0, 0.0, -2.0],
        ] {
            let q = x_to(&rigidity::Vec3::new(d[0], d[1], d[2]));
            let norm = (q.w * q.w + q.x * q.x + q.y * q.y + q.z * q.z).sqrt();
            assert!((norm - 1.0).abs() < 1e-12);
            let len = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
            let r = rotate(&q, [1.0, 0.0, 0.0]);
            for i in 0..3 {
                assert!((r[i] - d[i] / len).abs() < 1e-12, "{d:?} -> {r:?}");
            }
        }
    }
}
