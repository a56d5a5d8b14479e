//! The results table: one row per variant, written as Parquet files (the `parquet` crate's
//! low-level column writer: flat, required columns, zstd pages) that pandas, polars and
//! pyarrow read directly, and read back to resume a sweep and to merge its parts.
//!
//! The reader is total: whatever the file holds, it returns the table or a one-line error,
//! within memory proportional to the file. Before the `parquet` crate decodes anything, the
//! footer's length, the row counts (of the file, of each row group, of each column chunk and
//! of each page) and every column chunk's and page's offset and size are checked against the
//! file and against each other, and the rows against a bound the caller gives
//! ([`read_bounded`]). Zstd, snappy, gzip and lz4 pages are read (pandas and pyarrow write
//! snappy by default); optional columns are accepted, a null float read as NaN. A table
//! written here also has a content hash ([`hash`]) that the sweep's folder keeps beside it.

use crate::scenario::one_line;
use chaindyn::sim::schema::{FieldInfo, FieldType};
use chaindyn::sim::RunSummary;
use parquet::basic::{Compression, LogicalType, Repetition, Type as Physical};
use parquet::data_type::{BoolType, ByteArray, ByteArrayType, DoubleType, Int64Type};
use parquet::file::properties::WriterProperties;
use parquet::file::reader::{FileReader, SerializedFileReader};
use parquet::file::writer::SerializedFileWriter;
use parquet::record::Field;
use parquet::schema::types::Type;
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::Path;
use std::sync::Arc;

/// A column's type.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// int64
    Int,
    /// float64 (NaN where a run gave no figure)
    Float,
    /// UTF-8 string
    Str,
    /// boolean
    Bool,
}

/// One cell of a row.
#[derive(Clone, Debug, PartialEq)]
pub enum Cell {
    /// An int64 cell.
    Int(i64),
    /// A float64 cell.
    Float(f64),
    /// A string cell.
    Str(String),
    /// A boolean cell.
    Bool(bool),
}

impl Cell {
    fn kind(&self) -> Kind {
        match self {
            Cell::Int(_) => Kind::Int,
            Cell::Float(_) => Kind::Float,
            Cell::Str(_) => Kind::Str,
            Cell::Bool(_) => Kind::Bool,
        }
    }
    /// Equal, NaN equal to NaN (bit for bit for floats).
    pub fn same(&self, other: &Cell) -> bool {
        match (self, other) {
            (Cell::Float(a), Cell::Float(b)) => a.to_bits() == b.to_bits(),
            (a, b) => a == b,
        }
    }
}

/// The columns of a table: names and types, in order.
pub type Columns = Vec<(String, Kind)>;

/// The fields of the core's summary ([`RunSummary::fields`] of two arms) that the table leaves out, each
/// with the reason.
pub const LEFT_OUT: &[(&str, &str)] = &[
    ("saturated_joint_name", "the `saturated_joint` column names the joint, with its arm"),
    ("saturated_joint_steps", "the table keeps the rows of all joints, `saturated_steps`"),
    ("position_limit_joint_name", "the `position_limit_joint` column names the joint, with its arm"),
    ("position_limit_joint_steps", "the table keeps the rows of all joints, `position_limit_steps`"),
    ("velocity_limit_joint_name", "the `velocity_limit_joint` column names the joint, with its arm"),
    ("velocity_limit_joint_steps", "the table keeps the rows of all joints, `velocity_limit_steps`"),
    ("grasp1_contact", "the contact model is the scenario's (an axis when it varies)"),
    ("grasp1_min_margin_time_s", "the table keeps the margin, not when it was reached"),
    ("grasp1_min_margin_binding", "the table keeps the margin, not what bound there"),
    ("grasp1_first_slip_binding", "the table keeps when the grasp slipped, not what bound"),
    ("grasp2_contact", "the contact model is the scenario's (an axis when it varies)"),
    ("grasp2_min_margin_time_s", "the table keeps the margin, not when it was reached"),
    ("grasp2_min_margin_binding", "the table keeps the margin, not what bound there"),
    ("grasp2_first_slip_binding", "the table keeps when the grasp slipped, not what bound"),
    ("arm1_min_position_margin_unit", "the joint's kind is the model's"),
    ("arm2_min_position_margin_unit", "the joint's kind is the model's"),
];

/// The summary fields whose column holds the joint's label (`arm1 joint "elbow_joint"`) as a
/// string where the summary has its column index.
pub const JOINT_LABELS: &[&str] = &["saturated_joint", "position_limit_joint", "velocity_limit_joint"];

/// The columns of a run's checks and speed, after its summary's.
pub const RUN_COLUMNS: &[(&str, Kind)] = &[("checks_failed", Kind::Int), ("failed_checks", Kind::Str), ("real_time_factor", Kind::Float)];

