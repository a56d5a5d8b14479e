//! The core's integration tests, built as one test binary: each file of this directory is a
//! module of it (`registered` fails on a file that is not), and the helpers they share are the
//! modules below. The binary installs the tracking allocator of `support/alloc.rs`: it counts
//! allocations per thread and caps the live bytes of the thread running a fuzz case, so the
//! tests of the other modules, running beside them, disturb neither count.

#[path = "support/alloc.rs"]
mod alloc;
mod common;
#[path = "support/fuzz.rs"]
mod fuzz;
#[path = "support/random.rs"]
mod random;

#[global_allocator]
static GLOBAL: alloc::Tracking = alloc::Tracking;

mod allocations;
mod batch;
mod chain_derivatives;
mod closed_chain;
mod contact;
mod contact_wrist;
mod control;
mod controlled_step_derivatives;
mod derivatives;
mod force_policy;
mod force_policy_k;
mod frictional;
mod frictional_arms;
mod frictional_record;
mod fuzz_urdf;
mod grasp_contact;
mod grasp_slip;
mod identities;
mod inverse_kinematics;
mod limits;
mod model_errors;
mod multi_arm;
mod multi_arm_record;
mod qp;
mod reduced_derivatives;
mod registered;
mod replay;
mod restore;
mod schema;
mod shipped_models;
mod simulator;
mod state;
mod state_contact;
mod step_derivatives;
mod summary;
mod typed_errors;
