//! MCAP logs of a contact run: the robot, the environment and the contact frame on `/tf`, a
//! scene, joint states, `/contact/force` and `/contact/errors`.

use crate::log::{arm_entities, arm_transforms, box_entity, copy_into, frame_names, limit_names, stamp, JointStateMsg, LimitArrays, LogSink, LogWriter, Tf, Time, Transforms, V3};
use crate::pipe::RowSink;
use chaindyn::contact::Environment;
use chaindyn::control::Circle;
use chaindyn::sim::{ContactRecord, ContactSimulation};
use chaindyn::{Data, Model};
use serde::Serialize;
use serde_json::json;
use std::collections::BTreeMap;
use std::path::Path;

pub const CONTACT_TOPICS: &[(&str, &str)] = &[
    ("/tf", "foxglove.FrameTransforms"),
    ("/scene", "foxglove.SceneUpdate"),
    ("/robot/joint_states", "sensor_msgs/JointState"),
    ("/environment/joint_states", "sensor_msgs/JointState"),
    ("/contact/force", "chaindyn.ContactForce"),
    ("/contact/errors", "chaindyn.ContactErrors"),
    ("/limits", "chaindyn.JointLimits"),
];

fn contact_topics() -> Vec<(String, &'static str)> {
    CONTACT_TOPICS.iter().map(|&(t, s)| (t.to_string(), s)).collect()
}

/// Where each channel of a [`ContactRecord`] ([`ContactRecord::CHANNELS`]) is written in the
/// log: its topics and fields, in the order of the schema (the environment's coordinates: a
/// passive mechanism's joint states, a free body's pose on `/tf`).
pub const LOGGED_CONTACT_CHANNELS: &[(&str, &[(&str, &str)])] = &[
    ("t", &[("/tf", "log_time")]),
    ("q", &[("/robot/joint_states", "position")]),
    ("qd", &[("/robot/joint_states", "velocity")]),
    ("env_q", &[("/environment/joint_states", "position"), ("/tf", "environment/body")]),
    ("env_v", &[("/environment/joint_states", "velocity")]),
    ("fc", &[("/contact/force", "force"), ("/contact/force", "torque")]),
    ("f2c", &[("/contact/force", "f2c")]),
    ("motion_error", &[("/contact/errors", "motion_error")]),
    ("force_error", &[("/contact/errors", "force_error")]),
    ("drift", &[("/contact/errors", "drift")]),
    ("separated", &[("/contact/force", "separated")]),
    ("limits", &[("/limits", "position"), ("/limits", "velocity"), ("/limits", "torque")]),
];

/// The channels of a [`ContactRecord`] that the log leaves out, each with the reason
/// (docs/logs.md says the same).
pub const UNLOGGED_CONTACT_CHANNELS: &[(&str, &str)] = &[
    ("ee_q", "a compliant wrist's end effector is in the record only"),
    ("ee_v", "its twist as well"),
    ("f_r", "the controller's commanded wrench is in the record only"),
    ("applied", "the wrench on the robot body is in the record only"),
    ("tipped", "`separated` marks the rows where a face tips as well"),
];

/// One recorded row of a contact run, copied out of the [`ContactRecord`] for the writer thread
/// (buffers reused from row to row): a field per logged channel ([`LOGGED_CONTACT_CHANNELS`]),
/// of its name, in the schema's order (a test compares its `Debug` text with the record's rows).
#[derive(Debug, Default)]
pub struct ContactRow {
    t: f64,
    q: Vec<f64>,
    qd: Vec<f64>,
    env_q: Vec<f64>,
    env_v: Vec<f64>,
    fc: [f64; 6],
    f2c: [f64; 6],
    motion_error: [f64; 6],
    force_error: [f64; 6],
    drift: f64,
    separated: bool,
    limits: Vec<u8>,
}

impl ContactRow {
    /// Copy row `k` of `rec`.
    pub fn copy_from(&mut self, rec: &ContactRecord, k: usize) {
        let (n, nqe, nve) = (rec.n, rec.nqe, rec.nve);
        self.t = rec.t[k];
        copy_into(&mut self.q, &rec.q[n * k..n * (k + 1)]);
        copy_into(&mut self.qd, &rec.qd[n * k..n * (k + 1)]);
        copy_into(&mut self.env_q, &rec.env_q[nqe * k..nqe * (k + 1)]);
        copy_into(&mut self.env_v, &rec.env_v[nve * k..nve * (k + 1)]);
        self.fc.copy_from_slice(rec.fc[k].as_slice());
        self.f2c.copy_from_slice(rec.f2c[k].as_slice());
        self.motion_error.copy_from_slice(rec.motion_error[k].as_slice());
        self.force_error.copy_from_slice(rec.force_error[k].as_slice());
        self.drift = rec.drift[k];
        self.separated = rec.separated[k];
        self.limits.clear();
        self.limits.extend_from_slice(rec.limits_row(k));
    }
}

pub struct ContactLog {
    log: LogWriter,
    robot: Model,
    robot_data: Data,
    environment: Environment,
    env_data: Option<Data>,
    surface: chaindyn::SE3,
    /// `/tf` frame names of the robot and of a passive environment.
    robot_frames: Vec<String>,
    env_frames: Vec<String>,
    /// Constraint directions d and the commanded f₂ᶜ.
    d: usize,
    f2_ref: Vec<f64>,
    /// `/limits`: the robot's joint names and the message's buffers.
    limit_names: Vec<String>,
    limit_arrays: LimitArrays,
}

