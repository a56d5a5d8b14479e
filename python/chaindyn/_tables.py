"""A sweep's results tables (``results.parquet`` and its parts) written and read with pyarrow.

The extension hands the rows here (``encode``) and reads tables back through here (``read``),
instead of linking a Parquet writer and reader of its own; the ``chaindyn`` binary keeps the
Rust ones. Both give the same table: flat, required columns in the sweep's order (int64,
float64, UTF-8 string, bool), one row group, zstd pages. Before pyarrow reads a file, the
extension checks what it claims (its footer, row counts, where its column chunks and pages
lie) as the Rust reader does; every failure is a ``ValueError`` of one line. pyarrow is the ``sweep`` extra (``pip install 'chaindyn[sweep]'``
or ``pip install pyarrow``).
"""

from __future__ import annotations

import os
from typing import Any, List, Optional, Sequence, Tuple

Columns = List[Tuple[str, str]]

_KINDS = ("int", "float", "str", "bool")


def require() -> Any:
    """The ``pyarrow`` module with ``pyarrow.parquet`` imported, or an ``ImportError`` saying
    how to install it."""
    try:
        import pyarrow  # type: ignore[import-untyped]
        import pyarrow.parquet  # type: ignore[import-untyped]  # noqa: F401
    except ImportError:
        raise ImportError(
            "a sweep's results table is written and read with pyarrow, which is not installed: "
            "pip install pyarrow (or pip install 'chaindyn[sweep]')"
        ) from None
    return pyarrow


def _type(pa: Any, kind: str) -> Any:
    return {"int": pa.int64(), "float": pa.float64(), "str": pa.string(), "bool": pa.bool_()}[kind]


def encode(columns: Sequence[Tuple[str, str]], rows: Sequence[Sequence[Any]]) -> bytes:
    """The bytes of a Parquet file holding ``rows`` (tuples of a cell per column, of its
    kind): one row group, zstd-compressed pages."""
    pa = require()
    schema = pa.schema([pa.field(name, _type(pa, kind), nullable=False) for name, kind in columns])
    arrays = [pa.array([r[i] for r in rows], type=schema.field(i).type) for i in range(len(columns))]
    table = pa.Table.from_arrays(arrays, schema=schema)
    sink = pa.BufferOutputStream()
    pa.parquet.write_table(table, sink, compression="zstd", row_group_size=max(1, len(rows)))
    return bytes(sink.getvalue().to_pybytes())


def _line(e: BaseException) -> str:
    return " ".join(str(e).split()) or type(e).__name__


def _kind(pa: Any, t: Any) -> Optional[str]:
    if pa.types.is_int64(t):
        return "int"
    if pa.types.is_float64(t):
        return "float"
    if pa.types.is_string(t) or pa.types.is_large_string(t):
        return "str"
    if pa.types.is_boolean(t):
        return "bool"
    return None


def _nested(c: Any) -> bool:
    """Whether a Parquet column is nested (its path is not its name alone) or repeated."""
    return bool(c.path != c.name or c.max_repetition_level != 0 or c.max_definition_level > 1)


_DEBUG = {"int": "Int", "float": "Float", "str": "Str", "bool": "Bool"}


def read(path: "str | os.PathLike[str]", want: Optional[Sequence[Tuple[str, str]]], max_rows: int) -> Tuple[Columns, List[Tuple[Any, ...]]]:
    """The columns ``(name, kind)`` and rows (tuples) of the table at ``path``: its columns
    must be ``want`` (any, if ``None``) and it may hold at most ``max_rows`` rows. A null float
    reads as NaN. ``ValueError`` (one line) for a file that is not such a table. The extension
    calls it only for a file whose footer and pages it has checked (``check_file`` of the
    command line's table module): pyarrow trusts what a footer claims."""
    pa = require()

    def bad(why: str) -> ValueError:
        return ValueError(f"not a sweep table: {why}")

    try:
        pf = pa.parquet.ParquetFile(os.fspath(path))
        columns: Columns = []
        for field in pf.schema_arrow:
            kind = _kind(pa, field.type)
            if kind is None:
                raise ValueError(f"column '{field.name}' has the type {field.type}, which a sweep's table does not hold")
            columns.append((field.name, kind))
        flat = pf.schema
        if len(flat) != len(columns) or any(_nested(flat.column(i)) for i in range(len(flat))):
            raise bad("a column is nested or repeated; a sweep's table is flat")
        if want is not None and columns != [tuple(c) for c in want]:
            found = ", ".join(f"{n} ({_DEBUG[k]})" for n, k in columns)
            raise ValueError(f"its columns are not this sweep's (found {found})")
        rows = pf.metadata.num_rows
        if rows < 0 or rows > max_rows:
            raise bad(f"it claims {rows} rows, expected at most {max_rows}")
        table = pf.read()
        if table.num_rows != rows:
            raise bad(f"{table.num_rows} rows read, {rows} claimed")
        cells = []
        for (name, kind), column in zip(columns, table.columns):
            values = column.to_pylist()
            if kind == "float":
                values = [float("nan") if v is None else v for v in values]
            elif None in values:
                raise bad(f"row {values.index(None)}: column '{name}' holds a null, expected a {_DEBUG[kind]}")
            cells.append(values)
    except (pa.ArrowException, OSError, MemoryError, IndexError, KeyError, TypeError, OverflowError) as e:
        raise bad(f"its pages do not decode ({_line(e)})") from None
    except ValueError as e:
        raise ValueError(_line(e)) from None
    return columns, list(zip(*cells)) if cells else [() for _ in range(rows)]
