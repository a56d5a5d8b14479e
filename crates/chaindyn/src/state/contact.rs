//! The states of the contact side: the change of basis, the contact, the environment, the
//! compliant wrist and the robot behind it, the trajectories, the hybrid controller (with its
//! run state), the contact problem's solution and a whole [`ContactSimulation`], which
//! continues bit for bit once restored.

use super::{finite, length, rigid, Saved, StateError, StateKind};
use crate::contact::{ChangeOfBasis, CompliantWrist, Contact, ContactError, ContactKind, ContactSolution, Environment, PassiveMechanism, RigidBody, Subspace};
use crate::control::{AnyTrajectory, Circle, FlangeGains, ForceProfile, HybridController, HybridGains, MotionFrame, Trajectory, WristRobot};
use crate::model::Model;
use crate::sim::{ContactSimOptions, ContactSimState, ContactSimulation};
use crate::spatial::{Inertia, Vec6, SE3};
use nalgebra::{Matrix6, Vector3};
use serde::{Deserialize, Serialize};

fn contact_err(kind: StateKind) -> impl Fn(ContactError) -> StateError {
    move |source| StateError::Contact { kind, source }
}

/// A model restored inside a state of `kind` (its model errors named with that kind).
fn model_from_state(kind: StateKind, s: super::ModelState) -> Result<Model, StateError> {
    Model::from_state(s).map_err(|e| match e {
        StateError::Model { source, .. } => StateError::Model { kind, source },
        other => other,
    })
}

fn subspace(kind: StateKind, what: &str, s: &Subspace) -> Result<(), StateError> {
    if !s.well_formed() {
        return Err(StateError::OutOfRange { kind, what: format!("{what} columns"), value: s.cols() as f64, rule: "at most 6, the storage beyond them zero" });
    }
    finite(kind, what, s.padded().as_slice())
}

/// The entries of `v` from `d` on are zero (a 6-vector of which only the first d are used).
fn zero_beyond(kind: StateKind, what: &str, v: &Vec6, d: usize) -> Result<(), StateError> {
    finite(kind, what, v.as_slice())?;
    match v.iter().skip(d).find(|x| **x != 0.0) {
        Some(x) => Err(StateError::OutOfRange { kind, what: format!("{what} beyond its first {d} entries"), value: *x, rule: "0" }),
        None => Ok(()),
    }
}

// --- the change of basis and the solution -----------------------------------------------

impl Saved for ChangeOfBasis {
    const KIND: StateKind = StateKind::ChangeOfBasis;
    type State = ChangeOfBasis;

    fn to_state(&self) -> ChangeOfBasis {
        self.clone()
    }

    /// The basis as computed (its `Φʳ` is not kept, so the computation is not run again):
    /// at most six freedoms, finite numbers, and `[S₁ S₂]ᵀ [T₁ T₂] = 1` (relative 1e-6).
    fn from_state(s: ChangeOfBasis) -> Result<Self, StateError> {
        match s.misfit() {
            Some(rule) => Err(StateError::OutOfRange { kind: Self::KIND, what: format!("the basis ({rule})"), value: s.d() as f64, rule: "a basis ChangeOfBasis::compute makes" }),
            None => Ok(s),
        }
    }
}

impl Saved for ContactSolution {
    const KIND: StateKind = StateKind::ContactSolution;
    type State = ContactSolution;

    fn to_state(&self) -> ContactSolution {
        *self
    }

    /// d at most 6, every number finite, `f₂ᶜ` zero beyond its d entries.
    fn from_state(s: ContactSolution) -> Result<Self, StateError> {
        let kind = Self::KIND;
        if s.d > 6 {
            return Err(StateError::TooLarge { kind, what: "solution d".into(), limit: 6, got: s.d });
        }
        zero_beyond(kind, "solution f2c", &s.f2c, s.d)?;
        for (what, v) in [("solution fc", &s.fc), ("solution a_r", &s.a_r), ("solution a_e", &s.a_e)] {
            finite(kind, what, v.as_slice())?;
        }
        Ok(s)
    }
}

// --- the contact ------------------------------------------------------------------------

