//! Every way an arm cannot be built is a typed error naming the offending element.

use chaindyn::{ArmOptions, Model, ModelError, SE3};
use chaindyn::error::{FileKind, ReadFailure};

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
    let e = err(&arm(GOOD, "revolute"), &opts().lock("j1", 0.1).lock("j1", 0.2));
    assert_eq!(e, ModelError::LockedTwice { name: "j1".into(), first: 0.1, second: 0.2 });
    assert_eq!(e.to_string(), "joint 'j1' is locked twice, at 0.1 and at 0.2");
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

// ---- Totality: every reproducer of a crash, hang or silent nonsense is a typed error. ----

/// Run `f` on a thread with a small stack (256 KiB), so that any recursion whose depth grows
/// with the input shows up as a crash here rather than only on huge inputs.
fn on_small_stack<T: Send + 'static>(f: impl FnOnce() -> T + Send + 'static) -> T {
    std::thread::Builder::new().stack_size(256 << 10).spawn(f).unwrap().join().unwrap()
}

/// base — j1 (revolute) — l1, plus `extra` inserted before `</robot>`.
fn one_joint(extra: &str) -> String {
    let mut s = String::from("<robot name=\"t\">\n");
    s += &link("base", "");
    s += &link("l1", GOOD);
    s += &joint("j1", "revolute", "base", "l1");
    s += extra;
    s += "</robot>";
    s
}

#[test]
fn a_cycle_on_the_path_is_named_not_looped() {
    // A fixed joint from b to b: b has a parent (itself) and is its own ancestor.
    let mut s = one_joint(&link("b", GOOD));
    s = s.replace("</robot>", &(joint("loop", "fixed", "b", "b") + "</robot>"));
    let e = on_small_stack(move || Model::from_urdf_str(&s, &ArmOptions::new("b")).unwrap_err());
    assert_eq!(e, ModelError::Cycle { link: "b".into(), path: vec!["b".into(), "b".into()] });
    assert_eq!(e.to_string(), "link 'b' is its own ancestor: b → b (the links of a URDF must form a tree)");
    // A longer cycle a → c → d → a, tip on it.
    let extra = link("a", GOOD) + &link("c", GOOD) + &link("d", GOOD) + &joint("ja", "fixed", "a", "c") + &joint("jc", "revolute", "c", "d") + &joint("jd", "fixed", "d", "a");
    let s = one_joint(&extra);
    let e = on_small_stack(move || Model::from_urdf_str(&s, &ArmOptions::new("d")).unwrap_err());
    match &e {
        ModelError::Cycle { path, .. } => {
            assert_eq!(path.len(), 4, "{e}");
            assert_eq!(path.first(), path.last());
        }
        other => panic!("expected a cycle, got {other}"),
    }
}

#[test]
fn a_cycle_off_the_chain_and_a_link_with_two_parents() {
    // A cycle hanging off l1 through a fixed joint: x → y → x, and l1 → x makes x two-parented.
    let extra = link("x", GOOD) + &link("y", GOOD) + &joint("to_x", "fixed", "l1", "x") + &joint("xy", "fixed", "x", "y") + &joint("yx", "fixed", "y", "x");
    let s = one_joint(&extra);
    let e = on_small_stack(move || Model::from_urdf_str(&s, &ArmOptions::new("l1")).unwrap_err());
    assert_eq!(e, ModelError::SeveralParents { link: "x".into(), joints: vec!["to_x".into(), "yx".into()] });
    assert!(e.to_string().contains("'x'") && e.to_string().contains("to_x, yx"));
    // A detached cycle (no joint from the arm) is refused as well: the links must form a tree.
    let extra = link("x", GOOD) + &link("y", GOOD) + &joint("xy", "fixed", "x", "y") + &joint("yx", "fixed", "y", "x");
    let e = err(&one_joint(&extra), &ArmOptions::new("l1"));
    assert!(matches!(&e, ModelError::Cycle { link, .. } if link == "x" || link == "y"), "{e}");
}

/// A fixed side branch of `n` links hanging from l1, each the child of the previous.
fn long_branch(n: usize) -> String {
    let mut extra = String::with_capacity(n * 120);
    let mut parent = "l1".to_string();
    for k in 0..n {
        let name = format!("s{k}");
        extra += &format!("<link name=\"{name}\"/>\n<joint name=\"f{k}\" type=\"fixed\"><parent link=\"{parent}\"/><child link=\"{name}\"/><origin xyz=\"0 0 0.001\"/></joint>\n");
        parent = name;
    }
    one_joint(&extra)
}

