//! Joint limits in both simulators: the per-row flags (position, velocity, torque clipping) at
//! exactly the rows where the state is beyond a limit, the "stop" policy, the refusal of an
//! initial state outside the limits, the K + 1 row convention of both records, and the
//! projection of a closed chain within the limits.

use crate::common;
use chaindyn::closed_chain::*;
use chaindyn::control::*;
use chaindyn::sim::contact::*;
use chaindyn::sim::limits::{LimitKind, LimitPolicy, POSITION, TORQUE, VELOCITY};
use chaindyn::sim::*;
use chaindyn::spatial::{Vec6, SE3};
use chaindyn::{ArmOptions, ClosedChainError, Model};
use common::task::*;
use chaindyn::contact::ContactKind;
use chaindyn::control::hybrid::{Circle, MotionFrame, Posture};
use common::*;
use nalgebra::DVector;
use rand::Rng;

/// The limits of the URDF's joints read straight from its text (not through the model
/// loader), by joint name: (lower, upper, velocity, effort).
fn urdf_limits(urdf: &str) -> std::collections::HashMap<String, (f64, f64, f64, f64)> {
    let attr = |tag: &str, name: &str| -> Option<f64> {
        let start = tag.find(&format!("{name}=\""))? + name.len() + 2;
        let end = start + tag[start..].find('"')?;
        tag[start..end].parse().ok()
    };
    let mut out = std::collections::HashMap::new();
    for chunk in urdf.split("<joint ").skip(1) {
        let body = &chunk[..chunk.find("</joint>").unwrap_or(chunk.len())];
        let name = body.split('"').nth(1).unwrap().to_string();
        if let Some(i) = body.find("<limit") {
            let tag = &body[i..i + body[i..].find("/>").unwrap()];
            out.insert(name, (attr(tag, "lower").unwrap(), attr(tag, "upper").unwrap(), attr(tag, "velocity").unwrap(), attr(tag, "effort").unwrap()));
        }
    }
    out
}

fn panda_urdf() -> String {
    std::fs::read_to_string(models_dir().join("panda.urdf")).unwrap()
}

/// The two Pandas holding the box, closed.
fn closed_pandas() -> (DualArmModel, Vec<f64>) {
    let (model, q0) = two_pandas_box(0.5);
    let mut data = DualArmData::new(&model);
    let mut q = q0;
    project_configuration(&model, &mut data, &mut q, 1e-13, 100).unwrap();
    (model, q)
}

/// A constant torque command.
struct Constant(DVector<f64>);

impl Controller for Constant {
    fn torque(&mut self, _: f64, _: &[f64], _: &[f64], _: Option<&[Vec6; 2]>) -> Result<&DVector<f64>, ClosedChainError> {
        Ok(&self.0)
    }
}

/// A controller that counts its calls and remembers the torques it returned.
struct Counting<C: Controller> {
    inner: C,
    calls: usize,
    returned: Vec<Vec<f64>>,
}

impl<C: Controller> Controller for Counting<C> {
    fn torque(&mut self, t: f64, q: &[f64], qd: &[f64], s: Option<&[Vec6; 2]>) -> Result<&DVector<f64>, ClosedChainError> {
        self.calls += 1;
        let tau = self.inner.torque(t, q, qd, s)?;
        self.returned.push(tau.as_slice().to_vec());
        Ok(tau)
    }
    fn c1(&self, t: f64) -> Option<f64> {
        self.inner.c1(t)
    }
    fn report(&self) -> (Vec6, Vec6) {
        self.inner.report()
    }
}

/// The joints of the closed chain in state order, with their URDF limits.
fn chain_limits(model: &DualArmModel) -> Vec<(String, (f64, f64, f64, f64))> {
    let table = urdf_limits(&panda_urdf());
    model.arms().iter().flat_map(|a| a.joint_names().iter()).map(|n| (n.clone(), table[n])).collect()
}