/// The state of a [`Contact`]: what it is made from ([`Contact::new`], then its face extent
/// and its reference).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ContactState {
    /// The kind (a custom one with its freedoms as given, not orthonormalised).
    pub kind: ContactKind,
    /// The contact frame's pose in the contact body.
    pub surface: SE3,
    /// A face's half-extents.
    pub face_extent: Option<[f64; 2]>,
    /// A custom contact's position reference.
    pub reference: Option<SE3>,
}

fn contact_state(c: &Contact) -> ContactState {
    ContactState { kind: c.kind().clone(), surface: *c.surface(), face_extent: c.face_extent(), reference: c.reference().copied() }
}

fn contact_from_state(kind: StateKind, s: ContactState) -> Result<Contact, StateError> {
    if let ContactKind::Custom { sc, t2, .. } = &s.kind {
        subspace(kind, "contact S_c", sc)?;
        if let Some(t2) = t2 {
            subspace(kind, "contact T2", t2)?;
        }
    }
    rigid(kind, "contact surface", &s.surface)?;
    let mut c = Contact::new(s.kind, s.surface).map_err(contact_err(kind))?;
    if let Some(h) = s.face_extent {
        c = c.with_face_extent(h).map_err(contact_err(kind))?;
    }
    if let Some(r) = s.reference {
        rigid(kind, "contact reference", &r)?;
        c = c.with_reference(r).map_err(contact_err(kind))?;
    }
    Ok(c)
}

impl Saved for Contact {
    const KIND: StateKind = StateKind::Contact;
    type State = ContactState;

    fn to_state(&self) -> ContactState {
        contact_state(self)
    }

    /// Rigid poses, well-formed subspaces, then [`Contact::new`],
    /// [`Contact::with_face_extent`] and [`Contact::with_reference`].
    fn from_state(s: ContactState) -> Result<Self, StateError> {
        contact_from_state(Self::KIND, s)
    }
}

// --- the environment --------------------------------------------------------------------

/// The state of an [`Environment`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum EnvironmentState {
    /// A fixed body at this world pose.
    Fixed {
        /// Its pose.
        pose: SE3,
    },
    /// A free rigid body.
    FreeBody {
        /// Its mass, centre of mass and inertia.
        body: Inertia,
        /// Gravity (world).
        gravity: Vector3<f64>,
    },
    /// A passive mechanism.
    Passive {
        /// Its model.
        model: super::ModelState,
        /// The joint springs' stiffnesses.
        stiffness: Vec<f64>,
        /// The springs' rest positions.
        rest: Vec<f64>,
        /// The joint damping.
        damping: Vec<f64>,
    },
}

fn environment_state(e: &Environment) -> EnvironmentState {
    match e {
        Environment::Fixed { pose } => EnvironmentState::Fixed { pose: *pose },
        Environment::FreeBody { body, gravity } => EnvironmentState::FreeBody { body: *body.inertia(), gravity: *gravity },
        Environment::Passive(m) => EnvironmentState::Passive { model: m.model().to_state(), stiffness: m.stiffness().to_vec(), rest: m.rest().to_vec(), damping: m.damping().to_vec() },
    }
}

fn body_from_state(kind: StateKind, b: &Inertia) -> Result<RigidBody, StateError> {
    RigidBody::new(b.mass, b.com, b.inertia_com).map_err(contact_err(kind))
}

fn environment_from_state(kind: StateKind, s: EnvironmentState) -> Result<Environment, StateError> {
    Ok(match s {
        EnvironmentState::Fixed { pose } => {
            rigid(kind, "environment pose", &pose)?;
            Environment::Fixed { pose }
        }
        EnvironmentState::FreeBody { body, gravity } => {
            finite(kind, "environment gravity", gravity.as_slice())?;
            Environment::FreeBody { body: body_from_state(kind, &body)?, gravity }
        }
        EnvironmentState::Passive { model, stiffness, rest, damping } => {
            let model = model_from_state(kind, model)?;
            Environment::Passive(PassiveMechanism::new(model, stiffness, rest, Some(damping)).map_err(contact_err(kind))?)
        }
    })
}

impl Saved for Environment {
    const KIND: StateKind = StateKind::Environment;
    type State = EnvironmentState;

    fn to_state(&self) -> EnvironmentState {
        environment_state(self)
    }

    /// A rigid pose; a body through [`RigidBody::new`] and finite gravity; a mechanism's model
    /// as [`Model`]'s state, then [`PassiveMechanism::new`] (the lengths against its joints).
    fn from_state(s: EnvironmentState) -> Result<Self, StateError> {
        environment_from_state(Self::KIND, s)
    }
}

