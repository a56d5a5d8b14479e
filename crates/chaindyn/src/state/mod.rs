//! Saving and restoring: versioned, typed states of the models, controllers, force policies,
//! simulations and records, as bytes (feature `serde`).
//!
//! Each type that can be saved implements [`Saved`]: [`Saved::to_state`] gives its state (plain
//! data, `serde`-serialisable), [`Saved::from_state`] makes the object again through the same
//! checks as its constructors, and [`Saved::to_bytes`] / [`Saved::from_bytes`] write and read
//! the state as bytes:
//!
//! | bytes | content |
//! |---|---|
//! | 0..4 | the magic bytes [`MAGIC`] (`CDST`) |
//! | 4..6 | the format version, [`FORMAT_VERSION`] (u16, little endian) |
//! | 6..8 | the kind of object ([`StateKind`], u16, little endian) |
//! | 8.. | the state in [postcard](https://postcard.jamesmunns.com)'s wire format |
//!
//! Postcard is compact (varint integers and lengths, floats as their 8 bytes, so every number
//! comes back bit for bit), its wire format is documented and stable since its 1.0, it is
//! maintained and needs no `std`; `bincode`, the other common choice, is no longer maintained.
//!
//! Restoring refuses bytes of another format version or another kind, truncated or damaged
//! bytes, and states that do not fit (lengths that disagree with the joint count, a
//! controller for another plant, numbers that are not finite, values that a constructor
//! refuses) with a [`StateError`]: nothing panics, and since every element read takes at
//! least one byte of input, what decoding allocates is bounded by the input's length.
//!
//! A [`crate::Model`] is stored as its parts (joints, body inertias, frames, placements,
//! gravity, link names), not as URDF text, so that a model built in code is saved as well;
//! restoring checks the parts with the URDF path's rules (the magnitude rule, rigid
//! placements, unit axes, ordered limits, the mass matrix at the neutral configuration) and
//! computes the same derived values the same way, so that the restored model gives the same
//! numbers bit for bit.

mod contact;
mod control;
mod model;
mod results;
mod sim;

pub use contact::{CompliantWristState, ContactSimulationState, ContactState, EnvironmentState, HybridControllerState, SizedHybridController, SizedHybridControllerState, WristRobotState};
pub use control::{ChainControllerState, DecoupledControllerState, TorqueReplayState};
pub use model::{ChainPlantState, DualArmModelState, ModelState, MultiArmModelState, MultiGraspObjectState, RigidObjectState};
pub use results::{ChainDynamics, ChainReduction, ChainTerms, Dense};
pub use sim::{RecordWithSummary, SimulationState, MAX_RECORD_ARMS};

use crate::error::{ClosedChainError, ModelError};
use serde::de::DeserializeOwned;
use serde::Serialize;

/// The first four bytes of every state.
pub const MAGIC: [u8; 4] = *b"CDST";
/// The format version this build writes and reads. Version 2: the simulation options gained
/// the grasps' plant and the drop policy, so a version-1 simulation or options state no
/// longer decodes and is refused by its version. Version 3: a closed-chain record holds
/// every arm (its arm count, one tool wrench and share per arm, the 6(k − 1) internal-wrench
/// entries) and the grasps' slip channels, its summary each grasp's final slip, a
/// simulation's state one sensed wrench per arm and the whole closure error, and a force
/// policy one contact model per grasp (a list of any length instead of a pair), so a version-2 record, simulation or policy state is
/// refused by its version.
pub const FORMAT_VERSION: u16 = 3;
/// The length of the header before the payload (magic, version, kind).
pub const HEADER_LEN: usize = 8;

macro_rules! kinds {
    ($($name:ident = $code:literal => $text:literal),* $(,)?) => {
        /// The kind of object a state holds (bytes 6..8 of its bytes).
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
        pub enum StateKind {
            $(#[doc = concat!("A `", $text, "`.")] $name,)*
        }
        impl StateKind {
            /// The code written in the header.
            pub fn code(self) -> u16 {
                match self { $(StateKind::$name => $code,)* }
            }
            /// The kind of a code, if there is one.
            pub fn from_code(code: u16) -> Option<Self> {
                match code { $($code => Some(StateKind::$name),)* _ => None }
            }
            /// The type's name.
            pub fn name(self) -> &'static str {
                match self { $(StateKind::$name => $text,)* }
            }
        }
    };
}

