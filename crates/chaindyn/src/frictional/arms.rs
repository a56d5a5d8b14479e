//! The two arms coupled to the frictional object (docs/frictional_plant.md, "The arms").
//!
//! The generalized velocity is `v = [q̇₁; q̇₂; ċ; ω]` (the arms' joint rates, the object's
//! centre velocity in world axes and its angular velocity in its own frame), the mass matrix
//! `M = blockdiag(D₁(q₁), D₂(q₂), diag(m 1, K))`. Each grasp of the [`DualArmModel`]'s object ties
//! arm i's tool to the object's grasp frame i, as in [`super::plant`]: a `patch` as its four
//! corner contacts, a `point` or a `suction` cup as one, a `rigid` grasp as a 6-D weld. A
//! contact's rows map `v` to the velocity of the object's contact point relative to the tool's
//! point at the same place, in the tool's axes (t₁ = x, t₂ = y, n = z): the object's part as in
//! the free-object plant, the arm's part `−R_tᵀ (J_v − [d]× J_ω)` from the tool Jacobian (`d`
//! the point's offset from the tool origin).
//!
//! One step of length `h` from the commanded torque `τ`: the arms' free velocity
//! `q̇ + h D⁻¹ (τ − C(q, q̇))` (C: RNEA's Coriolis, centrifugal and gravity terms), the object's
//! as in the free-object plant; the contact LCP of [`ContactStepper`] for the whole system;
//! then `q += h q̇⁺`, the object's pose from its new velocity, and the position projection of
//! any penetration (which moves the arms and the object together, in the metric of `M`).

use super::error::FrictionalError;
use super::plant::{exp3, ObjectState, PlantStep};
use super::stepper::{ContactImpulse, ContactStepper, NormalLaw};
use crate::algorithms::dynamics::compute_all_terms;
use crate::algorithms::jacobian::tool_jacobian;
use crate::closed_chain::{DualArmModel, GraspContact};
use crate::data::Data;
use crate::spatial::{log3, skew, SE3};
use nalgebra::Vector3;

/// The contact points (object frame) of a grasp frame's face, and how many (0 for a weld).
fn face_points(frame: &SE3, contact: &GraspContact) -> ([Vector3<f64>; 4], usize) {
    let o = frame.translation;
    match *contact {
        GraspContact::Patch { size, .. } => {
            let (x, y) = (0.5 * size[0], 0.5 * size[1]);
            let c = |sx: f64, sy: f64| o + frame.rotation * Vector3::new(sx * x, sy * y, 0.0);
            ([c(1.0, 1.0), c(1.0, -1.0), c(-1.0, 1.0), c(-1.0, -1.0)], 4)
        }
        GraspContact::Point { .. } | GraspContact::Suction { .. } => ([o; 4], 1),
        GraspContact::Rigid => ([o; 4], 0),
    }
}

/// Two arms and the object they hold through frictional grasps (see the module notes).
#[derive(Debug)]
pub struct ArmsPlant {
    model: DualArmModel,
    data: [Data; 2],
    q: Vec<f64>,
    qd: Vec<f64>,
    object: ObjectState,
    stepper: ContactStepper,
    mass: Vec<f64>,
    v: Vec<f64>,
    v_free: Vec<f64>,
    rows: Vec<f64>,
    q_prev: Vec<f64>,
    time: f64,
}

impl ArmsPlant {
    /// The plant at joint positions `q`, rates `qd` (`N12` each) and the object's state.
    /// A chain of other than two arms is refused ([`FrictionalError::ClosedChain`]).
    pub fn new(model: DualArmModel, q: &[f64], qd: &[f64], object: ObjectState) -> Result<Self, FrictionalError> {
        model.require_two_arms("the frictional arms' plant")?;
        let n12 = model.dof();
        for (what, x) in [("joint positions", q), ("joint rates", qd)] {
            if x.len() != n12 {
                return Err(FrictionalError::Capacity { what, requested: x.len(), capacity: n12 });
            }
            if let Some(&value) = x.iter().find(|v| !v.is_finite()) {
                return Err(FrictionalError::BadNumber { what, rule: "finite", value });
            }
        }
        for x in object.velocity.iter().chain(object.omega.iter()) {
            if !x.is_finite() {
                return Err(FrictionalError::BadNumber { what: "object velocity", rule: "finite", value: *x });
            }
        }
        let n = n12 + 6;
        let data = [Data::new(model.arm(0)), Data::new(model.arm(1))];
        Ok(ArmsPlant {
            stepper: ContactStepper::new(n, 8, 12),
            data,
            q: q.to_vec(),
            qd: qd.to_vec(),
            object,
            mass: vec![0.0; n * n],
            v: vec![0.0; n],
            v_free: vec![0.0; n],
            rows: vec![0.0; 3 * n],
            q_prev: vec![0.0; n12],
            time: 0.0,
            model,
        })
    }

    /// The object's state when it sits exactly at arm 1's grasp, at rest in the world.
    pub fn object_at_grasp(model: &DualArmModel, q: &[f64]) -> ObjectState {
        let mut data = Data::new(model.arm(0));
        let tool = *tool_pose(model, &mut data, &q[model.range(0)]);
        ObjectState { pose: tool.compose(&model.object().grasp(0).inverse()), velocity: Vector3::zeros(), omega: Vector3::zeros() }
    }

