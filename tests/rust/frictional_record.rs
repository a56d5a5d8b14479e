//! What the frictional plant reports in the record (`grasp_slip_distance`,
//! `grasp_slip_angle`, `grasp_relative_twist`, `grasp_contact_mode`): at every row the plant's
//! own figures, bit for bit; on the welded plant zeros and sticks; and, on the patch-grasp
//! lift of examples/lift_patch.toml (the fixed 20 N squeeze), the onset of slip within one step
//! of the welded plant's first negative margin, with the relative motion Coulomb's law
//! predicts from the realised normal impulses and μ.

use crate::common::*;
use chaindyn::closed_chain::{DualArmModel, GraspContact};
use chaindyn::frictional::ContactState;
use chaindyn::sim::record::{CONTACT_NONE, CONTACT_OPEN, CONTACT_SLIP, CONTACT_STICK, CONTACTS_PER_GRASP};
use chaindyn::sim::{GraspPlant, Record, SimOptions, Simulation};
use nalgebra::{Matrix3, Vector3};

const H: f64 = 1e-3;
const MU: f64 = 0.5;

/// The two Pandas' lift with `contact` at both grasps.
fn lift_with(contact: GraspContact) -> (DualArmModel, Vec<f64>) {
    let (model, q) = two_pandas_box(0.5);
    (model.with_object(model.object().clone().with_contacts([contact; 2]).unwrap()), q)
}

fn patch() -> GraspContact {
    GraspContact::patch([0.04, 0.04], MU).unwrap()
}

/// The four slip channels of row `k`, grasp `i`.
fn row(r: &Record, k: usize, i: usize) -> (f64, f64, [f64; 6], [u8; 4]) {
    let j = 2 * k + i;
    let mut tw = [0.0; 6];
    tw.copy_from_slice(&r.grasp_relative_twist[6 * j..6 * j + 6]);
    let mut modes = [0; 4];
    modes.copy_from_slice(&r.grasp_contact_mode[4 * j..4 * j + 4]);
    (r.grasp_slip_distance[j], r.grasp_slip_angle[j], tw, modes)
}

/// On the welded plant the slip channels are zeros, and each grasp's contacts stick (a patch
/// its 4 corners, a point 1, a rigid grasp none: `CONTACT_NONE` for the rest).
#[test]
fn the_welded_plant_records_no_slip_and_every_contact_sticking() {
    let point = GraspContact::point(MU).unwrap();
    for (contact, count) in [(patch(), 4), (point, 1), (GraspContact::Rigid, 0)] {
        let (plant, q) = lift_with(contact);
        let ctrl = chaindyn::scenarios::lift_controller(&plant, &q).unwrap();
        let mut sim = Simulation::new(plant, ctrl, SimOptions::default(), &q, &[0.0; 14]).unwrap();
        sim.run(0.01).unwrap();
        let r = sim.record();
        let want: [u8; 4] = std::array::from_fn(|c| if c < count { CONTACT_STICK } else { CONTACT_NONE });
        for k in 0..r.len() {
            for i in 0..2 {
                assert_eq!(row(r, k, i), (0.0, 0.0, [0.0; 6], want), "{contact:?}: row {k}, grasp {i}");
            }
        }
    }
}

/// On the frictional plant each row after the first holds the plant's own figures after the
/// step into it (`ArmsPlant::slip`, `relative_twist`, `contact_modes`), bit for bit; row 0 is
/// the welded plant's (the two start alike); the modes are the contacts' states.
#[test]
fn the_frictional_plant_records_its_slip_twist_and_contact_modes_at_every_row() {
    let (plant, q) = lift_with(patch());
    let ctrl = chaindyn::scenarios::lift_controller(&plant, &q).unwrap();
    let opts = SimOptions { plant: GraspPlant::Frictional, ..SimOptions::default() };
    let mut sim = Simulation::new(plant, ctrl, opts, &q, &[0.0; 14]).unwrap();
    let steps = 60;
    let mut want = Vec::new();
    let mut seen = [false; 3];
    for _ in 0..steps {
        sim.step().unwrap();
        let fr = sim.frictional().unwrap();
        let per = [0, 1].map(|i| {
            let (d, a) = fr.slip(i);
            let mut tw = [0.0; 6];
            tw.copy_from_slice(fr.relative_twist(i).as_slice());
            let (modes, count) = fr.contact_modes(i);
            assert_eq!(count, CONTACTS_PER_GRASP);
            (d, a, tw, modes)
        });
        for (c, imp) in fr.impulses().iter().enumerate() {
            let code = match imp.state {
                ContactState::Stick => CONTACT_STICK,
                ContactState::Slip => CONTACT_SLIP,
                ContactState::Open => CONTACT_OPEN,
            };
            assert_eq!(per[c / 4].3[c % 4], code);
            seen[usize::from(code)] = true;
        }
        want.push(per);
    }
    sim.record_state().unwrap();
    let r = sim.record();
    assert_eq!(r.len(), steps + 1);
    for i in 0..2 {
        assert_eq!(row(r, 0, i), (0.0, 0.0, [0.0; 6], [CONTACT_STICK; 4]));
    }
    for (k, per) in want.iter().enumerate() {
        for i in 0..2 {
            let got = row(r, k + 1, i);
            assert_eq!(got.0.to_bits(), per[i].0.to_bits(), "row {}, grasp {i}", k + 1);
            assert_eq!(got.1.to_bits(), per[i].1.to_bits(), "row {}, grasp {i}", k + 1);
            assert_eq!(got.2.map(f64::to_bits), per[i].2.map(f64::to_bits), "row {}, grasp {i}", k + 1);
            assert_eq!(got.3, per[i].3, "row {}, grasp {i}", k + 1);
        }
    }
    // The grasps tilt about a patch edge: some corners slip, the others open.
    assert!(seen[usize::from(CONTACT_SLIP)] && seen[usize::from(CONTACT_OPEN)], "{seen:?}");
    assert!(r.grasp_slip_distance[2 * steps] > 0.0 && r.grasp_slip_distance[2 * steps + 1] > 0.0);
}