// --- the compliant wrist ----------------------------------------------------------------

/// The state of a [`CompliantWrist`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CompliantWristState {
    /// The end effector's mass, centre of mass and inertia.
    pub body: Inertia,
    /// The spring's stiffness.
    pub stiffness: Matrix6<f64>,
    /// The damper's matrix.
    pub damping: Matrix6<f64>,
    /// The rest frame in the flange frame.
    pub rest: SE3,
    /// Gravity (world).
    pub gravity: Vector3<f64>,
}

fn wrist_state(w: &CompliantWrist) -> CompliantWristState {
    CompliantWristState { body: *w.body.inertia(), stiffness: w.stiffness, damping: w.damping, rest: w.rest, gravity: w.gravity }
}

fn wrist_from_state(kind: StateKind, s: CompliantWristState) -> Result<CompliantWrist, StateError> {
    rigid(kind, "wrist rest", &s.rest)?;
    let body = body_from_state(kind, &s.body)?;
    CompliantWrist::new(body, s.stiffness, s.damping, s.rest, s.gravity).map_err(contact_err(kind))
}

impl Saved for CompliantWrist {
    const KIND: StateKind = StateKind::CompliantWrist;
    type State = CompliantWristState;

    fn to_state(&self) -> CompliantWristState {
        wrist_state(self)
    }

    /// A rigid rest frame, then [`RigidBody::new`] and [`CompliantWrist::new`].
    fn from_state(s: CompliantWristState) -> Result<Self, StateError> {
        wrist_from_state(Self::KIND, s)
    }
}

/// The state of a [`WristRobot`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct WristRobotState {
    /// The wrist.
    pub wrist: CompliantWristState,
    /// The flange controller's gains.
    pub gains: FlangeGains,
}

fn wrist_robot_state(w: &WristRobot) -> WristRobotState {
    WristRobotState { wrist: wrist_state(&w.wrist), gains: w.gains }
}

fn wrist_robot_from_state(kind: StateKind, s: WristRobotState) -> Result<WristRobot, StateError> {
    let g = s.gains;
    for (what, v) in [("flange gain kp", g.kp), ("flange gain kd", g.kd), ("flange gain kp_rot", g.kp_rot), ("flange gain kd_rot", g.kd_rot)] {
        if !(v.is_finite() && v >= 0.0) {
            return Err(StateError::OutOfRange { kind, what: what.into(), value: v, rule: "finite and >= 0" });
        }
    }
    Ok(WristRobot { wrist: wrist_from_state(kind, s.wrist)?, gains: g })
}

impl Saved for WristRobot {
    const KIND: StateKind = StateKind::WristRobot;
    type State = WristRobotState;

    fn to_state(&self) -> WristRobotState {
        wrist_robot_state(self)
    }

    /// The wrist as [`CompliantWrist`]'s state, the gains finite and ≥ 0.
    fn from_state(s: WristRobotState) -> Result<Self, StateError> {
        wrist_robot_from_state(Self::KIND, s)
    }
}

// --- the trajectories -------------------------------------------------------------------

fn check_circle(kind: StateKind, c: &Circle) -> Result<(), StateError> {
    Circle::new(c.center, c.axis, c.u, c.radius, c.period, c.rotation).map_err(contact_err(kind))?;
    for (what, v) in [("circle axis", &c.axis), ("circle u", &c.u)] {
        let norm = v.norm();
        if !((norm - 1.0).abs() <= 1e-9) {
            return Err(StateError::OutOfRange { kind, what: format!("{what} norm"), value: norm, rule: "1 (a unit vector)" });
        }
    }
    Ok(())
}

impl Saved for Circle {
    const KIND: StateKind = StateKind::Circle;
    type State = Circle;

    fn to_state(&self) -> Circle {
        *self
    }

    /// [`Circle::new`]'s checks, and unit `axis` and `u` (as it leaves them); the numbers are
    /// kept as they are (not normalised again).
    fn from_state(s: Circle) -> Result<Self, StateError> {
        check_circle(Self::KIND, &s)?;
        Ok(s)
    }
}

impl Saved for AnyTrajectory {
    const KIND: StateKind = StateKind::Trajectory;
    type State = AnyTrajectory;