    /// The model.
    pub fn model(&self) -> &DualArmModel {
        &self.model
    }

    /// Joint positions `[q₁; q₂]`.
    pub fn q(&self) -> &[f64] {
        &self.q
    }

    /// Joint rates `[q̇₁; q̇₂]`.
    pub fn qd(&self) -> &[f64] {
        &self.qd
    }

    /// The object's state.
    pub fn object(&self) -> &ObjectState {
        &self.object
    }

    /// The time simulated (s).
    pub fn time(&self) -> f64 {
        self.time
    }

    /// The contacts of the last step, grasp by grasp (a patch's corners in the order of
    /// [`super::FrictionalPlant::impulses`]).
    pub fn impulses(&self) -> &[ContactImpulse] {
        self.stepper.impulses()
    }

    /// The weld rows' impulses of the last step (six per rigid grasp, in the tool's axes).
    pub fn weld_impulses(&self) -> &[f64] {
        self.stepper.weld_impulses()
    }

    /// The stepper (its LCP solver's pivot limit may be set).
    pub fn stepper_mut(&mut self) -> &mut ContactStepper {
        &mut self.stepper
    }

    /// Fill the stepper's rows at `q` (the arms' kinematics and Jacobians already in `data`)
    /// and the object pose; returns the deepest penetration (≥ 0).
    fn build(&mut self, pose: &SE3, h: f64) -> Result<f64, FrictionalError> {
        let n12 = self.model.dof();
        let n = n12 + 6;
        self.stepper.clear();
        let (r, c) = (pose.rotation, pose.translation);
        let mut deepest = 0.0_f64;
        for i in 0..2 {
            let range = self.model.range(i);
            let frame = *self.model.object().grasp(i);
            let contact = *self.model.object().contact(i);
            let ad = &self.data[i];
            let tool = ad.tool_pose;
            let rt = tool.rotation.transpose();
            let jac = &ad.jacobian;
            // Row `a` (tool axis a) of the relative velocity of the object point `rb` with
            // respect to the tool point at the same place.
            let fill = |rows: &mut [f64], rb: &Vector3<f64>, linear: bool| {
                let p = c + r * rb;
                let d = p - tool.translation;
                let a_obj = rt * (r * skew(rb));
                let rtr = rt * r;
                rows.fill(0.0);
                for a in 0..3 {
                    let row = &mut rows[a * n..(a + 1) * n];
                    for (k, col) in range.clone().enumerate() {
                        let jv = Vector3::new(jac[(0, k)], jac[(1, k)], jac[(2, k)]);
                        let jw = Vector3::new(jac[(3, k)], jac[(4, k)], jac[(5, k)]);
                        let tool_v = if linear { jv + jw.cross(&d) } else { jw };
                        row[col] = -(rt.row(a) * tool_v)[0];
                    }
                    if linear {
                        for b in 0..3 {
                            row[n12 + b] = rt[(a, b)];
                            row[n12 + 3 + b] = -a_obj[(a, b)];
                        }
                    } else {
                        for b in 0..3 {
                            row[n12 + 3 + b] = rtr[(a, b)];
                        }
                    }
                }
                rt * d
            };
            let (pts, count) = face_points(&frame, &contact);
            if let GraspContact::Rigid = contact {
                let lin = fill(&mut self.rows, &frame.translation, true);
                for a in 0..3 {
                    self.stepper.add_weld_row(&self.rows[a * n..(a + 1) * n], lin[a] / h)?;
                }
                let ang = log3(&(rt * r * frame.rotation));
                fill(&mut self.rows, &frame.translation, false);
                for a in 0..3 {
                    self.stepper.add_weld_row(&self.rows[a * n..(a + 1) * n], ang[a] / h)?;
                }
                continue;
            }
            let (mu, law) = match contact {
                GraspContact::Suction { friction, pull_off, .. } => (friction, NormalLaw::Suction { pull_off }),
                GraspContact::Patch { friction, .. } | GraspContact::Point { friction } => (friction, NormalLaw::Unilateral),
                // invariant: rigid grasps were handled above
                GraspContact::Rigid => unreachable!(),
            };
            for rb in &pts[..count] {
                let local = fill(&mut self.rows, rb, true);
                deepest = deepest.max(-local[2]);
                self.stepper.add_contact(&self.rows[..3 * n], [0.0; 3], local[2], mu, law)?;
            }
        }
        Ok(deepest)
    }

