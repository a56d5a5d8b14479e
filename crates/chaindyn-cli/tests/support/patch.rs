//! The patch-grasp lift's margins recomputed from a log (examples/lift_patch.toml and
//! examples/lift_patch_friction.toml: 4 cm × 4 cm patches, μ = 0.5): the closed-form cone of a
//! patch written out here, not the library's rows, so the CLI tests check the logged
//! `/grasp/<arm>` margins against an independent computation. Included by the test files
//! that need it with `#[path]`.

use chaindyn::SE3;
use chaindyn_cli::read::Log;
use nalgebra::{Matrix3, UnitQuaternion, Vector3};

const SIZE: [f64; 2] = [0.04, 0.04];
const MU: f64 = 0.5;

/// The margin of a 4 cm × 4 cm patch with μ = 0.5, from the closed form of its cone.
pub fn patch_margin(w: &[f64; 6]) -> f64 {
    let (x, y) = (0.5 * SIZE[0], 0.5 * SIZE[1]);
    let [fx, fy, fz, tx, ty, tz] = *w;
    if !(fz > 0.0) {
        return -1.0;
    }
    let tmin = -MU * (x + y) * fz + (y * fx - MU * tx).abs() + (x * fy - MU * ty).abs();
    let tmax = MU * (x + y) * fz - (y * fx + MU * tx).abs() - (x * fy + MU * ty).abs();
    let c = MU * (x + y) * fz;
    let m = [(MU * fz - fx.abs()) / (MU * fz), (MU * fz - fy.abs()) / (MU * fz), (y * fz - tx.abs()) / (y * fz), (x * fz - ty.abs()) / (x * fz), (tz - tmin) / c, (tmax - tz) / c];
    m.into_iter().fold(f64::INFINITY, f64::min).max(-1.0)
}

/// The grasp frames' rotations in the object frame, as the example gives them.
pub fn grasp_rotations() -> [Matrix3<f64>; 2] {
    let h = std::f64::consts::FRAC_PI_2;
    [SE3::from_xyz_rpy([0.0, -0.15, 0.0], [0.0, -h, -h]).rotation, SE3::from_xyz_rpy([0.0, 0.15, 0.0], [0.0, -h, h]).rotation]
}

/// Each logged row's margins recomputed from `/contact_wrench/<arm>` and `/object/pose`.
pub fn recomputed(log: &Log) -> Vec<[f64; 2]> {
    let pose = &log.topics["/object/pose"];
    let g = grasp_rotations();
    let rows = pose["log_time"].data.len();
    (0..rows)
        .map(|k| {
            let q = &pose["pose.orientation"].data[4 * k..4 * k + 4];
            let r_obj = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q[3], q[0], q[1], q[2])).to_rotation_matrix().into_inner();
            std::array::from_fn(|i| {
                let topic = &log.topics[&format!("/contact_wrench/arm{}", i + 1)];
                let f = Vector3::from_column_slice(&topic["force"].data[3 * k..3 * k + 3]);
                let t = Vector3::from_column_slice(&topic["torque"].data[3 * k..3 * k + 3]);
                let r = r_obj * g[i];
                let (f, t) = (r.transpose() * f, r.transpose() * t);
                patch_margin(&[f.x, f.y, f.z, t.x, t.y, t.z])
            })
        })
        .collect()
}
