//! Time references: object pose trajectories, internal-wrench references and scalar
//! schedules (for the load distribution `c₁`).

use crate::spatial::{ang, axis_angle, lin, log3, vec6, Vec6, SE3};
use nalgebra::Vector3;

/// A reference pose with its twist `[ṗ; ω]` and classical acceleration `[p̈; ω̇]`, world
/// coordinates.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct PoseSample {
    /// The pose (world).
    pub pose: SE3,
    /// Twist `[ṗ; ω]` (world).
    pub twist: Vec6,
    /// Classical acceleration `[p̈; ω̇]` (world).
    pub accel: Vec6,
}

/// Minimum-jerk profile `s(τ) = 10τ³ − 15τ⁴ + 6τ⁵` on `τ = (t − t₀)/T ∈ [0, 1]`, with its first and
/// second time derivatives; constant before and after.
pub fn min_jerk(t: f64, t0: f64, duration: f64) -> (f64, f64, f64) {
    let tau = (t - t0) / duration;
    if tau <= 0.0 {
        return (0.0, 0.0, 0.0);
    }
    if tau >= 1.0 {
        return (1.0, 0.0, 0.0);
    }
    let (t2, t3) = (tau * tau, tau * tau * tau);
    let s = t3 * (10.0 - 15.0 * tau + 6.0 * t2);
    let ds = 30.0 * t2 * (1.0 - tau) * (1.0 - tau) / duration;
    let dds = 60.0 * tau * (1.0 - 3.0 * tau + 2.0 * t2) / (duration * duration);
    (s, ds, dds)
}

/// An object pose trajectory.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum PoseReference {
    /// Stay at a pose.
    Hold(SE3),
    /// Minimum-jerk move from `from` to `to` starting at `start`, lasting `duration`, then hold:
    /// the position along the straight line, the orientation about the fixed axis of
    /// `R_fromᵀ R_to`.
    MinimumJerk {
        /// Start pose.
        from: SE3,
        /// End pose.
        to: SE3,
        /// Start time (s).
        start: f64,
        /// Duration (s).
        duration: f64,
    },
    /// `p = p₀ + a_lin sin(2πft + φ)`, `R = exp(S(a_ang) sin(2πft + φ)) R₀` (rotation about the fixed
    /// world axis `a_ang`).
    Sinusoid {
        /// The pose `(R₀, p₀)` about which it oscillates.
        center: SE3,
        /// `[a_lin (m); a_ang (rad)]`.
        amplitude: Vec6,
        /// `f` (Hz).
        frequency: f64,
        /// `φ` (rad).
        phase: f64,
    },
}

crate::names::kinds!(PoseReference { PoseReference::Hold(_) => "hold", PoseReference::MinimumJerk { .. } => "minimum_jerk", PoseReference::Sinusoid { .. } => "sinusoid" });

impl PoseReference {
    /// The reference at time `t`.
    pub fn sample(&self, t: f64) -> PoseSample {
        match self {
            PoseReference::Hold(x) => PoseSample { pose: *x, twist: Vec6::zeros(), accel: Vec6::zeros() },
            PoseReference::MinimumJerk { from, to, start, duration } => {
                let (s, ds, dds) = min_jerk(t, *start, *duration);
                let dp = to.translation - from.translation;
                // Rotation vector of the relative rotation, in world coordinates.
                let w_body = log3(&(from.rotation.transpose() * to.rotation));
                let theta = w_body.norm();
                let w_world = from.rotation * w_body;
                let rotation = if theta > 0.0 {
                    axis_angle(&(w_world / theta), s * theta) * from.rotation
                } else {
                    from.rotation
                };
                PoseSample {
                    pose: SE3::new(rotation, from.translation + dp * s),
                    twist: vec6(&(dp * ds), &(w_world * ds)),
                    accel: vec6(&(dp * dds), &(w_world * dds)),
                }
            }
            PoseReference::Sinusoid { center, amplitude, frequency, phase } => {
                let w = 2.0 * std::f64::consts::PI * frequency;
                let (s, c) = (w * t + phase).sin_cos();
                let (al, aa) = (lin(amplitude), ang(amplitude));
                let theta = aa.norm();
                let rotation = if theta > 0.0 { axis_angle(&(aa / theta), theta * s) * center.rotation } else { center.rotation };
                PoseSample {
                    pose: SE3::new(rotation, center.translation + al * s),
                    twist: vec6(&(al * (w * c)), &(aa * (w * c))),
                    accel: vec6(&(al * (-w * w * s)), &(aa * (-w * w * s))),
                }
            }
        }
    }
}

/// An internal-wrench reference `ε_d`, given in the object frame (it turns with the object).
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum WrenchReference {
    /// The same wrench at all times.
    Constant(Vec6),
    /// `before` until `at`, then `after`.
    Step {
        /// The wrench before `at`.
        before: Vec6,
        /// The wrench from `at` on.
        after: Vec6,
        /// Switching time (s).
        at: f64,
    },
}

crate::names::kinds!(WrenchReference { WrenchReference::Constant(_) => "constant", WrenchReference::Step { .. } => "step" });

