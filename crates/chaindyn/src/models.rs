//! Robot descriptions shipped with chaindyn: the URDFs of the repository's `models/` folder,
//! embedded in the library so that they need no file at run time.
//!
//! | name | what | default tip | default locked joints |
//! | --- | --- | --- | --- |
//! | `"panda"` | Franka Emika Panda: 7 revolute joints, hand, two prismatic fingers | `panda_hand` | both fingers at 0.02 m (open, a 4 cm gap) |
//! | `"ur5"` | Universal Robots UR5: 6 revolute joints | `tool0` (the flange) | — |
//! | `"spring_plate"` | a 0.3 m square plate on a prismatic z joint and a roll–pitch gimbal, an environment for contact tasks | `plate_surface` | — |
//!
//! The arm figures come from the descriptions published in `example-robot-data` 6.0.0
//! (Apache-2.0 for the Panda, BSD for the UR5); `models/README.md` names the sources and how the
//! files were written. The plate is chaindyn's own.
//!
//! ```
//! use chaindyn::models;
//! let panda = models::panda();                    // the default options above
//! assert_eq!(panda.dof(), 7);
//! let ur5 = models::load("ur5", &models::default_options("ur5").unwrap()).unwrap();
//! assert_eq!(ur5.dof(), 6);
//! // Other options: start from the defaults (here: no gravity), or from the URDF text itself.
//! let mut opts = models::default_options("ur5").unwrap();
//! opts.gravity = chaindyn::nalgebra::Vector3::zeros();
//! let floating = models::load("ur5", &opts).unwrap();
//! assert_eq!(floating.dof(), 6);
//! let same = chaindyn::Model::from_urdf_str(models::urdf("ur5").unwrap(), &opts).unwrap();
//! assert_eq!(same.joint_names(), floating.joint_names());
//! assert!(models::load("kuka", &opts).is_err());
//! ```

use crate::model::ModelError;
use crate::model::{ArmOptions, Model};

/// URDF text of the Franka Emika Panda (`models/panda.urdf`).
pub const PANDA_URDF: &str = include_str!("../models/panda.urdf");
/// URDF text of the Universal Robots UR5 (`models/ur5.urdf`).
pub const UR5_URDF: &str = include_str!("../models/ur5.urdf");
/// URDF text of the spring-mounted plate, a passive contact environment (`models/spring_plate.urdf`).
pub const SPRING_PLATE_URDF: &str = include_str!("../models/spring_plate.urdf");

/// Names of the shipped arms.
pub const ARMS: &[&str] = &["panda", "ur5"];
/// Names of the shipped environments (bodies a tool can touch).
pub const ENVIRONMENTS: &[&str] = &["spring_plate"];
/// Every shipped description: [`ARMS`] then [`ENVIRONMENTS`].
pub const NAMES: &[&str] = &["panda", "ur5", "spring_plate"];

/// URDF text of a shipped description by name, `None` for an unknown name.
pub fn urdf(name: &str) -> Option<&'static str> {
    match name {
        "panda" => Some(PANDA_URDF),
        "ur5" => Some(UR5_URDF),
        "spring_plate" => Some(SPRING_PLATE_URDF),
        _ => None,
    }
}

/// The options a shipped description is usually cut with (the table above): the tip link, and
/// for the Panda both fingers locked at 0.02 m. Base and tool poses are the identity and gravity
/// is (0, 0, −9.81). `None` for an unknown name.
pub fn default_options(name: &str) -> Option<ArmOptions> {
    match name {
        "panda" => Some(ArmOptions::new("panda_hand").lock("panda_finger_joint1", 0.02).lock("panda_finger_joint2", 0.02)),
        "ur5" => Some(ArmOptions::new("tool0")),
        "spring_plate" => Some(ArmOptions::new("plate_surface")),
        _ => None,
    }
}

/// A shipped description cut with `options` (as [`Model::from_urdf_str`]). An unknown name is
/// [`ModelError::UnknownShippedModel`], listing the known ones.
pub fn load(name: &str, options: &ArmOptions) -> Result<Model, ModelError> {
    let text = urdf(name).ok_or_else(|| ModelError::UnknownShippedModel { name: name.to_owned(), known: NAMES })?;
    Model::from_urdf_str(text, options)
}

/// A shipped description with its default options. Neither the text nor the options depend
/// on input, and the tests below load every one of them.
fn load_default(name: &str) -> Model {
    // invariant: `name` is one of the shipped names (the callers below pass constants).
    let options = default_options(name).expect("invariant: a shipped name");
    // invariant: `name` is shipped (as above).
    let text = urdf(name).expect("invariant: a shipped name");
    // invariant: the embedded descriptions load with their default options (tested below).
    Model::from_urdf_str(text, &options).expect("invariant: shipped models load")
}

/// The Panda with its default options: tip `panda_hand`, fingers locked at 0.02 m, 7 joints.
pub fn panda() -> Model {
    load_default("panda")
}

/// The UR5 with its default options: tip `tool0`, 6 joints.
pub fn ur5() -> Model {
    load_default("ur5")
}

/// The spring-mounted plate with its default options: tip `plate_surface`, 3 joints (z, roll, pitch).
pub fn spring_plate() -> Model {
    load_default("spring_plate")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_shipped_description_loads_with_its_defaults() {
        for name in NAMES {
            let m = load(name, &default_options(name).unwrap()).unwrap();
            assert!(m.dof() > 0, "{name}");
        }
        assert_eq!(panda().dof(), 7);
        assert_eq!(ur5().dof(), 6);
        assert_eq!(spring_plate().dof(), 3);
        assert_eq!(ARMS.len() + ENVIRONMENTS.len(), NAMES.len());
    }

    #[test]
    fn an_unknown_name_lists_the_known_ones() {
        let e = load("kuka", &ArmOptions::new("tool0")).unwrap_err();
        assert_eq!(e.to_string(), "unknown shipped model \"kuka\", expected one of \"panda\", \"ur5\", \"spring_plate\"");
        assert!(urdf("kuka").is_none() && default_options("kuka").is_none());
    }
}