/// Every flag of a closed-chain record against the URDF's limits, row by row; `commanded`
/// is the torque the controller returned at every row.
fn check_flags(rec: &Record, limits: &[(String, (f64, f64, f64, f64))], commanded: &[f64]) {
    let n = rec.dof;
    for k in 0..rec.len() {
        let flags = rec.limits_row(k);
        for j in 0..n {
            let (q, qd) = (rec.q[k * n + j], rec.qd[k * n + j]);
            let (lower, upper, velocity, effort) = limits[j].1;
            assert_eq!(flags[j] & POSITION != 0, q < lower || q > upper, "row {k} joint {j}: q {q}");
            assert_eq!(flags[j] & VELOCITY != 0, qd.abs() > velocity, "row {k} joint {j}: qd {qd}");
            assert_eq!(flags[j] & TORQUE != 0, commanded[j].abs() > effort, "row {k} joint {j}");
        }
        assert_eq!(rec.saturated[k] as usize, flags.iter().filter(|&&f| f & TORQUE != 0).count());
    }
}

/// The first row at which some joint's `pred(q, qd, limits)` holds, from the record's own
/// numbers.
fn first_row(rec: &Record, limits: &[(String, (f64, f64, f64, f64))], pred: impl Fn(f64, f64, (f64, f64, f64, f64)) -> bool) -> Option<(usize, usize)> {
    let n = rec.dof;
    (0..rec.len()).find_map(|k| (0..n).find(|&j| pred(rec.q[k * n + j], rec.qd[k * n + j], limits[j].1)).map(|j| (k, j)))
}

/// The closed chain falling under gravity without torque (no damping) but for a constant
/// torque on joint 0 above its effort limit: velocities, then positions pass their limits.
fn falling(policy: LimitPolicy) -> (Simulation<Constant>, Vec<f64>) {
    let (model, q) = closed_pandas();
    let mut tau = DVector::zeros(14);
    tau[0] = 100.0; // above the 87 N m effort limit: clipped at every row
    let commanded = tau.as_slice().to_vec();
    let options = SimOptions { damping: Some(vec![0.0; 14]), limits: policy, ..SimOptions::default() };
    (Simulation::new(model, Constant(tau), options, &q, &vec![0.0; 14]).unwrap(), commanded)
}

#[test]
fn every_limit_kind_is_flagged_at_exactly_the_rows_beyond_it() {
    let (mut sim, commanded) = falling(LimitPolicy::Report);
    let limits = chain_limits(sim.plant());
    sim.run(0.6).unwrap();
    let rec = sim.record();
    assert_eq!(rec.len(), 601);
    check_flags(rec, &limits, &commanded);
    // The constructed case reaches each kind part-way through the run.
    let first_position = first_row(rec, &limits, |q, _, (lo, hi, _, _)| q < lo || q > hi).expect("a joint passes a position limit");
    let first_velocity = first_row(rec, &limits, |_, qd, (_, _, v, _)| qd.abs() > v).expect("a joint passes a velocity limit");
    for (k, j) in [first_position, first_velocity] {
        assert!(k > 0 && k < rec.len() - 1, "row {k} joint {j}");
    }
    // The first row flagged with each bit is the first row the record's numbers put beyond it.
    let first_flag = |bit: u8| (0..rec.len()).find_map(|k| rec.limits_row(k).iter().position(|f| f & bit != 0).map(|j| (k, j)));
    assert_eq!(first_flag(POSITION), Some(first_position));
    assert_eq!(first_flag(VELOCITY), Some(first_velocity));
    assert_eq!(first_flag(TORQUE), Some((0, 0)));
    // The counts are the column sums of the flags.
    let counts = rec.limit_counts();
    for j in 0..14 {
        assert_eq!(counts.torque[j], if j == 0 { rec.len() } else { 0 });
        assert_eq!(counts.position[j], (0..rec.len()).filter(|&k| rec.limits_row(k)[j] & POSITION != 0).count());
        assert_eq!(counts.get(LimitKind::Velocity, j), (0..rec.len()).filter(|&k| rec.limits_row(k)[j] & VELOCITY != 0).count());
    }
    assert!(counts.position.iter().sum::<usize>() > 0 && counts.velocity.iter().sum::<usize>() > 0);
}

