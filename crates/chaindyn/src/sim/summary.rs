//! Run summaries: what a run did, in a few numbers with units — peaks, RMS and final values of
//! the tracking errors, the joint limits crossed (naming the worst joint), the torques clipped
//! — and how close the arms came to their limits ([`Headroom`]). The checks of a run are
//! [`super::checks`].
//!
//! A summary is computed from a record and the plant's model (for the joints' names and
//! limits): [`RunSummary::of`] for a closed-chain [`Record`], [`ContactRunSummary::of`] for a
//! [`ContactRecord`]. A caller that streams the rows out of the simulation instead of keeping
//! them (the command line's log) feeds them to a [`RunTally`] / [`ContactRunTally`] as they
//! come: the same arithmetic, row by row, so both give the same numbers.
//!
//! A closed-chain summary reports each grasp against its contact model
//! ([`GraspReport`]: the smallest margin, when and what bound there, the first row with a
//! negative margin); a rigid grasp has no margin (+∞) and never slips.
//!
//! Joints beyond a limit are those of the record's limit flags ([`super::limits`]); the
//! excess of a joint beyond its limit is computed from the recorded position or velocity.
//!
//! Every figure is over the recorded rows (a run recording every k-th step sees every k-th
//! step); "steps" below counts rows. RMS values are `sqrt(Σ x² / rows)` over the rows in order.
//! The wall-clock real-time factor is not here: it is the caller's (the command line prints
//! it).

#[cfg(doc)]
use super::{ContactRecord, Record};

// Each simulator's summary sits beside its simulator; what both use is in `summary_parts`.
pub use super::closed_chain::summary::{GraspReport, RunSummary, RunTally};
pub use super::contact::summary::{ContactRunSummary, ContactRunTally};
pub use super::summary_parts::{ClippedJoint, Headroom, JointFigure, LimitReport, SummaryError, WorstJoint};
pub use super::summary_parts::{WARN_FORCE_ERROR_N, WARN_ORIENTATION_ERROR_DEG, WARN_POSE_ERROR_M, WARN_WRENCH_RELATIVE};
pub(crate) use super::summary_parts::{arm_label, check_len, joint_infos, norm, norm3, unit, Limits, Series};
pub(crate) use super::summary_parts::{figure_joint, figure_unit, figure_value, worst_excess, worst_index, worst_name, worst_steps};
