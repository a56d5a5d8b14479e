//! MCAP logs of a contact run: the robot, the environment and the contact frame on `/tf`, a
//! scene, joint states, `/contact/force` and `/contact/errors`.

use crate::log::{arm_entities, arm_transforms, box_entity, frame_names, stamp, JointStateMsg, LogWriter, Tf, Time, Transforms, V3};
use serde::Serialize;
use chaindyn::contact::{Circle, Environment, Simulation};
use chaindyn::{Data, Model};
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
];

pub struct ContactLog {
    log: LogWriter,
    robot: Model,
    robot_data: Data,
    env_data: Option<Data>,
    surface: chaindyn::SE3,
    /// `/tf` frame names of the robot and of a passive environment.
    robot_frames: Vec<String>,
    env_frames: Vec<String>,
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
    pub fn create(path: &Path, sim: &Simulation<Circle>, surface: chaindyn::SE3, metadata: BTreeMap<String, String>) -> Result<Self, String> {
        let log = LogWriter::create(path, CONTACT_TOPICS, metadata)?;
        let robot = sim.robot().clone();
        let robot_data = Data::new(&robot);
        let env_data = match sim.environment() {
            Environment::Passive(m) => Some(Data::new(m.model())),
            _ => None,
        };
        let robot_frames = frame_names(&robot, "robot");
        let env_frames = match sim.environment() {
            Environment::Passive(m) => frame_names(m.model(), "environment"),
            _ => Vec::new(),
        };
        Ok(Self { log, robot, robot_data, env_data, surface, robot_frames, env_frames })
    }

    /// The scene (once): the robot's and a passive mechanism's links, the surface as a slab.
    pub fn scene(&mut self, sim: &Simulation<Circle>, t: f64) -> Result<(), String> {
        let mut entities = arm_entities(t, &self.robot, "robot");
        if let Environment::Passive(m) = sim.environment() {
            entities.extend(arm_entities(t, m.model(), "environment"));
        }
        entities.push(box_entity(t, "contact", "surface", [0.0, 0.0, -0.005], [0.3, 0.3, 0.01], json!({"r": 0.3, "g": 0.7, "b": 0.4, "a": 0.8})));
        self.log.write("/scene", t, &json!({"deletions": [], "entities": entities}))
    }

    /// Every channel for row `k` of the simulation's record; `f2_ref` is the commanded f₂ᶜ.
    pub fn row(&mut self, sim: &Simulation<Circle>, k: usize, f2_ref: &[f64]) -> Result<(), String> {
        let rec = sim.record();
        let t = rec.t[k];
        let (n, nqe, nve, d) = (rec.n, rec.nqe, rec.nve, rec.d);
        let q = &rec.q[n * k..n * (k + 1)];
        let qd = &rec.qd[n * k..n * (k + 1)];
        let qe = &rec.env_q[nqe * k..nqe * (k + 1)];
        let ve = &rec.env_v[nve * k..nve * (k + 1)];
        let mut transforms = Vec::with_capacity(self.robot_frames.len() + self.env_frames.len() + 2);
        arm_transforms(t, &self.robot, &mut self.robot_data, &self.robot_frames, q, &mut transforms);
        let env = sim.environment();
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
        let fc = rec.fc[k];
        let ts = stamp(t);
        let force = ContactForceMsg {
            timestamp: ts,
            frame_id: "world",
            force: V3::of(&fc.as_slice()[..3]),
            torque: V3::of(&fc.as_slice()[3..]),
            f2c: &rec.f2c[k].as_slice()[..d],
            f2c_ref: &f2_ref[..d],
            separated: rec.separated[k],
        };
        self.log.write("/contact/force", t, &force)?;
        let me = &rec.motion_error[k].as_slice()[..6 - d];
        let norm = me.iter().map(|x| x * x).sum::<f64>().sqrt();
        let errors = ContactErrorsMsg { timestamp: ts, motion_error: me, force_error: &rec.force_error[k].as_slice()[..d], motion_error_norm: norm, drift: rec.drift[k] };
        self.log.write("/contact/errors", t, &errors)
    }

    pub fn finish(self) -> Result<(), String> {
        self.log.finish()
    }
}