/// Recording the slip channels allocates nothing on the frictional plant's step path.
#[test]
fn a_frictional_simulation_step_allocates_nothing() {
    let (plant, q) = lift_with(patch());
    let ctrl = chaindyn::scenarios::lift_controller(&plant, &q).unwrap();
    let opts = SimOptions { plant: GraspPlant::Frictional, ..SimOptions::default() };
    let mut sim = Simulation::new(plant, ctrl, opts, &q, &[0.0; 14]).unwrap();
    sim.run(0.005).unwrap();
    sim.reserve(10);
    let count = crate::alloc::allocations(|| {
        for _ in 0..5 {
            sim.step().unwrap();
        }
    });
    assert_eq!(count, 0, "frictional step");
}

/// The onset of slip under the fixed 20 N squeeze (examples/lift_patch.toml: 4 cm patches,
/// μ = 0.5, the equal load share, whose moment the patches cannot bear): the welded plant's
/// first negative margin is at row 0; on the frictional plant every grasp has a contact that
/// slips or opens at row 1, one step later.
///
/// Coulomb's law then predicts the relative motion. Over the first `W` steps, with the
/// realised normal impulses `p_n` of each step and the tool's realised motion:
/// - at a slipping contact the friction impulse is `−μ p_n sgn(u_t)` in each pad axis where
///   the slip speed `|u_t,j|` exceeds 1e-6 m/s (the square pyramid's maximal dissipation picks
///   the vertex opposite the slip); where it does not, and at sticking contacts, the realised
///   friction is taken (it is not Coulomb's law's to predict);
/// - the object's velocity after the step from Newton–Euler with those impulses, gravity and
///   the free gyroscopic step (`m Δċ = m g h + Σ R_t p`, `K Δω = Σ r × R_oᵀ R_t p`), the
///   contact frames those at the step's start, as the step's rows are;
/// - the predicted relative velocity of the grasp frame w.r.t. the tool: the recorded one
///   plus the predicted change of the object's point beyond the realised one.
///
/// The tolerances: the realised friction is Coulomb's, and the relative acceleration so
/// predicted the recorded one (from `grasp_relative_twist`), to 1e-9 of `μ p_n` and of the
/// largest relative acceleration, the contact solve's tolerance (`LCP_TOLERANCE`, 1e-9 of the
/// step's impulses; measured 1.6e-13 and 6.8e-14, rounding). The slip distance `h Σ v_rel`
/// integrated from the predicted relative velocity matches the recorded `grasp_slip_distance`
/// to 1e-3 (measured 3.5e-5 after 20 steps, 1.9 mm of slip): the recorded distance is the
/// grasp frame's displacement in the moving tool frame after the position update and the
/// projection, the integral a first-order quadrature in each step's tool axes, so the two
/// differ by terms of order `h` over the window.
#[test]
fn under_the_fixed_squeeze_slip_starts_within_one_step_and_grows_as_coulomb_predicts() {
    let (plant, q) = lift_with(patch());
    let mass = plant.object().mass();
    let inertia: Matrix3<f64> = *plant.object().inertia();
    let k_inv = inertia.try_inverse().unwrap();
    let gravity = *plant.gravity();
    let grasps = [*plant.object().grasp(0), *plant.object().grasp(1)];
    let corners: [[Vector3<f64>; 4]; 2] = grasps.map(|g| {
        let c = |sx: f64, sy: f64| g.translation + g.rotation * Vector3::new(sx * 0.02, sy * 0.02, 0.0);
        [c(1.0, 1.0), c(1.0, -1.0), c(-1.0, 1.0), c(-1.0, -1.0)]
    });
    // The welded plant's first negative margin.
    let ctrl = chaindyn::scenarios::lift_controller(&plant, &q).unwrap();
    let mut welded = Simulation::new(plant.clone(), ctrl, SimOptions::default(), &q, &[0.0; 14]).unwrap();
    welded.run(0.005).unwrap();
    let first_negative = (0..welded.record().len()).find(|&k| welded.record().grasp_margin_row(k).iter().any(|&m| m < 0.0)).unwrap();
    assert_eq!(first_negative, 0);

    let ctrl = chaindyn::scenarios::lift_controller(&plant, &q).unwrap();
    let opts = SimOptions { plant: GraspPlant::Frictional, ..SimOptions::default() };
    let mut sim = Simulation::new(plant.clone(), ctrl, opts, &q, &[0.0; 14]).unwrap();
    const W: usize = 20;
    // Per step: the predicted change of the relative velocity beyond the realised one (tool
    // axes at the step's end), per grasp.
    let mut excess = Vec::new();
    let mut coulomb_error = 0.0_f64;
    let mut slipping = 0;
    for _ in 0..W {
        // The step's start: the object and each tool's rotation.
        let (o0, tools0) = {
            let fr = sim.frictional().unwrap();
            let o = *fr.object();
            (o, [0, 1].map(|i| o.pose.rotation * grasps[i].rotation * fr.relative_pose(i).rotation.transpose()))
        };
        sim.step().unwrap();
        let fr = sim.frictional().unwrap();
        let o1 = *fr.object();
        let imp = fr.impulses();
        assert_eq!(imp.len(), 8);
        // The free velocity, as the step takes it.
        let e0 = o0.omega.dot(&(inertia * o0.omega));
        let mut wg = o0.omega - k_inv * o0.omega.cross(&(inertia * o0.omega)) * H;
        let e1 = wg.dot(&(inertia * wg));
        if e1 > 0.0 {
            wg *= (e0 / e1).sqrt();
        }
        let (mut dv, mut dw) = (gravity * H, wg - o0.omega);
        for (c, p) in imp.iter().enumerate() {
            let (i, corner) = (c / 4, corners[c / 4][c % 4]);
            let mut t = p.friction;
            if p.state == ContactState::Slip {
                slipping += 1;
                for j in 0..2 {
                    if p.velocity[j].abs() > 1e-6 {
                        let coulomb = -MU * p.normal * p.velocity[j].signum();
                        coulomb_error = coulomb_error.max((p.friction[j] - coulomb).abs() / (MU * p.normal));
                        t[j] = coulomb;
                    }
                }
            }
            let f = tools0[i] * Vector3::new(t[0], t[1], p.normal);
            dv += f / mass;
            dw += k_inv * corner.cross(&(o0.pose.rotation.transpose() * f));
        }
        let per = [0, 1].map(|i| {
            // The predicted object point's velocity beyond the realised one, at the grasp
            // origin, in the tool's axes at the step's end.
            let tool1 = o1.pose.rotation * grasps[i].rotation * fr.relative_pose(i).rotation.transpose();
            let lever = grasps[i].translation;
            let d = (o0.velocity + dv - o1.velocity) + o1.pose.rotation * ((o0.omega + dw - o1.omega).cross(&lever));
            tool1.transpose() * d
        });
        excess.push(per);
    }
    sim.record_state().unwrap();
    let r = sim.record();
    // Onset: at row 1, one row after the welded plant's first negative margin, each grasp has a
    // contact that slips or opens.
    for i in 0..2 {
        let modes = row(r, first_negative + 1, i).3;
        assert!(modes.iter().any(|&m| m == CONTACT_SLIP || m == CONTACT_OPEN), "grasp {i}: modes {modes:?} at row 1");
    }
    assert!(slipping > 0);
    let v_rel = |k: usize, i: usize| Vector3::from_column_slice(&row(r, k, i).2[..3]);
    let mut worst_acc = 0.0_f64;
    let mut worst_dist = 0.0_f64;
    for i in 0..2 {
        let mut integral = Vector3::zeros();
        let (mut scale, mut error) = (0.0_f64, 0.0_f64);
        for k in 0..W {
            let observed = (v_rel(k + 1, i) - v_rel(k, i)) / H;
            let predicted = observed + excess[k][i] / H;
            scale = scale.max(observed.norm());
            error = error.max((predicted - observed).norm());
            integral += H * (v_rel(k + 1, i) + excess[k][i]);
        }
        worst_acc = worst_acc.max(error / scale);
        let recorded = r.grasp_slip_distance[2 * W + i];
        worst_dist = worst_dist.max((integral.norm() - recorded).abs() / recorded);
        println!("grasp {i}: slip after {W} steps {recorded:e} m, predicted {:e} m; largest relative acceleration {scale:e} m/s², predicted to {error:e}", integral.norm());
    }
    println!("Coulomb: friction against μ p_n at slipping corners {coulomb_error:e} (of μ p_n); relative acceleration {worst_acc:e} (relative); slip distance {worst_dist:e} (relative)");
    assert!(coulomb_error <= 1e-9, "{coulomb_error:e}");
    assert!(worst_acc <= 1e-9, "{worst_acc:e}");
    assert!(worst_dist <= 1e-3, "{worst_dist:e}");
}