/// A joint driven past its upper limit by a constant torque: flagged from the first row whose
/// q exceeds the limit, no earlier.
#[test]
fn a_joint_driven_past_its_upper_limit_is_flagged_from_the_first_row_beyond_it() {
    let (model, q) = closed_pandas();
    let limits = chain_limits(&model);
    // No gravity: only the torque moves the chain. Joint 3 (panda_joint4) has its upper limit
    // at -0.0698 rad; push it up on both arms.
    let arms = [model.arm(0).with_gravity(nalgebra::Vector3::zeros()).unwrap(), model.arm(1).with_gravity(nalgebra::Vector3::zeros()).unwrap()];
    let plant = DualArmModel::new(arms[0].clone(), arms[1].clone(), model.object().clone(), 0.5).unwrap();
    let mut tau = DVector::zeros(14);
    tau[3] = 20.0;
    tau[10] = 20.0;
    let commanded = tau.as_slice().to_vec();
    let options = SimOptions { damping: Some(vec![0.0; 14]), ..SimOptions::default() };
    let mut sim = Simulation::new(plant, Constant(tau), options, &q, &vec![0.0; 14]).unwrap();
    sim.run(1.0).unwrap();
    let rec = sim.record();
    check_flags(rec, &limits, &commanded);
    let upper = limits[3].1 .1;
    let first = (0..rec.len()).find(|&k| rec.q[k * 14 + 3] > upper).expect("joint 4 of arm 1 passes its upper limit");
    assert!(first > 1, "starts within the limits, {first}");
    assert_eq!(rec.limits_row(first - 1)[3] & POSITION, 0);
    assert_ne!(rec.limits_row(first)[3] & POSITION, 0);
    assert!(rec.q[(first - 1) * 14 + 3] <= upper && rec.q[first * 14 + 3] > upper);
}

#[test]
fn stop_ends_the_run_at_the_first_flagged_row_and_keeps_it() {
    // Torque clipping stops at row 0.
    let (mut sim, _) = falling(LimitPolicy::Stop);
    match sim.run(0.6) {
        Err(SimError::Limit { time, step, violation }) => {
            assert_eq!((time, step), (0.0, 0));
            assert_eq!((violation.arm, violation.index, violation.kind), (1, 0, LimitKind::Torque));
            assert_eq!((violation.value, violation.limit), (100.0, 87.0));
            assert_eq!(violation.joint, "panda_joint1");
            let text = SimError::Limit { time, step, violation: violation.clone() }.to_string();
            for part in ["arm 1", "panda_joint1", "100", "87", "t = 0.0000 s", "step 0"] {
                assert!(text.contains(part), "{part}: {text}");
            }
        }
        other => panic!("{other:?}"),
    }
    assert_eq!(sim.record().len(), 1);
    // Without the clipped joint, the first violation is a velocity.
    let (model, q) = closed_pandas();
    let limits = chain_limits(&model);
    let options = SimOptions { damping: Some(vec![0.0; 14]), ..SimOptions::default() };
    let mut report = Simulation::new(model.clone(), ZeroTorque::new(14), options.clone(), &q, &vec![0.0; 14]).unwrap();
    report.run(0.6).unwrap();
    let full = report.record();
    let first = (0..full.len()).find(|&k| full.limits_row(k).iter().any(|&f| f != 0)).unwrap();
    assert!(first > 10);
    let mut stop = Simulation::new(model, ZeroTorque::new(14), SimOptions { limits: LimitPolicy::Stop, ..options }, &q, &vec![0.0; 14]).unwrap();
    let err = stop.run(0.6).unwrap_err();
    let rec = stop.record();
    assert_eq!(rec.len(), first + 1);
    let n = 14;
    for (name, a, b, w) in [("q", &rec.q, &full.q, n), ("qd", &rec.qd, &full.qd, n), ("tau", &rec.tau, &full.tau, n), ("eps", &rec.eps, &full.eps, 6), ("energy", &rec.energy, &full.energy, 1)] {
        assert_eq!(&a[..], &b[..(first + 1) * w], "{name}");
    }
    assert_eq!(&rec.limits[..], &full.limits[..(first + 1) * n]);
    let SimError::Limit { time, step, violation } = err else { panic!("{err:?}") };
    assert_eq!((step, time), (first, full.t[first]));
    let j = violation.index;
    assert_eq!(j, full.limits_row(first).iter().position(|&f| f != 0).unwrap());
    let (lower, upper, velocity, _) = limits[j].1;
    match violation.kind {
        LimitKind::Position => {
            assert_eq!(violation.value, full.q[first * n + j]);
            assert_eq!(violation.limit, if violation.value < lower { lower } else { upper });
        }
        LimitKind::Velocity => assert_eq!((violation.value, violation.limit), (full.qd[first * n + j], velocity)),
        LimitKind::Torque => panic!("no torque is clipped"),
    }
    assert_eq!(violation.joint, limits[j].0);
    assert_eq!(violation.arm, if j < 7 { 1 } else { 2 });
}