    fn to_state(&self) -> AnyTrajectory {
        self.clone()
    }

    /// The circle or the pose reference checked as its own state is.
    fn from_state(s: AnyTrajectory) -> Result<Self, StateError> {
        match &s {
            AnyTrajectory::Circle(c) => check_circle(Self::KIND, c)?,
            AnyTrajectory::Pose(r) => super::control::check_pose_reference(Self::KIND, r)?,
        }
        Ok(s)
    }
}

// --- the hybrid controller --------------------------------------------------------------

/// The state of a [`HybridController`] whose trajectory's state is `S`: its trajectory, force
/// profile, gains and frame, and its run state (the integral and the last measurements).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct HybridControllerState<S> {
    /// The trajectory's state.
    pub trajectory: S,
    /// The desired `f₂ᶜ` over time.
    pub force: ForceProfile,
    /// The gains.
    pub gains: HybridGains,
    /// Where the trajectory is expressed.
    pub frame: MotionFrame,
    /// The constraint-motion feedforward.
    pub constraint_feedforward: bool,
    /// The outer loop's integral.
    pub integral: Vec6,
    /// The last measured `f₂ᶜ`.
    pub measured_f2c: Option<Vec6>,
    /// The last measured transmission error.
    pub measured_transmission: Vec6,
}

fn hybrid_state<T: Trajectory + Saved>(c: &HybridController<T>) -> HybridControllerState<T::State> {
    HybridControllerState {
        trajectory: c.trajectory.to_state(),
        force: c.force,
        gains: c.gains,
        frame: c.frame,
        constraint_feedforward: c.constraint_feedforward,
        integral: c.integral,
        measured_f2c: c.measured_f2c,
        measured_transmission: c.measured_transmission,
    }
}

/// A controller of `d` force coordinates: the trajectory restored as its own state is, the
/// gains through [`HybridGains::check`], the 6-vectors finite and zero beyond d where only d
/// entries are used, then [`HybridController::new`], its frame and its feedforward's check.
fn hybrid_from_state<T: Trajectory + Saved>(kind: StateKind, s: HybridControllerState<T::State>, d: usize) -> Result<HybridController<T>, StateError> {
    let trajectory = T::from_state(s.trajectory)?;
    s.gains.check().map_err(contact_err(kind))?;
    zero_beyond(kind, "controller force start", &s.force.start, d)?;
    zero_beyond(kind, "controller force rate", &s.force.rate, d)?;
    zero_beyond(kind, "controller integral", &s.integral, d)?;
    if let Some(m) = &s.measured_f2c {
        zero_beyond(kind, "controller measured_f2c", m, d)?;
    }
    finite(kind, "controller measured_transmission", s.measured_transmission.as_slice())?;
    let mut c = HybridController::new(trajectory, s.force, s.gains).in_frame(s.frame).with_constraint_feedforward(s.constraint_feedforward).map_err(contact_err(kind))?;
    c.integral = s.integral;
    c.measured_f2c = s.measured_f2c;
    c.measured_transmission = s.measured_transmission;
    Ok(c)
}

/// A [`HybridController`] with the number of force coordinates it regulates (d, the length
/// of its force reference), as a front end holds one on its own: the controller does not
/// know d, a simulation takes it from its contact.
#[derive(Clone, Debug)]
pub struct SizedHybridController<T: Trajectory> {
    /// The controller.
    pub controller: HybridController<T>,
    /// The number of force coordinates, at most 6.
    pub d: usize,
}

/// The state of a [`SizedHybridController`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SizedHybridControllerState<S> {
    /// The kind of the trajectory's state ([`StateKind::code`]; first, so that it is read
    /// before the rest).
    pub trajectory_kind: u16,
    /// The number of force coordinates.
    pub d: usize,
    /// The controller.
    pub controller: HybridControllerState<S>,
}

fn check_trajectory_kind<T: Saved>(kind: StateKind, code: u16) -> Result<(), StateError> {
    if code == T::KIND.code() {
        return Ok(());
    }
    let found = StateKind::from_code(code).map_or_else(|| format!("kind code {code}"), |k| k.name().to_string());
    Err(StateError::Kind { found: format!("{kind} of a {found}"), expected: T::KIND })
}

