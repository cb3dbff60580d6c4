//! `run.mcap`: the run's data as MCAP with JSON-schema channels (what the CSVs hold) and a
//! `foxglove.SceneUpdate` channel that Foxglove's 3D panel draws: robots as spheres,
//! obstacles, and links as lines coloured by weight from red (almost disconnected) to
//! green (fully connected), as the paper's Fig. 6. Timestamps are simulated time.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use serde::Serialize;
use serde_json::{Value, json};

use crate::RunDirError;

/// Topics of `run.mcap`, with the schema name of each.
pub const MCAP_CHANNELS: [(&str, &str); 6] = [
    ("/rigidity", "rigidswarm.Rigidity"),
    ("/truth", "rigidswarm.Truth"),
    ("/agents", "rigidswarm.Agents"),
    ("/weights", "rigidswarm.Weights"),
    ("/events", "rigidswarm.Event"),
    ("/scene", "foxglove.SceneUpdate"),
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

/// The JSON Schema of `foxglove.SceneUpdate` with the primitives used here (spheres,
/// cubes, cylinders, lines), after Foxglove's published schema.
fn scene_update_schema() -> Value {
    let time = object(
        json!({"sec": {"type": "integer", "minimum": 0}, "nsec": {"type": "integer", "minimum": 0}}),
        &["sec", "nsec"],
    );
    let quaternion = object(
        json!({"x": number(), "y": number(), "z": number(), "w": number()}),
        &["x", "y", "z", "w"],
    );
    let pose = object(
        json!({"position": vector3(), "orientation": quaternion}),
        &["position", "orientation"],
    );
    let color = object(
        json!({"r": number(), "g": number(), "b": number(), "a": number()}),
        &["r", "g", "b", "a"],
    );
    let shape = object(
        json!({"pose": pose, "size": vector3(), "color": color}),
        &["pose", "size", "color"],
    );
    let cylinder = object(
        json!({"pose": pose, "size": vector3(), "bottom_scale": number(), "top_scale": number(), "color": color}),
        &["pose", "size", "bottom_scale", "top_scale", "color"],
    );
    let line = object(
        json!({"type": {"type": "integer", "description": "0 LINE_STRIP, 1 LINE_LOOP, 2 LINE_LIST"}, "pose": pose, "thickness": number(),
               "scale_invariant": {"type": "boolean"}, "points": array_of(vector3()), "color": color, "colors": array_of(color),
               "indices": array_of(json!({"type": "integer"}))}),
        &[
            "type",
            "pose",
            "thickness",
            "scale_invariant",
            "points",
            "color",
            "colors",
            "indices",
        ],
    );
    let entity = object(
        json!({"timestamp": time, "frame_id": {"type": "string"}, "id": {"type": "string"}, "lifetime": time, "frame_locked": {"type": "boolean"},
               "metadata": array_of(object(json!({"key": {"type": "string"}, "value": {"type": "string"}}), &["key", "value"])),
               "arrows": array_of(json!({})), "cubes": array_of(shape.clone()), "spheres": array_of(shape), "cylinders": array_of(cylinder),
               "lines": array_of(line), "triangles": array_of(json!({})), "texts": array_of(json!({})), "models": array_of(json!({}))}),
        &[
            "timestamp",
            "frame_id",
            "id",
            "lifetime",
            "frame_locked",
            "metadata",
            "arrows",
            "cubes",
            "spheres",
            "cylinders",
            "lines",
            "triangles",
            "texts",
            "models",
        ],
    );
    let deletion = object(
        json!({"timestamp": time, "type": {"type": "integer"}, "id": {"type": "string"}}),
        &["timestamp", "type", "id"],
    );
    json!({"title": "foxglove.SceneUpdate", "type": "object", "properties": {"deletions": array_of(deletion), "entities": array_of(entity)}, "required": ["deletions", "entities"]})
}

pub struct McapLog {
    path: PathBuf,
    writer: mcap::Writer<BufWriter<File>>,
    channels: BTreeMap<&'static str, u16>,
    sequence: u32,
    buffer: Vec<u8>,
}

impl McapLog {
    pub fn create(dir: &Path) -> Result<Self, RunDirError> {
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
        for (topic, schema) in MCAP_CHANNELS {
            let body = if schema == "foxglove.SceneUpdate" {
                scene_update_schema()
            } else {
                own_schema(schema)
            };
            let schema_id = writer
                .add_schema(schema, "jsonschema", body.to_string().as_bytes())
                .map_err(fail)?;
            let channel = writer
                .add_channel(schema_id, topic, "json", &BTreeMap::new())
                .map_err(fail)?;
            channels.insert(topic, channel);
        }
        Ok(Self {
            path,
            writer,
            channels,
            sequence: 0,
            buffer: Vec::with_capacity(16 * 1024),
        })
    }

    /// One message on `topic` at simulated time `time` (s), serialized as JSON.
    pub fn write<T: Serialize>(
        &mut self,
        topic: &str,
        time: f64,
        message: &T,
    ) -> Result<(), RunDirError> {
        let channel_id = self.channels[topic];
        let nanos = nanos(time);
        self.sequence += 1;
        self.buffer.clear();
        serde_json::to_writer(&mut self.buffer, message).expect("messages serialize");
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
            })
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

// The messages, typed (serialising them is several times cheaper than JSON value trees).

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
pub struct RigidityMsg<'a> {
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
pub struct RobotMsg {
    pub id: usize,
    pub reference: V3,
    pub position: V3,
    pub velocity: V3,
}

#[derive(Serialize)]
pub struct TruthMsg<'a> {
    pub t: f64,
    pub robots: &'a [RobotMsg],
}

