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
//!
//! **Stick at the position level.** A grasp whose contacts all stick in a step (none slips,
//! one at least is loaded, and every one's relative velocity is zero to the solve's
//! resolution, [`super::SolveReport::speed_floor`]) is *held*: it keeps an anchor, the pose of
//! the object's grasp frame in the tool frame at the start of the step where it began to
//! stick, and the position projection holds that pose exactly (six rows per held grasp,
//! Gauss–Newton steps in the metric of `M` until every anchor's error is at most
//! [`ANCHOR_TOLERANCE`]), in place of the grasp's penetration rows. The velocity-level stick
//! alone leaves the step's second-order drift, about `h² |J̇ v|` per step, which accumulates
//! under motion; the anchor removes it. A grasp that slips, tilts or lets go releases its
//! anchor, and takes a new one when it sticks again.

use super::error::FrictionalError;
use super::plant::{exp3, ObjectState, PlantStep};
use super::stepper::{ContactImpulse, ContactState, ContactStepper, NormalLaw, PENETRATION_SLOP};
use crate::algorithms::dynamics::compute_all_terms;
use crate::algorithms::jacobian::tool_jacobian;
use crate::closed_chain::{DualArmModel, GraspContact};
use crate::data::Data;
use crate::spatial::{log3, skew, Vec6, SE3};
use nalgebra::Vector3;

/// The position projection holds each held grasp's anchor to this (m for the grasp origin's
/// offset in the tool frame, rad for the rotation): far below the 1e-9 that a no-creep claim
/// needs, and far above the rounding of positions of order 1 m (1e-16).
pub const ANCHOR_TOLERANCE: f64 = 1e-12;

/// The most Gauss–Newton steps of one position projection (the anchors' error after one step
/// is of the order of the square of the drift, so one or two suffice).
pub const PROJECTION_STEPS: usize = 4;

/// A held grasp's contacts' relative velocity must be within this many times the solve's
/// speed floor ([`super::SolveReport::speed_floor`]), for the contacts left unloaded by the
/// solver's choice among equal load shares (their velocity rows are met to the check's
/// tolerance of the rows' own magnitude, not of the vector's).
pub const HOLD_FACTOR: f64 = 100.0;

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