#[test]
fn a_run_of_k_steps_has_k_plus_one_rows_and_each_state_is_evaluated_once() {
    let (model, q) = closed_pandas();
    let ctrl = || Counting { inner: DecoupledController::new(model.clone(), MotionReduction::Object, &q).unwrap(), calls: 0, returned: Vec::new() };
    let mut whole = Simulation::new(model.clone(), ctrl(), SimOptions::default(), &q, &vec![0.0; 14]).unwrap();
    whole.run(0.04).unwrap();
    assert_eq!(whole.record().len(), 41);
    assert_eq!(whole.controller.calls, 41);
    assert!((whole.record().t[40] - 0.04).abs() < 1e-15);
    // In pieces: the same rows, bit for bit, and the same calls (the final state of a piece
    // is evaluated once, recorded, and its torque applied by the next step).
    let mut pieces = Simulation::new(model.clone(), ctrl(), SimOptions::default(), &q, &vec![0.0; 14]).unwrap();
    pieces.run(0.02).unwrap();
    assert_eq!(pieces.record().len(), 21);
    assert_eq!(pieces.controller.calls, 21);
    let last = pieces.record().tau[20 * 14..21 * 14].to_vec();
    pieces.run(0.01).unwrap();
    pieces.run(0.01).unwrap();
    assert_eq!(pieces.controller.calls, 41);
    assert_eq!(pieces.record(), whole.record());
    assert_eq!(pieces.controller.returned, whole.controller.returned);
    // The torque of the row at 0.02 s is the one the step from there applied.
    assert_eq!(&whole.record().tau[20 * 14..21 * 14], &last[..]);
    // Driving step() by hand: record_state() adds the final row, once.
    let mut hand = Simulation::new(model.clone(), ctrl(), SimOptions::default(), &q, &vec![0.0; 14]).unwrap();
    for _ in 0..40 {
        hand.step().unwrap();
    }
    assert_eq!(hand.record().len(), 40);
    hand.record_state().unwrap();
    hand.record_state().unwrap();
    assert_eq!(hand.record(), whole.record());
    assert_eq!(hand.controller.calls, 41);
    // record_every = 3: the states after 0, 3, 6, 9 steps; the final state when on that grid.
    for (duration, rows) in [(0.009, 4), (0.010, 4), (0.012, 5)] {
        let opts = SimOptions { record_every: 3, ..SimOptions::default() };
        let mut sim = Simulation::new(model.clone(), ctrl(), opts, &q, &vec![0.0; 14]).unwrap();
        sim.run(duration).unwrap();
        let rec = sim.record();
        assert_eq!(rec.len(), rows, "{duration}");
        for k in 0..rows {
            assert_eq!(rec.t[k], whole.record().t[3 * k], "{duration} row {k}");
            assert_eq!(rec.q[k * 14..(k + 1) * 14], whole.record().q[3 * k * 14..(3 * k + 1) * 14]);
        }
    }
}

