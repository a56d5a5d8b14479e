//! Python bindings of chaindyn (`chaindyn._chaindyn`), kept thin: each method converts and
//! checks its arrays ([`convert`]), calls the core, and maps core errors in one place
//! ([`errors`]). No algorithm lives here.

mod arm;
mod convert;
mod errors;

use pyo3::prelude::*;

#[pymodule]
fn _chaindyn(m: &Bound<'_, PyModule>) -> PyResult<()> {
    errors::register(m)?;
    m.add_class::<arm::Arm>()?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
