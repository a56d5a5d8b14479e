//! MCAP logs of a run: JSON messages with `jsonschema` schemas, log time = simulated time.
//! Foxglove's well-known schemas (`foxglove.FrameTransforms`, `foxglove.SceneUpdate`,
//! `foxglove.PoseInFrame`) make the run viewable in Foxglove's 3D panel without anything else.

use crate::pipe::RowSink;
use chaindyn::algorithms::{forward_kinematics, frame_placements};
use chaindyn::closed_chain::{Binding, DualArmModel, GraspContact};
use chaindyn::sim::Record;
use chaindyn::{BodyRef, Data, Model, SE3};
use mcap::records::{MessageHeader, Metadata};
use mcap::write::Writer;
use nalgebra::{Rotation3, UnitQuaternion, Vector3};
use serde::Serialize;
use serde_json::{json, Value};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Seek, Write};
use std::path::{Path, PathBuf};

pub(crate) fn time(t: f64) -> Value {
    let ns = (t * 1e9).round().max(0.0) as u64;
    json!({"sec": ns / 1_000_000_000, "nsec": ns % 1_000_000_000})
}

pub(crate) fn nanos(t: f64) -> u64 {
    (t * 1e9).round().max(0.0) as u64
}

// --- per-row messages, serialised straight from these structs (no JSON tree per message) ---

/// `{sec, nsec}` of simulated time `t`.
#[derive(Serialize, Clone, Copy)]
pub(crate) struct Time {
    sec: u64,
    nsec: u64,
}

pub(crate) fn stamp(t: f64) -> Time {
    let ns = nanos(t);
    Time { sec: ns / 1_000_000_000, nsec: ns % 1_000_000_000 }
}

#[derive(Serialize, Clone, Copy)]
pub(crate) struct V3 {
    x: f64,
    y: f64,
    z: f64,
}

impl V3 {
    pub(crate) fn of(v: &[f64]) -> Self {
        Self { x: v[0], y: v[1], z: v[2] }
    }
}

#[derive(Serialize, Clone, Copy)]
pub(crate) struct Quat {
    x: f64,
    y: f64,
    z: f64,
    w: f64,
}

impl Quat {
    pub(crate) fn of(r: &nalgebra::Matrix3<f64>) -> Self {
        let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(*r));
        Self { x: q.i, y: q.j, z: q.k, w: q.w }
    }
}

#[derive(Serialize)]
struct PoseMsg {
    position: V3,
    orientation: Quat,
}

/// One `foxglove.FrameTransform` (from the world).
#[derive(Serialize)]
pub(crate) struct Tf<'a> {
    timestamp: Time,
    parent_frame_id: &'static str,
    child_frame_id: &'a str,
    translation: V3,
    rotation: Quat,
}

impl<'a> Tf<'a> {
    pub(crate) fn new(t: f64, child: &'a str, x: &SE3) -> Self {
        Tf { timestamp: stamp(t), parent_frame_id: "world", child_frame_id: child, translation: V3::of(x.translation.as_slice()), rotation: Quat::of(&x.rotation) }
    }
}

#[derive(Serialize)]
pub(crate) struct Transforms<'a> {
    pub transforms: &'a [Tf<'a>],
}

#[derive(Serialize)]
struct Header<'a> {
    stamp: Time,
    frame_id: &'a str,
}

/// `sensor_msgs/JointState`.
#[derive(Serialize)]
pub(crate) struct JointStateMsg<'a> {
    header: Header<'a>,
    name: &'a [String],
    position: &'a [f64],
    velocity: &'a [f64],
    effort: &'a [f64],
}

impl<'a> JointStateMsg<'a> {
    pub(crate) fn new(t: f64, name: &'a [String], position: &'a [f64], velocity: &'a [f64], effort: &'a [f64]) -> Self {
        Self { header: Header { stamp: stamp(t), frame_id: "" }, name, position, velocity, effort }
    }
}

#[derive(Serialize)]
struct PoseInFrame {
    timestamp: Time,
    frame_id: &'static str,
    pose: PoseMsg,
}

#[derive(Serialize)]
struct TwistMsg {
    timestamp: Time,
    frame_id: &'static str,
    linear: V3,
    angular: V3,
}

#[derive(Serialize)]
struct InternalWrenchMsg {
    timestamp: Time,
    frame_id: &'static str,
    force: V3,
    torque: V3,
    force_ref: V3,
    torque_ref: V3,
    c1: f64,
}

#[derive(Serialize)]
struct WrenchMsg {
    timestamp: Time,
    frame_id: &'static str,
    force: V3,
    torque: V3,
}

#[derive(Serialize)]
struct ClosureErrorMsg {
    timestamp: Time,
    linear: V3,
    angular: V3,
    norm: f64,
}

#[derive(Serialize)]
struct EnergyMsg {
    timestamp: Time,
    total: f64,
}

#[derive(Serialize)]
struct TrackingErrorMsg {
    timestamp: Time,
    position: V3,
    rotation: V3,
    position_norm: f64,
    angle_deg: f64,
}

/// `/grasp/<arm>`: a grasp against its contact model (only grasps that are not rigid).
#[derive(Serialize)]
struct GraspMsg<'a> {
    timestamp: Time,
    frame_id: &'a str,
    contact: &'static str,
    margin: f64,
    binding: &'static str,
    binding_code: u8,
    normal_force: f64,
    center_of_pressure: [f64; 2],
    /// The frictional plant's slip fields (absent from a welded run's messages).
    #[serde(flatten, skip_serializing_if = "Option::is_none")]
    slip: Option<GraspSlipMsg>,
}

