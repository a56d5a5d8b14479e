//! The pre-flight reach check of a two-arm scenario: can every arm follow the object's pose
//! reference inside its joint limits?
//!
//! The reference is sampled at [`REACH_SAMPLES`] instants evenly over the run (both ends
//! included); at each, every arm's grasp frame at the reference pose is solved by the inverse
//! kinematics that solves `q0` from `object.pose` ([`DualArmModel::grasp`], default
//! [`IkOptions`]), seeded by the previous instant's solution (the first by the start
//! configuration). A reference that stays reachable therefore costs a few iterations per arm
//! and instant; the work is bounded by the samples times the IK's own bound (its restarts and
//! iterations), and the check stops at the first instant an arm cannot reach.

use chaindyn::closed_chain::{DualArmModel, GraspWorkspace};
use chaindyn::control::PoseReference;
use chaindyn::kinematics::IkOptions;
use chaindyn::{GraspError, IkError};

/// The instants of the reference checked, evenly spaced over `[0, duration]`.
pub const REACH_SAMPLES: usize = 50;

/// The first instant of the reference at which an arm cannot put its tool on its grasp frame.
#[derive(Clone, Debug, PartialEq)]
pub struct ReachMiss {
    /// The arm that cannot reach: 0 or 1.
    pub arm: usize,
    /// Its name.
    pub name: String,
    /// The sampled time (s).
    pub t: f64,
    /// The best position residual the inverse kinematics found (m).
    pub residual: f64,
    /// Its orientation residual (rad).
    pub orientation_residual: f64,
}

impl std::fmt::Display for ReachMiss {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let r = self.residual;
        let residual = if r >= 0.01 { format!("{r:.2} m") } else { format!("{r:.1e} m, {:.1e} rad", self.orientation_residual) };
        write!(f, "the reference leaves arm \"{}\"'s reach at t = {:.2} s (best residual {residual})", self.name, self.t)
    }
}

/// The sampled instants: `REACH_SAMPLES` times `k · duration / (REACH_SAMPLES − 1)`.
pub fn sample_times(duration: f64) -> impl Iterator<Item = f64> {
    (0..REACH_SAMPLES).map(move |k| duration * k as f64 / (REACH_SAMPLES - 1) as f64)
}

/// The first sampled instant (and arm) of `reference` over `[0, duration]` at which an arm of
/// `plant` cannot reach its grasp frame within its joint limits, starting from `q0`; `None`
/// if every instant is reachable. `names` names the arms.
pub fn check_reach(plant: &DualArmModel, names: &[String; 2], reference: &PoseReference, duration: f64, q0: &[f64]) -> Option<ReachMiss> {
    let mut ws = GraspWorkspace::new(plant);
    let mut seed = q0.to_vec();
    let options = IkOptions::default();
    for t in sample_times(duration) {
        let pose = reference.sample(t).pose;
        match plant.grasp(&mut ws, &pose, Some(&seed), &options) {
            Ok(q) => seed.copy_from_slice(q),
            Err(GraspError::Unreachable { arm, source: IkError::NotFound { position_error, orientation_error, .. } }) => {
                return Some(ReachMiss { arm: arm - 1, name: names[arm - 1].clone(), t, residual: position_error, orientation_residual: orientation_error });
            }
            // A pose that is not a rigid motion (a reference sampled to NaN) or any other
            // refusal: the arm named cannot follow it either.
            Err(GraspError::Unreachable { arm, .. }) => return Some(ReachMiss { arm: arm - 1, name: names[arm - 1].clone(), t, residual: f64::INFINITY, orientation_residual: f64::INFINITY }),
            Err(_) => return Some(ReachMiss { arm: 0, name: names[0].clone(), t, residual: f64::INFINITY, orientation_residual: f64::INFINITY }),
        }
    }
    None
}