kinds! {
    Model = 1 => "Model",
    RigidObject = 2 => "RigidObject",
    DualArmModel = 3 => "DualArmModel",
    PoseReference = 4 => "PoseReference",
    WrenchReference = 5 => "WrenchReference",
    Schedule = 6 => "Schedule",
    ForcePolicy = 7 => "ForcePolicy",
    Diagnostics = 8 => "Diagnostics",
    DecoupledController = 9 => "DecoupledController",
    ZeroTorque = 10 => "ZeroTorque",
    ChainController = 11 => "ChainController",
    SimOptions = 12 => "SimOptions",
    Record = 13 => "Record",
    Simulation = 14 => "Simulation",
    ContactSimOptions = 15 => "ContactSimOptions",
    ContactRecord = 16 => "ContactRecord",
    ChangeOfBasis = 17 => "ChangeOfBasis",
    Contact = 18 => "Contact",
    Environment = 19 => "Environment",
    CompliantWrist = 20 => "CompliantWrist",
    WristRobot = 21 => "WristRobot",
    Circle = 22 => "Circle",
    Trajectory = 23 => "Trajectory",
    HybridController = 24 => "HybridController",
    ContactSolution = 25 => "ContactSolution",
    ContactSimulation = 26 => "ContactSimulation",
    ChainTerms = 27 => "ChainTerms",
    ChainDynamics = 28 => "ChainDynamics",
    ChainReduction = 29 => "ChainReduction",
    RecordWithSummary = 30 => "RecordWithSummary",
    ContactRecordWithSummary = 31 => "ContactRecordWithSummary",
    TorqueReplay = 32 => "TorqueReplay",
    MultiGraspObject = 40 => "RigidObject (k grasps)",
    MultiArmModel = 41 => "DualArmModel (k arms)",
}