/// The fields of `/grasp/<arm>` that only a run on the frictional plant writes.
#[derive(Serialize)]
struct GraspSlipMsg {
    slip_distance: f64,
    slip_angle: f64,
    relative_twist: [f64; 6],
    contact_modes: [u8; 4],
}

/// `/limits`: per joint (named `<arm>/<joint>`, in state order), 1 where the row is beyond
/// that limit, else 0.
#[derive(Serialize)]
pub(crate) struct LimitsMsg<'a> {
    timestamp: Time,
    name: &'a [String],
    position: &'a [u8],
    velocity: &'a [u8],
    torque: &'a [u8],
}

/// The three 0/1 arrays of `/limits` from a row of flags, in reused buffers.
#[derive(Default)]
pub(crate) struct LimitArrays {
    position: Vec<u8>,
    velocity: Vec<u8>,
    torque: Vec<u8>,
}

impl LimitArrays {
    /// The message at `t` for the flags of one row and the joints `names`.
    pub(crate) fn message<'a>(&'a mut self, t: f64, names: &'a [String], flags: &[u8]) -> LimitsMsg<'a> {
        use chaindyn::sim::limits::{POSITION, TORQUE, VELOCITY};
        for (v, bit) in [(&mut self.position, POSITION), (&mut self.velocity, VELOCITY), (&mut self.torque, TORQUE)] {
            v.clear();
            v.extend(flags.iter().map(|f| u8::from(f & bit != 0)));
        }
        LimitsMsg { timestamp: stamp(t), name: names, position: &self.position, velocity: &self.velocity, torque: &self.torque }
    }
}

/// The joints' names on `/limits`: `<arm>/<joint>` for each arm, in state order.
pub(crate) fn limit_names(arms: &[(&str, &Model)]) -> Vec<String> {
    arms.iter().flat_map(|(name, m)| m.joint_names().iter().map(move |j| format!("{name}/{j}"))).collect()
}

pub(crate) fn v3(v: &[f64]) -> Value {
    json!({"x": v[0], "y": v[1], "z": v[2]})
}



