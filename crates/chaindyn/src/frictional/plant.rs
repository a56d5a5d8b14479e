//! A free rigid object held by tools through frictional grasps (docs/frictional_plant.md).
//!
//! The object is a free rigid body: generalized velocity `v = [ċ; ω]`, `ċ` its centre's
//! world velocity, `ω` its angular velocity in its own frame (origin at the centre of mass),
//! so that the mass matrix `diag(m 1, K)` is constant. The tools are kinematic: each has a pose
//! and a world twist (its origin's velocity and its angular velocity), held constant over a step
//! and integrated with it. Each grasp ties the object to one tool through its
//! [`GraspContact`], in the grasp frame's face (its z axis the inward normal, the tool's z axis
//! along it):
//!
//! - `patch`: four contacts at the face's corners `(±a/2, ±b/2, 0)`, each with the square
//!   pyramid `|p_t1|, |p_t2| ≤ μ p_n` in the tool's x and y (the patch's contact wrench cone of
//!   [`GraspContact::rows`] is exactly the set these four carry);
//! - `point`: one contact at the grasp origin;
//! - `suction`: one contact at the grasp origin with the pull-off limit (the cup's moment and
//!   torsion limits are not modelled: it transmits none);
//! - `rigid`: a 6-D weld of the grasp frame to the tool frame.
//!
//! A grasp may be **pressed**: the tool presses along the normal with a prescribed force
//! (a force-controlled finger), shared equally by its contacts ([`NormalLaw::Pressed`]).
//!
//! One step of length `h`: the free velocity (gravity, the external wrench, the gyroscopic
//! term), the contact LCP of [`ContactStepper`], then positions from the new velocities (the
//! centre by `h ċ⁺`, the rotation by `R exp(h ω⁺)`), then the position projection of any
//! residual penetration ([`ContactStepper::projection`]), which leaves the velocities alone.
//!
//! The gyroscopic term `−ω × Kω` is taken explicitly and the rotational kinetic energy it
//! would change is restored by scaling (explicit Euler on it alone would create
//! `½ h² |K^{-1/2}(ω × Kω)|²` per step; the torque-free motion keeps its energy exactly).

use super::error::FrictionalError;
use super::stepper::{ContactImpulse, ContactStepper, NormalLaw, SolveReport};
use crate::closed_chain::GraspContact;
use crate::spatial::{axis_angle, log3, skew, SE3};
use nalgebra::{Matrix3, Vector3};

/// The most grasps of a plant.
pub const MAX_GRASPS: usize = 8;

/// A kinematic tool: pose and world twist.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tool {
    /// World pose of the tool frame.
    pub pose: SE3,
    /// World velocity of the tool frame's origin (m/s).
    pub linear: Vector3<f64>,
    /// World angular velocity (rad/s).
    pub angular: Vector3<f64>,
}

impl Tool {
    /// A fixed tool at `pose`.
    pub fn fixed(pose: SE3) -> Self {
        Tool { pose, linear: Vector3::zeros(), angular: Vector3::zeros() }
    }
}

/// A grasp: the tool it ties, the grasp frame in the object frame, the contact model, and the
/// pressing force (N) of a force-controlled tool (`None`: position-controlled).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Grasp {
    /// Index of the tool.
    pub tool: usize,
    /// Grasp frame in the object frame (origin at the face's centre, z into the object).
    pub frame: SE3,
    /// The contact model.
    pub contact: GraspContact,
    /// The prescribed normal force of a pressing tool.
    pub press: Option<f64>,
}

/// The object's state: pose of its centre-of-mass frame, the centre's world velocity and
/// the body-frame angular velocity.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ObjectState {
    /// World pose (origin at the centre of mass).
    pub pose: SE3,
    /// World velocity of the centre (m/s).
    pub velocity: Vector3<f64>,
    /// Angular velocity in the object frame (rad/s).
    pub omega: Vector3<f64>,
}

