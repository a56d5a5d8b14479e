//! The URDF constructors of [`Model`]: `model::urdf`'s cut, then the check that needs an
//! algorithm (the mass matrix at the neutral configuration). Kept above `algorithms`, so that
//! `model` imports nothing from the layers built on it.

use crate::data::Data;
use crate::algorithms::DynamicsError;
use crate::model::ModelError;
use crate::model::{urdf, ArmOptions, Model};
use std::path::Path;

impl Model {
    /// Read a URDF file and cut the arm described by `opts` out of it.
    ///
    /// The file is read by [`crate::model::read_text_file`]: a regular file of at most
    /// [`crate::model::MAX_URDF_BYTES`] bytes of UTF-8 text (directories, devices, FIFOs and
    /// sockets are refused by name).
    pub fn from_urdf_file(path: impl AsRef<Path>, opts: &ArmOptions) -> Result<Model, ModelError> {
        let path = path.as_ref();
        let xml = crate::model::read_text_file(path, "URDF file", crate::model::MAX_URDF_BYTES)
            .map_err(|e| ModelError::Io { path: e.path, reason: e.reason })?;
        Self::from_urdf_str(&xml, opts)
    }

    /// Parse URDF text and cut the arm described by `opts` out of it.
    ///
    /// Total: any text gives a model or one error, in time and memory linear in its length.
    pub fn from_urdf_str(xml: &str, opts: &ArmOptions) -> Result<Model, ModelError> {
        let model = urdf::cut(xml, opts)?;
        check_mass_matrix(&model)?;
        Ok(model)
    }
}

/// A chain whose mass matrix is singular at the neutral configuration has a joint that moves
/// no mass: forward dynamics is undefined there. Name the first such joint.
pub(crate) fn check_mass_matrix(model: &Model) -> Result<(), ModelError> {
    let mut data = Data::new(model);
    let q = model.neutral();
    crate::algorithms::crba(model, &mut data, &q);
    match crate::algorithms::dynamics::factor_mass_matrix(model, &mut data) {
        Ok(()) => Ok(()),
        Err(DynamicsError::SingularMassMatrix { joint, .. }) => Err(ModelError::SingularMassMatrix { joint }),
    }
}
