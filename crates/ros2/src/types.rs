//! The ROS 2 messages a run publishes: their names, their type descriptions (REP-2011)
//! and RIHS01 hashes, and their CDR encoding.
//!
//! The descriptions are the fields of each `.msg` of Jazzy, in order, as
//! `type_description_interfaces` has them; the hash of a description is computed by the
//! `ros2-types` crate (RIHS01: SHA-256 of its canonical JSON). The golden tests
//! (`tests/golden.rs`) hold the hashes Jazzy publishes, so a wrong field anywhere in a
//! type's tree changes its hash and fails them.

use std::collections::BTreeMap;

use ros2_types::types::{
    FIELD_TYPE_BOOLEAN, FIELD_TYPE_DOUBLE, FIELD_TYPE_FLOAT, FIELD_TYPE_INT32, FIELD_TYPE_STRING,
    FIELD_TYPE_UINT8, FIELD_TYPE_UINT32,
};
use ros2_types::types::{Field, FieldType, IndividualTypeDescription, TypeDescriptionMsg};
use serde::{Deserialize, Serialize};

/// A message type, `package/msg/Name`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub struct RosType {
    pub package: &'static str,
    pub name: &'static str,
}

impl RosType {
    pub const fn new(package: &'static str, name: &'static str) -> Self {
        Self { package, name }
    }

    /// `geometry_msgs/msg/PoseStamped`.
    pub fn ros_name(&self) -> String {
        format!("{}/msg/{}", self.package, self.name)
    }

    /// `geometry_msgs::msg::dds_::PoseStamped_`, the name rmw_zenoh puts in keys.
    pub fn dds_name(&self) -> String {
        format!("{}::msg::dds_::{}_", self.package, self.name)
    }

    /// `RIHS01_<sha256>` of the Jazzy type description.
    pub fn rihs01(&self) -> String {
        ros2_types::calculate_type_hash(&description(*self))
            .expect("a description of fixed names serializes")
    }
}

pub const TIME: RosType = RosType::new("builtin_interfaces", "Time");
pub const DURATION: RosType = RosType::new("builtin_interfaces", "Duration");
pub const HEADER: RosType = RosType::new("std_msgs", "Header");
pub const FLOAT64: RosType = RosType::new("std_msgs", "Float64");
pub const COLOR_RGBA: RosType = RosType::new("std_msgs", "ColorRGBA");
pub const POINT: RosType = RosType::new("geometry_msgs", "Point");
pub const QUATERNION: RosType = RosType::new("geometry_msgs", "Quaternion");
pub const POSE: RosType = RosType::new("geometry_msgs", "Pose");
pub const POSE_STAMPED: RosType = RosType::new("geometry_msgs", "PoseStamped");
pub const VECTOR3: RosType = RosType::new("geometry_msgs", "Vector3");
pub const TWIST: RosType = RosType::new("geometry_msgs", "Twist");
pub const TWIST_STAMPED: RosType = RosType::new("geometry_msgs", "TwistStamped");
pub const TRANSFORM: RosType = RosType::new("geometry_msgs", "Transform");
pub const TRANSFORM_STAMPED: RosType = RosType::new("geometry_msgs", "TransformStamped");
pub const TF_MESSAGE: RosType = RosType::new("tf2_msgs", "TFMessage");
pub const CLOCK: RosType = RosType::new("rosgraph_msgs", "Clock");
pub const COMPRESSED_IMAGE: RosType = RosType::new("sensor_msgs", "CompressedImage");
pub const UV_COORDINATE: RosType = RosType::new("visualization_msgs", "UVCoordinate");
pub const MESH_FILE: RosType = RosType::new("visualization_msgs", "MeshFile");
pub const MARKER: RosType = RosType::new("visualization_msgs", "Marker");
pub const MARKER_ARRAY: RosType = RosType::new("visualization_msgs", "MarkerArray");

/// A field's type in a description.
#[derive(Clone, Copy)]
enum Kind {
    Primitive(u8),
    Nested(RosType),
    PrimitiveSequence(u8),
    NestedSequence(RosType),
}