impl<T: Trajectory + Saved> Saved for SizedHybridController<T> {
    const KIND: StateKind = StateKind::HybridController;
    type State = SizedHybridControllerState<T::State>;

    fn to_state(&self) -> Self::State {
        SizedHybridControllerState { trajectory_kind: T::KIND.code(), d: self.d, controller: hybrid_state(&self.controller) }
    }

    /// The trajectory's kind checked first, then [`Self::from_state`].
    fn from_bytes(bytes: &[u8]) -> Result<Self, StateError> {
        let code: u16 = super::decode_first(Self::KIND, bytes)?;
        check_trajectory_kind::<T>(Self::KIND, code)?;
        Self::from_state(super::decode(Self::KIND, bytes)?)
    }

    /// d at most 6, then the controller's checks for d force coordinates.
    fn from_state(s: Self::State) -> Result<Self, StateError> {
        let kind = Self::KIND;
        check_trajectory_kind::<T>(kind, s.trajectory_kind)?;
        if s.d > 6 {
            return Err(StateError::TooLarge { kind, what: "controller d".into(), limit: 6, got: s.d });
        }
        Ok(Self { controller: hybrid_from_state(kind, s.controller, s.d)?, d: s.d })
    }
}

// --- the simulation ---------------------------------------------------------------------

/// The state of a [`ContactSimulation`] whose trajectory's state is `S`: its parts, then its
/// run state ([`ContactSimState`]).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ContactSimulationState<S> {
    /// The kind of the trajectory's state ([`StateKind::code`]; first, so that it is read
    /// before the rest).
    pub trajectory_kind: u16,
    /// The arm.
    pub robot: super::ModelState,
    /// The compliant wrist and the flange gains, for a robot with one.
    pub wrist: Option<WristRobotState>,
    /// The environment.
    pub environment: EnvironmentState,
    /// The contact (with the reference the simulation took).
    pub contact: ContactState,
    /// The controller with its run state.
    pub controller: HybridControllerState<S>,
    /// The options.
    pub options: ContactSimOptions,
    /// Time, steps, state and record.
    pub run: ContactSimState,
}

impl<T: Trajectory + Saved> Saved for ContactSimulation<T> {
    const KIND: StateKind = StateKind::ContactSimulation;
    type State = ContactSimulationState<T::State>;

    fn to_state(&self) -> Self::State {
        ContactSimulationState {
            trajectory_kind: T::KIND.code(),
            robot: self.robot().to_state(),
            wrist: self.wrist().map(wrist_robot_state),
            environment: environment_state(self.environment()),
            contact: contact_state(self.contact()),
            controller: hybrid_state(self.controller()),
            options: self.options().clone(),
            run: self.save_state(),
        }
    }

    /// The trajectory's kind checked first, then [`Self::from_state`].
    fn from_bytes(bytes: &[u8]) -> Result<Self, StateError> {
        let code: u16 = super::decode_first(Self::KIND, bytes)?;
        check_trajectory_kind::<T>(Self::KIND, code)?;
        Self::from_state(super::decode(Self::KIND, bytes)?)
    }

    /// Each part restored as its own state is, the controller for the contact's d, the
    /// options through their checks, then [`ContactSimulation::restore`] (the options against
    /// the arm, the run state's lengths against the parts, finite time and state).
    fn from_state(s: Self::State) -> Result<Self, StateError> {
        let kind = Self::KIND;
        check_trajectory_kind::<T>(kind, s.trajectory_kind)?;
        let robot = model_from_state(kind, s.robot)?;
        let wrist = s.wrist.map(|w| wrist_robot_from_state(kind, w)).transpose()?;
        let env = environment_from_state(kind, s.environment)?;
        let contact = contact_from_state(kind, s.contact)?;
        let controller = hybrid_from_state(kind, s.controller, contact.d())?;
        let options = ContactSimOptions::from_state(s.options).map_err(|e| match e {
            StateError::ContactOptions { source, .. } => StateError::ContactOptions { kind, source },
            StateError::NotFinite { what, .. } => StateError::NotFinite { kind, what },
            other => other,
        })?;
        if let Some(p) = &options.posture {
            length(kind, "posture q_rest", robot.dof(), p.q_rest.len())?;
        }
        ContactSimulation::restore(robot, wrist, env, contact, controller, options, s.run).map_err(|source| StateError::ContactRestore { kind, source })
    }
}
