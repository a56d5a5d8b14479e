//! Python bindings of chaindyn (`chaindyn._chaindyn`), kept thin: each method converts and
//! checks its arrays ([`convert`]), calls the core, and maps core errors in one place
//! ([`errors`]). No algorithm lives here.
//!
//! - [`arm`]: `Arm`, one serial arm;
//! - [`dual_arm`]: `RigidObject` and `DualArm`, two arms holding one object (closed chain).

mod arm;
mod convert;
mod dual_arm;
mod errors;

use pyo3::prelude::*;

#[pymodule]
fn _chaindyn(m: &Bound<'_, PyModule>) -> PyResult<()> {
    errors::register(m)?;
    m.add_class::<arm::Arm>()?;
    m.add_class::<dual_arm::RigidObject>()?;
    m.add_class::<dual_arm::DualArm>()?;
    m.add_class::<dual_arm::DualArmTerms>()?;
    m.add_class::<dual_arm::DualArmDynamics>()?;
    m.add_class::<dual_arm::DualArmReduction>()?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