impl WrenchReference {
    /// A squeeze of `newtons` along the line from grasp 2 towards grasp 1 (object frame): arm 2
    /// pushes towards arm 1 and arm 1 towards arm 2 by that much beyond their load shares.
    pub fn squeeze(grasp1: &Vector3<f64>, grasp2: &Vector3<f64>, newtons: f64) -> Vec6 {
        let d = (grasp1 - grasp2).normalize() * newtons;
        vec6(&d, &Vector3::zeros())
    }

    /// `ε_d(t)` in the object frame.
    pub fn sample(&self, t: f64) -> Vec6 {
        match self {
            WrenchReference::Constant(w) => *w,
            WrenchReference::Step { before, after, at } => {
                if t < *at {
                    *before
                } else {
                    *after
                }
            }
        }
    }

    /// `ε_d(t)` in world coordinates for an object of orientation `r` (the wrench about the
    /// centre of mass is rotated, not moved).
    pub fn sample_world(&self, t: f64, r: &nalgebra::Matrix3<f64>) -> Vec6 {
        let w = self.sample(t);
        vec6(&(r * lin(&w)), &(r * ang(&w)))
    }
}

/// A scalar over time (e.g. the load distribution `c₁`).
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum Schedule {
    /// The same value at all times.
    Constant(f64),
    /// `before` until `at`, then `after`.
    Step {
        /// The value before `at`.
        before: f64,
        /// The value from `at` on.
        after: f64,
        /// Switching time (s).
        at: f64,
    },
    /// Linear from `from` to `to` over `[start, start + duration]`.
    Ramp {
        /// Value up to `start`.
        from: f64,
        /// Value from `start + duration` on.
        to: f64,
        /// Start time (s).
        start: f64,
        /// Duration (s).
        duration: f64,
    },
}

crate::names::kinds!(Schedule { Schedule::Constant(_) => "constant", Schedule::Step { .. } => "step", Schedule::Ramp { .. } => "ramp" });

impl Schedule {
    /// The value at time `t` (s).
    pub fn sample(&self, t: f64) -> f64 {
        match *self {
            Schedule::Constant(c) => c,
            Schedule::Step { before, after, at } => {
                if t < at {
                    before
                } else {
                    after
                }
            }
            Schedule::Ramp { from, to, start, duration } => {
                let s = ((t - start) / duration).clamp(0.0, 1.0);
                from + (to - from) * s
            }
        }
    }
    /// Check a load-distribution schedule: every value it takes is a load distribution
    /// ([`crate::closed_chain::DualArmModel::check_c1`]; the first one that is not is named).
    pub fn check_load_distribution(&self) -> Result<(), crate::closed_chain::ClosedChainError> {
        let values = match *self {
            Schedule::Constant(c) => [c, c],
            Schedule::Step { before, after, .. } => [before, after],
            Schedule::Ramp { from, to, .. } => [from, to],
        };
        values.into_iter().try_for_each(crate::closed_chain::DualArmModel::check_c1)
    }

    /// Every value the schedule takes lies in `[lo, hi]`.
    pub fn within(&self, lo: f64, hi: f64) -> bool {
        let ok = |c: f64| c >= lo && c <= hi;
        match *self {
            Schedule::Constant(c) => ok(c),
            Schedule::Step { before, after, .. } => ok(before) && ok(after),
            Schedule::Ramp { from, to, .. } => ok(from) && ok(to),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fd_check(r: &PoseReference, t: f64) {
        let h = 1e-6;
        let (a, b, c) = (r.sample(t - h), r.sample(t), r.sample(t + h));
        let v = (c.pose.translation - a.pose.translation) / (2.0 * h);
        let w = (log3(&(c.pose.rotation * b.pose.rotation.transpose())) - log3(&(a.pose.rotation * b.pose.rotation.transpose()))) / (2.0 * h);
        assert!((vec6(&v, &w) - b.twist).norm() < 1e-7, "twist at {t}: {:?} vs {:?}", vec6(&v, &w), b.twist);
        let acc = (c.twist - a.twist) / (2.0 * h);
        assert!((acc - b.accel).norm() < 1e-6, "accel at {t}");
    }

    #[test]
    fn references_are_consistent_with_their_derivatives() {
        let from = SE3::from_xyz_rpy([0.5, 0.0, 0.4], [0.1, 0.2, 0.3]);
        let to = SE3::from_xyz_rpy([0.5, 0.1, 0.6], [0.1, 0.2, 0.8]);
        let mj = PoseReference::MinimumJerk { from, to, start: 0.5, duration: 2.0 };
        for t in [0.7, 1.0, 1.5, 2.2] {
            fd_check(&mj, t);
        }
        let end = mj.sample(3.0);
        assert!((end.pose.translation - to.translation).norm() < 1e-15);
        assert!((end.pose.rotation - to.rotation).norm() < 1e-14);
        let sin = PoseReference::Sinusoid { center: from, amplitude: Vec6::new(0.05, 0.0, 0.02, 0.0, 0.1, 0.05), frequency: 0.5, phase: 0.3 };
        for t in [0.0, 0.4, 1.3] {
            fd_check(&sin, t);
        }
    }
}
