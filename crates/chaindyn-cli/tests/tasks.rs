//! The core's public default task (`chaindyn::tasks::two_panda_lift`) is the task the CLI's
//! loader builds from the default scenario (`examples/lift.toml`): the same start
//! configuration, parts and states, bit for bit.

use chaindyn::sim::{Record, Simulation};
use chaindyn_cli::scenario::{load, DEFAULT_SCENARIO};
use std::path::Path;

fn bits(x: &[f64]) -> Vec<u64> {
    x.iter().map(|v| v.to_bits()).collect()
}

#[test]
fn the_public_lift_task_is_the_default_scenario() {
    let built = load(DEFAULT_SCENARIO, "<default scenario>", Path::new(".")).unwrap();
    let (mut sim, task) = chaindyn::tasks::two_panda_lift().unwrap();
    assert_eq!(bits(&task.q0), bits(&built.q0), "q0");
    assert_eq!(task.duration.to_bits(), built.duration.to_bits());
    assert_eq!(task.options, built.options);
    // Debug prints every number in its shortest round-trip form: equal texts are equal bits.
    assert_eq!(format!("{:?}", task.plant), format!("{:?}", built.plant), "plant");
    assert_eq!(format!("{:?}", task.controller), format!("{:?}", built.controller), "controller");
    let n = built.q0.len();
    let mut cli = Simulation::new(built.plant, built.controller, built.options, &built.q0, &vec![0.0; n]).unwrap();
    // 400 steps: through the start of the lift, where the reference and the squeeze act.
    sim.run(0.4).unwrap();
    cli.run(0.4).unwrap();
    let (a, b): (&Record, &Record) = (sim.record(), cli.record());
    assert_eq!(a.len(), b.len());
    assert!(a.len() > 30, "{} rows", a.len());
    for (name, x, y) in [("t", &a.t, &b.t), ("q", &a.q, &b.q), ("qd", &a.qd, &b.qd), ("tau", &a.tau, &b.tau), ("eps", &a.eps, &b.eps), ("object_pose", &a.object_pose, &b.object_pose), ("f", &a.f, &b.f)] {
        assert_eq!(bits(x), bits(y), "{name}");
    }
    // The box has started to rise and nothing moved the arms apart.
    assert!(a.object_pose[16 * (a.len() - 1) + 11] > a.object_pose[11]);
}

#[test]
fn the_public_task_is_a_fresh_start_each_time() {
    let (mut first, task) = chaindyn::tasks::two_panda_lift().unwrap();
    first.run(0.05).unwrap();
    let mut again = task.simulation().unwrap();
    again.run(0.05).unwrap();
    assert_eq!(bits(&first.record().q), bits(&again.record().q));
    assert_eq!(first.record().t.first(), Some(&0.0));
}