// JSON schemas (draft 2020-12 subset, as Foxglove reads them).
pub(crate) fn s_time() -> Value {
    json!({"type": "object", "properties": {"sec": {"type": "integer", "minimum": 0}, "nsec": {"type": "integer", "minimum": 0}}})
}
pub(crate) fn s_vec3() -> Value {
    json!({"type": "object", "properties": {"x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}}})
}
fn s_quat() -> Value {
    json!({"type": "object", "properties": {"x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}, "w": {"type": "number"}}})
}
fn s_pose() -> Value {
    json!({"type": "object", "properties": {"position": s_vec3(), "orientation": s_quat()}})
}
fn s_color() -> Value {
    json!({"type": "object", "properties": {"r": {"type": "number"}, "g": {"type": "number"}, "b": {"type": "number"}, "a": {"type": "number"}}})
}
pub(crate) fn object_schema(title: &str, description: &str, props: Vec<(&str, Value)>) -> Value {
    let mut p = serde_json::Map::new();
    for (k, v) in props {
        p.insert(k.to_string(), v);
    }
    json!({"title": title, "description": description, "type": "object", "properties": Value::Object(p)})
}
pub(crate) fn s_array(items: Value) -> Value {
    json!({"type": "array", "items": items})
}
pub(crate) fn s_num() -> Value {
    json!({"type": "number"})
}
pub(crate) fn s_str() -> Value {
    json!({"type": "string"})
}

/// The schema of every topic, by schema name.
pub(crate) fn schemas() -> Vec<(&'static str, Value)> {
    let transform = object_schema(
        "foxglove.FrameTransform",
        "A transform between two reference frames in 3D space",
        vec![("timestamp", s_time()), ("parent_frame_id", s_str()), ("child_frame_id", s_str()), ("translation", s_vec3()), ("rotation", s_quat())],
    );
    let cube = object_schema("foxglove.CubePrimitive", "A primitive representing a cube or rectangular prism", vec![("pose", s_pose()), ("size", s_vec3()), ("color", s_color())]);
    let sphere = object_schema("foxglove.SpherePrimitive", "A primitive representing a sphere or ellipsoid", vec![("pose", s_pose()), ("size", s_vec3()), ("color", s_color())]);
    let cylinder = object_schema(
        "foxglove.CylinderPrimitive",
        "A primitive representing a cylinder, elliptic cylinder, or truncated cone",
        vec![("pose", s_pose()), ("size", s_vec3()), ("bottom_scale", s_num()), ("top_scale", s_num()), ("color", s_color())],
    );
    let empty = s_array(json!({"type": "object"}));
    let entity = object_schema(
        "foxglove.SceneEntity",
        "A visual element in a 3D scene",
        vec![
            ("timestamp", s_time()),
            ("frame_id", s_str()),
            ("id", s_str()),
            ("lifetime", json!({"type": "object", "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}}})),
            ("frame_locked", json!({"type": "boolean"})),
            ("metadata", s_array(json!({"type": "object", "properties": {"key": s_str(), "value": s_str()}}))),
            ("arrows", empty.clone()),
            ("cubes", s_array(cube)),
            ("spheres", s_array(sphere)),
            ("cylinders", s_array(cylinder)),
            ("lines", empty.clone()),
            ("triangles", empty.clone()),
            ("texts", empty.clone()),
            ("models", empty),
        ],
    );
    let wrench = |title: &'static str, d: &'static str| object_schema(title, d, vec![("timestamp", s_time()), ("frame_id", s_str()), ("force", s_vec3()), ("torque", s_vec3())]);
    vec![
        ("foxglove.FrameTransforms", object_schema("foxglove.FrameTransforms", "An array of FrameTransform messages", vec![("transforms", s_array(transform))])),
        (
            "foxglove.SceneUpdate",
            object_schema("foxglove.SceneUpdate", "An update to the entities displayed in a 3D scene", vec![("deletions", s_array(json!({"type": "object"}))), ("entities", s_array(entity))]),
        ),
        ("foxglove.PoseInFrame", object_schema("foxglove.PoseInFrame", "A timestamped pose for an object or reference frame in 3D space", vec![("timestamp", s_time()), ("frame_id", s_str()), ("pose", s_pose())])),
        (
            "sensor_msgs/JointState",
            object_schema(
                "sensor_msgs/JointState",
                "Joint positions (rad or m), velocities and applied efforts (N·m or N), as ROS's sensor_msgs/JointState",
                vec![
                    ("header", json!({"type": "object", "properties": {"stamp": s_time(), "frame_id": s_str()}})),
                    ("name", s_array(s_str())),
                    ("position", s_array(s_num())),
                    ("velocity", s_array(s_num())),
                    ("effort", s_array(s_num())),
                ],
            ),
        ),
        (
            "chaindyn.Twist",
            object_schema("chaindyn.Twist", "Object twist: velocity of its centre of mass and angular velocity, world frame", vec![("timestamp", s_time()), ("frame_id", s_str()), ("linear", s_vec3()), ("angular", s_vec3())]),
        ),
        ("chaindyn.Wrench", wrench("chaindyn.Wrench", "Wrench a tool exerts on the held object, at the tool origin, world frame")),
        (
            "chaindyn.InternalWrench",
            object_schema(
                "chaindyn.InternalWrench",
                "Internal wrench ε about the object's centre of mass (world frame) and its reference, with the load distribution c1",
                vec![("timestamp", s_time()), ("frame_id", s_str()), ("force", s_vec3()), ("torque", s_vec3()), ("force_ref", s_vec3()), ("torque_ref", s_vec3()), ("c1", s_num())],
            ),
        ),
        (
            "chaindyn.ClosureError",
            object_schema(
                "chaindyn.ClosureError",
                "Closure error removed by the projection after a step: arm 2's tool against its grasp frame on the object carried by arm 1 (m, rad)",
                vec![("timestamp", s_time()), ("linear", s_vec3()), ("angular", s_vec3()), ("norm", s_num())],
            ),
        ),
        (
            "chaindyn.ContactForce",
            object_schema(
                "chaindyn.ContactForce",
                "Contact wrench fᶜ of the robot on the environment at the contact point P (world), its constraint coordinates f₂ᶜ and their reference, and whether the unilateral condition failed",
                vec![("timestamp", s_time()), ("frame_id", s_str()), ("force", s_vec3()), ("torque", s_vec3()), ("f2c", s_array(s_num())), ("f2c_ref", s_array(s_num())), ("separated", json!({"type": "boolean"}))],
            ),
        ),
        (
            "chaindyn.ContactErrors",
            object_schema(
                "chaindyn.ContactErrors",
                "Hybrid control errors: pose error within the contact's freedoms S₁ᵀe, force error f₂ᶜ − f₂_d, and the contact drift removed by the projection",
                vec![("timestamp", s_time()), ("motion_error", s_array(s_num())), ("force_error", s_array(s_num())), ("motion_error_norm", s_num()), ("drift", s_num())],
            ),
        ),
        (
            "chaindyn.JointLimits",
            object_schema(
                "chaindyn.JointLimits",
                "Joints beyond a limit at this row, 1 or 0 per joint (named <arm>/<joint>, in state order): position outside [lower, upper], |velocity| above the velocity limit, commanded torque clipped to the effort limit",
                vec![("timestamp", s_time()), ("name", s_array(s_str())), ("position", s_array(json!({"type": "integer", "minimum": 0, "maximum": 1}))), ("velocity", s_array(json!({"type": "integer", "minimum": 0, "maximum": 1}))), ("torque", s_array(json!({"type": "integer", "minimum": 0, "maximum": 1})))],
            ),
        ),
        (
            "chaindyn.GraspMargin",
            object_schema(
                "chaindyn.GraspMargin",
                "A grasp against its contact model (contact frame: the tool frame, z into the object): margin of the tool's wrench (1 a pure push, 0 on the edge, below 0 outside what the grasp can hold, at least -1), the kind of constraint that binds (none, slip, tilt, yaw, separation; binding_code 0 to 4), normal force (N) and centre of pressure [x, y] (m; zeros without pressure); on the frictional plant only, the grasp frame's slip in the tool frame since t = 0 (distance m, angle rad), the relative twist [v; ω] of the object's grasp frame w.r.t. the tool (tool axes, m/s and rad/s) and each contact's mode in the last step (0 stick, 1 slip, 2 open, 3 no such contact; 4 per grasp)",
                vec![
                    ("timestamp", s_time()),
                    ("frame_id", s_str()),
                    ("contact", s_str()),
                    ("margin", s_num()),
                    ("binding", s_str()),
                    ("binding_code", json!({"type": "integer", "minimum": 0, "maximum": 4})),
                    ("normal_force", s_num()),
                    ("center_of_pressure", s_array(s_num())),
                    ("slip_distance", s_num()),
                    ("slip_angle", s_num()),
                    ("relative_twist", s_array(s_num())),
                    ("contact_modes", s_array(json!({"type": "integer", "minimum": 0, "maximum": 3}))),
                ],
            ),
        ),
        ("chaindyn.Energy", object_schema("chaindyn.Energy", "Total mechanical energy of arms and object (J)", vec![("timestamp", s_time()), ("total", s_num())])),
        (
            "chaindyn.TrackingError",
            object_schema(
                "chaindyn.TrackingError",
                "Object pose error: reference minus actual position (m) and rotation vector log(R_d Rᵀ) (rad), world frame",
                vec![("timestamp", s_time()), ("position", s_vec3()), ("rotation", s_vec3()), ("position_norm", s_num()), ("angle_deg", s_num())],
            ),
        ),
    ]
}

/// Topics and their schemas for arms named `arm1` and `arm2` (the default scenario's names);
/// see [`topics`] for other names.
pub const TOPICS: &[(&str, &str)] = &[
    ("/tf", "foxglove.FrameTransforms"),
    ("/scene", "foxglove.SceneUpdate"),
    ("/arm1/joint_states", "sensor_msgs/JointState"),
    ("/arm2/joint_states", "sensor_msgs/JointState"),
    ("/object/pose", "foxglove.PoseInFrame"),
    ("/object/twist", "chaindyn.Twist"),
    ("/internal_wrench", "chaindyn.InternalWrench"),
    ("/contact_wrench/arm1", "chaindyn.Wrench"),
    ("/contact_wrench/arm2", "chaindyn.Wrench"),
    ("/closure_error", "chaindyn.ClosureError"),
    ("/energy", "chaindyn.Energy"),
    ("/tracking_error", "chaindyn.TrackingError"),
    ("/limits", "chaindyn.JointLimits"),
];

/// Topics and their schemas for arms named `names`: `/<name>/joint_states` and
/// `/contact_wrench/<name>` ([`TOPICS`] for the names `arm1` and `arm2`).
pub fn topics(names: &[String; 2]) -> Vec<(String, &'static str)> {
    TOPICS
        .iter()
        .map(|&(topic, schema)| {
            let topic = match topic {
                "/arm1/joint_states" => format!("/{}/joint_states", names[0]),
                "/arm2/joint_states" => format!("/{}/joint_states", names[1]),
                "/contact_wrench/arm1" => format!("/contact_wrench/{}", names[0]),
                "/contact_wrench/arm2" => format!("/contact_wrench/{}", names[1]),
                other => other.to_string(),
            };
            (topic, schema)
        })
        .collect()
}

/// The `/grasp/<name>` topics of the grasps of `plant` that are not rigid (a rigid grasp has
/// no margin and no topic).
pub fn grasp_topics(names: &[String; 2], plant: &DualArmModel) -> Vec<(String, &'static str)> {
    (0..2).filter(|&i| *plant.object().contact(i) != GraspContact::Rigid).map(|i| (format!("/grasp/{}", names[i]), "chaindyn.GraspMargin")).collect()
}

/// Every topic of a run of `plant` with arms named `names`: [`topics`], then [`grasp_topics`].
pub fn run_topics(names: &[String; 2], plant: &DualArmModel) -> Vec<(String, &'static str)> {
    let mut t = topics(names);
    t.extend(grasp_topics(names, plant));
    t
}

/// A frame-locked scene entity in `frame`: a sphere at its origin and a cylinder from there to
/// `to` (the next joint), in the frame's coordinates.
pub(crate) fn segment_entity(t: f64, frame: String, id: String, to: Vector3<f64>) -> Value {
    let grey = json!({"r": 0.75, "g": 0.75, "b": 0.78, "a": 1.0});
    let orange = json!({"r": 0.95, "g": 0.55, "b": 0.15, "a": 1.0});
    let len = to.norm();
    let mut cylinders = Vec::new();
    if len > 1e-6 {
        let rot = UnitQuaternion::rotation_between(&Vector3::z(), &(to / len)).unwrap_or_else(|| UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI));
        let mid = to * 0.5;
        cylinders.push(json!({"pose": {"position": v3(mid.as_slice()), "orientation": {"x": rot.i, "y": rot.j, "z": rot.k, "w": rot.w}},
            "size": {"x": 0.06, "y": 0.06, "z": len}, "bottom_scale": 1.0, "top_scale": 1.0, "color": grey}));
    }
    let sphere = json!({"pose": {"position": v3(&[0.0, 0.0, 0.0]), "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}}, "size": {"x": 0.08, "y": 0.08, "z": 0.08}, "color": orange});
    json!({"timestamp": time(t), "frame_id": frame, "id": id, "lifetime": {"sec": 0, "nsec": 0}, "frame_locked": true, "metadata": [],
           "arrows": [], "cubes": [], "spheres": [sphere], "cylinders": cylinders, "lines": [], "triangles": [], "texts": [], "models": []})
}

/// A frame-locked box of `size` centred at `center` in `frame`.
pub(crate) fn box_entity(t: f64, frame: &str, id: &str, center: [f64; 3], size: [f64; 3], color: Value) -> Value {
    json!({"timestamp": time(t), "frame_id": frame, "id": id, "lifetime": {"sec": 0, "nsec": 0}, "frame_locked": true, "metadata": [],
        "arrows": [], "cubes": [{"pose": {"position": v3(&center), "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}}, "size": v3(&size), "color": color}],
        "spheres": [], "cylinders": [], "lines": [], "triangles": [], "texts": [], "models": []})
}

/// The segments of an arm named `name` (frames `name/<link>`): base to first joint, each body to
/// the next joint, the last body to the tool.
pub(crate) fn arm_entities(t: f64, model: &Model, name: &str) -> Vec<Value> {
    let n = model.dof();
    let mut entities = vec![segment_entity(t, format!("{name}/{}", model.base_link()), format!("{name}/base"), model.joints()[0].placement.translation)];
    for i in 0..n {
        let to = if i + 1 < n { model.joints()[i + 1].placement.translation } else { model.tool_placement().translation };
        entities.push(segment_entity(t, format!("{name}/{}", body_frame(model, i)), format!("{name}/body{i}"), to));
    }
    entities
}

/// Name of body `i`'s frame: the link at its joint (placement identity).
pub(crate) fn body_frame(model: &Model, i: usize) -> &str {
    model.frames().iter().find(|f| f.body == BodyRef::Body(i)).map(|f| f.name.as_str()).unwrap_or("?")
}

/// The frame names of an arm on `/tf`: `name/<link>` for each of its frames, then `name/tool`.
pub(crate) fn frame_names(model: &Model, name: &str) -> Vec<String> {
    model.frames().iter().map(|f| format!("{name}/{}", f.name)).chain(std::iter::once(format!("{name}/tool"))).collect()
}

/// The world transforms of every frame of an arm at `q`, named by [`frame_names`].
pub(crate) fn arm_transforms<'a>(t: f64, model: &Model, data: &mut Data, names: &'a [String], q: &[f64], out: &mut Vec<Tf<'a>>) {
    forward_kinematics(model, data, q);
    frame_placements(model, data);
    for (name, x) in names.iter().zip(data.frame_poses.iter().chain(std::iter::once(&data.tool_pose))) {
        out.push(Tf::new(t, name, x));
    }
}

/// Where a log's bytes go: a file, or (in tests) any seekable writer.
pub trait LogSink: Write + Seek + Send {}
impl<W: Write + Seek + Send> LogSink for W {}

/// Simulated time between two closed chunks: each chunk is finished and flushed to the file
/// once a row at least this much later than the last closed one is logged, so that a process
/// killed outright loses at most this much of the log plus what is queued to the writer.
pub const CHUNK_PERIOD: f64 = 0.25;

/// One line for a failed write to the log at `path`, with the operating system's cause
/// ("no space left on device" for a full disk).
pub fn write_error(path: &Path, e: &std::io::Error) -> String {
    let full = e.kind() == std::io::ErrorKind::StorageFull || e.raw_os_error() == Some(28);
    let quota = e.kind() == std::io::ErrorKind::QuotaExceeded;
    let cause = if full {
        "no space left on device".to_string()
    } else if quota {
        "disk quota exceeded".to_string()
    } else {
        e.to_string()
    };
    format!("cannot write the log '{}': {cause}", path.display())
}

/// [`write_error`] for an error of the MCAP writer (its I/O error dug out).
pub fn mcap_error(path: &Path, e: &mcap::McapError) -> String {
    match e {
        mcap::McapError::Io(io) => write_error(path, io),
        other => format!("cannot write the log '{}': {other}", path.display()),
    }
}

/// An MCAP file being written: schemas and channels registered up front, JSON messages.
pub struct LogWriter {
    writer: Writer<BufWriter<Box<dyn LogSink>>>,
    /// The file's name in errors.
    path: PathBuf,
    channels: BTreeMap<String, u16>,
    sequence: u32,
    /// The message being serialised (reused).
    buf: Vec<u8>,
    /// Log time from which the next message first closes the open chunk.
    next_chunk: f64,
}

impl LogWriter {
    /// Create the file with the given topics (topic, schema name from [`schemas`]) and write the
    /// metadata record.
    pub fn create(path: &Path, topics: &[(String, &'static str)], metadata: BTreeMap<String, String>) -> Result<Self, String> {
        let file = File::create(path).map_err(|e| format!("cannot create '{}': {e}", path.display()))?;
        Self::on(Box::new(file), path, topics, metadata)
    }

    /// The same on any sink; `path` names it in errors.
    pub fn on(sink: Box<dyn LogSink>, path: &Path, topics: &[(String, &'static str)], metadata: BTreeMap<String, String>) -> Result<Self, String> {
        let err = |e: mcap::McapError| mcap_error(path, &e);
        // zstd at level 1 (level 3 cost ~10 % of a run), compressed on the calling thread — the
        // log's writer thread (see `pipe`): zstd's own worker pool only added hand-overs (the
        // caller waited for each chunk's job) and threads on a two-core machine.
        let mut writer = mcap::WriteOptions::new().compression_level(1).compression_threads(0).create(BufWriter::new(sink)).map_err(err)?;
        let all = schemas();
        let mut schema_ids = BTreeMap::new();
        let mut channels = BTreeMap::new();
        for (topic, schema) in topics {
            let id = match schema_ids.get(schema) {
                Some(id) => *id,
                None => {
                    let body = &all.iter().find(|(n, _)| n == schema).ok_or_else(|| format!("no schema {schema}"))?.1;
                    let id = writer.add_schema(schema, "jsonschema", body.to_string().as_bytes()).map_err(err)?;
                    schema_ids.insert(*schema, id);
                    id
                }
            };
            channels.insert(topic.clone(), writer.add_channel(id, topic, "json", &BTreeMap::new()).map_err(err)?);
        }
        writer.write_metadata(&Metadata { name: "chaindyn".into(), metadata }).map_err(err)?;
        Ok(Self { writer, path: path.to_path_buf(), channels, sequence: 0, buf: Vec::with_capacity(4096), next_chunk: CHUNK_PERIOD })
    }

    /// One JSON message on `topic` at log time `t` (non-finite numbers become `null`). The
    /// first message at or past the next chunk time closes the open chunk and flushes it to
    /// the file first (see [`CHUNK_PERIOD`]).
    pub fn write<M: Serialize + ?Sized>(&mut self, topic: &str, t: f64, msg: &M) -> Result<(), String> {
        let channel_id = *self.channels.get(topic).ok_or_else(|| format!("no channel {topic} in the log"))?;
        if t >= self.next_chunk {
            self.writer.flush().map_err(|e| mcap_error(&self.path, &e))?;
            self.next_chunk = t + CHUNK_PERIOD;
        }
        let header = MessageHeader { channel_id, sequence: self.sequence, log_time: nanos(t), publish_time: nanos(t) };
        self.sequence = self.sequence.wrapping_add(1);
        self.buf.clear();
        serde_json::to_writer(&mut self.buf, msg).map_err(|e| e.to_string())?;
        self.writer.write_to_known_channel(&header, &self.buf).map_err(|e| mcap_error(&self.path, &e))
    }

    /// Write the summary and index and flush: the file is complete and valid after this.
    pub fn finish(mut self) -> Result<(), String> {
        self.writer.finish().map_err(|e| mcap_error(&self.path, &e))?;
        let path = self.path;
        self.writer.into_inner().flush().map_err(|e| write_error(&path, &e))
    }
}

/// Where each channel of a closed-chain [`Record`] ([`Record::CHANNELS`]) is written in the
/// log: its topics and fields (`<arm>` stands for each arm's name, whose part of a per-joint
/// or per-grasp channel it holds), in the order of the schema.
pub const LOGGED_CHANNELS: &[(&str, &[(&str, &str)])] = &[
    ("t", &[("/tf", "log_time")]),
    ("q", &[("/<arm>/joint_states", "position")]),
    ("qd", &[("/<arm>/joint_states", "velocity")]),
    ("tau", &[("/<arm>/joint_states", "effort")]),
    ("object_pose", &[("/object/pose", "pose.position"), ("/object/pose", "pose.orientation")]),
    ("object_twist", &[("/object/twist", "linear"), ("/object/twist", "angular")]),
    ("eps", &[("/internal_wrench", "force"), ("/internal_wrench", "torque")]),
    ("eps_ref", &[("/internal_wrench", "force_ref"), ("/internal_wrench", "torque_ref")]),
    ("f", &[("/contact_wrench/<arm>", "force"), ("/contact_wrench/<arm>", "torque")]),
    ("c1", &[("/internal_wrench", "c1")]),
    ("closure_error", &[("/closure_error", "linear"), ("/closure_error", "angular")]),
    ("energy", &[("/energy", "total")]),
    ("pose_error", &[("/tracking_error", "position"), ("/tracking_error", "rotation")]),
    ("limits", &[("/limits", "position"), ("/limits", "velocity"), ("/limits", "torque")]),
    ("grasp_margin", &[("/grasp/<arm>", "margin")]),
    ("grasp_binding", &[("/grasp/<arm>", "binding_code")]),
    ("grasp_normal", &[("/grasp/<arm>", "normal_force")]),
    ("grasp_cop", &[("/grasp/<arm>", "center_of_pressure")]),
    ("grasp_slip_distance", &[("/grasp/<arm>", "slip_distance")]),
    ("grasp_slip_angle", &[("/grasp/<arm>", "slip_angle")]),
    ("grasp_relative_twist", &[("/grasp/<arm>", "relative_twist")]),
    ("grasp_contact_mode", &[("/grasp/<arm>", "contact_modes")]),
];

/// The channels of a closed-chain [`Record`] that the log leaves out, each with the reason
/// (docs/logs.md says the same).
pub const UNLOGGED_CHANNELS: &[(&str, &str)] = &[
    ("y", "the object's required wrench follows from the two tools' wrenches"),
    ("c", "each arm's share; arm 1's is `c1`, and two arms share the rest"),
    ("saturated", "the torque flags of `/limits` name each clipped joint"),
    ("force_policy", "the summary counts its rows (`policy:` line), and a fixed policy is the scenario's"),
];

/// One recorded row of a closed-chain run, copied out of the [`Record`] for the writer thread
/// (buffers reused from row to row): a field per logged channel ([`LOGGED_CHANNELS`]), of its
/// name, in the schema's order (a test compares its `Debug` text with the record's rows).
#[derive(Debug, Default)]
pub struct DualRow {
    t: f64,
    q: Vec<f64>,
    qd: Vec<f64>,
    tau: Vec<f64>,
    /// Row-major 4 × 4.
    object_pose: [f64; 16],
    object_twist: [f64; 6],
    eps: [f64; 6],
    eps_ref: [f64; 6],
    /// Arms 1 and 2 (the log's two arms).
    f: [f64; 12],
    c1: f64,
    closure_error: [f64; 6],
    energy: f64,
    pose_error: [f64; 6],
    limits: Vec<u8>,
    grasp_margin: [f64; 2],
    grasp_binding: [u8; 2],
    grasp_normal: [f64; 2],
    grasp_cop: [f64; 4],
    grasp_slip_distance: [f64; 2],
    grasp_slip_angle: [f64; 2],
    grasp_relative_twist: [f64; 12],
    grasp_contact_mode: [u8; 8],
}

/// `dst` = `src` without reallocating once `dst` has grown to its length.
pub(crate) fn copy_into(dst: &mut Vec<f64>, src: &[f64]) {
    dst.clear();
    dst.extend_from_slice(src);
}

impl DualRow {
    /// Copy row `k` of `rec`.
    pub fn copy_from(&mut self, rec: &Record, k: usize) {
        let n = rec.dof;
        self.t = rec.t[k];
        copy_into(&mut self.q, &rec.q[n * k..n * (k + 1)]);
        copy_into(&mut self.qd, &rec.qd[n * k..n * (k + 1)]);
        copy_into(&mut self.tau, &rec.tau[n * k..n * (k + 1)]);
        self.object_pose.copy_from_slice(&rec.object_pose[16 * k..16 * (k + 1)]);
        // The log is written for two arms: arm 2's block of ε and of the closure error, arms 1
        // and 2 of the per-arm channels.
        let e = rec.internal;
        for (dst, src) in [(&mut self.eps, &rec.eps), (&mut self.eps_ref, &rec.eps_ref), (&mut self.closure_error, &rec.closure_error)] {
            dst.copy_from_slice(&src[e * k..e * k + 6]);
        }
        for (dst, src) in [(&mut self.object_twist, &rec.object_twist), (&mut self.pose_error, &rec.pose_error)] {
            dst.copy_from_slice(Record::row6(src, k));
        }
        self.f.copy_from_slice(&rec.f[6 * rec.arms * k..6 * rec.arms * k + 12]);
        self.c1 = rec.c1[k];
        self.energy = rec.energy[k];
        self.limits.clear();
        self.limits.extend_from_slice(rec.limits_row(k));
        let a = rec.arms;
        self.grasp_margin.copy_from_slice(&rec.grasp_margin[a * k..a * k + 2]);
        self.grasp_binding.copy_from_slice(&rec.grasp_binding[a * k..a * k + 2]);
        self.grasp_normal.copy_from_slice(&rec.grasp_normal[a * k..a * k + 2]);
        self.grasp_cop.copy_from_slice(&rec.grasp_cop[2 * a * k..2 * a * k + 4]);
        self.grasp_slip_distance.copy_from_slice(&rec.grasp_slip_distance[a * k..a * k + 2]);
        self.grasp_slip_angle.copy_from_slice(&rec.grasp_slip_angle[a * k..a * k + 2]);
        self.grasp_relative_twist.copy_from_slice(&rec.grasp_relative_twist[6 * a * k..6 * a * k + 12]);
        self.grasp_contact_mode.copy_from_slice(&rec.grasp_contact_mode[4 * a * k..4 * a * k + 8]);
    }
}

/// An open log of one closed-chain run.
pub struct RunLog {
    log: LogWriter,
    names: [String; 2],
    /// `/<name>/joint_states` and `/contact_wrench/<name>` of each arm.
    joint_topics: [String; 2],
    wrench_topics: [String; 2],
    frames: [Vec<String>; 2],
    arms: [Model; 2],
    data: [Data; 2],
    box_size: [f64; 3],
    /// `/limits`: the joints' names and the message's buffers.
    limit_names: Vec<String>,
    limit_arrays: LimitArrays,
    /// `/grasp/<name>` of each grasp that is not rigid, with its contact model's name.
    /// and the frame of its contact (`<name>/tool`).
    grasp_topics: [Option<(String, &'static str, String)>; 2],
    /// Whether the run's plant is frictional: `/grasp/<name>` then carries the slip fields.
    frictional: bool,
}

impl RunLog {
    /// Create the file and write the metadata record.
    pub fn create(path: &Path, plant: &DualArmModel, names: &[String; 2], box_size: Option<[f64; 3]>, metadata: BTreeMap<String, String>) -> Result<Self, String> {
        let log = LogWriter::create(path, &run_topics(names, plant), metadata)?;
        Ok(Self::with_writer(log, plant, names, box_size))
    }

    /// The same on any sink; `path` names it in errors.
    pub fn on(sink: Box<dyn LogSink>, path: &Path, plant: &DualArmModel, names: &[String; 2], box_size: Option<[f64; 3]>, metadata: BTreeMap<String, String>) -> Result<Self, String> {
        let log = LogWriter::on(sink, path, &run_topics(names, plant), metadata)?;
        Ok(Self::with_writer(log, plant, names, box_size))
    }

    fn with_writer(log: LogWriter, plant: &DualArmModel, names: &[String; 2], box_size: Option<[f64; 3]>) -> Self {
        let arms = [plant.arm(0).clone(), plant.arm(1).clone()];
        let data = [Data::new(&arms[0]), Data::new(&arms[1])];
        let frames = [frame_names(&arms[0], &names[0]), frame_names(&arms[1], &names[1])];
        let joint_topics = [format!("/{}/joint_states", names[0]), format!("/{}/joint_states", names[1])];
        let wrench_topics = [format!("/contact_wrench/{}", names[0]), format!("/contact_wrench/{}", names[1])];
        let limit_names = limit_names(&[(&names[0], &arms[0]), (&names[1], &arms[1])]);
        let grasp_topics = [0, 1].map(|i| {
            let c = plant.object().contact(i);
            (*c != GraspContact::Rigid).then(|| (format!("/grasp/{}", names[i]), c.name(), format!("{}/tool", names[i])))
        });
        Self { log, names: names.clone(), joint_topics, wrench_topics, frames, arms, data, box_size: box_size.unwrap_or([0.1, 0.1, 0.1]), limit_names, limit_arrays: LimitArrays::default(), grasp_topics, frictional: false }
    }

    /// Mark the run as one on the frictional plant: each `/grasp/<name>` message then carries
    /// the grasp's slip, relative twist and contact modes (a welded run's messages do not).
    pub fn frictional(mut self, frictional: bool) -> Self {
        self.frictional = frictional;
        self
    }

    fn write<M: Serialize + ?Sized>(&mut self, topic: &str, t: f64, msg: &M) -> Result<(), String> {
        self.log.write(topic, t, msg)
    }

    /// The scene: each body drawn as a cylinder from its joint to the next (frame-locked to the
    /// body's frame), joints as spheres, the object as a box. Written once.
    pub fn scene(&mut self, t: f64) -> Result<(), String> {
        let mut entities = Vec::new();
        for (a, model) in self.arms.iter().enumerate() {
            entities.extend(arm_entities(t, model, &self.names[a]));
        }
        entities.push(box_entity(t, "object", "object", [0.0; 3], self.box_size, json!({"r": 0.2, "g": 0.5, "b": 0.9, "a": 0.9})));
        self.write("/scene", t, &json!({"deletions": [], "entities": entities}))
    }

    /// Every channel for one recorded row.
    pub fn row(&mut self, r: &DualRow) -> Result<(), String> {
        let t = r.t;
        let (q, qd, tau) = (&r.q[..], &r.qd[..], &r.tau[..]);
        let m = &r.object_pose;
        let xc = SE3::new(nalgebra::Matrix3::new(m[0], m[1], m[2], m[4], m[5], m[6], m[8], m[9], m[10]), Vector3::new(m[3], m[7], m[11]));
        // Frames.
        let mut transforms = Vec::with_capacity(self.frames[0].len() + self.frames[1].len() + 1);
        let mut offset = 0;
        for a in 0..2 {
            let model = &self.arms[a];
            let na = model.dof();
            let qa = &q[offset..offset + na];
            arm_transforms(t, model, &mut self.data[a], &self.frames[a], qa, &mut transforms);
            let js = JointStateMsg::new(t, model.joint_names(), qa, &qd[offset..offset + na], &tau[offset..offset + na]);
            self.log.write(&self.joint_topics[a], t, &js)?;
            offset += na;
        }
        transforms.push(Tf::new(t, "object", &xc));
        self.log.write("/tf", t, &Transforms { transforms: &transforms })?;
        let ts = stamp(t);
        let pose = PoseMsg { position: V3::of(xc.translation.as_slice()), orientation: Quat::of(&xc.rotation) };
        self.log.write("/object/pose", t, &PoseInFrame { timestamp: ts, frame_id: "world", pose })?;
        let tw = &r.object_twist;
        self.log.write("/object/twist", t, &TwistMsg { timestamp: ts, frame_id: "world", linear: V3::of(&tw[..3]), angular: V3::of(&tw[3..]) })?;
        let (e, er) = (&r.eps, &r.eps_ref);
        let iw = InternalWrenchMsg { timestamp: ts, frame_id: "world", force: V3::of(&e[..3]), torque: V3::of(&e[3..]), force_ref: V3::of(&er[..3]), torque_ref: V3::of(&er[3..]), c1: r.c1 };
        self.log.write("/internal_wrench", t, &iw)?;
        for (topic, f) in [(&self.wrench_topics[0], &r.f[..6]), (&self.wrench_topics[1], &r.f[6..])] {
            self.log.write(topic, t, &WrenchMsg { timestamp: ts, frame_id: "world", force: V3::of(&f[..3]), torque: V3::of(&f[3..]) })?;
        }
        let c = &r.closure_error;
        let cn = c.iter().map(|x| x * x).sum::<f64>().sqrt();
        self.log.write("/closure_error", t, &ClosureErrorMsg { timestamp: ts, linear: V3::of(&c[..3]), angular: V3::of(&c[3..]), norm: cn })?;
        self.log.write("/energy", t, &EnergyMsg { timestamp: ts, total: r.energy })?;
        let pe = &r.pose_error;
        let (pn, an) = (Vector3::new(pe[0], pe[1], pe[2]).norm(), Vector3::new(pe[3], pe[4], pe[5]).norm());
        self.log.write("/tracking_error", t, &TrackingErrorMsg { timestamp: ts, position: V3::of(&pe[..3]), rotation: V3::of(&pe[3..]), position_norm: pn, angle_deg: an.to_degrees() })?;
        let limits = self.limit_arrays.message(t, &self.limit_names, &r.limits);
        self.log.write("/limits", t, &limits)?;
        for i in 0..2 {
            if let Some((topic, contact, frame)) = &self.grasp_topics[i] {
                let binding = Binding::ALL.get(usize::from(r.grasp_binding[i])).copied().unwrap_or(Binding::None);
                let msg = GraspMsg {
                    timestamp: ts,
                    frame_id: frame,
                    contact: *contact,
                    margin: r.grasp_margin[i],
                    binding: binding.name(),
                    binding_code: binding.index(),
                    normal_force: r.grasp_normal[i],
                    center_of_pressure: [r.grasp_cop[2 * i], r.grasp_cop[2 * i + 1]],
                    slip: self.frictional.then(|| {
                        let mut relative_twist = [0.0; 6];
                        relative_twist.copy_from_slice(&r.grasp_relative_twist[6 * i..6 * i + 6]);
                        let mut contact_modes = [0; 4];
                        contact_modes.copy_from_slice(&r.grasp_contact_mode[4 * i..4 * i + 4]);
                        GraspSlipMsg { slip_distance: r.grasp_slip_distance[i], slip_angle: r.grasp_slip_angle[i], relative_twist, contact_modes }
                    }),
                };
                self.log.write(topic, t, &msg)?;
            }
        }
        Ok(())
    }

    /// Write the summary and index: the file is complete and valid after this.
    pub fn finish(self) -> Result<(), String> {
        self.log.finish()
    }
}

impl RowSink for RunLog {
    type Row = DualRow;
    fn write_row(&mut self, row: &DualRow) -> Result<(), String> {
        self.row(row)
    }
    fn finish(self) -> Result<(), String> {
        RunLog::finish(self)
    }
}