/// What one step did.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct PlantStep {
    /// The verified LCP solve.
    pub solve: SolveReport,
    /// The deepest penetration after the position update, before the projection (m, ≥ 0).
    pub penetration: f64,
    /// The deepest penetration left after the projection (m, ≥ 0).
    pub residual_penetration: f64,
    /// The change of potential energy the projection made (J).
    pub projection_energy: f64,
    /// The largest error of a held grasp's anchor left after the projection (m or rad; 0
    /// when none is held: [`crate::frictional::ArmsPlant`] only).
    pub anchor_error: f64,
}

/// The frictional grasp plant (see the module notes).
#[derive(Clone, Debug)]
pub struct FrictionalPlant {
    mass: f64,
    inertia: Matrix3<f64>,
    inertia_inv: Matrix3<f64>,
    gravity: Vector3<f64>,
    state: ObjectState,
    tools: Vec<Tool>,
    grasps: Vec<Grasp>,
    stepper: ContactStepper,
    time: f64,
}

fn bad(what: &'static str, rule: &'static str, value: f64) -> FrictionalError {
    FrictionalError::BadNumber { what, rule, value }
}

/// The contact points (object frame) of a grasp's face, and how many.
fn contact_points(g: &Grasp) -> ([Vector3<f64>; 4], usize) {
    let o = g.frame.translation;
    match g.contact {
        GraspContact::Patch { size, .. } => {
            let (x, y) = (0.5 * size[0], 0.5 * size[1]);
            let r = g.frame.rotation;
            let c = |sx: f64, sy: f64| o + r * Vector3::new(sx * x, sy * y, 0.0);
            ([c(1.0, 1.0), c(1.0, -1.0), c(-1.0, 1.0), c(-1.0, -1.0)], 4)
        }
        GraspContact::Point { .. } | GraspContact::Suction { .. } => ([o; 4], 1),
        GraspContact::Rigid => ([o; 4], 0),
    }
}

/// The rotation `exp([w]×)` of the rotation vector `w` (identity at 0).
pub(super) fn exp3(w: &Vector3<f64>) -> Matrix3<f64> {
    let a = w.norm();
    if a == 0.0 {
        Matrix3::identity()
    } else {
        axis_angle(&(w / a), a)
    }
}

impl FrictionalPlant {
    /// A plant: object mass (kg, > 0), inertia about the centre in the object frame
    /// (symmetric positive definite), gravity (m/s²), the initial state, tools and grasps.
    pub fn new(mass: f64, inertia: Matrix3<f64>, gravity: Vector3<f64>, state: ObjectState, tools: Vec<Tool>, grasps: Vec<Grasp>) -> Result<Self, FrictionalError> {
        if !(mass > 0.0) || !mass.is_finite() {
            return Err(bad("object mass", "finite and > 0", mass));
        }
        if grasps.len() > MAX_GRASPS {
            return Err(FrictionalError::Capacity { what: "grasps", requested: grasps.len(), capacity: MAX_GRASPS });
        }
        for x in gravity.iter().chain(state.velocity.iter()).chain(state.omega.iter()) {
            if !x.is_finite() {
                return Err(bad("gravity and velocities", "finite", *x));
            }
        }
        for (index, g) in grasps.iter().enumerate() {
            g.contact.check().map_err(|source| FrictionalError::Contact { index, source })?;
            if g.tool >= tools.len() {
                return Err(FrictionalError::NoSuchTool { index, tool: g.tool, tools: tools.len() });
            }
            if let Some(f) = g.press {
                if !(f > 0.0) || !f.is_finite() {
                    return Err(bad("pressing force", "finite and > 0", f));
                }
            }
        }
        let mut stepper = ContactStepper::new(6, 4 * MAX_GRASPS, 6 * MAX_GRASPS);
        let mut m = [0.0; 36];
        for i in 0..3 {
            m[i * 6 + i] = mass;
            for j in 0..3 {
                m[(3 + i) * 6 + 3 + j] = inertia[(i, j)];
            }
        }
        stepper.set_mass(&m)?;
        let inertia_inv = inertia.try_inverse().ok_or(FrictionalError::MassNotSpd { index: 3, pivot: 0.0 })?;
        Ok(FrictionalPlant { mass, inertia, inertia_inv, gravity, state, tools, grasps, stepper, time: 0.0 })
    }

