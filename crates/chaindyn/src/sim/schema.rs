//! The schema of the records and summaries: each channel of a record and each field of a
//! summary described once — name, shape, dtype, unit, one line of doc.
//!
//! Each channel is written once, in the `record!` invocation that makes its record type
//! ([`super::Record`]): its field (with its doc comment), its element type, its row's shape and
//! its unit. The same invocation gives the type's `CHANNELS` (a [`ChannelInfo`] per channel, in
//! the order of the fields) and every per-channel operation (reserve, clear, truncate, the
//! row-length check, `columns()`), so that adding a channel is one entry plus the code that
//! fills it. Each summary field is written once, in the `summary_fields!` (or, for a summary
//! with a group of fields per grasp and per arm, `summary_fields_per_item!`) invocation beside
//! its summary type, with how its value is read ([`super::RunSummary::fields`] and
//! [`super::RunSummary::values`]; a field of each grasp or arm once for all k of them). The
//! bindings, the command line's log and sweep table and the documentation read these tables or
//! are checked against them.
//!
//! A channel may hold its rows as spatial 6-vectors ([`Vec6`], one per row) of which the schema
//! gives the entries that count (`f₂ᶜ`: the first d), and a channel may be optional: filled
//! only by some runs (a compliant wrist's end effector), every row or none.

use crate::spatial::Vec6;

/// One dimension of a channel's row.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Dim {
    /// A fixed number of entries.
    Fixed(usize),
    /// One of the record's sizes, by the name the documentation gives it (`"N12"`: the joint
    /// count of a closed chain).
    Size(&'static str),
    /// A fixed number less one of the record's sizes (`Less(6, "d")`: the 6 − d freedoms of a
    /// contact of d constraints).
    Less(usize, &'static str),
}

impl Dim {
    /// The number of entries along this dimension, with `size` giving each named size.
    pub fn len(self, size: impl Fn(&str) -> usize) -> usize {
        match self {
            Dim::Fixed(k) => k,
            Dim::Size(s) => size(s),
            Dim::Less(k, s) => k.saturating_sub(size(s)),
        }
    }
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
    /// Filled only by some runs (a compliant wrist's end effector): the record's optional
    /// channels then hold every row, else none (rows of width 0).
    pub optional: bool,
}

impl ChannelInfo {
    /// The number of entries of one row, with `size` giving each named size.
    pub fn width(&self, size: impl Fn(&str) -> usize) -> usize {
        self.shape.iter().map(|d| d.len(&size)).product()
    }
}

/// A channel's values, read ([`super::Record::columns`]).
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
    /// Float values as one 6-vector per row, of which the first entries (the channel's row
    /// width) count.
    Vec6(&'a [Vec6]),
}

impl Column<'_> {
    /// The number of stored elements (rows × width; rows for [`Column::Vec6`]).
    pub fn len(&self) -> usize {
        match self {
            Column::F64(v) => v.len(),
            Column::U8(v) => v.len(),
            Column::U32(v) => v.len(),
            Column::Bool(v) => v.len(),
            Column::Vec6(v) => v.len(),
        }
    }
    /// No values.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// A channel's values, to fill ([`super::Record::columns_mut`]).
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
    /// One 6-vector per row.
    Vec6(&'a mut Vec<Vec6>),
}

/// An element type of a channel: its [`Dtype`] and its [`Column`] views.
pub trait Element: Sized {
    /// The element's dtype.
    const DTYPE: Dtype;
    /// The values as a [`Column`].
    fn column(v: &[Self]) -> Column<'_>;
    /// The values as a [`ColumnMut`].
    fn column_mut(v: &mut Vec<Self>) -> ColumnMut<'_>;
    /// The elements one row of `width` entries is stored in (`width` but for [`Vec6`]: one).
    fn stored(width: usize) -> usize {
        width
    }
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

impl Element for Vec6 {
    const DTYPE: Dtype = Dtype::F64;
    fn column(v: &[Self]) -> Column<'_> {
        Column::Vec6(v)
    }
    fn column_mut(v: &mut Vec<Self>) -> ColumnMut<'_> {
        ColumnMut::Vec6(v)
    }
    fn stored(_width: usize) -> usize {
        1
    }
}

/// One dimension of a row in the [`record!`] syntax: an integer or the name of a size.
macro_rules! dim {
    ($n:literal) => {
        $crate::sim::schema::Dim::Fixed($n)
    };
    ($s:ident) => {
        $crate::sim::schema::Dim::Size(stringify!($s))
    };
    (($n:literal - $s:ident)) => {
        $crate::sim::schema::Dim::Less($n, stringify!($s))
    };
}
pub(crate) use dim;

