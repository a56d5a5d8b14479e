//! Python bindings of chaindyn (`chaindyn._chaindyn`), kept thin: each method converts and
//! checks its arrays ([`convert`]), calls the core, and maps core errors in one place
//! ([`errors`]). No algorithm lives here.
//!
//! - [`arm`]: `Arm`, one serial arm;
//! - [`dual_arm`]: `RigidObject` and `DualArm`, two arms holding one object (closed chain);
//! - [`control`]: `DecoupledController` with its references (`PoseReference`,
//!   `WrenchReference`, `Schedule`), `ZeroTorque` and `TorqueReplay`;
//! - [`sim`]: `Simulation` of the controlled closed chain and its `SimulationRecord`, and
//!   `run_simulations` (many simulations in parallel);
//! - [`contact`]: Featherstone's contact model and hybrid control (`ChangeOfBasis`,
//!   `contact_force`, `hybrid_force`, `Contact`, `Environment`, `HybridController`,
//!   `ContactSimulation`, ...);
//! - [`cli`]: the `chaindyn` command line and the MCAP log reader;
//! - [`sweep`]: a sweep's plan and output folder for the backends written in Python (Ray).

/// Add classes and functions to a module:
/// `register!(m, classes: [A, B, ...], functions: [f, g, ...])`.
macro_rules! register {
    ($m:ident, classes: [$($class:ty),* $(,)?], functions: [$($function:path),* $(,)?]) => {{
        $($m.add_class::<$class>()?;)*
        $($m.add_function(pyo3::wrap_pyfunction!($function, $m)?)?;)*
    }};
}