#[derive(Serialize)]
pub struct AgentMsg {
    pub id: usize,
    pub position_hat: V3,
    pub eigenvector_hat: V3,
    pub lambda7_hat: f64,
    pub command: V3,
}

#[derive(Serialize)]
pub struct AgentsMsg<'a> {
    pub t: f64,
    pub agents: &'a [AgentMsg],
}

#[derive(Serialize)]
pub struct PairMsg {
    pub u: usize,
    pub v: usize,
    pub w: f64,
    pub alpha: f64,
    pub beta: f64,
    pub gamma_range: f64,
    pub gamma_los: f64,
}

#[derive(Serialize)]
pub struct WeightsMsg<'a> {
    pub t: f64,
    pub pairs: &'a [PairMsg],
}

#[derive(Serialize)]
pub struct EventMsg<'a> {
    pub t: f64,
    pub event: &'a str,
    pub subject: &'a str,
    pub detail: &'a str,
}

// foxglove.SceneUpdate, with the primitives used here.

#[derive(Serialize, Clone, Copy)]
struct Time {
    sec: u64,
    nsec: u64,
}

#[derive(Serialize, Clone, Copy)]
struct Quaternion {
    x: f64,
    y: f64,
    z: f64,
    w: f64,
}

#[derive(Serialize, Clone, Copy)]
struct Pose {
    position: V3,
    orientation: Quaternion,
}

#[derive(Serialize, Clone, Copy)]
struct Color {
    r: f64,
    g: f64,
    b: f64,
    a: f64,
}

#[derive(Serialize, Clone, Copy)]
struct Shape {
    pose: Pose,
    size: V3,
    color: Color,
}

#[derive(Serialize, Clone, Copy)]
struct Cylinder {
    pose: Pose,
    size: V3,
    bottom_scale: f64,
    top_scale: f64,
    color: Color,
}

#[derive(Serialize)]
struct Line {
    #[serde(rename = "type")]
    kind: u8,
    pose: Pose,
    thickness: f64,
    scale_invariant: bool,
    points: Vec<V3>,
    color: Color,
    colors: Vec<Color>,
    indices: [u32; 0],
}