    /// The object's state.
    pub fn state(&self) -> &ObjectState {
        &self.state
    }

    /// The tools.
    pub fn tools(&self) -> &[Tool] {
        &self.tools
    }

    /// Set a tool's pose and twist.
    pub fn set_tool(&mut self, index: usize, tool: Tool) -> Result<(), FrictionalError> {
        let count = self.tools.len();
        let slot = self.tools.get_mut(index).ok_or(FrictionalError::NoSuchTool { index, tool: index, tools: count })?;
        *slot = tool;
        Ok(())
    }

    /// The time simulated (s).
    pub fn time(&self) -> f64 {
        self.time
    }

    /// The contacts' impulses of the last step, grasp by grasp in order (a patch's corners
    /// `(+,+), (+,−), (−,+), (−,−)` in its frame's x and y).
    pub fn impulses(&self) -> &[ContactImpulse] {
        self.stepper.impulses()
    }

    /// The stepper (its LCP solver's pivot limit may be set).
    pub fn stepper_mut(&mut self) -> &mut ContactStepper {
        &mut self.stepper
    }

    /// Kinetic energy `½ m |ċ|² + ½ ωᵀ K ω` (J).
    pub fn kinetic_energy(&self) -> f64 {
        let s = &self.state;
        0.5 * self.mass * s.velocity.norm_squared() + 0.5 * s.omega.dot(&(self.inertia * s.omega))
    }

    /// Potential energy `−m g·c` (J).
    pub fn potential_energy(&self) -> f64 {
        -self.mass * self.gravity.dot(&self.state.pose.translation)
    }

    /// Fill the stepper's rows at object pose `pose` and tools `tools`; returns the deepest
    /// penetration of a non-pressed contact (≥ 0).
    fn build(&mut self, pose: &SE3, tools_at: Option<&[SE3; MAX_GRASPS]>, h: f64) -> Result<f64, FrictionalError> {
        self.stepper.clear();
        let (r, c) = (pose.rotation, pose.translation);
        let mut deepest = 0.0_f64;
        for gi in 0..self.grasps.len() {
            let g = self.grasps[gi];
            let tool = self.tools[g.tool];
            let tpose = match tools_at {
                Some(p) => p[gi],
                None => tool.pose,
            };
            let rt = tpose.rotation.transpose();
            let (pts, count) = contact_points(&g);
            if let GraspContact::Rigid = g.contact {
                let rb = g.frame.translation;
                let p = c + r * rb;
                let lin = rt * (p - tpose.translation);
                let ang = log3(&(rt * r * g.frame.rotation));
                let a = rt * (r * skew(&rb));
                let tool_v = rt * (tool.linear + tool.angular.cross(&(p - tpose.translation)));
                let rtr = rt * r;
                for i in 0..3 {
                    let row = [rt[(i, 0)], rt[(i, 1)], rt[(i, 2)], -a[(i, 0)], -a[(i, 1)], -a[(i, 2)]];
                    self.stepper.add_weld_row(&row, -tool_v[i] + lin[i] / h)?;
                }
                let tool_w = rt * tool.angular;
                for i in 0..3 {
                    let row = [0.0, 0.0, 0.0, rtr[(i, 0)], rtr[(i, 1)], rtr[(i, 2)]];
                    self.stepper.add_weld_row(&row, -tool_w[i] + ang[i] / h)?;
                }
                continue;
            }
            let (mu, law) = match (g.contact, g.press) {
                (GraspContact::Patch { friction, .. } | GraspContact::Point { friction } | GraspContact::Suction { friction, .. }, Some(force)) => {
                    (friction, NormalLaw::Pressed { force: force / count as f64 })
                }
                (GraspContact::Suction { friction, pull_off, .. }, None) => (friction, NormalLaw::Suction { pull_off }),
                (GraspContact::Patch { friction, .. } | GraspContact::Point { friction }, None) => (friction, NormalLaw::Unilateral),
                // invariant: rigid grasps were handled above
                (GraspContact::Rigid, _) => unreachable!(),
            };
            for rb in &pts[..count] {
                let p = c + r * rb;
                let a = rt * (r * skew(rb));
                let mut rows = [0.0; 18];
                for i in 0..3 {
                    rows[i * 6..i * 6 + 3].copy_from_slice(&[rt[(i, 0)], rt[(i, 1)], rt[(i, 2)]]);
                    rows[i * 6 + 3..i * 6 + 6].copy_from_slice(&[-a[(i, 0)], -a[(i, 1)], -a[(i, 2)]]);
                }
                let d = p - tpose.translation;
                let tool_v = rt * (tool.linear + tool.angular.cross(&d));
                let gap = (rt * d)[2];
                if !matches!(law, NormalLaw::Pressed { .. }) {
                    deepest = deepest.max(-gap);
                }
                self.stepper.add_contact(&rows, [-tool_v[0], -tool_v[1], -tool_v[2]], gap, mu, law)?;
            }
        }
        Ok(deepest)
    }

