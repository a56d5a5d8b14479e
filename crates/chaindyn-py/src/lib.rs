//! Python bindings of chaindyn (`chaindyn._chaindyn`), kept thin: each method converts and
//! checks its arrays ([`convert`]), calls the core, and maps core errors in one place
//! ([`errors`]). No algorithm lives here.
//!
//! - [`arm`]: `Arm`, one serial arm;
//! - [`dual_arm`]: `RigidObject` and `DualArm`, two arms holding one object (closed chain);
//! - [`control`]: `DecoupledController` with its references (`PoseReference`,
//!   `WrenchReference`, `Schedule`), and `ZeroTorque`;
//! - [`sim`]: `Simulation` of the controlled closed chain and its `SimulationRecord`, and
//!   `run_simulations` (many simulations in parallel);
//! - [`contact`]: Featherstone's contact model and hybrid control (`ChangeOfBasis`,
//!   `contact_force`, `hybrid_force`, `Contact`, `Environment`, `HybridController`,
//!   `ContactSimulation`, ...);
//! - [`cli`]: the `chaindyn` command line and the MCAP log reader.

/// Add classes and functions to a module:
/// `register!(m, classes: [A, B, ...], functions: [f, g, ...])`.
macro_rules! register {
    ($m:ident, classes: [$($class:ty),* $(,)?], functions: [$($function:path),* $(,)?]) => {{
        $($m.add_class::<$class>()?;)*
        $($m.add_function(pyo3::wrap_pyfunction!($function, $m)?)?;)*
    }};
}

/// The `#[pymethods]` block of a record class (a `t` channel, a list of channel names):
/// `__len__` (the number of recorded steps), `to_dict` (every channel by name), then the other
/// methods as written. (pyo3 takes one `#[pymethods]` block per class, and does not look into
/// macros inside it, so the block is written by the macro as a whole.)
macro_rules! record_methods {
    ($class:ty, $channels:expr, { $($rest:tt)* }) => {
        #[pymethods]
        impl $class {
            /// K, the number of recorded steps.
            fn __len__(&self, py: Python<'_>) -> usize {
                numpy::PyUntypedArrayMethods::shape(self.t.bind(py))[0]
            }

            /// Every channel by name (the arrays themselves, not copies).
            fn to_dict<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, pyo3::types::PyDict>> {
                crate::convert::channels(slf, &$channels)
            }

            $($rest)*
        }
    };
}

mod arm;
mod cli;
mod contact;
mod control;
mod convert;
mod dual_arm;
mod errors;
mod ik;
mod sim;
mod summary;

use pyo3::prelude::*;

#[pymodule]
fn _chaindyn(m: &Bound<'_, PyModule>) -> PyResult<()> {
    errors::register(m)?;
    register!(m, classes: [
        arm::Arm,
        dual_arm::RigidObject,
        dual_arm::DualArm,
        dual_arm::DualArmTerms,
        dual_arm::DualArmDynamics,
        dual_arm::DualArmReduction,
        control::PoseReference,
        control::WrenchReference,
        control::Schedule,
        control::DecoupledController,
        control::ControllerDiagnostics,
        control::ZeroTorque,
        sim::Simulation,
        sim::SimulationRecord,
    ], functions: [sim::run_simulations, cli::cli_main, cli::read_log]);
    contact::register(m)?;
    m.add_function(wrap_pyfunction!(shipped_urdf, m)?)?;
    m.add("SHIPPED_ARMS", chaindyn::models::ARMS.to_vec())?;
    m.add("SHIPPED_ENVIRONMENTS", chaindyn::models::ENVIRONMENTS.to_vec())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("MAX_RECORD_BYTES", chaindyn::MAX_RECORD_BYTES)?;
    m.add("MAX_RUN_STEPS", chaindyn::MAX_RUN_STEPS)?;
    m.add("MAX_THREADS", chaindyn::batch::max_threads())?;
    Ok(())
}

/// URDF text of a shipped description (`"panda"`, `"ur5"`, `"spring_plate"`), embedded in the
/// library; `chaindyn.models` builds arms from it. Raises ModelError for an unknown name.
#[pyfunction]
fn shipped_urdf(py: Python<'_>, name: &str) -> PyResult<&'static str> {
    chaindyn::models::urdf(name).ok_or_else(|| {
        errors::model_error(py, chaindyn::ModelError::UnknownShippedModel { name: name.to_owned(), known: chaindyn::models::NAMES })
    })
}
