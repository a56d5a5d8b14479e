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