#[test]
fn a_side_branch_of_100k_links_loads_on_a_small_stack() {
    let s = long_branch(100_000);
    let m = on_small_stack(move || Model::from_urdf_str(&s, &ArmOptions::new("l1")).unwrap());
    assert_eq!(m.dof(), 1);
    assert_eq!(m.frames().len(), 2 + 100_000);
    let last = m.frame_index("s99999").unwrap();
    assert!((m.frames()[last].placement.translation.z - 100.0).abs() < 1e-9);
}

#[test]
fn deep_xml_nesting_is_refused_before_parsing() {
    let deep = format!("<robot name=\"r\">{}{}</robot>", "<a>".repeat(15_000), "</a>".repeat(15_000));
    let e = on_small_stack(move || Model::from_urdf_str(&deep, &opts()).unwrap_err());
    assert_eq!(e, ModelError::TooDeep { limit: chaindyn::model::MAX_URDF_DEPTH, line: 1 });
    // At the limit the parser runs (and finds no arm), on the small stack too.
    let d = chaindyn::model::MAX_URDF_DEPTH;
    let ok = one_joint(&format!("<gazebo>{}{}</gazebo>", "<a>".repeat(d - 2), "</a>".repeat(d - 2)));
    let m = on_small_stack(move || Model::from_urdf_str(&ok, &ArmOptions::new("l1")));
    assert!(m.is_ok(), "{m:?}");
    let deeper = one_joint(&format!("<gazebo>{}{}</gazebo>", "<a>".repeat(d - 1), "</a>".repeat(d - 1)));
    assert!(matches!(err(&deeper, &ArmOptions::new("l1")), ModelError::TooDeep { .. }));
}

#[test]
fn text_larger_than_the_limit_is_refused() {
    let big = one_joint(&" ".repeat(chaindyn::model::MAX_URDF_BYTES as usize));
    let e = err(&big, &ArmOptions::new("l1"));
    assert!(matches!(e, ModelError::TooLarge { limit, .. } if limit == chaindyn::model::MAX_URDF_BYTES));
}

fn bad_number(e: &ModelError) -> (&str, &str, f64, String) {
    match e {
        ModelError::BadNumber { element, what, value, rule } => (element, what, *value, rule.to_string()),
        other => panic!("expected a bad number, got {other:?}: {other}"),
    }
}

#[test]
fn absurd_masses_and_inertias_are_refused() {
    let e = err(&arm(&inertial(1e308, 0.1, 0.1, 0.1, 0.0), "revolute"), &opts());
    assert_eq!(bad_number(&e), ("link 'l2'", "mass", 1e308, "exceeds 1e12 in magnitude".to_string()));
    assert!(matches!(e, ModelError::BadNumber { rule: chaindyn::error::NumberRule::TooLarge { limit }, .. } if limit == 1e12), "{e}");
    let e = err(&arm(&inertial(1e-320, 0.1, 0.1, 0.1, 0.0), "revolute"), &opts());
    assert!(bad_number(&e).3.contains("below 1e-12 kg"), "{e}");
    // Six entries of 1e308 (the validity tolerance used to overflow to inf).
    let six = "<inertial><mass value=\"1\"/><inertia ixx=\"1e308\" ixy=\"1e308\" ixz=\"1e308\" iyy=\"1e308\" iyz=\"1e308\" izz=\"1e308\"/></inertial>";
    let e = err(&arm(six, "revolute"), &opts());
    assert_eq!(bad_number(&e).0, "link 'l2'");
    assert_eq!(bad_number(&e).1, "inertia ixx");
    let e = err(&arm(&inertial(f64::NAN, 0.1, 0.1, 0.1, 0.0), "revolute"), &opts());
    assert_eq!(bad_number(&e).3, "is not finite");
    // Zero mass stays a massless link; the bounds themselves are accepted.
    Model::from_urdf_str(&arm(&inertial(0.0, 0.0, 0.0, 0.0, 0.0), "revolute"), &opts()).unwrap();
    Model::from_urdf_str(&arm(&inertial(1e12, 1e12, 1e12, 1e12, 0.0), "revolute"), &opts()).unwrap();
}

