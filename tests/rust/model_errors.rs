//! Every way an arm cannot be built is a typed error naming the offending element.

use chaindyn::{ArmOptions, Model, ModelError, SE3};

fn link(name: &str, inertial: &str) -> String {
    format!("<link name=\"{name}\">{inertial}</link>\n")
}
const GOOD: &str = "<inertial><mass value=\"1\"/><origin xyz=\"0 0 0.1\"/><inertia ixx=\"0.01\" ixy=\"0\" ixz=\"0\" iyy=\"0.01\" iyz=\"0\" izz=\"0.01\"/></inertial>";

fn joint(name: &str, kind: &str, parent: &str, child: &str) -> String {
    format!(
        "<joint name=\"{name}\" type=\"{kind}\"><parent link=\"{parent}\"/><child link=\"{child}\"/><origin xyz=\"0 0 0.2\" rpy=\"0 0 0\"/><axis xyz=\"0 1 0\"/><limit lower=\"-2\" upper=\"2\" effort=\"10\" velocity=\"2\"/></joint>\n"
    )
}

/// base — j1 — l1 — j2 — l2 — tool (fixed); a finger on l2 by `finger`; a head on base by `head`.
fn arm(l2_inertial: &str, j2_kind: &str) -> String {
    let mut s = String::from("<robot name=\"t\">\n");
    s += &link("base", "");
    s += &link("l1", GOOD);
    s += &link("l2", l2_inertial);
    s += &link("tool", "");
    s += &link("finger_link", GOOD);
    s += &link("head", GOOD);
    s += &joint("j1", "revolute", "base", "l1");
    s += &joint("j2", j2_kind, "l1", "l2");
    s += &joint("tool_joint", "fixed", "l2", "tool");
    s += &joint("finger", "prismatic", "l2", "finger_link");
    s += &joint("head_pan", "revolute", "base", "head");
    s += "</robot>";
    s
}

fn opts() -> ArmOptions {
    ArmOptions::new("tool").lock("finger", 0.01)
}

fn err(xml: &str, o: &ArmOptions) -> ModelError {
    Model::from_urdf_str(xml, o).expect_err("must fail")
}

#[test]
fn the_reference_arm_loads() {
    let m = Model::from_urdf_str(&arm(GOOD, "revolute"), &opts()).unwrap();
    assert_eq!(m.joint_names(), ["j1", "j2"]);
    // The head hangs from the base and is ignored; the locked finger is carried by l2.
    assert!(m.frame_index("head").is_none());
    assert!(m.frame_index("finger_link").is_some());
    assert!((m.mass() - 3.0).abs() < 1e-15);
}

#[test]
fn unknown_names() {
    let xml = arm(GOOD, "revolute");
    let e = err(&xml, &ArmOptions::new("nope").lock("finger", 0.0));
    assert_eq!(e, ModelError::UnknownLink { role: "tip", name: "nope".into() });
    assert!(e.to_string().contains("'nope'"));
    let e = err(&xml, &opts().base_link("nowhere"));
    assert_eq!(e, ModelError::UnknownLink { role: "base", name: "nowhere".into() });
    let e = err(&xml, &opts().lock("elbow", 0.0));
    assert_eq!(e, ModelError::UnknownJoint { name: "elbow".into() });
    assert!(e.to_string().contains("elbow"));
}

#[test]
fn unlocked_branch_on_a_moving_body_is_named() {
    let e = err(&arm(GOOD, "revolute"), &ArmOptions::new("tool"));
    assert_eq!(e, ModelError::UnlockedBranch { names: vec!["finger".into()] });
    assert!(e.to_string().contains("finger"));
}

#[test]
fn unsupported_joint_in_the_chain() {
    for kind in ["floating", "planar"] {
        let e = err(&arm(GOOD, kind), &opts());
        assert_eq!(e, ModelError::UnsupportedJoint { name: "j2".into(), kind: kind.into() });
        assert!(e.to_string().contains("j2") && e.to_string().contains(kind));
    }
}

#[test]
fn tip_not_below_base() {
    let e = err(&arm(GOOD, "revolute"), &opts().base_link("l2").tip_link_is("l1"));
    assert_eq!(e, ModelError::TipNotBelowBase { tip: "l1".into(), base: "l2".into() });
    let e = err(&arm(GOOD, "revolute"), &ArmOptions::new("head").base_link("l1"));
    assert!(matches!(e, ModelError::TipNotBelowBase { .. }));
}

trait Tip {
    fn tip_link_is(self, tip: &str) -> Self;
}
impl Tip for ArmOptions {
    fn tip_link_is(mut self, tip: &str) -> Self {
        self.tip_link = tip.into();
        self
    }
}