/// The column type of a summary field: its value's type (a missing figure is NaN, a missing
/// name the empty string), a string for a joint's label.
pub fn field_kind(f: &FieldInfo) -> Kind {
    if JOINT_LABELS.contains(&f.name) {
        return Kind::Str;
    }
    match f.dtype {
        FieldType::Int | FieldType::OptInt => Kind::Int,
        FieldType::Float | FieldType::OptFloat => Kind::Float,
        FieldType::Str | FieldType::OptStr => Kind::Str,
    }
}

/// The summary columns of a run, after `variant` and the axes (see docs/sweeps.md): the core's
/// summary fields in their order, less [`LEFT_OUT`], then [`RUN_COLUMNS`].
pub fn summary_columns() -> &'static [(&'static str, Kind)] {
    static COLUMNS: std::sync::OnceLock<Vec<(&'static str, Kind)>> = std::sync::OnceLock::new();
    COLUMNS.get_or_init(|| {
        let fields = RunSummary::fields_for(2).iter().filter(|f| !LEFT_OUT.iter().any(|(n, _)| *n == f.name));
        fields.map(|f| (f.name, field_kind(f))).chain(RUN_COLUMNS.iter().copied()).collect()
    })
}

/// The columns after the summary.
pub const TAIL_COLUMNS: &[(&str, Kind)] = &[("status", Kind::Str), ("error", Kind::Str), ("wall_time", Kind::Float)];

/// Whether `name` is the name of a column other than an axis's.
pub fn is_result_column(name: &str) -> bool {
    name == "variant" || summary_columns().iter().chain(TAIL_COLUMNS).any(|(n, _)| *n == name)
}

/// A path as messages show it: quoted, control characters escaped (a newline in a name stays
/// on the message's line).
pub fn shown(path: &Path) -> String {
    format!("'{}'", one_line(&path.to_string_lossy()))
}

fn pq(e: parquet::errors::ParquetError, path: &Path) -> String {
    format!("{}: {}", shown(path), one_line(&e.to_string()))
}

fn schema(columns: &Columns) -> Result<Arc<Type>, parquet::errors::ParquetError> {
    let mut fields = Vec::with_capacity(columns.len());
    for (name, kind) in columns {
        let (physical, logical) = match kind {
            Kind::Int => (Physical::INT64, None),
            Kind::Float => (Physical::DOUBLE, None),
            Kind::Str => (Physical::BYTE_ARRAY, Some(LogicalType::String)),
            Kind::Bool => (Physical::BOOLEAN, None),
        };
        fields.push(Arc::new(Type::primitive_type_builder(name, physical).with_repetition(Repetition::REQUIRED).with_logical_type(logical).build()?));
    }
    Ok(Arc::new(Type::group_type_builder("sweep").with_fields(fields).build()?))
}

/// The content hash of a table's bytes: XXH3-128, as 32 hex digits. A strong 128-bit hash
/// (any change of the bytes changes it but with a chance of 2⁻¹²⁸), fast, from a crate the
/// Parquet reader already depends on; it guards against damage (a flipped bit, a torn write),
/// not against someone forging a table.
pub fn hash(bytes: &[u8]) -> String {
    format!("{:032x}", twox_hash::XxHash3_128::oneshot(bytes))
}

/// Whether every row has a cell per column, of its type; else the one-line error naming the
/// table (`path`) and the first row that does not fit.
pub fn check_rows(path: &Path, columns: &Columns, rows: &[Vec<Cell>]) -> Result<(), String> {
    for (r, row) in rows.iter().enumerate() {
        if row.len() != columns.len() || row.iter().zip(columns).any(|(c, (_, k))| c.kind() != *k) {
            return Err(format!("{}: row {r} does not fit the table's columns", shown(path)));
        }
    }
    Ok(())
}

/// The bytes of a Parquet file holding `rows` (each with a cell per column, of its type):
/// one row group, zstd-compressed pages. `path` names it in errors.
pub fn encode(path: &Path, columns: &Columns, rows: &[Vec<Cell>]) -> Result<Vec<u8>, String> {
    check_rows(path, columns, rows)?;
    let props = Arc::new(WriterProperties::builder().set_compression(Compression::ZSTD(Default::default())).build());
    let mut writer = SerializedFileWriter::new(Vec::new(), schema(columns).map_err(|e| pq(e, path))?, props).map_err(|e| pq(e, path))?;
    let mut group = writer.next_row_group().map_err(|e| pq(e, path))?;
    let mut c = 0;
    while let Some(mut col) = group.next_column().map_err(|e| pq(e, path))? {
        let cells = rows.iter().map(|r| &r[c]);
        let written = match columns[c].1 {
            Kind::Int => col.typed::<Int64Type>().write_batch(&cells.map(|x| if let Cell::Int(v) = x { *v } else { 0 }).collect::<Vec<_>>(), None, None),
            Kind::Float => col.typed::<DoubleType>().write_batch(&cells.map(|x| if let Cell::Float(v) = x { *v } else { 0.0 }).collect::<Vec<_>>(), None, None),
            Kind::Bool => col.typed::<BoolType>().write_batch(&cells.map(|x| matches!(x, Cell::Bool(true))).collect::<Vec<_>>(), None, None),
            Kind::Str => col.typed::<ByteArrayType>().write_batch(&cells.map(|x| if let Cell::Str(v) = x { ByteArray::from(v.as_str()) } else { ByteArray::from("") }).collect::<Vec<_>>(), None, None),
        };
        written.map_err(|e| pq(e, path))?;
        col.close().map_err(|e| pq(e, path))?;
        c += 1;
    }
    group.close().map_err(|e| pq(e, path))?;
    writer.into_inner().map_err(|e| pq(e, path))
}

/// How a sweep's tables are encoded and read back; the sweep's folder, its parts, hashes and
/// lock are the same whatever it is. [`PARQUET`] is this crate's writer and reader (the
/// `chaindyn` binary's, and the default of [`super::LocalOptions`] and
/// [`super::SweepDir::open`]); the Python extension passes its own, which writes the same table
/// (columns, types, order) with pyarrow, so that it links none of the `parquet` crate.
pub trait TableFormat: Sync + std::fmt::Debug {
    /// The bytes of a table holding `rows`, each with a cell per column of its type (as
    /// [`encode`]); `path` names it in errors.
    fn encode(&self, path: &Path, columns: &Columns, rows: &[Vec<Cell>]) -> Result<Vec<u8>, String>;
    /// The table at `path`: its columns and rows, checked as [`read_bounded`] checks them.
    fn read(&self, path: &Path, columns: Option<&Columns>, max_rows: usize) -> Result<(Columns, Vec<Vec<Cell>>), String>;
}

/// This crate's Parquet writer and reader ([`encode`], [`read_bounded`]).
#[derive(Debug)]
pub struct Parquet;

impl TableFormat for Parquet {
    fn encode(&self, path: &Path, columns: &Columns, rows: &[Vec<Cell>]) -> Result<Vec<u8>, String> {
        encode(path, columns, rows)
    }

    fn read(&self, path: &Path, columns: Option<&Columns>, max_rows: usize) -> Result<(Columns, Vec<Vec<Cell>>), String> {
        read_bounded(path, columns, max_rows)
    }
}

/// The Parquet format of this crate.
pub static PARQUET: Parquet = Parquet;

/// Create `path` exclusively (never through a symbolic link, never over an existing file),
/// write `bytes` and sync them to the disk. A failed write removes the file.
pub fn write_new(path: &Path, bytes: &[u8]) -> Result<(), String> {
    let mut file = std::fs::OpenOptions::new().write(true).create_new(true).open(path).map_err(|e| format!("cannot create {}: {e}", shown(path)))?;
    let written = file.write_all(bytes).and_then(|_| file.sync_all());
    if let Err(e) = written {
        drop(file);
        let _ = std::fs::remove_file(path);
        return Err(format!("cannot write {}: {e}", shown(path)));
    }
    Ok(())
}

/// Write `rows` to a new Parquet file at `path` ([`encode`], [`write_new`]): the caller
/// writes to a temporary name and renames.
pub fn write(path: &Path, columns: &Columns, rows: &[Vec<Cell>]) -> Result<(), String> {
    write_new(path, &encode(path, columns, rows)?)
}

/// The most rows [`read`] and [`read_any`] accept: a sweep's most variants.
pub const MAX_ROWS: usize = crate::limits::MAX_VARIANTS;

/// The largest page, compressed or not (bytes): the writers' pages are about a megabyte.
pub const MAX_PAGE_BYTES: i64 = 64 << 20;

/// Read a table written by [`write`] whatever its columns: the columns found (their types from
/// the file's schema) and the rows (at most [`MAX_ROWS`]).
pub fn read_any(path: &Path) -> Result<(Columns, Vec<Vec<Cell>>), String> {
    read_bounded(path, None, MAX_ROWS)
}

/// Read a table written by [`write`], checking that its columns are `columns`.
pub fn read(path: &Path, columns: &Columns) -> Result<Vec<Vec<Cell>>, String> {
    read_bounded(path, Some(columns), MAX_ROWS).map(|(_, rows)| rows)
}

/// Read a table whose columns are `columns` (any, if `None`) and which holds at most
/// `max_rows` rows; a file that is not such a table is a one-line error naming it.
pub fn read_bounded(path: &Path, columns: Option<&Columns>, max_rows: usize) -> Result<(Columns, Vec<Vec<Cell>>), String> {
    let name = shown(path);
    let meta = std::fs::symlink_metadata(path).map_err(|e| format!("cannot read {name}: {e}"))?;
    let meta = if meta.file_type().is_symlink() { std::fs::metadata(path).map_err(|e| format!("cannot read {name}: {e}"))? } else { meta };
    if !meta.is_file() {
        return Err(format!("{name} is {}, not a table", crate::files::kind_of(&meta.file_type())));
    }
    let mut file = std::fs::File::open(path).map_err(|e| format!("cannot read {name}: {e}"))?;
    // The checks below bound every count and size the file claims, but not the values inside
    // a page: a flipped bit in compressed data can decompress to pages the decoder trips on
    // (it panics, e.g. on a string longer than its page). That panic is an error, not a crash.
    quiet_panics(|| read_file(&mut file, &name, columns, max_rows)).unwrap_or_else(|why| Err(format!("{name}: not a sweep table: its pages do not decode ({why})")))
}

fn read_file(file: &mut std::fs::File, name: &str, want: Option<&Columns>, max_rows: usize) -> Result<(Columns, Vec<Vec<Cell>>), String> {
    let bad = |why: String| format!("{name}: not a sweep table: {why}");
    let io = |e: std::io::Error| format!("cannot read {name}: {e}");
    let len = file.metadata().map_err(io)?.len();
    let mut magic = [0u8; 4];
    if len < 12 {
        return Err(bad(format!("{len} bytes, too short for a Parquet file")));
    }
    file.read_exact(&mut magic).map_err(io)?;
    let mut tail = [0u8; 8];
    file.seek(SeekFrom::Start(len - 8)).map_err(io)?;
    file.read_exact(&mut tail).map_err(io)?;
    if &magic != b"PAR1" || &tail[4..] != b"PAR1" {
        return Err(bad("no Parquet magic bytes (PAR1) at its start and end".into()));
    }
    let footer = u64::from(u32::from_le_bytes([tail[0], tail[1], tail[2], tail[3]]));
    if footer + 12 > len {
        return Err(bad(format!("its footer claims {footer} bytes, more than the file's {len}")));
    }
    // Column chunks lie between the leading magic and the footer.
    let data_end = len - 8 - footer;
    file.seek(SeekFrom::Start(0)).map_err(io)?;
    let reader = SerializedFileReader::new(file.try_clone().map_err(io)?).map_err(|e| bad(one_line(&e.to_string())))?;
    let meta = reader.metadata();
    let descr = meta.file_metadata().schema_descr_ptr();
    let mut columns = Columns::new();
    for c in descr.columns() {
        let kind = match c.physical_type() {
            Physical::INT64 => Kind::Int,
            Physical::DOUBLE => Kind::Float,
            Physical::BYTE_ARRAY => Kind::Str,
            Physical::BOOLEAN => Kind::Bool,
            other => return Err(format!("{name}: column '{}' has the type {other}, which a sweep's table does not hold", one_line(c.name()))),
        };
        if c.max_rep_level() != 0 || c.max_def_level() > 1 || c.path().parts().len() != 1 {
            return Err(bad(format!("column '{}' is nested or repeated; a sweep's table is flat", one_line(&c.path().string()))));
        }
        columns.push((c.name().to_string(), kind));
    }
    if let Some(want) = want {
        if columns != *want {
            let found: Vec<String> = columns.iter().map(|(n, k)| format!("{} ({k:?})", one_line(n))).collect();
            return Err(format!("{name}: its columns are not this sweep's (found {})", found.join(", ")));
        }
    }
    let rows = meta.file_metadata().num_rows();
    if rows < 0 || rows as u64 > max_rows as u64 {
        return Err(bad(format!("it claims {rows} rows, expected at most {max_rows}")));
    }
    let mut total = 0i64;
    for (g, group) in meta.row_groups().iter().enumerate() {
        let n = group.num_rows();
        if n < 0 || n > rows - total {
            return Err(bad(format!("row group {g} claims {n} rows, more than the file's {rows}")));
        }
        total += n;
        if group.columns().len() != columns.len() {
            return Err(bad(format!("row group {g} has {} columns, the schema {}", group.columns().len(), columns.len())));
        }
        for (c, chunk) in group.columns().iter().enumerate() {
            let what = || format!("row group {g}, column '{}'", one_line(&columns[c].0));
            if chunk.num_values() != n {
                return Err(bad(format!("{}: {} values for {n} rows", what(), chunk.num_values())));
            }
            let start = chunk.dictionary_page_offset().unwrap_or(chunk.data_page_offset());
            let size = chunk.compressed_size();
            if start < 4 || size < 0 || start.checked_add(size).is_none_or(|end| end as u64 > data_end) {
                return Err(bad(format!("{}: its bytes [{start}, {start} + {size}) are not within the file's data [4, {data_end})", what())));
            }
            match chunk.compression() {
                Compression::UNCOMPRESSED | Compression::SNAPPY | Compression::GZIP(_) | Compression::LZ4 | Compression::LZ4_RAW | Compression::ZSTD(_) => {}
                other => return Err(format!("{name}: {}: compressed with {other}, which this reader does not read (it reads zstd, snappy, gzip and lz4)", what())),
            }
            let mut bytes = vec![0u8; size as usize];
            file.seek(SeekFrom::Start(start as u64)).map_err(io)?;
            file.read_exact(&mut bytes).map_err(io)?;
            pages(&bytes, n).map_err(|e| bad(format!("{}: {e}", what())))?;
        }
    }
    if total != rows {
        return Err(bad(format!("its row groups hold {total} rows, its footer claims {rows}")));
    }
    let mut out = Vec::new();
    for row in reader.get_row_iter(None).map_err(|e| bad(one_line(&e.to_string())))? {
        let row = row.map_err(|e| bad(one_line(&e.to_string())))?;
        let mut cells = Vec::with_capacity(columns.len());
        for (i, (_, field)) in row.get_column_iter().enumerate() {
            let Some((col, kind)) = columns.get(i) else { return Err(bad("a row longer than the schema".into())) };
            cells.push(match (kind, field) {
                (Kind::Int, Field::Long(v)) => Cell::Int(*v),
                (Kind::Float, Field::Double(v)) => Cell::Float(*v),
                // pandas writes NaN as null.
                (Kind::Float, Field::Null) => Cell::Float(f64::NAN),
                (Kind::Str, Field::Str(v)) => Cell::Str(v.clone()),
                (Kind::Bool, Field::Bool(v)) => Cell::Bool(*v),
                (_, f) => return Err(bad(format!("row {}: column '{}' holds {f:?}, expected a {kind:?}", out.len(), one_line(col)))),
            });
        }
        if cells.len() != columns.len() {
            return Err(bad(format!("row {} has {} cells for {} columns", out.len(), cells.len(), columns.len())));
        }
        if out.len() as i64 >= rows {
            return Err(bad(format!("more rows than the {rows} it claims")));
        }
        out.push(cells);
    }
    if out.len() as i64 != rows {
        return Err(bad(format!("{} rows read, {rows} claimed", out.len())));
    }
    Ok((columns, out))
}

/// Walk the pages of a column chunk (`bytes`) of a row group of `rows` rows: every page header
/// parses, every page lies within the chunk, no page is larger than [`MAX_PAGE_BYTES`] either
/// way, and the data pages hold `rows` values in all, so that decoding allocates nothing the
/// file does not back.
fn pages(bytes: &[u8], rows: i64) -> Result<(), String> {
    let mut at = 0usize;
    let mut values = 0i64;
    let mut dictionaries = 0;
    while at < bytes.len() {
        let mut t = Thrift { b: bytes, at, lenient_stop: false };
        let h = t.page_header().map_err(|e| format!("the page header at byte {at} of the chunk: {e}"))?;
        let body = usize::try_from(h.compressed).ok().filter(|c| (*c as i64) <= MAX_PAGE_BYTES && *c <= bytes.len() - t.at);
        let Some(body) = body else {
            return Err(format!("the page at byte {at} of the chunk claims {} bytes, {} remain", h.compressed, bytes.len() - t.at));
        };
        if !(0..=MAX_PAGE_BYTES).contains(&h.uncompressed) {
            return Err(format!("the page at byte {at} of the chunk claims {} bytes uncompressed, expected at most {MAX_PAGE_BYTES}", h.uncompressed));
        }
        match h.kind {
            // A dictionary page, first.
            2 => {
                dictionaries += 1;
                if dictionaries > 1 || values > 0 {
                    return Err("a dictionary page after the first page".into());
                }
                if !(0..=h.uncompressed.max(rows)).contains(&h.values) {
                    return Err(format!("a dictionary page of {} values", h.values));
                }
            }
            // Data pages (v1, v2).
            0 | 3 => {
                if h.values < 0 || h.values > rows - values {
                    return Err(format!("its data pages hold more values than the {rows} rows"));
                }
                values += h.values;
            }
            // An index page: skipped by the reader.
            1 => {}
            k => return Err(format!("a page of unknown type {k}")),
        }
        at = t.at + body;
    }
    if values != rows {
        return Err(format!("its data pages hold {values} values for {rows} rows"));
    }
    Ok(())
}

/// Check the structure of the Parquet file at `path` as [`read_bounded`] does, without the
/// `parquet` crate: the magic bytes, the footer's length, then the footer itself (Thrift's
/// compact protocol, read here): a flat schema of required or optional columns, at most
/// `max_rows` rows, row groups whose counts add up, every column chunk with its metadata, a
/// codec of those read (zstd, snappy, gzip, lz4 or none), its bytes within the file's data,
/// and its pages ([`pages`]). A reader that trusts the footer (pyarrow) decodes only what
/// passed. The one-line error names the file.
pub fn check_file(path: &Path, max_rows: usize) -> Result<(), String> {
    let name = shown(path);
    let bad = |why: String| format!("{name}: not a sweep table: {why}");
    let meta = std::fs::metadata(path).map_err(|e| format!("cannot read {name}: {e}"))?;
    if !meta.is_file() {
        return Err(format!("{name} is {}, not a table", crate::files::kind_of(&meta.file_type())));
    }
    let bytes = std::fs::read(path).map_err(|e| format!("cannot read {name}: {e}"))?;
    let len = bytes.len();
    if len < 12 {
        return Err(bad(format!("{len} bytes, too short for a Parquet file")));
    }
    if &bytes[..4] != b"PAR1" || &bytes[len - 4..] != b"PAR1" {
        return Err(bad("no Parquet magic bytes (PAR1) at its start and end".into()));
    }
    let footer = u32::from_le_bytes([bytes[len - 8], bytes[len - 7], bytes[len - 6], bytes[len - 5]]) as usize;
    if footer + 12 > len {
        return Err(bad(format!("its footer claims {footer} bytes, more than the file's {len}")));
    }
    let data_end = len - 8 - footer;
    let f = Thrift { b: &bytes[data_end..len - 8], at: 0, lenient_stop: true }.file_meta().map_err(|e| bad(format!("its footer: {e}")))?;
    let leaves = f.schema.len().saturating_sub(1);
    match f.schema.first() {
        Some(root) if root.children == Some(leaves as i64) => {}
        _ => return Err(bad("its schema is not one group of flat columns".into())),
    }
    if f.schema[1..].iter().any(|e| e.children.is_some_and(|c| c != 0) || e.kind.is_none() || !(0..=1).contains(&e.repetition)) {
        return Err(bad("a column is nested or repeated; a sweep's table is flat".into()));
    }
    let rows = f.rows;
    if rows < 0 || rows as u64 > max_rows as u64 {
        return Err(bad(format!("it claims {rows} rows, expected at most {max_rows}")));
    }
    let mut total = 0i64;
    for (g, group) in f.groups.iter().enumerate() {
        let n = group.rows;
        if n < 0 || n > rows - total {
            return Err(bad(format!("row group {g} claims {n} rows, more than the file's {rows}")));
        }
        total += n;
        if group.chunks.len() != leaves {
            return Err(bad(format!("row group {g} has {} columns, the schema {leaves}", group.chunks.len())));
        }
        for (c, chunk) in group.chunks.iter().enumerate() {
            let what = format!("row group {g}, column '{}'", one_line(&f.schema[c + 1].name));
            let Some(m) = chunk else { return Err(bad(format!("{what}: no column metadata"))) };
            if m.values != n {
                return Err(bad(format!("{what}: {} values for {n} rows", m.values)));
            }
            // (Codes of the format: none, snappy, gzip, lz4, zstd, lz4 raw.)
            if ![0, 1, 2, 5, 6, 7].contains(&m.codec) {
                return Err(format!("{name}: {what}: compressed with codec {}, which this reader does not read (it reads zstd, snappy, gzip and lz4)", m.codec));
            }
            let start = if m.dictionary >= 0 { m.dictionary } else { m.data };
            let size = m.compressed;
            if start < 4 || size < 0 || start.checked_add(size).is_none_or(|end| end as u64 > data_end as u64) {
                return Err(bad(format!("{what}: its bytes [{start}, {start} + {size}) are not within the file's data [4, {data_end})")));
            }
            pages(&bytes[start as usize..(start + size) as usize], n).map_err(|e| bad(format!("{what}: {e}")))?;
        }
    }
    if total != rows {
        return Err(bad(format!("its row groups hold {total} rows, its footer claims {rows}")));
    }
    Ok(())
}

/// What [`check_file`] needs of a file's footer.
struct FileMeta {
    schema: Vec<SchemaElement>,
    rows: i64,
    groups: Vec<RowGroupMeta>,
}

/// A schema element: its physical type (none for a group), repetition (0 required, 1
/// optional, 2 repeated), name and number of children (a group's).
struct SchemaElement {
    kind: Option<i64>,
    repetition: i64,
    name: String,
    children: Option<i64>,
}

/// A row group: its rows and its column chunks' metadata (`None` where a chunk has none).
struct RowGroupMeta {
    rows: i64,
    chunks: Vec<Option<ChunkMeta>>,
}

/// A column chunk's metadata: codec, values, compressed size, and the offsets of its first
/// data page and of its dictionary page (-1: none).
struct ChunkMeta {
    codec: i64,
    values: i64,
    compressed: i64,
    data: i64,
    dictionary: i64,
}

/// What [`pages`] needs of a page header.
struct PageHead {
    kind: i32,
    uncompressed: i64,
    compressed: i64,
    values: i64,
}

/// A reader of Thrift's compact protocol, enough to read a Parquet page header and skip what
/// it does not need (nesting bounded).
struct Thrift<'a> {
    b: &'a [u8],
    at: usize,
    /// Whether a field header of type 0 ends the struct whatever its id delta, as the
    /// `parquet` crate reads a footer (the footer check reads as it does); else it is an error.
    lenient_stop: bool,
}