#[test]
fn damping_friction_and_limits() {
    let with = |dyn_: &str| arm(GOOD, "revolute").replace("<axis xyz=\"0 1 0\"/>", &format!("<axis xyz=\"0 1 0\"/>{dyn_}"));
    for (attr, value) in [("damping", "nan"), ("damping", "-5"), ("friction", "inf"), ("friction", "-1e-3")] {
        let e = err(&with(&format!("<dynamics {attr}=\"{value}\"/>")), &opts());
        let (element, what, _, rule) = bad_number(&e);
        assert_eq!(what, format!("dynamics {attr}"), "{e}");
        assert!(element.starts_with("joint '"), "{e}");
        assert!(rule == "is not finite" || rule == "is negative", "{e}");
    }
    let m = Model::from_urdf_str(&with("<dynamics damping=\"0.5\" friction=\"0.1\"/>"), &opts()).unwrap();
    assert_eq!((m.joints()[0].damping, m.joints()[0].friction), (0.5, 0.1));
    let e = err(&arm(GOOD, "revolute").replace("lower=\"-2\"", "lower=\"nan\""), &opts());
    assert_eq!(bad_number(&e).1, "limit lower");
    let e = err(&arm(GOOD, "revolute").replace("velocity=\"2\"", "velocity=\"-2\""), &opts());
    assert_eq!(bad_number(&e).1, "limit velocity");
    let e = err(&arm(GOOD, "revolute").replace("lower=\"-2\" upper=\"2\"", "lower=\"2\" upper=\"-2\""), &opts());
    assert_eq!(e, ModelError::LimitsReversed { name: "j1".into(), lower: 2.0, upper: -2.0 });
}

#[test]
fn duplicate_names_and_two_root_elements() {
    let dup = arm(GOOD, "revolute").replace("name=\"j2\"", "name=\"j1\"");
    assert_eq!(err(&dup, &opts()), ModelError::DuplicateJoint { name: "j1".into() });
    let dup = arm(GOOD, "revolute").replace("<link name=\"tool\">", "<link name=\"l1\">");
    assert_eq!(err(&dup, &opts()), ModelError::DuplicateLink { name: "l1".into() });
    let two = arm(GOOD, "revolute") + "\n<robot name=\"other\"><link name=\"x\"/></robot>";
    let e = err(&two, &opts());
    assert!(matches!(&e, ModelError::Parse { message } if message.contains("second root element <robot") && message.contains("line ")), "{e}");
}

#[test]
fn quaternions_are_checked_not_made_the_identity() {
    let v11 = |q: &str| {
        arm(GOOD, "revolute")
            .replace("<robot name=\"t\">", "<robot name=\"t\" version=\"1.1\">")
            .replacen("<origin xyz=\"0 0 0.2\" rpy=\"0 0 0\"/>", &format!("<origin xyz=\"0 0 0.2\" quat_xyzw=\"{q}\"/>"), 1)
    };
    Model::from_urdf_str(&v11("0 0 0 1"), &opts()).unwrap();
    for q in ["nan 0 0 1", "0 0 0 0", "1e200 0 0 1", "0 0 inf 1", "0 0 1"] {
        let e = err(&v11(q), &opts());
        match &e {
            ModelError::BadVector { element, what, .. } => {
                assert_eq!((element.as_str(), what.as_str()), ("joint 'j1'", "origin quat_xyzw"), "{e}");
            }
            other => panic!("{q}: expected a bad quaternion, got {other}"),
        }
    }
    // A vector token that is not a number is not skipped.
    let e = err(&arm(GOOD, "revolute").replacen("xyz=\"0 0 0.2\"", "xyz=\"0 x 0 0.2\"", 1), &opts());
    assert!(matches!(e, ModelError::BadVector { .. }), "{e}");
}

#[test]
fn non_finite_origins_are_not_massless_chains() {
    // A fixed joint's origin (it used to surface as a singular mass matrix).
    let fixed_origin = |v: &str| {
        let s = arm(GOOD, "revolute");
        let at = s.find("<joint name=\"tool_joint\"").unwrap();
        let (head, tail) = s.split_at(at);
        format!("{head}{}", tail.replacen("xyz=\"0 0 0.2\"", &format!("xyz=\"0 {v} 0.2\""), 1))
    };
    for v in ["nan", "inf", "1e200"] {
        let e = err(&fixed_origin(v), &opts());
        let (element, what, _, rule) = bad_number(&e);
        assert_eq!((element, what), ("joint 'tool_joint'", "origin xyz[1]"), "{e}");
        assert!(!e.to_string().contains("massless"));
        assert!(rule == "is not finite" || rule.contains("exceeds"), "{e}");
    }
    // The same values in the options.
    let e = err(&arm(GOOD, "revolute"), &opts().base_pose(SE3::from_xyz_rpy([f64::NAN, 0.0, 0.0], [0.0; 3])));
    assert!(matches!(e, ModelError::BadPose { what: "base_pose", .. }), "{e}");
    let e = err(&arm(GOOD, "revolute"), &opts().base_pose(SE3::from_xyz_rpy([1e200, 0.0, 0.0], [0.0; 3])));
    assert_eq!(bad_number(&e).0, "ArmOptions base_pose");
    let e = err(&arm(GOOD, "revolute"), &opts().tool_pose(SE3::from_xyz_rpy([0.0; 3], [f64::INFINITY, 0.0, 0.0])));
    assert!(matches!(e, ModelError::BadPose { what: "tool_pose", .. }), "{e}");
    let e = err(&arm(GOOD, "revolute"), &opts().lock("j1", 1e200));
    assert_eq!(bad_number(&e).0, "locked joint 'j1'");
    let e = err(&arm(GOOD, "revolute").replace("<axis xyz=\"0 1 0\"/>", "<axis xyz=\"0 1e200 0\"/>"), &opts());
    assert_eq!(bad_number(&e).1, "axis[1]");
}