use Kind::{Nested, NestedSequence, Primitive, PrimitiveSequence};

/// The fields of `ty` on Jazzy, in the order of its `.msg`.
fn fields(ty: RosType) -> Vec<(&'static str, Kind)> {
    let xyz = |t| {
        vec![
            ("x", Primitive(t)),
            ("y", Primitive(t)),
            ("z", Primitive(t)),
        ]
    };
    match ty {
        TIME | DURATION => vec![
            ("sec", Primitive(FIELD_TYPE_INT32)),
            ("nanosec", Primitive(FIELD_TYPE_UINT32)),
        ],
        HEADER => vec![
            ("stamp", Nested(TIME)),
            ("frame_id", Primitive(FIELD_TYPE_STRING)),
        ],
        FLOAT64 => vec![("data", Primitive(FIELD_TYPE_DOUBLE))],
        COLOR_RGBA => ["r", "g", "b", "a"]
            .map(|c| (c, Primitive(FIELD_TYPE_FLOAT)))
            .to_vec(),
        POINT | VECTOR3 => xyz(FIELD_TYPE_DOUBLE),
        QUATERNION => ["x", "y", "z", "w"]
            .map(|c| (c, Primitive(FIELD_TYPE_DOUBLE)))
            .to_vec(),
        POSE => vec![
            ("position", Nested(POINT)),
            ("orientation", Nested(QUATERNION)),
        ],
        POSE_STAMPED => vec![("header", Nested(HEADER)), ("pose", Nested(POSE))],
        TWIST => vec![("linear", Nested(VECTOR3)), ("angular", Nested(VECTOR3))],
        TWIST_STAMPED => vec![("header", Nested(HEADER)), ("twist", Nested(TWIST))],
        TRANSFORM => vec![
            ("translation", Nested(VECTOR3)),
            ("rotation", Nested(QUATERNION)),
        ],
        TRANSFORM_STAMPED => vec![
            ("header", Nested(HEADER)),
            ("child_frame_id", Primitive(FIELD_TYPE_STRING)),
            ("transform", Nested(TRANSFORM)),
        ],
        TF_MESSAGE => vec![("transforms", NestedSequence(TRANSFORM_STAMPED))],
        CLOCK => vec![("clock", Nested(TIME))],
        COMPRESSED_IMAGE => vec![
            ("header", Nested(HEADER)),
            ("format", Primitive(FIELD_TYPE_STRING)),
            ("data", PrimitiveSequence(FIELD_TYPE_UINT8)),
        ],
        UV_COORDINATE => vec![
            ("u", Primitive(FIELD_TYPE_FLOAT)),
            ("v", Primitive(FIELD_TYPE_FLOAT)),
        ],
        MESH_FILE => vec![
            ("filename", Primitive(FIELD_TYPE_STRING)),
            ("data", PrimitiveSequence(FIELD_TYPE_UINT8)),
        ],
        MARKER => vec![
            ("header", Nested(HEADER)),
            ("ns", Primitive(FIELD_TYPE_STRING)),
            ("id", Primitive(FIELD_TYPE_INT32)),
            ("type", Primitive(FIELD_TYPE_INT32)),
            ("action", Primitive(FIELD_TYPE_INT32)),
            ("pose", Nested(POSE)),
            ("scale", Nested(VECTOR3)),
            ("color", Nested(COLOR_RGBA)),
            ("lifetime", Nested(DURATION)),
            ("frame_locked", Primitive(FIELD_TYPE_BOOLEAN)),
            ("points", NestedSequence(POINT)),
            ("colors", NestedSequence(COLOR_RGBA)),
            ("texture_resource", Primitive(FIELD_TYPE_STRING)),
            ("texture", Nested(COMPRESSED_IMAGE)),
            ("uv_coordinates", NestedSequence(UV_COORDINATE)),
            ("text", Primitive(FIELD_TYPE_STRING)),
            ("mesh_resource", Primitive(FIELD_TYPE_STRING)),
            ("mesh_file", Nested(MESH_FILE)),
            ("mesh_use_embedded_materials", Primitive(FIELD_TYPE_BOOLEAN)),
        ],
        MARKER_ARRAY => vec![("markers", NestedSequence(MARKER))],
        other => unreachable!("no description of {}", other.ros_name()),
    }
}