/// How many contacts a grasp of this model has on the frictional plant: a patch its 4 corners,
/// a point or a suction cup 1, a rigid grasp (a weld) none.
pub fn contact_count(contact: &GraspContact) -> usize {
    face_points(&SE3::identity(), contact).1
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
    /// Each grasp's relative pose (grasp frame in the tool frame) at t = 0.
    start: [SE3; 2],
    /// The held grasps' anchors.
    anchors: [Option<SE3>; 2],
    /// The wrench each tool exerted on the object over the last step (world, at the tool).
    wrenches: [Vec6; 2],
    /// The largest anchor error the last projection left.
    anchor_error: f64,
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
        let mut data = [Data::new(model.arm(0)), Data::new(model.arm(1))];
        let mut start = [SE3::identity(); 2];
        for i in 0..2 {
            tool_jacobian(model.arm(i), &mut data[i], &q[model.range(i)]);
            start[i] = data[i].tool_pose.inverse().compose(&object.pose.compose(model.object().grasp(i)));
        }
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
            start,
            anchors: [None; 2],
            wrenches: [Vec6::zeros(); 2],
            anchor_error: 0.0,
            model,
        })
    }

    /// The object's state when it sits exactly at arm 1's grasp, at rest in the world.
    pub fn object_at_grasp(model: &DualArmModel, q: &[f64]) -> ObjectState {
        let mut data = Data::new(model.arm(0));
        let tool = *tool_pose(model, &mut data, &q[model.range(0)]);
        ObjectState { pose: tool.compose(&model.object().grasp(0).inverse()), velocity: Vector3::zeros(), omega: Vector3::zeros() }
    }

    /// The object's state when it sits exactly at arm 1's grasp and moves with arm 1's tool
    /// at the joint rates `qd` (`N12`).
    pub fn object_moving_with_grasp(model: &DualArmModel, q: &[f64], qd: &[f64]) -> ObjectState {
        let mut data = Data::new(model.arm(0));
        let range = model.range(0);
        let tool = *tool_pose(model, &mut data, &q[range.clone()]);
        let pose = tool.compose(&model.object().grasp(0).inverse());
        let (mut v, mut w) = (Vector3::zeros(), Vector3::zeros());
        for (k, &x) in qd[range].iter().enumerate() {
            v += Vector3::new(data.jacobian[(0, k)], data.jacobian[(1, k)], data.jacobian[(2, k)]) * x;
            w += Vector3::new(data.jacobian[(3, k)], data.jacobian[(4, k)], data.jacobian[(5, k)]) * x;
        }
        ObjectState { pose, velocity: v + w.cross(&(pose.translation - tool.translation)), omega: pose.rotation.transpose() * w }
    }

    /// The object's energy: kinetic `½ m |ċ|² + ½ ωᵀ K ω` and potential `−m g·c` (J).
    pub fn object_energy(&self) -> f64 {
        let (m, k) = (self.model.object().mass(), self.model.object().inertia());
        let s = &self.object;
        0.5 * m * s.velocity.norm_squared() + 0.5 * s.omega.dot(&(k * s.omega)) - m * self.model.gravity().dot(&s.pose.translation)
    }

    /// Whether the object is out of every grasp's reach: no grasp is rigid and every contact
    /// is open by more than `gap` (m), now.
    pub fn separated(&self, gap: f64) -> bool {
        let s = &self.object;
        (0..2).all(|i| {
            let frame = self.model.object().grasp(i);
            let contact = self.model.object().contact(i);
            let (pts, count) = face_points(frame, contact);
            let tool = &self.data[i].tool_pose;
            count > 0 && pts[..count].iter().all(|rb| (tool.rotation.transpose() * (s.pose.translation + s.pose.rotation * rb - tool.translation)).z > gap)
        })
    }

    /// The state of each contact of grasp `i` in the last step, as codes (0 stick, 1 slip, 2
    /// open), in the order of [`Self::impulses`], and how many (4 for a patch, 1 for a point
    /// or a cup, 0 for a rigid grasp).
    pub fn contact_modes(&self, i: usize) -> ([u8; 4], usize) {
        let counts = [0, 1].map(|g| face_points(self.model.object().grasp(g), self.model.object().contact(g)).1);
        let first = if i == 0 { 0 } else { counts[0] };
        let mut out = [2; 4];
        let imp = self.stepper.impulses();
        for (k, o) in out.iter_mut().enumerate().take(counts[i]) {
            if let Some(c) = imp.get(first + k) {
                *o = match c.state {
                    ContactState::Stick => 0,
                    ContactState::Slip => 1,
                    ContactState::Open => 2,
                };
            }
        }
        (out, counts[i])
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

    /// Whether grasp `i` (0 or 1) is held: its contacts stuck in the last step and the
    /// position projection holds its anchor (see the module notes).
    pub fn held(&self, i: usize) -> bool {
        self.anchors[i].is_some()
    }

    /// Tool `i`'s origin relative to the object's centre, world axes (m), now.
    pub fn relative_tool_origin(&self, i: usize) -> Vector3<f64> {
        self.data[i].tool_pose.translation - self.object.pose.translation
    }

    /// The pose of the object's grasp frame `i` in tool `i`'s frame, now.
    pub fn relative_pose(&self, i: usize) -> SE3 {
        self.data[i].tool_pose.inverse().compose(&self.object.pose.compose(self.model.object().grasp(i)))
    }

    /// Grasp `i`'s slip since t = 0: the distance (m) its grasp frame's origin has moved in
    /// the tool frame and the angle (rad) it has turned there.
    pub fn slip(&self, i: usize) -> (f64, f64) {
        let d = self.start[i].inverse().compose(&self.relative_pose(i));
        ((self.relative_pose(i).translation - self.start[i].translation).norm(), log3(&d.rotation).norm())
    }

    /// Grasp `i`'s relative twist now: the velocity of the object's grasp origin relative to
    /// the tool's point at the same place, and the object's angular velocity relative to the
    /// tool's, both in the tool's axes (`[v; ω]`, m/s and rad/s).
    pub fn relative_twist(&self, i: usize) -> Vec6 {
        let ad = &self.data[i];
        let range = self.model.range(i);
        let qd = &self.qd[range];
        let (mut vt, mut wt) = (Vector3::zeros(), Vector3::zeros());
        for (k, &x) in qd.iter().enumerate() {
            vt += Vector3::new(ad.jacobian[(0, k)], ad.jacobian[(1, k)], ad.jacobian[(2, k)]) * x;
            wt += Vector3::new(ad.jacobian[(3, k)], ad.jacobian[(4, k)], ad.jacobian[(5, k)]) * x;
        }
        let s = &self.object;
        let rb = self.model.object().grasp(i).translation;
        let p = s.pose.translation + s.pose.rotation * rb;
        let d = p - ad.tool_pose.translation;
        let rt = ad.tool_pose.rotation.transpose();
        let lin = rt * (s.velocity + s.pose.rotation * s.omega.cross(&rb) - vt - wt.cross(&d));
        let ang = rt * (s.pose.rotation * s.omega - wt);
        Vec6::new(lin.x, lin.y, lin.z, ang.x, ang.y, ang.z)
    }

    /// The wrench `[f; τ]` each tool exerted on the object over the last step (its impulse
    /// divided by the step), in world axes at the tool origin, as the closed chain's contact
    /// wrenches are (what wrist sensors read). Zero before the first step.
    pub fn tool_wrenches(&self) -> &[Vec6; 2] {
        &self.wrenches
    }

    /// Fill the stepper's rows at `q` (the arms' kinematics and Jacobians already in `data`)
    /// and the object pose; returns the deepest penetration (≥ 0) and the largest anchor
    /// error (0 unless `project`). With `project`, a held grasp gives its anchor's six weld
    /// rows, their offsets its position error, instead of its contacts, and a rigid grasp
    /// its weld rows with offset 0 (held as it is); otherwise a weld's offsets are its
    /// position error over `h`, a velocity.
    fn build(&mut self, pose: &SE3, h: f64, project: bool) -> Result<(f64, f64), FrictionalError> {
        let n12 = self.model.dof();
        let n = n12 + 6;
        self.stepper.clear();
        let (r, c) = (pose.rotation, pose.translation);
        let mut deepest = 0.0_f64;
        let mut anchor_error = 0.0_f64;
        for i in 0..2 {
            let range = self.model.range(i);
            let frame = *self.model.object().grasp(i);
            let contact = *self.model.object().contact(i);
            let anchor = if project { self.anchors[i] } else { None };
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
            if let Some(a) = anchor {
                let lin = fill(&mut self.rows, &frame.translation, true) - a.translation;
                for k in 0..3 {
                    self.stepper.add_weld_row(&self.rows[k * n..(k + 1) * n], lin[k])?;
                }
                let ang = log3(&(rt * r * frame.rotation * a.rotation.transpose()));
                fill(&mut self.rows, &frame.translation, false);
                for k in 0..3 {
                    self.stepper.add_weld_row(&self.rows[k * n..(k + 1) * n], ang[k])?;
                }
                anchor_error = anchor_error.max(lin.amax()).max(ang.amax());
                continue;
            }
            if let GraspContact::Rigid = contact {
                let offset = |e: f64| if project { 0.0 } else { e / h };
                let lin = fill(&mut self.rows, &frame.translation, true);
                for a in 0..3 {
                    self.stepper.add_weld_row(&self.rows[a * n..(a + 1) * n], offset(lin[a]))?;
                }
                let ang = log3(&(rt * r * frame.rotation));
                fill(&mut self.rows, &frame.translation, false);
                for a in 0..3 {
                    self.stepper.add_weld_row(&self.rows[a * n..(a + 1) * n], offset(ang[a]))?;
                }
                continue;
            }
            let (mu, law) = match contact {
                GraspContact::Suction { friction, pull_off, .. } => (friction, NormalLaw::Suction { pull_off }),
                GraspContact::Patch { friction, .. } | GraspContact::Point { friction } => (friction, NormalLaw::Unilateral),
                // invariant: rigid grasps were handled above
                GraspContact::Rigid => unreachable!(),
            };
            // The relative velocity's rate at the step's start with no acceleration, `J̇ v`
            // (velocity rows only): the contact rows are then met at the step's end to first
            // order, `J v⁺ + h J̇ v`, as the welded plant's acceleration-level constraint does.
            let (mut vt, mut wt) = (Vector3::zeros(), Vector3::zeros());
            if !project {
                for (k, &x) in self.qd[range.clone()].iter().enumerate() {
                    vt += Vector3::new(jac[(0, k)], jac[(1, k)], jac[(2, k)]) * x;
                    wt += Vector3::new(jac[(3, k)], jac[(4, k)], jac[(5, k)]) * x;
                }
            }
            let (at, alpha) = (ad.tool_bias.fixed_rows::<3>(0).into_owned(), ad.tool_bias.fixed_rows::<3>(3).into_owned());
            let (vo, wo) = (self.object.velocity, self.object.omega);
            for rb in &pts[..count] {
                let local = fill(&mut self.rows, rb, true);
                deepest = deepest.max(-local[2]);
                let mut offset = [0.0; 3];
                if !project {
                    let d = c + r * rb - tool.translation;
                    let pdot = vo + r * wo.cross(rb);
                    let w = pdot - vt - wt.cross(&d);
                    let wdot = r * wo.cross(&wo.cross(rb)) - (at + alpha.cross(&d) + wt.cross(&(pdot - vt)));
                    let bias = rt * (wdot - wt.cross(&w)) * h;
                    offset = [bias.x, bias.y, bias.z];
                }
                self.stepper.add_contact(&self.rows[..3 * n], offset, local[2], mu, law)?;
            }
        }
        Ok((deepest, anchor_error))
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
        self.build(&s.pose, h, false)?;
        let solve = self.stepper.solve(h, &self.v_free, &mut self.v)?;
        let anchors_before = self.anchors;
        self.hold(&s.pose, h, solve.speed_floor);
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
                self.anchors = anchors_before;
                return Err(e);
            }
        };
        self.qd.copy_from_slice(&self.v[..n12]);
        self.object = ObjectState { pose, velocity, omega };
        self.time += h;
        Ok(PlantStep { solve, penetration, residual_penetration, projection_energy, anchor_error: self.anchor_error })
    }

    /// After the solve (the rows still those of the step's start, `data` at its start): each
    /// grasp whose contacts all stick is held, with its anchor kept or, if it was not held,
    /// taken at the start of the step; any other releases its anchor. Also the tools' wrenches
    /// of the step.
    fn hold(&mut self, pose: &SE3, h: f64, floor: f64) {
        let imp = self.stepper.impulses();
        let gaps = self.stepper.gaps();
        let welds = self.stepper.weld_impulses();
        let tol = HOLD_FACTOR * floor;
        let (mut first, mut weld) = (0, 0);
        for i in 0..2 {
            let frame = *self.model.object().grasp(i);
            let contact = *self.model.object().contact(i);
            let tool = self.data[i].tool_pose;
            let (pts, count) = face_points(&frame, &contact);
            let (mut f, mut tau) = (Vector3::zeros(), Vector3::zeros());
            if count == 0 {
                let nu = &welds[weld..weld + 6];
                let d = pose.translation + pose.rotation * frame.translation - tool.translation;
                let lin = tool.rotation * Vector3::new(nu[0], nu[1], nu[2]);
                f = lin;
                tau = d.cross(&lin) + tool.rotation * Vector3::new(nu[3], nu[4], nu[5]);
                weld += 6;
            }
            let cs = &imp[first..first + count];
            for (c, rb) in cs.iter().zip(&pts[..count]) {
                let force = tool.rotation * Vector3::new(c.friction[0], c.friction[1], c.normal);
                f += force;
                tau += (pose.translation + pose.rotation * rb - tool.translation).cross(&force);
            }
            let w = [f / h, tau / h];
            self.wrenches[i] = Vec6::new(w[0].x, w[0].y, w[0].z, w[1].x, w[1].y, w[1].z);
            let sticks = count > 0
                && cs.iter().any(|c| c.state == ContactState::Stick)
                && cs.iter().zip(&gaps[first..first + count]).all(|(c, g)| {
                    c.state != ContactState::Slip && c.velocity[0].abs() <= tol && c.velocity[1].abs() <= tol && (c.velocity[2] + g.max(0.0) / h).abs() <= tol
                });
            self.anchors[i] = match (sticks, self.anchors[i]) {
                (false, _) => None,
                (true, Some(a)) => Some(a),
                (true, None) => Some(tool.inverse().compose(&pose.compose(&frame))),
            };
            first += count;
        }
    }

    /// The position projection at the new positions (`self.q`, `pose`): the penetration and
    /// the held grasps' anchors, Gauss–Newton steps in the metric of `M` (at most
    /// [`PROJECTION_STEPS`]) until no contact penetrates by more than the slop and every
    /// anchor is within [`ANCHOR_TOLERANCE`]. Returns the penetration before and after it and
    /// the potential energy it added to the object.
    fn project(&mut self, pose: &mut SE3, h: f64) -> Result<(f64, f64, f64), FrictionalError> {
        let n12 = self.model.dof();
        let held = self.anchors.iter().any(Option::is_some);
        for i in 0..2 {
            let range = self.model.range(i);
            tool_jacobian(self.model.arm(i), &mut self.data[i], &self.q[range]);
        }
        let (penetration, mut anchor_error) = self.build(pose, h, held)?;
        let mut delta = std::mem::take(&mut self.v_free);
        let mut out = (penetration, penetration, 0.0);
        let mut left = penetration;
        let mut result = Ok(());
        for _ in 0..PROJECTION_STEPS {
            let moved = if held {
                if left <= PENETRATION_SLOP && anchor_error <= ANCHOR_TOLERANCE {
                    break;
                }
                self.stepper.projection_welded(&mut delta).map(|()| true)
            } else {
                self.stepper.projection(&mut delta)
            };
            match moved {
                Ok(true) => {}
                Ok(false) => break,
                Err(e) => {
                    result = Err(e);
                    break;
                }
            }
            for j in 0..n12 {
                self.q[j] += delta[j];
            }
            let dc = Vector3::new(delta[n12], delta[n12 + 1], delta[n12 + 2]);
            *pose = SE3 { rotation: pose.rotation * exp3(&Vector3::new(delta[n12 + 3], delta[n12 + 4], delta[n12 + 5])), translation: pose.translation + dc };
            for i in 0..2 {
                let range = self.model.range(i);
                tool_jacobian(self.model.arm(i), &mut self.data[i], &self.q[range]);
            }
            out.2 += -self.model.object().mass() * self.model.gravity().dot(&dc);
            match self.build(pose, h, held) {
                Ok((d, a)) => {
                    left = d;
                    anchor_error = a;
                    out.1 = d;
                }
                Err(_) => {
                    // Reported as an unbounded residual (the next step rebuilds the rows).
                    out.1 = f64::INFINITY;
                    anchor_error = if held { f64::INFINITY } else { 0.0 };
                    break;
                }
            }
            if !held {
                // Without anchors, one projection (its residual reported).
                break;
            }
        }
        self.v_free = delta;
        self.anchor_error = if held { anchor_error } else { 0.0 };
        result.map(|()| out)
    }
}

/// The tool pose of arm 0 at `q` (forward kinematics into `data`).
fn tool_pose<'d>(model: &DualArmModel, data: &'d mut Data, q: &[f64]) -> &'d SE3 {
    tool_jacobian(model.arm(0), data, q);
    &data.tool_pose
}
