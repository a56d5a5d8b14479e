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

mod arm;
mod cli;
mod contact;
mod control;
mod convert;
mod dual_arm;
mod errors;
mod ik;
mod sim;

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
    m.add_class::<control::PoseReference>()?;
    m.add_class::<control::WrenchReference>()?;
    m.add_class::<control::Schedule>()?;
    m.add_class::<control::DecoupledController>()?;
    m.add_class::<control::ControllerDiagnostics>()?;
    m.add_class::<control::ZeroTorque>()?;
    m.add_class::<sim::Simulation>()?;
    m.add_class::<sim::SimulationRecord>()?;
    m.add_function(wrap_pyfunction!(sim::run_simulations, m)?)?;
    m.add_function(wrap_pyfunction!(cli::cli_main, m)?)?;
    m.add_function(wrap_pyfunction!(cli::read_log, m)?)?;
    contact::register(m)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("MAX_RECORD_BYTES", chaindyn::MAX_RECORD_BYTES)?;
    m.add("MAX_RUN_STEPS", chaindyn::MAX_RUN_STEPS)?;
    m.add("MAX_THREADS", chaindyn::batch::max_threads())?;
    Ok(())
}