impl std::fmt::Display for StateKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Why bytes or a state could not be restored.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum StateError {
    /// Fewer bytes than the header.
    #[error("state: {len} bytes, shorter than the {HEADER_LEN}-byte header")]
    TooShort {
        /// The number of bytes given.
        len: usize,
    },
    /// The bytes do not start with [`MAGIC`].
    #[error("state: not a chaindyn state (the first bytes are {found:02x?}, expected {MAGIC:02x?})")]
    Magic {
        /// The first four bytes.
        found: [u8; 4],
    },
    /// Another format version.
    #[error("state: format version {found}, this chaindyn ({version}) reads version {expected} (written by another version?)", version = env!("CARGO_PKG_VERSION"))]
    Version {
        /// The version in the bytes.
        found: u16,
        /// The version this build reads.
        expected: u16,
    },
    /// A state of another kind of object.
    #[error("state: the bytes hold a {found}, expected a {expected}")]
    Kind {
        /// The kind in the bytes (its name, or its code when it names no kind).
        found: String,
        /// The kind asked for.
        expected: StateKind,
    },
    /// The payload is truncated, damaged or not a state of this kind.
    #[error("{kind} state: cannot decode the payload ({reason})")]
    Payload {
        /// The kind being read.
        kind: StateKind,
        /// The decoder's message.
        reason: String,
    },
    /// Bytes left after the payload.
    #[error("{kind} state: {count} bytes after the end of the state")]
    Trailing {
        /// The kind being read.
        kind: StateKind,
        /// How many.
        count: usize,
    },
    /// A length or size of the state that does not fit the rest of it.
    #[error("{kind} state: {what} has {got} entries, expected {expected}")]
    Length {
        /// The kind being restored.
        kind: StateKind,
        /// The vector or size.
        what: String,
        /// The length that fits.
        expected: usize,
        /// The length given.
        got: usize,
    },
    /// A count above its bound.
    #[error("{kind} state: {what} is {got}, more than {limit}")]
    TooLarge {
        /// The kind being restored.
        kind: StateKind,
        /// The count.
        what: String,
        /// The bound.
        limit: usize,
        /// The count given.
        got: usize,
    },
    /// A value that must be finite is not.
    #[error("{kind} state: {what} is not finite")]
    NotFinite {
        /// The kind being restored.
        kind: StateKind,
        /// The quantity.
        what: String,
    },
    /// A value outside its range.
    #[error("{kind} state: {what} must be {rule}, got {value}")]
    OutOfRange {
        /// The kind being restored.
        kind: StateKind,
        /// The quantity.
        what: String,
        /// The value given.
        value: f64,
        /// What it must be.
        rule: &'static str,
    },
    /// A pose that is not a rigid transform.
    #[error("{kind} state: {what} {source}")]
    Pose {
        /// The kind being restored.
        kind: StateKind,
        /// The pose.
        what: String,
        /// Why it is not one.
        source: crate::spatial::PoseError,
    },
    /// A model's part refused by the model's rules.
    #[error("{kind} state: {source}")]
    Model {
        /// The kind being restored.
        kind: StateKind,
        /// The model's error.
        source: ModelError,
    },
    /// A closed-chain part refused by its constructor.
    #[error("{kind} state: {source}")]
    ClosedChain {
        /// The kind being restored.
        kind: StateKind,
        /// The constructor's error.
        source: ClosedChainError,
    },
    /// A controller's gain refused by [`crate::control::Gains::check`].
    #[error("{kind} state: {source}")]
    Gain {
        /// The kind being restored.
        kind: StateKind,
        /// The check's error.
        source: crate::control::GainError,
    },
    /// A force policy refused by [`crate::control::ForcePolicy::check`].
    #[error("{kind} state: {source}")]
    ForcePolicy {
        /// The kind being restored.
        kind: StateKind,
        /// The check's error.
        source: crate::control::ForcePolicyError,
    },
    /// A program warm start no program of the policy can end with.
    #[error("{kind} state: policy warm start: {source}")]
    WarmStart {
        /// The kind being restored.
        kind: StateKind,
        /// The program's error.
        source: crate::control::qp::QpSizeError,
    },
    /// Options refused by their check.
    #[error("{kind} state: {source}")]
    Options {
        /// The kind being restored.
        kind: StateKind,
        /// The check's error.
        source: crate::error::SimOptionsError,
    },
    /// Contact simulation options refused by their check.
    #[error("{kind} state: {source}")]
    ContactOptions {
        /// The kind being restored.
        kind: StateKind,
        /// The check's error.
        source: crate::sim::ContactSimOptionsError,
    },
    /// A contact-side part refused by its constructor or check.
    #[error("{kind} state: {source}")]
    Contact {
        /// The kind being restored.
        kind: StateKind,
        /// The constructor's error.
        source: crate::contact::ContactError,
    },
    /// A contact simulation's run state refused by [`crate::sim::ContactSimulation::restore`].
    #[error("{kind} state: {source}")]
    ContactRestore {
        /// The kind being restored.
        kind: StateKind,
        /// The restore's error.
        source: crate::sim::ContactRestoreError,
    },
    /// A simulation's run state refused by [`crate::sim::Simulation::restore`].
    #[error("{kind} state: {source}")]
    Restore {
        /// The kind being restored.
        kind: StateKind,
        /// The restore's error.
        source: crate::sim::closed_chain::RestoreError,
    },
    /// A torque schedule refused by [`crate::sim::TorqueReplay::new`] or
    /// [`crate::sim::TorqueReplay::with_feedback`].
    #[error("{kind} state: {source}")]
    Replay {
        /// The kind being restored.
        kind: StateKind,
        /// The constructor's error.
        source: crate::sim::ReplayError,
    },
}

/// An object with a versioned, typed state: saved with [`Self::to_bytes`], restored with
/// [`Self::from_bytes`] (module notes).
pub trait Saved: Sized {
    /// The kind written in the header.
    const KIND: StateKind;
    /// The plain data the object is saved as.
    type State: Serialize + DeserializeOwned;

    /// The object's state.
    fn to_state(&self) -> Self::State;