/// `true` for a channel marked `optional` in the [`record!`] syntax.
macro_rules! optional {
    () => {
        false
    };
    (optional) => {
        true
    };
}
pub(crate) use optional;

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
///             pub fc: Vec6 [(6 - d)] "N, N·m",   // a 6-vector per row, its first 6 − d entries
///             pub ee_q: f64 [7] "m, 1" optional, // filled by some runs only
///         }
///     }
/// }
/// ```
///
/// makes the struct (sizes first, then a `Vec<element>` per channel, doc comments kept), its
/// `CHANNELS` (a [`ChannelInfo`] per channel), `size(name)`, `has(channel)`, `columns()`,
/// `columns_mut()`, `check_rows()` and the private `channels()` / `channels_with()` that
/// reserve, clear, truncate and the row checks go through.
macro_rules! record {
    (
        $(#[$meta:meta])*
        $vis:vis struct $name:ident {
            sizes { $($(#[$smeta:meta])* $svis:vis $size:ident : usize => $sname:ident,)* }
            channels { $($(#[doc = $doc:expr])* $cvis:vis $field:ident : $ty:ty [$($d:tt),*] $unit:literal $($opt:ident)?,)* }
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
            pub const CHANNELS: &'static [$crate::sim::schema::ChannelInfo] = &[$(
                $crate::sim::schema::ChannelInfo {
                    name: stringify!($field),
                    shape: &[$($crate::sim::schema::dim!($d)),*],
                    dtype: <$ty as $crate::sim::schema::Element>::DTYPE,
                    unit: $unit,
                    doc: concat!($($doc),*).trim_ascii(),
                    optional: $crate::sim::schema::optional!($($opt)?),
                },
            )*];
            /// The size that the schema's shapes name `name` (0 for a name it does not use).
            pub fn size(&self, name: &str) -> usize {
                $(if name == stringify!($sname) {
                    return self.$size;
                })*
                0
            }
            /// An optional channel holds rows (then every optional channel holds them all).
            pub fn has_optional(&self) -> bool {
                let mut any = false;
                $(any |= $crate::sim::schema::optional!($($opt)?) && !self.$field.is_empty();)*
                any
            }
            /// Channel `c` (one of [`Self::CHANNELS`]) holds rows: it is not optional, or the
            /// record's optional channels are filled ([`Self::has_optional`]).
            pub fn has(&self, c: &$crate::sim::schema::ChannelInfo) -> bool {
                !c.optional || self.has_optional()
            }
            /// `Ok` when every channel holds `len()` rows of its width (none for an optional
            /// channel of a record whose optional channels are all empty), else the first
            /// channel that does not: (its index in the order of the fields, from 0 for `t`;
            /// the number of elements it should have; its number).
            pub fn check_rows(&mut self) -> Result<(), (usize, usize, usize)> {
                let rows = self.t.len();
                for (k, (c, w)) in self.channels().into_iter().enumerate() {
                    if c.element_count() != rows * w {
                        return Err((k, rows * w, c.element_count()));
                    }
                }
                Ok(())
            }
            /// Every channel's values, in the order of [`Self::CHANNELS`].
            pub fn columns(&self) -> [$crate::sim::schema::Column<'_>; $name::CHANNELS.len()] {
                [$(<$ty as $crate::sim::schema::Element>::column(&self.$field)),*]
            }
            /// Every channel's values to fill, in the order of [`Self::CHANNELS`].
            pub fn columns_mut(&mut self) -> [$crate::sim::schema::ColumnMut<'_>; $name::CHANNELS.len()] {
                [$(<$ty as $crate::sim::schema::Element>::column_mut(&mut self.$field)),*]
            }
            /// Every channel with the elements a row of it is stored in, its optional channels
            /// filled as they are: the one list that reserving, clearing, truncating and the
            /// row checks go through.
            #[allow(dead_code)]
            fn channels(&mut self) -> [(&mut dyn $crate::sim::Channel, usize); $name::CHANNELS.len()] {
                let optional = self.has_optional();
                self.channels_with(optional)
            }
            /// [`Self::channels`] with the optional channels filled (`optional`) or not.
            #[allow(dead_code)]
            fn channels_with(&mut self, optional: bool) -> [(&mut dyn $crate::sim::Channel, usize); $name::CHANNELS.len()] {
                let mut widths = [0usize; $name::CHANNELS.len()];
                for (w, c) in widths.iter_mut().zip($name::CHANNELS) {
                    *w = if optional || !c.optional { c.width(|s| self.size(s)) } else { 0 };
                }
                let mut w = widths.into_iter().zip($name::CHANNELS);
                [$({
                    let (width, c) = w.next().unwrap_or((0, &$name::CHANNELS[0]));
                    let stored = if optional || !c.optional { <$ty as $crate::sim::schema::Element>::stored(width) } else { 0 };
                    (&mut self.$field as &mut dyn $crate::sim::Channel, stored)
                }),*]
            }
        }
    };
}
pub(crate) use record;

// --- the schema of the summaries ------------------------------------------------------------

/// The type of a summary field's value.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FieldType {
    /// A count.
    Int,
    /// A figure.
    Float,
    /// A name.
    Str,
    /// A count, or none (e.g. the column of a joint when no joint was beyond).
    OptInt,
    /// A figure, or none.
    OptFloat,
    /// A name, or none.
    OptStr,
}

/// A summary field's value ([`super::RunSummary::values`], [`super::ContactRunSummary::values`]).
#[derive(Clone, Debug, PartialEq)]
pub enum FieldValue<'a> {
    /// A count.
    Int(usize),
    /// A figure.
    Float(f64),
    /// A name.
    Str(&'a str),
    /// A count, or none.
    OptInt(Option<usize>),
    /// A figure, or none.
    OptFloat(Option<f64>),
    /// A name, or none.
    OptStr(Option<&'a str>),
}

impl FieldValue<'_> {
    /// The type of the value.
    pub fn field_type(&self) -> FieldType {
        match self {
            FieldValue::Int(_) => FieldType::Int,
            FieldValue::Float(_) => FieldType::Float,
            FieldValue::Str(_) => FieldType::Str,
            FieldValue::OptInt(_) => FieldType::OptInt,
            FieldValue::OptFloat(_) => FieldType::OptFloat,
            FieldValue::OptStr(_) => FieldType::OptStr,
        }
    }
    /// The value, owned.
    pub fn to_owned_value(&self) -> OwnedFieldValue {
        match *self {
            FieldValue::Int(x) => OwnedFieldValue::Int(x),
            FieldValue::Float(x) => OwnedFieldValue::Float(x),
            FieldValue::Str(x) => OwnedFieldValue::Str(x.to_string()),
            FieldValue::OptInt(x) => OwnedFieldValue::OptInt(x),
            FieldValue::OptFloat(x) => OwnedFieldValue::OptFloat(x),
            FieldValue::OptStr(x) => OwnedFieldValue::OptStr(x.map(str::to_string)),
        }
    }
}

/// A summary field's value, owned: what a saved record keeps of its summary
/// (`chaindyn::state::RecordWithSummary`).
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum OwnedFieldValue {
    /// A count.
    Int(usize),
    /// A figure.
    Float(f64),
    /// A name.
    Str(String),
    /// A count, or none.
    OptInt(Option<usize>),
    /// A figure, or none.
    OptFloat(Option<f64>),
    /// A name, or none.
    OptStr(Option<String>),
}

impl OwnedFieldValue {
    /// The value, borrowed.
    pub fn as_value(&self) -> FieldValue<'_> {
        match self {
            OwnedFieldValue::Int(x) => FieldValue::Int(*x),
            OwnedFieldValue::Float(x) => FieldValue::Float(*x),
            OwnedFieldValue::Str(x) => FieldValue::Str(x),
            OwnedFieldValue::OptInt(x) => FieldValue::OptInt(*x),
            OwnedFieldValue::OptFloat(x) => FieldValue::OptFloat(*x),
            OwnedFieldValue::OptStr(x) => FieldValue::OptStr(x.as_deref()),
        }
    }
}

/// The description of one field of a summary, flattened to one value (the keys of the
/// bindings' summary dicts).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FieldInfo {
    /// The flat name (`grasp1_min_margin`: the first grasp's `min_margin`).
    pub name: &'static str,
    /// The type of its value.
    pub dtype: FieldType,
    /// The unit (`"rows"` for a count of rows, `""` for a name, `"rad or m"` where it depends
    /// on the joint).
    pub unit: &'static str,
    /// One line of documentation.
    pub doc: &'static str,
}

/// The flat fields of a summary type, each written once: name, type, unit, doc and how the
/// value is read from the summary `$s`. Makes `FIELDS` and `values()`.
macro_rules! summary_fields {
    ($ty:ident, $s:ident, { $($name:ident: $kind:ident $unit:literal $doc:literal => $val:expr,)* }) => {
        impl $ty {
            /// Every field of the summary flattened to one value each, in the order of the
            /// bindings' dicts: name, type, unit, one line of doc.
            pub const FIELDS: &'static [$crate::sim::schema::FieldInfo] = &[$($crate::sim::schema::FieldInfo { name: stringify!($name), dtype: $crate::sim::schema::FieldType::$kind, unit: $unit, doc: $doc }),*];
            /// The value of each field of [`Self::FIELDS`], in its order.
            pub fn values(&self) -> [$crate::sim::schema::FieldValue<'_>; $ty::FIELDS.len()] {
                let $s = self;
                [$($crate::sim::schema::FieldValue::$kind($val)),*]
            }
        }
    };
}

/// The flat fields of a summary with per-item groups (one per grasp, one per arm), each field
/// written once: the fields before the groups, then each group (its fields repeated for
/// items 1 to k, named `<prefix><i>_<name>`, a `{}` in the doc replaced by the item's number,
/// the value read with the 0-based item index bound to the group's identifier), then the fields
/// after them; `$count` (an expression of the summary `$s`) gives k. Makes `fields_for(k)`,
/// `fields()` and `values()`.
///
/// ```text
/// summary_fields!(RunSummary, s, s.grasps.len(), {
///     steps: Int "rows" "K" => s.steps,
/// } per "grasp" g {
///     contact: Str "" "arm {}'s contact model" => s.grasps[g].contact,
/// } after {
///     last: Int "rows" "…" => s.last,
/// });
/// ```
macro_rules! summary_fields_per_item {
    ($ty:ident, $s:ident, $count:expr,
     { $($name:ident: $kind:ident $unit:literal $doc:literal => $val:expr,)* }
     $(per $prefix:literal $i:ident { $($gname:ident: $gkind:ident $gunit:literal $gdoc:literal => $gval:expr,)* })*
     after { $($aname:ident: $akind:ident $aunit:literal $adoc:literal => $aval:expr,)* }) => {
        impl $ty {
            /// Every field of the summary of a run of `k` arms flattened to one value each, in
            /// the order of the bindings' dicts: name, type, unit, one line of doc. Built once
            /// per arm count and kept for the program's life (the names and docs of k items).
            pub fn fields_for(k: usize) -> &'static [$crate::sim::schema::FieldInfo] {
                use $crate::sim::schema::{FieldInfo, FieldType};
                static BUILT: std::sync::Mutex<Vec<(usize, &'static [FieldInfo])>> = std::sync::Mutex::new(Vec::new());
                let mut built = BUILT.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
                if let Some((_, f)) = built.iter().find(|(n, _)| *n == k) {
                    return f;
                }
                let leak = |s: String| -> &'static str { Box::leak(s.into_boxed_str()) };
                let mut f = vec![$(FieldInfo { name: stringify!($name), dtype: FieldType::$kind, unit: $unit, doc: $doc }),*];
                $(
                    for item in 1..=k {
                        $(f.push(FieldInfo {
                            name: leak(format!(concat!($prefix, "{}_", stringify!($gname)), item)),
                            dtype: FieldType::$gkind,
                            unit: $gunit,
                            doc: if $gdoc.contains("{}") { leak($gdoc.replacen("{}", &item.to_string(), 1)) } else { $gdoc },
                        });)*
                    }
                )*
                $(f.push(FieldInfo { name: stringify!($aname), dtype: FieldType::$akind, unit: $aunit, doc: $adoc });)*
                let f: &'static [FieldInfo] = Box::leak(f.into_boxed_slice());
                built.push((k, f));
                f
            }
            /// The fields of this summary ([`Self::fields_for`] of its arm count).
            pub fn fields(&self) -> &'static [$crate::sim::schema::FieldInfo] {
                let $s = self;
                Self::fields_for($count)
            }
            /// The value of each field of [`Self::fields`], in its order.
            pub fn values(&self) -> Vec<$crate::sim::schema::FieldValue<'_>> {
                use $crate::sim::schema::FieldValue;
                let $s = self;
                let k: usize = $count;
                let mut v = vec![$(FieldValue::$kind($val)),*];
                $(
                    for $i in 0..k {
                        $(v.push(FieldValue::$gkind($gval));)*
                    }
                )*
                $(v.push(FieldValue::$akind($aval));)*
                v
            }
        }
    };
}

pub(crate) use summary_fields;
pub(crate) use summary_fields_per_item;
