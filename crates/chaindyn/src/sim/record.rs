//! What a simulation records per step: flat row-major channels, one row per recorded step.
//!
//! A run of K steps records K + 1 rows (with `record_every = 1`): the state at the start of
//! each step, then the final state (the module notes of [`crate::sim`]).
//!
//! **The schema.** Each channel is written once, in the `record!` invocation that makes
//! [`Record`]: its field (with its doc comment), its element type, its row's shape and its
//! unit. The same invocation gives [`Record::CHANNELS`] (a [`ChannelInfo`] per channel, in
//! the order of the fields) and every per-channel operation (reserve, clear, truncate, the
//! row-length check, [`Record::columns`]), so that adding a channel is one entry plus the
//! code that fills it. The bindings, the command line's log and sweep table and the
//! documentation read the schema or are checked against it.

/// One dimension of a channel's row.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Dim {
    /// A fixed number of entries.
    Fixed(usize),
    /// One of the record's sizes, by the name the documentation gives it (`"N12"`: the joint
    /// count of a closed chain).
    Size(&'static str),
}

/// The element type of a channel.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Dtype {
    /// 64-bit float.
    F64,
    /// Unsigned byte (flags, codes).
    U8,
    /// Unsigned 32-bit integer (counts).
    U32,
    /// Boolean.
    Bool,
}

impl Dtype {
    /// `"f64"`, `"u8"`, `"u32"`, `"bool"`.
    pub fn name(self) -> &'static str {
        match self {
            Dtype::F64 => "f64",
            Dtype::U8 => "u8",
            Dtype::U32 => "u32",
            Dtype::Bool => "bool",
        }
    }
}

/// The description of one channel of a record: what the schema says about it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ChannelInfo {
    /// The field's name (the same in the bindings, the logs' tables and the docs).
    pub name: &'static str,
    /// The shape of one row (empty: a scalar per row; `[Size("N12")]`: one per joint;
    /// `[Fixed(4), Fixed(4)]`: a row-major 4 × 4 matrix).
    pub shape: &'static [Dim],
    /// The element type.
    pub dtype: Dtype,
    /// The unit of the entries (`"1"` for a pure number, `"code"` for an enumeration, `"flags"`
    /// for bits); several, comma-separated, for a row whose parts differ
    /// (`"m, rad"`: a 6-vector `[linear; angular]`).
    pub unit: &'static str,
    /// One line of documentation: the field's doc comment, its lines joined.
    pub doc: &'static str,
}

impl ChannelInfo {
    /// The number of entries of one row, with `size` giving each named size.
    pub fn width(&self, size: impl Fn(&str) -> usize) -> usize {
        self.shape.iter().map(|d| match *d {
            Dim::Fixed(k) => k,
            Dim::Size(s) => size(s),
        }).product()
    }
}