/// The `#[pymethods]` block of a record class, whose object holds `rows` and `arrays` (every
/// channel's array, in the order of the core's schema `$schema`): `__len__` (the number of
/// recorded steps), `to_dict` (every channel by name), a getter per channel (`name => Dtype;`
/// with its doc), then the other methods as written. The getters are the schema's channels in
/// its order with its dtypes, checked when this builds: a channel added to the schema does not
/// build until its getter (and its doc in the stub) is written. (pyo3 takes one
/// `#[pymethods]` block per class, and does not look into macros inside it, so the block is
/// written by the macro as a whole.)
macro_rules! record_methods {
    ($class:ty, $schema:expr, [$($(#[doc = $doc:expr])* $name:ident => $dtype:ident;)*], { $($rest:tt)* }) => {
        const _: () = {
            let names: &[&str] = &[$(stringify!($name)),*];
            let dtypes: &[chaindyn::sim::schema::Dtype] = &[$(chaindyn::sim::schema::Dtype::$dtype),*];
            assert!(names.len() == $schema.len(), "a getter per channel of the schema");
            let mut i = 0;
            while i < names.len() {
                assert!(crate::convert::same_name(names[i], $schema[i].name), "the getters in the order of the schema");
                assert!(dtypes[i] as u8 == $schema[i].dtype as u8, "each getter of its channel's dtype");
                i += 1;
            }
        };

        #[pymethods]
        impl $class {
            /// K, the number of recorded steps.
            fn __len__(&self) -> usize {
                self.rows
            }

            /// Every channel by name (the arrays themselves, not copies; e.g. for
            /// ``numpy.savez(path, **rec.to_dict())``).
            fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, pyo3::types::PyDict>> {
                let d = pyo3::types::PyDict::new(py);
                for (c, a) in $schema.iter().zip(&self.arrays) {
                    d.set_item(c.name, a.bind(py))?;
                }
                Ok(d)
            }

            $(
                $(#[doc = $doc])*
                #[getter]
                fn $name(&self, py: Python<'_>) -> Py<PyAny> {
                    self.arrays[crate::convert::channel_index($schema, stringify!($name))].clone_ref(py)
                }
            )*

            $($rest)*
        }
    };
}

mod arm;
mod cli;
mod contact;
mod control;
mod convert;
mod defaults;
mod dual_arm;
mod errors;
mod ik;
mod pickle;
mod sim;
mod summary;
mod sweep;

use pyo3::prelude::*;

/// The compiled core of chaindyn, ``chaindyn._chaindyn`` (re-exported by ``chaindyn``).
///
/// n is ``Arm.dof``; for a ``DualArm``, N12 = N1 + N2 is ``DualArm.dof`` and k = N12 − 6 its
/// ``chain_dof``. Every array argument accepts any float64-convertible array-like (lists,
/// tuples, bool, integer or float32 arrays); a wrong shape or length, or a non-finite entry, raises
/// ``ValueError`` naming the argument (``"q: expected length 7, got 6"``); a complex, object,
/// datetime or structured array (or a list of complex numbers) raises ``TypeError`` naming the
/// argument (it is never cut to its real part); strings are parsed as numbers or refused with
/// ``ValueError``. Results are fresh float64 numpy arrays; a
/// computed result that is not finite (finite inputs too large for double precision, e.g.
/// velocities of 1e200) raises ``DynamicsError`` naming the quantity
/// (``"tau: the result is not finite (inf at index 2); ..."``), in a batch prefixed ``"row b: "``
/// with the ``row`` attribute.
///
/// Concurrent use of one object from several threads (e.g. ``sim.run_batch`` while
/// ``sim.run`` runs in another thread) raises ``RuntimeError``; no call raises
/// ``PanicException``. A free body's quaternion that is zero or not finite is a ``ValueError``.
///
/// Batches (``*_batch``, ``Simulation.run_batch``, ``run_simulations``) take B states as (B, n)
/// arrays (any B ≥ 0, any layout or dtype; B rows alike in every argument) and return (B, ...)
/// arrays. They run over ``threads`` threads (``None``: rayon's global pool, one thread per
/// core; an integer from 1 to 4 × the available cores, else ``ValueError`` naming the cap: a
/// pool of that size, shared by every batch asking for it, the last four sizes kept) with the GIL
/// released, and each row is bit for bit the single-state call. A non-finite entry is a
/// ``ValueError`` naming its row and column; a row that fails numerically raises the
/// single-state call's exception for the first failing row, its message prefixed ``"row b: "``
/// and its ``row`` attribute b.
#[pymodule]
fn _chaindyn(m: &Bound<'_, PyModule>) -> PyResult<()> {
    errors::register(m)?;
    register!(m, classes: [
        arm::Arm,
        dual_arm::GraspContact,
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
        control::TorqueReplay,
        sim::Simulation,
        sim::SimulationRecord,
        sweep::PySweepPlan,
        sweep::PySweepDir,
    ], functions: [sim::run_simulations, sim::load_scenario, cli::cli_main, cli::ray_sweep_args, cli::read_log, cli::sweep, sweep::read_results, summary::format_summary, sim::record_schema, sim::contact_record_schema, summary::summary_schema, summary::contact_summary_schema]);
    contact::register(m)?;
    m.add_function(wrap_pyfunction!(shipped_urdf, m)?)?;
    m.add_function(wrap_pyfunction!(defaults::defaults, m)?)?;
    m.add("SHIPPED_ARMS", chaindyn::models::ARMS.to_vec())?;
    m.add("SHIPPED_ENVIRONMENTS", chaindyn::models::ENVIRONMENTS.to_vec())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("GRASP_BINDINGS", chaindyn::closed_chain::Binding::ALL.map(|b| b.name()).to_vec())?;
    m.add("MAX_RECORD_BYTES", chaindyn::MAX_RECORD_BYTES)?;
    m.add("MAX_RUN_STEPS", chaindyn::MAX_RUN_STEPS)?;
    m.add("MAX_THREADS", chaindyn::batch::max_threads())?;
    Ok(())
}

/// URDF text of a shipped description (``"panda"``, ``"ur5"``, ``"spring_plate"``), embedded
/// in the library; ``chaindyn.models`` builds arms from it. Raises ModelError for an unknown
/// name.
#[pyfunction]
fn shipped_urdf(py: Python<'_>, name: &str) -> PyResult<&'static str> {
    chaindyn::models::urdf(name).ok_or_else(|| {
        errors::model_error(py, chaindyn::ModelError::UnknownShippedModel { name: name.to_owned(), known: chaindyn::models::NAMES })
    })
}