    /// One step of length `h` (s) under an external wrench on the object: `force` (N) at the
    /// centre and `torque` (N·m), both in world axes. On an error the plant is unchanged.
    pub fn step(&mut self, h: f64, force: &Vector3<f64>, torque: &Vector3<f64>) -> Result<PlantStep, FrictionalError> {
        if !(h > 0.0) || !h.is_finite() {
            return Err(bad("time step", "finite and > 0", h));
        }
        for x in force.iter().chain(torque.iter()) {
            if !x.is_finite() {
                return Err(bad("external wrench", "finite", *x));
            }
        }
        let s = self.state;
        self.build(&s.pose, None, h)?;
        // Free velocity.
        let vc = s.velocity + (self.gravity + force / self.mass) * h;
        let k = &self.inertia;
        let e0 = s.omega.dot(&(k * s.omega));
        let mut wg = s.omega - self.inertia_inv * s.omega.cross(&(k * s.omega)) * h;
        let e1 = wg.dot(&(k * wg));
        if e1 > 0.0 {
            wg *= (e0 / e1).sqrt();
        }
        let wf = wg + self.inertia_inv * (s.pose.rotation.transpose() * torque) * h;
        let vfree = [vc[0], vc[1], vc[2], wf[0], wf[1], wf[2]];
        let mut v = [0.0; 6];
        let solve = self.stepper.solve(h, &vfree, &mut v)?;
        let velocity = Vector3::new(v[0], v[1], v[2]);
        let omega = Vector3::new(v[3], v[4], v[5]);
        let mut pose = SE3 { rotation: s.pose.rotation * exp3(&(omega * h)), translation: s.pose.translation + velocity * h };
        let mut tools_at = [SE3::identity(); MAX_GRASPS];
        for (gi, g) in self.grasps.iter().enumerate() {
            let t = &self.tools[g.tool];
            tools_at[gi] = SE3 { rotation: exp3(&(t.angular * h)) * t.pose.rotation, translation: t.pose.translation + t.linear * h };
        }
        let penetration = self.build(&pose, Some(&tools_at), h)?;
        let mut delta = [0.0; 6];
        let mut projection_energy = 0.0;
        let mut residual_penetration = penetration;
        if self.stepper.projection(&mut delta)? {
            let dc = Vector3::new(delta[0], delta[1], delta[2]);
            pose = SE3 { rotation: pose.rotation * exp3(&Vector3::new(delta[3], delta[4], delta[5])), translation: pose.translation + dc };
            projection_energy = -self.mass * self.gravity.dot(&dc);
            residual_penetration = self.build(&pose, Some(&tools_at), h)?;
        }
        for t in self.tools.iter_mut() {
            *t = Tool { pose: SE3 { rotation: exp3(&(t.angular * h)) * t.pose.rotation, translation: t.pose.translation + t.linear * h }, ..*t };
        }
        self.state = ObjectState { pose, velocity, omega };
        self.time += h;
        Ok(PlantStep { solve, penetration, residual_penetration, projection_energy, anchor_error: 0.0 })
    }
}
