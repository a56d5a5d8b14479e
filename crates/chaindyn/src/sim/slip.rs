//! Grasps held by friction in the closed-chain simulator: the plant stays welded (every grasp
//! transmits whatever the dynamics ask), and each recorded row reports how far each grasp's
//! wrench is from the edge of what its contact model can hold (`Record::grasp_margin`,
//! `grasp_binding`, `grasp_normal`, `grasp_cop`; docs/theory.md §9). A negative margin means
//! the grasp would slip, tilt, turn or let go there; [`SlipPolicy`] says whether the run goes
//! on.

/// What a run does at a recorded row where a grasp's margin is negative.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum SlipPolicy {
    /// Record the margins and go on (the default).
    #[default]
    Report,
    /// End the run at the first row with a negative margin, after that row is recorded, with
    /// [`super::SimError::Slip`].
    Stop,
}

crate::names::named!(SlipPolicy { Report => "report", Stop => "stop" });

/// The plant of a closed-chain simulation's grasps.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum GraspPlant {
    /// Every grasp welded: the closed chain's constrained dynamics (the default).
    #[default]
    Welded,
    /// The object a free rigid body held through its grasps' contacts with Coulomb friction
    /// ([`crate::frictional::ArmsPlant`]; a `rigid` grasp stays a weld): a grasp may stick,
    /// slip, tilt or let go. Its step is its own (velocity level, docs/frictional_plant.md);
    /// the option `integrator` applies to the welded plant only.
    Frictional,
}

crate::names::named!(GraspPlant { Welded => "welded", Frictional => "frictional" });

/// What a run on the frictional plant does once the object has dropped out of the hands
/// ([`DROP_GAP`], [`DROP_DISTANCE`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum DropPolicy {
    /// End the run at the first row after the drop, with [`super::SimError::Dropped`] (the
    /// default).
    #[default]
    Stop,
    /// Let the object fall under gravity for [`DROP_FALL_TIME`] more, then end the run the
    /// same way.
    Continue,
}

crate::names::named!(DropPolicy { Stop => "stop", Continue => "continue" });

/// The object has dropped when every contact of every grasp is open by more than this (m),
/// no grasp being rigid.
pub const DROP_GAP: f64 = 1e-3;

/// … or when a grasp's frame has moved this far from its place in the tool at t = 0 (m): the
/// pad's plane is infinite, so an object that slides out of the hands has left them by then.
pub const DROP_DISTANCE: f64 = 0.1;

/// How long (s of simulated time) [`DropPolicy::Continue`] lets a dropped object fall.
pub const DROP_FALL_TIME: f64 = 0.5;