#[test]
fn the_contact_record_has_k_plus_one_rows_too() {
    let mut sim = simulation(1.0, 1.0, ContactKind::Point, 1e-3, false);
    sim.run(0.02).unwrap();
    assert_eq!(sim.record().len(), 21);
    sim.run(0.01).unwrap();
    assert_eq!(sim.record().len(), 31);
    assert_eq!(sim.record().limits.len(), 31 * 7);
}

#[test]
fn an_initial_state_outside_the_limits_is_refused_naming_arm_joint_value_and_limit() {
    let (model, q) = closed_pandas();
    let n = 14;
    // Position: arm 2's fourth joint above its upper limit (-0.0698 rad).
    let mut bad = q.clone();
    bad[10] = 0.1;
    let err = Simulation::new(model.clone(), ZeroTorque::new(n), SimOptions::default(), &bad, &vec![0.0; n]).err().unwrap();
    let SimError::OutsideLimits { projected: false, ref violation } = err else { panic!("{err:?}") };
    assert_eq!((violation.arm, violation.joint.as_str(), violation.index, violation.kind), (2, "panda_joint4", 10, LimitKind::Position));
    assert_eq!((violation.value, violation.limit), (0.1, -0.0698));
    let text = err.to_string();
    for part in ["initial state", "arm 2", "panda_link0 → panda_hand", "panda_joint4", "0.1", "-0.0698", "upper limit"] {
        assert!(text.contains(part), "{part}: {text}");
    }
    // Velocity: arm 1's first joint beyond 2.175 rad/s.
    let mut qd = vec![0.0; n];
    qd[0] = -2.5;
    let err = Simulation::new(model.clone(), ZeroTorque::new(n), SimOptions::default(), &q, &qd).err().unwrap();
    let SimError::OutsideLimits { projected: false, violation } = err else { panic!("{err:?}") };
    assert_eq!((violation.arm, violation.joint.as_str(), violation.kind, violation.value, violation.limit), (1, "panda_joint1", LimitKind::Velocity, -2.5, 2.175));
    // A UR5 at -7.85 rad, beyond its ±2π limit.
    let (ur, q_ur) = dual("ur5", 0.5);
    let mut bad = q_ur.clone();
    bad[8] = -7.85;
    let err = Simulation::new(ur, ZeroTorque::new(13), SimOptions::default(), &bad, &vec![0.0; 13]).err().unwrap();
    let text = err.to_string();
    for part in ["arm 2", "shoulder_lift_joint", "-7.85", "lower limit", "-6.28318530718"] {
        assert!(text.contains(part), "{part}: {text}");
    }
}

#[test]
fn the_contact_simulation_refuses_an_initial_state_outside_the_limits() {
    let robot = panda(SE3::identity());
    let traj = circle();
    let start = traj.sample(0.0);
    let q0 = ik(&robot, &start.pose, &SEED);
    let (env, contact, controller) = task_plant(MotionFrame::World, false, 1.0, 1.0, ContactKind::Point, &start.pose.translation);
    let (nqe, nve) = env.state_len();
    let mut bad = q0.clone();
    bad[5] = -0.5; // panda_joint6: lower limit -0.0175
    let new = |q: &[f64], qd: &[f64]| ContactSimulation::new(robot.clone(), env.clone(), contact.clone(), controller.clone(), ContactSimOptions::default(), q, qd, &vec![0.0; nqe], &vec![0.0; nve]);
    let err = new(&bad, &[0.0; 7]).err().unwrap();
    let text = err.to_string();
    let ContactSimError::OutsideLimits { projected: false, violation } = err else { panic!("{err:?}") };
    assert_eq!((violation.arm, violation.joint.as_str(), violation.value, violation.limit), (0, "panda_joint6", -0.5, -0.0175));
    for part in ["robot 'panda_link0 → panda_hand'", "panda_joint6", "-0.5", "-0.0175"] {
        assert!(text.contains(part), "{part}: {text}");
    }
    let mut qd = vec![0.0; 7];
    qd[6] = 3.0;
    assert!(matches!(new(&q0, &qd), Err(ContactSimError::OutsideLimits { violation, .. }) if violation.kind == LimitKind::Velocity && violation.limit == 2.61));
    // set_arm_state refuses it too, and leaves the state as it was.
    let mut sim = new(&q0, &[0.0; 7]).unwrap();
    let before = sim.state().clone();
    assert!(matches!(sim.set_arm_state(&bad, &[0.0; 7]), Err(ContactSimError::OutsideLimits { .. })));
    assert_eq!(sim.state(), &before);
}