#[derive(Serialize)]
struct Entity {
    timestamp: Time,
    frame_id: &'static str,
    id: &'static str,
    lifetime: Time,
    frame_locked: bool,
    metadata: [u8; 0],
    arrows: [u8; 0],
    cubes: Vec<Shape>,
    spheres: Vec<Shape>,
    cylinders: Vec<Cylinder>,
    lines: Vec<Line>,
    triangles: [u8; 0],
    texts: [u8; 0],
    models: [u8; 0],
}

impl Entity {
    fn new(time: f64, id: &'static str) -> Self {
        let n = nanos(time);
        Self {
            timestamp: Time {
                sec: n / 1_000_000_000,
                nsec: n % 1_000_000_000,
            },
            frame_id: "world",
            id,
            lifetime: Time { sec: 0, nsec: 0 },
            frame_locked: false,
            metadata: [],
            arrows: [],
            cubes: Vec::new(),
            spheres: Vec::new(),
            cylinders: Vec::new(),
            lines: Vec::new(),
            triangles: [],
            texts: [],
            models: [],
        }
    }
}

#[derive(Serialize)]
pub struct SceneUpdate {
    deletions: [u8; 0],
    entities: Vec<Entity>,
}

fn pose(p: V3) -> Pose {
    Pose {
        position: p,
        orientation: Quaternion {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 1.0,
        },
    }
}

const GREY: Color = Color {
    r: 0.55,
    g: 0.55,
    b: 0.55,
    a: 0.6,
};

/// The 3D scene at one instant: robots, obstacles, and links coloured by weight.
pub fn scene(
    time: f64,
    world: &scenario::WorldConfig,
    positions: &[rigidity::Vec3],
    links: &[(usize, usize, f64)],
) -> SceneUpdate {
    let d = 2.0 * world.robot_radius;
    let mut robots = Entity::new(time, "robots");
    robots.spheres = positions
        .iter()
        .map(|p| Shape {
            pose: pose(p.into()),
            size: V3 { x: d, y: d, z: d },
            color: Color {
                r: 0.15,
                g: 0.35,
                b: 0.9,
                a: 1.0,
            },
        })
        .collect();
    let mut obstacles = Entity::new(time, "obstacles");
    obstacles.cubes = world
        .boxes
        .iter()
        .map(|b| Shape {
            pose: pose((&rigidity::Vec3::from(b.center)).into()),
            size: (&(2.0 * rigidity::Vec3::from(b.half_extents))).into(),
            color: GREY,
        })
        .collect();
    obstacles.cylinders = world
        .cylinders
        .iter()
        .map(|c| Cylinder {
            pose: pose(V3 {
                x: c.center[0],
                y: c.center[1],
                z: 0.5 * (c.z_min + c.z_max),
            }),
            size: V3 {
                x: 2.0 * c.radius,
                y: 2.0 * c.radius,
                z: c.z_max - c.z_min,
            },
            bottom_scale: 1.0,
            top_scale: 1.0,
            color: GREY,
        })
        .collect();
    obstacles.spheres = world
        .spheres
        .iter()
        .map(|s| Shape {
            pose: pose((&rigidity::Vec3::from(s.center)).into()),
            size: V3 {
                x: 2.0 * s.radius,
                y: 2.0 * s.radius,
                z: 2.0 * s.radius,
            },
            color: GREY,
        })
        .collect();
    let mut line = Line {
        kind: 2, // LINE_LIST: one segment per pair of points
        pose: pose(V3 {
            x: 0.0,
            y: 0.0,
            z: 0.0,
        }),
        thickness: 0.05,
        scale_invariant: false,
        points: Vec::new(),
        color: Color {
            r: 0.0,
            g: 1.0,
            b: 0.0,
            a: 1.0,
        },
        colors: Vec::new(),
        indices: [],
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
            .extend([V3::from(&positions[u]), V3::from(&positions[v])]);
        line.colors.extend([c, c]);
    }
    let mut links_entity = Entity::new(time, "links");
    links_entity.lines = vec![line];
    SceneUpdate {
        deletions: [],
        entities: vec![robots, obstacles, links_entity],
    }
}
