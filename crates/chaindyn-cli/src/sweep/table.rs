//! The results table: one row per variant, written as Parquet files (the `parquet` crate's
//! low-level column writer: flat, required columns, zstd pages) that pandas, polars and
//! pyarrow read directly, and read back to resume a sweep and to merge its parts.

use parquet::basic::{Compression, LogicalType, Repetition, Type as Physical};
use parquet::data_type::{BoolType, ByteArray, ByteArrayType, DoubleType, Int64Type};
use parquet::file::properties::WriterProperties;
use parquet::file::reader::{FileReader, SerializedFileReader};
use parquet::file::writer::SerializedFileWriter;
use parquet::record::RowAccessor;
use parquet::schema::types::Type;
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

/// The summary columns of a run, after `variant` and the axes (see the README's table).
pub const SUMMARY_COLUMNS: &[(&str, Kind)] = &[
    ("steps", Kind::Int),
    ("final_time_s", Kind::Float),
    ("max_pose_error_m", Kind::Float),
    ("rms_pose_error_m", Kind::Float),
    ("final_pose_error_m", Kind::Float),
    ("max_orientation_error_deg", Kind::Float),
    ("rms_orientation_error_deg", Kind::Float),
    ("final_orientation_error_deg", Kind::Float),
    ("max_eps_force_error_n", Kind::Float),
    ("rms_eps_force_error_n", Kind::Float),
    ("final_eps_force_error_n", Kind::Float),
    ("max_eps_moment_error_nm", Kind::Float),
    ("rms_eps_moment_error_nm", Kind::Float),
    ("final_eps_moment_error_nm", Kind::Float),
    ("max_eps_ref_force_n", Kind::Float),
    ("max_closure_error_m", Kind::Float),
    ("max_closure_error_rad", Kind::Float),
    ("saturated_steps", Kind::Int),
    ("saturated_joint", Kind::Str),
    ("position_limit_steps", Kind::Int),
    ("position_limit_joint", Kind::Str),
    ("position_limit_excess", Kind::Float),
    ("velocity_limit_steps", Kind::Int),
    ("velocity_limit_joint", Kind::Str),
    ("velocity_limit_excess", Kind::Float),
    ("grasp1_min_margin", Kind::Float),
    ("grasp1_slip_steps", Kind::Int),
    ("grasp1_first_slip_s", Kind::Float),
    ("grasp2_min_margin", Kind::Float),
    ("grasp2_slip_steps", Kind::Int),
    ("grasp2_first_slip_s", Kind::Float),
    ("force_policy_solved_steps", Kind::Int),
    ("force_policy_fallback_steps", Kind::Int),
    ("force_policy_violated_steps", Kind::Int),
    ("checks_failed", Kind::Int),
    ("real_time_factor", Kind::Float),
];

/// The columns after the summary.
pub const TAIL_COLUMNS: &[(&str, Kind)] = &[("status", Kind::Str), ("error", Kind::Str), ("wall_time", Kind::Float)];

/// Whether `name` is the name of a column other than an axis's.
pub fn is_result_column(name: &str) -> bool {
    name == "variant" || SUMMARY_COLUMNS.iter().chain(TAIL_COLUMNS).any(|(n, _)| *n == name)
}

fn pq(e: parquet::errors::ParquetError, path: &Path) -> String {
    format!("'{}': {e}", path.display())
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

/// Write `rows` (each with a cell per column, of its type) to a new Parquet file at `path`:
/// one row group, zstd-compressed pages. The caller writes to a temporary name and renames.
pub fn write(path: &Path, columns: &Columns, rows: &[Vec<Cell>]) -> Result<(), String> {
    for (r, row) in rows.iter().enumerate() {
        if row.len() != columns.len() || row.iter().zip(columns).any(|(c, (_, k))| c.kind() != *k) {
            return Err(format!("'{}': row {r} does not fit the table's columns", path.display()));
        }
    }
    let file = std::fs::File::create(path).map_err(|e| format!("cannot create '{}': {e}", path.display()))?;
    let props = Arc::new(WriterProperties::builder().set_compression(Compression::ZSTD(Default::default())).build());
    let mut writer = SerializedFileWriter::new(file, schema(columns).map_err(|e| pq(e, path))?, props).map_err(|e| pq(e, path))?;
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
    let file = writer.into_inner().map_err(|e| pq(e, path))?;
    file.sync_all().map_err(|e| format!("cannot write '{}': {e}", path.display()))?;
    Ok(())
}

/// Read a table written by [`write`] whatever its columns: the columns found (their types from
/// the file's schema) and the rows.
pub fn read_any(path: &Path) -> Result<(Columns, Vec<Vec<Cell>>), String> {
    let file = std::fs::File::open(path).map_err(|e| format!("cannot read '{}': {e}", path.display()))?;
    let reader = SerializedFileReader::new(file).map_err(|e| pq(e, path))?;
    let descr = reader.metadata().file_metadata().schema_descr_ptr();
    let mut columns = Columns::new();
    for c in descr.columns() {
        let kind = match c.physical_type() {
            Physical::INT64 => Kind::Int,
            Physical::DOUBLE => Kind::Float,
            Physical::BYTE_ARRAY => Kind::Str,
            Physical::BOOLEAN => Kind::Bool,
            other => return Err(format!("'{}': column '{}' has the type {other}, which a sweep's table does not hold", path.display(), c.name())),
        };
        columns.push((c.name().to_string(), kind));
    }
    drop(reader);
    let rows = read(path, &columns)?;
    Ok((columns, rows))
}

/// Read a table written by [`write`], checking that its columns are `columns`.
pub fn read(path: &Path, columns: &Columns) -> Result<Vec<Vec<Cell>>, String> {
    let file = std::fs::File::open(path).map_err(|e| format!("cannot read '{}': {e}", path.display()))?;
    let reader = SerializedFileReader::new(file).map_err(|e| pq(e, path))?;
    let descr = reader.metadata().file_metadata().schema_descr_ptr();
    let found: Vec<&str> = descr.columns().iter().map(|c| c.name()).collect();
    let want: Vec<&str> = columns.iter().map(|(n, _)| n.as_str()).collect();
    if found != want {
        return Err(format!("'{}': its columns are not this sweep's (found {})", path.display(), found.join(", ")));
    }
    let mut rows = Vec::with_capacity(reader.metadata().file_metadata().num_rows().max(0) as usize);
    for row in reader.get_row_iter(None).map_err(|e| pq(e, path))? {
        let row = row.map_err(|e| pq(e, path))?;
        let mut cells = Vec::with_capacity(columns.len());
        for (i, (_, kind)) in columns.iter().enumerate() {
            cells.push(match kind {
                Kind::Int => Cell::Int(row.get_long(i).map_err(|e| pq(e, path))?),
                Kind::Float => Cell::Float(row.get_double(i).map_err(|e| pq(e, path))?),
                Kind::Str => Cell::Str(row.get_string(i).map_err(|e| pq(e, path))?.clone()),
                Kind::Bool => Cell::Bool(row.get_bool(i).map_err(|e| pq(e, path))?),
            });
        }
        rows.push(cells);
    }
    Ok(rows)
}