const THRIFT_DEPTH: usize = 16;

impl Thrift<'_> {
    fn byte(&mut self) -> Result<u8, String> {
        let b = *self.b.get(self.at).ok_or("it ends inside a page header")?;
        self.at += 1;
        Ok(b)
    }
    fn varint(&mut self) -> Result<u64, String> {
        let mut v = 0u64;
        for shift in (0..70).step_by(7) {
            let b = self.byte()?;
            if shift == 63 && b > 1 {
                return Err("a varint beyond 64 bits".into());
            }
            v |= u64::from(b & 0x7f) << shift;
            if b & 0x80 == 0 {
                return Ok(v);
            }
        }
        Err("a varint beyond 64 bits".into())
    }
    fn int(&mut self) -> Result<i64, String> {
        let v = self.varint()?;
        Ok((v >> 1) as i64 ^ -((v & 1) as i64))
    }
    fn skip_bytes(&mut self, n: u64) -> Result<(), String> {
        let n = usize::try_from(n).ok().filter(|n| *n <= self.b.len() - self.at).ok_or("it ends inside a page header")?;
        self.at += n;
        Ok(())
    }
    /// Skip a value of compact type `t`.
    fn skip(&mut self, t: u8, depth: usize) -> Result<(), String> {
        if depth > THRIFT_DEPTH {
            return Err("nested too deeply".into());
        }
        match t {
            1 | 2 => Ok(()),
            3 => self.skip_bytes(1),
            4..=6 => self.varint().map(|_| ()),
            7 => self.skip_bytes(8),
            8 => {
                let n = self.varint()?;
                self.skip_bytes(n)
            }
            9 | 10 => {
                let h = self.byte()?;
                let n = if h >> 4 == 15 { self.varint()? } else { u64::from(h >> 4) };
                let elem = h & 0x0f;
                if n > (self.b.len() - self.at) as u64 {
                    return Err("a list longer than the header".into());
                }
                for _ in 0..n {
                    // Booleans in a list take a byte each.
                    if elem == 1 || elem == 2 {
                        self.skip_bytes(1)?;
                    } else {
                        self.skip(elem, depth + 1)?;
                    }
                }
                Ok(())
            }
            11 => {
                let n = self.varint()?;
                if n == 0 {
                    return Ok(());
                }
                if n > (self.b.len() - self.at) as u64 {
                    return Err("a map longer than the header".into());
                }
                let kv = self.byte()?;
                for _ in 0..n {
                    self.skip(kv >> 4, depth + 1)?;
                    self.skip(kv & 0x0f, depth + 1)?;
                }
                Ok(())
            }
            12 => self.fields(depth + 1, &mut |_, _, _| Ok(false)),
            other => Err(format!("an unknown Thrift type {other}")),
        }
    }
    /// Read a struct's fields: `f(type, id, self)` is called for each and returns whether it
    /// read the value (else it is skipped).
    fn fields(&mut self, depth: usize, f: &mut dyn FnMut(u8, i16, &mut Self) -> Result<bool, String>) -> Result<(), String> {
        let mut id = 0i16;
        loop {
            let h = self.byte()?;
            if h == 0 || (self.lenient_stop && h & 0x0f == 0) {
                return Ok(());
            }
            let t = h & 0x0f;
            id = if h >> 4 == 0 { i16::try_from(self.int()?).map_err(|_| "a bad field id")? } else { id.checked_add(i16::from(h >> 4)).ok_or("a bad field id")? };
            let read = f(t, id, self)?;
            if !read {
                self.skip(t, depth)?;
            }
        }
    }
    /// A list header: its length (checked against the bytes left, at least one per element)
    /// and its element type.
    fn list(&mut self) -> Result<(usize, u8), String> {
        let h = self.byte()?;
        let n = if h >> 4 == 15 { self.varint()? } else { u64::from(h >> 4) };
        let n = usize::try_from(n).ok().filter(|n| *n <= self.b.len() - self.at).ok_or("a list longer than the footer")?;
        Ok((n, h & 0x0f))
    }
    /// A list of structs, each read by `f`.
    fn structs<T>(&mut self, t: u8, depth: usize, f: &mut dyn FnMut(&mut Self) -> Result<T, String>) -> Result<Vec<T>, String> {
        if depth > THRIFT_DEPTH {
            return Err("nested too deeply".into());
        }
        let (n, elem) = if t == 9 { self.list()? } else { return Err("a field of the wrong type".into()) };
        if elem != 12 && n > 0 {
            return Err("a list of the wrong type".into());
        }
        (0..n).map(|_| f(self)).collect()
    }
    fn string(&mut self) -> Result<String, String> {
        let n = self.varint()?;
        let n = usize::try_from(n).ok().filter(|n| *n <= self.b.len() - self.at).ok_or("a string longer than the footer")?;
        let s = String::from_utf8_lossy(&self.b[self.at..self.at + n]).into_owned();
        self.at += n;
        Ok(s)
    }
    fn file_meta(&mut self) -> Result<FileMeta, String> {
        let mut m = FileMeta { schema: Vec::new(), rows: -1, groups: Vec::new() };
        self.fields(0, &mut |t, id, th| {
            match (id, t) {
                (2, 9) => {
                    m.schema = th.structs(t, 1, &mut |th| {
                        let mut e = SchemaElement { kind: None, repetition: 0, name: String::new(), children: None };
                        th.fields(2, &mut |t, id, th| {
                            match (id, t) {
                                (1, 5) => e.kind = Some(th.int()?),
                                (3, 5) => e.repetition = th.int()?,
                                (4, 8) => e.name = th.string()?,
                                (5, 5) => e.children = Some(th.int()?),
                                _ => return Ok(false),
                            }
                            Ok(true)
                        })?;
                        Ok(e)
                    })?
                }
                (3, 6) => m.rows = th.int()?,
                (4, 9) => {
                    m.groups = th.structs(t, 1, &mut |th| {
                        let mut g = RowGroupMeta { rows: -1, chunks: Vec::new() };
                        th.fields(2, &mut |t, id, th| {
                            match (id, t) {
                                (1, 9) => g.chunks = th.structs(t, 3, &mut |th| th.chunk())?,
                                (3, 6) => g.rows = th.int()?,
                                _ => return Ok(false),
                            }
                            Ok(true)
                        })?;
                        Ok(g)
                    })?
                }
                _ => return Ok(false),
            }
            Ok(true)
        })?;
        if m.rows < 0 || m.schema.is_empty() {
            return Err("no schema or no row count".into());
        }
        Ok(m)
    }
    /// A column chunk: its metadata (field 3), if it has one.
    fn chunk(&mut self) -> Result<Option<ChunkMeta>, String> {
        let mut out = None;
        self.fields(4, &mut |t, id, th| {
            if (id, t) != (3, 12) {
                return Ok(false);
            }
            let mut c = ChunkMeta { codec: -1, values: -1, compressed: -1, data: -1, dictionary: -1 };
            th.fields(5, &mut |t, id, th| {
                match (id, t) {
                    (4, 5) => c.codec = th.int()?,
                    (5, 6) => c.values = th.int()?,
                    (7, 6) => c.compressed = th.int()?,
                    (9, 6) => c.data = th.int()?,
                    (11, 6) => c.dictionary = th.int()?,
                    _ => return Ok(false),
                }
                Ok(true)
            })?;
            out = Some(c);
            Ok(true)
        })?;
        Ok(out.filter(|c| c.codec >= 0 && c.values >= 0 && c.compressed >= 0 && c.data >= 0))
    }
    fn page_header(&mut self) -> Result<PageHead, String> {
        let mut h = PageHead { kind: -1, uncompressed: -1, compressed: -1, values: -1 };
        self.fields(0, &mut |t, id, th| {
            match (id, t) {
                (1, 5) => h.kind = th.int()? as i32,
                (2, 5) => h.uncompressed = th.int()?,
                (3, 5) => h.compressed = th.int()?,
                // The data page (v1), dictionary page and data page (v2) headers: their
                // field 1 is the number of values.
                (5 | 7 | 8, 12) => th.fields(1, &mut |t, id, th| {
                    if id == 1 && t == 5 {
                        h.values = th.int()?;
                        Ok(true)
                    } else {
                        Ok(false)
                    }
                })?,
                _ => return Ok(false),
            }
            Ok(true)
        })?;
        if h.kind < 0 || h.compressed < 0 || h.uncompressed < 0 || (h.kind != 1 && h.values < 0) {
            return Err("a page header without its type, sizes or number of values".into());
        }
        Ok(h)
    }
}

/// Run `f` with a panic turned into `Err` (its message), and not printed: the caller reports
/// it as one line. Panics on other threads print as before.
fn quiet_panics<T>(f: impl FnOnce() -> T) -> Result<T, String> {
    use std::cell::Cell as Flag;
    use std::sync::Once;
    thread_local! {
        static QUIET: Flag<bool> = const { Flag::new(false) };
    }
    static HOOK: Once = Once::new();
    HOOK.call_once(|| {
        let previous = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            if !QUIET.with(Flag::get) {
                previous(info);
            }
        }));
    });
    let was = QUIET.with(|q| q.replace(true));
    let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(f));
    QUIET.with(|q| q.set(was));
    r.map_err(|p| p.downcast_ref::<String>().cloned().or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string())).map_or_else(|| "a panic".to_string(), |m| one_line(&m)))
}