fn individual(ty: RosType) -> IndividualTypeDescription {
    IndividualTypeDescription {
        type_name: ty.ros_name(),
        fields: fields(ty)
            .into_iter()
            .map(|(name, kind)| Field {
                name: name.to_owned(),
                field_type: match kind {
                    Primitive(id) => FieldType::primitive(id),
                    Nested(t) => FieldType::nested(t.ros_name()),
                    PrimitiveSequence(id) => FieldType::sequence(id),
                    NestedSequence(t) => FieldType::nested_sequence(t.ros_name()),
                },
                default_value: String::new(),
            })
            .collect(),
    }
}

/// `ty`'s description with every type it uses, directly or not, once each.
pub fn description(ty: RosType) -> TypeDescriptionMsg {
    let mut referenced = BTreeMap::new();
    let mut todo = vec![ty];
    while let Some(t) = todo.pop() {
        for (_, kind) in fields(t) {
            if let Nested(n) | NestedSequence(n) = kind
                && referenced.insert(n.ros_name(), n).is_none()
            {
                todo.push(n);
            }
        }
    }
    TypeDescriptionMsg {
        type_description: individual(ty),
        referenced_type_descriptions: referenced.into_values().map(individual).collect(),
    }
}

// The messages, field for field in CDR order.

#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Time {
    pub sec: i32,
    pub nanosec: u32,
}

impl Time {
    /// `ns` nanoseconds as ROS time; before 0 is 0.
    pub fn from_nanos(ns: i128) -> Self {
        let ns = ns.max(0) as u128;
        Self {
            sec: (ns / 1_000_000_000) as i32,
            nanosec: (ns % 1_000_000_000) as u32,
        }
    }
}