fn inertial(m: f64, ixx: f64, iyy: f64, izz: f64, ixy: f64) -> String {
    format!("<inertial><mass value=\"{m}\"/><inertia ixx=\"{ixx}\" ixy=\"{ixy}\" ixz=\"0\" iyy=\"{iyy}\" iyz=\"0\" izz=\"{izz}\"/></inertial>")
}

#[test]
fn non_physical_inertias_name_the_link() {
    let e = err(&arm(&inertial(-1.0, 0.1, 0.1, 0.1, 0.0), "revolute"), &opts());
    assert_eq!(e, ModelError::NegativeMass { link: "l2".into(), mass: -1.0 });
    let e = err(&arm(&inertial(1.0, 0.1, 0.1, 0.1, 0.5), "revolute"), &opts());
    assert!(matches!(&e, ModelError::InertiaNotPositive { link, .. } if link == "l2"), "{e}");
    let e = err(&arm(&inertial(1.0, 0.1, 0.1, 0.3, 0.0), "revolute"), &opts());
    assert!(matches!(&e, ModelError::TriangleInequality { link, .. } if link == "l2"), "{e}");
    assert!(e.to_string().contains("l2"));
    // A thin rod (one zero moment) is physical.
    Model::from_urdf_str(&arm(&inertial(1.0, 0.1, 0.1, 0.0, 0.0), "revolute"), &opts()).unwrap();
}

#[test]
fn massless_chain_is_singular() {
    let mut s = String::from("<robot name=\"t\">");
    s += &link("base", "");
    s += &link("a", "");
    s += &link("b", "");
    s += &joint("j1", "revolute", "base", "a");
    s += &joint("j2", "prismatic", "a", "b");
    s += "</robot>";
    let e = err(&s, &ArmOptions::new("b"));
    assert_eq!(e, ModelError::SingularMassMatrix { joint: "j1".into() });
    // Only the last body massless: the prismatic joint j2 moves nothing.
    let mut s = String::from("<robot name=\"t\">");
    s += &link("base", "");
    s += &link("a", GOOD);
    s += &link("b", "");
    s += &joint("j1", "revolute", "base", "a");
    s += &joint("j2", "prismatic", "a", "b");
    s += "</robot>";
    assert_eq!(err(&s, &ArmOptions::new("b")), ModelError::SingularMassMatrix { joint: "j2".into() });
}

#[test]
fn files_and_parsing() {
    let e = Model::from_urdf_file("/nonexistent/arm.urdf", &opts()).unwrap_err();
    assert!(matches!(&e, ModelError::Io { path, .. } if path == "/nonexistent/arm.urdf"));
    assert!(matches!(err("<robot name=\"x\"><link name=", &opts()), ModelError::Parse { .. }));
    let e = err(&arm(GOOD, "revolute").replace("<child link=\"l2\"/>", "<child link=\"ghost\"/>"), &opts());
    assert_eq!(e, ModelError::DanglingJoint { joint: "j2".into(), link: "ghost".into() });
    let e = err(&arm(GOOD, "revolute"), &ArmOptions::new("tool").lock("tool_joint", 0.0).lock("finger", 0.0));
    assert!(matches!(e, ModelError::NotLockable { .. }));
    let e = err(&arm(GOOD, "revolute"), &opts().lock("j1", f64::NAN));
    assert!(matches!(e, ModelError::NonFiniteLockedValue { .. }));
    let e = err(&arm(GOOD, "revolute").replace("<axis xyz=\"0 1 0\"/>", "<axis xyz=\"0 0 0\"/>"), &opts());
    assert!(matches!(e, ModelError::ZeroAxis { .. }));
    let e = err(&arm(GOOD, "revolute"), &ArmOptions::new("l1").base_link("l1"));
    assert!(matches!(e, ModelError::NoJoints { .. }));
    let e = err(&arm(GOOD, "revolute"), &opts().gravity(nalgebra::Vector3::new(0.0, f64::INFINITY, 0.0)));
    assert_eq!(e, ModelError::NonFiniteGravity);
}

#[test]
fn links_without_inertial_are_massless_and_a_tool_offset_moves_only_the_tool() {
    let xml = arm(GOOD, "revolute");
    let a = Model::from_urdf_str(&xml, &opts()).unwrap();
    let b = Model::from_urdf_str(&xml, &opts().tool_pose(SE3::from_xyz_rpy([0.0, 0.0, 0.1], [0.0, 0.0, 1.0]))).unwrap();
    assert_eq!(a.inertias(), b.inertias());
    assert_ne!(a.tool_placement(), b.tool_placement());
}