/// A Panda whose velocity limits are `scale` times the shipped ones.
fn slow_panda(scale: f64) -> Model {
    let text = panda_urdf().replace("velocity=\"2.175\"", &format!("velocity=\"{}\"", 2.175 * scale)).replace("velocity=\"2.61\"", &format!("velocity=\"{}\"", 2.61 * scale));
    let opts = ArmOptions::new("panda_hand").lock("panda_finger_joint1", 0.02).lock("panda_finger_joint2", 0.02).tool_pose(SE3::from_xyz_rpy([0.0, 0.0, 0.1], [0.0, 0.0, 0.0]));
    Model::from_urdf_str(&text, &opts).unwrap()
}

fn slow_contact(policy: LimitPolicy) -> (ContactSimulation<Circle>, Model) {
    let robot = slow_panda(0.02);
    let traj = circle();
    let start = traj.sample(0.0);
    let q0 = ik(&robot, &start.pose, &SEED);
    let (env, contact, controller) = task_plant(MotionFrame::World, false, 1.0, 1.0, ContactKind::Point, &start.pose.translation);
    let (nqe, nve) = env.state_len();
    let options = ContactSimOptions { posture: Some(Posture { q_rest: q0.clone(), kp: 20.0, kd: 5.0 }), limits: policy, ..Default::default() };
    (ContactSimulation::new(robot.clone(), env, contact, controller, options, &q0, &[0.0; 7], &vec![0.0; nqe], &vec![0.0; nve]).unwrap(), robot)
}

#[test]
fn contact_rows_are_flagged_where_a_joint_is_beyond_its_limits_and_stop_keeps_that_row() {
    let (mut sim, robot) = slow_contact(LimitPolicy::Report);
    sim.run(0.3).unwrap();
    let rec = sim.record();
    let table = urdf_limits(&panda_urdf());
    let n = 7;
    let mut first = None;
    for k in 0..rec.len() {
        let (q, qd, flags) = (rec.q(k), &rec.qd[k * n..(k + 1) * n], rec.limits_row(k));
        for j in 0..n {
            let (lower, upper, velocity, _) = table[&robot.joint_names()[j]];
            let velocity = velocity * 0.02;
            assert_eq!(flags[j] & POSITION != 0, q[j] < lower || q[j] > upper, "row {k} joint {j}");
            assert!((flags[j] & VELOCITY != 0) == (qd[j].abs() > velocity) || (qd[j].abs() - velocity).abs() < 1e-15, "row {k} joint {j}");
            assert_eq!(flags[j] & TORQUE, 0);
            if flags[j] != 0 && first.is_none() {
                first = Some((k, j));
            }
        }
    }
    let (first, joint) = first.expect("the circle drives a joint beyond its lowered velocity limit");
    assert!(first > 0 && first < rec.len() - 1);
    assert_eq!(rec.limit_counts().torque, vec![0; n]);
    let (mut stop, _) = slow_contact(LimitPolicy::Stop);
    let err = stop.run(0.3).unwrap_err();
    let ContactSimError::Limit { time, step, violation } = err else { panic!("{err:?}") };
    assert_eq!((step, time), (first, rec.t[first]));
    assert_eq!((violation.index, violation.arm, violation.kind), (joint, 0, LimitKind::Velocity));
    assert_eq!(violation.value, rec.qd[first * n + joint]);
    let kept = stop.record();
    assert_eq!(kept.len(), first + 1);
    assert_eq!(&kept.q[..], &rec.q[..(first + 1) * n]);
    assert_eq!(&kept.limits[..], &rec.limits[..(first + 1) * n]);
}