    /// One step of length `h` (s) under the joint torques `tau` (`N12`). On an error the plant
    /// is unchanged. Allocates nothing.
    pub fn step(&mut self, h: f64, tau: &[f64]) -> Result<PlantStep, FrictionalError> {
        let n12 = self.model.dof();
        let n = n12 + 6;
        if !(h > 0.0) || !h.is_finite() {
            return Err(FrictionalError::BadNumber { what: "time step", rule: "finite and > 0", value: h });
        }
        if tau.len() != n12 {
            return Err(FrictionalError::Capacity { what: "joint torques", requested: tau.len(), capacity: n12 });
        }
        if let Some(&value) = tau.iter().find(|v| !v.is_finite()) {
            return Err(FrictionalError::BadNumber { what: "joint torques", rule: "finite", value });
        }
        // M and the free velocity.
        self.mass.fill(0.0);
        for i in 0..2 {
            let range = self.model.range(i);
            compute_all_terms(self.model.arm(i), &mut self.data[i], &self.q[range.clone()], &self.qd[range.clone()]);
            let ad = &self.data[i];
            for (a, ra) in range.clone().enumerate() {
                for (b, rb) in range.clone().enumerate() {
                    let x = if b <= a { ad.mass[(a, b)] } else { ad.mass[(b, a)] };
                    self.mass[ra * n + rb] = x;
                }
                self.v_free[ra] = tau[ra] - ad.nle[a];
            }
        }
        let (m, k) = (self.model.object().mass(), *self.model.object().inertia());
        for a in 0..3 {
            self.mass[(n12 + a) * n + n12 + a] = m;
            for b in 0..3 {
                self.mass[(n12 + 3 + a) * n + n12 + 3 + b] = k[(a, b)];
            }
        }
        self.stepper.set_mass(&self.mass)?;
        self.v_free[n12..].fill(0.0);
        self.stepper.solve_mass(&mut self.v_free)?;
        for j in 0..n12 {
            self.v_free[j] = self.qd[j] + h * self.v_free[j];
        }
        let s = self.object;
        let gravity = *self.model.gravity();
        let vc = s.velocity + gravity * h;
        let e0 = s.omega.dot(&(k * s.omega));
        let k_inv = k.try_inverse().ok_or(FrictionalError::MassNotSpd { index: n12 + 3, pivot: 0.0 })?;
        let mut wg = s.omega - k_inv * s.omega.cross(&(k * s.omega)) * h;
        let e1 = wg.dot(&(k * wg));
        if e1 > 0.0 {
            wg *= (e0 / e1).sqrt();
        }
        for a in 0..3 {
            self.v_free[n12 + a] = vc[a];
            self.v_free[n12 + 3 + a] = wg[a];
        }
        self.build(&s.pose, h)?;
        let solve = self.stepper.solve(h, &self.v_free, &mut self.v)?;
        // Positions from the new velocities.
        self.q_prev.copy_from_slice(&self.q);
        for j in 0..n12 {
            self.q[j] += h * self.v[j];
        }
        let velocity = Vector3::new(self.v[n12], self.v[n12 + 1], self.v[n12 + 2]);
        let omega = Vector3::new(self.v[n12 + 3], self.v[n12 + 4], self.v[n12 + 5]);
        let mut pose = SE3 { rotation: s.pose.rotation * exp3(&(omega * h)), translation: s.pose.translation + velocity * h };
        let result = self.project(&mut pose, h);
        let (penetration, residual_penetration, projection_energy) = match result {
            Ok(x) => x,
            Err(e) => {
                self.q.copy_from_slice(&self.q_prev);
                return Err(e);
            }
        };
        self.qd.copy_from_slice(&self.v[..n12]);
        self.object = ObjectState { pose, velocity, omega };
        self.time += h;
        Ok(PlantStep { solve, penetration, residual_penetration, projection_energy })
    }

    /// The position projection at the new positions (`self.q`, `pose`): returns the
    /// penetration before and after it and the potential energy it added to the object.
    fn project(&mut self, pose: &mut SE3, h: f64) -> Result<(f64, f64, f64), FrictionalError> {
        let n12 = self.model.dof();
        for i in 0..2 {
            let range = self.model.range(i);
            tool_jacobian(self.model.arm(i), &mut self.data[i], &self.q[range]);
        }
        let penetration = self.build(pose, h)?;
        let mut delta = std::mem::take(&mut self.v_free);
        let moved = self.stepper.projection(&mut delta);
        let mut out = (penetration, penetration, 0.0);
        if let Ok(true) = moved {
            for j in 0..n12 {
                self.q[j] += delta[j];
            }
            let dc = Vector3::new(delta[n12], delta[n12 + 1], delta[n12 + 2]);
            *pose = SE3 { rotation: pose.rotation * exp3(&Vector3::new(delta[n12 + 3], delta[n12 + 4], delta[n12 + 5])), translation: pose.translation + dc };
            for i in 0..2 {
                let range = self.model.range(i);
                tool_jacobian(self.model.arm(i), &mut self.data[i], &self.q[range]);
            }
            let left = self.build(pose, h);
            out = (penetration, left.unwrap_or(f64::INFINITY), -self.model.object().mass() * self.model.gravity().dot(&dc));
        }
        self.v_free = delta;
        moved.map(|_| out)
    }
}

/// The tool pose of arm 0 at `q` (forward kinematics into `data`).
fn tool_pose<'d>(model: &DualArmModel, data: &'d mut Data, q: &[f64]) -> &'d SE3 {
    tool_jacobian(model.arm(0), data, q);
    &data.tool_pose
}