/// A channel's values, read ([`Record::columns`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Column<'a> {
    /// Float values.
    F64(&'a [f64]),
    /// Byte values.
    U8(&'a [u8]),
    /// 32-bit counts.
    U32(&'a [u32]),
    /// Booleans.
    Bool(&'a [bool]),
}

impl Column<'_> {
    /// The number of values (rows × width).
    pub fn len(&self) -> usize {
        match self {
            Column::F64(v) => v.len(),
            Column::U8(v) => v.len(),
            Column::U32(v) => v.len(),
            Column::Bool(v) => v.len(),
        }
    }
    /// No values.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// A channel's values, to fill ([`Record::columns_mut`]).
#[derive(Debug)]
pub enum ColumnMut<'a> {
    /// Float values.
    F64(&'a mut Vec<f64>),
    /// Byte values.
    U8(&'a mut Vec<u8>),
    /// 32-bit counts.
    U32(&'a mut Vec<u32>),
    /// Booleans.
    Bool(&'a mut Vec<bool>),
}

/// An element type of a channel: its [`Dtype`] and its [`Column`] views.
pub trait Element: Sized {
    /// The element's dtype.
    const DTYPE: Dtype;
    /// The values as a [`Column`].
    fn column(v: &[Self]) -> Column<'_>;
    /// The values as a [`ColumnMut`].
    fn column_mut(v: &mut Vec<Self>) -> ColumnMut<'_>;
}

macro_rules! element {
    ($($t:ty => $d:ident),*) => {$(
        impl Element for $t {
            const DTYPE: Dtype = Dtype::$d;
            fn column(v: &[Self]) -> Column<'_> {
                Column::$d(v)
            }
            fn column_mut(v: &mut Vec<Self>) -> ColumnMut<'_> {
                ColumnMut::$d(v)
            }
        }
    )*};
}
element!(f64 => F64, u8 => U8, u32 => U32, bool => Bool);

/// One dimension of a row in the [`record!`] syntax: an integer or the name of a size.
macro_rules! dim {
    ($n:literal) => {
        $crate::sim::record::Dim::Fixed($n)
    };
    ($s:ident) => {
        $crate::sim::record::Dim::Size(stringify!($s))
    };
}
pub(crate) use dim;

/// A record type and its schema from one list.
///
/// ```text
/// record! {
///     /// The struct's doc.
///     #[derive(...)]                  // outer attributes, passed through
///     pub struct Record {
///         sizes { /// doc
///                 pub dof: usize => N12, }   // the sizes rows are made of, and their names
///         channels {
///             /// doc (one line of the schema: its lines joined)
///             pub t: f64 [] "s",      // element type, row shape, unit
///             pub q: f64 [N12] "rad or m",
///         }
///     }
/// }
/// ```
///
/// makes the struct (sizes first, then a `Vec<element>` per channel, doc comments kept), its
/// `CHANNELS` (a [`ChannelInfo`] per channel), `size(name)`, `columns()`, `columns_mut()` and
/// the private `channels()` that reserve, clear, truncate and the row checks go through.
macro_rules! record {
    (
        $(#[$meta:meta])*
        $vis:vis struct $name:ident {
            sizes { $($(#[$smeta:meta])* $svis:vis $size:ident : usize => $sname:ident,)* }
            channels { $($(#[doc = $doc:expr])* $cvis:vis $field:ident : $ty:ty [$($d:tt),*] $unit:literal,)* }
        }
    ) => {
        $(#[$meta])*
        $vis struct $name {
            $($(#[$smeta])* $svis $size: usize,)*
            $($(#[doc = $doc])* $cvis $field: Vec<$ty>,)*
        }

        impl $name {
            /// Every channel of the record, in the order of its fields: name, row shape, element
            /// type, unit, one line of doc.
            pub const CHANNELS: &'static [$crate::sim::record::ChannelInfo] = &[$(
                $crate::sim::record::ChannelInfo {
                    name: stringify!($field),
                    shape: &[$($crate::sim::record::dim!($d)),*],
                    dtype: <$ty as $crate::sim::record::Element>::DTYPE,
                    unit: $unit,
                    doc: concat!($($doc),*).trim_ascii(),
                },
            )*];
            /// The size that the schema's shapes name `name` (0 for a name it does not use).
            pub fn size(&self, name: &str) -> usize {
                $(if name == stringify!($sname) {
                    return self.$size;
                })*
                0
            }
            /// Every channel's values, in the order of [`Self::CHANNELS`].
            pub fn columns(&self) -> [$crate::sim::record::Column<'_>; $name::CHANNELS.len()] {
                [$(<$ty as $crate::sim::record::Element>::column(&self.$field)),*]
            }
            /// Every channel's values to fill, in the order of [`Self::CHANNELS`].
            pub fn columns_mut(&mut self) -> [$crate::sim::record::ColumnMut<'_>; $name::CHANNELS.len()] {
                [$(<$ty as $crate::sim::record::Element>::column_mut(&mut self.$field)),*]
            }
            /// Every channel with its row width: the one list that reserving, clearing,
            /// truncating and the row checks go through.
            #[allow(dead_code)]
            fn channels(&mut self) -> [(&mut dyn $crate::sim::record::Channel, usize); $name::CHANNELS.len()] {
                let mut widths = [0usize; $name::CHANNELS.len()];
                for (w, c) in widths.iter_mut().zip($name::CHANNELS) {
                    *w = c.width(|s| self.size(s));
                }
                let mut w = widths.into_iter();
                [$((&mut self.$field as &mut dyn $crate::sim::record::Channel, w.next().unwrap_or(0))),*]
            }
        }
    };
}
#[allow(unused_imports)] // the contact record is not made by it yet
pub(crate) use record;

record! {
    /// Channels of a closed-chain run. Row `k` of a channel of width `w` is `data[k*w..(k+1)*w]`.
    /// Row `k` is the state at step `k · record_every` with what the controller commands there
    /// (the torque of a row is the one the next step applies).
    #[derive(Clone, Debug, Default, PartialEq)]
    pub struct Record {
        sizes {
            /// Joint count N12.
            pub dof: usize => N12,
        }
        channels {
            /// Simulated time.
            pub t: f64 [] "s",
            /// Joint positions.
            pub q: f64 [N12] "rad or m",
            /// Joint velocities.
            pub qd: f64 [N12] "rad/s or m/s",
            /// Applied torques: the command after saturation, minus joint damping.
            pub tau: f64 [N12] "N·m or N",
            /// Object (centre-of-mass frame) pose, a row-major 4 × 4 matrix.
            pub object_pose: f64 [4, 4] "m",
            /// Object twist `[ṗ_c; ω_c]`.
            pub object_twist: f64 [6] "m/s, rad/s",
            /// Internal wrench ε of the plant with the controller's load distribution, world
            /// coordinates at the centre of mass.
            pub eps: f64 [6] "N, N·m",
            /// The controller's internal-wrench reference ε_d (world); zeros without one.
            pub eps_ref: f64 [6] "N, N·m",
            /// Wrench arm 1's tool exerts on the object, at the tool origin, world.
            pub f1: f64 [6] "N, N·m",
            /// The same for arm 2.
            pub f2: f64 [6] "N, N·m",
            /// The object's required wrench `Y = L₁ f₁ + L₂ f₂`.
            pub y: f64 [6] "N, N·m",
            /// The load distribution `c₁` in force.
            pub c1: f64 [] "1",
            /// Closure error that the projection at the end of the previous step removed (zero
            /// at the first step).
            pub closure_error: f64 [6] "m, rad",
            /// Total energy (kinetic + potential) of arms and object.
            pub energy: f64 [] "J",
            /// Object pose error `[p_d − p; log(R_d Rᵀ)]` reported by the controller (zeros
            /// without one).
            pub pose_error: f64 [6] "m, rad",
            /// Number of joints whose command was saturated at that step.
            pub saturated: u32 [] "joints",
            /// Per-joint limit flags: bit 1 the position outside its limits, 2 the speed beyond
            /// the velocity limit, 4 the command clipped at the effort limit (`sim::limits`).
            pub limits: u8 [N12] "flags",
            /// How the controller chose its internal wrench at the row (`PolicyStatus::code`): 0
            /// the fixed reference, 1 the program solved, 2 the program infeasible and its
            /// least-violating point used, 3 solved but missed by the plant's margins.
            pub force_policy: u8 [] "code",
            /// Each grasp's margin against its contact model (arm 1, arm 2): the smallest
            /// normalised slack of the wrench the tool exerts, in [−1, 1], negative when the
            /// wrench is outside what the grasp can hold; +∞ for a rigid grasp.
            pub grasp_margin: f64 [2] "1",
            /// What binds at each grasp (`Binding::index`): 0 none (a rigid grasp), 1 slip, 2
            /// tilt, 3 yaw, 4 separation.
            pub grasp_binding: u8 [2] "code",
            /// Each grasp's normal force `f_z` (contact frame; positive presses).
            pub grasp_normal: f64 [2] "N",
            /// Each grasp's centre of pressure `(x, y)` (contact frame); zeros where `f_z ≤ 0`.
            pub grasp_cop: f64 [2, 2] "m",
        }
    }
}

/// A channel of a record: a vector of rows of one element type.
pub(crate) trait Channel {
    /// Bytes of one element.
    fn element_bytes(&self) -> usize;
    /// Reserve `additional` elements.
    fn reserve_elements(&mut self, additional: usize);
    /// Reserve `additional` elements, or report that the memory cannot be had.
    fn try_reserve_elements(&mut self, additional: usize) -> Result<(), std::collections::TryReserveError>;
    /// Drop every element, keeping the capacity.
    fn clear_elements(&mut self);
    /// Keep the first `len` elements.
    fn truncate_elements(&mut self, len: usize);
    /// The number of elements.
    fn element_count(&self) -> usize;
}

impl<T> Channel for Vec<T> {
    fn element_bytes(&self) -> usize {
        std::mem::size_of::<T>()
    }
    fn reserve_elements(&mut self, additional: usize) {
        self.reserve(additional);
    }
    fn try_reserve_elements(&mut self, additional: usize) -> Result<(), std::collections::TryReserveError> {
        self.try_reserve(additional)
    }
    fn clear_elements(&mut self) {
        self.clear();
    }
    fn truncate_elements(&mut self, len: usize) {
        self.truncate(len);
    }
    fn element_count(&self) -> usize {
        self.len()
    }
}

impl Record {
    /// An empty record for `dof` joints.
    pub fn new(dof: usize) -> Self {
        Record { dof, ..Default::default() }
    }
    /// Number of recorded steps.
    pub fn len(&self) -> usize {
        self.t.len()
    }
    /// Nothing recorded.
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }
    /// Reserve room for `steps` more rows, so that recording allocates nothing.
    pub fn reserve(&mut self, steps: usize) {
        for (c, w) in self.channels() {
            c.reserve_elements(steps * w);
        }
    }
    /// Drop every row, keeping the channels' capacity (so that recording on allocates nothing).
    pub fn clear(&mut self) {
        for (c, _) in self.channels() {
            c.clear_elements();
        }
    }
    /// Bytes of one row of every channel (`dof` joints).
    pub fn row_bytes(dof: usize) -> usize {
        Record::new(dof).channels().iter().map(|(c, w)| w * c.element_bytes()).sum()
    }
    /// [`Self::reserve`], refused (before anything is allocated) if the record would grow
    /// past [`crate::error::MAX_RECORD_BYTES`], or if the memory cannot be had.
    pub fn try_reserve(&mut self, steps: usize) -> Result<(), crate::error::RunLengthError> {
        use crate::error::RunLengthError;
        let row_bytes = Self::row_bytes(self.dof);
        RunLengthError::check_record(self.len(), steps, row_bytes)?;
        let oom = |_| RunLengthError::OutOfMemory { rows: steps, bytes: steps.saturating_mul(row_bytes) };
        for (c, w) in self.channels() {
            c.try_reserve_elements(steps * w).map_err(oom)?;
        }
        Ok(())
    }
    /// Keep the first `rows` rows (fewer rows only).
    pub fn truncate(&mut self, rows: usize) {
        for (c, w) in self.channels() {
            c.truncate_elements(rows * w);
        }
    }
    /// Row `k` of a 6-wide channel.
    pub fn row6(channel: &[f64], k: usize) -> &[f64] {
        &channel[6 * k..6 * k + 6]
    }
    /// Row `k` of the limit flags (N12 wide).
    pub fn limits_row(&self, k: usize) -> &[u8] {
        &self.limits[k * self.dof..(k + 1) * self.dof]
    }
    /// Row `k` of the grasp margins, `[arm 1, arm 2]`.
    pub fn grasp_margin_row(&self, k: usize) -> [f64; 2] {
        [self.grasp_margin[2 * k], self.grasp_margin[2 * k + 1]]
    }
    /// Per-joint counts of the rows with each limit flag.
    pub fn limit_counts(&self) -> super::limits::LimitCounts {
        super::limits::LimitCounts::from_flags(&self.limits, self.dof)
    }
}

// Checking a record built from parts (e.g. a restored simulation's).
impl Record {
    /// `Ok` when every channel holds `len()` rows of its width, else the first channel that
    /// does not: (its index in the order of the fields, from 0 for `t`; the length it should
    /// have; its length).
    pub fn check_rows(&mut self) -> Result<(), (usize, usize, usize)> {
        let rows = self.len();
        for (k, (c, w)) in self.channels().into_iter().enumerate() {
            if c.element_count() != rows * w {
                return Err((k, rows * w, c.element_count()));
            }
        }
        Ok(())
    }
}