#[derive(Serialize)]
struct ContactForceMsg<'a> {
    timestamp: Time,
    frame_id: &'static str,
    force: V3,
    torque: V3,
    f2c: &'a [f64],
    f2c_ref: &'a [f64],
    separated: bool,
}

#[derive(Serialize)]
struct ContactErrorsMsg<'a> {
    timestamp: Time,
    motion_error: &'a [f64],
    force_error: &'a [f64],
    motion_error_norm: f64,
    drift: f64,
}

impl ContactLog {
    /// Create the file and write the metadata record; `f2_ref` is the commanded f₂ᶜ.
    pub fn create(path: &Path, sim: &ContactSimulation<Circle>, surface: chaindyn::SE3, f2_ref: &[f64], metadata: BTreeMap<String, String>) -> Result<Self, String> {
        let log = LogWriter::create(path, &contact_topics(), metadata)?;
        Ok(Self::with_writer(log, sim, surface, f2_ref))
    }

    /// The same on any sink; `path` names it in errors.
    pub fn on(sink: Box<dyn LogSink>, path: &Path, sim: &ContactSimulation<Circle>, surface: chaindyn::SE3, f2_ref: &[f64], metadata: BTreeMap<String, String>) -> Result<Self, String> {
        let log = LogWriter::on(sink, path, &contact_topics(), metadata)?;
        Ok(Self::with_writer(log, sim, surface, f2_ref))
    }

    fn with_writer(log: LogWriter, sim: &ContactSimulation<Circle>, surface: chaindyn::SE3, f2_ref: &[f64]) -> Self {
        let robot = sim.robot().clone();
        let robot_data = Data::new(&robot);
        let environment = sim.environment().clone();
        let (env_data, env_frames) = match &environment {
            Environment::Passive(m) => (Some(Data::new(m.model())), frame_names(m.model(), "environment")),
            _ => (None, Vec::new()),
        };
        let robot_frames = frame_names(&robot, "robot");
        let d = sim.record().d;
        let limit_names = limit_names(&[("robot", &robot)]);
        Self { log, robot, robot_data, environment, env_data, surface, robot_frames, env_frames, d, f2_ref: f2_ref.to_vec(), limit_names, limit_arrays: LimitArrays::default() }
    }

    /// The scene (once): the robot's and a passive mechanism's links, the surface as a slab.
    pub fn scene(&mut self, t: f64) -> Result<(), String> {
        let mut entities = arm_entities(t, &self.robot, "robot");
        if let Environment::Passive(m) = &self.environment {
            entities.extend(arm_entities(t, m.model(), "environment"));
        }
        entities.push(box_entity(t, "contact", "surface", [0.0, 0.0, -0.005], [0.3, 0.3, 0.01], json!({"r": 0.3, "g": 0.7, "b": 0.4, "a": 0.8})));
        self.log.write("/scene", t, &json!({"deletions": [], "entities": entities}))
    }

    /// Every channel for one recorded row.
    pub fn row(&mut self, r: &ContactRow) -> Result<(), String> {
        let (t, d) = (r.t, self.d);
        let (q, qd, qe, ve) = (&r.q[..], &r.qd[..], &r.env_q[..], &r.env_v[..]);
        let mut transforms = Vec::with_capacity(self.robot_frames.len() + self.env_frames.len() + 2);
        arm_transforms(t, &self.robot, &mut self.robot_data, &self.robot_frames, q, &mut transforms);
        let env = &self.environment;
        let body = match (env, &mut self.env_data) {
            (Environment::Passive(m), Some(data)) => {
                arm_transforms(t, m.model(), data, &self.env_frames, qe, &mut transforms);
                data.tool_pose
            }
            (Environment::Fixed { pose }, _) => *pose,
            _ => chaindyn::SE3::new(Environment::free_body_rotation(qe), nalgebra::Vector3::new(qe[0], qe[1], qe[2])),
        };
        if !matches!(env, Environment::Passive(_)) {
            transforms.push(Tf::new(t, "environment/body", &body));
        }
        let contact = body * self.surface;
        transforms.push(Tf::new(t, "contact", &contact));
        self.log.write("/tf", t, &Transforms { transforms: &transforms })?;
        self.log.write("/robot/joint_states", t, &JointStateMsg::new(t, self.robot.joint_names(), q, qd, &[]))?;
        if let Environment::Passive(m) = env {
            self.log.write("/environment/joint_states", t, &JointStateMsg::new(t, m.model().joint_names(), qe, ve, &[]))?;
        }
        let fc = &r.fc;
        let ts = stamp(t);
        let force = ContactForceMsg {
            timestamp: ts,
            frame_id: "world",
            force: V3::of(&fc[..3]),
            torque: V3::of(&fc[3..]),
            f2c: &r.f2c[..d],
            f2c_ref: &self.f2_ref[..d],
            separated: r.separated,
        };
        self.log.write("/contact/force", t, &force)?;
        let me = &r.motion_error[..6 - d];
        let norm = me.iter().map(|x| x * x).sum::<f64>().sqrt();
        let errors = ContactErrorsMsg { timestamp: ts, motion_error: me, force_error: &r.force_error[..d], motion_error_norm: norm, drift: r.drift };
        self.log.write("/contact/errors", t, &errors)?;
        let limits = self.limit_arrays.message(t, &self.limit_names, &r.limits);
        self.log.write("/limits", t, &limits)
    }

    pub fn finish(self) -> Result<(), String> {
        self.log.finish()
    }
}

impl RowSink for ContactLog {
    type Row = ContactRow;
    fn write_row(&mut self, row: &ContactRow) -> Result<(), String> {
        self.row(row)
    }
    fn finish(self) -> Result<(), String> {
        ContactLog::finish(self)
    }
}