#[test]
fn special_files_are_refused_by_name() {
    let e = Model::from_urdf_file("/", &opts()).unwrap_err();
    assert!(matches!(&e, ModelError::Io { path, reason: ReadFailure::NotRegular { kind: FileKind::Directory } } if path == "/"), "{e}");
    assert!(e.to_string().contains("directory"), "{e}");
    #[cfg(unix)]
    {
        let e = Model::from_urdf_file("/dev/zero", &opts()).unwrap_err();
        assert!(matches!(&e, ModelError::Io { reason: ReadFailure::NotRegular { kind: FileKind::CharDevice }, .. }), "{e}");
        assert!(e.to_string().contains("character device"), "{e}");
    }
}

#[test]
fn every_error_is_one_line_even_when_it_quotes_the_input() {
    // A newline inside a joint type (parser error quoting it), a name, a vector and the tip.
    let cases = [
        (arm(GOOD, "revolute").replacen("type=\"revolute\"", "type=\"revo\nlute\"", 1), opts()),
        (arm(GOOD, "revolute").replace("name=\"head\"", "name=\"he\nad\""), opts()),
        (arm(GOOD, "revolute").replacen("xyz=\"0 0 0.2\"", "xyz=\"0 x\n0 0.2\"", 1), opts()),
        (arm(GOOD, "revolute"), ArmOptions::new("to\nol").lock("finger", 0.0)),
    ];
    for (xml, o) in cases {
        let e = err(&xml, &o);
        assert!(!e.to_string().contains('\n'), "{e:?}");
    }
    let e = err(&arm(GOOD, "revolute").replace("name=\"head\"", "name=\"he\nad\""), &opts());
    assert_eq!(e, ModelError::BadName { kind: "link", name: "he\\nad".into() });
}

#[test]
fn with_base_and_tool_pose_are_checked() {
    let m = Model::from_urdf_str(&arm(GOOD, "revolute"), &opts()).unwrap();
    let ok = SE3::from_xyz_rpy([0.1, 0.0, 0.0], [0.0, 0.0, 0.5]);
    assert_eq!(m.with_base_pose(ok).unwrap().base_pose(), &ok);
    assert_eq!(m.with_tool_pose(ok).unwrap().tool_pose(), &ok);
    let nan = SE3::from_xyz_rpy([f64::NAN, 0.0, 0.0], [0.0; 3]);
    assert!(matches!(m.with_base_pose(nan), Err(ModelError::BadPose { what: "base_pose", .. })));
    let far = SE3::from_xyz_rpy([0.0, 0.0, 1e13], [0.0; 3]);
    assert_eq!(bad_number(&m.with_tool_pose(far).unwrap_err()).0, "ArmOptions tool_pose");
}

/// A serial chain of `n` revolute joints from `base` to `c{n}`.
fn long_chain(n: usize) -> String {
    let mut s = String::from("<robot name=\"long\"><link name=\"c0\"/>\n");
    for k in 1..=n {
        s += &link(&format!("c{k}"), GOOD);
        s += &joint(&format!("q{k}"), "revolute", &format!("c{}", k - 1), &format!("c{k}"));
    }
    s + "</robot>"
}

#[test]
fn a_chain_of_thousands_of_joints_is_refused_before_its_dense_matrices_exist() {
    let limit = chaindyn::model::MAX_DOF;
    let xml = long_chain(20_000);
    let e = on_small_stack(move || Model::from_urdf_str(&xml, &ArmOptions::new("c20000")).unwrap_err());
    assert_eq!(e, ModelError::TooManyJoints { dof: 20_000, limit });
    let m = Model::from_urdf_str(&long_chain(limit), &ArmOptions::new(format!("c{limit}"))).unwrap();
    assert_eq!(m.dof(), limit);
}