    /// The object made again from `state`, through its constructors' checks.
    fn from_state(state: Self::State) -> Result<Self, StateError>;

    /// The object's state as bytes: the header, then the state in postcard's format.
    fn to_bytes(&self) -> Vec<u8> {
        encode(Self::KIND, &self.to_state())
    }

    /// The object saved in `bytes` by [`Self::to_bytes`] (of this version of the format).
    fn from_bytes(bytes: &[u8]) -> Result<Self, StateError> {
        Self::from_state(decode(Self::KIND, bytes)?)
    }
}

/// `state` of `kind` as bytes (the header, then postcard).
pub fn encode<T: Serialize>(kind: StateKind, state: &T) -> Vec<u8> {
    let mut out = Vec::with_capacity(64);
    out.extend_from_slice(&MAGIC);
    out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    out.extend_from_slice(&kind.code().to_le_bytes());
    // invariant: postcard's serialiser into a Vec fails only on sequences of unknown length, which the derived states do not have.
    postcard::to_extend(state, out).expect("a derived state serialises")
}

/// The kind written in the header of `bytes`, after checking the magic bytes and the version.
pub fn peek_kind(bytes: &[u8]) -> Result<Result<StateKind, u16>, StateError> {
    if bytes.len() < HEADER_LEN {
        return Err(StateError::TooShort { len: bytes.len() });
    }
    let found = [bytes[0], bytes[1], bytes[2], bytes[3]];
    if found != MAGIC {
        return Err(StateError::Magic { found });
    }
    let version = u16::from_le_bytes([bytes[4], bytes[5]]);
    if version != FORMAT_VERSION {
        return Err(StateError::Version { found: version, expected: FORMAT_VERSION });
    }
    let code = u16::from_le_bytes([bytes[6], bytes[7]]);
    Ok(StateKind::from_code(code).ok_or(code))
}

/// The first value of the payload of `kind` in `bytes`, and what follows it.
fn take<T: DeserializeOwned>(kind: StateKind, bytes: &[u8]) -> Result<(T, &[u8]), StateError> {
    match peek_kind(bytes)? {
        Ok(k) if k == kind => {}
        Ok(k) => return Err(StateError::Kind { found: k.name().to_string(), expected: kind }),
        Err(code) => return Err(StateError::Kind { found: format!("kind code {code}"), expected: kind }),
    }
    postcard::take_from_bytes::<T>(&bytes[HEADER_LEN..]).map_err(|e| StateError::Payload { kind, reason: e.to_string() })
}

/// The state of `kind` in `bytes` (from [`encode`]).
pub fn decode<T: DeserializeOwned>(kind: StateKind, bytes: &[u8]) -> Result<T, StateError> {
    let (state, rest) = take::<T>(kind, bytes)?;
    if !rest.is_empty() {
        return Err(StateError::Trailing { kind, count: rest.len() });
    }
    Ok(state)
}

/// The first field of the state of `kind` in `bytes`, read before the rest (a simulation's
/// controller kind, checked before the controller's state is decoded).
pub(crate) fn decode_first<T: DeserializeOwned>(kind: StateKind, bytes: &[u8]) -> Result<T, StateError> {
    take::<T>(kind, bytes).map(|(v, _)| v)
}

// --- checks shared by the states -----------------------------------------------------------

pub(crate) fn finite(kind: StateKind, what: &str, values: &[f64]) -> Result<(), StateError> {
    if values.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(StateError::NotFinite { kind, what: what.to_string() })
    }
}

pub(crate) fn length(kind: StateKind, what: &str, expected: usize, got: usize) -> Result<(), StateError> {
    if got == expected {
        Ok(())
    } else {
        Err(StateError::Length { kind, what: what.to_string(), expected, got })
    }
}

pub(crate) fn rigid(kind: StateKind, what: &str, pose: &crate::spatial::SE3) -> Result<(), StateError> {
    crate::spatial::SE3::from_homogeneous(&pose.to_homogeneous()).map(|_| ()).map_err(|source| StateError::Pose { kind, what: what.to_string(), source })
}