#[test]
fn project_within_limits_closes_two_pandas_from_states_outside_the_limits() {
    let (model, q0) = closed_pandas();
    let mut data = DualArmData::new(&model);
    let mut ws = GraspWorkspace::new(&model);
    // The plain projection of q = 3 everywhere leaves joints outside their limits.
    let mut plain = vec![3.0; 14];
    project_configuration(&model, &mut data, &mut plain, 1e-12, 50).unwrap();
    assert!(!model.joints_outside_limits(&plain).is_empty());
    let mut q = vec![3.0; 14];
    model.project_within_limits(&mut data, &mut ws, &mut q, 1e-12, 50).unwrap();
    assert!(closure_error(&model, &mut data, &q).norm() <= 1e-10);
    assert!(model.joints_outside_limits(&q).is_empty(), "{:?}", model.joints_outside_limits(&q));
    // joints_outside_limits reports every joint outside, with its limits.
    let outside = model.joints_outside_limits(&vec![3.0; 14]);
    let table = chain_limits(&model);
    let expect: Vec<usize> = (0..14).filter(|&j| 3.0 < table[j].1 .0 || 3.0 > table[j].1 .1).collect();
    assert_eq!(outside.iter().map(|o| o.index).collect::<Vec<_>>(), expect);
    for o in &outside {
        assert_eq!((o.arm, o.joint.as_str(), o.value, o.lower, o.upper), (if o.index < 7 { 1 } else { 2 }, table[o.index].0.as_str(), 3.0, table[o.index].1 .0, table[o.index].1 .1));
    }
    // Random states, some joints pushed beyond their limits (fixed seed).
    let mut r = rng(14);
    let mut outside_before = 0;
    for _ in 0..20 {
        let mut q: Vec<f64> = q0.iter().map(|x| x + r.random_range(-0.4..0.4)).collect();
        for _ in 0..2 {
            let j = r.random_range(0..14);
            let (lower, upper) = (table[j].1 .0, table[j].1 .1);
            q[j] = if r.random_bool(0.5) { upper + r.random_range(0.05..0.5) } else { lower - r.random_range(0.05..0.5) };
        }
        outside_before += usize::from(!model.joints_outside_limits(&q).is_empty());
        model.project_within_limits(&mut data, &mut ws, &mut q, 1e-12, 50).unwrap();
        assert!(closure_error(&model, &mut data, &q).norm() <= 1e-10);
        assert!(model.joints_outside_limits(&q).is_empty());
    }
    assert_eq!(outside_before, 20);
    // A state that is already closed within the limits is the plain projection's result.
    let mut a = q0.clone();
    let mut b = q0.clone();
    assert_eq!(model.project_within_limits(&mut data, &mut ws, &mut a, 1e-12, 50).unwrap(), 1);
    project_configuration(&model, &mut data, &mut b, 1e-12, 50).unwrap();
    assert_eq!(a, b);
}

#[test]
fn project_within_limits_names_the_joint_when_it_cannot() {
    // Arm 2 far from arm 1 (bases 3 m apart): no closure at all, within the limits or not.
    let (model, q0) = closed_pandas();
    let far = model.arm(1).with_base_pose(SE3::from_xyz_rpy([0.0, 3.0, 0.0], [0.0, 0.0, -std::f64::consts::FRAC_PI_2])).unwrap();
    let apart = DualArmModel::new(model.arm(0).clone(), far, model.object().clone(), 0.5).unwrap();
    let mut data = DualArmData::new(&apart);
    let mut ws = GraspWorkspace::new(&apart);
    let mut q = q0.clone();
    q[3] = 0.5; // outside panda_joint4's limits
    let err = apart.project_within_limits(&mut data, &mut ws, &mut q, 1e-12, 30).unwrap_err();
    let text = err.to_string();
    let ClosedChainError::NoClosureWithinLimits { position_error, .. } = err else { panic!("{err:?}") };
    assert!(position_error > 0.5, "{text}");
    for part in ["within the joint limits", "arm 1", "panda_joint4", "0.5", " m, "] {
        assert!(text.contains(part), "{part}: {text}");
    }
}