#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Header {
    pub stamp: Time,
    pub frame_id: String,
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Vector3 {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Quaternion {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub w: f64,
}

impl Quaternion {
    pub const IDENTITY: Quaternion = Quaternion {
        x: 0.0,
        y: 0.0,
        z: 0.0,
        w: 1.0,
    };
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    pub position: Vector3,
    pub orientation: Quaternion,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PoseStamped {
    pub header: Header,
    pub pose: Pose,
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Twist {
    pub linear: Vector3,
    pub angular: Vector3,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TwistStamped {
    pub header: Header,
    pub twist: Twist,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Float64 {
    pub data: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Clock {
    pub clock: Time,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Transform {
    pub translation: Vector3,
    pub rotation: Quaternion,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TransformStamped {
    pub header: Header,
    pub child_frame_id: String,
    pub transform: Transform,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TfMessage {
    pub transforms: Vec<TransformStamped>,
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct ColorRgba {
    pub r: f32,
    pub g: f32,
    pub b: f32,
    pub a: f32,
}

/// `visualization_msgs/Marker` as this crate fills it: a list of points (a line list or
/// a sphere list), the fields it leaves empty written empty.
#[derive(Debug, Clone, PartialEq)]
pub struct Marker {
    pub header: Header,
    pub ns: String,
    pub id: i32,
    pub kind: i32,
    pub pose: Pose,
    pub scale: Vector3,
    pub color: ColorRgba,
    pub points: Vec<Vector3>,
    pub colors: Vec<ColorRgba>,
}

impl Marker {
    pub const LINE_LIST: i32 = 5;
    pub const SPHERE_LIST: i32 = 7;
    pub const ADD: i32 = 0;
}

/// `Marker` field for field.
#[derive(Serialize)]
struct MarkerCdr<'a> {
    header: &'a Header,
    ns: &'a str,
    id: i32,
    kind: i32,
    action: i32,
    pose: &'a Pose,
    scale: &'a Vector3,
    color: &'a ColorRgba,
    lifetime: Time,
    frame_locked: bool,
    points: &'a [Vector3],
    colors: &'a [ColorRgba],
    texture_resource: &'a str,
    texture: CompressedImage<'a>,
    uv_coordinates: &'a [(f32, f32)],
    text: &'a str,
    mesh_resource: &'a str,
    mesh_file: MeshFile<'a>,
    mesh_use_embedded_materials: bool,
}

#[derive(Serialize)]
struct CompressedImage<'a> {
    header: Header,
    format: &'a str,
    data: &'a [u8],
}

#[derive(Serialize)]
struct MeshFile<'a> {
    filename: &'a str,
    data: &'a [u8],
}

/// A `MarkerArray` as CDR (with its encapsulation header). Humble and Jazzy have the
/// same `Marker` (the texture, UV coordinates and mesh file came before Humble).
pub fn marker_array_cdr(markers: &[Marker]) -> Vec<u8> {
    let list: Vec<MarkerCdr> = markers
        .iter()
        .map(|m| MarkerCdr {
            header: &m.header,
            ns: &m.ns,
            id: m.id,
            kind: m.kind,
            action: Marker::ADD,
            pose: &m.pose,
            scale: &m.scale,
            color: &m.color,
            lifetime: Time::default(),
            frame_locked: false,
            points: &m.points,
            colors: &m.colors,
            texture_resource: "",
            texture: CompressedImage {
                header: Header::default(),
                format: "",
                data: &[],
            },
            uv_coordinates: &[],
            text: "",
            mesh_resource: "",
            mesh_file: MeshFile {
                filename: "",
                data: &[],
            },
            mesh_use_embedded_materials: false,
        })
        .collect();
    to_cdr(&(list,))
}

/// The CDR encapsulation header of little-endian plain CDR, which ROS 2 writes.
pub const CDR_LE: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// `message` as ROS 2 sends it: the encapsulation header, then little-endian CDR
/// aligned from the end of the header.
pub fn to_cdr<T: Serialize>(message: &T) -> Vec<u8> {
    let mut out = CDR_LE.to_vec();
    cdr_encoding::to_writer::<T, byteorder::LittleEndian, _>(&mut out, message)
        .expect("the messages here serialize");
    out
}

/// The message of a CDR buffer with its header (tests, and the operator's `Twist`).
pub fn from_cdr<T: for<'de> Deserialize<'de>>(bytes: &[u8]) -> Option<T> {
    let body = bytes.strip_prefix(&CDR_LE)?;
    cdr_encoding::from_bytes::<T, byteorder::LittleEndian>(body)
        .ok()
        .map(|(m, _)| m)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_pose_stamped_is_laid_out_as_cdr() {
        let pose = PoseStamped {
            header: Header {
                stamp: Time {
                    sec: 3,
                    nanosec: 250_000_000,
                },
                frame_id: "world".to_owned(),
            },
            pose: Pose {
                position: Vector3 {
                    x: 1.5,
                    y: -2.0,
                    z: 0.25,
                },
                orientation: Quaternion::IDENTITY,
            },
        };
        let bytes = to_cdr(&pose);
        let mut expected = CDR_LE.to_vec();
        expected.extend(3i32.to_le_bytes());
        expected.extend(250_000_000u32.to_le_bytes());
        // The string: its length with the NUL, the bytes, the NUL.
        expected.extend(6u32.to_le_bytes());
        expected.extend(b"world\0");
        // 18 bytes so far: padding to the next multiple of 8 for the f64s.
        expected.extend([0u8; 6]);
        for v in [1.5f64, -2.0, 0.25, 0.0, 0.0, 0.0, 1.0] {
            expected.extend(v.to_le_bytes());
        }
        assert_eq!(bytes, expected);
        assert_eq!(from_cdr::<PoseStamped>(&bytes), Some(pose));
    }

    #[test]
    fn nanoseconds_become_ros_time() {
        assert_eq!(
            Time::from_nanos(12_000_000_001),
            Time {
                sec: 12,
                nanosec: 1
            }
        );
        assert_eq!(Time::from_nanos(-1_000_000_000), Time::default());
    }
}
