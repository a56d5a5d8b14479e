//! The robot descriptions shipped in `models/` load as documented.

use chaindyn::algorithms::*;
use chaindyn::{ArmOptions, Data, Model, ModelError};

fn path(name: &str) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models").join(name)
}

#[test]
fn panda_needs_its_fingers_locked() {
    let e = Model::from_urdf_file(path("panda.urdf"), &ArmOptions::new("panda_hand")).unwrap_err();
    assert_eq!(e, ModelError::UnlockedBranch { names: vec!["panda_finger_joint1".into(), "panda_finger_joint2".into()] });
    let opts = ArmOptions::new("panda_hand").lock("panda_finger_joint1", 0.02).lock("panda_finger_joint2", 0.02);
    let m = Model::from_urdf_file(path("panda.urdf"), &opts).unwrap();
    assert_eq!(m.dof(), 7);
    assert_eq!(m.joint_names()[0], "panda_joint1");
    assert_eq!(m.base_link(), "panda_link0");
    // The hand and both fingers ride on link 7; link0 is the fixed base and carries no mass.
    // Links 1–7, the hand and two fingers (models/panda.urdf).
    let moving: f64 = 4.970684 + 0.646926 + 3.228604 + 3.587895 + 1.225946 + 1.666555 + 0.735522 + 0.73 + 2.0 * 0.015;
    assert!((m.mass() - moving).abs() < 1e-12, "mass {}", m.mass());
    // The fingers' frames are kept for kinematics.
    assert!(m.frame_index("panda_leftfinger").is_some());
}

#[test]
fn ur5_loads_from_its_world_root() {
    let m = Model::from_urdf_file(path("ur5.urdf"), &ArmOptions::new("tool0")).unwrap();
    assert_eq!(m.dof(), 6);
    assert_eq!(m.base_link(), "world");
    let mut d = Data::new(&m);
    let q = [0.1, -1.2, 1.0, -0.5, 0.3, 0.2];
    let tau = rnea(&m, &mut d, &q, &[0.0; 6], &[0.1; 6]).clone();
    let qdd = forward_dynamics(&m, &mut d, &q, &[0.0; 6], tau.as_slice()).unwrap();
    assert!(qdd.iter().all(|x| (x - 0.1).abs() < 1e-10));
}
